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
The bridge's session with the target (bench/session.py), without ROS: what each packet says.

The handshake and its refusals, arming and its refusals, the answers disarmed (the safe
value, enable 0) and armed (the controller's command for the newest sample, the held one
when the next measurement comes first), the stale label, the e-stop and its reset, the end
of the run, and the valve's null as the safe value.
"""

import threading

from edob_hydraulics.bench import bridge, protocol, session
from edob_hydraulics.bench import supervisor as safety
import pytest

TS = 0.001
NS = 1_000_000
NOW = 1_700_000_000_000_000_000
SCALES = tuple(bridge.scale_of(offset, span) for offset, span in (
    (0.0, 0.7), (0.0, 3.5e7), (0.0, 3.5e7), (0.0, 3.5e7)))
COUNTS = (32768, 5617, 11035, 46810)   # mid-stroke, 3.0e6, 5.9e6, 2.5e7 Pa


class FakeTransport:
    """Records what is sent; ``receive`` hands out the datagrams queued in ``incoming``."""

    def __init__(self, incoming=()):
        self.sent = []
        self.incoming = list(incoming)
        self.foreign = 0
        self.closed = False

    def send(self, packet):
        command = protocol.decode_command(packet)   # the packet carries float32 volts
        self.sent.append(command.__class__(command.sequence, command.measurement_echo,
                                           round(command.voltage, 6), command.enable))

    def receive(self, timeout):
        return (self.incoming.pop(0), ('127.0.0.1', 1)) if self.incoming else None

    def close(self):
        self.closed = True


class Listener(session.SessionListener):
    """Keeps what the session says."""

    def __init__(self):
        self.samples, self.records, self.trips, self.statuses = [], [], [], []

    def publish_sample(self, sample):
        self.samples.append(sample.sample)

    def publish_record(self, sample, applied, requested, enabled, mask):
        self.records.append((sample.sample, applied, requested, enabled, mask))

    def trips_changed(self, trips, started, cleared):
        self.trips.append((set(started), set(cleared)))

    def device_status_changed(self, status):
        self.statuses.append(status)


class Clock:
    """A monotonic clock the test moves."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def packet(sequence, status=0, counts=COUNTS):
    return protocol.encode_measurement(sequence, sequence * NS, status, 0, counts)


def make(safe_command=0.0, run_samples=0, timeout_samples=5):
    listener, clock = Listener(), Clock()
    limits = safety.SupervisorSettings(sample_time=TS, stroke=0.7,
                                       command_timeout_samples=timeout_samples,
                                       safe_command=safe_command)
    bridge_session = session.BridgeSession(bridge.BridgeSettings(TS, SCALES), limits, listener,
                                           run_samples, clock=clock)
    transport = FakeTransport()
    bridge_session.start(transport)
    return bridge_session, transport, listener, clock


def test_the_handshake_succeeds_on_a_valid_measurement_and_sends_the_safe_value_meanwhile():
    bridge_session, _, listener, _ = make(safe_command=0.25)
    transport = FakeTransport([b'junk', packet(5, status=protocol.STATUS_WATCHDOG_TRIPPED)])
    assert bridge_session.handshake(transport, 1.0, threading.Event()) is None
    assert transport.sent and all(not command.enable and command.voltage == 0.25
                                  for command in transport.sent)
    assert listener.statuses[-1] == protocol.STATUS_WATCHDOG_TRIPPED   # arming judges it


def test_the_handshake_names_a_wrong_version_and_silence():
    bridge_session, _, _, clock = make()
    wrong = bytearray(packet(1))
    wrong[4:6] = (7).to_bytes(2, 'little')

    class Ticking(FakeTransport):

        def receive(self, timeout):
            clock.now += 0.3
            return super().receive(timeout)

    reason = bridge_session.handshake(Ticking([bytes(wrong)]), 1.0, threading.Event(), 'rig:1')
    assert reason == f'protocol version 7 from rig:1, expected {protocol.VERSION}'
    assert bridge_session.handshake(Ticking(), 1.0, threading.Event(), 'rig:1') == \
        'no answer from rig:1 within 1 s'


def test_the_handshake_gives_up_at_once_on_a_stop_request():
    bridge_session, _, _, _ = make()
    stop = threading.Event()
    stop.set()
    assert 'interrupted' in bridge_session.handshake(FakeTransport(), 60.0, stop)


def test_disarmed_the_newest_measurement_is_answered_with_the_safe_value_enable_0():
    bridge_session, transport, listener, _ = make(safe_command=-0.1)
    outcome = bridge_session.take_batch([packet(1), packet(2), packet(3)], NOW)
    assert outcome == session.PUBLISHED
    assert listener.samples == [0, 1, 2]                  # every sample published
    assert [(c.measurement_echo, c.voltage, c.enable) for c in transport.sent] == \
        [(3, -0.1, False)]                                # the newest answered, once
    assert listener.records == [(2, -0.1, -0.1, False, 0)]


