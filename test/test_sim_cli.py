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

"""The edob-sim command line (cli/sim.py), the reproduction it runs and the run figures."""

import json
import os
import subprocess
import sys

from edob_hydraulics import plotting, preflight
from edob_hydraulics.cli import sim
from edob_hydraulics.core import config, laws, simulation
from edob_hydraulics.core.rundata import RunData, RunInfo, units_of
from edob_hydraulics.errors import UsageError
from edob_hydraulics.reproduction import (claims, matrix, robustness, sensitivity, variants,
                                          verdict)
import numpy as np
import pytest

SHORT = '2.0'   # [s] per run
RUN_KEYS = ('max_abs_error_m', 'rms_error_m', 'last_cycle_max_abs_error_m',
            'last_cycle_rms_error_m', 'valve_saturated_fraction', 'min_pressure_pa',
            'max_pressure_pa', 'final_estimates', 'scenario',
            'parameters_differing_from_defaults')
OBSERVER_FIGURES = {'tracking_error.png', 'tracking.png', 'estimates.png', 'valve_command.png',
                    'pressures.png', 'forces.png', 'load_force_velocity.png'}


def read_json(path):
    """Return the content of a JSON file."""
    with open(path, encoding='utf-8') as stream:
        return json.load(stream)


def run_cli(capsys, *argv):
    """Return ``(status, stdout, stderr)`` of ``edob-sim argv``."""
    status = sim.main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_run_writes_metrics_and_figures(tmp_path, capsys):
    out = str(tmp_path / 'run')
    status, stdout, _ = run_cli(capsys, 'run', '--controller', 'edobnc', '--trajectory', 'slow',
                                '--solenoid', 'on', '--duration', SHORT, '--out', out,
                                '--set', 'controller.c3=200.0')
    assert status == 0
    assert 'metrics.json' in stdout
    summary = read_json(os.path.join(out, 'metrics.json'))
    for key in RUN_KEYS:
        assert key in summary, key
    assert set(summary['final_estimates']) == {'b1', 'b2', 'd'}
    assert summary['scenario'] == {
        'name': 'on_slow', 'controller': 'edobnc', 'trajectory': 'slow', 'solenoid_on': True,
        'duration_s': pytest.approx(2.0), 'sample_time_s': 0.001, 'params_file': None}
    assert summary['parameters_differing_from_defaults'] == {'controller.c3': 200.0}
    assert OBSERVER_FIGURES <= set(os.listdir(out))
    assert set(summary['figures']) == OBSERVER_FIGURES
    assert summary['max_abs_error_m'] > 0.0


def test_run_pi_has_no_estimates(tmp_path, capsys):
    out = str(tmp_path / 'pi')
    status, _, _ = run_cli(capsys, 'run', '--controller', 'pi', '--scenario', 'off_fast',
                           '--duration', SHORT, '--out', out)
    assert status == 0
    summary = read_json(os.path.join(out, 'metrics.json'))
    assert summary['final_estimates'] is None
    assert summary['scenario']['name'] == 'off_fast'
    assert 'estimates.png' not in os.listdir(out)
    assert 'load.solenoid_on' in summary['parameters_differing_from_defaults']


def test_run_from_params_file_and_csv(tmp_path, capsys):
    table = tmp_path / 'reference.csv'
    table.write_text('time,position\n0,0.05\n1,0.06\n3,0.06\n', encoding='utf-8')
    params = tmp_path / 'params.yaml'
    params.write_text('/**:\n  ros__parameters:\n    trajectory:\n      kind: csv\n'
                      f'      csv_file: {table}\n', encoding='utf-8')
    out = str(tmp_path / 'csv')
    status, _, _ = run_cli(capsys, 'run', '--params', str(params), '--duration', SHORT,
                           '--out', out)
    assert status == 0
    summary = read_json(os.path.join(out, 'metrics.json'))
    assert summary['scenario']['trajectory'] == 'csv'
    assert summary['scenario']['params_file'] == str(params)


# The tests of one reproduce run: on one xdist worker, so that it runs once (about a minute).
REPRODUCED = 'reproduced'


@pytest.fixture(scope='module')
def reproduced(tmp_path_factory):
    """Run ``edob-sim reproduce`` with a short duration once; return its output directory."""
    out = str(tmp_path_factory.mktemp('reproduce'))
    assert sim.main(['reproduce', '--out', out, '--duration', SHORT, '--noise-seeds', '2',
                     '--figures', 'comparison']) == 0
    return out


