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

"""The cylinder model (core/plant.py): equilibria, compressibility, limits, sensors."""

import math

from edob_hydraulics.core import config, load, model, plant
import numpy as np
import pytest

SAMPLES_PER_SECOND = 1000

# No load at all: no friction, no damping, no hysteresis.
NO_LOAD = ['load.coulomb_friction=0.0', 'load.hysteresis_model=none',
           'load.solenoid_on=false', 'load.solenoid_off_values.damping_extend=0.0',
           'load.solenoid_off_values.damping_retract=0.0',
           'load.solenoid_off_values.hysteresis_force=0.0']


def params(*overrides):
    """Return PlantParams of the defaults with ``overrides``."""
    return plant.plant_params(config.load_parameters(overrides=list(overrides)))


def run(state, p, command, samples):
    """Step ``state`` in place ``samples`` times under a constant command."""
    for _ in range(samples):
        plant.step(state, command, p)
    return state


def test_rest_pressures_balance_the_areas():
    p = params()
    piston, rod = plant.rest_pressures(p)
    assert piston * p.piston_area == pytest.approx(rod * p.annulus_area, rel=1e-12)
    assert p.tank_pressure < piston < rod < p.supply_pressure  # P1 = a P2, a = A2 / A1 < 1


@pytest.mark.parametrize('position', [0.0, 0.05, 0.35, 0.7])
def test_rest_state_has_zero_derivative_without_load(position):
    p = params(*NO_LOAD)
    state = plant.initial_state(p, position)
    rate = np.empty(plant.STATE_SIZE)
    plant.derivatives(state, 0.0, p, rate)
    # force balance P1 A1 = P2 A2: no acceleration; closed valve, no motion: no pressure rate
    assert rate[plant.ROD_VELOCITY] == pytest.approx(0.0, abs=1e-9)
    assert rate[plant.ROD_POSITION] == 0.0
    assert rate[plant.PISTON_PRESSURE] == 0.0
    assert rate[plant.ROD_PRESSURE] == 0.0


def test_cylinder_at_rest_stays_put_with_zero_command():
    p = params(*NO_LOAD)
    state = plant.initial_state(p, 0.05)
    start = state.copy()
    run(state, p, 0.0, SAMPLES_PER_SECOND)
    assert state[plant.ROD_POSITION] == pytest.approx(start[plant.ROD_POSITION], abs=1e-12)
    assert state[plant.ROD_VELOCITY] == pytest.approx(0.0, abs=1e-9)
    assert state[plant.PISTON_PRESSURE] == pytest.approx(start[plant.PISTON_PRESSURE], rel=1e-9)
    assert state[plant.ROD_PRESSURE] == pytest.approx(start[plant.ROD_PRESSURE], rel=1e-9)


@pytest.mark.parametrize('kick', [-2.0e6, 1.0e6, 3.0e6])
def test_closed_valve_pressures_follow_compressibility(kick):
    """With u = 0, no load, no leakage: dP = -beta dV / V, so P - P0 = -beta ln(V / V0)."""
    p = params(*NO_LOAD)
    state = plant.initial_state(p, 0.3)
    state[plant.PISTON_PRESSURE] += kick  # unbalance: the rod oscillates on the oil springs
    x0, p10, p20 = state[0], state[plant.PISTON_PRESSURE], state[plant.ROD_PRESSURE]
    moved = 0.0
    for _ in range(20):
        run(state, p, 0.0, 1)
        moved = max(moved, abs(state[0] - x0))
        volume_ratio_1 = (p.dead_volume_piston + p.piston_area * state[0]) / (
            p.dead_volume_piston + p.piston_area * x0)
        volume_ratio_2 = (p.dead_volume_rod - p.annulus_area * state[0]) / (
            p.dead_volume_rod - p.annulus_area * x0)
        assert p.tank_pressure < state[plant.PISTON_PRESSURE] < p.supply_pressure
        assert state[plant.PISTON_PRESSURE] - p10 == pytest.approx(
            -p.bulk_modulus * math.log(volume_ratio_1), rel=1e-6, abs=1.0)
        assert state[plant.ROD_PRESSURE] - p20 == pytest.approx(
            -p.bulk_modulus * math.log(volume_ratio_2), rel=1e-6, abs=1.0)
    assert moved > 1e-6  # the check was not trivial


