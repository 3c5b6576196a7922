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
The bridge's protocol logic (bench/bridge.py), without ROS: packets in, the loop's samples out.

Scaling of the counts by channel (range and offset), the backward-difference velocity over
the rig's sample spacing, the sample counter k from the target's sequence (gaps keep k and
the stamp where the rig's time is, and are counted), a target restart (re-sync, k runs on),
the drops of every kind by reason, and the command packets (echo, own sequence, enable).
"""

import zlib

from edob_hydraulics.bench import bridge, protocol
import pytest

TS = 0.001
NS = 1_000_000
NOW = 1_700_000_000_000_000_000   # [ns] the receiver's clock at the first sample
SCALES = tuple(bridge.scale_of(offset, span) for offset, span in (
    (0.0, 0.7), (0.0, 3.5e7), (0.0, 3.5e7), (0.0, 3.5e7)))
COUNTS = (4681, 5617, 11035, 46810)   # about 0.05 m, 3.0e6, 5.9e6, 2.5e7 Pa


def core(**changes):
    """Return a BridgeCore of the default scales."""
    settings = {'sample_time': TS, 'scales': SCALES}
    settings.update(changes)
    return bridge.BridgeCore(bridge.BridgeSettings(**settings))


def packet(sequence, counts=COUNTS, status=0, echo=0):
    """Return a measurement datagram."""
    return protocol.encode_measurement(sequence, sequence * NS, status, echo, counts)


def with_position(counts):
    """Return COUNTS with the position channel at ``counts``."""
    return (counts,) + COUNTS[1:]


def test_counts_are_scaled_by_range_and_offset():
    scales = (bridge.scale_of(-0.1, 0.8),) + SCALES[1:]
    sample = core(scales=scales).take(packet(7, counts=(0, 0, 65535, 32768)), NOW)
    assert sample.measurement[0] == pytest.approx(-0.1)
    assert sample.measurement[2] == pytest.approx(0.0)
    assert sample.measurement[3] == pytest.approx(3.5e7)
    assert sample.measurement[4] == pytest.approx(3.5e7 * 32768 / 65535)   # Ps, as measured


def test_the_first_sample_is_k_0_at_the_present_with_no_velocity():
    sample = core().take(packet(1000), NOW)
    assert (sample.sample, sample.stamp_ns, sample.sequence) == (0, NOW, 1000)
    assert sample.measurement[1] == 0.0
    assert sample.measurement[0] == pytest.approx(0.7 * 4681 / 65535)


def test_velocity_is_the_backward_difference_over_the_sample_spacing():
    bridge_core = core()
    per_count = 0.7 / 65535
    bridge_core.take(packet(1, with_position(1000)), NOW)
    second = bridge_core.take(packet(2, with_position(1010)), NOW)
    assert second.measurement[1] == pytest.approx(10 * per_count / TS)
    third = bridge_core.take(packet(5, with_position(1040)), NOW)   # two packets lost
    assert third.measurement[1] == pytest.approx(30 * per_count / (3 * TS))


def test_an_optional_low_pass_filters_the_difference():
    bridge_core = core(velocity_time_constant=TS)
    bridge_core.take(packet(1, with_position(1000)), NOW)
    second = bridge_core.take(packet(2, with_position(1010)), NOW)
    assert second.measurement[1] == pytest.approx(0.5 * 10 * 0.7 / 65535 / TS)


def test_a_gap_keeps_k_and_the_stamp_with_the_rigs_time_and_is_counted():
    bridge_core = core()
    samples = [bridge_core.take(packet(sequence), NOW + sequence) for sequence in  # jitter
               (50, 51, 55, 56, 60)]
    assert [sample.sample for sample in samples] == [0, 1, 5, 6, 10]
    assert [sample.stamp_ns for sample in samples] == [NOW + 50 + k * NS for k in (0, 1, 5, 6, 10)]
    assert [sample.lost for sample in samples] == [0, 0, 3, 0, 3]
    assert (bridge_core.lost, bridge_core.gaps) == (6, 2)
    assert not bridge_core.drops


def test_k_runs_on_through_the_sequence_wrap():
    bridge_core = core()
    top = protocol.SEQUENCE_MODULUS - 2
    samples = [bridge_core.take(packet(sequence % protocol.SEQUENCE_MODULUS), NOW)
               for sequence in (top, top + 1, top + 2, top + 3)]
    assert [sample.sample for sample in samples] == [0, 1, 2, 3]
    assert bridge_core.lost == 0


def test_a_replayed_packet_is_dropped_and_counted():
    bridge_core = core()
    for sequence in (10, 11, 12):
        bridge_core.take(packet(sequence), NOW)
    assert bridge_core.take(packet(11), NOW) is None
    assert bridge_core.take(packet(12), NOW) is None
    assert bridge_core.drops == {protocol.REPLAYED: 2}
    assert bridge_core.take(packet(13), NOW).sample == 3


def test_a_target_restart_resyncs_and_k_runs_on():
    bridge_core = core(restart_confirm=3)
    for sequence in range(500, 510):
        bridge_core.take(packet(sequence), NOW)
    later = NOW + 60 * 1_000_000_000                 # the target was away for a minute
    assert bridge_core.take(packet(0), later) is None
    assert bridge_core.take(packet(1), later) is None
    restarted = bridge_core.take(packet(2), later)
    assert restarted.restarted and restarted.sample == 10
    assert restarted.measurement[1] == 0.0          # no difference across the restart
    assert restarted.stamp_ns == later               # the stamps moved up to the present
    following = bridge_core.take(packet(3), later)
    assert following.sample == 11 and not following.restarted
    assert following.stamp_ns == later + NS
    assert bridge_core.restarts == 1
    assert not bridge_core.drops                     # the confirming packets were no replays


def test_replays_interleaved_with_the_stream_are_no_restart():
    bridge_core = core(restart_confirm=3)
    for sequence in range(100, 104):
        bridge_core.take(packet(sequence), NOW)
    for sequence in (104, 100, 105, 101, 106, 102):   # old packets between the new ones
        bridge_core.take(packet(sequence), NOW)
    assert bridge_core.restarts == 0
    assert bridge_core.drops == {protocol.REPLAYED: 3}
    assert bridge_core.sample == 6


def bad_crc():
    """Return a measurement datagram whose CRC does not match."""
    data = bytearray(packet(1))
    data[30] ^= 0xFF
    return bytes(data)


def wrong_version():
    """Return a measurement datagram of protocol version 2 (its CRC right)."""
    data = bytearray(packet(1))
    data[4:6] = (2).to_bytes(2, 'little')
    body = bytes(data[:-4])
    return body + zlib.crc32(body).to_bytes(4, 'little')


@pytest.mark.parametrize('datagram, reason', [
    (b'', protocol.WRONG_SIZE),
    (packet(1)[:20], protocol.WRONG_SIZE),                                # short
    (packet(1) + b'\x00', protocol.WRONG_SIZE),                           # long
    (b'XXXX' + packet(1)[4:], protocol.WRONG_MAGIC),                      # malformed
    (protocol.encode_command(1, 1, 0.0, False) * 2, protocol.WRONG_MAGIC),  # a command, 48 B
    (bad_crc(), protocol.BAD_CRC),
    (wrong_version(), protocol.WRONG_VERSION),
    (packet(1, counts=(70000, 0, 0, 0)), bridge.COUNTS_OUT_OF_RANGE),
])
def test_bad_datagrams_are_dropped_by_reason(datagram, reason):
    bridge_core = core()
    assert bridge_core.take(datagram, NOW) is None
    assert bridge_core.drops == {reason: 1}
    assert bridge_core.last_error.reason == reason
    assert bridge_core.take(packet(2), NOW).sample == 0   # and the stream goes on


def test_command_packets_echo_the_measurement_and_count_their_own_sequence():
    bridge_core = core()
    first = protocol.decode_command(bridge_core.command_packet(0.0, False))
    assert (first.sequence, first.measurement_echo, first.enable) == (1, 0, False)
    sample = bridge_core.take(packet(41), NOW)
    bridge_core.take(packet(42), NOW)
    second = protocol.decode_command(bridge_core.command_packet(2.5, True))
    assert (second.sequence, second.measurement_echo, second.voltage, second.enable) == \
        (2, 42, 2.5, True)
    third = protocol.decode_command(bridge_core.command_packet(-1.0, True, answers=sample))
    assert (third.sequence, third.measurement_echo) == (3, 41)


def test_a_command_the_packet_cannot_carry_goes_out_safe():
    bridge_core = core()
    for value in (float('nan'), 11.0):
        command = protocol.decode_command(bridge_core.command_packet(value, True))
        assert command.voltage == 0.0 and not command.enable


def test_reset_starts_a_new_session_at_k_0():
    bridge_core = core()
    for sequence in (5, 6, 7):
        bridge_core.take(packet(sequence), NOW)
    bridge_core.reset()
    again = bridge_core.take(packet(3), NOW + 10)
    assert (again.sample, again.stamp_ns) == (0, NOW + 10)


def test_a_run_starts_at_k_0_on_activate_and_the_velocity_stays_a_difference():
    bridge_core = core()
    per_count = 0.7 / 65535
    for sequence in range(10, 20):
        bridge_core.take(packet(sequence, with_position(1000 + sequence)), NOW + sequence * NS)
    bridge_core.start_run()
    first = bridge_core.take(packet(21, with_position(1021)), NOW + 21 * NS)
    assert (first.sample, first.stamp_ns) == (0, NOW + 21 * NS)   # 20 was lost
    assert first.measurement[1] == pytest.approx(2 * per_count / (2 * TS))
    second = bridge_core.take(packet(22, with_position(1022)), NOW + 22 * NS)
    assert (second.sample, second.stamp_ns) == (1, NOW + 21 * NS + NS)
    assert bridge_core.lost == 1 and bridge_core.gaps == 1


# -- the newest measurement only: a queue drained at once ----------------------------------


def test_a_queue_of_measurements_is_taken_in_order_and_only_the_newest_answered():
    bridge_core = core()
    bridge_core.take(packet(99), NOW)
    batch = bridge_core.take_queued([packet(sequence) for sequence in range(100, 110)], NOW)
    assert [sample.sequence for sample in batch.samples] == list(range(100, 110))
    assert [sample.sample for sample in batch.samples] == list(range(1, 11))   # all published
    assert batch.newest.sequence == 109 and batch.skipped == 9
    assert bridge_core.skipped == 9
    command = protocol.decode_command(bridge_core.command_packet(0.0, False))
    assert command.measurement_echo == 109                # the answer echoes the newest
    alone = bridge_core.take_queued([packet(110)], NOW)   # one at a time: nothing skipped
    assert alone.skipped == 0 and bridge_core.skipped == 9


def test_a_drained_queue_keeps_the_velocity_a_difference_over_each_sample():
    one_by_one, drained = core(), core()
    datagrams = [packet(sequence, with_position(1000 + 3 * sequence)) for sequence in range(8)]
    expected = [one_by_one.take(datagram, NOW).measurement for datagram in datagrams]
    batch = drained.take_queued(datagrams, NOW)
    for sample, measurement in zip(batch.samples, expected):
        assert list(sample.measurement) == list(measurement)
    assert batch.samples[-1].measurement[1] == pytest.approx(3 * 0.7 / 65535 / TS)


def test_bad_datagrams_in_a_queue_are_dropped_and_only_valid_ones_skipped():
    bridge_core = core()
    queue = [packet(1), packet(2)[:20], packet(2), b'XXXX' + packet(3)[4:], packet(1), packet(3)]
    batch = bridge_core.take_queued(queue, NOW)
    assert [sample.sequence for sample in batch.samples] == [1, 2, 3]
    assert [error.reason for error in batch.errors] == [
        protocol.WRONG_SIZE, protocol.WRONG_MAGIC, protocol.REPLAYED]
    assert bridge_core.drops == {protocol.WRONG_SIZE: 1, protocol.WRONG_MAGIC: 1,
                                 protocol.REPLAYED: 1}
    assert batch.skipped == 2 and batch.newest.sequence == 3
    empty = bridge_core.take_queued([b'junk'], NOW)
    assert empty.newest is None and empty.skipped == 0 and bridge_core.skipped == 2


def test_the_responder_answers_the_newest_and_says_when_the_held_command_must_go():
    bridge_core = core()
    responder = bridge.Responder()
    first = bridge_core.take_queued([packet(1)], NOW).newest
    assert not responder.arrived(first)                   # waits for its command
    assert responder.commanded(first.sample) is first
    assert responder.commanded(first.sample) is None       # answered once
    second = bridge_core.take_queued([packet(2)], NOW).newest
    assert not responder.arrived(second)
    burst = bridge_core.take_queued([packet(3), packet(4), packet(5)], NOW)
    assert responder.arrived(burst.newest)                # the second was not answered: late
    assert responder.late == 1 and responder.pending is burst.newest
    assert responder.commanded(second.sample) is None      # a command for the past: held only
    assert responder.commanded(burst.samples[0].sample) is None
    assert responder.commanded(burst.newest.sample) is burst.newest
    sixth = bridge_core.take_queued([packet(6)], NOW).newest
    assert not responder.arrived(sixth)
    assert responder.commanded(-1) is sixth               # a watchdog command answers it
    responder.arrived(bridge_core.take_queued([packet(7)], NOW).newest)
    assert responder.clear().sequence == 7 and responder.pending is None
