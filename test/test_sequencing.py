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
The protocol logic of the nodes (edob_hydraulics/sequencing), without ROS.

SampleGate, ControllerSequencer, ObserverSequencer, LockstepPlant, RealtimePlant and the
controller's CommandWatchdog are fed sample counters, stamps and times by hand: repeats,
skips, gaps, restarts (the counter going back), stale data, out-of-order arrival, forged
counters, the plant's resend, stall, deadline and command-timeout rules, and the watchdog's
conditions. Each case takes microseconds.
"""

from edob_hydraulics.sequencing import controller as controller_sequencing
from edob_hydraulics.sequencing import (ControllerSequencer, gate, GateSettings, LockstepPlant,
                                        LockstepSettings, ObserverSequencer, RealtimePlant,
                                        RealtimeSettings)
from edob_hydraulics.sequencing import observer as observer_sequencing
from edob_hydraulics.sequencing import plant as plant_sequencing
from edob_hydraulics.sequencing import watchdog
import numpy as np
import pytest

SAMPLE_NS = 1_000_000            # 1 ms
LOCKSTEP = GateSettings(sample_ns=SAMPLE_NS, lockstep=True, window=100, confirm=3)
REALTIME = GateSettings(sample_ns=SAMPLE_NS, lockstep=False, window=100, confirm=3,
                        future_tolerance_ns=10 * SAMPLE_NS)


def stamp(sample):
    """Return the lockstep stamp of a sample."""
    return sample * SAMPLE_NS


def measurement(sample):
    """Return a distinguishable measurement of a sample."""
    return np.array([float(sample), 0.0, 1.0e6, 2.0e6])


# -- SampleGate -------------------------------------------------------------------------------

def test_gate_takes_a_run_of_samples():
    sample_gate = gate.SampleGate(LOCKSTEP)
    verdicts = [sample_gate.judge(k, stamp(k)) for k in range(5)]
    assert verdicts == [gate.START] + [gate.NEXT] * 4
    assert sample_gate.last_sample == 4


def test_gate_knows_a_repeat():
    sample_gate = gate.SampleGate(LOCKSTEP)
    sample_gate.judge(7, stamp(7))
    assert sample_gate.judge(7, stamp(7)) == gate.REPEAT
    assert sample_gate.last_sample == 7


def test_gate_takes_a_gap_within_the_window():
    sample_gate = gate.SampleGate(LOCKSTEP)
    sample_gate.judge(10, stamp(10))
    assert sample_gate.judge(60, stamp(60)) == gate.GAP
    assert sample_gate.last_sample == 60


def test_lockstep_gate_refuses_a_stamp_that_is_not_k_sample_times():
    sample_gate = gate.SampleGate(LOCKSTEP)
    sample_gate.judge(10, stamp(10))
    assert sample_gate.judge(11, stamp(11) + 1) == gate.INCONSISTENT_STAMP
    assert sample_gate.judge(10 ** 15, stamp(3)) == gate.INCONSISTENT_STAMP
    assert sample_gate.last_sample == 10


def test_forged_jump_is_dropped_and_the_real_samples_go_on():
    """One forged sample 1e15 (stamp consistent with it) cannot freeze the loop."""
    sample_gate = gate.SampleGate(LOCKSTEP)
    for k in range(3):
        sample_gate.judge(k, stamp(k))
    forged = 10 ** 15
    assert sample_gate.judge(forged, stamp(forged)) == gate.SAMPLE_JUMP
    assert sample_gate.judge(3, stamp(3)) == gate.NEXT
    assert sample_gate.judge(4, stamp(4)) == gate.NEXT


def test_a_confirmed_jump_is_a_resync():
    """A node stopped for longer than the window catches up once the jump is confirmed."""
    sample_gate = gate.SampleGate(REALTIME)
    sample_gate.judge(0, stamp(0))
    verdicts = [sample_gate.judge(k, stamp(k)) for k in (5000, 5001, 5002, 5003)]
    assert verdicts == [gate.SAMPLE_JUMP, gate.SAMPLE_JUMP, gate.RESYNC, gate.NEXT]


def test_unconfirmed_jumps_stay_dropped():
    sample_gate = gate.SampleGate(REALTIME)
    sample_gate.judge(0, stamp(0))
    verdicts = [sample_gate.judge(k, stamp(k)) for k in (5000, 9000, 5001, 12000)]
    assert verdicts == [gate.SAMPLE_JUMP] * 4
    assert sample_gate.last_sample == 0


@pytest.mark.parametrize('settings', [LOCKSTEP, REALTIME], ids=['lockstep', 'realtime'])
def test_counter_going_back_is_a_restart(settings):
    sample_gate = gate.SampleGate(settings)
    for k in range(100, 110):
        sample_gate.judge(k, stamp(k))
    assert sample_gate.judge(0, stamp(0)) == gate.RESTART
    assert sample_gate.judge(1, stamp(1)) == gate.NEXT


def test_realtime_stamp_going_back_is_a_restart():
    """Realtime stamps are wall time: the same counter with an older stamp is a new run."""
    sample_gate = gate.SampleGate(REALTIME)
    sample_gate.judge(5, 50 * SAMPLE_NS)
    assert sample_gate.judge(6, 40 * SAMPLE_NS) == gate.RESTART


def test_realtime_stamp_from_the_future_is_dropped():
    sample_gate = gate.SampleGate(REALTIME)
    now = 1_000 * SAMPLE_NS
    assert sample_gate.judge(1, now, now_ns=now) == gate.START
    assert sample_gate.judge(2, now + 11 * SAMPLE_NS, now_ns=now) == gate.FUTURE_STAMP
    assert sample_gate.judge(2, now + 5 * SAMPLE_NS, now_ns=now) == gate.NEXT


# -- ControllerSequencer ----------------------------------------------------------------------

def test_controller_without_observer_computes_each_sample_once():
    sequence = ControllerSequencer(LOCKSTEP, needs_estimates=False)
    for k in range(3):
        assert sequence.on_measurement(k, stamp(k), measurement(k)) in gate.TAKEN
        ready = sequence.next_ready()
        assert ready[0] == k and ready[3] is None
        assert sequence.next_ready() is None
    assert sequence.on_measurement(2, stamp(2), measurement(2)) == gate.REPEAT
    assert sequence.next_ready() is None


@pytest.mark.parametrize('estimates_first', [False, True])
def test_controller_pairs_measurement_and_estimates_in_either_order(estimates_first):
    sequence = ControllerSequencer(LOCKSTEP, needs_estimates=True)
    estimates = np.arange(5.0)
    if estimates_first:
        assert sequence.on_estimates(0, stamp(0), estimates)
    sequence.on_measurement(0, stamp(0), measurement(0))
    if not estimates_first:
        assert sequence.next_ready() is None   # lockstep waits for the observer
        assert sequence.waiting_for_estimates
        sequence.on_estimates(0, stamp(0), estimates)
    sample, stamp_ns, taken, paired, age = sequence.next_ready()
    assert age == 0
    assert (sample, stamp_ns) == (0, stamp(0))
    np.testing.assert_array_equal(taken, measurement(0))
    np.testing.assert_array_equal(paired, estimates)
    assert not sequence.waiting_for_estimates


def test_controller_refuses_stale_estimates():
    sequence = ControllerSequencer(LOCKSTEP, needs_estimates=True)
    sequence.on_measurement(5, stamp(5), measurement(5))
    sequence.on_estimates(5, stamp(5), np.zeros(5))
    sequence.next_ready()
    assert not sequence.on_estimates(5, stamp(5), np.ones(5))    # already computed
    assert not sequence.on_estimates(3, stamp(3), np.ones(5))    # older still
    assert sequence.counts[controller_sequencing.STALE_ESTIMATES] == 2


def test_controller_pairs_only_equal_stamps():
    sequence = ControllerSequencer(REALTIME, needs_estimates=True)
    sequence.on_measurement(1, 100 * SAMPLE_NS, measurement(1))
    sequence.on_estimates(1, 99 * SAMPLE_NS, np.zeros(5))        # same counter, other run
    assert sequence.next_ready() is None
    assert sequence.counts[controller_sequencing.ESTIMATE_STAMP_MISMATCH] == 1


def measured(sequence, *samples):
    """Feed the measurements of ``samples``; return the sequence."""
    for sample in samples:
        sequence.on_measurement(sample, stamp(sample), measurement(sample))
    return sequence


def test_realtime_controller_skips_a_sample_whose_estimates_never_came():
    sequence = measured(ControllerSequencer(REALTIME, needs_estimates=True), 1, 2)
    assert sequence.next_ready() is None
    sequence.on_estimates(2, stamp(2), np.zeros(5))
    assert sequence.next_ready()[0] == 2
    assert sequence.counts[controller_sequencing.SKIPPED_NO_ESTIMATES] == 1


def test_realtime_controller_computes_with_the_newest_young_estimates():
    """The command of k goes out with the estimates of k - 1 when k's are not in yet."""
    sequence = ControllerSequencer(REALTIME, needs_estimates=True, estimate_age=3)
    measured(sequence, 1)
    sequence.on_estimates(1, stamp(1), np.full(5, 1.0))
    assert sequence.next_ready()[3][0] == 1.0
    measured(sequence, 2)
    sample, _, _, estimates, age = sequence.next_ready()
    assert (sample, age, estimates[0]) == (2, 1, 1.0)
    assert sequence.on_estimates(2, stamp(2), np.full(5, 2.0))   # late, still of use
    measured(sequence, 3)
    assert sequence.next_ready()[4] == 1                           # the estimates of 2
    measured(sequence, 9)   # nothing young enough for 9: it waits
    assert sequence.next_ready() is None
    assert sequence.counts[controller_sequencing.ESTIMATES_OLDER] == 2


