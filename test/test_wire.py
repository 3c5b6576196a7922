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
msg_adapters.wire: the contract's messages as bytes, checked against rclpy's serialisation.

The bytes the nodes publish must be what rclpy serialises for the same message (as long,
and read back by rclpy as the same message: only the padding bytes may differ, rclpy leaves
them unset), and decoding bytes must give what msg_adapters.codec gives for the message
object, including the reasons a broken message is dropped. No ROS entity is started
(rclpy.serialization only).
"""

import math

import msg_adapters
from msg_adapters import codec, wire
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

LAYOUTS = [msg_adapters.MEASUREMENT, msg_adapters.REFERENCE, msg_adapters.ESTIMATES,
           msg_adapters.SLIDING_VARIABLE, msg_adapters.LOAD_FORCE,
           msg_adapters.controller_state_layout('cascade'),
           msg_adapters.controller_state_layout('arc')]
VALVES = ('servo_valve',)


def values_of(layout, seed=0):
    """Return distinct values for a layout's fields."""
    return np.random.default_rng(seed).normal(size=len(layout.fields)) * 1e5


@pytest.mark.parametrize('layout', LAYOUTS, ids=lambda layout: layout.name)
@pytest.mark.parametrize('sample, stamp_ns', [(0, 0), (12345, 12_345_000_000),
                                              (7, 1_797_200_123_608_655_379)])
def test_stamped_bytes_are_rclpys(layout, sample, stamp_ns):
    values = values_of(layout, sample)
    message = codec.encode_stamped(layout, sample, stamp_ns, values)
    raw = wire.StampedWire(layout).encode(sample, stamp_ns, values)
    assert len(raw) == len(serialize_message(message))
    assert deserialize_message(raw, Float64MultiArray) == message


@pytest.mark.parametrize('layout', LAYOUTS, ids=lambda layout: layout.name)
def test_stamped_bytes_decode_as_the_message(layout):
    values = values_of(layout)
    raw = serialize_message(codec.encode_stamped(layout, 42, 42_000_000, values))
    sample, stamp_ns, decoded = wire.StampedWire(layout).decode(raw)
    assert (sample, stamp_ns) == (42, 42_000_000)
    np.testing.assert_array_equal(decoded, values)


@pytest.mark.parametrize('sample, stamp_ns', [(0, 0), (99, 99_000_000), (-1, 0)])
def test_valve_command_bytes_are_rclpys(sample, stamp_ns):
    message = codec.encode_valve_command(VALVES, [1.25], sample, stamp_ns)
    raw = wire.encode_valve_command(VALVES, [1.25], sample, stamp_ns)
    assert len(raw) == len(serialize_message(message))
    assert deserialize_message(raw, Float64MultiArray) == message
    assert wire.decode_valve_command(raw, VALVES)[:2] == (sample, stamp_ns)


def test_a_plain_command_without_the_sample_dimension():
    """What ``ros2 topic pub`` of a forward_command_controller command sends."""
    raw = serialize_message(Float64MultiArray(data=[0.5]))
    sample, stamp_ns, commands = wire.decode_valve_command(raw, VALVES)
    assert sample is None and stamp_ns is None and list(commands) == [0.5]


def broken(layout):
    """Return ``[(message object, reason)]`` of broken stamped messages."""
    good = codec.encode_stamped(layout, 3, 3_000_000, values_of(layout))

    def changed(index, value):
        message = codec.encode_stamped(layout, 3, 3_000_000, values_of(layout))
        data = list(message.data)
        data[index] = value
        message.data = data
        return message

    relabelled = codec.encode_stamped(layout, 3, 3_000_000, values_of(layout))
    relabelled.layout.dim[-1].label = 'other'
    short = codec.encode_stamped(layout, 3, 3_000_000, values_of(layout))
    short.data = list(short.data)[:-1]
    return [(changed(3, math.nan), 'non_finite'), (changed(0, 2.5), 'bad_stamp'),
            (changed(2, 1.0e9), 'bad_stamp'), (relabelled, 'wrong_layout'),
            (short, 'wrong_length'), (Float64MultiArray(data=list(good.data)), 'wrong_layout')]


@pytest.mark.parametrize('layout', LAYOUTS, ids=lambda layout: layout.name)
def test_broken_bytes_are_dropped_for_the_reason_the_message_would_be(layout):
    for message, reason in broken(layout):
        with pytest.raises(msg_adapters.MessageError) as from_message:
            codec.decode_stamped(message, layout)
        with pytest.raises(msg_adapters.MessageError) as from_bytes:
            wire.StampedWire(layout).decode(serialize_message(message))
        assert from_message.value.reason == from_bytes.value.reason == reason


def test_big_endian_bytes_are_read_too():
    """A peer on a big-endian machine writes CDR_BE; the slow path reads it."""
    layout = msg_adapters.SLIDING_VARIABLE
    header = b'\x00\x00\x00\x00'
    body = bytearray()

    def uint32(value):
        body.extend(bytes((-len(body)) % 4))
        body.extend(value.to_bytes(4, 'big'))

    uint32(len(layout.labels))
    for label in layout.labels:
        uint32(len(label) + 1)
        body.extend(label.encode() + b'\x00')
        uint32(1)
        uint32(1)
    uint32(0)
    uint32(layout.size)
    body.extend(bytes((-len(body)) % 8))
    body.extend(np.array([5.0, 0.0, 5.0e6, 0.125], dtype='>f8').tobytes())
    assert wire.StampedWire(layout).decode(header + bytes(body)) == \
        (5, 5_000_000, pytest.approx([0.125]))


