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
The bench target in C (docs/bench_target), built with the system's C compiler, against Python.

- The worked examples of docs/BENCH_PROTOCOL.md encode to the same bytes in C, in Python and
  in the document; other packets encode and decode alike in both.
- Every refused datagram of the document's table gets, in C, the reason the Python decoder
  gives; the sequence comparison and tracker are protocol's.
- The watchdog trips as documented (ten samples without a valid command), stays latched
  and re-arms with enable 0 then 1: sample for sample as bench_emulator's safety controller.
- example_target over UDP counts every refusal by its reason, foreign and replayed too.
- example_target against hardware_bridge (ros): the bridge configures against it and, once
  active, sends enabled commands the target takes; killed, the target's watchdog trips.

The C sources are built with ``-std=c99 -Wall -Wextra -Werror -pedantic`` (a warning fails
the build); the driver also with the undefined-behaviour sanitizer where the compiler has
it. Every process started runs in its own process group and is ended with it.
"""

import math
import os
import pathlib
import re
import shutil
import signal
import socket
import struct
import subprocess
import time
import zlib

from edob_hydraulics import node_runs
from edob_hydraulics.bench import emulator, protocol
from edob_hydraulics.core import config, simulation
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SOURCES = ROOT / 'docs' / 'bench_target'
DOC = ROOT / 'docs' / 'BENCH_PROTOCOL.md'
FLAGS = ('-std=c99', '-Wall', '-Wextra', '-Werror', '-pedantic', '-O2')
SANITIZE = ('-fsanitize=undefined', '-fno-sanitize-recover=all')
LOCALHOST = '127.0.0.1'
WAIT = 120.0      # [s] a generous deadline for each event, only so that nothing hangs
BUILD_TIMEOUT = 120.0
TARGET = 'example_target'
SUMMARY = re.compile(r'example_target: stopped: (?P<samples>\d+) samples, (?P<ok>\d+) commands '
                     r'ok \((?P<enabled>\d+) enabled\), refused: (?P<refused>.*?), lost '
                     r'commands \d+, watchdog trips (?P<trips>\d+), .* at the end: valve '
                     r'(?P<valve>armed|disarmed), flags (?P<flags>.*)$')
TRIP_MASK = protocol.STATUS_VALVE_ENABLED | protocol.STATUS_WATCHDOG_TRIPPED


# -- building ---------------------------------------------------------------------------------

def _compile(compiler, output, *sources, extra=()):
    return subprocess.run([compiler, *FLAGS, *extra, '-o', str(output),
                           *(str(SOURCES / source) for source in sources)],
                          capture_output=True, text=True, timeout=BUILD_TIMEOUT, check=False)


@pytest.fixture(scope='module')
def build(tmp_path_factory):
    """Return ``{'driver': path, 'target': path}`` built into a temporary directory."""
    compiler = shutil.which('cc') or shutil.which('gcc')
    if compiler is None:
        pytest.skip('no C compiler (cc or gcc) on PATH')
    out = tmp_path_factory.mktemp('bench_target')
    built = {}
    for name, main in (('driver', 'test_vectors.c'), ('target', 'example_target.c')):
        process = _compile(compiler, out / name, main, 'edob_bench.c')
        assert process.returncode == 0, f'{main}: {process.stderr}'
        built[name] = out / name
    # The same driver with the undefined-behaviour sanitizer, where the compiler has it.
    if _compile(compiler, out / 'driver_ubsan', 'test_vectors.c', 'edob_bench.c',
                extra=SANITIZE).returncode == 0:
        built['driver'] = out / 'driver_ubsan'
    return built


def _drive(build, requests):
    """Send ``requests`` (one line each) to the C driver; return its answer to each."""
    process = subprocess.run([str(build['driver'])], input=''.join(f'{r}\n' for r in requests),
                             capture_output=True, text=True, timeout=WAIT, check=False)
    assert process.returncode == 0, process.stderr
    answers = process.stdout.splitlines()
    assert len(answers) == len(requests), process.stdout + process.stderr
    return answers


def _hex(data):
    return data.hex() if data else '-'


def test_the_sources_build_without_a_warning(build):
    assert os.access(build['driver'], os.X_OK) and os.access(build['target'], os.X_OK)


# -- encoding ---------------------------------------------------------------------------------

def test_the_crc_is_that_of_zlib(build):
    texts = ['123456789', 'a', 'EDBM', 'x' * 300]
    answers = _drive(build, [f'crc {text}' for text in texts])
    assert answers[0] == 'cbf43926'   # the check value of the document
    assert answers == [f'{zlib.crc32(text.encode()):08x}' for text in texts]


def _doc_example(kind):
    text = DOC.read_text(encoding='utf-8')
    found = re.search(r'<!-- example: ' + kind + r' (?P<fields>[^>]*) -->\s*```text\n'
                      r'(?P<hex>[0-9a-f \n]+)```', text)
    assert found, f'no {kind} example in {DOC.name}'
    fields = dict(item.split('=') for item in found['fields'].split())
    return fields, bytes.fromhex(found['hex'].replace('\n', ' '))


def test_the_worked_examples_encode_alike_in_c_in_python_and_in_the_document(build):
    measured, measurement_bytes = _doc_example('measurement')
    commanded, command_bytes = _doc_example('command')
    counts = tuple(int(count) for count in measured['counts'].split(','))
    answers = _drive(build, [
        f'encode-measurement {measured["sequence"]} {measured["device_time_ns"]} '
        f'{measured["status"]} {measured["command_echo"]} {" ".join(map(str, counts))}',
        f'encode-command {commanded["sequence"]} {commanded["measurement_echo"]} '
        f'{commanded["voltage"]} {commanded["enable"]}'])
    python = (protocol.encode_measurement(int(measured['sequence']),
                                          int(measured['device_time_ns']),
                                          int(measured['status']),
                                          int(measured['command_echo']), counts),
              protocol.encode_command(int(commanded['sequence']),
                                      int(commanded['measurement_echo']),
                                      float(commanded['voltage']), bool(int(commanded['enable']))))
    assert answers == [python[0].hex(), python[1].hex()]
    assert answers == [measurement_bytes.hex(), command_bytes.hex()]


MEASUREMENTS = [
    (0, 0, 0, 0, (0, 0, 0, 0)),
    (2 ** 32 - 1, 2 ** 64 - 1, 0x3F, 2 ** 32 - 1, (-1, 65535, -2 ** 31, 2 ** 31 - 1)),
    (0x01020304, 0x0102030405060708, protocol.STATUS_WATCHDOG_TRIPPED, 7, (1, -2, 3, -4)),
]
COMMANDS = [(0, 0, 0.0, False), (1, 2 ** 32 - 1, -10.0, True), (2 ** 32 - 1, 5, 10.0, True),
            (7, 6, -0.0, True), (8, 7, 3.3, False), (9, 8, 1e-40, True),
            (10, 9, -9.999999, True)]


def test_packets_encode_and_decode_alike_in_c_and_python(build):
    requests = []
    for sequence, device_time, status, echo, counts in MEASUREMENTS:
        requests.append(f'encode-measurement {sequence} {device_time} {status} {echo} '
                        f'{" ".join(map(str, counts))}')
    for sequence, echo, voltage, enable in COMMANDS:
        requests.append(f'encode-command {sequence} {echo} {voltage!r} {int(enable)}')
    answers = _drive(build, requests)
    python = [protocol.encode_measurement(*fields) for fields in MEASUREMENTS]
    python += [protocol.encode_command(*fields) for fields in COMMANDS]
    assert answers == [packet.hex() for packet in python]

    decoded = _drive(build, [f'decode-measurement {p.hex()}' for p in python[:len(MEASUREMENTS)]]
                     + [f'decode-command {p.hex()}' for p in python[len(MEASUREMENTS):]])
    for answer, packet in zip(decoded, python):
        word, *fields = answer.split()
        assert word == 'ok', answer
        if len(packet) == protocol.MEASUREMENT_SIZE:
            ours = protocol.decode_measurement(packet)
            assert [int(field) for field in fields] == [
                ours.sequence, ours.device_time_ns, ours.status, ours.command_echo,
                *ours.counts]
        else:
            ours = protocol.decode_command(packet)
            assert (int(fields[0]), int(fields[1]), float.fromhex(fields[2]),
                    bool(int(fields[3]))) == (ours.sequence, ours.measurement_echo,
                                              ours.voltage, ours.enable)
            assert math.copysign(1.0, float.fromhex(fields[2])) == \
                math.copysign(1.0, ours.voltage)


@pytest.mark.parametrize('voltage', ['nan', 'inf', '-inf', '10.001', '-11'])
def test_a_bad_voltage_is_not_encoded_in_c_either(build, voltage):
    with pytest.raises(protocol.ProtocolError, match=protocol.BAD_VOLTAGE):
        protocol.encode_command(1, 1, float(voltage), True)
    assert _drive(build, [f'encode-command 1 1 {voltage} 1']) == [protocol.BAD_VOLTAGE]


# -- refusals ---------------------------------------------------------------------------------

def _with_crc(body):
    return body + struct.pack('<I', zlib.crc32(body))


def _flip(packet, offset):
    data = bytearray(packet)
    data[offset] ^= 0x01
    return bytes(data)


def _command_body(voltage=1.0, flags=1, version=1, magic=b'EDBC'):
    return struct.pack('<4sHHIIf', magic, version, flags, 7, 6, voltage)


def _raw_voltage(bits):
    """Return a command whose voltage field holds the float32 ``bits`` (a NaN's payload)."""
    return _with_crc(_command_body()[:16] + struct.pack('<I', bits))


_M = protocol.encode_measurement(7, 123_456_789, 0b101, 6, (0, 65535, -1, 2 ** 31 - 1))
_C = protocol.encode_command(7, 6, -3.25, True)
# Every row of the document's table of refused datagrams that a decoder judges (replayed
# and foreign are the session's and the transport's: test_example_target_counts_...).
REFUSED = {
    'measurement, empty': ('measurement', b'', protocol.WRONG_SIZE),
    'measurement, short': ('measurement', _M[:-1], protocol.WRONG_SIZE),
    'measurement, long': ('measurement', _M + b'\x00', protocol.WRONG_SIZE),
    'measurement, a command': ('measurement', _C, protocol.WRONG_SIZE),
    'measurement, foreign magic': ('measurement', _with_crc(b'XXXX' + _M[4:-4]),
                                   protocol.WRONG_MAGIC),
    'measurement, the command magic': ('measurement', _with_crc(b'EDBC' + _M[4:-4]),
                                       protocol.WRONG_MAGIC),
    'measurement, version 2': ('measurement', _with_crc(_M[:4] + b'\x02\x00' + _M[6:-4]),
                               protocol.WRONG_VERSION),
    'measurement, version 256': ('measurement', _with_crc(_M[:4] + b'\x00\x01' + _M[6:-4]),
                                 protocol.WRONG_VERSION),
    'measurement, three channels': ('measurement', _with_crc(_M[:6] + b'\x03\x00' + _M[8:-4]),
                                    protocol.WRONG_CHANNELS),
    'measurement, a flipped bit': ('measurement', _flip(_M, 30), protocol.BAD_CRC),
    'measurement, a flipped crc': ('measurement', _flip(_M, 47), protocol.BAD_CRC),
    'measurement, wrong magic before a bad crc': ('measurement', b'XXXX' + _M[4:],
                                                  protocol.WRONG_MAGIC),
    'measurement, channels before the crc': ('measurement', _M[:6] + b'\x05\x00' + _M[8:],
                                             protocol.WRONG_CHANNELS),
    'command, empty': ('command', b'', protocol.WRONG_SIZE),
    'command, short': ('command', _C[:23], protocol.WRONG_SIZE),
    'command, long': ('command', _C + b'\x00' * 8, protocol.WRONG_SIZE),
    'command, a measurement': ('command', _M, protocol.WRONG_SIZE),
    'command, foreign magic': ('command', _with_crc(b'ABCD' + _C[4:-4]), protocol.WRONG_MAGIC),
    'command, the measurement magic': ('command', _with_crc(b'EDBM' + _C[4:-4]),
                                       protocol.WRONG_MAGIC),
    'command, version 0': ('command', _with_crc(_C[:4] + b'\x00\x00' + _C[6:-4]),
                           protocol.WRONG_VERSION),
    'command, a flipped bit': ('command', _flip(_C, 17), protocol.BAD_CRC),
    'command, a flipped crc': ('command', _flip(_C, 20), protocol.BAD_CRC),
    'command, NaN': ('command', _with_crc(_command_body(math.nan)), protocol.BAD_VOLTAGE),
    'command, a NaN with a payload': ('command', _raw_voltage(0xFFC00001), protocol.BAD_VOLTAGE),
    'command, infinite': ('command', _with_crc(_command_body(-math.inf)), protocol.BAD_VOLTAGE),
    'command, beyond 10 V': ('command', _with_crc(_command_body(10.5)), protocol.BAD_VOLTAGE),
    'command, one float step beyond -10 V': ('command', _raw_voltage(0xC1200001),
                                             protocol.BAD_VOLTAGE),
    'command, version before the voltage': ('command', _with_crc(_command_body(math.nan,
                                                                               version=2)),
                                            protocol.WRONG_VERSION),
    'command, the crc before the voltage': ('command', _flip(_with_crc(_command_body(20.0)), 21),
                                            protocol.BAD_CRC),
}
# Valid after all: the edges the checks must let through.
ACCEPTED = {
    'command, exactly -10 V': _with_crc(_command_body(-10.0)),
    'command, other flag bits set': _with_crc(_command_body(flags=0xFFFE)),
    'command, a subnormal voltage': _raw_voltage(0x00000001),
}


def _python_reason(kind, data):
    decode = protocol.decode_measurement if kind == 'measurement' else protocol.decode_command
    try:
        decode(data)
    except protocol.ProtocolError as error:
        return error.reason
    return 'ok'


def test_every_refused_datagram_gets_the_reason_of_the_python_decoder(build):
    cases = list(REFUSED.values())
    answers = _drive(build, [f'decode-{kind} {_hex(data)}' for kind, data, _ in cases])
    got = dict(zip(REFUSED, answers))
    python = {name: _python_reason(kind, data) for name, (kind, data, _) in REFUSED.items()}
    assert got == python
    assert got == {name: reason for name, (_, _, reason) in REFUSED.items()}


def test_the_edges_of_the_checks_are_accepted_in_c_as_in_python(build):
    answers = _drive(build, [f'decode-command {data.hex()}' for data in ACCEPTED.values()])
    for (name, data), answer in zip(ACCEPTED.items(), answers):
        ours = protocol.decode_command(data)
        _, sequence, echo, voltage, enable = answer.split()
        assert (int(sequence), int(echo), float.fromhex(voltage), bool(int(enable))) == (
            ours.sequence, ours.measurement_echo, ours.voltage, ours.enable), name


# -- sequences --------------------------------------------------------------------------------

PAIRS = [(0, 2 ** 32 - 1), (2 ** 32 - 1, 0), (5, 5), (2 ** 31, 0), (0, 2 ** 31),
         (2 ** 31 - 1, 0), (2 ** 31 + 1, 0), (10, 2 ** 32 - 5), (123, 1_000_000)]


def test_the_sequence_comparison_is_that_of_rfc_1982_as_in_python(build):
    answers = _drive(build, [f'ahead {sequence} {last}' for sequence, last in PAIRS])
    assert [int(answer) for answer in answers] == [protocol.sequence_ahead(sequence, last)
                                                   for sequence, last in PAIRS]


TRACK = [10, 11, 15, 15, 14, 11, 16, 'reset', 3, 2 ** 32 - 2, 1, 2 ** 32 - 1, 2, 2 + 2 ** 31]


def test_the_sequence_tracker_is_protocols(build):
    tracker = protocol.SequenceTracker()
    expected = []
    for step in TRACK:
        if step == 'reset':
            tracker.reset()
            expected.append('reset')
            continue
        try:
            expected.append(f'ok {tracker.take(step)}')
        except protocol.ProtocolError as error:
            expected.append(error.reason)
    requests = ['track-reset' if step == 'reset' else f'track {step}' for step in TRACK]
    assert _drive(build, requests) == expected
    assert 'replayed' in expected and 'ok 3' in expected


# -- the watchdog -----------------------------------------------------------------------------

def _status(answer):
    """Return ``(sequence, status, trips, tripped_now, voltage)`` of a ``sample`` answer."""
    sequence, status, trips, now, voltage = answer.split()
    return int(sequence), int(status), int(trips), int(now), float.fromhex(voltage)


def test_the_watchdog_trips_as_documented(build):
    limit = emulator.emulator_settings(config.load_parameters())
    samples = int(round(limit.watchdog_time / limit.sample_time))
    assert samples == 10   # the document's 10 ms at 1 ms
    cmd = protocol.encode_command
    requests = ['target-init 10'] + ['sample'] * 11
    answers = _drive(build, requests)[1:]
    states = [_status(answer) for answer in answers]
    # Ten measurements go out without a command; at the eleventh it has tripped (power-up).
    assert [state[1] for state in states[:10]] == [0] * 10
    assert states[10][1:4] == (protocol.STATUS_WATCHDOG_TRIPPED, 1, 1)

    requests = ['target-init 10'] + ['sample'] * 12
    # Latched: a stream resuming with enable 1 does not drive the valve.
    requests += [f'command {cmd(100, 11, 2.5, True).hex()}', 'sample']
    # Enable 0 acknowledges (the flag clears), then enable 1 arms.
    requests += [f'command {cmd(101, 12, 0.0, False).hex()}', 'sample']
    requests += [f'command {cmd(102, 13, 2.5, True).hex()}', 'sample']
    # Armed, fed every sample: it never trips.
    for k in range(30):
        requests += [f'command {cmd(103 + k, 14 + k, 2.5, True).hex()}', 'sample']
    # Silent: armed for ten measurements after the last command, tripped at the eleventh.
    requests += ['sample'] * 11
    answers = _drive(build, requests)[1:]
    taken = answers[12::2][:33]
    assert taken == ['ok'] * 33
    resumed, acknowledged, armed = (_status(answers[k]) for k in (13, 15, 17))
    assert resumed[1:3] == (protocol.STATUS_WATCHDOG_TRIPPED, 1) and resumed[4] == 0.0
    assert acknowledged[1:3] == (0, 1) and acknowledged[4] == 0.0
    assert armed[1:3] == (protocol.STATUS_VALVE_ENABLED, 1) and armed[4] == 2.5
    fed = [_status(answer) for answer in answers[19:79:2]]
    assert all(state[1:3] == (protocol.STATUS_VALVE_ENABLED, 1) for state in fed)
    after = [_status(answer) for answer in answers[77:88]]   # from the last command's sample
    assert all(state[1] == protocol.STATUS_VALVE_ENABLED and state[4] == 2.5
               for state in after[:10])
    assert after[10][1:5] == (protocol.STATUS_WATCHDOG_TRIPPED, 2, 1, 0.0)


def _session_script(sequence_now):
    """
    Return the watchdog and session steps: ``('sample', skipped)`` or ``('command', bytes)``.

    ``sequence_now()`` is the sequence of the newest measurement, for a command to answer.
    """
    def command(sequence, enable, echo=None, voltage=2.5):
        return lambda: ('command', protocol.encode_command(
            sequence, sequence_now() if echo is None else echo, voltage, enable))

    def sample(skipped=0):
        return lambda: ('sample', skipped)

    steps = [sample()] * 12                             # the power-up trip
    steps += [command(100, True), sample()]             # enable 1 alone: still tripped
    steps += [command(101, False), sample(), command(102, True), sample()]   # re-armed
    steps += [command(102, True), command(101, False), sample()]            # replays
    steps += [sample()] * 11                            # silent: tripped while armed
    steps += [command(103, True, echo=3), command(103, False, echo=3)]      # too old to start
    steps += [command(7, False), sample(), command(8, True), sample()]      # a new session
    steps += [command(9, True, echo=0), sample(2), command(12, True), sample()]
    steps += [command(13, True, voltage=-10.0), command(15, True, voltage=-1.25)]   # a gap
    steps += [sample(), sample()]
    return steps


def test_the_watchdog_and_the_session_follow_the_emulator_sample_for_sample(build):
    rig = emulator.RigEmulator.from_values(config.load_parameters())
    python = []
    script = _session_script(lambda: rig.sequence)
    packets = []
    for index, make in enumerate(script):
        kind, value = make()
        now = index * 1_000_000
        if kind == 'sample':
            packet = protocol.decode_measurement(rig.sample(now, value))
            python.append((packet.sequence, packet.status & TRIP_MASK,
                           rig.counters['watchdog_trips'], rig.applied_voltage))
            packets.append(f'sample {value}')
        else:
            dropped = dict(rig.counters['dropped'])
            taken = rig.on_command(value, now)
            reason = 'ok' if taken is not None else next(
                key for key, count in rig.counters['dropped'].items() if count > dropped[key])
            python.append(reason)
            packets.append(f'command {value.hex()}')
    answers = _drive(build, ['target-init 10', *packets])[1:]
    c = []
    for request, answer in zip(packets, answers):
        if request.startswith('sample'):
            sequence, status, trips, _, voltage = _status(answer)
            c.append((sequence, status & TRIP_MASK, trips, voltage))
        else:
            c.append(answer)
    assert c == python
    assert python.count('replayed') == 4 and python[-1][2] == 2


# -- example_target over UDP ------------------------------------------------------------------

class _Process:
    """A process in its own process group, its output in a log file."""

    def __init__(self, command, log_path, env=None):
        self.name = pathlib.Path(command[0]).name
        self.log_path = str(log_path)
        self._log = open(self.log_path, 'w', encoding='utf-8')
        self.process = subprocess.Popen([str(part) for part in command], stdout=self._log,
                                        stderr=subprocess.STDOUT, start_new_session=True,
                                        env=env)

    def lines(self):
        with open(self.log_path, encoding='utf-8', errors='replace') as stream:
            return stream.read().splitlines()

    def wait_for(self, text, after=0):
        """Return ``(line, index)`` of the first log line past ``after`` containing ``text``."""
        deadline = time.monotonic() + WAIT
        while time.monotonic() < deadline:
            for index, line in enumerate(self.lines()[after:], after):
                if text in line:
                    return line, index
            if self.process.poll() is not None and not any(
                    text in line for line in self.lines()[after:]):
                raise AssertionError(f'{self.name} exited ({self.process.returncode}) without '
                                     f'{text!r}; see {self.log_path}')
            time.sleep(0.02)
        raise AssertionError(f'{self.name}: no {text!r} within {WAIT} s; see {self.log_path}')

    def stop(self, number=signal.SIGINT):
        """Signal the group, SIGKILL it if it does not end; return the exit code."""
        try:
            for each in (number, signal.SIGKILL):
                try:
                    os.killpg(self.process.pid, each)
                except ProcessLookupError:
                    break
                try:
                    self.process.wait(10.0)
                    break
                except subprocess.TimeoutExpired:
                    continue
            self.process.wait()
        finally:
            self._log.close()
        return self.process.returncode


def _summary(process):
    found = [SUMMARY.search(line) for line in process.lines()]
    found = [match for match in found if match]
    assert found, f'no summary line; see {process.log_path}'
    match = found[-1]
    refused = {reason: int(count) for reason, count in
               (item.rsplit(' ', 1) for item in match['refused'].split(', '))}
    return match, refused


def _listening_port(process):
    line, _ = process.wait_for(f'{TARGET}: listening on ')
    return int(line.rsplit(':', 1)[1])


def _receive_until(sock, condition):
    """Return the first measurement from ``sock`` that meets ``condition``."""
    deadline = time.monotonic() + WAIT
    while time.monotonic() < deadline:
        packet = protocol.decode_measurement(sock.recv(4096))
        if condition(packet):
            return packet
    raise AssertionError('the target never sent the measurement waited for')


def test_example_target_runs_its_duration_and_trips_at_power_up(build, tmp_path):
    target = _Process([build['target'], f'{LOCALHOST}:0', f'{LOCALHOST}:9', '0.2'],
                      tmp_path / 'target.log')
    try:
        assert target.process.wait(WAIT) == 0
    finally:
        target.stop()
    match, refused = _summary(target)
    samples = int(match['samples'])
    assert samples > 0 and int(match['ok']) == 0 and not any(refused.values())
    # No bridge: tripped once ten measurements went out (fewer on a host that overran).
    assert int(match['trips']) == (1 if samples > 10 else 0)
    assert match['valve'] == 'disarmed'


def test_example_target_counts_every_refusal_by_its_reason(build, tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as bridge, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger:
        bridge.bind((LOCALHOST, 0))
        bridge.settimeout(WAIT)
        stranger.bind((LOCALHOST, 0))
        # A watchdog of 10^5 samples: nothing here depends on how fast the host answers.
        target = _Process([build['target'], f'{LOCALHOST}:0',
                           f'{LOCALHOST}:{bridge.getsockname()[1]}', '0', '100000'],
                          tmp_path / 'target.log')
        try:
            address = (LOCALHOST, _listening_port(target))
            newest = _receive_until(bridge, lambda packet: True)
            assert newest.status & protocol.STATUS_WATCHDOG_TRIPPED == 0
            assert newest.counts[1:] == (5599, 10929, 46762)
            bridge.sendto(protocol.encode_command(1, newest.sequence, 0.0, False), address)
            _receive_until(bridge, lambda packet: packet.command_echo == 1)
            for sequence in (50, 51):   # valid, but not from the bridge's address
                stranger.sendto(protocol.encode_command(sequence, newest.sequence, 1.0, True),
                                address)
            refused = [b'', _M, _C + b'\x00', _with_crc(b'ABCD' + _C[4:-4]),
                       _with_crc(_C[:4] + b'\x02\x00' + _C[6:-4]), _flip(_C, 9),
                       _with_crc(_command_body(math.nan)), _with_crc(_command_body(10.5)),
                       protocol.encode_command(1, newest.sequence, 0.0, False),   # again
                       protocol.encode_command(0, newest.sequence, 0.0, False)]   # behind
            for data in refused:
                bridge.sendto(data, address)
            bridge.sendto(protocol.encode_command(2, newest.sequence, 1.0, True), address)
            armed = _receive_until(bridge, lambda packet: packet.command_echo == 2)
            assert armed.status & TRIP_MASK == protocol.STATUS_VALVE_ENABLED
        finally:
            code = target.stop(signal.SIGTERM)
    assert code == 0
    match, counts = _summary(target)
    assert counts == {'wrong_size': 3, 'wrong_magic': 1, 'wrong_version': 1, 'bad_crc': 1,
                      'bad_voltage': 2, 'replayed': 2, 'foreign': 2}
    assert (int(match['ok']), int(match['enabled'])) == (2, 1)
    assert match['valve'] == 'armed' and match['flags'] == 'valve_enabled'
    assert any('valve armed at sample' in line for line in target.lines())


# -- example_target against hardware_bridge ---------------------------------------------------

@pytest.mark.ros
def test_example_target_against_hardware_bridge(build, tmp_path, ros_domain):
    values = simulation.configure(config.load_parameters(overrides=['clock_mode=realtime']),
                                  'edobnc')
    ports = node_runs.free_udp_ports(2)
    sections = node_runs.overlay(values, 'edobnc', 0.0, str(tmp_path / 'bag'), 'mcap',
                                 plant='bench', ports=ports)
    sections['hardware_bridge']['ros__parameters']['bridge.start_subscribers'] = 0
    run_params = tmp_path / 'run_params.yaml'
    node_runs.write_overlay(run_params, sections)
    logs = tmp_path / 'logs'
    logs.mkdir()
    target = _Process([build['target'], f'{LOCALHOST}:{ports[0]}', f'{LOCALHOST}:{ports[1]}'],
                      logs / f'{TARGET}.log')
    bridge = None
    try:
        _listening_port(target)
        bridge = node_runs.NodeProcess('hardware_bridge',
                                       [config.default_params_file(), str(run_params)],
                                       str(logs), node_runs.environment(ros_domain))
        line, _ = _wait_for_log(bridge, 'configured: target ')
        assert f'configured: target {LOCALHOST}:{ports[0]} answers (protocol version 1)' in line
        _wait_for_log(bridge, 'active: the run starts at sample 0')
        _, armed_at = target.wait_for('valve armed at sample')
        os.killpg(bridge.process.pid, signal.SIGKILL)   # no safe value, no goodbye
        bridge.process.wait(WAIT)
        # Armed, then no command: the target's own watchdog trips (a late bridge may have
        # tripped it already, before the kill; it stays latched either way).
        target.wait_for('watchdog tripped at sample', after=armed_at)
    finally:
        if bridge is not None:
            bridge.stop()
        code = target.stop()
    assert code == 0
    match, refused = _summary(target)
    assert int(match['enabled']) > 0, 'the active bridge sent enabled commands, taken'
    assert int(match['trips']) >= 1
    assert match['valve'] == 'disarmed' and 'watchdog_tripped' in match['flags']
    assert refused['foreign'] == 0


def _wait_for_log(process, text):
    deadline = time.monotonic() + WAIT
    while time.monotonic() < deadline:
        with open(process.log_path, encoding='utf-8', errors='replace') as stream:
            lines = stream.read().splitlines()
        for index, line in enumerate(lines):
            if text in line:
                return line, index
        if process.poll() is not None:
            raise AssertionError(f'{process.name} exited ({process.poll()}); see '
                                 f'{process.log_path}')
        time.sleep(0.05)
    raise AssertionError(f'{process.name}: no {text!r} within {WAIT} s; see {process.log_path}')
