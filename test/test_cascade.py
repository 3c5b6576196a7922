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

"""The cascade controller (core/laws/cascade.py), eqs. 19-34, and its NC/DOBNC/EDOBNC variants."""

import math

from edob_hydraulics.core import config, laws, model, observer, plant, simulation, trajectory
from edob_hydraulics.core.laws import cascade
from edob_hydraulics.core.metrics import summary
from edob_hydraulics.reproduction import sensitivity
import numpy as np
import pytest

CASCADE_VARIANTS = ('edobnc', 'dobnc', 'nc')
OBSERVER_GAINS = ('observer.k11', 'observer.k12', 'observer.k13')
# Ideal plant: no friction, no hysteresis, solenoid off, initial estimates = true b1, b2.
IDEAL = ['load.solenoid_on=false', 'load.coulomb_friction=0.0', 'load.hysteresis_model=none',
         'observer.initial_b1=3.54e6', 'observer.initial_b2=2.45e6']
MICROMETRE = 1.0e-6


@pytest.fixture(scope='module')
def values():
    """Return the default parameters."""
    return config.load_parameters()


def command(values, measurement, estimates=None, reference=(0.2, 0.0, 0.0, 0.0)):
    """Return ``(u, internals)`` of one call of the controller."""
    if estimates is None:
        estimates = np.zeros(observer.ESTIMATE_SIZE)
    out = np.empty(len(cascade.FIELDS))
    u = cascade.control(np.asarray(measurement, dtype=float), estimates,
                        np.asarray(reference, dtype=float), cascade.initial_state(values),
                        cascade.build_params(values), out)
    return u, out


@pytest.mark.parametrize('controller, zeroed', [
    ('edobnc', set()), ('dobnc', {'observer.k11', 'observer.k12'}),
    ('nc', {'observer.k11', 'observer.k12', 'observer.k13'})])
def test_variants_differ_only_by_their_gains(values, controller, zeroed):
    configured = simulation.configure(values, controller)
    changed = {name for name in values if configured[name] != values[name]}
    assert changed == zeroed
    assert all(configured[name] == 0.0 for name in zeroed)
    assert laws.controller(controller).law == cascade.__name__


def test_variants_use_one_control_law(values):
    """NC is EDOBNC with k11 = k12 = k13 = 0 set by hand: identical traces."""
    by_name = simulation.simulate(values, 'nc', 2.0)
    by_gains = simulation.simulate(
        dict(values, **dict.fromkeys(OBSERVER_GAINS, 0.0)), 'edobnc', 2.0)
    for name, trace in by_name.signals.items():
        np.testing.assert_array_equal(trace, by_gains[name], err_msg=name)


@pytest.mark.parametrize('controller', CASCADE_VARIANTS)
def test_ideal_conditions_track_within_micrometres(controller):
    values = config.load_parameters(overrides=IDEAL)
    result = summary(simulation.simulate(values, controller, 10.0))
    assert result['max_abs_error_m'] < 2.0 * MICROMETRE


def test_sign_of_u_is_the_sign_of_ub(values):
    """Remark 3: f3 > 0, so u has the sign the pressure loop asks for."""
    p1, p2 = 5.0e6, 1.0e7
    behind, _ = command(values, [0.19, 0.0, p1, p2])   # rod behind the reference: extend
    ahead, _ = command(values, [0.21, 0.0, p1, p2])
    assert behind > 0.0 > ahead


@pytest.mark.parametrize('measurement', [
    [0.0, 5.0, 2.5e7, 1.0e5], [0.7, -5.0, 1.0e5, 2.5e7], [0.3, 0.0, 2.5e7, 2.5e7],
    [0.3, 0.0, 1.0e5, 1.0e5], [0.3, 100.0, 1.2e7, 1.2e7]])
def test_command_is_bounded_at_pressure_saturation(values, measurement):
    u, internals = command(values, measurement)
    assert math.isfinite(u) and abs(u) <= values['valve.max_command']
    assert internals[0] == u


