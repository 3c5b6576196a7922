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

"""A study's seeded search (study/search.py): spec, determinism, resume, constraints, report."""

import json
import math
import os
import shutil
import sys

from edob_hydraulics import study
from edob_hydraulics.cli import sim
from edob_hydraulics.study import execute, search, tuning
import pytest

optuna = pytest.importorskip('optuna')

SEARCH = """
name: searched
base: {duration: 0.05}
controllers: [arc, obcc]
metrics: [rms_error_m, valve_command_hf_rms_v]
search:
  seed: 5
  trials: 16
  generation: 4
  objective: rms_error_m
  constraints: {valve_command_hf_rms_v: {max: 0.5}}
  parameters:
    arc:
      arc.k1: {low: 50.0, high: 800.0, log: true}
      arc.k3: {low: 50.0, high: 800.0}
    obcc:
      obcc.kf: {low: 100.0, high: 2000.0}
      obcc.kp: {low: 1000, high: 100000, int: true}
"""
TOTAL = 2 * 16
HIGH = {'arc.k1': 800.0, 'obcc.kf': 2000.0}   # the first parameter of each, at its top
INTERRUPT = {'at': None}   # the index at which interrupting() stops the study


def write(tmp_path, text, name='study.yaml'):
    """Write a study file; return its path."""
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


def fake_row(run):
    """
    Return the row of ``run`` from its parameters, without simulating.

    The error is least near 300; the chatter grows with the first parameter (infeasible
    above a third of its top); above 0.6 of its top the run fails.
    """
    parameters = dict(run.parameters)
    first, top = next((name, HIGH[name]) for name in parameters if name in HIGH)
    if parameters[first] > 0.6 * top:
        return execute.result_row(run, 'failed', reason='RuntimeError: unstable')
    error = 1e-4 + sum(math.log(value / 300.0) ** 2 for value in parameters.values())
    return execute.result_row(run, 'ok', {'rms_error_m': 1e-3 * error,
                                          'valve_command_hf_rms_v': 1.5 * parameters[first] / top})


def interrupting(run):
    """As fake_row, but a Ctrl-C at the run INTERRUPT['at'] (inline: this process)."""
    if run.index == INTERRUPT['at']:
        raise KeyboardInterrupt
    return fake_row(run)


def asked(rows):
    """Return ``[(controller, trial, generation, parameters)]`` of rows, in the plan's order."""
    return [(row['controller'], row['trial'], row['generation'], row['parameters'])
            for row in sorted(rows, key=lambda row: row['index'])]


# --- spec: a bad search section names its key ------------------------------------------------

