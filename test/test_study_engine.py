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

"""The engine of studies (study/engine.py): batches, the supervised pool, rows once per run."""

import json
import os
import signal

from edob_hydraulics import study
from edob_hydraulics.cli import sim
from edob_hydraulics.study import engine, execute
import numpy as np
import pytest

MARKER = 'EDOB_TEST_DEATH_MARKER'   # a file: the worker that creates it dies
GAINS = ', '.join(f'{100.0 * k:.1f}' for k in range(1, 13))
TWELVE = ('name: twelve\nbase: {duration: 0.1}\n'
          'controllers: {arc: {grid: {arc.k1: [' + GAINS + ']}}}\n'
          'metrics: [rms_error_m]\n')


def write(tmp_path, text, name='study.yaml'):
    """Write a study file; return its path."""
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


def fake_row(run):
    """Return an ok row of ``run`` without simulating."""
    return execute.result_row(run, 'ok', {name: 0.001 * (run.index + 1) for name in run.metrics})


def dying_once(run):
    """Kill this worker process at run 5, the first time only (the marker file says)."""
    marker = os.environ[MARKER]
    if run.index == 5 and not os.path.exists(marker):
        with open(marker, 'w', encoding='utf-8'):
            pass
        os.kill(os.getpid(), signal.SIGKILL)
    return fake_row(run)


def dying_always(run):
    """Kill this worker process whenever it runs run 5."""
    if run.index == 5:
        os.kill(os.getpid(), signal.SIGKILL)
    return fake_row(run)


def raising(run):
    """Raise for run 2."""
    if run.index == 2:
        raise ValueError('run 2 is bad')
    return fake_row(run)


class Fixed(engine.Batches):
    """Batches of a fixed size, whatever the cost."""

    def __init__(self, size):
        super().__init__()
        self.fixed = size

    def size(self, left=None, workers=1):
        return self.fixed


def lines_of(out):
    """Return the rows of a results file, as written (every line)."""
    with open(os.path.join(out, execute.RESULTS_FILE), encoding='utf-8') as stream:
        return [json.loads(line) for line in stream]


# --- batch sizing ----------------------------------------------------------------------------

def test_batches_are_sized_by_the_measured_cost():
    batches = engine.Batches()
    assert batches.size() == 1                      # nothing measured: one item
    batches.measured(1, 0.002)                      # 2 ms an item
    assert batches.size() == int(engine.TASK_SECONDS / 0.002)
    assert batches.size(left=100, workers=2) == 50  # the even share of what is left
    assert batches.size(left=1, workers=2) == 1
    slow = engine.Batches()
    slow.measured(1, 3.0)                           # an item above MAX_TASK_SECONDS: alone
    assert slow.size() == 1
    # The recent batches weigh most: the cost follows a change within a few batches.
    for _ in range(8):
        batches.measured(100, 1.0)                  # now 10 ms an item
    assert abs(batches.cost - 0.01) < 0.001
    assert engine.MIN_TASK_SECONDS <= batches.size() * batches.cost <= engine.MAX_TASK_SECONDS


def test_a_raising_runner_fails_its_item_alone():
    items = [study.Run(f'r{index}', index, 'arc', (), None, 0.1, None, (), ('rms_error_m',))
             for index in range(4)]
    failed = []
    with engine.Inline(raising, lambda item, failure: failed.append(item) or failure) as run:
        results = [pair for batch in run.results(items) for pair in batch]
    assert [item.index for item, _ in results] == [0, 1, 2, 3]
    assert isinstance(results[2][1], engine.Failure)
    assert results[2][1].reason == 'ValueError: run 2 is bad'
    assert [item.index for item in failed] == [2]
    outcome, _ = engine.run_batch(raising, items)
    assert [isinstance(result, engine.Failure) for result in outcome] == [0, 0, 1, 0]


# --- rows: only the client writes them, once per run -------------------------------------------

def test_a_run_recorded_once_is_never_written_again(tmp_path):
    path = str(tmp_path / 'runs.jsonl')
    first = {'run_id': 'a', 'status': 'ok', 'metrics': {}}
    with execute.ResultsFile(path) as results:
        assert results.extend([first, {'run_id': 'b', 'status': 'failed'}]) == [
            first, {'run_id': 'b', 'status': 'failed'}]
        assert results.extend([dict(first, metrics={'x': 1.0}), {'run_id': 'c',
                                                                 'status': 'ok'}]) == [
            {'run_id': 'c', 'status': 'ok'}]
    with execute.ResultsFile(path) as results:   # and not after a resume either
        assert results.extend([first]) == []
    assert [row['run_id'] for row in lines_of(str(tmp_path))] == ['a', 'b', 'c']