def test_non_finite_input_gives_zero_command(values):
    u, _ = command(values, [0.3, math.nan, 1.0e7, 1.0e7])
    assert u == 0.0


def test_internals_are_eq_19_and_21(values):
    position, velocity = 0.21, 0.01
    reference = (0.2, 0.02, 0.1, 0.0)
    _, out = command(values, [position, velocity, 1.0e7, 1.0e7], reference=reference)
    k = values['controller.k']
    error = position - reference[0]
    s = velocity - reference[1] + k * error
    assert out[1] == pytest.approx(error)
    assert out[cascade.SLIDING_VARIABLE] == pytest.approx(s)
    m = values['cylinder.mass']
    a3 = m * (reference[2] - k * (velocity - reference[1]) - values['controller.c1'] * s
              - values['controller.c2'] * math.tanh(s / values['controller.eps']))
    assert out[3] == pytest.approx(a3 / values['cylinder.piston_area'])


def test_observer_acceleration_source_is_selectable(values):
    tuned = dict(values, **{'controller.acceleration_source': 'observer'})
    assert cascade.build_params(tuned).acceleration_source == cascade.ACCELERATION_OBSERVER
    ratio = values['cylinder.annulus_area'] / values['cylinder.piston_area']
    measurement = [0.2, 1.0e-4, ratio * 1.2e7 + 1.0e4, 1.2e7]  # near force balance: small u
    desired, observed = command(values, measurement)[0], command(tuned, measurement)[0]
    assert abs(desired) < values['valve.max_command']
    assert observed != desired


# Eq. 29's a3' with the estimate rates (controller.a3_rate_terms).

RATE_VELOCITY = 0.05                              # extending: the b1^ term
RATE_MEASUREMENT = [0.2, RATE_VELOCITY, 7.2e6, 1.0e7]   # near force balance: small u
PREVIOUS = (3.5e6, 2.4e6, 1000.0)                 # b1^, b2^, d^ of the previous sample
CURRENT = (3.5001e6, 2.4004e6, 1000.5)


def with_form(values, form):
    """Return ``values`` with ``controller.a3_rate_terms`` set to ``form``."""
    return dict(values, **{'controller.a3_rate_terms': form})


def estimates_of(b1, b2, d, velocity):
    """Return an estimates array (observer.ESTIMATE_FIELDS) with eq. 12's load force."""
    return np.array([velocity, b1, b2, d, load_force(velocity, b1, b2, d)])


def load_force(velocity, b1, b2, d):
    """Return eq. 12's F_l^."""
    return (b1 if velocity >= 0.0 else -b2) * velocity * velocity + d


def run_law(values, form, measurement, estimates, state):
    """Return ``(u, out)`` of one call with ``state`` (advanced in place), on the reference."""
    out = np.empty(len(cascade.FIELDS))
    reference = np.array([measurement[0], measurement[1], 0.0, 0.0])
    u = cascade.control(np.asarray(measurement, dtype=float), estimates, reference, state,
                        cascade.build_params(with_form(values, form)), out)
    return u, out


def state_after(values, estimates, velocity):
    """Return the law state after one sample with ``estimates``."""
    state = cascade.initial_state(values)
    run_law(values, 'eq29', RATE_MEASUREMENT, estimates_of(*estimates, velocity), state)
    return state


def f3_of(values, measurement, sign):
    """Return eq. 11's f3 of the nominal model for a ub of ``sign``."""
    p = cascade.build_params(values)
    position, _, p1, p2 = measurement
    h1, h2 = model.chamber_stiffness(position, p)
    g1 = model.flow_function_piston(sign, p1, p.supply_pressure, p.tank_pressure)
    g2 = model.flow_function_rod(sign, p2, p.supply_pressure, p.tank_pressure)
    ratio = p.annulus_area / p.piston_area
    return max(p.flow_gain_piston * h1 * g1 + ratio * p.flow_gain_rod * h2 * g2, p.f3_floor)