@pytest.mark.parametrize('command', [-10.0, -1.0, 0.0, 1.0, 10.0])
@pytest.mark.parametrize('pressure_name', ['supply', 'tank', 'above', 'below'])
def test_flow_functions_never_take_sqrt_of_negative(command, pressure_name):
    p = params()
    pressure = {'supply': p.supply_pressure, 'tank': p.tank_pressure,
                'above': 2.0 * p.supply_pressure, 'below': 0.0}[pressure_name]
    for value in (model.flow_function_piston(command, pressure, p.supply_pressure,
                                             p.tank_pressure),
                  model.flow_function_rod(command, pressure, p.supply_pressure,
                                          p.tank_pressure)):
        assert math.isfinite(value) and value >= 0.0


def test_flow_functions_follow_eq_9():
    p = params()
    ps, pt = p.supply_pressure, p.tank_pressure
    assert model.flow_function_piston(1.0, 1.0e7, ps, pt) == pytest.approx(math.sqrt(ps - 1e7))
    assert model.flow_function_piston(-1.0, 1.0e7, ps, pt) == pytest.approx(math.sqrt(1e7 - pt))
    assert model.flow_function_rod(1.0, 1.0e7, ps, pt) == pytest.approx(math.sqrt(1e7 - pt))
    assert model.flow_function_rod(-1.0, 1.0e7, ps, pt) == pytest.approx(math.sqrt(ps - 1e7))


@pytest.mark.parametrize('command, end', [(10.0, 'stroke'), (-10.0, 'zero')])
def test_end_stops_hold_the_rod(command, end):
    p = params(*NO_LOAD)
    state = plant.initial_state(p, 0.35)
    for _ in range(5 * SAMPLES_PER_SECOND):
        plant.step(state, command, p)
        assert 0.0 <= state[plant.ROD_POSITION] <= p.stroke
        assert p.tank_pressure <= state[plant.PISTON_PRESSURE] <= p.supply_pressure
        assert p.tank_pressure <= state[plant.ROD_PRESSURE] <= p.supply_pressure
    assert state[plant.ROD_POSITION] == (p.stroke if end == 'stroke' else 0.0)
    assert state[plant.ROD_VELOCITY] == 0.0


def test_apply_limits_clamps_pressures_and_hysteresis():
    p = params()
    state = plant.initial_state(p, 0.1)
    state[plant.PISTON_PRESSURE] = 2.0 * p.supply_pressure
    state[plant.ROD_PRESSURE] = -1.0
    state[plant.HYSTERESIS] = 3.0
    plant.apply_limits(state, p)
    assert state[plant.PISTON_PRESSURE] == p.supply_pressure
    assert state[plant.ROD_PRESSURE] == p.tank_pressure
    assert state[plant.HYSTERESIS] == 1.0


def test_command_is_saturated_at_the_valve_limit():
    p = params()
    above = plant.initial_state(p, 0.2)
    at_limit = above.copy()
    plant.step(above, 100.0, p)
    plant.step(at_limit, p.max_command, p)
    np.testing.assert_array_equal(above, at_limit)


@pytest.mark.parametrize('position', [0.0, 0.35, 0.7])
def test_chamber_stiffness_is_positive(position):
    p = params()
    h1, h2 = model.chamber_stiffness(position, p)
    assert h1 == pytest.approx(p.bulk_modulus / (p.dead_volume_piston + p.piston_area * position))
    assert h2 == pytest.approx(p.bulk_modulus / (p.dead_volume_rod - p.annulus_area * position))
    assert h1 > 0.0 and h2 > 0.0


def test_valve_dynamics_lag_the_command():
    p = params('valve_dynamics.enabled=true')
    state = plant.initial_state(p, 0.2)
    plant.step(state, 5.0, p)
    assert 0.0 < state[plant.SPOOL] < 5.0
    run(state, p, 5.0, 100)
    assert state[plant.SPOOL] == pytest.approx(5.0, rel=1e-3)


def test_measurement_is_the_state_by_default():
    p = params()
    state = plant.initial_state(p, 0.2)
    state[plant.ROD_VELOCITY] = 0.01
    sensor = plant.initial_sensor_state(state)
    out = np.empty(plant.MEASUREMENT_SIZE)
    plant.measure(state, sensor, p, out)
    np.testing.assert_array_equal(out[:4], state[:4])
    assert out[4] == p.supply_pressure   # Ps, as the rig's supply transducer reads it


