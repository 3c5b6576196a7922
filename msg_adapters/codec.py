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
Encoders and decoders of the contract's messages (the layouts are in ``layouts``).

Decoders work on any object with the message's attributes: rclpy messages and the ones
``rosbags`` deserialises alike, so the nodes and the offline tools share them. They raise
MessageError with a short reason; a caller drops the message and counts the reason.
Encoders import the ROS message classes on first use only, so the offline tools never need
rclpy.

The valve command holds exactly one entry per valve (ros2_control's
forward_command_controller contract). Its sample travels in the layout instead: ``dim[0]``
is the valve axis (label = valve names, size = stride = number of valves) and ``dim[1]`` a
trailing singleton axis labelled ``sample=<k>;stamp=<sec>.<nanosec>``. A watchdog's zero
command has sample STALE_SAMPLE (-1).
"""

import math
import re

from msg_adapters.errors import MessageError
from msg_adapters.layouts import NANOSECONDS, split_ns, stamp_to_ns
import numpy as np

_VALVE_SAMPLE = re.compile(r'^sample=(-?\d+);stamp=(\d+)\.(\d{9})$')


def _float64_multi_array():
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    return Float64MultiArray, MultiArrayDimension


def encode_stamped(layout, sample, stamp_ns, values):
    """
    Return a Float64MultiArray of ``layout`` for one sample.

    Raises
    ------
    MessageError
        ``values`` has the wrong length or a non-finite entry (never published).

    """
    values = [float(value) for value in values]
    if len(values) != len(layout.fields):
        raise MessageError('wrong_length', f'{layout.name} needs {len(layout.fields)} values')
    if not all(math.isfinite(value) for value in values):
        raise MessageError('non_finite', f'{layout.name} holds a non-finite value')
    array_type, dimension_type = _float64_multi_array()
    message = array_type()
    message.layout.dim = [dimension_type(label=label, size=1, stride=1)
                          for label in layout.labels]
    sec, nanosec = split_ns(stamp_ns)
    message.data = [float(sample), float(sec), float(nanosec)] + values
    return message


def decode_stamped(message, layout):
    """
    Return ``(sample, stamp_ns, values)`` of a stamped Float64MultiArray.

    Raises
    ------
    MessageError
        Wrong labels or length, a non-finite value, or a stamp that is not an integer.

    """
    dims = message.layout.dim
    if len(dims) != layout.size:   # before reading any label: a huge layout is cheap to drop
        raise MessageError('wrong_layout', f'{layout.name} has {len(dims)} labels, expected '
                                           f'{layout.size}')
    labels = tuple(dim.label for dim in dims)
    if labels != layout.labels:
        raise MessageError('wrong_layout', f'{layout.name} labels ' + _shown(labels))
    return check_stamped_data(np.asarray(message.data, dtype=float), layout)


def _shown(labels, limit=120):
    """Return labels as text, cut to ``limit`` characters (a drop log stays one short line)."""
    text = ','.join(labels)
    return text if len(text) <= limit else text[:limit] + '...'


def check_stamped_data(data, layout):
    """
    Return ``(sample, stamp_ns, values)`` of a stamped array's data, checked.

    Raises
    ------
    MessageError
        Wrong length, a non-finite value, or a sample or stamp that is not a whole number
        (or negative, or nanoseconds of 1e9 and more).

    """
    if data.size != layout.size:
        raise MessageError('wrong_length', f'{layout.name} has {data.size} values, '
                                           f'expected {layout.size}')
    if not np.all(np.isfinite(data)):
        raise MessageError('non_finite', f'{layout.name} holds a non-finite value')
    head = data[:3]
    if np.any(head != np.round(head)) or head[0] < 0 or head[1] < 0 or not (
            0 <= head[2] < NANOSECONDS):
        raise MessageError('bad_stamp', f'{layout.name} sample or stamp is not valid')
    sample = int(head[0])
    stamp_ns = int(head[1]) * NANOSECONDS + int(head[2])
    return sample, stamp_ns, data[3:]


def encode_joint_state(joint_name, stamp_ns, position, velocity, driving_force):
    """Return the rod's JointState for one sample."""
    from sensor_msgs.msg import JointState
    message = JointState()
    message.header.stamp.sec, message.header.stamp.nanosec = split_ns(stamp_ns)
    message.name = [joint_name]
    message.position = [float(position)]
    message.velocity = [float(velocity)]
    message.effort = [float(driving_force)]
    return message