@pytest.mark.parametrize('raw', [b'', b'\x00\x01\x00\x00', b'\x00\x01\x00\x00' + b'\xff' * 40,
                                 b'garbage that is no message at all, not even close'])
def test_garbage_is_undecodable(raw):
    with pytest.raises(msg_adapters.MessageError) as error:
        wire.StampedWire(msg_adapters.MEASUREMENT).decode(raw)
    assert error.value.reason == wire.UNDECODABLE


def test_a_huge_message_is_refused_by_its_size_before_it_is_read():
    huge = Float64MultiArray()
    huge.layout.dim = [MultiArrayDimension(label=f'l{index}', size=1, stride=1)
                       for index in range(20000)]
    raw = serialize_message(huge)
    for decode in (wire.StampedWire(msg_adapters.MEASUREMENT).decode,
                   lambda data: wire.decode_valve_command(data, VALVES)):
        with pytest.raises(msg_adapters.MessageError) as error:
            decode(raw)
        assert error.value.reason == wire.TOO_LARGE
        assert len(str(error.value)) < 100


def test_message_objects_with_huge_layouts_are_dropped_without_reading_the_labels():
    layout = msg_adapters.MEASUREMENT
    message = Float64MultiArray()
    message.layout.dim = [MultiArrayDimension(label='x' * 100, size=1, stride=1)] * 5000
    with pytest.raises(msg_adapters.MessageError) as error:
        codec.decode_stamped(message, layout)
    assert error.value.reason == 'wrong_layout' and len(str(error.value)) < 100


def test_encoding_refuses_what_cannot_be_published():
    sliding = wire.StampedWire(msg_adapters.SLIDING_VARIABLE)
    with pytest.raises(msg_adapters.MessageError, match='non_finite'):
        sliding.encode(1, 1_000_000, [math.inf])
    with pytest.raises(msg_adapters.MessageError, match='wrong_length'):
        sliding.encode(1, 1_000_000, [1.0, 2.0])
    with pytest.raises(msg_adapters.MessageError, match='non_finite'):
        wire.encode_valve_command(VALVES, [math.nan], 1, 1_000_000)


def test_round_trip_through_rclpy_objects():
    layout = msg_adapters.MEASUREMENT
    raw = wire.StampedWire(layout).encode(8, 8_000_000, values_of(layout))
    message = deserialize_message(raw, Float64MultiArray)
    assert codec.decode_stamped(message, layout)[0] == 8


def broken_commands():
    """Return ``[(message object, reason)]`` of broken valve commands."""
    def command(**change):
        message = codec.encode_valve_command(VALVES, [0.5], 4, 4_000_000)
        for name, value in change.items():
            if name == 'data':
                message.data = value
            else:
                index = 0 if name == 'valves' else 1
                message.layout.dim[index].label = value
        return message

    three = command()
    three.layout.dim = list(three.layout.dim) + [MultiArrayDimension(label='x', size=1,
                                                                     stride=1)]
    return [(command(data=[math.nan]), 'non_finite'), (command(data=[0.5, 0.5]), 'wrong_length'),
            (command(valves='other_valve'), 'wrong_layout'),
            (command(sample='sample=4;stamp=0.4'), 'bad_stamp'),
            (command(sample='k=4'), 'bad_stamp'), (three, 'wrong_layout')]


def test_broken_commands_are_dropped_for_the_reason_the_message_would_be():
    commands = wire.ValveCommandWire(VALVES)
    for message, reason in broken_commands():
        with pytest.raises(msg_adapters.MessageError) as from_message:
            codec.decode_valve_command(message, VALVES)
        with pytest.raises(msg_adapters.MessageError) as from_bytes:
            commands.decode(serialize_message(message))
        assert from_message.value.reason == from_bytes.value.reason == reason


@pytest.mark.parametrize('sample, stamp_ns', [(0, 0), (9, 9_000_000), (123456789, 5),
                                              (-1, 0)])
def test_fast_command_decoding_equals_the_message_objects(sample, stamp_ns):
    commands = wire.ValveCommandWire(VALVES)
    raw = commands.encode([-3.25], sample, stamp_ns)
    expected = codec.decode_valve_command(deserialize_message(raw, Float64MultiArray), VALVES)
    decoded = commands.decode(raw)
    assert decoded[:2] == expected[:2]
    np.testing.assert_array_equal(decoded[2], expected[2])


def test_a_loop_node_drops_a_command_without_the_sample_label():
    commands = wire.ValveCommandWire(VALVES)
    plain = serialize_message(Float64MultiArray(data=[10.0]))
    with pytest.raises(msg_adapters.MessageError) as raised:
        commands.decode_sampled(plain)
    assert raised.value.reason == wire.NO_SAMPLE
    sampled = commands.encode([1.5], 7, 7_000_000)
    assert commands.decode_sampled(sampled)[:2] == (7, 7_000_000)


@pytest.mark.parametrize('value', [1e308, -10.5, float(10 + 1e-9)])
def test_a_command_beyond_the_valve_is_out_of_range(value):
    names = ('servo_valve',)
    sender = wire.ValveCommandWire(names)
    raw = sender.encode([value], 7, 7_000_000)
    with pytest.raises(msg_adapters.MessageError) as refused:
        wire.ValveCommandWire(names, max_command=10.0).decode_sampled(raw)
    assert refused.value.reason == wire.OUT_OF_RANGE


def test_a_command_at_the_limit_is_taken():
    names = ('servo_valve',)
    raw = wire.ValveCommandWire(names).encode([-10.0], 7, 7_000_000)
    sample, _, commands = wire.ValveCommandWire(names, max_command=10.0).decode_sampled(raw)
    assert sample == 7 and list(commands) == [-10.0]
