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

"""Closed-loop runs (core/simulation.py): invariants of every run and the paper's claims."""

from edob_hydraulics.core import config, laws, observer, plant, simulation, trajectory
from edob_hydraulics.core.laws import cascade
from edob_hydraulics.core.metrics import summary
from edob_hydraulics.reproduction import claims
from invariants import assert_physical
import numpy as np
import pytest

PAPER_CONTROLLERS = ('edobnc', 'dobnc', 'nc', 'pi')
SHORT = 3.0        # [s] invariant runs
CLAIM = 40.0       # [s] four slow cycles: the last-cycle figures of the claims
REALISTIC = ['valve_dynamics.enabled=true', 'sensors.quantisation=true', 'sensors.noise=true',
             'sensors.velocity_from_difference=true']


@pytest.fixture(scope='module')
def claim_runs():
    """Return ``{(solenoid_on, controller): metrics}`` of 40 s slow runs, paper gains."""
    runs = {}
    for solenoid in (True, False):
        values = config.load_parameters(overrides={'load.solenoid_on': solenoid,
                                                   'trajectory.kind': 'slow'})
        for controller in PAPER_CONTROLLERS:
            runs[(solenoid, controller)] = summary(simulation.simulate(values, controller,
                                                                       CLAIM))
    return runs


@pytest.mark.parametrize('controller', laws.names())
@pytest.mark.parametrize('scenario', [
    ['load.solenoid_on=true', 'trajectory.kind=slow'],
    ['load.solenoid_on=true', 'trajectory.kind=fast'],
    ['load.solenoid_on=false', 'trajectory.kind=point_to_point'],
    ['load.solenoid_on=true', 'trajectory.kind=slow'] + REALISTIC,
    ['load.solenoid_on=true', 'trajectory.kind=slow', 'load.hysteresis_model=maxwell'],
], ids=['on_slow', 'on_fast', 'off_p2p', 'realistic', 'maxwell'])
def test_every_run_stays_physical(controller, scenario):
    values = config.load_parameters(overrides=scenario)
    result = simulation.simulate(values, controller, SHORT)
    assert_physical(result, also_finite=result.names)
    low, high = values['hydraulics.tank_pressure'], values['hydraulics.supply_pressure']
    figures = summary(result)
    assert figures['finite']
    assert low <= figures['min_pressure_pa'] <= figures['max_pressure_pa'] <= high


@pytest.mark.parametrize('sample_time', [0.005, 0.01])
@pytest.mark.parametrize('controller', ['edobnc', 'pi'])
def test_long_sample_times_stay_finite_and_physical(sample_time, controller):
    """
    The schema's whole sample-time range integrates stably (the defect: NaN at 5-10 ms).

    The plant takes ceil(sample_time / integration_step) RK4 steps per sample, each at most
    integration_step long; whether the controller tracks well this slowly is not asked.
    """
    values = config.load_parameters(overrides=[f'sample_time={sample_time}'])
    params = plant.plant_params(values)
    assert params.integration_substeps == round(sample_time / values['integration_step'])
    assert params.sample_time / params.integration_substeps <= values['integration_step']
    result = simulation.simulate(values, controller, SHORT)
    assert_physical(result, also_finite=result.names)
    assert summary(result)['finite']


def test_runs_are_deterministic():
    values = config.load_parameters(overrides=REALISTIC)
    first = simulation.simulate(values, 'edobnc', 1.0)
    second = simulation.simulate(values, 'edobnc', 1.0)
    for name, trace in first.signals.items():
        np.testing.assert_array_equal(trace, second[name], err_msg=name)


def test_traces_and_metrics_shape():
    values = config.load_parameters()
    result = simulation.simulate(values, 'edobnc', 1.0)
    assert result.time.size == int(round(1.0 / values['sample_time']))
    for name in simulation.MEASURED + simulation.TRUE + simulation.REFERENCE:
        assert result[name].shape == result.time.shape
    assert set(cascade.FIELDS) <= set(result.names)
    np.testing.assert_array_equal(result.error, result['tracking_error'])


