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
A bumpless start and re-arm: the blend, the re-arm decision, anti-windup.

The closed-loop tests run the plant, the observer and a law sample by sample as the bench
does, with the valve held at 0 V for a while (an e-stop, a target watchdog trip) and the
controller told so by a safety record one sample late, as the bridge's arrives. After the
release the rod must follow the blend path within 1 mm.
"""

from edob_hydraulics.bench import protocol, supervisor
from edob_hydraulics.core import config, laws, observer, plant, simulation, trajectory
from edob_hydraulics.core.errors import TrajectoryError
from edob_hydraulics.sequencing import bumpless
import numpy as np
import pytest

TOLERANCE = 1.0e-3   # [m] no overshoot of more than 1 mm beyond the blend path
ESTOP = supervisor.TRIP_BITS[supervisor.ESTOP]
ARMED = 1   # the target's status: valve_enabled


# -- the blend (core/trajectory.py) ---------------------------------------------------------


def blended(reference_trajectory, start, blend_time, times, velocity=0.0):
    """Return the blended rows of ``reference_trajectory`` at ``times`` (blend from 0)."""
    rows = reference_trajectory.reference(times)
    gaps = trajectory.blend_gaps(reference_trajectory.reference(0.0)[0], start, velocity)
    return np.array([trajectory.blend_reference(row, gaps, time, blend_time)
                     for row, time in zip(rows, times)])


@pytest.fixture
def sinusoid():
    """Return the default slow sinusoid."""
    return trajectory.trajectory_from_parameters(config.load_parameters())


def test_the_blend_leaves_the_rods_state_and_joins_the_trajectory(sinusoid):
    start = 0.12
    rows = blended(sinusoid, start, 2.0, np.array([0.0, 2.0, 2.5]))
    np.testing.assert_allclose(rows[0, :2], [start, 0.0], atol=1e-15)
    np.testing.assert_array_equal(rows[0, 2:], sinusoid.reference(0.0)[0, 2:])
    np.testing.assert_array_equal(rows[1:], sinusoid.reference([2.0, 2.5]))
    moving = blended(sinusoid, start, 2.0, np.array([0.0]), velocity=0.05)
    np.testing.assert_allclose(moving[0, :2], [start, 0.05], atol=1e-15)


@pytest.mark.parametrize('velocity', [0.0, -0.04])
def test_the_blend_columns_are_the_derivatives_of_each_other(sinusoid, velocity):
    step = 1.0e-4
    times = np.arange(0.0, 2.2, step)
    rows = blended(sinusoid, 0.3, 2.0, times, velocity)
    for column in range(3):
        numeric = np.gradient(rows[:, column], step)
        scale = np.max(np.abs(rows[:, column + 1])) + 1e-12
        assert np.max(np.abs(numeric[2:-2] - rows[2:-2, column + 1])) < 1e-3 * scale


def test_the_blend_is_continuous_at_both_ends(sinusoid):
    blend_time = 2.0
    for time in (0.0, blend_time):
        before = blended(sinusoid, 0.3, blend_time, [max(time - 1e-7, 0.0)])[0]
        after = blended(sinusoid, 0.3, blend_time, [time + 1e-7])[0]
        np.testing.assert_allclose(before, after, atol=1e-4)


def test_the_blend_weight_is_smooth_at_its_ends():
    assert trajectory.blend_weight(0.0) == (1.0, 0.0, 0.0, 0.0)
    assert trajectory.blend_weight(1.0) == (0.0, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(trajectory.blend_weight(1e-9), (1.0, 0.0, 0.0, 0.0), atol=1e-6)
    np.testing.assert_allclose(trajectory.blend_weight(1 - 1e-9), (0.0, 0.0, 0.0, 0.0),
                               atol=1e-6)
    assert trajectory.blend_weight(0.5)[0] == pytest.approx(0.5)


def test_a_zero_blend_time_gives_the_trajectory(sinusoid):
    row = sinusoid.reference(1.0)[0]
    np.testing.assert_array_equal(trajectory.blend_reference(row, (0.3, 0.0), 0.0, 0.0), row)


@pytest.mark.parametrize('blend_time, elapsed, gaps', [
    (-1.0, 0.0, (0.1, 0.0)), (float('nan'), 0.0, (0.1, 0.0)), (2.0, -0.5, (0.1, 0.0)),
    (2.0, 0.0, (float('inf'), 0.0)), (2.0, 0.0, (0.0, float('nan')))])
def test_bad_blend_input_is_refused(blend_time, elapsed, gaps):
    with pytest.raises(TrajectoryError, match='blend'):
        trajectory.blend_reference(np.zeros(4), gaps, elapsed, blend_time)


# -- the decision (sequencing/bumpless.py) --------------------------------------------------


@pytest.mark.parametrize('enabled, mask, status, held', [
    (1, 0, ARMED, False),
    (1, supervisor.TRIP_BITS[supervisor.SLEW_LIMIT], ARMED, False),
    (1, supervisor.TRIP_BITS[supervisor.STROKE_APPROACH], ARMED, False),
    (0, 0, ARMED, True),
    (1, ESTOP, ARMED, True),
    (1, supervisor.TRIP_BITS[supervisor.COMMAND_TIMEOUT], ARMED, True),
    (1, supervisor.TRIP_BITS[supervisor.PRESSURE_LIMIT], ARMED, True),
    (1, supervisor.TRIP_BITS[supervisor.STROKE_LIMIT], ARMED, True),
    (1, 0, protocol.STATUS_WATCHDOG_TRIPPED, True),   # the target disarmed
])
def test_which_samples_held_the_valve(enabled, mask, status, held):
    assert bumpless.valve_held(enabled, mask, status) is held


@pytest.mark.parametrize('flags', [(float('nan'), 0, 1), (1, -1, 1), (1, 0, 1.5)])
def test_a_bad_safety_record_is_refused(flags):
    with pytest.raises(ValueError, match='safety record'):
        bumpless.valve_held(*flags)


def test_a_run_on_its_reference_is_left_alone(sinusoid):
    start = bumpless.BumplessStart(2.0)
    for sample in range(5):
        row = sinusoid.reference(sample * 1e-3)[0]
        step = start.step(sample * 1e-3, row[0], row[1], row)
        assert step.reference is row and not step.held
    assert start.anchor is None


def test_a_first_sample_away_from_the_reference_blends(sinusoid):
    start = bumpless.BumplessStart(2.0)
    row = sinusoid.reference(0.0)[0]
    step = start.step(0.0, row[0] + 0.05, 0.0, row)
    np.testing.assert_allclose(step.reference[:2], [row[0] + 0.05, 0.0], atol=1e-15)
    assert not step.held and start.anchor[0] == 0.0
    later = sinusoid.reference(2.0)[0]
    assert start.step(2.0, 0.0, 0.0, later).reference is later and start.anchor is None


def test_a_held_valve_anchors_every_sample_and_the_release_blends(sinusoid):
    start = bumpless.BumplessStart(2.0)
    row = sinusoid.reference(1.0)[0]
    start.step(1.0, row[0], row[1], row)
    assert start.on_safety(1000, 1, ESTOP, ARMED, last_computed=1000)
    for sample, position in ((1001, 0.2), (1002, 0.21)):
        time = sample * 1e-3
        step = start.step(time, position, 0.0, sinusoid.reference(time)[0])
        assert step.held
        np.testing.assert_allclose(step.reference[:2], [position, 0.0], atol=1e-15)
    assert start.on_safety(1002, 1, 0, ARMED, last_computed=1002)
    step = start.step(1.003, 0.21, 0.0, sinusoid.reference(1.003)[0])
    assert not step.held and start.rearms == 1
    assert start.anchor[0] == 1.002
    assert step.reference[0] == pytest.approx(0.21, abs=1e-6)   # at rest, 1 ms in


def test_stale_and_early_safety_records_are_ignored():
    start = bumpless.BumplessStart(2.0)
    assert not start.on_safety(0, 1, ESTOP, ARMED, last_computed=None)
    assert start.on_safety(10, 1, 0, ARMED, last_computed=10)
    assert not start.on_safety(9, 1, ESTOP, ARMED, last_computed=10)    # older
    assert not start.on_safety(500, 1, ESTOP, ARMED, last_computed=10)  # an earlier run's
    assert not start.held
    start.start_over()
    assert start.on_safety(0, 1, ESTOP, ARMED, last_computed=0) and start.held


def test_a_bad_blend_time_is_refused():
    with pytest.raises(ValueError, match='trajectory.blend_time'):
        bumpless.BumplessStart(-1.0)


def test_the_blend_time_is_a_parameter():
    values = config.load_parameters()
    assert values['trajectory.blend_time'] == 2.0
    with pytest.raises(Exception, match='blend_time'):
        config.load_parameters(overrides={'trajectory.blend_time': -1.0})


# -- the closed loop ------------------------------------------------------------------------


def run_held(values, controller, duration, held, use_bumpless=True):
    """
    Run ``controller`` with the valve at 0 V over the samples ``held(k)`` names.

    The loop of core/simulation.py, in Python: each sample's safety record (held or not,
    as a mask/status pair) reaches BumplessStart before the next sample, as the bridge's
    does. Returns ``(position, reference, integral)`` per sample (integral: a PI law's
    state, else 0).
    """
    entry = laws.controller(controller)
    law = laws.law_module(entry)
    values = simulation.configure(values, controller)
    sample_time = values['sample_time']
    samples = int(round(duration / sample_time))
    path = trajectory.trajectory_from_parameters(values)
    plant_p = plant.plant_params(values)
    plant_state = plant.initial_state(plant_p, values['initial_position'])
    sensor_state = plant.initial_sensor_state(plant_state)
    plant.seed_noise(values['sensors.noise_seed'])
    law_p = law.build_params(values)
    law_state = law.initial_state(values, 0.0)
    with_observer = entry.observer is not None
    freeze = law.WHILE_HELD == laws.HOLD_FREEZE
    if with_observer:
        observer_p = observer.observer_params(values)
        observer_state = observer.initial_state(values)
    start = bumpless.BumplessStart(values['trajectory.blend_time'])
    measurement = np.empty(plant.MEASUREMENT_SIZE)
    estimates = np.full(observer.ESTIMATE_SIZE, np.nan)
    out = np.empty(len(law.FIELDS))
    delay = np.zeros(1)
    record = np.empty((samples, 3))
    for k in range(samples):
        time = k * sample_time
        plant.measure(plant_state, sensor_state, plant_p, measurement)
        row = path.reference(time)[0]
        state = law_state
        if use_bumpless:   # as the controller node does
            step = start.step(time, measurement[0], measurement[1], row)
            row = step.reference
            if step.held:
                if freeze:
                    state = law_state.copy()
                else:
                    state = law_state = law.initial_state(values, 0.0)
        if with_observer:
            observer.output(observer_state, measurement, observer_p, estimates)
        command = law.control(measurement, estimates, row, state, law_p, out)
        if with_observer:
            observer.update(observer_state, measurement, out[law.SLIDING_VARIABLE], observer_p)
        mask, status = held(k)
        applied = 0.0 if bumpless.valve_held(1, mask, status) else command
        start.on_safety(k, 1, mask, status, last_computed=k)
        record[k] = (measurement[0], row[0], law_state[0] if controller == 'pi' else 0.0)
        plant.step(plant_state, plant.hold_command(delay, applied, plant_p), plant_p)
    return record[:, 0], record[:, 1], record[:, 2]


def holding(first, last, mask=0, status=ARMED):
    """Return ``held(k)``: ``(mask, status)`` of a hold over samples first .. last - 1."""
    def held(sample):
        return (mask, status) if first <= sample < last else (0, ARMED)
    return held


def deviation_after(position, reference, release, samples):
    """Return max |x1 - r| over ``samples`` from ``release`` on."""
    window = slice(release, release + samples)
    return float(np.max(np.abs(position[window] - reference[window])))


ESTOP_AT, RESET_AT = 1000, 10000   # [samples] a 9 s e-stop, 1 ms samples


@pytest.mark.parametrize('controller', ['edobnc', 'pi'])
def test_a_reset_after_a_9_s_estop_follows_the_blend(controller):
    values = config.load_parameters()
    held = holding(ESTOP_AT, RESET_AT, mask=ESTOP)
    position, reference, integral = run_held(values, controller, 14.0, held)
    # The rod stood still while held, and the reference with it.
    assert np.ptp(position[RESET_AT - 2000:RESET_AT]) < 2e-4
    assert np.max(np.abs(reference[RESET_AT - 2000:RESET_AT]
                         - position[RESET_AT - 2000:RESET_AT])) < 1e-9
    assert deviation_after(position, reference, RESET_AT, 4000) < TOLERANCE
    if controller == 'pi':   # anti-windup: the integrator did not run behind the hold
        assert np.all(integral[ESTOP_AT + 1:RESET_AT] == integral[ESTOP_AT + 1])
        assert abs(integral[ESTOP_AT + 1] - integral[ESTOP_AT - 1]) < 1e-6


def test_without_the_blend_the_reset_lurches():
    """The wound-up restart at full valve, reproduced: the check above would catch it."""
    values = config.load_parameters()
    held = holding(ESTOP_AT, RESET_AT, mask=ESTOP)
    position, reference, _ = run_held(values, 'edobnc', 12.0, held, use_bumpless=False)
    assert deviation_after(position, reference, RESET_AT, 2000) > 10 * TOLERANCE


def test_a_target_watchdog_trip_then_re_arm_follows_the_blend():
    values = config.load_parameters()
    held = holding(3000, 3050, status=protocol.STATUS_WATCHDOG_TRIPPED)   # 50 ms, disarmed
    position, reference, _ = run_held(values, 'edobnc', 7.0, held)
    assert deviation_after(position, reference, 3050, 4000) < TOLERANCE
    position, reference, _ = run_held(values, 'edobnc', 7.0, held, use_bumpless=False)
    assert deviation_after(position, reference, 3050, 4000) > 2 * TOLERANCE   # the defect


@pytest.mark.parametrize('controller', ['edobnc', 'pi'])
def test_an_activate_50_mm_away_from_the_reference_follows_the_blend(controller):
    values = config.load_parameters(overrides={'initial_position': 0.10})
    run = simulation.simulate(values, controller, 4.0)
    reference = run.signals['reference_position']
    assert reference[0] == pytest.approx(0.10)
    assert np.max(np.abs(run.signals['tracking_error'])) < TOLERANCE
    np.testing.assert_array_equal(
        reference[2000:], trajectory.trajectory_from_parameters(values).reference(
            run.time[2000:])[:, 0])


def test_the_offline_start_blend_is_the_node_logic():
    values = config.load_parameters(overrides={'initial_position': 0.10})
    run = simulation.simulate(values, 'edobnc', 2.5)
    position, reference, _ = run_held(values, 'edobnc', 2.5, holding(0, 0))
    np.testing.assert_array_equal(reference, run.signals['reference_position'])
    np.testing.assert_array_equal(position, run.signals['rod_position'])


def test_a_run_that_starts_on_its_reference_is_unchanged():
    values = config.load_parameters()
    run = simulation.simulate(values, 'edobnc', 1.0)
    np.testing.assert_array_equal(
        run.signals['reference_position'],
        trajectory.trajectory_from_parameters(values).reference(run.time)[:, 0])