@pytest.mark.slow
@pytest.mark.xdist_group(REPRODUCED)
def test_reproduce_writes_summary_report_and_runs(reproduced):
    summary = read_json(os.path.join(reproduced, 'summary.json'))
    expected = {f'{case.name}_{controller}' for case in matrix.cases()
                for controller in matrix.scenario_controllers(case.name)}
    assert {'rig_on_slow_arc', 'rig_on_slow_obcc'} <= expected
    assert set(summary['runs']) == expected
    for name in expected:
        assert os.path.isfile(os.path.join(reproduced, name, 'metrics.json'))
    for name in summary['comparison_figures']:
        assert os.path.isfile(os.path.join(reproduced, name))
    assert len(summary['claims']) == len(claims.CLAIMS)
    for claim in summary['claims']:
        assert claim['held'] in (True, False, None)
        assert claim['text'] and claim['source']
    report = open(os.path.join(reproduced, 'REPORT.md'), encoding='utf-8').read()
    assert '| scenario | controller | max abs e [mm]' in report
    # --noise-seeds 2: the rig's runs again on seed 2; each decided claim counts its seeds
    assert summary['noise_seeds']['seeds'] == [2]
    assert os.path.isdir(os.path.join(reproduced, matrix.SEEDS_DIRECTORY, 'seed2',
                                      'rig_on_slow_edobnc'))
    decided = [claim for claim in summary['claims'] if claim['held'] is not None]
    assert all(claim['noise_seeds']['decided'] in (1, 2) for claim in decided)
    assert 'of 2 noise seeds' in report and 'no sensor noise' in report
    # every claim that does not hold has its cause, measured, or says it has none
    for index, claim in enumerate(summary['claims'], start=1):
        if claim['held'] is False:
            assert ('cause' in claim) == any(cause.claim == index for cause in claims.CAUSES)
    assert report.count('    - cause: ') == sum(claim['held'] is False
                                                for claim in summary['claims'])
    assert set(summary['margins']['runs']) == set(matrix.scenario_controllers('rig_on_slow'))
    assert '## Stability margins of the loops of rig_on_slow' in report
    tracking = report[report.index('## Tracking error'):]
    tracking = tracking[:tracking.index('\n## ', 1)]
    assert tracking.count('| on_slow |') == len(matrix.scenario_controllers('on_slow'))
    # Every claim is listed with its own verdict, and the claims section marks as many HELD
    # and NOT HELD as summary.json has ('HELD' in report would match 'NOT HELD' as well).
    claims_section = report[report.index("## The paper's claims"):]
    if '\n## ' in claims_section[1:]:
        claims_section = claims_section[:claims_section.index('\n## ', 1)]
    for index, claim in enumerate(summary['claims'], start=1):
        assert f'{index}. **{verdict.verdict(claim["held"])}**: {claim["text"]}' in claims_section
    for held, word in ((True, '**HELD**'), (False, '**NOT HELD**'), (None, '**NOT EVALUATED**')):
        assert claims_section.count(word) == sum(claim['held'] is held
                                                 for claim in summary['claims'])


@pytest.mark.slow
@pytest.mark.xdist_group(REPRODUCED)
def test_reproduce_writes_the_robustness_section(reproduced):
    summary = read_json(os.path.join(reproduced, 'summary.json'))
    robust = summary['robustness']
    assert robust['duration_s'] == matrix.LIMIT_CYCLE_DURATION   # as long as a slow case
    assert len(robust['cells']) == len(robustness.PROFILES) * 3 * 2 ** 3
    assert {cell['profile'] for cell in robust['cells']} == set(robustness.PROFILES)
    with open(os.path.join(reproduced, robust['figure']), 'rb') as stream:
        assert stream.read(8) == b'\x89PNG\r\n\x1a\n'
    report = open(os.path.join(reproduced, 'REPORT.md'), encoding='utf-8').read()
    section = report[report.index('## Robustness'):]
    section = section[:section.index('## Physical capacity')]
    assert section.count('\n| rig |') == 8 and section.count('\n| ideal |') == 8
    for profile in robustness.PROFILES:
        assert os.path.isfile(os.path.join(reproduced, 'robustness', profile, 'REPORT.md'))