def test_lockstep_ignores_the_estimate_age():
    sequence = ControllerSequencer(LOCKSTEP, needs_estimates=True, estimate_age=3)
    measured(sequence, 1)
    sequence.on_estimates(1, stamp(1), np.zeros(5))
    sequence.next_ready()
    measured(sequence, 2)
    assert sequence.next_ready() is None                          # waits for its own


def test_lockstep_controller_never_skips():
    sequence = measured(ControllerSequencer(LOCKSTEP, needs_estimates=True), 1, 2)
    sequence.on_estimates(2, stamp(2), np.zeros(5))
    assert sequence.next_ready() is None                          # waits for sample 1's
    sequence.on_estimates(1, stamp(1), np.ones(5))
    assert [sequence.next_ready()[0], sequence.next_ready()[0]] == [1, 2]


def test_controller_restart_forgets_the_old_run():
    sequence = ControllerSequencer(LOCKSTEP, needs_estimates=True)
    for k in range(10, 13):
        sequence.on_measurement(k, stamp(k), measurement(k))
        sequence.on_estimates(k, stamp(k), np.zeros(5))
        sequence.next_ready()
    sequence.on_estimates(13, stamp(13), np.zeros(5))   # the old run's, never used
    assert sequence.on_measurement(0, stamp(0), measurement(0)) == gate.RESTART
    assert sequence.last_computed is None
    assert sequence.next_ready() is None                # no estimates of the new run yet
    sequence.on_estimates(0, stamp(0), np.ones(5))
    assert sequence.next_ready()[0] == 0
    assert sequence.counts[gate.RESTART] == 1


