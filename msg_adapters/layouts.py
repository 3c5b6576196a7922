# Copyright 2026 edob_hydraulics maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The layouts of the topic contract: which field sits where (docs/TOPICS.md).

A *stamped* Float64MultiArray starts with ``sample`` (the plant's sample counter k),
``stamp_sec``, ``stamp_nanosec`` (the sample stamp), then its payload fields; ``layout.dim``
has one entry per field, ``label`` = field name, ``size`` = ``stride`` = 1, so a bag
describes itself. The controller-state layouts follow from the controller table: one per
law, its fields being the law's FIELDS.
"""

import dataclasses

from edob_hydraulics.core import laws, observer, plant, trajectory

STAMP_FIELDS = ('sample', 'stamp_sec', 'stamp_nanosec')
# Sample of a valve command that answers no sample: a watchdog's zero command.
STALE_SAMPLE = -1
NANOSECONDS = 1_000_000_000


@dataclasses.dataclass(frozen=True)
class StampedLayout:
    """Fields of a stamped Float64MultiArray topic (after the three stamp fields)."""

    name: str
    fields: tuple

    @property
    def labels(self):
        """Return every label of the layout, stamp fields first."""
        return STAMP_FIELDS + self.fields

    @property
    def size(self):
        """Return the length of ``data``."""
        return len(STAMP_FIELDS) + len(self.fields)


MEASUREMENT = StampedLayout('measurement', plant.MEASUREMENT_FIELDS)
# Before the measurement travelled in one message (version 0.1), the pressures had their own
# topic beside the JointState; the offline evaluation still reads such bags.
CHAMBER_PRESSURES = StampedLayout('chamber_pressures', ('piston_pressure', 'rod_pressure'))
REFERENCE = StampedLayout('reference', trajectory.REFERENCE_FIELDS)
ESTIMATES = StampedLayout('estimates', observer.ESTIMATE_FIELDS)
LOAD_FORCE = StampedLayout('load_force', ('true_load_force',))
SLIDING_VARIABLE = StampedLayout('sliding_variable', ('sliding_variable',))


def law_name(module_name):
    """Return the short name of a law module (``edob_hydraulics.core.laws.arc`` -> ``arc``)."""
    return module_name.rsplit('.', 1)[-1]


def controller_state_layouts():
    """Return ``{law name: StampedLayout}`` of every law of the controller table."""
    layouts = {}
    for entry in laws.CONTROLLERS.values():
        name = law_name(entry.law)
        if name not in layouts:
            layouts[name] = StampedLayout('controller_state',
                                          tuple(laws.law_module(entry).FIELDS))
    return layouts


def controller_state_layout(law):
    """Return the controller-state layout of a law (its name, e.g. ``cascade``)."""
    return controller_state_layouts()[law]


def law_of_labels(labels):
    """Return the name of the law whose controller-state labels are ``labels``, or None."""
    labels = tuple(labels)
    for name, layout in controller_state_layouts().items():
        if layout.labels == labels:
            return name
    return None


def sample_stamp_ns(sample, sample_time):
    """Return the stamp [ns] of sample k in lockstep: k times the sample time, exactly."""
    return int(sample) * int(round(sample_time * NANOSECONDS))


def stamp_to_ns(stamp):
    """Return a builtin_interfaces/Time as integer nanoseconds."""
    return int(stamp.sec) * NANOSECONDS + int(stamp.nanosec)


def split_ns(stamp_ns):
    """Return ``(sec, nanosec)`` of integer nanoseconds."""
    return divmod(int(stamp_ns), NANOSECONDS)