def test_rows_are_read_from_the_file_not_held(tmp_path):
    loaded = study.load_study(write(tmp_path, TWELVE))
    out = str(tmp_path / 'out')
    _, runs, rows = study.run_study(loaded, out, workers=0, progress=False, runner=fake_row)
    assert isinstance(runs, study.Plan) and isinstance(rows, study.Rows)
    assert not hasattr(rows, 'rows') and not any(
        isinstance(value, dict) and 'run_id' in value for value in vars(rows).values())
    assert not any(isinstance(value, (list, tuple)) and value and isinstance(value[0], study.Run)
                   for value in vars(runs).values())   # the plan makes its runs when asked
    assert len(rows) == 12 and rows.statuses() == {'ok': 12}
    assert [row['index'] for row in rows.values()] == list(range(12))
    assert rows[runs[3].run_id]['metrics'] == {'rms_error_m': 0.004}
    table = rows.table(loaded)
    assert list(table.index) == list(range(12))
    assert list(table.parameters['arc.k1']) == [100.0 * k for k in range(1, 13)]


# --- the local pool survives a worker's death -------------------------------------------------

def test_a_dead_worker_loses_only_its_batch(tmp_path, monkeypatch):
    monkeypatch.setenv(MARKER, str(tmp_path / 'died'))
    loaded = study.load_study(write(tmp_path, TWELVE))
    out = str(tmp_path / 'out')
    outcome, runs, _ = study.run_study(loaded, out, workers=2, progress=False,
                                       runner=dying_once, batches=Fixed(3))
    assert os.path.exists(tmp_path / 'died')
    assert (outcome.ok, outcome.failed) == (12, 0)
    written = lines_of(out)
    assert sorted(row['run_id'] for row in written) == sorted(runs.ids())   # each once
    assert all(row == fake_row(runs[row['index']]) for row in written)


def test_a_run_that_kills_its_worker_twice_is_failed(tmp_path):
    loaded = study.load_study(write(tmp_path, TWELVE))
    pool = execute.backend(study.plan_runs(loaded)[:1], workers=2, runner=dying_always,
                           batches=Fixed(4), count=12)
    runs = study.Plan(loaded)
    with pool:
        rows = {run.run_id: row for batch in pool.results(iter(runs), len(runs))
                for run, row in batch}
    assert pool.deaths == engine.MAX_ATTEMPTS
    assert sorted(rows) == sorted(runs.ids())
    failed = [row for row in rows.values() if row['status'] == 'failed']
    assert [row['index'] for row in failed] == [5]
    assert failed[0]['reason'] == ('a worker process died while this run was in flight, '
                                   f'{engine.MAX_ATTEMPTS} times')
    # Its batch-mates ran again, each alone, and are ok.
    assert all(row['status'] == 'ok' for row in rows.values() if row['index'] != 5)


# --- the command line: a scheduler that goes away --------------------------------------------

def test_a_lost_scheduler_is_one_line_exit_1(tmp_path, capsys, monkeypatch):
    path = write(tmp_path, TWELVE)

    def lost(*args, **kwargs):
        raise study.SchedulerLostError('--scheduler tcp://h:1: the scheduler went away')

    monkeypatch.setattr(study, 'run_study', lost)
    status = sim.main(['sweep', path, '--out', str(tmp_path / 'out'), '--scheduler',
                       'tcp://h:1'])
    err = capsys.readouterr().err
    assert status == 1
    assert err.count('\n') == 1 and 'Traceback' not in err
    assert err.startswith('edob-sim: error: --scheduler tcp://h:1: the scheduler went away; '
                          '0 runs recorded in ')
    assert err.rstrip().endswith('the same command resumes')


