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
One CDR codec: msg_adapters.wire's, used by the nodes and by the bags.

The bag writer's fast path builds its bytes with msg_adapters.wire, and its bytes must stay
those of rosbags' ``serialize_cdr`` (what the slow path writes) and of rclpy's
``serialize_message`` for the same std_msgs/Float64MultiArray and sensor_msgs/JointState
(byte for byte but the alignment padding, which rclpy leaves unset and we zero).
The bag reader walks its templates with wire's cursor, which says where bytes end short.
No ROS entity is started (rclpy.serialization only).
"""

from builtin_interfaces.msg import Time
from edob_hydraulics.bag import decode, writer
import msg_adapters
from msg_adapters import wire
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout

STAMPS = [(0, 0), (12345, 12_345_000_000), (7, 1_797_200_123_608_655_379)]
LABELS = msg_adapters.MEASUREMENT.labels


class _PaddingCursor(wire.CdrCursor):
    """A cursor that notes the alignment padding it skips."""

    def __init__(self, raw):
        super().__init__(raw)
        self.padding = set()

    def align(self, size):
        start = self.pos
        super().align(size)
        self.padding.update(range(start, self.pos))


def padding_of(raw, joint_state=False):
    """Return the indices of the alignment padding of a Float64MultiArray or JointState."""
    cursor = _PaddingCursor(raw)
    if joint_state:
        cursor.uint32()
        cursor.uint32()
        cursor.string()
        for _ in range(cursor.uint32()):
            cursor.string()
        for _ in range(3):
            cursor.float64_sequence()
    else:
        for _ in range(cursor.uint32()):
            cursor.string()
            cursor.uint32()
            cursor.uint32()
        cursor.uint32()
        cursor.float64_sequence()
    assert cursor.pos == len(raw)
    return cursor.padding


def same_as_rclpys(raw, rclpys, joint_state=False):
    """
    Return True when ``raw`` is rclpy's bytes but for the padding, which ``raw`` zeroes.

    rclpy leaves the alignment padding unset (whatever its buffer held), so those bytes may
    differ; rosbags, and the package, write zeros there.
    """
    padding = padding_of(raw, joint_state)
    differ = {index for index, (ours, theirs) in enumerate(zip(raw, rclpys)) if ours != theirs}
    return (len(raw) == len(rclpys) and differ <= padding
            and all(raw[index] == 0 for index in padding))


def rclpy_array(dims, data):
    """Return rclpy's bytes of a Float64MultiArray."""
    layout = MultiArrayLayout(dim=[MultiArrayDimension(label=label, size=size, stride=stride)
                                   for label, size, stride in dims], data_offset=0)
    return serialize_message(Float64MultiArray(layout=layout, data=[float(v) for v in data]))


def rclpy_joint_state(stamp_ns, values, name='rod'):
    """Return rclpy's bytes of a one-joint JointState."""
    sec, nanosec = msg_adapters.split_ns(stamp_ns)
    message = JointState(header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=''),
                         name=[name], position=[values[0]], velocity=[values[1]],
                         effort=[values[2]])
    return serialize_message(message)


@pytest.mark.parametrize('sample, stamp_ns', STAMPS)
def test_the_bag_writers_stamped_bytes_are_rclpys_and_rosbags(sample, stamp_ns):
    values = list(np.random.default_rng(sample).normal(size=len(LABELS) - 3) * 1e5)
    raw = writer.fast_raw('stamped', sample, stamp_ns, values, labels=LABELS)
    sec, nanosec = msg_adapters.split_ns(stamp_ns)
    expected = rclpy_array([(label, 1, 1) for label in LABELS],
                           [sample, sec, nanosec] + values)
    assert same_as_rclpys(raw, expected)
    assert raw == writer.serialize(writer.stamped_message(LABELS, sample, stamp_ns, values))


@pytest.mark.parametrize('sample, stamp_ns', STAMPS)
@pytest.mark.parametrize('valves', [('servo_valve',), ('a', 'bb')])
def test_the_bag_writers_valve_bytes_are_rclpys_and_rosbags(sample, stamp_ns, valves):
    commands = [1.25 * (index + 1) for index in range(len(valves))]
    raw = writer.fast_raw('valve', sample, stamp_ns, commands, valve_names=valves)
    sec, nanosec = msg_adapters.split_ns(stamp_ns)
    dims = [(','.join(valves), len(valves), len(valves)),
            (f'sample={sample};stamp={sec}.{nanosec:09d}', 1, 1)]
    assert same_as_rclpys(raw, rclpy_array(dims, commands))
    assert raw == writer.serialize(writer.valve_message(sample, stamp_ns, commands, valves))
    assert raw == writer.encode_array(dims, commands) == wire.array_bytes(dims, commands)