def test_controller_counts_the_forged_and_goes_on():
    sequence = ControllerSequencer(LOCKSTEP, needs_estimates=False)
    sequence.on_measurement(0, stamp(0), measurement(0))
    sequence.next_ready()
    forged = 10 ** 15
    assert sequence.on_measurement(forged, stamp(forged), measurement(0)) == gate.SAMPLE_JUMP
    assert sequence.next_ready() is None
    sequence.on_measurement(1, stamp(1), measurement(1))
    assert sequence.next_ready()[0] == 1
    assert sequence.counts[gate.SAMPLE_JUMP] == 1


# -- ObserverSequencer ------------------------------------------------------------------------

def steps(sequence):
    """Return every step the observer sequencer has ready."""
    found = []
    step = sequence.next_step()
    while step is not None:
        found.append(step)
        step = sequence.next_step()
    return found


def test_observer_outputs_then_waits_for_s_then_advances():
    sequence = ObserverSequencer(LOCKSTEP)
    sequence.on_measurement(0, stamp(0), measurement(0))
    assert [step[:2] for step in steps(sequence)] == [(observer_sequencing.OUTPUT, 0)]
    sequence.on_measurement(1, stamp(1), measurement(1))
    assert steps(sequence) == []                       # eq. 26 needs s_0 first
    sequence.on_sliding_variable(0, 0.25)
    found = steps(sequence)
    assert [step[:2] for step in found] == [(observer_sequencing.UPDATE, 0),
                                            (observer_sequencing.OUTPUT, 1)]
    assert found[0][3] == 0.25


