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
The safety supervisor (bench/supervisor.py), without ROS: each limit, its trip and cause.

Stroke limits with margins (refuse commands driving further out near an end, 0 V beyond),
pressure limits, the slew limit, the command timeout in samples, the latched e-stop and its
reset; and the defaults of params/edob_hydraulics.yaml do not bind on the paper's slow
trajectory (edob-sim, EDOBNC, solenoid on), so a bench run behaves as a plant_sim run.
"""

from edob_hydraulics.bench import supervisor as safety
from edob_hydraulics.core import config, simulation
from edob_hydraulics.nodes.hardware_bridge import bridge_snapshot
import numpy as np
import pytest

TS = 0.001
MIDDLE = (0.2, 0.0, 3.0e6, 5.9e6, 2.5e7)   # x1, x2, P1, P2, Ps well inside every limit


def make(**changes):
    """Return a supervisor of the 0.7 m stroke with the params' defaults and ``changes``."""
    settings = {'sample_time': TS, 'stroke': 0.7, 'stroke_margin': 0.015,
                'approach_margin': 0.02, 'pressure_max': 2.7e7, 'slew_rate': 1.0e4,
                'command_timeout_samples': 5}
    settings.update(changes)
    return safety.SafetySupervisor(safety.SupervisorSettings(**settings))


def at(position, p1=3.0e6, p2=5.9e6, ps=2.5e7):
    """Return a measurement with the rod at ``position``."""
    return (position, 0.0, p1, p2, ps)


def names(decision):
    """Return the names of a decision's trips."""
    return {trip.name for trip in decision.trips}


def test_a_command_passes_inside_every_limit():
    sup = make()
    sup.command(2.5, 0)
    decision = sup.step(1, MIDDLE)
    assert decision.voltage == 2.5 and decision.requested == 2.5
    assert decision.trips == () and decision.mask == 0


def test_beyond_a_soft_stroke_limit_the_valve_is_safe():
    sup = make()
    for position in (0.01, 0.69):
        sup.command(-1.0, 0)
        decision = sup.step(1, at(position))
        assert decision.voltage == 0.0
        assert names(decision) == {safety.STROKE_LIMIT}
        assert decision.trips[0].level == safety.ERROR
        assert f'{position:.4f} m' in decision.trips[0].cause
        assert decision.mask == safety.TRIP_BITS[safety.STROKE_LIMIT]


def test_near_an_end_commands_driving_further_out_are_refused():
    sup = make()
    sup.command(-3.0, 0)
    refused = sup.step(1, at(0.025))        # within 20 mm of the 15 mm soft limit, retracting
    assert refused.voltage == 0.0 and names(refused) == {safety.STROKE_APPROACH}
    assert 'retracting' in refused.trips[0].cause and refused.trips[0].level == safety.WARN
    sup.command(3.0, 1)
    back = sup.step(2, at(0.025))           # extending, away from the end: passes
    assert back.voltage == 3.0 and back.trips == ()
    sup.command(3.0, 2)
    refused = sup.step(3, at(0.67))         # extending near the far end
    assert refused.voltage == 0.0 and 'extending' in refused.trips[0].cause


@pytest.mark.parametrize('index', [2, 3, 4])
def test_a_pressure_above_the_limit_makes_the_valve_safe(index):
    sup = make()
    sup.command(1.0, 0)
    measurement = list(MIDDLE)
    measurement[index] = 2.8e7
    decision = sup.step(1, measurement)
    assert decision.voltage == 0.0 and names(decision) == {safety.PRESSURE_LIMIT}
    assert '2.8e+07 Pa above 2.7e+07 Pa' in decision.trips[0].cause


def test_the_slew_limit_ramps_the_command_but_not_the_way_to_safe():
    sup = make(slew_rate=1000.0)            # 1 V per 1 ms sample
    sup.command(3.0, 0)
    ramp = [sup.step(k, MIDDLE) for k in range(1, 5)]
    assert [decision.voltage for decision in ramp] == pytest.approx([1.0, 2.0, 3.0, 3.0])
    assert [names(decision) for decision in ramp] == [{safety.SLEW_LIMIT}] * 2 + [set()] * 2
    assert 'ramped to 1 V' in ramp[0].trips[0].cause
    assert sup.step(5, at(0.005)).voltage == 0.0     # beyond a stroke limit: at once
    sup.command(-3.0, 5)
    after_gap = sup.step(8, MIDDLE)                  # 3 samples later: 3 V of ramp
    assert after_gap.voltage == pytest.approx(-3.0)
    assert sup.onsets[safety.SLEW_LIMIT] == 1