@pytest.mark.slow
@pytest.mark.xdist_group(REPRODUCED)
def test_reproduce_writes_the_disturbance_bounds_section(reproduced):
    """Assumption 2 per configuration and the bounds' sensitivity, in REPORT.md (issue 13)."""
    bounds = read_json(os.path.join(reproduced, 'summary.json'))['disturbance_bounds']
    assert len(bounds['demand']) == 3 * 4          # EDOBNC, DOBNC, NC x the four scenarios
    demand = {(row['controller'], row['trajectory'], row['solenoid_on']): row
              for row in bounds['demand']}
    # EDOBNC's b^ takes the damping: it leaves d far less to absorb than DOBNC's fixed b.
    assert (demand[('edobnc', 'slow', True)]['proposed_bound_n']
            < demand[('dobnc', 'slow', True)]['proposed_bound_n'])
    assert {row['bound_n'] for row in bounds['sensitivity']} == set(
        sensitivity.SENSITIVITY_BOUNDS)
    report = open(os.path.join(reproduced, 'REPORT.md'), encoding='utf-8').read()
    section = report[report.index('## Disturbance bounds'):]
    section = section[:section.index('## Physical capacity')]
    assert section.count('\n| on_slow | ') == 3
    assert section.count('\n| 35.0 | ') == 1


@pytest.mark.slow
@pytest.mark.xdist_group(REPRODUCED)
def test_reproduce_evaluates_the_fig22_claims(reproduced):
    """ARC and OBCC run in on_slow, so the Fig. 22 claims are decided (whichever way)."""
    summary = read_json(os.path.join(reproduced, 'summary.json'))
    fig22 = [claim for claim in summary['claims'] if 'Fig. 22' in claim['source']]
    assert len(fig22) == 2
    for claim in fig22:
        assert claim['held'] in (True, False), claim
        assert not claim['missing']
        assert 'rig_on_slow ARC rms_error_m' in claim['numbers']
        assert 'rig_on_slow EDOBNC rms_error_m' in claim['numbers']
    assert 'rig_on_slow OBCC rms_error_m' in fig22[1]['numbers']
    assert summary['extra_controllers'] == {'rig_on_slow': ['arc', 'obcc', 'edobnc_tuned']}
    # ARC and OBCC with the gains tuned on the rig; EDOBNC with the paper's, and tuned beside.
    for name, tuned in (('arc', 'rig'), ('obcc', 'rig'), ('edobnc', None),
                        ('edobnc_tuned', 'rig_edobnc')):
        run = summary['runs'][f'rig_on_slow_{name}']['scenario']
        assert (run['run'], run['tuned_gains']) == (name, tuned)
    assert summary['runs']['on_slow_edobnc']['scenario']['tuned_gains'] is None
    assert 'compare_rig_on_slow_fig22.png' in summary['comparison_figures']
    with open(os.path.join(reproduced, 'compare_rig_on_slow_fig22.png'), 'rb') as stream:
        assert stream.read(8) == b'\x89PNG\r\n\x1a\n'
    report = open(os.path.join(reproduced, 'REPORT.md'), encoding='utf-8').read()
    section = report[report.index('## Fig. 22: EDOBNC, ARC, OBCC, EDOBNC tuned, rig_on_slow'):]
    section = section[:section.index('## Physical capacity')]
    for label in ('EDOBNC', 'ARC', 'OBCC', 'EDOBNC tuned'):
        assert f'| {label} |' in section
    for claim in fig22:
        assert claim['text'] in section


def test_extra_comparisons_only_name_runs_that_exist():
    for extra in matrix.EXTRA_COMPARISONS:
        assert set(extra.controllers) <= set(matrix.scenario_controllers(extra.scenario))
        assert any(extra.source in claim.source for claim in claims.CLAIMS)
    for controllers in matrix.EXTRA_CONTROLLERS.values():
        assert {variants.controller_of(name) for name in controllers} <= set(laws.CONTROLLERS)


@pytest.mark.slow
@pytest.mark.xdist_group(REPRODUCED)
def test_reproduce_reports_the_saturated_scenario(reproduced):
    summary = read_json(os.path.join(reproduced, 'summary.json'))
    retract = summary['capacity']['on_fast']['retract']
    assert retract['load_force_n'] > retract['available_force_n']
    assert not retract['feasible']
    report = open(os.path.join(reproduced, 'REPORT.md'), encoding='utf-8').read()
    assert 'NOT FEASIBLE' in report