def test_observer_takes_s_before_its_measurement():
    sequence = ObserverSequencer(LOCKSTEP)
    sequence.on_measurement(0, stamp(0), measurement(0))
    steps(sequence)
    sequence.on_sliding_variable(0, 0.1)
    sequence.on_sliding_variable(1, 0.2)               # s_1 ahead of measurement 1
    sequence.on_measurement(1, stamp(1), measurement(1))
    found = steps(sequence)   # s_1 is in already: the state moves on to sample 2 at once
    assert [step[:2] for step in found] == [(observer_sequencing.UPDATE, 0),
                                            (observer_sequencing.OUTPUT, 1),
                                            (observer_sequencing.UPDATE, 1)]
    assert [found[0][3], found[2][3]] == [0.1, 0.2]


def test_observer_repeat_and_stale_s():
    sequence = ObserverSequencer(LOCKSTEP)
    sequence.on_measurement(0, stamp(0), measurement(0))
    steps(sequence)
    assert sequence.on_measurement(0, stamp(0), measurement(0)) == gate.REPEAT
    sequence.on_sliding_variable(0, 0.1)
    steps(sequence)
    assert not sequence.on_sliding_variable(0, 0.3)    # already advanced past sample 0
    assert sequence.counts[observer_sequencing.STALE_SLIDING_VARIABLE] == 1


def test_realtime_observer_advances_with_the_newest_s_when_the_next_sample_is_due():
    sequence = ObserverSequencer(REALTIME)
    sequence.on_measurement(0, stamp(0), measurement(0))
    steps(sequence)
    sequence.on_sliding_variable(0, 0.5)
    steps(sequence)
    sequence.on_measurement(1, stamp(1), measurement(1))
    steps(sequence)
    assert steps(sequence) == []                       # waits for s_1 while nothing is due
    sequence.on_measurement(2, stamp(2), measurement(2))
    found = steps(sequence)
    assert found[0][:2] == (observer_sequencing.UPDATE, 1) and found[0][3] == 0.5
    assert found[1][:2] == (observer_sequencing.OUTPUT, 2)


def test_observer_restart_starts_over():
    sequence = ObserverSequencer(LOCKSTEP)
    for k in range(50, 53):
        sequence.on_measurement(k, stamp(k), measurement(k))
        sequence.on_sliding_variable(k, 0.1)
        steps(sequence)
    assert sequence.on_measurement(0, stamp(0), measurement(0)) == gate.RESTART
    assert [step[:2] for step in steps(sequence)] == [(observer_sequencing.OUTPUT, 0)]


# -- plant sequencing -------------------------------------------------------------------------

def test_lockstep_plant_starts_after_subscribers_and_delay():
    plant = LockstepPlant(LockstepSettings(min_subscribers=2, start_delay=1.0,
                                           resend_period=0.5, stall_after=0.5))
    assert plant.poll(0.0, 1) is None
    assert plant.poll(0.1, 2) is None                   # enough, but the delay runs
    assert plant.poll(0.5, 1) is None                   # one went away: the delay restarts
    assert plant.poll(0.6, 2) is None
    assert plant.poll(1.7, 2) == plant_sequencing.START
    assert plant.on_command(0, 1.8) == plant_sequencing.ADVANCE
    assert plant.sample == 1


def test_lockstep_plant_takes_only_the_answer_to_the_current_sample():
    plant = LockstepPlant(LockstepSettings(1, 0.0, 0.5, 0.5))
    assert plant.on_command(0, 0.0) == plant_sequencing.NOT_STARTED
    plant.poll(0.0, 1)
    assert plant.on_command(-1, 0.1) == plant_sequencing.WATCHDOG_COMMAND
    assert plant.on_command(5, 0.1) == plant_sequencing.NOT_THIS_SAMPLE
    assert plant.on_command(0, 0.1) == plant_sequencing.ADVANCE
    assert plant.on_command(0, 0.2) == plant_sequencing.NOT_THIS_SAMPLE   # a repeat