def test_quantised_measurement_is_on_the_adc_grid():
    p = params('sensors.quantisation=true')
    state = plant.initial_state(p, 0.123456789)
    out = np.empty(plant.MEASUREMENT_SIZE)
    plant.measure(state, plant.initial_sensor_state(state), p, out)
    lsb = p.stroke / p.adc_levels
    assert abs(out[0] - state[0]) <= 0.5 * lsb + 1e-15
    assert (out[0] / lsb) == pytest.approx(round(out[0] / lsb), abs=1e-6)


def test_velocity_from_backward_difference():
    p = params('sensors.velocity_from_difference=true')
    state = plant.initial_state(p, 0.2)
    sensor = plant.initial_sensor_state(state)
    out = np.empty(plant.MEASUREMENT_SIZE)
    plant.measure(state, sensor, p, out)
    assert out[1] == 0.0
    state[plant.ROD_POSITION] += 1.0e-4
    plant.measure(state, sensor, p, out)
    assert out[1] == pytest.approx(1.0e-4 / p.sample_time)


def test_true_load_force_matches_load_model():
    p = params('load.hysteresis_model=none')
    state = plant.initial_state(p, 0.2)
    state[plant.ROD_VELOCITY] = 0.05
    expected = p.damping_extend * 0.05 ** 2 + p.coulomb_friction * math.tanh(
        0.05 / p.friction_velocity_band)
    assert plant.true_load_force(state, p) == pytest.approx(expected)


def reference_step(state, valve_command, p):
    """Do RK4 of one sample on arrays, as ``plant.step`` did before it kept scalars."""
    command = min(max(valve_command, -p.max_command), p.max_command)
    h = p.sample_time / p.integration_substeps
    k1, k2, k3, k4 = (np.empty(plant.STATE_SIZE) for _ in range(4))
    for _ in range(p.integration_substeps):
        plant.derivatives(state, command, p, k1)
        plant.derivatives(state + 0.5 * h * k1, command, p, k2)
        plant.derivatives(state + 0.5 * h * k2, command, p, k3)
        plant.derivatives(state + h * k3, command, p, k4)
        state += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        plant.apply_limits(state, p)


@pytest.mark.parametrize('overrides', [
    (), ('load.solenoid_on=true',), ('valve_dynamics.enabled=true',),
    ('load.hysteresis_model=maxwell',), ('load.hysteresis_model=none',),
    ('sample_time=0.0025',)])
@pytest.mark.parametrize('position', [0.1, 0.695])
def test_step_is_rk4_on_arrays_to_the_bit(overrides, position):
    p = params(*overrides)
    state = plant.initial_state(p, position)
    expected = state.copy()
    samples = np.arange(600)
    commands = 3.0 * np.sin(samples * 0.05) + 0.5 * np.sign(np.sin(samples * 0.3))
    commands[300:340] = 100.0   # beyond the valve limit, from 0.695 m into the end stop
    at_stop = 0
    for command in commands:
        plant.step(state, command, p)
        reference_step(expected, command, p)
        np.testing.assert_array_equal(state, expected)
        at_stop += state[plant.ROD_POSITION] == p.stroke
    assert (at_stop > 0) == (position > 0.5)


def test_friction_is_fc_tanh_to_the_bit():
    coulomb, band = 2500.0, 1e-3
    bands = np.concatenate([np.linspace(-30.0, 30.0, 60001), [19.99999999, 20.0, 20.000001],
                            np.logspace(-12.0, 2.0, 2000), -np.logspace(-12.0, 2.0, 2000),
                            [0.0, -0.0, np.inf, -np.inf]])
    for velocity in bands * band:
        expected = coulomb * math.tanh(velocity / band)
        actual = load.friction_force(velocity, coulomb, band)
        assert actual == expected and math.copysign(1.0, actual) == math.copysign(1.0, expected)
    assert math.isnan(load.friction_force(math.nan, coulomb, band))
    # what the shortcut beyond TANH_SATURATION bands rests on: tanh is 1 there, to the bit
    for x in np.linspace(19.1, 40.0, 2000):
        assert math.tanh(x) == 1.0