@pytest.mark.slow
def test_reproduce_subset_of_scenarios(tmp_path, capsys):
    out = str(tmp_path / 'subset')
    status, _, _ = run_cli(capsys, 'reproduce', '--scenario', 'on_slow', '--duration', '1.0',
                           '--noise-seeds', '1', '--no-robustness', '--out', out)
    assert status == 0
    for controller in matrix.scenario_controllers('on_slow'):  # every run's figures
        assert 'tracking_error.png' in os.listdir(os.path.join(out, f'on_slow_{controller}'))
    summary = read_json(os.path.join(out, 'summary.json'))
    assert summary['scenarios'] == ['on_slow']
    # --no-robustness, --noise-seeds 1: neither study, no seed counted
    assert summary['robustness'] is None and summary['disturbance_bounds'] is None
    assert summary['noise_seeds'] is None
    assert not os.path.exists(os.path.join(out, matrix.SEEDS_DIRECTORY))
    held = {claim['text']: claim['held'] for claim in summary['claims']}
    assert held[claims.CLAIMS[0].text] is None  # needs off_slow: not evaluated


@pytest.mark.parametrize('seeds', ['0', '101', 'two'])
def test_reproduce_refuses_a_bad_count_of_noise_seeds(tmp_path, capsys, seeds):
    status, _, stderr = run_cli(capsys, 'reproduce', '--noise-seeds', seeds, '--out',
                                str(tmp_path / 'out'))
    assert status == 2 and stderr.count('\n') == 1 and '--noise-seeds' in stderr


@pytest.mark.slow
def test_reproduce_without_on_slow_leaves_fig22_unevaluated(tmp_path, capsys):
    out = str(tmp_path / 'off')
    status, _, _ = run_cli(capsys, 'reproduce', '--scenario', 'off_slow', '--duration', '1.0',
                           '--figures', 'comparison', '--noise-seeds', '1', '--no-robustness',
                           '--out', out)
    assert status == 0
    summary = read_json(os.path.join(out, 'summary.json'))
    assert not any(name.endswith(('_arc', '_obcc')) for name in summary['runs'])
    assert summary['extra_controllers'] == {} and summary['extra_comparisons'] == []
    fig22 = [claim for claim in summary['claims'] if 'Fig. 22' in claim['source']]
    assert fig22 and all(claim['held'] is None and claim['missing'] for claim in fig22)
    report = open(os.path.join(out, 'REPORT.md'), encoding='utf-8').read()
    assert '## Fig. 22' not in report


def fake_runs(edobnc, dobnc):
    """Return claim-evaluation input with the given RMS errors [m]."""
    return {('on_slow', 'edobnc'): {'rms_error_m': edobnc, 'per_cycle': [{'x': 1.0}]},
            ('on_slow', 'dobnc'): {'rms_error_m': dobnc, 'per_cycle': []}}


@pytest.mark.parametrize('edobnc, dobnc, held', [(1e-4, 2e-4, True), (3e-4, 2e-4, False)])
def test_claims_are_data(edobnc, dobnc, held):
    claim = claims.Claim('EDOBNC beats DOBNC', 'test', (claims.Condition(
        claims.Quantity('on_slow', 'edobnc', 'rms_error_m'), '<',
        claims.Quantity('on_slow', 'dobnc', 'rms_error_m')),))
    result = verdict.evaluate_claim(claim, fake_runs(edobnc, dobnc))
    assert result['held'] is held
    assert result['numbers'] == {'on_slow EDOBNC rms_error_m': edobnc,
                                 'on_slow DOBNC rms_error_m': dobnc}


def test_claim_on_a_missing_run_is_not_evaluated():
    claim = claims.Claim('ARC close', 'test', (claims.Condition(
        claims.Quantity('on_slow', 'arc', 'rms_error_m'), '<=', 1.0),))
    result = verdict.evaluate_claim(claim, fake_runs(1e-4, 2e-4))
    assert result['held'] is None and result['missing']


@pytest.mark.parametrize('path, expected', [
    ('per_cycle.0.x', 1.0), ('per_cycle.-1.x', 1.0), ('per_cycle.3.x', None),
    ('rms_error_m', 1e-4), ('nothing.here', None)])