def test_lockstep_plant_resends_and_reports_a_stall():
    plant = LockstepPlant(LockstepSettings(1, 0.0, resend_period=0.5, stall_after=0.5))
    plant.poll(0.0, 1)
    assert plant.poll(0.4, 1) is None
    assert plant.poll(0.6, 1) == plant_sequencing.RESEND
    assert plant.stalled_for(0.4) == 0.0
    assert plant.stalled_for(2.0) == pytest.approx(2.0)
    plant.on_command(0, 2.1)
    assert plant.stalled_for(2.2) == 0.0


def test_lockstep_plant_finishes_after_max_samples():
    plant = LockstepPlant(LockstepSettings(1, 0.0, 0.5, 0.5, max_samples=2))
    plant.poll(0.0, 1)
    plant.on_command(0, 0.0)
    assert not plant.finished
    plant.on_command(1, 0.0)
    assert plant.finished
    assert plant.on_command(2, 0.0) == plant_sequencing.FINISHED


def test_realtime_plant_counts_misses_and_latency():
    plant = RealtimePlant(RealtimeSettings(sample_time=0.001, command_timeout=0.005))
    assert plant.tick(0.0) == (False, 0.0)
    plant.sent(0, 0.0)
    plant.on_command(0, 1.5, 0.0004)                   # answered in 0.4 ms
    assert plant.tick(0.001) == (True, 1.5)
    plant.sent(1, 0.001)
    advance, command = plant.tick(0.002)               # sample 1 never answered
    assert advance and command == 1.5
    figures = plant.figures()
    assert figures['deadline_misses'] == 1
    assert figures['latency_p50_ms'] == pytest.approx(0.4)


def test_realtime_plant_sends_the_valve_safe_after_the_command_timeout():
    """One +2 V command and silence: the plant holds 0 V from the timeout on, and says so."""
    plant = RealtimePlant(RealtimeSettings(sample_time=0.001, command_timeout=0.005))
    plant.tick(0.0)
    plant.on_command(0, 2.0, 0.0005)
    commands = [plant.tick(0.001 * k)[1] for k in range(1, 12)]
    assert commands[:5] == [2.0] * 5
    assert commands[6:] == [0.0] * 5
    assert plant.timed_out and plant.figures()['command_timeouts'] == 1
    plant.on_command(11, 1.0, 0.0115)                  # a fresh command: driving again
    assert not plant.timed_out
    assert plant.tick(0.012)[1] == 1.0


def test_realtime_plant_without_any_command_holds_the_safe_value():
    plant = RealtimePlant(RealtimeSettings(sample_time=0.001, command_timeout=0.005,
                                           safe_command=0.0))
    plant.tick(0.0)
    assert [plant.tick(0.001 * k)[1] for k in range(1, 10)] == [0.0] * 9
    assert plant.timed_out


def test_realtime_plant_counts_its_own_overruns():
    plant = RealtimePlant(RealtimeSettings(sample_time=0.001, command_timeout=1.0))
    for now in (0.0, 0.001, 0.002, 0.0045, 0.0055):
        plant.tick(now)
    assert plant.figures()['sample_overruns'] == 1


def test_realtime_plant_closes_the_valve_on_a_watchdog_command():
    """A controller's zero command (sample -1) holds the safe value, whatever it carries."""
    plant = RealtimePlant(RealtimeSettings(sample_time=0.001, command_timeout=0.005))
    plant.tick(0.0)
    plant.on_command(0, 2.0, 0.0005)
    assert plant.tick(0.001)[1] == 2.0
    assert plant.on_command(-1, 3.0, 0.0012) == plant_sequencing.WATCHDOG_COMMAND
    assert plant.held == 0.0
    assert plant.tick(0.002)[1] == 0.0
    figures = plant.figures()
    assert (figures['watchdog_commands'], figures['commands_received']) == (1, 1)
    [plant.tick(0.001 * k) for k in range(3, 8)]   # no fresh command: the timeout runs out
    assert plant.timed_out


