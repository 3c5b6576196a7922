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
The topic contract as a bag holds it: which topics, of which type, carrying which signals.

The README's "Topic contract" says what each topic carries; this module says how a bag's
topics map to the signals of a RunData (``core.rundata``), for the reader and the writer
alike, so both use one name per signal.

A sample's measurement comes in one of two forms (MEASUREMENT_FORMS):

- the measurement topic (``topics.measurement``): x1, x2, P1, P2 and Ps in one stamped
  message, what the loop reads. The rod's JointState is recorded beside it for the standard
  tools; its effort is the driving force where the bag has it;
- in bags recorded before that topic (package version 0.1) the rod's JointState (x1, x2 and
  the driving force) and the chamber pressures (P1, P2) on a topic of their own; such a bag
  has no supply pressure.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Collection, Mapping, Sequence

from edob_hydraulics.core import config
import msg_adapters

JOINT_STATE = 'sensor_msgs/msg/JointState'
FLOAT64_MULTI_ARRAY = 'std_msgs/msg/Float64MultiArray'
DIAGNOSTICS_TOPIC = '/diagnostics'
DIAGNOSTICS_MSGTYPE = 'diagnostic_msgs/msg/DiagnosticArray'
REALTIME_STATUS = 'plant_sim: realtime'
REALTIME_KEYS = ('samples', 'deadline_misses', 'deadline_miss_percent', 'latency_p50_ms',
                 'latency_p99_ms', 'latency_max_ms')

# Topic keys are the ``topics.*`` parameter names.
TOPIC_KEYS = ('measurement', 'joint_states', 'chamber_pressures', 'valve_command',
              'reference', 'estimates', 'controller_state', 'sliding_variable', 'load_force')
MEASUREMENT_KEY = 'measurement'
JOINT_STATES_KEY = 'joint_states'
OLDER_MEASUREMENT_KEYS = ('joint_states', 'chamber_pressures')   # version 0.1 bags
# The topics one form of the measurement needs, the current form first.
MEASUREMENT_FORMS = ((MEASUREMENT_KEY,), OLDER_MEASUREMENT_KEYS)
REQUIRED_KEYS = ('reference',)     # besides a measurement form and a valve command
VALVE_KEYS = ('valve_command', 'controller_state')   # one of the two must give the command
OPTIONAL_KEYS = ('estimates', 'sliding_variable', 'load_force')
MSGTYPES = {key: JOINT_STATE if key == JOINT_STATES_KEY else FLOAT64_MULTI_ARRAY
            for key in TOPIC_KEYS}
STAMPED_LAYOUTS = {
    'measurement': msg_adapters.MEASUREMENT,
    'chamber_pressures': msg_adapters.CHAMBER_PRESSURES,
    'reference': msg_adapters.REFERENCE,
    'estimates': msg_adapters.ESTIMATES,
    'sliding_variable': msg_adapters.SLIDING_VARIABLE,
    'load_force': msg_adapters.LOAD_FORCE,
}

# The RunData signals of the JointState's position, velocity and effort of the rod.
JOINT_SIGNALS = ('rod_position', 'rod_velocity', 'driving_force')
DRIVING_FORCE = 'driving_force'
SUPPLY_PRESSURE = 'supply_pressure'   # on the measurement topic only
REFERENCE_PREFIX = 'reference_'
VALVE_SIGNAL = 'valve_command'
# Controller-state fields that do not join as signals: the valve command comes from its own
# topic where recorded, and the tracking error is always x1 - xd of the recorded topics.
DERIVED_STATE_FIELDS = ('valve_command', 'tracking_error')


def topic_signals(key: str, fields: Sequence[str] | None = None) -> tuple[str, ...]:
    """
    Return the RunData signal names of topic ``key``'s value fields, in field order.

    Parameters
    ----------
    key : str
        A topic key of TOPIC_KEYS other than ``valve_command`` (one signal, VALVE_SIGNAL) and
        ``controller_state`` (its fields are the law's signal names).
    fields : sequence of str, optional
        The decoded fields; the layout's by default.

    """
    if key == JOINT_STATES_KEY:
        return JOINT_SIGNALS
    fields = STAMPED_LAYOUTS[key].fields if fields is None else fields
    if key == 'reference':
        return tuple(REFERENCE_PREFIX + field for field in fields)
    return tuple(fields)


def measurement_form(keys: Collection[str]) -> tuple[str, ...] | None:
    """
    Return the measurement form (a tuple of MEASUREMENT_FORMS) that ``keys`` hold, or None.

    The measurement topic wins where a bag has both forms.
    """
    for form in MEASUREMENT_FORMS:
        if all(key in keys for key in form):
            return form
    return None


def measurement_requirement(name: Callable[[str], str]) -> str:
    """
    Return how an error names the measurement a bag lacks, in both forms.

    ``name(key)`` gives the text of one topic (its name, and why it is not usable).
    """
    older = ' and '.join(name(key) for key in OLDER_MEASUREMENT_KEYS)
    return f'{name(MEASUREMENT_KEY)} (or the older {older})'


@dataclasses.dataclass(frozen=True)
class Contract:
    """
    The names a bag's topics go by (params ``topics.*``, ``joint_name``, ``valve_names``).

    Attributes
    ----------
    topics : dict
        ``{topic key: topic name}`` for every key of TOPIC_KEYS.
    joint_name : str
        The rod's joint in JointState.
    valve_names : tuple
        The valves of the valve command.

    """

    topics: dict[str, str]
    joint_name: str
    valve_names: tuple[str, ...]

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> Contract:
        """Return the contract of flat validated parameters (config.load_parameters)."""
        return cls(topics={key: values[f'topics.{key}'] for key in TOPIC_KEYS},
                   joint_name=values['joint_name'], valve_names=tuple(values['valve_names']))


_DEFAULT: list[Contract] = []


def default_contract() -> Contract:
    """Return the contract of the package's params file (read once)."""
    if not _DEFAULT:
        _DEFAULT.append(Contract.from_parameters(config.load_parameters()))
    return _DEFAULT[0]