def test_metric_paths(path, expected):
    assert verdict.metric_value(fake_runs(1e-4, 2e-4)[('on_slow', 'edobnc')], path) == expected


def params_file(tmp_path, body):
    """Write a params file with ``body`` under /** ros__parameters; return its path."""
    path = tmp_path / 'bad.yaml'
    path.write_text('/**:\n  ros__parameters:\n' + body, encoding='utf-8')
    return str(path)


BAD_INPUTS = {
    'unknown_key': (lambda tmp: ['--params', params_file(tmp, '    cylinder:\n      mas: 1.0\n')],
                    'cylinder.mas'),
    'wrong_type': (lambda tmp: ['--params', params_file(tmp, '    cylinder:\n      mass: big\n')],
                   'cylinder.mass'),
    'out_of_range': (lambda tmp: ['--params', params_file(tmp, '    sample_time: 1.0\n')],
                     'sample_time'),
    'missing_params': (lambda tmp: ['--params', str(tmp / 'absent.yaml')], 'absent.yaml'),
    'bad_set': (lambda tmp: ['--set', 'controller.c9=1.0'], 'controller.c9'),
    'unknown_scenario': (lambda tmp: ['--scenario', 'sideways_slow'], 'sideways_slow'),
    'contradiction': (lambda tmp: ['--scenario', 'on_slow', '--solenoid', 'off'], '--solenoid'),
    'missing_csv': (lambda tmp: ['--trajectory', 'csv', '--set',
                                 f'trajectory.csv_file={tmp / "none.csv"}'], 'none.csv'),
    'bad_csv': (lambda tmp: ['--trajectory', 'csv', '--set',
                             f'trajectory.csv_file={bad_csv(tmp)}'], 'not a number'),
    'csv_not_given': (lambda tmp: ['--trajectory', 'csv'], 'trajectory.csv_file'),
    'too_short': (lambda tmp: ['--duration', '1e-5'], '--duration'),
    # Far beyond memory: refused before anything is allocated, naming the bound.
    'huge_duration': (lambda tmp: ['--duration', '1e12'], 'bound of 2 GiB'),
    'infinite_duration': (lambda tmp: ['--duration', 'inf'], '--duration'),
    'nan_duration': (lambda tmp: ['--duration', 'nan'], '--duration'),
    'negative_duration': (lambda tmp: ['--duration', '-1'], '--duration'),
    'out_dev_null': (lambda tmp: ['--out', os.devnull], os.devnull),
    'out_file': (lambda tmp: ['--out', regular_file(tmp)], 'not a directory'),
    'out_under_a_file': (lambda tmp: ['--out', os.path.join(regular_file(tmp), 'sub')],
                         'cannot create'),
    'out_unwritable': (lambda tmp: ['--out', unwritable_directory(tmp)], '--out'),
}


def regular_file(tmp_path):
    """Write a regular file; return its path."""
    path = tmp_path / 'a_file'
    path.write_text('keep me\n', encoding='utf-8')
    return str(path)


def unwritable_directory(tmp_path):
    """Return a directory nobody can write into (this user, root too, where there is one)."""
    path = tmp_path / 'read_only'
    path.mkdir(exist_ok=True)
    path.chmod(0o500)
    if os.access(str(path), os.W_OK):   # root: /proc refuses a new file to anyone
        path.chmod(0o700)
        return '/proc'
    return str(path)


def bad_csv(tmp_path):
    """Write a CSV with a non-number; return its path."""
    path = tmp_path / 'bad.csv'
    path.write_text('time,position\n0,zero\n1,0.1\n', encoding='utf-8')
    return str(path)


@pytest.mark.parametrize('case', sorted(BAD_INPUTS))
def test_bad_input_gives_one_line_and_status_2(tmp_path, capsys, case):
    arguments, culprit = BAD_INPUTS[case]
    status, stdout, stderr = run_cli(capsys, 'run', '--out', str(tmp_path / 'out'),
                                     '--duration', '0.1', *arguments(tmp_path))
    assert status == 2
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith('edob-sim: error: ')
    assert culprit in lines[0]
    assert 'Traceback' not in stderr + stdout


@pytest.mark.parametrize('arguments', [
    ['run', '--controller', 'lqr', '--out', 'x'], ['run'],
    ['run', '--out', 'x', '--duration', '-1'],
    ['reproduce', '--out', 'x', '--duration', 'long'], ['fly']])