@pytest.mark.parametrize('label', [5, 39_994, 40_001, 10**12])
def test_a_command_labelled_beyond_the_timeout_or_ahead_is_not_taken(label):
    """A replayed sample 5 at sample 40 000 (ros2 bag play), or one from the future."""
    plant = RealtimePlant(RealtimeSettings(sample_time=0.001, command_timeout=0.005))
    plant.tick(0.0)
    plant.on_command(0, 1.0, 0.0005)
    plant.sample = 40_000
    assert plant.on_command(label, 9.0, 40.0) == plant_sequencing.STALE_COMMAND
    assert plant.held == 1.0 and plant.stale_commands == 1
    assert plant.figures()['commands_received'] == 1   # not taken as a fresh command


@pytest.mark.parametrize('label', [39_995, 39_999, 40_000])
def test_a_command_labelled_within_the_timeout_is_taken(label):
    plant = RealtimePlant(RealtimeSettings(sample_time=0.001, command_timeout=0.005))
    plant.tick(0.0)
    plant.sample = 40_000
    assert plant.on_command(label, 2.0, 40.0) == plant_sequencing.ADVANCE
    assert plant.held == 2.0


# -- CommandWatchdog ------------------------------------------------------------------------

SAMPLE_TIME = 0.001


@pytest.mark.parametrize('lockstep', [True, False])
def test_watchdog_before_the_first_measurement_waits_quietly(lockstep):
    dog = watchdog.CommandWatchdog(lockstep, SAMPLE_TIME)
    for now in (0.0, 10.0, 1000.0):
        verdict = dog.poll(now, 50, False)
        assert (verdict.condition, verdict.level, verdict.send_zero) == (
            watchdog.WAITING, watchdog.OK, False)
    assert dog.zero_commands == 0


def test_realtime_watchdog_sends_zero_after_the_timeout_in_samples():
    dog = watchdog.CommandWatchdog(False, SAMPLE_TIME)
    dog.measured(0.0)
    dog.commanded(0.0)
    assert dog.poll(0.049, 50, False) == watchdog.HEALTHY
    verdict = dog.poll(0.051, 50, False, dropped=3)
    assert (verdict.condition, verdict.level, verdict.send_zero) == (
        watchdog.STALE, watchdog.WARN, True)
    assert verdict.message.startswith('no measurement for 0.051 s (state_timeout_samples '
                                      '50 = 0.05 s): zero valve command')
    assert '3 messages dropped meanwhile' in verdict.message
    assert 'no observer estimates' in dog.poll(0.06, 50, True).message
    assert dog.poll(0.0065, 5, False).send_zero      # a shorter timeout applies at once
    dog.commanded(0.07)
    assert dog.poll(0.08, 50, False) == watchdog.HEALTHY
    assert dog.zero_commands == 3


def test_realtime_watchdog_counts_silence_from_the_first_measurement():
    dog = watchdog.CommandWatchdog(False, SAMPLE_TIME)
    dog.measured(1.0)                                 # a measurement, no command yet
    assert dog.poll(1.01, 50, True) == watchdog.HEALTHY
    assert dog.poll(1.06, 50, True).send_zero


def test_lockstep_watchdog_never_sends_zero():
    dog = watchdog.CommandWatchdog(True, SAMPLE_TIME)
    dog.measured(0.0)
    dog.commanded(0.0)
    assert dog.poll(0.5, 2, False) == watchdog.HEALTHY   # lockstep: the timeout is not used
    idle = dog.poll(watchdog.LOCKSTEP_QUIET + 0.5, 2, False)
    assert (idle.condition, idle.level, idle.send_zero) == (watchdog.IDLE, watchdog.OK, False)
    waiting = dog.poll(watchdog.LOCKSTEP_QUIET + 0.5, 2, True)
    assert (waiting.condition, waiting.level, waiting.send_zero) == (
        watchdog.WAITING_FOR_ESTIMATES, watchdog.WARN, False)
    assert dog.zero_commands == 0


def test_watchdog_period_is_half_the_timeout():
    dog = watchdog.CommandWatchdog(False, SAMPLE_TIME)
    assert dog.period(50) == pytest.approx(0.025)
    assert dog.period(2) == pytest.approx(0.001)