def test_arming_is_refused_while_latched_faulted_or_silent():
    bridge_session, _, _, clock = make()
    bridge_session.estop('test')
    assert 'e-stop is latched' in bridge_session.arm(1.0)
    bridge_session.reset()
    bridge_session.take_batch([packet(1, status=protocol.STATUS_WATCHDOG_TRIPPED)], NOW)
    assert 'watchdog_tripped' in bridge_session.arm(1.0)
    bridge_session.take_batch([packet(2)], NOW)
    clock.now += 2.0
    assert 'no measurement from the target' in bridge_session.arm(1.0)
    bridge_session.take_batch([packet(3)], NOW)
    assert bridge_session.arm(1.0) is None and bridge_session.active


def armed(**changes):
    bridge_session, transport, listener, clock = make(**changes)
    bridge_session.take_batch([packet(1)], NOW)
    assert bridge_session.arm(1.0) is None
    transport.sent.clear()
    return bridge_session, transport, listener, clock


def test_armed_the_command_for_the_newest_sample_answers_it_at_once():
    bridge_session, transport, listener, _ = armed()
    bridge_session.take_batch([packet(2)], NOW)
    assert transport.sent == []                            # waits for its command
    assert bridge_session.command(0, 1.5) is None
    assert [(c.measurement_echo, c.voltage, c.enable) for c in transport.sent] == \
        [(2, 1.5, True)]
    assert listener.records[-1] == (0, 1.5, 1.5, True, 0)


def test_a_command_that_comes_after_the_next_measurement_goes_out_held_answering_that_one():
    bridge_session, transport, _, _ = armed()
    bridge_session.take_batch([packet(2)], NOW)
    bridge_session.take_batch([packet(3)], NOW)            # no command for sample 0 came
    assert [c.measurement_echo for c in transport.sent] == [3]
    assert bridge_session.responder.late == 1
    bridge_session.command(0, 2.0)                         # sample 0's: only held now
    assert len(transport.sent) == 1
    bridge_session.command(1, 2.5)                         # the pending sample's own
    assert [(c.measurement_echo, c.voltage) for c in transport.sent[1:]] == [(3, 2.5)]


def test_a_command_labelled_beyond_the_timeout_or_ahead_is_refused_as_stale():
    bridge_session, transport, _, _ = armed(timeout_samples=3)
    for sequence in range(2, 12):
        bridge_session.take_batch([packet(sequence)], NOW)
    reason, text = bridge_session.command(2, 1.0)
    assert reason == session.STALE_LABEL and 'sample 2 at sample 9' in text
    assert bridge_session.command(50, 1.0)[0] == session.STALE_LABEL
    assert bridge_session.supervisor.commands == 0


def test_the_estop_answers_the_pending_sample_disarmed_and_reset_releases_it():
    bridge_session, transport, listener, _ = armed(safe_command=0.05)
    bridge_session.take_batch([packet(2)], NOW)
    assert bridge_session.estop('button') is True
    assert bridge_session.estop('again') is False
    answer = transport.sent[-1]
    assert (answer.measurement_echo, answer.voltage, answer.enable) == (2, 0.05, False)
    assert safety.ESTOP in bridge_session.trips
    bridge_session.take_batch([packet(3)], NOW)
    bridge_session.command(1, 3.0)
    assert not transport.sent[-1].enable                   # latched: still disarmed
    assert bridge_session.reset() is True and safety.ESTOP not in bridge_session.trips
    bridge_session.take_batch([packet(4)], NOW)
    bridge_session.command(2, 3.0)
    assert transport.sent[-1].enable


def test_the_run_ends_disarmed_at_its_length():
    bridge_session, transport, listener, _ = armed(run_samples=3)
    assert bridge_session.take_batch([packet(2), packet(3), packet(4), packet(5)], NOW) == \
        session.FINISHED
    assert listener.samples[-3:] == [0, 1, 2]              # the run's samples, no more
    assert not bridge_session.active and not transport.sent[-1].enable
    assert bridge_session.take_batch([packet(6)], NOW) == session.NOTHING


def test_disarm_and_close_send_the_safe_value_and_close_once():
    bridge_session, transport, _, _ = armed(safe_command=0.2)
    assert bridge_session.close() is True
    assert transport.closed and (transport.sent[-1].voltage, transport.sent[-1].enable) == \
        (0.2, False)
    assert bridge_session.close() is False


def test_the_figures_count_the_stream():
    bridge_session, _, _, _ = armed()
    bridge_session.take_batch([packet(2), packet(3)], NOW)
    figures = bridge_session.figures()
    assert figures['measurements_skipped'] == 1 and figures['samples'] == 3
    assert 'skipped' in bridge_session.stream_text()


@pytest.mark.parametrize('safe_command', [0.0, 0.3, -0.3])
def test_a_trip_sends_the_valves_null(safe_command):
    bridge_session, transport, listener, _ = armed(safe_command=safe_command)
    far_out = (65535,) + COUNTS[1:]                         # the rod beyond the soft limit
    bridge_session.take_batch([packet(2, counts=far_out)], NOW)
    bridge_session.command(0, 5.0)
    assert transport.sent[-1].voltage == pytest.approx(safe_command)
    assert listener.records[-1][4] & safety.TRIP_BITS[safety.STROKE_LIMIT]
    assert ({safety.STROKE_LIMIT}, set()) in listener.trips