BAD_SEARCHES = [
    (('seed: 5', 'seed: -1'), 'search.seed: -1 is below 0'),
    (('  seed: 5\n', ''), 'search.seed: missing'),
    (('trials: 16', 'trials: 10'), 'search.trials: 10 is not a multiple of generation (4)'),
    (('generation: 4', 'generation: 0'), 'search.generation: 0 is below 1'),
    (('objective: rms_error_m', 'objective: max_abs_error_m'),
     "search.objective: not among the study's metrics"),
    (('objective: rms_error_m', 'objective: rms_eror_m'), 'search.objective: unknown metric'),
    (('{valve_command_hf_rms_v: {max: 0.5}}', '{valve_command_hf_rms_v: {min: 0.5}}'),
     'search.constraints.valve_command_hf_rms_v.min: unknown key'),
    (('arc.k1: {low: 50.0, high: 800.0, log: true}', 'arc.k1: {low: 50.0, high: 40.0}'),
     'search.parameters.arc.arc.k1.high: 40 must be above low (50)'),
    (('arc.k1: {low: 50.0, high: 800.0, log: true}', 'arc.k1: {low: 0.0, high: 40.0, log: true}'),
     'search.parameters.arc.arc.k1.low: 0 must be above 0 for log: true'),
    (('arc.k1: {low: 50.0, high: 800.0, log: true}', 'arc.k1: {low: -5.0, high: 40.0}'),
     'search.parameters.arc.arc.k1.low: -5.0 is outside'),
    (('arc.k1: {low: 50.0, high: 800.0, log: true}', 'arc.k1: {low: 50.0, hi: 800.0}'),
     'search.parameters.arc.arc.k1.hi: unknown key'),
    (('arc.k1:', 'arc.kk1:'), 'search.parameters.arc.arc.kk1: unknown parameter'),
    (('arc.k1:', 'obcc.kd:'), 'search.parameters.arc.obcc.kd: has no effect on controller arc'),
    (('kp: {low: 1000, high: 100000, int: true}', 'kp: {low: 1000.5, high: 100000, int: true}'),
     'search.parameters.obcc.obcc.kp.low: expected an integer'),
    (('    obcc:\n', '    pi:\n'), 'search.parameters.pi: not a controller of the study'),
    (('base: {duration: 0.05}', 'base: {duration: 0.05, set: {arc.k1: 100.0}}'),
     'search.parameters.arc.arc.k1: also in base.set'),
    (('controllers: [arc, obcc]', 'controllers: [arc, obcc, pi]'),
     'search.parameters.pi: missing: every controller of the study is searched'),
    (('seed: 5', 'seed: 5\n  sampler: random'), 'search.sampler: unknown sampler'),
    (('seed: 5', 'seed: 5\n  sampler: cmaes\n  colour: red'), 'search.colour: unknown key'),
    (('metrics:', 'best: {minimise: rms_error_m}\nmetrics:'), 'best: not with search'),
    (('metrics:', 'vary: {grid: {hydraulics.tank_pressure: [1.0e5]}}\nmetrics:'),
     'vary: not with search'),
]


@pytest.mark.parametrize(('change', 'expected'), BAD_SEARCHES)
def test_bad_search_names_the_key(tmp_path, change, expected):
    old, new = change
    assert old in SEARCH
    path = write(tmp_path, SEARCH.replace(old, new, 1))
    with pytest.raises(study.StudyError) as raised:
        study.load_study(path)
    message = str(raised.value)
    assert message.startswith(f'{path}: ')
    assert expected in message
    assert '\n' not in message


def test_cmaes_needs_two_parameters(tmp_path):
    text = SEARCH.replace('seed: 5', 'seed: 5\n  sampler: cmaes').replace(
        '      arc.k3: {low: 50.0, high: 800.0}\n', '')
    with pytest.raises(study.StudyError, match='search.parameters.arc: cmaes needs at least'):
        study.load_study(write(tmp_path, text))


def test_good_search_reads_and_sets_the_best_criterion(tmp_path):
    loaded = study.load_study(write(tmp_path, SEARCH))
    assert loaded.search.sampler == 'tpe'           # the default
    assert loaded.search.constraints == (('valve_command_hf_rms_v', 0.5),)
    assert [name for name, _ in loaded.search.of('obcc')] == ['obcc.kf', 'obcc.kp']
    assert loaded.search.of('obcc')[1][1].integer
    assert loaded.varied('arc') == ['arc.k1', 'arc.k3']
    assert loaded.best.describe() == 'lowest rms_error_m with valve_command_hf_rms_v <= 0.5'
    assert loaded.to_json()['search']['trials'] == 16
    grid = study.load_study(write(tmp_path, 'controllers: [arc]\n', 'grid.yaml'))
    assert 'search' not in grid.to_json()            # a grid study's content hash is kept


def test_example_study_reads():
    path = os.path.join(os.path.dirname(__file__), '..', 'params', 'studies', 'fair_fig22.yaml')
    loaded = study.load_study(path)
    assert [entry.name for entry in loaded.controllers] == ['edobnc', 'obcc']
    assert 'observer.w1' in dict(loaded.search.of('edobnc'))
    assert 'obcc.filter_bandwidth' in dict(loaded.search.of('obcc'))


# --- determinism: the same trials on any scheduler and after a resume ------------------------

