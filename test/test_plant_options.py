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
Plant options and profiles: each option changes the result the expected way.

Short runs (4 s simulated, the slow reference, solenoid on: the defaults) of each option
against the same run without it; the profiles' files; and the invariants the options must
keep (pressures within [Pt, Ps], finite signals). With every option at its default the
results are those of before (test_simulation.py, test_reproduction.py check them).
"""

import json
import math

from edob_hydraulics.cli import sim
from edob_hydraulics.core import config, metrics, model, plant, simulation
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.core.laws import cascade, obcc
import numpy as np
import pytest

DURATION = 4.0   # [s] simulated per run
CONTROLLERS = ('pi', 'arc', 'obcc', 'nc', 'dobnc', 'edobnc')
MISMATCH = ('mismatch.bulk_modulus_factor=0.7', 'mismatch.flow_gain_factor=0.9',
            'mismatch.leakage_coefficient=2.5e-13')


def _run(controller, overrides=(), duration=DURATION, profile=None):
    files = [config.profile_file(profile)] if profile else None
    return simulation.simulate(config.load_parameters(files, list(overrides)), controller,
                               duration)


def _rms(run):
    return metrics.summary(run)['rms_error_m']


# -- profiles ---------------------------------------------------------------------------------

def test_the_profiles_are_there():
    assert {'ideal', 'rig', 'rig_large_signal'} <= set(config.profile_names())


@pytest.mark.parametrize('profile', ['ideal', 'rig', 'rig_large_signal'])
def test_each_profile_loads_and_validates(profile):
    path = config.profile_file(profile)
    assert config.parse_params_file(path)   # known names, right sections, values in range
    config.load_parameters([path])


def test_ideal_is_section_4_the_defaults():
    assert config.load_parameters([config.profile_file('ideal')]) == config.load_parameters()


@pytest.mark.parametrize('profile, valve_hz', [('rig', 100.0), ('rig_large_signal', 50.0)])
def test_rig_sets_every_item_of_issue_13(profile, valve_hz):
    values = config.load_parameters([config.profile_file(profile)])
    assert values['valve_dynamics.enabled']
    assert values['valve_dynamics.natural_frequency'] == pytest.approx(2.0 * math.pi * valve_hz)
    assert values['valve_dynamics.damping_ratio'] == 0.7
    assert values['sensors.quantisation'] and values['sensors.adc_bits'] == 16
    assert values['cylinder.stroke'] == 0.7          # the position A/D spans the 700 mm
    assert values['valve.dac_quantisation'] and values['valve.dac_bits'] == 16
    assert values['sensors.velocity_from_difference']
    assert values['sensors.noise']
    assert values['sensors.position_noise_std'] == 5.0e-6
    assert values['sensors.pressure_noise_std'] == 2.0e4
    assert values['computation_delay_samples'] == 1
    assert values['mismatch.bulk_modulus_factor'] == 0.7
    assert values['mismatch.flow_gain_factor'] == 0.9
    assert values['mismatch.leakage_coefficient'] > 0.0
    assert values['sensors.supply_pressure_transducer']
    assert values['supply_pressure_measured']        # and the controllers use it
    assert values['mismatch.supply_pressure_factor'] == 1.0   # no source for a Ps apart


def test_a_profile_goes_before_params_and_set(tmp_path):
    user = tmp_path / 'user.yaml'
    user.write_text('plant_sim:\n  ros__parameters:\n    computation_delay_samples: 0\n')
    values = config.load_parameters([config.profile_file('rig'), str(user)],
                                    ['mismatch.flow_gain_factor=1.0'])
    assert values['computation_delay_samples'] == 0
    assert values['mismatch.flow_gain_factor'] == 1.0
    assert values['mismatch.bulk_modulus_factor'] == 0.7


def test_edob_sim_run_takes_a_profile(tmp_path):
    out = tmp_path / 'out'
    assert sim.main(['run', '--profile', 'rig', '--controller', 'pi', '--duration', '0.2',
                     '--out', str(out)]) == 0
    summary = json.loads((out / 'metrics.json').read_text())
    assert summary['scenario']['params_file'] == 'profile rig'
    assert summary['pressure_clamp_fraction'] == 0.0


def test_an_unknown_profile_is_one_line_and_status_2(tmp_path, capsys):
    with pytest.raises(ParameterError, match='unknown profile'):
        config.profile_file('nope')
    status = sim.main(['run', '--profile', 'nope', '--out', str(tmp_path / 'out'),
                       '--duration', '0.01'])
    error = capsys.readouterr().err
    assert status == 2
    assert error.count('\n') == 1 and 'unknown profile' in error


# -- nominal-model mismatch ---------------------------------------------------------------------

def test_the_mismatch_changes_the_plant_not_the_controllers_nominal_model():
    nominal = config.load_parameters()
    values = config.load_parameters(None, list(MISMATCH))
    true = plant.plant_params(values)
    assert true.bulk_modulus == 0.7 * nominal['hydraulics.bulk_modulus']
    assert true.flow_gain_piston == 0.9 * nominal['valve.flow_gain_piston']
    assert true.flow_gain_rod == 0.9 * nominal['valve.flow_gain_rod']
    assert true.leakage_coefficient == 2.5e-13
    law = obcc.build_params(values)
    assert law.bulk_modulus == nominal['hydraulics.bulk_modulus']
    assert law.flow_gain_piston == nominal['valve.flow_gain_piston']
    assert law.leakage_coefficient == nominal['cylinder.leakage_coefficient']


def test_the_default_mismatch_is_none():
    values = config.load_parameters()
    assert plant.true_values(values) == {}


def test_the_mismatch_raises_pi_error():
    # PI has no model: the softer, slower true plant lowers its loop gain.
    assert _rms(_run('pi', MISMATCH)) > 1.2 * _rms(_run('pi'))


def test_the_mismatch_costs_edobnc_less_than_nc():
    # NC's error is the uncompensated load's; the mismatch's force error adds to it. The
    # EDOB's d^ takes up the slow part of that force error, so EDOBNC's error grows by less
    # (in metres; relative to its far smaller error, it grows by more).
    nc_increase = _rms(_run('nc', MISMATCH)) - _rms(_run('nc'))
    edobnc_increase = _rms(_run('edobnc', MISMATCH)) - _rms(_run('edobnc'))
    assert 0.0 < edobnc_increase < nc_increase


# -- valve dynamics, delay, D/A -------------------------------------------------------------

def test_valve_dynamics_raise_obcc_error():
    # OBCC's force loop (kf) asks for force rates that a 100 Hz valve does not deliver.
    assert _rms(_run('obcc', ['valve_dynamics.enabled=true'])) > 2.0 * _rms(_run('obcc'))


@pytest.mark.parametrize('controller', CONTROLLERS)
def test_the_one_sample_delay_raises_every_controller_error(controller):
    assert _rms(_run(controller, ['computation_delay_samples=1'])) > _rms(_run(controller))


def test_the_delay_applies_the_previous_command():
    # Replaying the recorded commands one sample late reproduces the delayed run's plant.
    values = config.load_parameters(None, ['computation_delay_samples=1'])
    run = simulation.simulate(values, 'pi', 0.2)
    replay = plant.plant_params(config.load_parameters())
    state = plant.initial_state(replay, values['initial_position'])
    commands = np.concatenate([[0.0], run['valve_command'][:-1]])
    positions = []
    for command in commands:
        positions.append(state[plant.ROD_POSITION])
        plant.step(state, command, replay)
    np.testing.assert_array_equal(positions, run['true_position'])


def test_hold_command_holds_one_sample():
    p = plant.plant_params(config.load_parameters(None, ['computation_delay_samples=1']))
    held = np.zeros(1)
    assert [plant.hold_command(held, u, p) for u in (1.0, 2.0, 3.0)] == [0.0, 1.0, 2.0]
    p0 = plant.plant_params(config.load_parameters())
    assert plant.hold_command(held, 4.0, p0) == 4.0 and held[0] == 3.0


def test_the_dac_moves_the_command_by_at_most_half_an_lsb():
    p = plant.plant_params(config.load_parameters(None, ['valve.dac_quantisation=true']))
    lsb = 10.0 / 2 ** 15
    assert p.dac_lsb == lsb
    commands = np.concatenate([np.linspace(-9.99, 9.99, 20001), [0.0, 1e-9, -1e-9]])
    output = np.array([plant.dac_output(u, p) for u in commands])
    assert np.max(np.abs(output - commands)) <= 0.5 * lsb * (1.0 + 1e-12)
    assert plant.dac_output(0.0, p) == 0.0                     # 0 V is exactly 0 counts
    assert plant.dac_output(20.0, p) == 10.0 - lsb            # largest count: 2^15 - 1
    assert plant.dac_output(-20.0, p) == -10.0                # smallest: -2^15
    off = plant.plant_params(config.load_parameters())
    assert plant.dac_output(1.23456789, off) == 1.23456789


def test_the_dac_changes_the_run_a_little():
    plain = _run('edobnc', duration=1.0)
    quantised = _run('edobnc', ['valve.dac_quantisation=true'], duration=1.0)
    difference = np.max(np.abs(quantised['true_position'] - plain['true_position']))
    assert 0.0 < difference < 1e-5


# -- measured supply pressure -----------------------------------------------------------------

def _supply_measurements(overrides):
    run = _run('pi', ['sensors.supply_pressure_transducer=true'] + list(overrides),
               duration=0.2)
    return run['supply_pressure'], run.parameters['hydraulics.supply_pressure']


def test_measured_supply_pressure_is_the_parameter_without_noise():
    measured, parameter = _supply_measurements([])
    assert np.all(measured == parameter)
    assert np.array_equal(_run('pi', ['sensors.supply_pressure_transducer=true'],
                               duration=0.2)['true_position'],
                          _run('pi', duration=0.2)['true_position'])


def test_measured_supply_pressure_has_the_transducer_noise():
    measured, parameter = _supply_measurements(['sensors.noise=true'])
    assert np.std(measured - parameter) == pytest.approx(2.0e4, rel=0.2)
    quantised, _ = _supply_measurements(['sensors.quantisation=true'])
    assert np.all(quantised != parameter)            # the 16-bit A/D's nearest level
    assert np.max(np.abs(quantised - parameter)) <= 0.5 * 3.5e7 / (2 ** 16 - 1)


def test_without_the_transducer_noise_leaves_supply_pressure_exact():
    run = _run('pi', ['sensors.noise=true'], duration=0.2)
    assert np.all(run['supply_pressure'] == 2.5e7)


LOW_SUPPLY = ('mismatch.supply_pressure_factor=0.8', 'sensors.supply_pressure_transducer=true')


def test_a_supply_pressure_apart_from_the_nominal_is_what_the_transducer_reads():
    run = _run('pi', LOW_SUPPLY, duration=0.2)
    assert np.all(run['supply_pressure'] == 0.8 * 2.5e7)
    assert run.parameters['hydraulics.supply_pressure'] == 2.5e7     # the nominal model's
    assert np.max(run['true_piston_pressure']) <= 0.8 * 2.5e7       # the true plant's Ps


@pytest.mark.parametrize('controller', ['edobnc', 'arc', 'obcc'])
def test_measured_ps_is_used_only_when_asked(controller):
    nominal = _run(controller, LOW_SUPPLY, duration=0.5)
    measured = _run(controller, LOW_SUPPLY + ('supply_pressure_measured=true',), duration=0.5)
    assert not np.array_equal(nominal['valve_command'], measured['valve_command'])
    # With the supply at its nominal value the measured Ps is the nominal one, to the bit.
    exact = ('sensors.supply_pressure_transducer=true',)
    assert np.array_equal(_run(controller, exact, duration=0.5)['valve_command'],
                          _run(controller, exact + ('supply_pressure_measured=true',),
                               duration=0.5)['valve_command'])


def test_measured_ps_keeps_edobnc_on_track_when_the_supply_is_low():
    # The nominal model's Ps 25 % above the true one overestimates the flow gain (eq. 34).
    slow = ('trajectory.kind=slow', 'load.solenoid_on=true')
    exact = _rms(_run('edobnc', slow, duration=20.0))
    nominal = _rms(_run('edobnc', slow + LOW_SUPPLY, duration=20.0))
    measured = _rms(_run('edobnc', slow + LOW_SUPPLY + ('supply_pressure_measured=true',),
                         duration=20.0))
    assert measured < nominal
    assert measured == pytest.approx(exact, rel=0.1)


def test_a_dead_ps_transducer_leaves_the_nominal_ps():
    values = config.load_parameters(None, ['supply_pressure_measured=true'])
    p = cascade.build_params(values)
    for reading in (0.0, -1.0, math.nan, math.inf, 1.0e5):   # 1e5: the tank pressure
        assert model.supply_pressure_of(np.array([0.1, 0.0, 1e6, 1e6, reading]), p) == 2.5e7
    assert model.supply_pressure_of(np.array([0.1, 0.0, 1e6, 1e6, 2.0e7]), p) == 2.0e7
    assert model.supply_pressure_of(np.array([0.1, 0.0, 1e6, 1e6]), p) == 2.5e7   # no Ps


# -- pressure clamp ---------------------------------------------------------------------------

def test_no_pressure_clamp_in_the_slow_ideal_scenario():
    summary = metrics.summary(_run('edobnc'))
    assert summary['pressure_clamp_fraction'] == 0.0


def test_the_clamp_is_counted_where_the_pressures_saturate():
    # PI drives the rod into its end stop (the reference passes the 0.7 m stroke) and a stiff
    # oil (10 x beta_e) lets RK4 step past Ps and Pt: the clamp acts, and is counted. Such a
    # reference is refused as a parameter (trajectory.stroke_margin); the plant's physics is
    # tested here, so the values are given to the core without that rule.
    values = config.load_parameters(overrides=['trajectory.offset=0.6',
                                               'mismatch.bulk_modulus_factor=10.0'])
    del values['trajectory.stroke_margin']
    run = simulation.simulate(values, 'pi', 6.0)
    summary = metrics.summary(run)
    assert summary['pressure_clamp_fraction'] > 0.01
    assert set(np.unique(run['pressure_clamp_active'])) <= {0.0, 1.0}
    assert summary['min_pressure_pa'] >= 1.0e5 and summary['max_pressure_pa'] <= 2.5e7


def test_step_returns_the_clamped_steps():
    p = plant.plant_params(config.load_parameters())
    state = plant.initial_state(p, 0.3)
    state[plant.PISTON_PRESSURE] = p.supply_pressure + 1.0e6    # beyond Ps: clamped
    assert plant.step(state, p.max_command, p) > 0
    assert state[plant.PISTON_PRESSURE] <= p.supply_pressure
    rest = plant.initial_state(p, 0.3)
    assert plant.step(rest, 0.0, p) == 0


# -- invariants -------------------------------------------------------------------------------

@pytest.mark.parametrize('profile', ['rig', 'rig_large_signal'])
@pytest.mark.parametrize('controller', CONTROLLERS)
def test_the_rig_profiles_keep_the_plant_physical(profile, controller):
    run = _run(controller, duration=2.0, profile=profile)
    for name in ('true_piston_pressure', 'true_rod_pressure'):
        assert np.all(run[name] >= 1.0e5) and np.all(run[name] <= 2.5e7), name
    for name in run.names:
        assert np.all(np.isfinite(run[name])), name
    assert np.all(np.abs(run['valve_command']) <= 10.0)
