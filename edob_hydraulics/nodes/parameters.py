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
Node parameters: descriptors from the schema, and the snapshot swap of the sample loop.

As ros2_controllers with generate_parameter_library do it: structure and safety-relevant
values are read-only, gains are tunable, and the sample loop reads one immutable snapshot
per sample. A change is validated in the on-set callback (the reason names the parameter)
and applied in the post-set callback by building a new snapshot; the next sample takes it,
so several parameters set in one call (or atomically) apply together.

SnapshotSwap is plain Python (tested without ROS); ``descriptor`` builds the
rcl_interfaces message ``ros2 param describe`` shows.
"""

from edob_hydraulics.core import config
from edob_hydraulics.core.errors import ParameterError, TrajectoryError
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)

# The schema's types as rcl_interfaces/ParameterType values.
ROS_TYPES = {'double': ParameterType.PARAMETER_DOUBLE, 'integer': ParameterType.PARAMETER_INTEGER,
             'bool': ParameterType.PARAMETER_BOOL, 'string': ParameterType.PARAMETER_STRING,
             'string_array': ParameterType.PARAMETER_STRING_ARRAY}


def descriptor(spec):
    """Return the rcl_interfaces ParameterDescriptor of a schema entry."""
    result = ParameterDescriptor(name=spec.name, type=ROS_TYPES[spec.type],
                                 description=spec.describe(), read_only=spec.read_only)
    if spec.range and spec.type == 'double':
        result.floating_point_range = [FloatingPointRange(
            from_value=float(spec.range[0]), to_value=float(spec.range[1]), step=0.0)]
    elif spec.range and spec.type == 'integer':
        result.integer_range = [IntegerRange(
            from_value=int(spec.range[0]), to_value=int(spec.range[1]), step=1)]
    if spec.choices:
        result.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    return result


def as_value(spec, value):
    """Return a parameter value as the package holds it (string arrays as tuples)."""
    if spec.type == 'string_array' and value is not None:
        return tuple(value)
    return value


class SnapshotSwap:
    """
    The current parameter values of a node and the snapshot its sample loop reads.

    Parameters
    ----------
    specs : dict
        ``{name: ParameterSpec}`` the node declares.
    values : dict
        ``{name: value}`` of every spec, already validated.
    build : callable
        ``build(values)`` returns the immutable snapshot; it raises ParameterError or
        TrajectoryError for values that are valid alone but not together.

    """

    def __init__(self, specs, values, build):
        self.specs = specs
        self.build = build
        config.check_consistency(values)
        self.values = dict(values)
        self.snapshot = build(dict(values))

    def validate(self, changes):
        """
        Return None if ``changes`` (``{name: value}``) may be applied, else the reason.

        Names the node does not declare are left to rclpy (``use_sim_time``, ...). The
        reason names the parameter and never holds the contents of a file.
        """
        candidate = dict(self.values)
        try:
            for name, value in changes.items():
                spec = self.specs.get(name)
                if spec is None:
                    continue
                candidate[name] = as_value(spec, config.check_value(
                    spec, list(value) if spec.type == 'string_array' else value))
            config.check_consistency(candidate)
            self.build(candidate)
        except (ParameterError, TrajectoryError) as error:
            return str(error)
        return None

    def apply(self, changes):
        """Build the snapshot of ``changes`` (validated before) and swap it in at once."""
        values = dict(self.values)
        for name, value in changes.items():
            spec = self.specs.get(name)
            if spec is not None:
                values[name] = as_value(spec, value)
        snapshot = self.build(values)
        self.values = values
        self.snapshot = snapshot   # one assignment: the next sample sees every change at once