def test_argparse_errors_exit_2(capsys, arguments):
    status, _, stderr = run_cli(capsys, *arguments)
    assert status == 2
    assert 'edob-sim' in stderr and 'error:' in stderr and 'Traceback' not in stderr
    assert len(stderr.strip().splitlines()) == 1, stderr


@pytest.mark.parametrize('out', [os.devnull, 'file', 'under_file'])
def test_a_bad_out_is_refused_before_anything_is_simulated(tmp_path, capsys, monkeypatch, out):
    """``--out /dev/null`` used to simulate the whole run (40 s by default) first."""
    def simulate(*_):
        raise AssertionError('simulated although --out cannot be written')

    monkeypatch.setattr(simulation, 'simulate', simulate)
    path = {'file': lambda: regular_file(tmp_path),
            'under_file': lambda: os.path.join(regular_file(tmp_path), 'sub')}.get(
                out, lambda: out)()
    status, _, stderr = run_cli(capsys, 'run', '--out', path)
    assert status == 2 and len(stderr.splitlines()) == 1 and path in stderr, stderr


def test_a_refused_out_is_left_as_it_was(tmp_path, capsys):
    path = regular_file(tmp_path)
    status, _, stderr = run_cli(capsys, 'run', '--out', path, '--duration', '0.1')
    assert status == 2 and path in stderr
    assert open(path, encoding='utf-8').read() == 'keep me\n'


@pytest.mark.parametrize('arguments, culprit', [
    (['--out', os.devnull], os.devnull),
    (['--duration', '1e12'], '--duration 1e+12 s'),
    (['--duration', 'inf'], '--duration'),
])
def test_reproduce_refuses_what_run_refuses(tmp_path, capsys, arguments, culprit):
    status, stdout, stderr = run_cli(capsys, 'reproduce', '--out', str(tmp_path / 'out'),
                                     '--duration', '0.1', '--scenario', 'on_slow', *arguments)
    assert status == 2
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith('edob-sim'), stderr
    assert culprit in lines[0] and 'Traceback' not in stderr + stdout
    assert not os.path.exists(str(tmp_path / 'out' / 'summary.json'))


def test_the_duration_bound_is_the_memory_of_the_results(capsys, tmp_path):
    values = config.load_parameters()
    bound = preflight.MAX_RESULT_BYTES
    per_second = preflight.result_bytes(round(1.0 / values['sample_time']), 'edobnc')
    longest = bound / per_second
    preflight.check_duration(0.9 * longest, values, ['edobnc'])
    with pytest.raises(UsageError, match='--duration'):
        preflight.check_duration(1.1 * longest, values, ['edobnc'])
    # The matrix holds a scenario's runs at once: the bound is shared by them.
    with pytest.raises(UsageError):
        preflight.check_duration(0.9 * longest, values, ['edobnc', 'pi'])


def nan_simulation(monkeypatch):
    """Make every simulation's tracking error NaN from its tenth sample on."""
    real = simulation.simulate

    def simulate(values, controller, duration):
        run = real(values, controller, duration)
        run.signals['tracking_error'][10:] = np.nan
        return run

    monkeypatch.setattr(simulation, 'simulate', simulate)


def test_run_with_metrics_that_are_not_finite_exits_1_and_writes_nothing(
        tmp_path, capsys, monkeypatch):
    nan_simulation(monkeypatch)
    out = tmp_path / 'nan'
    status, stdout, stderr = run_cli(capsys, 'run', '--duration', '0.2', '--out', str(out))
    assert status == 1
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith('edob-sim: error: ')
    assert 'max_abs_error_m is not finite' in lines[0]
    assert 'Traceback' not in stderr + stdout
    assert not out.exists()   # created for the run, removed again: nothing was written


def test_run_into_an_existing_directory_with_nan_keeps_it(tmp_path, capsys, monkeypatch):
    nan_simulation(monkeypatch)
    status, _, _ = run_cli(capsys, 'run', '--duration', '0.2', '--out', str(tmp_path))
    assert status == 1
    assert tmp_path.is_dir() and not (tmp_path / 'metrics.json').exists()