def test_the_default_is_eq_29(values):
    assert values['controller.a3_rate_terms'] == 'eq29'
    assert cascade.build_params(values).a3_rate_terms == cascade.A3_RATE_EQ29
    assert (cascade.build_params(with_form(values, 'slow_estimates')).a3_rate_terms
            == cascade.A3_RATE_SLOW_ESTIMATES)


@pytest.mark.parametrize('velocity', [RATE_VELOCITY, -RATE_VELOCITY])
def test_eq_29_adds_the_backward_differences_of_the_estimates(values, velocity):
    """The command changes by (F_l^ rate at fixed x2) / (A1 f3): the b1^ (b2^) and d^ rates."""
    measurement = list(RATE_MEASUREMENT)
    measurement[1] = velocity
    estimates = estimates_of(*CURRENT, velocity)
    rates = [(now - before) / values['sample_time'] for now, before in zip(CURRENT, PREVIOUS)]
    expected = (rates[0] if velocity >= 0.0 else -rates[1]) * velocity ** 2 + rates[2]
    state = state_after(values, PREVIOUS, velocity)
    assert cascade.estimate_rate_terms(velocity, estimates, state.copy(),
                                       values['sample_time']) == pytest.approx(expected)
    with_rates, out = run_law(values, 'eq29', measurement, estimates, state.copy())
    without, out_slow = run_law(values, 'slow_estimates', measurement, estimates, state.copy())
    assert abs(with_rates) < values['valve.max_command'] > abs(without)
    assert np.sign(with_rates) == np.sign(without)
    f3 = f3_of(values, measurement, np.sign(without))
    assert (with_rates - without) * f3 == pytest.approx(
        expected / values['cylinder.piston_area'], rel=1.0e-9)
    np.testing.assert_array_equal(out[1:], out_slow[1:])   # e, s, a3, z3: not the rates


def test_the_law_state_keeps_this_samples_estimates(values):
    state = state_after(values, CURRENT, RATE_VELOCITY)
    assert tuple(state) == (1.0,) + CURRENT


def test_the_first_sample_has_no_rates(values):
    """No previous estimates (a start, a restart from initial_state): eq. 29's rates are 0."""
    estimates = estimates_of(*CURRENT, RATE_VELOCITY)
    state = cascade.initial_state(values)
    assert state.shape == (cascade.STATE_SIZE,) and not state.any()
    first, _ = run_law(values, 'eq29', RATE_MEASUREMENT, estimates, state)
    slow, _ = run_law(values, 'slow_estimates', RATE_MEASUREMENT, estimates,
                      cascade.initial_state(values))
    assert first == slow
    # A restart: the same first sample again.
    again, _ = run_law(values, 'eq29', RATE_MEASUREMENT, estimates,
                       cascade.initial_state(values))
    assert again == first


def test_slow_estimates_does_not_read_the_law_state(values):
    estimates = estimates_of(*CURRENT, RATE_VELOCITY)
    fresh, _ = run_law(values, 'slow_estimates', RATE_MEASUREMENT, estimates,
                       cascade.initial_state(values))
    held, _ = run_law(values, 'slow_estimates', RATE_MEASUREMENT, estimates,
                      state_after(values, PREVIOUS, RATE_VELOCITY))
    assert fresh == held


def test_a_state_too_short_gives_no_rates(values):
    """A caller that passes no state (np.zeros(0)) gets today's form and no write."""
    estimates = estimates_of(*CURRENT, RATE_VELOCITY)
    empty, _ = run_law(values, 'eq29', RATE_MEASUREMENT, estimates, np.zeros(0))
    slow, _ = run_law(values, 'slow_estimates', RATE_MEASUREMENT, estimates,
                      state_after(values, PREVIOUS, RATE_VELOCITY))
    assert empty == slow