def decode_joint_state(message, joint_name):
    """
    Return ``(stamp_ns, position, velocity, driving_force)`` of the rod's JointState.

    Raises
    ------
    MessageError
        No joint ``joint_name``, arrays shorter than ``name``, a non-finite value, or
        ``bad_stamp``: negative seconds or nanoseconds >= 1e9 (no sample has such a stamp,
        and the half would wait for a partner that never comes).

    """
    names = list(message.name)
    if joint_name not in names:
        raise MessageError('wrong_joint', f'no joint {joint_name!r} in {names}')
    index = names.index(joint_name)
    values = []
    for field in ('position', 'velocity', 'effort'):
        array = getattr(message, field)
        if len(array) != len(names):
            raise MessageError('wrong_length', f'JointState {field} has {len(array)} '
                                               f'entries for {len(names)} names')
        values.append(float(array[index]))
    if not all(math.isfinite(value) for value in values):
        raise MessageError('non_finite', 'JointState holds a non-finite value')
    stamp = message.header.stamp
    if stamp.sec < 0 or not 0 <= stamp.nanosec < NANOSECONDS:
        raise MessageError('bad_stamp', f'JointState stamp {stamp.sec}.{stamp.nanosec} is '
                                        'not a sample stamp')
    return (stamp_to_ns(stamp),) + tuple(values)


def checked_commands(valve_names, commands):
    """
    Return the valve commands as floats, one per valve, all finite.

    Raises
    ------
    MessageError
        Not one entry per valve, or a non-finite entry (never published).

    """
    commands = [float(command) for command in commands]
    if len(commands) != len(valve_names):
        raise MessageError('wrong_length', f'{len(commands)} commands for '
                                           f'{len(valve_names)} valves')
    if not all(math.isfinite(command) for command in commands):
        raise MessageError('non_finite', 'valve command is not finite')
    return commands


def encode_valve_command(valve_names, commands, sample, stamp_ns):
    """Return the valve command: one entry per valve, the sample in the layout."""
    commands = checked_commands(valve_names, commands)
    array_type, dimension_type = _float64_multi_array()
    message = array_type()
    sec, nanosec = split_ns(stamp_ns)
    message.layout.dim = [
        dimension_type(label=','.join(valve_names), size=len(valve_names),
                       stride=len(valve_names)),
        dimension_type(label=f'sample={int(sample)};stamp={sec}.{nanosec:09d}', size=1,
                       stride=1),
    ]
    message.data = commands
    return message


def decode_valve_command(message, valve_names):
    """
    Return ``(sample, stamp_ns, commands)`` of a valve command.

    A command without the sample dimension (a plain forward_command_controller message, for
    example from ``ros2 topic pub``) decodes with sample and stamp ``None``.

    Raises
    ------
    MessageError
        Not one finite entry per valve, a valve axis that names other valves, more than the
        two dimensions, or a malformed sample label.

    """
    dims = message.layout.dim
    if len(dims) > 2:
        raise MessageError('wrong_layout', f'valve command has {len(dims)} dimensions')
    commands = np.asarray(message.data, dtype=float)
    if commands.size != len(valve_names):
        raise MessageError('wrong_length', f'{commands.size} commands for '
                                           f'{len(valve_names)} valves')
    if not np.all(np.isfinite(commands)):
        raise MessageError('non_finite', 'valve command is not finite')
    if dims and dims[0].label != ','.join(valve_names):
        raise MessageError('wrong_layout', 'valve command for valves ' + _shown([dims[0].label]))
    if len(dims) < 2:
        return None, None, commands
    match = _VALVE_SAMPLE.match(dims[1].label)
    if match is None:
        raise MessageError('bad_stamp', 'valve command sample label ' + _shown([dims[1].label]))
    sample = int(match.group(1))
    stamp_ns = int(match.group(2)) * NANOSECONDS + int(match.group(3))
    return sample, stamp_ns, commands