@pytest.mark.parametrize('sample, stamp_ns', STAMPS)
@pytest.mark.parametrize('joint', ['rod', 'piston_rod_joint'])
def test_the_bag_writers_joint_state_bytes_are_rclpys_and_rosbags(sample, stamp_ns, joint):
    values = [0.1 + sample, -2.5, 3.0e5]
    raw = writer.fast_raw('joint_state', sample, stamp_ns, values, joint_name=joint)
    assert same_as_rclpys(raw, rclpy_joint_state(stamp_ns, values, joint), joint_state=True)
    assert raw == writer.serialize(writer.joint_state_message(stamp_ns, *values,
                                                              names=(joint,)))


def test_a_joint_state_of_several_joints_is_rosbags():
    names = ('a', 'bcd', 'efghijk')
    values = np.arange(9.0).reshape(3, 3)
    raw = wire.JointStateWire(names, frame_id='base').pack(3, 4, *values)
    message = writer.joint_state_message(0, 0.0, 0.0, 0.0, names=names, frame_id='base',
                                         stamp=(3, 4))
    message.position, message.velocity, message.effort = values
    assert raw == writer.serialize(message)


def test_values_a_node_refuses_are_still_written_to_a_bag():
    # The reader's tests need bags of non-finite values: the writer's path does not check.
    raw = writer.fast_raw('valve', 3, 5, [float('nan')])
    assert raw == writer.serialize(writer.valve_message(3, 5, [float('nan')]))
    with pytest.raises(msg_adapters.MessageError):
        wire.ValveCommandWire(('servo_valve',)).encode([float('nan')], 3, 5)


def test_the_cursor_reads_what_the_writer_wrote():
    out = wire.CdrWriter()
    out.uint32(7)
    out.string('label')
    start = out.float64_sequence([1.5, 2.5])
    raw = out.getvalue()
    cursor = wire.CdrCursor(raw)
    assert cursor.uint32() == 7
    begin, end = cursor.string()
    assert raw[begin:end] == b'label' and raw[end] == 0
    assert cursor.float64_sequence() == (start, 2) and cursor.pos == len(raw)
    for cut in (len(raw) - 1, start, 10):
        cursor = wire.CdrCursor(raw[:cut])
        with pytest.raises(wire.CdrError):
            cursor.uint32()
            cursor.string()
            cursor.float64_sequence()


def test_the_cursor_reads_big_endian_too():
    raw = b'\x00\x00\x00\x00' + (3).to_bytes(4, 'big')
    assert wire.CdrCursor(raw, wire.byte_order(raw)).uint32() == 3
    assert wire.byte_order(wire.LITTLE_ENDIAN_HEADER) == '<'


@pytest.mark.parametrize('cut, detail', [
    (21, 'ends inside a field'),
    (17, 'a label runs beyond the message'),
])
def test_parse_array_says_where_bytes_end_short(cut, detail):
    raw = wire.array_bytes([('sample', 1, 1), ('x', 1, 1)], [1.0, 2.0])
    with pytest.raises(msg_adapters.MessageError, match=detail) as caught:
        wire.parse_array(raw[:cut], 4096)
    assert caught.value.reason == wire.UNDECODABLE


def test_parse_array_refuses_data_beyond_the_message():
    raw = wire.array_bytes([('x', 1, 1)], [1.0, 2.0])
    with pytest.raises(msg_adapters.MessageError, match='the data run beyond the message'):
        wire.parse_array(raw[:-1], 4096)
    with pytest.raises(msg_adapters.MessageError, match='a label is not UTF-8'):
        wire.parse_array(raw.replace(b'x\x00', b'\xff\x00'), 4096)


def test_the_bag_decoder_plans_with_wires_cursor():
    raw = writer.fast_raw('stamped', 4, 9, [1.0, 2.0], labels=LABELS[:5])
    plan = decode._float64_multi_array_plan(raw)
    assert plan.values == [(len(raw) - 40, 5)]
    with pytest.raises(wire.CdrError):
        decode._float64_multi_array_plan(raw[:len(raw) - 8])
    joint = writer.fast_raw('joint_state', 0, 1_000_000_007, [1.0, 2.0, 3.0])
    plan = decode._joint_state_plan(joint, 0)
    assert [joint[offset:offset + 8] for offset, _ in plan.values] == [
        np.float64(value).tobytes() for value in (1.0, 2.0, 3.0)]
