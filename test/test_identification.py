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
Plant identification (edob_hydraulics.identification): known answers and refusals.

The fast tests check the numerics on data whose answer is exact (a Savitzky-Golay filter
on a cubic, instrumental variables against errors in variables, the load's fit on a force
made by the load's own model) and the refusals (one line, exit 2). The ``slow`` ones make
bags from edob-sim's simulation with known, non-default parameters (the ideal plant, the
rig with its noise, a Maxwell truth) and identify them through ``edob-sim identify``.
"""

import json
import math

import bag_factory
from edob_hydraulics.bag import writer
from edob_hydraulics.cli import sim
from edob_hydraulics.core import config, simulation
from edob_hydraulics.identification import excitation, load_fit, numerics
import numpy as np
import pytest

LOAD = {'load.solenoid_on': False, 'load.solenoid_off_values.damping_extend': 4.2e6,
        'load.solenoid_off_values.damping_retract': 2.9e6,
        'load.solenoid_off_values.hysteresis_force': 2000.0, 'load.coulomb_friction': 1800.0,
        'load.hysteresis_length': 0.003, 'load.friction_velocity_band': 0.0015,
        'load.maxwell_time_constant': 0.008}


def test_savitzky_golay_is_exact_on_a_cubic_and_zero_phase():
    dt = 0.001
    t = np.arange(200) * dt
    x = 0.1 + 0.3 * t - 2.0 * t ** 2 + 5.0 * t ** 3
    filter_ = numerics.SavitzkyGolay(10, dt)
    inner = filter_.trim(t)
    assert np.allclose(filter_.apply(x), 0.1 + 0.3 * inner - 2.0 * inner ** 2 + 5.0 * inner ** 3)
    assert np.allclose(filter_.apply(x, 1), 0.3 - 4.0 * inner + 15.0 * inner ** 2)
    assert np.allclose(filter_.apply(x, 2), -4.0 + 30.0 * inner)
    # zero phase: the velocity kernel is odd, the value's and acceleration's even
    assert np.allclose(filter_.kernels[1], -filter_.kernels[1][::-1])
    assert np.allclose(filter_.kernels[2], filter_.kernels[2][::-1])
    assert abs(filter_.kernels[1] @ filter_.kernels[2]) < 1e-9 * np.linalg.norm(
        filter_.kernels[1]) * np.linalg.norm(filter_.kernels[2])


def test_instruments_remove_the_errors_in_variables_bias():
    rng = np.random.default_rng(3)
    n = 20000
    true = np.sin(np.arange(n) * 0.01) + 0.5 * np.sin(np.arange(n) * 0.0037)
    noisy = true + 0.5 * rng.standard_normal(n)
    y = 2.0 * true + 0.1 * rng.standard_normal(n)
    lag = 5
    plain = numerics.least_squares(noisy[lag:, None], y[lag:])
    iv = numerics.least_squares(noisy[lag:, None], y[lag:], instruments=noisy[:-lag, None],
                                hac_lag=20)
    assert plain.theta[0] < 1.8          # attenuated by the noise in the regressor
    assert abs(iv.theta[0] - 2.0) < 3.0 * iv.standard_error[0]


def test_golden_finds_a_bounded_minimum():
    found, value = numerics.golden(lambda v: (math.log(v) - math.log(0.003)) ** 2, 1e-4, 1e-1,
                                   tolerance=1e-4)
    assert found == pytest.approx(0.003, rel=1e-3)
    assert value < 1e-6


def _synthetic_signals(model, seconds=20.0, dt=0.001, seed=2):
    """
    Signals whose force is the load's own model along a multisine velocity, with noise.

    The force is smoothed by the filter, as prepare() smooths the recorded pressures.
    """
    smoother = numerics.SavitzkyGolay(20, dt)
    t = np.arange(int(seconds / dt) + 2 * smoother.half_width) * dt
    velocity = excitation.multisine(t, speed=0.03)[:, 1]
    shape = 0.003 if model == load_fit.BOUC_WEN else 0.008
    x = load_fit.regressors(model, velocity, dt, 0.0015, shape)
    theta = [4.2e6, 2.9e6, 1800.0] + ([2000.0] if model == load_fit.BOUC_WEN else []) + [50.0]
    rng = np.random.default_rng(seed)
    force = smoother.apply(x @ np.array(theta)) + 100.0 * rng.standard_normal(
        t.size - 2 * smoother.half_width)
    inner = smoother.trim(velocity)
    return load_fit.Signals(velocity=inner, force=force, instrument_velocity=inner, dt=dt,
                            smoother=smoother)


@pytest.mark.parametrize('model', load_fit.MODELS)
def test_load_fit_gives_the_known_load_back(model):
    fitted = load_fit.fit([_synthetic_signals(model)], model, hac_lag=50)
    truth = {'damping_extend': 4.2e6, 'damping_retract': 2.9e6, 'coulomb_friction': 1800.0,
             'force_offset': 50.0, 'friction_velocity_band': 0.0015}
    if model == load_fit.BOUC_WEN:
        truth.update(hysteresis_force=2000.0, hysteresis_length=0.003)
    else:
        truth['maxwell_time_constant'] = 0.008
    for name, value in truth.items():
        error = fitted.standard_errors[name]
        assert abs(fitted.values[name] - value) <= max(4.0 * error, 0.02 * abs(value)), name


def test_the_better_hysteresis_model_has_the_smaller_held_out_error():
    fit_data = _synthetic_signals(load_fit.MAXWELL, seed=4)
    held_out = _synthetic_signals(load_fit.MAXWELL, seed=5)
    errors = {model: load_fit.validation_rms(load_fit.fit([fit_data], model, 50), [held_out])
              for model in load_fit.MODELS}
    assert errors[load_fit.MAXWELL] < 0.5 * errors[load_fit.BOUC_WEN]


def test_profile_lookup_takes_a_path(tmp_path):
    path = tmp_path / 'profile.yaml'
    path.write_text('plant_sim:\n  ros__parameters:\n    load.coulomb_friction: 1234.0\n')
    assert config.profile_file(str(path)) == str(path)
    assert config.load_parameters([config.profile_file(str(path))])[
        'load.coulomb_friction'] == 1234.0
    with pytest.raises(config.ParameterError):
        config.profile_file('no_such_profile')


def _refused(capsys, argv):
    status = sim.main(argv)
    err = capsys.readouterr().err
    assert status == 2
    assert len(err.strip().splitlines()) == 1
    assert 'Traceback' not in err
    return err


def test_refusals_are_one_line_and_exit_2(tmp_path, capsys):
    short = bag_factory.sinusoid_run(1, 500, 0.001, [0.0])
    writer.write_run(str(tmp_path / 'short'), short)
    assert 'too short' in _refused(capsys, ['identify', str(tmp_path / 'short'),
                                            '--out', str(tmp_path / 'o1')])
    still = bag_factory.sinusoid_run(1, 4000, 0.001, [0.0])
    still.signals['valve_command'] = np.zeros(len(still.time))
    writer.write_run(str(tmp_path / 'still'), still)
    assert 'no excitation' in _refused(capsys, ['identify', str(tmp_path / 'still'),
                                                '--out', str(tmp_path / 'o2')])
    saturated = bag_factory.sinusoid_run(1, 4000, 0.001, [0.0])
    saturated.signals['valve_command'] = np.where(
        np.arange(len(saturated.time)) % 2 == 0, 10.0, -10.0)
    writer.write_run(str(tmp_path / 'saturated'), saturated)
    assert 'saturated' in _refused(capsys, ['identify', str(tmp_path / 'saturated'),
                                            '--out', str(tmp_path / 'o3')])
    missing = bag_factory.sinusoid_run(1, 4000, 0.001, [0.0])
    writer.write_bag(str(tmp_path / 'missing'),
                     writer.run_messages(missing, only=('measurement', 'valve_command')))
    assert 'missing required topics' in _refused(
        capsys, ['identify', str(tmp_path / 'missing'), '--out', str(tmp_path / 'o4')])
    (tmp_path / 'secret.txt').write_text('password=hunter2\n')
    err = _refused(capsys, ['identify', str(tmp_path / 'secret.txt'), '--out',
                            str(tmp_path / 'o5')])
    assert 'hunter2' not in err


def _bag(tmp_path, name, profile, model, duration):
    csv = excitation.write_csv(str(tmp_path / f'{name}.csv'), duration)
    files = [config.profile_file(profile)] if profile else None
    values = config.load_parameters(files, dict(LOAD, **{
        'trajectory.kind': 'csv', 'trajectory.csv_file': csv, 'initial_position': 0.3,
        'load.hysteresis_model': model}))
    run = simulation.simulate(values, 'edobnc', duration)
    writer.write_run(str(tmp_path / name), run)
    return str(tmp_path / name), values


def _identified(tmp_path, bag, capsys):
    out = tmp_path / (bag.rsplit('/', 1)[-1] + '_id')
    assert sim.main(['identify', bag, '--out', str(out)]) == 0
    capsys.readouterr()
    summary = json.loads((out / 'identification.json').read_text())
    assert config.load_parameters([config.profile_file(str(out / 'profile.yaml'))])
    return summary, out


def _check_load(found, tolerances):
    truth = {'damping_extend': 4.2e6, 'damping_retract': 2.9e6, 'coulomb_friction': 1800.0,
             'hysteresis_force': 2000.0}
    for name, relative in tolerances.items():
        entry = found[name]
        deviation = abs(entry['value'] - truth[name])
        assert deviation <= relative * truth[name], (name, entry)


@pytest.mark.slow
def test_ideal_plant_known_answers(tmp_path, capsys):
    bag, _ = _bag(tmp_path, 'ideal', 'ideal', 'bouc_wen', 15.0)
    summary, out = _identified(tmp_path, bag, capsys)
    assert summary['validation']['chosen_model'] == 'bouc_wen'
    found = summary['load']['bouc_wen']['values']
    _check_load(found, {'damping_extend': 0.01, 'damping_retract': 0.01,
                        'coulomb_friction': 0.03, 'hysteresis_force': 0.03})
    hydraulics = summary['hydraulics']
    assert hydraulics['bulk_modulus']['value'] == pytest.approx(1.0e9, rel=0.03)
    assert hydraulics['flow_gain_piston']['value'] == pytest.approx(8.91e-8, rel=0.03)
    # no leakage, no valve dynamics, no bias in the truth: none is reported as a number
    assert summary['hydraulics']['leakage_coefficient'].get('identified') is False
    assert summary['valve']['null_bias'].get('identified') is False
    assert abs(summary['valve']['null_bias']['value']) < 0.02
    assert (out / 'REPORT.md').is_file() and (out / 'prediction.png').is_file()


@pytest.mark.slow
def test_rig_with_noise_known_answers_and_prediction(tmp_path, capsys):
    bag, values = _bag(tmp_path, 'rig', 'rig', 'bouc_wen', 20.0)
    summary, out = _identified(tmp_path, bag, capsys)
    found = summary['load']['bouc_wen']['values']
    _check_load(found, {'damping_extend': 0.05, 'damping_retract': 0.05,
                        'coulomb_friction': 0.10, 'hysteresis_force': 0.20})
    hydraulics = summary['hydraulics']
    assert hydraulics['bulk_modulus']['value'] == pytest.approx(0.7e9, rel=0.05)
    assert hydraulics['leakage_coefficient']['value'] == pytest.approx(2.5e-13, rel=0.2)
    for chamber in ('flow_gain_piston', 'flow_gain_rod'):   # 0.9 of Table 1's
        assert hydraulics[chamber]['value'] == pytest.approx(0.9 * 8.91e-8, rel=0.02)
    assert summary['valve']['computation_delay_samples']['value'] == 1
    # the truth has no null bias: none is reported (0 V is the valve's null)
    assert summary['valve']['null_bias'].get('identified') is False
    # the load within 3 of its reported standard errors (the statistical part of the error)
    truth = {'damping_extend': 4.2e6, 'damping_retract': 2.9e6, 'coulomb_friction': 1800.0,
             'hysteresis_force': 2000.0}
    for name, value in truth.items():
        entry = found[name]
        assert abs(entry['value'] - value) <= 3.0 * entry['standard_error'], (name, entry)
    # the identified plant predicts 50 ms ahead within 2x the true plant's error
    from edob_hydraulics.identification import identify, recordings
    segment = recordings.read(bag, 2.5e7)
    _, held_out = identify.split([segment])
    identified = summary['load']['bouc_wen']['prediction_rms']['position_m']
    true_fit = load_fit.LoadFit(model='bouc_wen', values={
        'damping_extend': 4.2e6, 'damping_retract': 2.9e6, 'coulomb_friction': 1800.0,
        'hysteresis_force': 2000.0, 'force_offset': 0.0, 'friction_velocity_band': 0.0015,
        'hysteresis_length': 0.003}, standard_errors={}, ols={}, residual_rms=0.0, fit=None,
        samples=0)
    from edob_hydraulics.identification import hydraulic_fit
    true_valve = hydraulic_fit.HydraulicFit(
        values={}, standard_errors={}, identified={}, residual_rms=0.0, residual_static=0.0,
        valve=hydraulic_fit.Valve(1, 0.0, 0.0, values['valve_dynamics.natural_frequency']))
    truth = identify.predict(held_out, values, true_valve, true_fit)
    assert identified <= 2.0 * truth['rms']['position_m']


@pytest.mark.slow
def test_maxwell_truth_is_told_from_bouc_wen(tmp_path, capsys):
    bag, _ = _bag(tmp_path, 'maxwell', 'ideal', 'maxwell', 15.0)
    summary, _ = _identified(tmp_path, bag, capsys)
    assert summary['validation']['chosen_model'] == 'maxwell'
    loads = summary['load']
    assert (loads['maxwell']['validation']['force_balance_rms_n']
            < loads['bouc_wen']['validation']['force_balance_rms_n'])
    assert loads['maxwell']['values']['maxwell_time_constant']['value'] == pytest.approx(
        0.008, rel=0.2)


def test_a_few_lost_samples_are_filled_the_command_held():
    from edob_hydraulics.identification import recordings
    time = np.array([0.0, 0.001, 0.002, 0.005, 0.006])      # samples 3 and 4 lost
    ramp = np.array([0.0, 1.0, 2.0, 5.0, 6.0])
    segment = recordings.Segment(
        path='bag', time=time, position=ramp, piston_pressure=ramp, rod_pressure=ramp,
        supply_pressure=ramp, command=np.array([1.0, 2.0, 3.0, 4.0, 5.0]),
        reference=np.column_stack([ramp] * 4), sample_time=0.001, controller=None,
        solenoid_on=None, max_command=10.0, recorded_velocity=ramp)
    filled = recordings._filled(segment, time, 0.001)
    assert filled.filled == 2 and len(filled) == 7
    np.testing.assert_allclose(filled.position, np.arange(7.0))     # linear across the gap
    np.testing.assert_allclose(filled.time, np.arange(7) * 0.001)
    assert list(filled.command) == [1.0, 2.0, 3.0, 3.0, 3.0, 4.0, 5.0]   # held, as a valve


@pytest.mark.slow
def test_two_bags_fit_on_the_first_and_validate_on_the_second(tmp_path, capsys):
    first, _ = _bag(tmp_path, 'first', 'ideal', 'bouc_wen', 12.0)
    second, _ = _bag(tmp_path, 'second', 'ideal', 'bouc_wen', 8.0)
    out = tmp_path / 'both'
    assert sim.main(['identify', first, second, '--out', str(out), '--no-replay']) == 0
    capsys.readouterr()
    summary = json.loads((out / 'identification.json').read_text())
    assert summary['bags'] == [first, second]
    assert summary['samples_filled'] == {first: 0, second: 0}
    _check_load(summary['load']['bouc_wen']['values'],
                {'damping_extend': 0.02, 'damping_retract': 0.02})