def test_same_seed_same_trials_inline_and_on_a_pool(tmp_path):
    loaded = study.load_study(write(tmp_path, SEARCH))
    inline, trials, rows = study.run_study(loaded, str(tmp_path / 'inline'), workers=0,
                                           runner=fake_row, progress=False)
    pooled, _, pooled_rows = study.run_study(loaded, str(tmp_path / 'pool'), workers=2,
                                             runner=fake_row, progress=False)
    assert inline.computed == pooled.computed == TOTAL
    assert asked(rows.values()) == asked(pooled_rows.values())
    assert sorted(rows) == sorted(pooled_rows)       # the same run ids
    # Past TPE's random start: what was told steered what was asked.
    told = trials.studies['arc'].trials
    assert [trial.params for trial in told] == [
        row[3] for row in asked(rows.values()) if row[0] == 'arc']
    assert [row[2] for row in asked(rows.values())][:8] == [0] * 4 + [1] * 4
    assert all(row['index'] == (0 if row['controller'] == 'arc' else 16) + row['trial']
               for row in rows.values())
    other = study.load_study(write(tmp_path, SEARCH.replace('seed: 5', 'seed: 6'), 'b.yaml'))
    _, _, other_rows = study.run_study(other, str(tmp_path / 'other'), workers=0,
                                       runner=fake_row, progress=False)
    assert asked(other_rows.values()) != asked(rows.values())


def test_resume_after_an_interruption_asks_the_same_trials(tmp_path):
    loaded = study.load_study(write(tmp_path, SEARCH))
    _, _, whole = study.run_study(loaded, str(tmp_path / 'whole'), workers=0, runner=fake_row,
                                  progress=False)
    out = str(tmp_path / 'stopped')
    INTERRUPT['at'] = 22      # obcc's trial 6, in the middle of generation 1
    try:
        with pytest.raises(KeyboardInterrupt):
            study.run_study(loaded, out, workers=0, runner=interrupting, progress=False)
    finally:
        INTERRUPT['at'] = None
    recorded = study.count_rows(os.path.join(out, study.RESULTS_FILE))
    assert 0 < recorded < TOTAL
    outcome, _, resumed = study.run_study(loaded, out, workers=0, runner=fake_row,
                                          progress=False)
    assert outcome.done_before == recorded
    assert outcome.computed == TOTAL - recorded
    assert asked(resumed.values()) == asked(whole.values())
    assert study.count_rows(os.path.join(out, study.RESULTS_FILE)) == TOTAL   # none twice


def test_a_partial_log_resumes_on_a_pool(tmp_path):
    loaded = study.load_study(write(tmp_path, SEARCH))
    whole_out = str(tmp_path / 'whole')
    _, _, whole = study.run_study(loaded, whole_out, workers=0, runner=fake_row,
                                  progress=False)
    out = str(tmp_path / 'partial')
    shutil.copytree(whole_out, out)
    path = os.path.join(out, study.RESULTS_FILE)
    with open(path, encoding='utf-8') as stream:
        lines = stream.readlines()
    with open(path, 'w', encoding='utf-8') as stream:
        stream.writelines(lines[:11])
        stream.write(lines[11][:20])   # a torn last line
    outcome, _, resumed = study.run_study(loaded, out, workers=2, runner=fake_row,
                                          progress=False)
    assert outcome.done_before == 11
    assert asked(resumed.values()) == asked(whole.values())


def test_a_log_of_other_trials_is_refused(tmp_path):
    loaded = study.load_study(write(tmp_path, SEARCH))
    out = str(tmp_path / 'out')
    study.run_study(loaded, out, workers=0, runner=fake_row, progress=False)
    path = os.path.join(out, study.RESULTS_FILE)
    with open(path, encoding='utf-8') as stream:
        first = json.loads(stream.readline())
    first['run_id'] = 'f' * len(first['run_id'])   # trial 0, as another search asked it
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(json.dumps(first) + '\n')
    with pytest.raises(study.DirectoryError, match='trial 0 of arc was recorded with other'):
        study.run_study(loaded, out, workers=0, runner=fake_row, progress=False)


# --- constraints, failures, the report --------------------------------------------------------

