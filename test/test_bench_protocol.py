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
The bench protocol and its UDP transport: round trips, every refusal, sequences, scaling.

Also checks that the worked examples of docs/BENCH_PROTOCOL.md are what the code encodes.
"""

import math
import pathlib
import re
import struct
import zlib

from edob_hydraulics.bench import protocol
from edob_hydraulics.bench.transport import Transport, TransportError, UdpTransport
import pytest

DOC = pathlib.Path(__file__).resolve().parents[1] / 'docs' / 'BENCH_PROTOCOL.md'
LOCALHOST = '127.0.0.1'
TIMEOUT = 2.0   # [s] only so that a broken test cannot hang


def measurement(sequence=7, **changes):
    fields = {'sequence': sequence, 'device_time_ns': 123_456_789_012, 'status': 0b101,
              'command_echo': 6, 'counts': (0, 65535, -1, 2 ** 31 - 1)}
    fields.update(changes)
    return protocol.encode_measurement(**fields)


def command(sequence=7, voltage=-3.25, enable=True, echo=6):
    return protocol.encode_command(sequence, echo, voltage, enable)


def with_crc(body):
    return body + struct.pack('<I', zlib.crc32(body))


# -- round trips ------------------------------------------------------------------------------

def test_sizes_are_those_of_the_table():
    assert protocol.MEASUREMENT_SIZE == 48
    assert protocol.COMMAND_SIZE == 24
    assert len(measurement()) == 48
    assert len(command()) == 24


def test_measurement_round_trip():
    decoded = protocol.decode_measurement(measurement())
    assert decoded == protocol.Measurement(7, 123_456_789_012, 0b101, 6,
                                           (0, 65535, -1, 2 ** 31 - 1))


@pytest.mark.parametrize('voltage, enable', [(0.0, False), (-10.0, True), (10.0, True),
                                             (2.5, True), (-3.25, False)])
def test_command_round_trip(voltage, enable):
    decoded = protocol.decode_command(command(9, voltage, enable, echo=8))
    assert decoded == protocol.Command(9, 8, voltage, enable)


def test_sequences_are_taken_modulo_two_to_the_32():
    assert protocol.decode_measurement(measurement(2 ** 32 + 5)).sequence == 5
    assert protocol.decode_command(command(2 ** 32 + 3, echo=-1)).measurement_echo == 2 ** 32 - 1


def test_layout_is_little_endian_at_the_documented_offsets():
    packet = measurement(0x01020304)
    assert packet[:4] == b'EDBM'
    assert packet[4:6] == b'\x01\x00'
    assert packet[6:8] == b'\x04\x00'
    assert packet[8:12] == b'\x04\x03\x02\x01'
    assert struct.unpack_from('<I', packet, 44)[0] == zlib.crc32(packet[:44])
    packet = command(voltage=2.5)
    assert packet[:4] == b'EDBC'
    assert packet[6:8] == b'\x01\x00'
    assert struct.unpack_from('<f', packet, 16)[0] == 2.5
    assert struct.unpack_from('<I', packet, 20)[0] == zlib.crc32(packet[:20])


def test_crc_is_that_of_ieee_802_3():
    assert zlib.crc32(b'123456789') == 0xCBF43926   # the check value the doc gives


def test_status_names():
    status = protocol.STATUS_VALVE_ENABLED | protocol.STATUS_PRESSURE_LIMIT
    assert protocol.status_names(status) == ['valve_enabled', 'pressure_limit']
    assert protocol.status_names(0) == []


# -- refusals ---------------------------------------------------------------------------------

def _refused(decode, data):
    with pytest.raises(protocol.ProtocolError) as raised:
        decode(data)
    return raised.value.reason


def _flip(packet, offset):
    data = bytearray(packet)
    data[offset] ^= 0x01
    return bytes(data)


MEASUREMENT_CASES = {
    'empty': (b'', protocol.WRONG_SIZE),
    'short': (measurement()[:-1], protocol.WRONG_SIZE),
    'long': (measurement() + b'\x00', protocol.WRONG_SIZE),
    'a command': (command(), protocol.WRONG_SIZE),
    'foreign magic': (with_crc(b'XXXX' + measurement()[4:-4]), protocol.WRONG_MAGIC),
    'the command magic': (with_crc(b'EDBC' + measurement()[4:-4]), protocol.WRONG_MAGIC),
    'version 2': (with_crc(measurement()[:4] + b'\x02\x00' + measurement()[6:-4]),
                  protocol.WRONG_VERSION),
    'three channels': (with_crc(measurement()[:6] + b'\x03\x00' + measurement()[8:-4]),
                       protocol.WRONG_CHANNELS),
    'a flipped bit': (_flip(measurement(), 30), protocol.BAD_CRC),
    'a flipped crc': (_flip(measurement(), 45), protocol.BAD_CRC),
}


@pytest.mark.parametrize('data, reason', MEASUREMENT_CASES.values(), ids=MEASUREMENT_CASES)
def test_bad_measurements_are_refused_by_reason(data, reason):
    assert _refused(protocol.decode_measurement, data) == reason


def _command_body(voltage):
    return struct.pack('<4sHHIIf', b'EDBC', 1, 1, 7, 6, voltage)


COMMAND_CASES = {
    'empty': (b'', protocol.WRONG_SIZE),
    'short': (command()[:23], protocol.WRONG_SIZE),
    'long': (command() + b'\x00' * 8, protocol.WRONG_SIZE),
    'a measurement': (measurement(), protocol.WRONG_SIZE),
    'foreign magic': (with_crc(b'ABCD' + command()[4:-4]), protocol.WRONG_MAGIC),
    'version 0': (with_crc(command()[:4] + b'\x00\x00' + command()[6:-4]),
                  protocol.WRONG_VERSION),
    'a flipped bit': (_flip(command(), 17), protocol.BAD_CRC),
    'NaN': (with_crc(_command_body(math.nan)), protocol.BAD_VOLTAGE),
    'infinite': (with_crc(_command_body(-math.inf)), protocol.BAD_VOLTAGE),
    'beyond 10 V': (with_crc(_command_body(10.5)), protocol.BAD_VOLTAGE),
}


@pytest.mark.parametrize('data, reason', COMMAND_CASES.values(), ids=COMMAND_CASES)
def test_bad_commands_are_refused_by_reason(data, reason):
    assert _refused(protocol.decode_command, data) == reason


@pytest.mark.parametrize('voltage', [math.nan, math.inf, 10.001, -11.0])
def test_a_bad_voltage_is_not_encoded(voltage):
    with pytest.raises(protocol.ProtocolError, match=protocol.BAD_VOLTAGE):
        protocol.encode_command(1, 1, voltage, True)


# -- sequences --------------------------------------------------------------------------------

def test_sequence_tracker_counts_gaps_and_refuses_replays():
    tracker = protocol.SequenceTracker()
    assert tracker.take(10) == 0
    assert tracker.take(11) == 0
    assert tracker.take(15) == 3
    assert (tracker.lost, tracker.gaps) == (3, 1)
    for replayed in (15, 14, 11):
        with pytest.raises(protocol.ProtocolError) as raised:
            tracker.take(replayed)
        assert raised.value.reason == protocol.REPLAYED
    assert tracker.last == 15
    assert tracker.take(16) == 0
    assert (tracker.lost, tracker.gaps) == (3, 1)


@pytest.mark.parametrize('last, sequence, lost', [
    (2 ** 32 - 1, 0, 0), (2 ** 32 - 2, 1, 2), (2 ** 32 - 1, 9, 9)])
def test_sequence_wraps_at_two_to_the_32(last, sequence, lost):
    tracker = protocol.SequenceTracker()
    tracker.take(last)
    assert tracker.take(sequence) == lost
    with pytest.raises(protocol.ProtocolError):
        tracker.take(last)   # behind again, across the wrap


def test_serial_arithmetic():
    assert protocol.sequence_ahead(0, 2 ** 32 - 1) == 1
    assert protocol.sequence_ahead(2 ** 32 - 1, 0) == -1
    assert protocol.sequence_ahead(5, 5) == 0


def test_reset_starts_a_new_stream():
    tracker = protocol.SequenceTracker()
    tracker.take(1000)
    tracker.reset()
    assert tracker.take(3) == 0


# -- scaling ----------------------------------------------------------------------------------

@pytest.mark.parametrize('low, high, bits, signed', [
    (0.0, 0.7, 16, False), (0.0, 3.5e7, 16, False), (-10.0, 10.0, 16, True),
    (-0.01, 0.71, 12, False)])
def test_channel_scale_round_trip_within_half_a_count(low, high, bits, signed):
    scale = protocol.full_scale(low, high, bits, signed)
    assert scale.high - scale.low == 2 ** bits - 1
    assert scale.to_si(scale.low) == pytest.approx(low)
    assert scale.to_si(scale.high) == pytest.approx(high)
    for value in [low + (high - low) * k / 997 for k in range(998)]:
        counts = scale.to_counts(value)
        assert scale.in_range(counts)
        assert abs(scale.to_si(counts) - value) <= 0.5 * scale.scale * (1 + 1e-9)


def test_channel_scale_holds_beyond_the_range():
    scale = protocol.full_scale(0.0, 0.7, 16)
    assert scale.to_counts(-1.0) == 0
    assert scale.to_counts(2.0) == 65535
    assert not scale.in_range(-1)
    assert not scale.in_range(65536)


# -- the document's examples ------------------------------------------------------------------

def _doc_example(kind):
    text = DOC.read_text(encoding='utf-8')
    found = re.search(r'<!-- example: ' + kind + r' (?P<fields>[^>]*) -->\s*```text\n'
                      r'(?P<hex>[0-9a-f \n]+)```', text)
    assert found, f'no {kind} example in {DOC.name}'
    fields = dict(item.split('=') for item in found['fields'].split())
    return fields, bytes.fromhex(found['hex'].replace('\n', ' '))


def test_the_documented_measurement_example_is_what_the_code_encodes():
    fields, example = _doc_example('measurement')
    encoded = protocol.encode_measurement(
        int(fields['sequence']), int(fields['device_time_ns']), int(fields['status']),
        int(fields['command_echo']), tuple(int(c) for c in fields['counts'].split(',')))
    assert example == encoded
    assert protocol.decode_measurement(example).sequence == int(fields['sequence'])


def test_the_documented_command_example_is_what_the_code_encodes():
    fields, example = _doc_example('command')
    encoded = protocol.encode_command(int(fields['sequence']), int(fields['measurement_echo']),
                                      float(fields['voltage']), bool(int(fields['enable'])))
    assert example == encoded
    assert protocol.decode_command(example).voltage == float(fields['voltage'])


def test_the_document_lists_every_status_flag_and_drop_reason():
    text = DOC.read_text(encoding='utf-8')
    for name in protocol.STATUS_NAMES.values():
        assert f'`{name}`' in text
    for reason in (protocol.WRONG_SIZE, protocol.WRONG_MAGIC, protocol.WRONG_VERSION,
                   protocol.WRONG_CHANNELS, protocol.BAD_CRC, protocol.BAD_VOLTAGE,
                   protocol.REPLAYED, 'foreign'):
        assert f'`{reason}`' in text


# -- transport --------------------------------------------------------------------------------

@pytest.fixture
def pair():
    """Two UDP transports on localhost, each the other's peer."""
    first = UdpTransport((LOCALHOST, 0), (LOCALHOST, 9))
    second = UdpTransport((LOCALHOST, 0), (LOCALHOST, 9))
    first.open()
    second.open()
    first.remote, second.remote = second.address, first.address
    first.accept_from, second.accept_from = second.address, first.address
    yield first, second
    first.close()
    second.close()