def lockstep_by_hand(values, controller, samples):
    """Return the signals of ``samples`` samples, the public functions called one by one."""
    entry = laws.controller(controller)
    law = laws.law_module(entry)
    values = simulation.configure(values, controller)
    times = np.arange(samples) * values['sample_time']
    references = trajectory.trajectory_from_parameters(values).reference(times)
    plant_p = plant.plant_params(values)
    state = plant.initial_state(plant_p, values['initial_position'])
    sensor = plant.initial_sensor_state(state)
    plant.seed_noise(values['sensors.noise_seed'])
    law_p = law.build_params(values)
    law_state = law.initial_state(values, state[plant.ROD_VELOCITY])
    estimates = np.full(observer.ESTIMATE_SIZE, np.nan)
    if entry.observer is not None:
        observer_p = observer.observer_params(values)
        observer_state = observer.initial_state(values)
    measurement = np.empty(plant.MEASUREMENT_SIZE)
    law_out = np.empty(len(law.FIELDS))
    rows = {name: [] for name in simulation.MEASURED + simulation.TRUE + law.FIELDS}
    if entry.observer is not None:
        rows.update({name: [] for name in observer.ESTIMATE_FIELDS})
    for k in range(samples):
        plant.measure(state, sensor, plant_p, measurement)
        if entry.observer is not None:
            observer.output(observer_state, measurement, observer_p, estimates)
        command = law.control(measurement, estimates, references[k], law_state, law_p,
                              law_out)
        if entry.observer is not None:
            observer.update(observer_state, measurement, law_out[law.SLIDING_VARIABLE],
                            observer_p)
            for name, value in zip(observer.ESTIMATE_FIELDS, estimates):
                rows[name].append(value)
        true = tuple(state[:4]) + (plant.true_load_force(state, plant_p),)
        for name, value in zip(simulation.MEASURED + simulation.TRUE + law.FIELDS,
                               tuple(measurement) + true + tuple(law_out)):
            rows[name].append(value)
        plant.step(state, command, plant_p)
    return rows, references


@pytest.mark.parametrize('controller', ['edobnc', 'arc'])
def test_the_compiled_loop_is_the_public_functions_in_lockstep(controller):
    """What the ROS nodes call one by one, the compiled loop calls: the same numbers."""
    values = config.load_parameters(overrides=REALISTIC)
    result = simulation.simulate(values, controller, 0.3)
    rows, references = lockstep_by_hand(values, controller, result.time.size)
    for name, trace in rows.items():
        np.testing.assert_array_equal(result[name], trace, err_msg=name)
    for index, name in enumerate(simulation.REFERENCE):
        np.testing.assert_array_equal(result[name], references[:, index], err_msg=name)


def test_pi_run_has_no_estimates():
    result = simulation.simulate(config.load_parameters(), 'pi', 1.0)
    assert 'disturbance_estimate' not in result
    assert 'final_estimates' not in summary(result)


def test_unknown_controller_and_short_duration():
    values = config.load_parameters()
    with pytest.raises(ValueError, match='unknown controller'):
        simulation.simulate(values, 'lqr', 1.0)
    with pytest.raises(ValueError, match='shorter than one sample'):
        simulation.simulate(values, 'edobnc', 1.0e-5)


def test_claim_edobnc_within_0_2_mm_solenoid_on(claim_runs):
    # The stated engineering bound of the claim (the paper gives no number for Fig. 9).
    peak = claim_runs[(True, 'edobnc')]['last_cycle_max_abs_error_m']
    assert peak <= claims.MAX_ERROR_BOUND


def test_claim_rms_order_solenoid_on(claim_runs):
    rms = {name: claim_runs[(True, name)]['rms_error_m'] for name in PAPER_CONTROLLERS}
    assert rms['edobnc'] < rms['dobnc'] < rms['nc']


@pytest.mark.parametrize('solenoid', [True, False])
def test_claim_pi_worse_than_edobnc(claim_runs, solenoid):
    for metric in ('rms_error_m', 'max_abs_error_m'):
        assert claim_runs[(solenoid, 'pi')][metric] > claim_runs[(solenoid, 'edobnc')][metric]


def test_claim_solenoid_off_observers_alike_and_beat_nc(claim_runs):
    edob = claim_runs[(False, 'edobnc')]['rms_error_m']
    dob = claim_runs[(False, 'dobnc')]['rms_error_m']
    nc = claim_runs[(False, 'nc')]['rms_error_m']
    assert edob == pytest.approx(dob, rel=0.25)
    assert edob < nc and dob < nc


def test_claim_estimates_bounded(claim_runs):
    for solenoid in (True, False):
        assert all(claim_runs[(solenoid, 'edobnc')]['estimates_bounded'].values())