def test_constraints_mark_infeasible_trials_and_the_report_names_the_best(tmp_path):
    loaded = study.load_study(write(tmp_path, SEARCH))
    out = str(tmp_path / 'out')
    outcome, trials, rows = study.run_study(loaded, out, workers=0, runner=fake_row,
                                            progress=False)
    by_trial = {(row['controller'], row['trial']): row for row in rows.values()}
    infeasible = failed = 0
    for controller, optuna_study in trials.studies.items():
        for trial in optuna_study.trials:
            row = by_trial[(controller, trial.number)]
            assert trial.user_attrs['run_id'] == row['run_id']
            violated = any(value > 0.0 for value in trial.constraints.values())
            assert violated == (row['status'] != 'ok' or not loaded.search.feasible(
                row['metrics']))
            infeasible += violated
            if row['status'] != 'ok':
                failed += 1
                assert trial.value == search.FAILED_VALUE   # a penalty, not optuna's FAIL
                assert trial.constraints[search.FAILED_CONSTRAINT] > 0.0
        best = optuna_study.best_trial                     # optuna skips the infeasible
        assert all(value <= 0.0 for value in best.constraints.values())
    assert infeasible and failed and outcome.failed == failed
    report = study.write_report(loaded, trials, rows, out)
    with open(report, encoding='utf-8') as stream:
        text = stream.read()
    assert '## Best feasible trial: lowest rms_error_m with valve_command_hf_rms_v <= 0.5' in text
    for controller, optuna_study in trials.studies.items():
        best = optuna_study.best_trial
        assert f'trial {best.number} (generation {best.number // 4}) ' \
               f'`{best.user_attrs["run_id"]}`' in text
    gains = tuning.tuned_gains(loaded, rows.values())
    assert [entry.gains for entry in gains] == [
        trials.studies[name].best_trial.params for name in ('arc', 'obcc')]
    assert ('arc.k1 in [50, 800], arc.k3 in [50, 800] (16 trials of tpe, seed 5)'
            in tuning.overlay_text(loaded, gains, 'test'))


def test_runs_parquet_has_the_trial_and_generation(tmp_path):
    pyarrow_parquet = pytest.importorskip('pyarrow.parquet')
    loaded = study.load_study(write(tmp_path, SEARCH))
    outcome, _, rows = study.run_study(loaded, str(tmp_path / 'out'), workers=0,
                                       runner=fake_row, progress=False)
    table = pyarrow_parquet.read_table(outcome.parquet).to_pylist()
    assert [(row['controller'], row['trial'], row['generation']) for row in table] == [
        (row['controller'], row['trial'], row['generation'])
        for row in sorted(rows.values(), key=lambda row: row['index'])]


def test_a_real_search_runs_the_simulation(tmp_path):
    text = SEARCH.replace('trials: 16', 'trials: 2').replace('generation: 4', 'generation: 2')
    loaded = study.load_study(write(tmp_path, text))
    outcome, _, rows = study.run_study(loaded, str(tmp_path / 'out'), workers=0,
                                       progress=False)
    assert outcome.computed == 4
    assert {row['trial'] for row in rows.values()} == {0, 1}


# --- optional packages ------------------------------------------------------------------------

def test_without_optuna_the_sweep_says_how_to_get_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, 'optuna', None)   # import optuna: ImportError
    out = str(tmp_path / 'out')
    status = sim.main(['sweep', write(tmp_path, SEARCH), '--out', out, '--workers', '0',
                       '--no-progress'])
    error = capsys.readouterr().err
    assert status == 2
    assert error.count('\n') == 1
    assert error.rstrip().endswith('the search needs optuna: pip install .[tuning]')
    assert not os.path.exists(os.path.join(out, study.RESULTS_FILE))   # nothing run


def test_cmaes_without_its_package_says_so(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, 'cmaes', None)
    loaded = study.load_study(write(tmp_path, SEARCH.replace('seed: 5',
                                                             'seed: 5\n  sampler: cmaes')))
    with pytest.raises(study.StudyError, match='search.sampler: cmaes needs the cmaes'):
        study.run_study(loaded, str(tmp_path / 'out'), workers=0, runner=fake_row)