def test_without_pyarrow_the_study_says_so_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(study.table, 'have_pyarrow', lambda: False)
    path = write(tmp_path, TWELVE)
    out = tmp_path / 'out'
    monkeypatch.setattr(execute, 'run_one', fake_row)
    status = sim.main(['sweep', path, '--out', str(out), '--workers', '0', '--no-progress'])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert captured.err == f'edob-sim: {study.PARQUET_HINT}\n'
    assert not (out / study.PARQUET_FILE).exists()
    assert (out / 'REPORT.md').exists()


def test_runs_parquet_has_a_column_per_parameter_and_metric(tmp_path):
    parquet = pytest.importorskip('pyarrow.parquet', reason='pyarrow is not installed')
    loaded = study.load_study(write(tmp_path, TWELVE))
    out = str(tmp_path / 'out')
    outcome, runs, _ = study.run_study(loaded, out, workers=0, progress=False, runner=raising)
    assert outcome.parquet == os.path.join(out, study.PARQUET_FILE)
    read = parquet.read_table(outcome.parquet).to_pydict()
    assert set(read) == {'run_id', 'index', 'controller', 'sample', 'status', 'reason',
                         'parameter.arc.k1', 'metric.rms_error_m'}
    assert read['run_id'] == runs.ids()
    assert read['parameter.arc.k1'] == [100.0 * k for k in range(1, 13)]
    assert read['status'][2] == 'failed' and read['reason'][2] == 'ValueError: run 2 is bad'
    assert read['metric.rms_error_m'][2] is None and read['metric.rms_error_m'][3] == 0.004
    assert read['sample'] == [None] * 12
    with open(os.path.join(out, execute.MANIFEST_FILE), encoding='utf-8') as stream:
        assert study.PARQUET_FILE in json.load(stream)['files']


def test_a_large_study_reports_quantiles_and_histograms(tmp_path, monkeypatch):
    monkeypatch.setattr(study.report, 'SCATTER_LIMIT', 5)   # 12 ok runs count as many
    loaded = study.load_study(write(tmp_path, TWELVE))
    out = str(tmp_path / 'out')
    _, runs, rows = study.run_study(loaded, out, workers=0, progress=False, runner=raising)
    with open(study.write_report(loaded, runs, rows, out), encoding='utf-8') as stream:
        report = stream.read()
    figures = set(os.listdir(os.path.join(out, study.FIGURES_DIR)))
    assert figures == {'rms_error_m_vs_arc_k1.png', 'hist_rms_error_m.png'}
    assert '## Quantiles per controller (ok runs)' in report
    assert '| ARC | rms_error_m [mm] | 1.5 | 4.5 | 7 | 9.5 | 11.5 |' in report  # 3 failed
    assert '- runs: 12 planned, 11 ok, 1 failed' in report
    assert '## Failed runs (1)' in report and 'ValueError: run 2 is bad' in report


def test_a_parameter_of_text_is_a_column_of_text(tmp_path):
    parquet = pytest.importorskip('pyarrow.parquet', reason='pyarrow is not installed')
    loaded = study.load_study(write(tmp_path, 'name: kinds\nbase: {duration: 0.1}\n'
                                    'controllers: {pi: {}, arc: {grid: {arc.k1: [100.0]}}}\n'
                                    'vary: {grid: {trajectory.kind: [slow, fast]}}\n'
                                    'metrics: [rms_error_m]\n'))
    out = str(tmp_path / 'out')
    outcome, _, rows = study.run_study(loaded, out, workers=0, progress=False, runner=fake_row)
    table = rows.table(loaded)
    assert list(table.parameters['trajectory.kind']) == ['slow', 'fast'] * 2
    assert list(table.controller) == ['pi', 'pi', 'arc', 'arc']
    assert np.isnan(table.parameters['arc.k1'][:2]).all() and list(
        table.parameters['arc.k1'][2:]) == [100.0, 100.0]   # PI does not vary it
    read = parquet.read_table(outcome.parquet).to_pydict()
    assert read['parameter.trajectory.kind'] == ['slow', 'fast'] * 2
    assert read['parameter.arc.k1'] == [None, None, 100.0, 100.0]
    # A column that starts with numbers and goes on with text is text throughout.
    mixed = study.read_table(loaded, [dict(row, parameters={'trajectory.kind': kind})
                                      for row, kind in zip(rows.values(), [1.5, 'fast', 2, 'x'])])
    assert list(mixed.parameters['trajectory.kind']) == ['1.5', 'fast', '2', 'x']