@pytest.mark.slow
def test_reproduce_with_metrics_that_are_not_finite_exits_1(tmp_path, capsys, monkeypatch):
    nan_simulation(monkeypatch)
    out = tmp_path / 'nan'
    # --workers 0: in this process, where the monkeypatched simulation is (a pool's workers
    # import their own).
    status, stdout, stderr = run_cli(capsys, 'reproduce', '--duration', '0.2', '--scenario',
                                     'on_slow', '--figures', 'comparison', '--workers', '0',
                                     '--noise-seeds', '1', '--no-robustness', '--out', str(out))
    assert status == 1
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith('edob-sim: error: run on_slow_'), stderr
    assert 'is not finite' in lines[0] and 'Traceback' not in stderr + stdout


@pytest.mark.parametrize('arguments, culprit', [
    (['--out', os.devnull], os.devnull),
    (['--duration', 'inf'], '--duration'),
    (['--duration', '1e12'], 'bound of 2 GiB'),
])
def test_edob_run_refuses_a_bad_out_or_duration_before_starting(capsys, arguments, culprit):
    from edob_hydraulics.cli import run
    status = run.main(['--no-evaluate', *arguments])
    stderr = capsys.readouterr().err
    assert status == 2
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith('edob-run: error: '), stderr
    assert culprit in lines[0]


def test_reproduce_bad_scenario(tmp_path, capsys):
    status, _, stderr = run_cli(capsys, 'reproduce', '--scenario', 'on_slowly', '--out',
                                str(tmp_path))
    assert status == 2 and stderr.splitlines() == [
        line for line in stderr.splitlines() if line.startswith('edob-sim: error: ')]
    assert 'on_slowly' in stderr


def test_console_process_exit_status(tmp_path):
    """The real process: status 2, one line, no traceback."""
    bad = params_file(tmp_path, '    cylinder:\n      mass: 1\n')
    process = subprocess.run(
        [sys.executable, '-m', 'edob_hydraulics.cli.sim', 'run', '--params', bad, '--out',
         str(tmp_path / 'out')], capture_output=True, text=True, check=False)
    assert process.returncode == 2
    assert process.stderr.strip().splitlines() == [process.stderr.strip()]
    assert 'cylinder.mass' in process.stderr and 'Traceback' not in process.stderr


def synthetic_run(samples=50):
    """Return a RunData with every signal the figures draw, and the observer's estimates."""
    time = np.linspace(0.0, 1.0, samples)
    signal = np.sin(time)
    names = ('tracking_error', 'rod_position', 'reference_position', 'rod_velocity',
             'damping_extend_estimate', 'damping_retract_estimate', 'disturbance_estimate',
             'valve_command', 'piston_pressure', 'rod_pressure', 'driving_force',
             'true_load_force', 'load_force_estimate')
    info = RunInfo(controller='edobnc', label='EDOBNC', trajectory='slow', solenoid_on=True,
                   sample_time=0.02, max_command=10.0, period=None, pressure_limits=(0.0, 1.0),
                   estimates=(('b1', 'damping_extend_estimate', None),
                              ('b2', 'damping_retract_estimate', None),
                              ('d', 'disturbance_estimate', (-1.0, 1.0))))
    return RunData(time=time, signals={name: signal for name in names}, info=info,
                   units=units_of(names))


def test_figures_write_pngs(tmp_path):
    run = synthetic_run()
    # Only the driving force: the load-force panel stays empty.
    driving_only = RunData(
        time=run.time, signals={name: values for name, values in run.signals.items()
                                if name not in ('load_force_estimate', 'true_load_force')},
        info=run.info, units=run.units)
    paths = [
        plotting.tracking_error(run, str(tmp_path / 'a.png'), 'title'),
        plotting.tracking(run, str(tmp_path / 'b.png')),
        plotting.estimates(run, str(tmp_path / 'c.png')),
        plotting.valve_command(run, str(tmp_path / 'd.png')),
        plotting.pressures(run, str(tmp_path / 'e.png')),
        plotting.forces(run, str(tmp_path / 'f.png')),
        plotting.forces(driving_only, str(tmp_path / 'g.png')),
        plotting.compare_errors({'A': run, 'B': driving_only}, str(tmp_path / 'h.png')),
        plotting.load_force_velocity(run, str(tmp_path / 'i.png')),
    ]
    for path in paths:
        with open(path, 'rb') as stream:
            assert stream.read(8) == b'\x89PNG\r\n\x1a\n'