def test_no_fresh_command_for_the_timeout_makes_the_valve_safe_with_a_warning():
    sup = make(command_timeout_samples=5)
    sup.command(2.0, 10)
    assert [sup.step(k, MIDDLE).voltage for k in range(11, 16)] == [2.0] * 5
    timed_out = sup.step(16, MIDDLE)
    assert timed_out.voltage == 0.0 and names(timed_out) == {safety.COMMAND_TIMEOUT}
    assert timed_out.trips[0].level == safety.WARN
    assert 'no valve command for 6 samples' in timed_out.trips[0].cause
    sup.command(1.0, 17)
    assert sup.step(17, MIDDLE).voltage == 1.0 and sup.onsets[safety.COMMAND_TIMEOUT] == 1


def test_the_timeout_runs_from_arming_and_a_watchdog_command_is_not_fresh():
    sup = make(command_timeout_samples=5)
    sup.arm(100)
    assert sup.step(105, MIDDLE).trips == ()
    assert names(sup.step(106, MIDDLE)) == {safety.COMMAND_TIMEOUT}
    sup.command(2.0, 106)
    assert sup.step(107, MIDDLE).voltage == 2.0
    sup.watchdog_command()
    assert sup.step(108, MIDDLE).voltage == 0.0        # safe at once
    assert names(sup.step(112, MIDDLE)) == {safety.COMMAND_TIMEOUT}   # and no fresh command


def test_a_non_finite_command_is_refused():
    sup = make()
    sup.command(1.0, 0)
    assert not sup.command(float('nan'), 1)
    assert sup.step(1, MIDDLE).voltage == 1.0


def test_the_estop_latches_until_reset():
    sup = make()
    sup.command(2.0, 0)
    assert sup.estop('test') and not sup.estop('again')
    for k in range(1, 20):
        sup.command(2.0, k)
        decision = sup.step(k, MIDDLE)
        assert decision.voltage == 0.0 and names(decision) == {safety.ESTOP}
    assert 'e-stop latched (test)' in decision.trips[0].cause
    assert sup.reset() and not sup.reset()
    assert sup.step(20, MIDDLE).voltage == 2.0
    assert sup.onsets[safety.ESTOP] == 1


def test_limits_that_leave_no_stroke_are_refused():
    with pytest.raises(ValueError, match='leave no stroke'):
        make(stroke_margin=0.2, approach_margin=0.2)


def test_the_defaults_do_not_bind_on_the_papers_slow_trajectory():
    values = config.load_parameters()     # every section's defaults, the bridge's too
    settings = bridge_snapshot(values).supervisor
    run = simulation.simulate(values, 'edobnc', 10.0)
    measured = np.column_stack([run[name] for name in (
        'rod_position', 'rod_velocity', 'piston_pressure', 'rod_pressure', 'supply_pressure')])
    commands = run['valve_command']
    sup = safety.SafetySupervisor(settings)
    applied = np.empty_like(commands)
    for k, (command, measurement) in enumerate(zip(commands, measured)):
        sup.command(command, k)
        decision = sup.step(k, measurement)
        assert decision.trips == (), (k, decision.trips)
        applied[k] = decision.voltage
    np.testing.assert_array_equal(applied, commands)


def test_a_sample_answered_twice_ramps_once_from_the_sample_before():
    sup = make(slew_rate=1000.0)            # 1 V per 1 ms sample
    sup.command(3.0, 0)
    assert sup.step(1, MIDDLE).voltage == pytest.approx(1.0)
    held = sup.step(2, MIDDLE)              # the held command, when the next sample came
    sup.command(-3.0, 2)
    fresh = sup.step(2, MIDDLE)             # then the controller's own command for it
    assert held.voltage == pytest.approx(2.0)
    assert fresh.voltage == pytest.approx(0.0)   # one 1 V step from sample 1's 1 V, not two
    assert sup.step(3, MIDDLE).voltage == pytest.approx(-1.0)
    sup.safe()                              # going safe restarts the ramp in the same sample
    assert sup.step(3, MIDDLE).voltage == pytest.approx(-1.0)
