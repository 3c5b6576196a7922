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
The bench emulator: the rig's realtime target as a pure class, then as a process.

The class is driven sample by sample with made-up times (no sockets, no sleeping): its
converters, safety controller and counters. The process test plays a bridge over UDP, then
goes silent as a killed bridge would, and sees the target's watchdog send the valve to 0 V.
"""

import os
import queue
import re
import signal
import subprocess
import sys
import threading

from edob_hydraulics.bench import emulator as rig
from edob_hydraulics.bench import protocol
from edob_hydraulics.bench.transport import UdpTransport
from edob_hydraulics.core import config, plant
from edob_hydraulics.core.errors import ParameterError
import numpy as np
import pytest

MS = 1_000_000   # [ns]
QUIET = {'emulator.noise_std.position': 0.0, 'emulator.noise_std.piston_pressure': 0.0,
         'emulator.noise_std.rod_pressure': 0.0, 'emulator.noise_std.supply_pressure': 0.0}
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def values_with(**overrides):
    """Return the default parameters, quiet transducers, and ``overrides`` (dots as __)."""
    changes = dict(QUIET)
    changes.update({name.replace('__', '.'): value for name, value in overrides.items()})
    return config.load_parameters(overrides=changes)


class Bench:
    """A RigEmulator driven by a scripted bridge on a 1 ms clock."""

    def __init__(self, **overrides):
        self.values = values_with(**overrides)
        self.rig = rig.RigEmulator.from_values(self.values)
        self.scales = self.rig.settings.channel_scales
        self.now = 0
        self.sequence = 0
        self.last = protocol.decode_measurement(self.rig.sample(self.now))

    def send(self, voltage=0.0, enable=True, sequence=None):
        """Send a command answering the last measurement; return the emulator's answer."""
        self.sequence = self.sequence + 1 if sequence is None else sequence
        packet = protocol.encode_command(self.sequence, self.last.sequence, voltage, enable)
        return self.rig.on_command(packet, self.now + MS // 2)

    def tick(self, skipped=0):
        """Take the next sample; return its decoded measurement."""
        self.now += (1 + skipped) * MS
        self.last = protocol.decode_measurement(self.rig.sample(self.now, skipped))
        return self.last

    def step(self, voltage=0.0, enable=True):
        """Answer the last measurement, then take the next sample."""
        self.send(voltage, enable)
        return self.tick()

    def arm(self):
        """Enable 0, then enable 1: the valve follows from the next sample on."""
        self.step(0.0, False)
        self.step(0.0, True)
        assert self.rig.enabled

    def si(self, measurement=None):
        """Return the SI values of a measurement's counts."""
        counts = (measurement or self.last).counts
        return [scale.to_si(count) for scale, count in zip(self.scales, counts)]

    def flags(self, measurement=None):
        return set(protocol.status_names((measurement or self.last).status))


# -- converters -------------------------------------------------------------------------------

@pytest.mark.parametrize('voltage', [2.0, -7.123456, 0.0001, 9.9999, -10.0])
def test_the_valve_voltage_goes_through_a_16_bit_dac(voltage):
    bench = Bench()
    bench.arm()
    bench.step(voltage)
    lsb = protocol.MAX_VOLTAGE / 2 ** 15
    applied = bench.rig.applied_voltage
    assert applied / lsb == pytest.approx(round(applied / lsb), abs=1e-9)
    assert abs(applied - voltage) <= 0.5 * lsb + 1e-12 or applied == pytest.approx(10.0 - lsb)


def test_zero_volts_is_exactly_zero_counts():
    dac = rig.dac_scale(16)
    assert dac.to_si(dac.to_counts(0.0)) == 0.0
    assert (dac.low, dac.high) == (-32768, 32767)


def test_the_channels_are_the_true_state_within_half_a_count():
    bench = Bench()
    bench.arm()
    for _ in range(50):
        measured = bench.si(bench.step(1.5))
        state = bench.rig.state
        true = (state[plant.ROD_POSITION], state[plant.PISTON_PRESSURE],
                state[plant.ROD_PRESSURE], bench.values['hydraulics.supply_pressure'])
        for value, reading, scale in zip(true, measured, bench.scales):
            assert abs(value - reading) <= 0.5 * scale.scale * (1 + 1e-9)


def test_counts_use_the_configured_resolution():
    bench = Bench(emulator__adc_bits=12, emulator__position_min=-0.01,
                  emulator__position_max=0.71)
    position = bench.scales[0]
    assert (position.low, position.high) == (0, 4095)
    assert position.to_si(0) == pytest.approx(-0.01)
    assert bench.last.counts[0] == position.to_counts(bench.values['initial_position'])


def test_noise_is_seeded_and_per_channel():
    noisy = {'emulator__noise_std__position': 5.0e-5,
             'emulator__noise_std__supply_pressure': 1.0e5}
    first, second, other = Bench(**noisy), Bench(**noisy), Bench(**noisy, emulator__noise_seed=2)
    readings = [[b.tick().counts for _ in range(100)] for b in (first, second, other)]
    assert readings[0] == readings[1]
    assert readings[0] != readings[2]
    counts = np.array(readings[0])
    assert np.ptp(counts[:, 0]) > 0 and np.ptp(counts[:, 3]) > 0   # noisy channels vary
    assert np.ptp(counts[:, 1]) == 0 and np.ptp(counts[:, 2]) == 0  # quiet ones at rest do not


def test_the_valve_has_its_second_order_dynamics():
    bench = Bench()
    bench.arm()
    bench.step(5.0)
    spool = bench.rig.state[plant.SPOOL]
    assert 0.0 < spool < 5.0   # a 100 Hz valve has not followed a step within 1 ms
    for _ in range(50):
        bench.step(5.0)
    assert bench.rig.state[plant.SPOOL] == pytest.approx(bench.rig.applied_voltage, rel=1e-3)


# -- arming, enable, watchdog -----------------------------------------------------------------

def test_the_valve_follows_only_once_armed():
    bench = Bench()
    bench.step(3.0, True)   # enable 1 without a 0 before: not armed
    assert bench.rig.applied_voltage == 0.0
    assert 'valve_enabled' not in bench.flags()
    bench.arm()
    measurement = bench.step(3.0)
    assert bench.rig.applied_voltage == pytest.approx(3.0, abs=1e-3)
    assert 'valve_enabled' in bench.flags(measurement)


def test_enable_0_holds_the_valve_at_0_volts():
    bench = Bench()
    bench.arm()
    bench.step(4.0)
    bench.step(4.0, enable=False)
    assert bench.rig.applied_voltage == 0.0
    assert 'valve_enabled' not in bench.flags()
    bench.step(4.0)   # enable 1 after enable 0: armed again
    assert bench.rig.applied_voltage == pytest.approx(4.0, abs=1e-3)


@pytest.mark.parametrize('watchdog_ms', [3, 5, 10])
def test_the_watchdog_trips_after_its_time_without_a_command(watchdog_ms):
    bench = Bench(emulator__watchdog_time=watchdog_ms * 1e-3)
    bench.arm()
    bench.step(2.0)
    last_command = bench.now - MS // 2
    trips_before = bench.rig.counters['watchdog_trips']
    tripped_at = None
    for _ in range(3 * watchdog_ms):
        measurement = bench.tick()
        if 'watchdog_tripped' in bench.flags(measurement):
            tripped_at = bench.now
            break
        assert bench.rig.applied_voltage != 0.0
    assert tripped_at is not None
    # The first sample more than the watchdog time after the last command.
    assert tripped_at - last_command > watchdog_ms * MS >= tripped_at - MS - last_command
    assert bench.rig.applied_voltage == 0.0
    assert 'valve_enabled' not in bench.flags()
    assert bench.rig.counters['watchdog_trips'] == trips_before + 1


def test_a_watchdog_trip_is_latched_until_the_bridge_re_arms():
    bench = Bench()
    bench.arm()
    bench.step(2.0)
    for _ in range(20):
        bench.tick()
    assert 'watchdog_tripped' in bench.flags()
    for _ in range(5):   # the stream resumes with enable 1: the valve stays at 0 V
        measurement = bench.step(2.0)
        assert 'watchdog_tripped' in bench.flags(measurement)
        assert bench.rig.applied_voltage == 0.0
    measurement = bench.step(0.0, enable=False)   # acknowledged
    assert bench.flags(measurement) == set()
    assert bench.rig.applied_voltage == 0.0
    bench.step(2.0)
    assert bench.rig.applied_voltage == pytest.approx(2.0, abs=1e-3)
    assert bench.rig.counters['watchdog_trips'] == 1


def test_the_watchdog_runs_from_power_up():
    bench = Bench()
    for _ in range(20):
        bench.tick()
    assert 'watchdog_tripped' in bench.flags()
    bench.arm()   # the usual arming acknowledges it
    assert 'watchdog_tripped' not in bench.flags()


def test_after_a_trip_a_restarted_bridge_is_taken_at_any_sequence():
    bench = Bench()
    bench.send(0.0, False, sequence=50_000)
    assert bench.send(0.0, False, sequence=3) is None   # a replay while the session lives
    for _ in range(20):
        bench.tick()
    assert bench.send(0.0, False, sequence=0) is not None
    assert bench.rig.counters['dropped']['replayed'] == 1


# -- limits -----------------------------------------------------------------------------------

@pytest.mark.parametrize('position, outward, inward', [(0.005, -2.0, 2.0), (0.695, 2.0, -2.0)])
def test_beyond_a_stroke_limit_only_an_inward_voltage_reaches_the_valve(position, outward,
                                                                        inward):
    bench = Bench(initial_position=position)
    assert 'stroke_limit' in bench.flags()
    bench.arm()
    bench.step(outward)
    assert bench.rig.applied_voltage == 0.0
    assert 'stroke_limit' in bench.flags()
    assert 'valve_enabled' in bench.flags()   # not a fault: no re-arm needed
    bench.step(inward)
    assert bench.rig.applied_voltage == pytest.approx(inward, abs=1e-3)


def test_the_stroke_limit_stops_the_rod_before_the_end_stop():
    bench = Bench(initial_position=0.03)
    bench.arm()
    for _ in range(2000):
        bench.step(-3.0)
        if 'stroke_limit' in bench.flags():
            break
    assert 'stroke_limit' in bench.flags()
    for _ in range(200):
        bench.step(-3.0)
        assert bench.rig.applied_voltage == 0.0
    assert 0.0 < bench.rig.state[plant.ROD_POSITION] < 0.01
    assert abs(bench.rig.state[plant.ROD_VELOCITY]) < 1e-3


def test_a_pressure_limit_zeroes_the_valve_and_is_latched():
    bench = Bench(emulator__pressure_max=5.0e6)   # below the rest pressure P2: trips at once
    assert 'pressure_limit' in bench.flags()
    bench.step(0.0, False)
    bench.step(2.0, True)
    assert bench.rig.applied_voltage == 0.0
    assert 'pressure_limit' in bench.flags()   # enable 0 cannot acknowledge it while above
    assert bench.rig.counters['pressure_trips'] == 1


def test_a_pressure_limit_is_acknowledged_once_below():
    values = values_with()
    emulator = rig.RigEmulator.from_values(values)
    emulator.state[plant.ROD_PRESSURE] = 2.9e7   # an overpressure at sample 0
    sample = protocol.decode_measurement(emulator.sample(0))
    assert 'pressure_limit' in protocol.status_names(sample.status)
    emulator.on_command(protocol.encode_command(1, 0, 0.0, False), MS // 2)
    sample = protocol.decode_measurement(emulator.sample(MS))   # the plant is within Ps again
    assert 'pressure_limit' in protocol.status_names(sample.status)   # not yet acknowledged
    emulator.on_command(protocol.encode_command(2, 1, 0.0, False), 3 * MS // 2)
    emulator.on_command(protocol.encode_command(3, 1, 1.0, True), 3 * MS // 2)
    sample = protocol.decode_measurement(emulator.sample(2 * MS))
    assert protocol.status_names(sample.status) == ['valve_enabled']
    assert emulator.applied_voltage == pytest.approx(1.0, abs=1e-3)


def test_the_emergency_stop():
    bench = Bench()
    bench.arm()
    bench.rig.press_estop()
    bench.step(2.0)
    assert bench.rig.applied_voltage == 0.0
    assert 'estop' in bench.flags()
    bench.rig.release_estop()
    bench.step(2.0)
    assert bench.rig.applied_voltage == 0.0
    bench.arm()
    bench.step(2.0)
    assert bench.rig.applied_voltage == pytest.approx(2.0, abs=1e-3)


@pytest.mark.parametrize('overrides, message', [
    ({'emulator.stroke_margin_low': 0.4, 'emulator.stroke_margin_high': 0.4}, 'stroke'),
    ({'emulator.position_min': 0.7, 'emulator.position_max': 0.0}, 'position_min'),
    ({'emulator.watchdog_time': 0.002, 'sample_time': 0.002}, 'two samples')])
def test_inconsistent_settings_are_refused(overrides, message):
    values = config.load_parameters(overrides=overrides)
    with pytest.raises(ParameterError, match=message):
        rig.RigEmulator.from_values(values)


# -- datagrams --------------------------------------------------------------------------------

def _with_crc(body):
    import struct
    import zlib
    return body + struct.pack('<I', zlib.crc32(body))


def _good():
    return protocol.encode_command(1000, 0, 1.0, True)


BAD_DATAGRAMS = {
    protocol.WRONG_SIZE: [b'', _good()[:-1], _good() + b'\x00',
                          protocol.encode_measurement(1, 0, 0, 0, (0, 0, 0, 0))],
    protocol.WRONG_MAGIC: [_with_crc(b'EDBM' + _good()[4:-4])],
    protocol.WRONG_VERSION: [_with_crc(_good()[:4] + b'\x02\x00' + _good()[6:-4])],
    protocol.BAD_CRC: [_good()[:-1] + bytes([_good()[-1] ^ 0xFF])],
    protocol.BAD_VOLTAGE: [_with_crc(_good()[:16] + b'\x00\x00\xc0\x7f')],   # NaN
}


@pytest.mark.parametrize('reason', BAD_DATAGRAMS)
def test_bad_datagrams_are_counted_by_reason_and_change_nothing(reason):
    bench = Bench()
    bench.arm()
    bench.step(1.0)
    applied = bench.rig.applied_voltage
    for datagram in BAD_DATAGRAMS[reason]:
        assert bench.rig.on_command(datagram, bench.now) is None
    bench.tick()
    assert bench.rig.applied_voltage == applied
    dropped = bench.rig.counters['dropped']
    assert dropped[reason] == len(BAD_DATAGRAMS[reason])
    assert sum(dropped.values()) == len(BAD_DATAGRAMS[reason])
    assert bench.rig.counters['commands_ok'] == 3


def test_replayed_commands_are_dropped_and_do_not_feed_the_watchdog():
    bench = Bench(emulator__watchdog_time=0.005)
    bench.arm()
    bench.step(1.0)
    replay = protocol.encode_command(bench.sequence, 0, 9.0, True)
    older = protocol.encode_command(bench.sequence - 1, 0, 9.0, True)
    for _ in range(10):
        assert bench.rig.on_command(replay, bench.now) is None
        assert bench.rig.on_command(older, bench.now) is None
        bench.tick()
    assert bench.rig.counters['dropped']['replayed'] == 20
    assert 'watchdog_tripped' in bench.flags()
    assert bench.rig.applied_voltage == 0.0


def test_a_session_starts_only_with_an_answer_to_a_recent_measurement():
    bench = Bench(emulator__watchdog_time=0.005)
    for _ in range(10):
        bench.tick()
    stale = protocol.encode_command(1, bench.last.sequence - 6, 0.0, False)
    assert bench.rig.on_command(stale, bench.now) is None
    assert bench.rig.counters['dropped']['replayed'] == 1
    fresh = protocol.encode_command(1, bench.last.sequence - 5, 0.0, False)
    assert bench.rig.on_command(fresh, bench.now) is not None


def test_lost_commands_and_foreign_senders_are_counted():
    bench = Bench()
    for sequence in (1, 2, 5, 6, 10):
        bench.send(0.0, False, sequence=sequence)
    bench.rig.count_foreign(3)
    counters = bench.rig.counters
    assert (counters['lost_commands'], counters['command_gaps']) == (5, 2)
    assert counters['dropped']['foreign'] == 3
    assert 'foreign 3' in bench.rig.summary()


def test_measurements_count_samples_and_echo_the_last_command():
    bench = Bench()
    assert bench.last.sequence == 0 and bench.last.command_echo == 0
    bench.send(0.0, False, sequence=41)
    assert bench.tick().command_echo == 41
    assert bench.last.sequence == 1
    assert bench.tick(skipped=2).sequence == 4   # an overrun: the gap shows
    assert bench.rig.counters['skipped_samples'] == 2
    assert bench.last.device_time_ns == bench.now


# -- physics ----------------------------------------------------------------------------------

def test_the_plant_stays_physical_under_a_rough_command():
    bench = Bench(**{key.replace('.', '__'): value
                     for key, value in config.load_parameters().items()
                     if key.startswith('emulator.noise_std')})
    bench.arm()
    supply = bench.values['hydraulics.supply_pressure']
    stroke = bench.values['cylinder.stroke']
    for k in range(3000):
        measurement = bench.step(8.0 * np.sin(2 * np.pi * 1.5 * k * 1e-3))
        position, *pressures = bench.si(measurement)
        assert all(0.0 <= pressure <= 2.0 * supply for pressure in pressures)
        assert 0.0 <= position <= stroke
        assert np.all(np.isfinite(bench.rig.state))
    assert bench.rig.counters['samples'] == 3003


# -- the process ------------------------------------------------------------------------------

def _lines(stream, into):
    for line in stream:
        into.put(line.rstrip('\n'))


def _next_line(lines, pattern, timeout):
    while True:
        line = lines.get(timeout=timeout)
        found = re.search(pattern, line)
        if found:
            return found


def test_the_process_trips_its_watchdog_when_the_bridge_dies(tmp_path):
    bridge = UdpTransport(('127.0.0.1', 0), ('127.0.0.1', 9))
    bridge.open()
    host, port = bridge.address
    ready_file = tmp_path / 'ready'
    process = subprocess.Popen(
        [sys.executable, '-m', 'edob_hydraulics.cli.bench_emulator', '--listen', '127.0.0.1:0',
         '--bridge', f'{host}:{port}', '--ready-file', str(ready_file),
         '--set', 'emulator.watchdog_time=0.02'],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)
    lines = queue.Queue()
    threading.Thread(target=_lines, args=(process.stdout, lines), daemon=True).start()
    try:
        found = _next_line(lines, r'^bench_emulator: listening on ([\d.]+):(\d+)$', 120.0)
        target = (found[1], int(found[2]))
        assert ready_file.read_text().strip() == f'{target[0]}:{target[1]}'
        bridge.remote = target
        bridge.accept_from = target

        # The bridge: answer each measurement; arm (enable 0, then 1), re-arm after a trip.
        sequence, enabled_seen, answered = 0, 0, 0
        while answered < 500:
            received = bridge.receive(5.0)
            assert received is not None, 'no measurement from the emulator'
            newer = received
            while newer is not None:   # answer the newest: drop any queued before it
                received, newer = newer, bridge.receive(0.0)
            measurement = protocol.decode_measurement(received[0])
            flags = protocol.status_names(measurement.status)
            enabled_seen += 'valve_enabled' in flags
            enable = answered > 0 and 'watchdog_tripped' not in flags
            sequence += 1
            bridge.send(protocol.encode_command(sequence, measurement.sequence, 0.5, enable))
            answered += 1
        assert enabled_seen > 0
        bridge.send(b'garbage')
        with UdpTransport(('127.0.0.1', 0), target) as stranger:
            stranger.send(protocol.encode_command(sequence + 1, 0, 9.0, True))

        # The bridge is killed: no more commands. The watchdog sends the valve to 0 V.
        for _ in range(5000):
            measurement = protocol.decode_measurement(bridge.receive(5.0)[0])
            if 'watchdog_tripped' in protocol.status_names(measurement.status):
                break
        flags = protocol.status_names(measurement.status)
        assert 'watchdog_tripped' in flags and 'valve_enabled' not in flags
        echo = measurement.command_echo
        assert echo == sequence   # the last command the bridge sent
        for _ in range(20):
            measurement = protocol.decode_measurement(bridge.receive(5.0)[0])
            assert measurement.command_echo == echo
            assert measurement.status & protocol.STATUS_WATCHDOG_TRIPPED
            assert not measurement.status & protocol.STATUS_VALVE_ENABLED

        os.killpg(process.pid, signal.SIGTERM)
        assert process.wait(timeout=30.0) == 0
        summary = _next_line(lines, r'^bench_emulator: stopped: .*', 5.0)[0]
        assert re.search(r'\d+ samples, (\d+) commands ok', summary)[1] == str(answered)
        assert 'wrong_size 1' in summary and 'foreign 1' in summary
        assert int(re.search(r'watchdog trips (\d+)', summary)[1]) >= 1
        assert process.stderr.read() == ''
    finally:
        bridge.close()
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        process.wait(timeout=30.0)
        process.stdout.close()
        process.stderr.close()


@pytest.mark.parametrize('arguments, message', [
    (['--listen', 'nohost'], '--listen'),
    (['--bridge', '127.0.0.1:70000'], '--bridge'),
    (['--duration', 'nan'], '--duration'),
    (['--set', 'emulator.watchdog_time=9.0'], 'emulator.watchdog_time'),
    (['--set', 'no_such=1'], 'no_such'),
    (['--params', '/nonexistent/params.yaml'], '/nonexistent/params.yaml')])
def test_bad_arguments_give_one_line_and_status_2(arguments, message):
    result = subprocess.run(
        [sys.executable, '-m', 'edob_hydraulics.cli.bench_emulator', '--duration', '0.01',
         '--listen', '127.0.0.1:0'] + arguments,
        cwd=REPO, capture_output=True, text=True, timeout=120.0, start_new_session=True)
    assert result.returncode == 2
    assert result.stderr.count('\n') == 1
    assert result.stderr.startswith('bench_emulator: error: ') and message in result.stderr
    assert 'Traceback' not in result.stderr


def test_a_bad_params_file_is_refused_without_quoting_it(tmp_path):
    secret = 'do-not-print-this-42'
    path = tmp_path / 'bad.yaml'
    path.write_text(f'bench_emulator:\n  ros__parameters:\n    emulator: [{secret}\n')
    result = subprocess.run(
        [sys.executable, '-m', 'edob_hydraulics.cli.bench_emulator', '--params', str(path)],
        cwd=REPO, capture_output=True, text=True, timeout=120.0, start_new_session=True)
    assert result.returncode == 2
    assert secret not in result.stderr and str(path) in result.stderr
    assert result.stderr.count('\n') == 1


# -- deadline misses, as the target sees them -------------------------------------------------

def test_an_armed_sample_unanswered_before_the_next_is_a_deadline_miss():
    bench = Bench()
    bench.arm()
    answered = bench.rig.counters['answered']
    for _ in range(5):
        bench.step(0.5)
    bench.tick()             # sample k unanswered: the next sample comes first
    bench.tick()
    bench.step(0.5)
    counters = bench.rig.counters
    assert counters['answered'] - answered == 6
    assert counters['deadline_misses'] == 2
    # One round trip per answered measurement, each the half sample Bench.send waits.
    assert bench.rig.round_trips_ns[-6:] == [MS // 2] * 6
    assert 'deadline misses 2 of' in bench.rig.summary()


def test_the_age_of_the_measurement_each_armed_command_answers_is_counted():
    bench = Bench()
    bench.arm()
    bench.rig.answered_ages.clear()
    bench.step(0.5)                      # answers the newest: age 0
    answering = bench.last
    bench.tick()
    bench.tick()
    bench.last = answering               # a command answering a measurement two samples old
    bench.step(0.5)
    assert bench.rig.answered_ages == [0, 2]
    figures = bench.rig.figures()
    assert (figures['answered_age_p50'], figures['answered_age_max']) == (1.0, 2.0)


def test_disarmed_samples_are_no_deadline_misses():
    bench = Bench()
    for _ in range(5):
        bench.tick()
    assert bench.rig.counters['deadline_misses'] == 0 and not bench.rig.round_trips_ns


def test_a_watchdog_trip_while_armed_is_counted_apart_from_the_power_up_one():
    bench = Bench()
    for _ in range(12):   # no bridge yet: the watchdog trips from power-up, disarmed
        bench.tick()
    assert bench.rig.counters['watchdog_trips'] == 1
    bench.arm()
    for _ in range(12):   # armed, then the bridge goes silent
        bench.tick()
    counters = bench.rig.counters
    assert (counters['watchdog_trips'], counters['watchdog_trips_armed']) == (2, 1)
    assert 'watchdog trips 2 (1 while armed)' in bench.rig.summary()


# -- the emulator's own deadlines -------------------------------------------------------------

def test_own_lateness_counts_late_and_skipped_samples_armed_apart():
    timing = rig.OwnTiming(tolerance_ns=MS // 2)
    assert not timing.note(MS // 2, 0, armed=False)     # at the tolerance: on time
    assert timing.note(MS // 2 + 1, 0, armed=False)     # beyond it: late
    assert not timing.note(100_000, 2, armed=True)      # on time, after 2 skipped samples
    assert timing.note(700_000, 0, armed=True)
    assert (timing.samples, timing.late) == (6, 4)
    assert (timing.armed_samples, timing.armed_late) == (4, 3)
    assert timing.overruns == 1 and timing.max_lateness_ns == 700_000
    assert timing.judged() == (3, 4, True)


@pytest.mark.parametrize('late, valid', [(0, True), (1, True), (2, False)])
def test_late_itself_in_more_than_a_tenth_of_a_percent_is_not_valid(late, valid):
    timing = rig.OwnTiming(tolerance_ns=MS // 2)
    for k in range(1000):
        timing.note(MS if k < late else 0, 0, armed=True)
    ok, why = timing.validity()
    assert ok is valid
    assert f'{late} of 1000 armed samples' in why
    assert ('more than 0.1 %' in why) is not valid


def test_without_armed_samples_every_sample_is_judged():
    timing = rig.OwnTiming(tolerance_ns=MS // 2)
    for k in range(100):
        timing.note(MS if k == 0 else 0, 0, armed=False)
    ok, why = timing.validity()
    assert not ok and '1 of 100 samples, none armed' in why


class FakeClock:
    """A monotonic clock in nanoseconds that only the fake link moves."""

    def __init__(self):
        self.now = 0

    def __call__(self):
        return self.now


class FakeLink:
    """
    A transport on a fake clock with a bridge behind it.

    Sending a measurement costs ``send_ns[sequence]`` (50 us by default): how late it goes
    out. The bridge answers each ``ANSWER`` after it went out (enable 0 first, then 1), and
    waiting moves the clock to the end of the wait or to the answer's arrival.
    """

    ANSWER = 400_000
    foreign = 0

    def __init__(self, clock, send_ns):
        self.clock = clock
        self.send_ns = send_ns
        self.pending = []
        self.sequence = 0

    def send(self, packet):
        measurement = protocol.decode_measurement(packet)
        self.clock.now += self.send_ns.get(measurement.sequence, 50_000)
        self.sequence += 1
        self.pending.append((self.clock.now + self.ANSWER, protocol.encode_command(
            self.sequence, measurement.sequence, 0.0, self.sequence > 1)))

    def receive(self, timeout):
        limit = self.clock.now + round(timeout * 1e9)
        if self.pending and self.pending[0][0] <= limit:
            arrival, packet = self.pending.pop(0)
            self.clock.now = max(self.clock.now, arrival)
            return packet, ('127.0.0.1', 1)
        self.clock.now = limit
        return None


def _fake_run(send_ns, duration):
    from edob_hydraulics.bench import target
    emulator = rig.RigEmulator.from_values(values_with())
    clock = FakeClock()
    loop = target.TargetLoop(emulator, FakeLink(clock, send_ns), MS, clock=clock)
    loop.run(duration)
    return emulator, loop


def test_the_loop_counts_the_emulators_own_late_samples_on_a_fake_clock():
    # Sample 100 goes out 0.7 ms late: its answer comes after the next sample (a miss, the
    # emulator's). Sample 200 takes 2.3 ms: late, sample 201 skipped, 202 on its own time.
    emulator, loop = _fake_run({100: 700_000, 200: 2_300_000}, 1.0)
    timing = emulator.timing
    assert (timing.samples, timing.late) == (1000, 3)
    assert (timing.armed_samples, timing.armed_late) == (998, 3)   # armed from sample 2
    assert timing.overruns == loop.figures.overruns == 1
    counters = emulator.counters
    assert (counters['deadline_misses'], counters['deadline_misses_own_late']) == (2, 2)
    assert counters['answered'] + counters['deadline_misses'] == 997
    # Each round trip counts from when its measurement went out: the bridge's 0.4 ms.
    assert set(emulator.round_trips_ns) == {FakeLink.ANSWER}
    valid, why = emulator.validity()
    assert not valid and '3 of 998 armed samples' in why
    assert 'late itself 3 of 998 armed samples' in emulator.summary()
    figures = emulator.figures()
    assert (figures['own_late_samples'], figures['own_late_of']) == (3, 998)
    assert figures['valid'] is False and figures['why'] == why
    assert figures['round_trip_max_s'] == pytest.approx(FakeLink.ANSWER * 1e-9)


def test_one_late_sample_in_two_thousand_leaves_the_run_valid():
    emulator, _ = _fake_run({500: 700_000}, 2.0)
    assert emulator.timing.armed_late == 1
    assert emulator.validity()[0] and emulator.figures()['valid'] is True


# -- plant profiles ---------------------------------------------------------------------------

def test_a_profiles_computation_delay_holds_the_command_one_sample():
    bench = Bench(computation_delay_samples=1)
    bench.arm()
    bench.step(3.0)
    assert bench.rig.applied_voltage == 0.0   # the command of the sample before (enable 1, 0 V)
    bench.step(-2.0)
    assert bench.rig.applied_voltage == pytest.approx(3.0, abs=1e-3)
    bench.send(0.0, enable=False)             # disarmed: the safe value at once, not delayed
    bench.tick()
    assert bench.rig.applied_voltage == 0.0


def test_a_profiles_valve_replaces_the_emulators_own():
    values = config.load_parameters(config.profile_file('ideal'))
    assert values['emulator.valve_dynamics'] and not values['valve_dynamics.enabled']
    assert rig.rig_plant_params(values).valve_dynamics
    assert not rig.rig_plant_params(values, profile_valve=True).valve_dynamics