def closed_loop_without_rates(values, controller, samples):
    """Return the valve commands of the loop run by hand with an empty law state."""
    entry = laws.controller(controller)
    values = simulation.configure(values, controller)
    references = trajectory.trajectory_from_parameters(values).reference(
        np.arange(samples) * values['sample_time'])
    plant_p = plant.plant_params(values)
    state = plant.initial_state(plant_p, values['initial_position'])
    sensor = plant.initial_sensor_state(state)
    plant.seed_noise(values['sensors.noise_seed'])
    law_p = cascade.build_params(values)
    observer_p = observer.observer_params(values)
    observer_state = observer.initial_state(values)
    assert entry.observer is not None
    measurement = np.empty(plant.MEASUREMENT_SIZE)
    estimates = np.empty(observer.ESTIMATE_SIZE)
    out = np.empty(len(cascade.FIELDS))
    commands = np.empty(samples)
    for k in range(samples):
        plant.measure(state, sensor, plant_p, measurement)
        observer.output(observer_state, measurement, observer_p, estimates)
        commands[k] = cascade.control(measurement, estimates, references[k], np.zeros(0),
                                      law_p, out)
        observer.update(observer_state, measurement, out[cascade.SLIDING_VARIABLE],
                        observer_p)
        plant.step(state, commands[k], plant_p)
    return commands


@pytest.mark.parametrize('controller', CASCADE_VARIANTS)
def test_slow_estimates_is_the_law_without_rates(values, controller):
    """The compiled loop with slow_estimates: the same bits as the law without estimate rates."""
    slow = with_form(values, 'slow_estimates')
    run = simulation.simulate(slow, controller, 0.5)
    np.testing.assert_array_equal(run['valve_command'],
                                  closed_loop_without_rates(slow, controller, run.time.size))


def test_eq_29_changes_the_closed_loop_of_an_adapting_observer(values):
    """With EDOBNC the estimates move, so the two forms differ; with NC they agree."""
    runs = {(controller, form): simulation.simulate(with_form(values, form), controller, 1.0)
            for controller in ('edobnc', 'nc') for form in cascade.A3_RATE_TERMS}
    assert not np.array_equal(runs['edobnc', 'eq29']['valve_command'],
                              runs['edobnc', 'slow_estimates']['valve_command'])
    np.testing.assert_array_equal(runs['nc', 'eq29']['valve_command'],
                                  runs['nc', 'slow_estimates']['valve_command'])


def test_each_run_starts_the_law_state_afresh(values):
    first = simulation.simulate(values, 'edobnc', 0.5)
    second = simulation.simulate(values, 'edobnc', 0.5)
    np.testing.assert_array_equal(first['valve_command'], second['valve_command'])


# Assumption 2: the d each configuration's design model leaves (reproduction.sensitivity).

@pytest.mark.parametrize('solenoid_on', [False, True])
def test_the_default_bounds_hold_d_of_every_configuration(solenoid_on):
    """dmin, dmax cover d with a margin of 1.25 for EDOBNC, DOBNC and NC on the slow run."""
    values = sensitivity.scenario_values('slow', solenoid_on)
    for controller in CASCADE_VARIANTS:
        low, high = sensitivity.model_demand(values, controller)
        assert values['observer.disturbance_min'] <= 1.25 * low
        assert 1.25 * high <= values['observer.disturbance_max']


def test_dobnc_must_absorb_the_damping_mismatch_with_the_solenoid_on():
    """The d of EDOBNC is friction plus hysteresis; DOBNC's adds (b - b^(0)) x2^2: > 20 kN."""
    values = sensitivity.scenario_values('slow', True)
    other = values['load.coulomb_friction'] + values['load.solenoid_on_values.hysteresis_force']
    assert sensitivity.model_demand(values, 'edobnc') == pytest.approx((-other, other))
    low, high = sensitivity.model_demand(values, 'dobnc')
    assert high > 2.0e4 and low < -other