def test_udp_carries_packets_both_ways(pair):
    first, second = pair
    first.send(command())
    packet, sender = second.receive(TIMEOUT)
    assert protocol.decode_command(packet) == protocol.decode_command(command())
    assert sender == first.address
    second.send(measurement())
    assert first.receive(TIMEOUT)[0] == measurement()


def test_receive_times_out_and_polls(pair):
    first, _ = pair
    assert first.receive(0.01) is None
    assert first.receive(0.0) is None


def test_foreign_senders_are_counted_and_skipped(pair):
    first, second = pair
    with UdpTransport((LOCALHOST, 0), first.address) as stranger:
        stranger.send(command(1))
        stranger.send(command(2))
        second.send(command(3))
        packet, _ = first.receive(TIMEOUT)
    assert protocol.decode_command(packet).sequence == 3
    assert first.foreign == 2


def test_a_long_datagram_arrives_and_is_refused_by_size(pair):
    first, second = pair
    second.send(b'\x00' * 4000)
    packet, _ = first.receive(TIMEOUT)
    assert len(packet) == UdpTransport.MAX_DATAGRAM
    assert _refused(protocol.decode_command, packet) == protocol.WRONG_SIZE


def test_a_port_in_use_is_refused(pair):
    first, _ = pair
    with pytest.raises(TransportError, match='cannot bind'):
        UdpTransport(first.address, (LOCALHOST, 9)).open()


def test_closing_twice_is_harmless(pair):
    first, _ = pair
    first.close()
    first.close()


def test_udp_is_a_transport():
    assert issubclass(UdpTransport, Transport)
