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

"""Studies (edob_hydraulics.study, edob-sim sweep): spec, plan, execution, resume, report."""

import json
import math
import os

from edob_hydraulics import study
from edob_hydraulics.cli import sim
from edob_hydraulics.core import metrics, simulation
from edob_hydraulics.study import engine, execute, plan, spec
import pytest

SHORT = 0.2  # [s] simulated per run

TINY = f"""
name: tiny
base:
  duration: {SHORT}
  set: {{load.solenoid_on: true, trajectory.kind: slow, hydraulics.supply_pressure: 5.0e6}}
controllers:
  arc: {{grid: {{arc.k1: [100.0, 200.0]}}}}
  obcc: {{}}
vary:
  grid:
    hydraulics.tank_pressure: [1.0e5, 1.0e7]   # 1e7 is above the supply: a failing run
  monte_carlo:
    seed: 7
    samples: 2
    parameters:
      hydraulics.bulk_modulus: {{distribution: uniform, low: 7.0e8, high: 1.3e9}}
      load.coulomb_friction: {{distribution: normal, mean: 2500.0, std: 250.0}}
best: {{minimise: rms_error_m, subject_to: {{valve_saturated_fraction: {{max: 0.01}}}}}}
"""
TINY_RUNS = (2 + 1) * 2 * 2  # (ARC's 2 gains + OBCC) x 2 tank pressures x 2 samples


def write(tmp_path, text, name='study.yaml'):
    """Write a study file; return its path."""
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


def rows_of(directory):
    """Return the rows of a study's results file, sorted by run id."""
    rows, _ = execute.read_rows(os.path.join(directory, execute.RESULTS_FILE))
    return sorted(rows, key=lambda row: row['run_id'])


# --- spec: every error names the key, in one line --------------------------------------------

GOOD = {'base': {'duration': SHORT}, 'controllers': ['arc']}

BAD_STUDIES = [
    ('controlers: [arc]\n',   # a key of what is not (yet) a study is not named
     "not a study: a top-level key is not a study key (did you mean 'controllers'?"),
    ('base: {duration: 1.0}\n', 'controllers: missing'),
    ('controllers: [arc]\nbase: {durration: 1.0}\n', 'base.durration: unknown key'),
    ('controllers: [arc]\nbase: {duration: 0.0}\n', 'base.duration: 0 must be above 0'),
    ('controllers: [arc]\nbase: {duration: 1.0e-5}\n', 'base.duration: 1e-05 s is shorter'),
    ('controllers: [foo]\n', 'controllers.foo: unknown controller'),
    ('controllers: [arc, arc]\n', 'controllers[1]: repeats an earlier controller'),
    ('controllers: []\n', 'controllers: expected a non-empty list'),
    ('controllers: {arc: {gain: 1}}\n', 'controllers.arc.gain: unknown key'),
    ('controllers: [arc]\nvary: {grid: {observer.k11: [-3.0]}}\n',
     'vary.grid.observer.k11[0]: -3.0 is outside [0, 1e+14]'),
    ('controllers: [edobnc]\nvary: {grid: {observer.k11: [3.0, 3.0]}}\n',
     'vary.grid.observer.k11[1]: repeats an earlier value'),
    ('controllers: [arc]\nvary: {grid: {hydraulics.bulk_modulu: [1.0e9]}}\n',
     'vary.grid.hydraulics.bulk_modulu: unknown parameter (did you mean '
     "'hydraulics.bulk_modulus'?)"),
    ('controllers: [arc]\nvary: {grid: {arc.k1: 100.0}}\n',
     'vary.grid.arc.k1: expected a non-empty list of values, not a number'),
    ('controllers: [arc]\nvary: {grid: {load.solenoid_on: [1.5]}}\n',
     'vary.grid.load.solenoid_on[0]: expected true or false'),
    ('controllers: [arc, edobnc]\nvary: {grid: {controller.c3: [100.0]}}\n',
     'vary.grid.controller.c3: has no effect on controller arc'),
    ('controllers: {arc: {grid: {obcc.kp: [1.0]}}}\n',
     'controllers.arc.grid.obcc.kp: has no effect on controller arc'),
    ('controllers: [arc]\nbase: {set: {arc.k1: 1.0}}\nvary: {grid: {arc.k1: [2.0]}}\n',
     'vary.grid.arc.k1: also in base.set'),
    ('controllers: [arc]\nbase: {set: {hydraulics.tank_pressure: 5.0e6, '
     'hydraulics.supply_pressure: 4.0e6}}\n',
     'base.set: hydraulics.tank_pressure (5e+06 Pa) must be below'),
    ('controllers: [arc]\nbase: {set: {hydraulics.tank_pressure: 3.0e7}}\n',
     'base.set.hydraulics.tank_pressure: 30000000.0 is outside [0, 1e+07] Pa'),
    ('controllers: [arc]\nbase: {params_file: missing.yaml}\n',
     'base.params_file: cannot read'),
    ('controllers: [arc]\nvary: {gird: {}}\n', "vary.gird: unknown key (did you mean 'grid'?"),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 2, parameters: '
     '{hydraulics.bulk_modulus: {distribution: gaussian, mean: 1.0e9, std: 1.0e8}}}}\n',
     'vary.monte_carlo.parameters.hydraulics.bulk_modulus.distribution: unknown distribution'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 2, parameters: '
     '{hydraulics.bulk_modulus: {distribution: uniform, low: 2.0e9, high: 1.0e9}}}}\n',
     'vary.monte_carlo.parameters.hydraulics.bulk_modulus.high: 1e+09 must be above low'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 2, parameters: '
     '{hydraulics.bulk_modulus: {distribution: uniform, low: 1.0, high: 1.0e9}}}}\n',
     'vary.monte_carlo.parameters.hydraulics.bulk_modulus.low: 1.0 is outside'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 2, parameters: '
     '{cylinder.leakage_coefficient: {distribution: log_uniform, low: 0.0, high: 1.0e-12}}}}\n',
     'vary.monte_carlo.parameters.cylinder.leakage_coefficient.low: 0 must be above 0'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 2, parameters: '
     '{load.coulomb_friction: {distribution: normal, mean: 10.0, std: 0.0}}}}\n',
     'vary.monte_carlo.parameters.load.coulomb_friction.std: 0 must be above 0'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 2, parameters: '
     '{load.coulomb_friction: {distribution: uniform, low: 1.0}}}}\n',
     'vary.monte_carlo.parameters.load.coulomb_friction.high: missing'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 2, parameters: '
     '{sensors.adc_bits: {distribution: uniform, low: 8, high: 16}}}}\n',
     'vary.monte_carlo.parameters.sensors.adc_bits: cannot draw a parameter of type integer'),
    ('controllers: [arc]\nvary: {monte_carlo: {samples: 2, parameters: {}}}\n',
     'vary.monte_carlo.seed: missing'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 0, parameters: {}}}\n',
     'vary.monte_carlo.samples: 0 is below 1'),
    ('controllers: [arc]\nmetrics: [rms_error_m, rms_eror_m]\n',
     "metrics[1]: unknown metric (did you mean 'rms_error_m'?"),
    ('controllers: [arc]\nbest: {minimise: rms_error}\n', 'best.minimise: unknown metric'),
    ('controllers: [arc]\nmetrics: [rms_error_m]\nbest: {minimise: max_abs_error_m}\n',
     "best.minimise: not among the study's metrics"),
    ('controllers: [arc]\nbest: {minimise: rms_error_m, maximise: rms_error_m}\n',
     'best: expected exactly one of minimise or maximise'),
    ('controllers: [arc]\nbest: {minimise: rms_error_m, subject_to: '
     '{valve_saturated_fraction: {maximum: 0.01}}}\n',
     'best.subject_to.valve_saturated_fraction.maximum: unknown key'),
    ('controllers: [arc]\nvary: {grid: {arc.k1: [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, '
     '9.0]}, monte_carlo: {seed: 1, samples: 200000, parameters: '
     '{load.coulomb_friction: {distribution: uniform, low: 1.0, high: 2.0}}}}\n',
     'vary: the plan has 2000000 runs, above the bound of 1000000'),
    ('- controllers\n- arc\n', 'expected a mapping of study keys, not a list'),
    ('just text\n', 'expected a mapping of study keys, not a string'),
    ('', 'empty; expected a mapping of study keys'),
    ('controllers: [arc\n', 'not valid YAML'),
]


@pytest.mark.parametrize('text, expected', BAD_STUDIES,
                         ids=[f'{index}' for index in range(len(BAD_STUDIES))])
def test_bad_study_names_the_key(tmp_path, text, expected):
    path = write(tmp_path, text)
    with pytest.raises(study.StudyError) as caught:
        study.load_study(path)
    message = str(caught.value)
    assert message.startswith(path), message
    assert expected in message, message
    assert '\n' not in message


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(study.StudyError, match='cannot read .*nothing.yaml'):
        study.load_study(str(tmp_path / 'nothing.yaml'))
    with pytest.raises(study.StudyError, match='it is a directory'):
        study.load_study(str(tmp_path))


def test_message_never_quotes_the_file(tmp_path):
    secret = 'x' * 100 + 'SECRET' + 'y' * 50  # keys are shown, cut to 80 characters
    for text in (f'controllers: [arc]\nbase: {{set: {{trajectory.csv_file: {secret}}}}}\n',
                 f'controllers: [{secret}]\n', f'{secret}: 1\ncontrollers: [arc]\n',
                 f'controllers: [arc]\nvary: {{grid: {{{secret}: [1.0]}}}}\n'):
        with pytest.raises(study.StudyError) as caught:
            study.load_study(write(tmp_path, text))
        assert 'SECRET' not in str(caught.value)


def test_good_study_reads_and_normalises(tmp_path):
    loaded = study.load_study(write(tmp_path, TINY))
    assert loaded.name == 'tiny'
    assert loaded.duration == SHORT
    assert [entry.name for entry in loaded.controllers] == ['arc', 'obcc']
    assert loaded.metrics == spec.DEFAULT_METRICS
    assert loaded.best.metric == 'rms_error_m' and loaded.best.minimise
    assert loaded.best.constraints == (('valve_saturated_fraction', None, 0.01),)
    integers = study.load_study(write(tmp_path, 'controllers: {arc: {grid: {arc.k1: [100]}}}\n'))
    assert integers.controllers[0].grid == (('arc.k1', (100.0,)),)  # as --set arc.k1=100
    assert isinstance(integers.controllers[0].grid[0][1][0], float)


def test_metric_names_are_those_of_the_summary():
    values = study.run_parameters(plan.Run('x', 0, 'obcc', (), None, SHORT, None, (), ()))
    summary = metrics.summary(simulation.simulate(values, 'obcc', SHORT))
    for name in spec.METRICS:
        assert isinstance(summary[name], float), name


def test_example_studies_are_valid():
    directory = os.path.join(os.path.dirname(__file__), '..', 'params', 'studies')
    names = sorted(os.listdir(directory))
    assert names == ['arc_obcc_gain_tuning.yaml', 'fair_fig22.yaml', 'fig22_mismatch.yaml',
                     'fig22_robustness.yaml', 'monte_carlo_plant.yaml', 'rig_tuning.yaml']
    sizes = {'rig_tuning.yaml': 3 * 7 ** 3}   # test_tuning.py: the rig's tuning
    for name in names:
        loaded = study.load_study(os.path.join(directory, name))
        if name in sizes:
            assert len(study.plan_runs(loaded)) == sizes[name]
        else:
            assert 0 < len(study.plan_runs(loaded)) <= 100, name
        assert loaded.best is not None


# --- plan --------------------------------------------------------------------------------------

def test_plan_is_deterministic_from_the_seed(tmp_path):
    first = study.plan_runs(study.load_study(write(tmp_path, TINY)))
    again = study.plan_runs(study.load_study(write(tmp_path, TINY, 'again.yaml')))
    assert first == again
    assert len(first) == TINY_RUNS
    assert len({run.run_id for run in first}) == TINY_RUNS
    reseeded = study.plan_runs(study.load_study(
        write(tmp_path, TINY.replace('seed: 7', 'seed: 8'))))
    assert [run.parameters for run in reseeded] != [run.parameters for run in first]
    # Every controller and grid point meets the same draws (common random numbers).
    drawn = {(run.sample, run.parameters[-2:]) for run in first}
    assert len(drawn) == 2
    for run in first:
        values = dict(run.parameters)
        assert 7.0e8 <= values['hydraulics.bulk_modulus'] <= 1.3e9
        assert values['load.coulomb_friction'] >= 0.0  # truncated to the schema's range


def test_the_plan_makes_its_runs_when_asked(tmp_path):
    loaded = study.load_study(write(tmp_path, TINY))
    planned = study.Plan(loaded)
    runs = study.plan_runs(loaded)
    assert planned == runs and len(planned) == TINY_RUNS
    assert planned[-1] == runs[-1] and planned[2:5] == runs[2:5] and planned[::-4] == runs[::-4]
    with pytest.raises(IndexError):
        planned[TINY_RUNS]
    # Each id is the hash of everything that defines the run (plan.run_id), as planned.
    for run in planned:
        assert run.run_id == plan.run_id(run.controller, run.duration,
                                         loaded.params_file_sha256, run.overrides + run.parameters)
    assert planned.ids() == [run.run_id for run in runs]
    assert planned.index(runs[7].run_id) == 7 and runs[7] in planned and runs[7].run_id in planned
    assert 'no-such-run' not in planned and None not in planned
    with pytest.raises(ValueError, match="'no-such-run' is not a run of the plan"):
        planned.index('no-such-run')
    # The draws as a table are the samples, in the same order.
    names = [name for name, _ in loaded.monte_carlo.parameters]
    samples = plan.monte_carlo_samples(loaded.monte_carlo)
    assert [tuple(zip(names, row)) for row in plan.draw_table(loaded.monte_carlo)] == samples
    assert plan.monte_carlo_samples(None) == [()]
    # The ids of a whole plan are made from a text template: a '%' in a value is kept.
    odd = study.load_study(write(tmp_path, SIX_RUNS.replace(
        'base: {duration: 0.1}',
        "base: {duration: 0.1, set: {trajectory.csv_file: 'a%sb%%.csv'}}"), 'odd.yaml'))
    assert study.Plan(odd).ids() == [
        plan.run_id(run.controller, run.duration, None, run.overrides + run.parameters)
        for run in study.plan_runs(odd)]


def test_more_samples_keep_the_earlier_ones(tmp_path):
    few = study.plan_runs(study.load_study(write(tmp_path, TINY)))
    many = study.plan_runs(study.load_study(
        write(tmp_path, TINY.replace('samples: 2', 'samples: 5'))))
    assert {run.run_id for run in few} <= {run.run_id for run in many}


def test_run_id_is_stable():
    # A pinned value: a change of the hashing would make every study compute anew.
    assert plan.run_id('arc', 10.0, None, (('arc.k1', 100.0), ('load.solenoid_on', True))) \
        == 'fb56437ea84c05bf225e'
    # It depends on the overrides as a set, not on their order or on how they were typed.
    assert plan.run_id('arc', 10, None, (('load.solenoid_on', True), ('arc.k1', 100.0))) \
        == plan.run_id('arc', 10.0, None, (('arc.k1', 100.0), ('load.solenoid_on', True)))
    assert plan.run_id('obcc', 10.0, None, (('arc.k1', 100.0),)) != plan.run_id(
        'arc', 10.0, None, (('arc.k1', 100.0),))
    assert plan.run_id('arc', 20.0, None, ()) != plan.run_id('arc', 10.0, None, ())


# --- execution, failures, resume ----------------------------------------------------------------

def test_failing_runs_are_recorded_and_the_study_goes_on(tmp_path, monkeypatch):
    loaded = study.load_study(write(tmp_path, TINY))
    original = metrics.scalar_summary
    calls = []

    def summary_with_nan(run, names):
        result = original(run, names)
        calls.append(run.info.controller)
        if calls.count('obcc') == 1 and run.info.controller == 'obcc':
            result['rms_error_m'] = math.nan
        return result

    monkeypatch.setattr(execute.metrics, 'scalar_summary', summary_with_nan)
    outcome, runs, rows = study.run_study(loaded, str(tmp_path / 'out'), workers=0,
                                          progress=False)
    assert outcome.planned == outcome.computed == TINY_RUNS
    assert outcome.ok + outcome.failed == TINY_RUNS
    failed = [row for row in rows.values() if row['status'] == 'failed']
    inconsistent = [row for row in failed
                    if row['parameters']['hydraulics.tank_pressure'] == 1.0e7]
    assert len(inconsistent) == TINY_RUNS // 2
    assert all('hydraulics.tank_pressure (1e+07 Pa) must be below' in row['reason']
               for row in inconsistent)
    not_finite = [row for row in failed if row not in inconsistent]
    assert len(not_finite) == 1
    assert not_finite[0]['reason'] == 'metric rms_error_m is not finite (nan)'
    assert not_finite[0]['metrics']['rms_error_m'] is None
    assert outcome.ok == TINY_RUNS // 2 - 1
    for row in rows.values():
        if row['status'] == 'ok':
            assert set(row['metrics']) == set(spec.DEFAULT_METRICS)
            assert all(math.isfinite(value) for value in row['metrics'].values())


def test_a_raising_simulation_is_recorded(tmp_path, monkeypatch):
    loaded = study.load_study(write(tmp_path, 'controllers: [obcc]\nbase: {duration: 0.1}\n'))

    def broken(values, controller, duration):
        raise FloatingPointError('diverged')

    monkeypatch.setattr(execute.simulation, 'simulate', broken)
    outcome, _, rows = study.run_study(loaded, str(tmp_path / 'out'), workers=0,
                                       progress=False)
    assert outcome.failed == 1
    assert list(rows.values())[0]['reason'] == 'FloatingPointError: diverged'


COMPUTED = []


def counting_runner(run):
    """Run ``run`` with run_one and note its id (in this process: workers=0)."""
    COMPUTED.append(run.run_id)
    return execute.run_one(run)


def test_resume_skips_finished_runs_and_a_torn_line(tmp_path):
    loaded = study.load_study(write(tmp_path, TINY))
    out = str(tmp_path / 'out')
    os.makedirs(out)
    COMPUTED.clear()
    study.run_study(loaded, out, workers=0, progress=False, runner=counting_runner)
    assert len(COMPUTED) == TINY_RUNS
    complete = rows_of(out)
    results = os.path.join(out, execute.RESULTS_FILE)
    with open(results, 'rb') as stream:
        lines = stream.read().split(b'\n')[:-1]
    # Lose the last two rows, as a kill in the middle of writing the second-last would.
    with open(results, 'wb') as stream:
        stream.write(b'\n'.join(lines[:-2]) + b'\n' + lines[-2][:17])
    COMPUTED.clear()
    outcome, _, _ = study.run_study(loaded, out, workers=0, progress=False,
                                    runner=counting_runner)
    assert len(COMPUTED) == 2
    assert (outcome.done_before, outcome.computed) == (TINY_RUNS - 2, 2)
    assert rows_of(out) == complete
    with open(results, encoding='utf-8') as stream:
        assert all(json.loads(line) for line in stream)  # every line whole again
    COMPUTED.clear()
    outcome, _, _ = study.run_study(loaded, out, workers=0, progress=False,
                                    runner=counting_runner)
    assert COMPUTED == [] and outcome.done_before == TINY_RUNS


@pytest.mark.slow
def test_local_pool_and_dask_cluster_give_identical_rows(tmp_path):
    distributed = pytest.importorskip('distributed', reason='distributed is not installed')
    loaded = study.load_study(write(tmp_path, TINY))
    outs = {name: str(tmp_path / name) for name in ('inline', 'pool', 'dask')}
    for out in outs.values():
        os.makedirs(out)
    study.run_study(loaded, outs['inline'], workers=0, progress=False)
    study.run_study(loaded, outs['pool'], workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        study.run_study(loaded, outs['dask'], scheduler=cluster.scheduler_address,
                        progress=False)
    inline = rows_of(outs['inline'])
    assert len(inline) == TINY_RUNS
    assert rows_of(outs['pool']) == inline
    assert rows_of(outs['dask']) == inline


# --- report --------------------------------------------------------------------------------------

def test_best_run_respects_the_constraint():
    best = spec.Best('rms_error_m', True, (('valve_saturated_fraction', None, 0.01),))
    loaded = spec.Study(path='s.yaml', name='s', description='', duration=1.0,
                        params_file=None, params_file_sha256=None, overrides=(),
                        controllers=(spec.ControllerSpec('arc'),), grid=(),
                        monte_carlo=None, metrics=spec.DEFAULT_METRICS, best=best)
    rows = [{'run_id': 'a', 'index': 0, 'controller': 'arc', 'status': 'ok', 'parameters': {},
             'metrics': {'rms_error_m': 1.0e-6, 'valve_saturated_fraction': 0.2}},
            {'run_id': 'b', 'index': 1, 'controller': 'arc', 'status': 'ok', 'parameters': {},
             'metrics': {'rms_error_m': 3.0e-6, 'valve_saturated_fraction': 0.0}},
            {'run_id': 'c', 'index': 2, 'controller': 'arc', 'status': 'ok', 'parameters': {},
             'metrics': {'rms_error_m': 2.0e-6, 'valve_saturated_fraction': 0.01}},
            {'run_id': 'd', 'index': 3, 'controller': 'arc', 'status': 'failed',
             'parameters': {}, 'metrics': {'rms_error_m': 0.0}, 'reason': 'x'}]
    assert study.best_run(loaded, rows)['run_id'] == 'c'
    assert study.best_run(loaded, rows, 'obcc') is None
    maximise = spec.Best('rms_error_m', False, ())
    assert study.best_run(loaded.__class__(**{**loaded.__dict__, 'best': maximise}),
                          rows)['run_id'] == 'b'


@pytest.mark.slow
def test_cli_sweep_writes_the_report(tmp_path, capsys):
    path = write(tmp_path, TINY)
    out = str(tmp_path / 'out')
    status = sim.main(['sweep', path, '--out', out, '--workers', '0', '--no-progress'])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert f'{TINY_RUNS} runs (0 done before, {TINY_RUNS} now)' in captured.out
    assert captured.err == ''
    assert {'REPORT.md', 'runs.jsonl', 'study.json', 'figures'} <= set(os.listdir(out))
    with open(os.path.join(out, 'REPORT.md'), encoding='utf-8') as stream:
        report = stream.read()
    assert '## Best run: lowest rms_error_m with valve_saturated_fraction <= 0.01' in report
    assert '## Summary per controller' in report and '## Failed runs' in report
    figures = set(os.listdir(os.path.join(out, 'figures')))
    assert 'rms_error_m_vs_arc_k1.png' in figures
    assert 'rms_error_m_vs_hydraulics_bulk_modulus.png' in figures
    assert 'heatmap_arc_rms_error_m.png' in figures  # ARC's grid has two parameters
    assert not any(name.startswith('heatmap_obcc') for name in figures)
    with open(os.path.join(out, 'study.json'), encoding='utf-8') as stream:
        assert json.load(stream)['planned_runs'] == TINY_RUNS
    status = sim.main(['sweep', path, '--out', out, '--workers', '0'])
    assert status == 0
    assert f'({TINY_RUNS} done before, 0 now)' in capsys.readouterr().out


@pytest.mark.parametrize('argv, expected', [
    (['--workers', '-1'], '--workers: must be 0'),
    (['--scheduler', 'localhost:8786'], '--scheduler: expected tcp://HOST:PORT'),
    (['--scheduler', 'tcp://h:1', '--workers', '2'], '--workers is for the local pool'),
])
def test_cli_sweep_bad_options(tmp_path, capsys, argv, expected):
    path = write(tmp_path, TINY)
    status = sim.main(['sweep', path, '--out', str(tmp_path / 'out')] + argv)
    err = capsys.readouterr().err
    assert status == 2
    assert err.count('\n') == 1 and expected in err, err


def test_cli_sweep_bad_study_is_one_line_exit_2(tmp_path, capsys):
    path = write(tmp_path, 'controllers: [arc]\nvary: {grid: {observer.k11: [-3.0]}}\n')
    out = tmp_path / 'out'
    status = sim.main(['sweep', path, '--out', str(out)])
    err = capsys.readouterr().err
    assert status == 2
    assert err == (f'edob-sim: error: {path}: vary.grid.observer.k11[0]: -3.0 is outside '
                   '[0, 1e+14]\n')
    assert not out.exists()


def test_cli_sweep_unreachable_scheduler(tmp_path, capsys, monkeypatch):
    pytest.importorskip('distributed', reason='distributed is not installed')
    monkeypatch.setattr(engine, 'CONNECT_TIMEOUT', 0.5)
    path = write(tmp_path, 'controllers: [arc]\nbase: {duration: 0.1}\n')
    status = sim.main(['sweep', path, '--out', str(tmp_path / 'out'), '--scheduler',
                       'tcp://127.0.0.1:9'])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith('edob-sim: error: --scheduler tcp://127.0.0.1:9: cannot connect')
    assert err.count('\n') == 1


# --- the output directory: a sweep writes only into its own (issue 18) ------------------------

ONE_RUN = 'controllers: [obcc]\nbase: {duration: 0.1}\n'
SIX_RUNS = ('name: six\nbase: {duration: 0.1}\n'
            'controllers: {arc: {grid: {arc.k1: [100.0, 200.0, 300.0, 400.0, 500.0, 600.0]}}}\n'
            'metrics: [rms_error_m, max_abs_error_m]\nbest: {minimise: rms_error_m}\n')
USER_FILES = {'REPORT.md': b'# my report\n', 'study.json': b'{"mine": true}\n',
              'runs.jsonl': b'{"run_id": "mine", "status": "ok"}\n{"run_id": "half'}


def fake_runner(run):
    """Return an ok row of ``run`` without simulating (metrics from its index)."""
    return execute.result_row(run, 'ok', {name: 0.001 * (run.index + 1) for name in run.metrics})


def snapshot(directory):
    """Return ``{relative path: bytes}`` of every file below ``directory``."""
    found = {}
    for parent, _, files in os.walk(directory):
        for name in files:
            path = os.path.join(parent, name)
            with open(path, 'rb') as stream:
                found[os.path.relpath(path, directory)] = stream.read()
    return found


def sweep_refused(capsys, argv):
    """Run ``edob-sim sweep`` expecting a refusal; return its one line."""
    assert sim.main(['sweep'] + [str(arg) for arg in argv] + ['--workers', '0',
                                                              '--no-progress']) == 2
    captured = capsys.readouterr()
    assert captured.err.count('\n') == 1 and 'Traceback' not in captured.err, captured.err
    assert captured.out == ''
    return captured.err.rstrip('\n')


@pytest.mark.parametrize('files', ['a report, a study and a torn log', 'a notes file'])
def test_sweep_refuses_a_directory_it_did_not_make(tmp_path, capsys, files):
    path = write(tmp_path, ONE_RUN)
    out = tmp_path / 'out'
    out.mkdir()
    mine = USER_FILES if files.startswith('a report') else {'notes.txt': b'secret\n'}
    for name, content in mine.items():
        (out / name).write_bytes(content)
    line = sweep_refused(capsys, [path, '--out', out])
    assert line == (f'edob-sim: error: --out {out}: not empty and holds no '
                    f'{execute.MANIFEST_FILE}: not the output of a sweep (give a new or empty '
                    'directory)')
    assert 'secret' not in line and 'mine' not in line
    assert snapshot(out) == mine


def test_sweep_never_writes_into_the_root(tmp_path):
    loaded = study.load_study(write(tmp_path, ONE_RUN))
    with pytest.raises(study.DirectoryError, match=r'^/: not empty and holds no '):
        execute.check_output(loaded, '/')


def test_sweep_resumes_only_its_own_study(tmp_path, capsys):
    path = write(tmp_path, SIX_RUNS)
    loaded = study.load_study(path)
    out = str(tmp_path / 'out')
    _, runs, rows = study.run_study(loaded, out, workers=0, progress=False, runner=fake_runner)
    study.write_report(loaded, runs, rows, out)
    with open(os.path.join(out, execute.MANIFEST_FILE), encoding='utf-8') as stream:
        manifest = json.load(stream)
    assert manifest['tool'] == 'edob-sim sweep'
    assert manifest['study_sha256'] == execute.study_sha256(loaded)
    found = snapshot(out)
    assert set(manifest['files']) == set(found) - {execute.MANIFEST_FILE} | {'figures'}
    assert {'REPORT.md', 'runs.jsonl', 'study.json'} < set(manifest['files'])
    assert any(name.startswith('figures' + os.sep) for name in manifest['files'])
    # The same study, from another file of the same content, resumes: nothing computed.
    again = study.load_study(write(tmp_path, SIX_RUNS, 'copy.yaml'))
    COMPUTED.clear()
    outcome, _, _ = study.run_study(again, out, workers=0, progress=False,
                                    runner=counting_runner)
    assert COMPUTED == [] and outcome.done_before == 6
    # Another study (another grid value) does not; nor does the command line.
    other = write(tmp_path, SIX_RUNS.replace('600.0', '700.0'), 'other.yaml')
    before = snapshot(out)
    with pytest.raises(study.DirectoryError, match='of another study'):
        study.run_study(study.load_study(other), out, workers=0, progress=False,
                        runner=fake_runner)
    line = sweep_refused(capsys, [other, '--out', out])
    assert line == (f'edob-sim: error: --out {out}: holds the output of another study (its '
                    'content hash differs; give a new or empty directory)')
    # Nor a directory of its own that holds something it did not write.
    (tmp_path / 'out' / 'figures' / 'mine.png').write_bytes(b'mine')
    line = sweep_refused(capsys, [path, '--out', out])
    assert line == (f"edob-sim: error: --out {out}: holds 'figures/mine.png', which edob-sim "
                    'sweep did not write')
    assert snapshot(out) == dict(before, **{os.path.join('figures', 'mine.png'): b'mine'})


@pytest.mark.parametrize('content', ['not json', '{"tool": "edob-sim sweep"}', '[]',
                                     '{"tool": "edob-sim sweep", "study_sha256": "x", '
                                     '"files": ["../runs.jsonl"]}'])
def test_sweep_refuses_a_manifest_it_did_not_write(tmp_path, capsys, content):
    path = write(tmp_path, ONE_RUN)
    out = tmp_path / 'out'
    out.mkdir()
    (out / execute.MANIFEST_FILE).write_text(content)
    line = sweep_refused(capsys, [path, '--out', out])
    assert line == (f'edob-sim: error: --out {out}: {execute.MANIFEST_FILE} is not one edob-sim '
                    'sweep wrote')
    assert snapshot(out) == {execute.MANIFEST_FILE: content.encode()}


def test_results_file_keeps_a_last_line_it_did_not_write(tmp_path):
    path = tmp_path / 'runs.jsonl'
    path.write_bytes(USER_FILES['runs.jsonl'])
    row = {'run_id': 'new', 'status': 'ok'}
    with execute.ResultsFile(str(path)) as results:
        assert results.finished() == {'mine'}
        results.append(row)
    assert path.read_bytes() == USER_FILES['runs.jsonl'] + b'\n' + json.dumps(row).encode() \
        + b'\n'
    # Only a directory of its own drops a torn line of its own (a kill during a write).
    path.write_bytes(USER_FILES['runs.jsonl'])
    with execute.ResultsFile(str(path), drop_torn=True) as results:
        results.append(row)
    assert path.read_bytes() == b'{"run_id": "mine", "status": "ok"}\n' + json.dumps(
        row).encode() + b'\n'


# --- rows: a row that is not finite, or beyond what a run produces, is failed ------------------

def _rewrite_rows(out, change):
    """Rewrite the results file of ``out`` with ``change(row) -> text of the row``."""
    path = os.path.join(out, execute.RESULTS_FILE)
    rows, _ = execute.read_rows(path)
    with open(path, 'w', encoding='utf-8') as stream:
        for row in rows:
            stream.write(change(row) + '\n')


def test_resume_counts_rows_that_are_not_finite_as_failed(tmp_path):
    loaded = study.load_study(write(tmp_path, SIX_RUNS))
    out = str(tmp_path / 'out')
    _, runs, _ = study.run_study(loaded, out, workers=0, progress=False, runner=fake_runner)
    ok = runs[:4]
    bad = {ok[0].run_id: ('rms_error_m', 'NaN'), ok[1].run_id: ('rms_error_m', '-1e308'),
           ok[2].run_id: ('max_abs_error_m', '1e309'), ok[3].run_id: ('rms_error_m', '1e301')}

    def change(row):
        text = json.dumps(row)
        if row['run_id'] in bad:
            name, value = bad[row['run_id']]
            text = text.replace(f'"{name}": {json.dumps(row["metrics"][name])}',
                                f'"{name}": {value}')
        return text

    _rewrite_rows(out, change)
    COMPUTED.clear()
    outcome, runs, rows = study.run_study(loaded, out, workers=0, progress=False,
                                          runner=counting_runner)
    assert COMPUTED == []   # recorded: not computed again, but not ok
    assert (outcome.ok, outcome.failed) == (2, 4)
    reasons = {run_id: rows[run_id]['reason'] for run_id in bad}
    assert reasons == {
        ok[0].run_id: 'metric rms_error_m is not finite (nan)',
        ok[1].run_id: f'metric rms_error_m is -1e+308, outside [0, {execute.METRIC_BOUND:g}]',
        ok[2].run_id: 'metric max_abs_error_m is not finite (inf)',
        ok[3].run_id: f'metric rms_error_m is 1e+301, outside [0, {execute.METRIC_BOUND:g}]'}
    assert all(rows[run_id]['status'] == 'failed' for run_id in bad)
    best = study.best_run(loaded, rows.values())
    assert best['run_id'] not in bad
    with open(study.write_report(loaded, runs, rows, out), encoding='utf-8') as stream:
        report = stream.read()
    shown = report.split('## Failed runs')[0]   # the failed runs' reasons say 'not finite (inf)'
    assert 'inf' not in shown and 'nan' not in shown
    assert 'outside [0, 1e+12]' in report.split('## Failed runs')[1]
    assert f'`{best["run_id"]}`' in report.split('## Best run')[1].split('\n\n')[1]
    # The results file is as it was: a resume never rewrites a row.
    with open(os.path.join(out, execute.RESULTS_FILE), encoding='utf-8') as stream:
        assert 'NaN' in stream.read()


def test_best_run_of_rows_as_read_skips_those_not_finite():
    best = spec.Best('rms_error_m', True, ())
    loaded = spec.Study(path='s.yaml', name='s', description='', duration=1.0,
                        params_file=None, params_file_sha256=None, overrides=(),
                        controllers=(spec.ControllerSpec('arc'),), grid=(),
                        monte_carlo=None, metrics=('rms_error_m',), best=best)
    rows = [{'run_id': name, 'index': index, 'controller': 'arc', 'status': 'ok',
             'parameters': {}, 'metrics': {'rms_error_m': value}}
            for index, (name, value) in enumerate((('nan', math.nan), ('low', -1.0e308),
                                                   ('text', 'x'), ('ok', 2.0e-6),
                                                   ('huge', -10 ** 400), ('none', None)))]
    assert study.best_run(loaded, rows)['run_id'] == 'ok'
    assert execute.metric_problems({'rms_error_m': 10 ** 400}, ('rms_error_m',)) == [
        'metric rms_error_m is not finite (inf)']


@pytest.mark.parametrize('name, value, reason', [
    ('rms_error_m', 1.0e301, 'metric rms_error_m is 1e+301, outside [0, 1e+12]'),
    ('max_abs_error_m', -1.0, 'metric max_abs_error_m is -1, outside [0, 1e+12]'),
    ('valve_saturated_fraction', 1.5, 'metric valve_saturated_fraction is 1.5, outside [0, 1]'),
    ('min_pressure_pa', -2.0e12, 'metric min_pressure_pa is -2e+12, outside [-1e+12, 1e+12]'),
])
def test_a_run_beyond_what_a_run_can_produce_fails(tmp_path, monkeypatch, name, value, reason):
    loaded = study.load_study(write(tmp_path, ONE_RUN + f'metrics: [{", ".join(spec.METRICS)}]\n'))
    summary = dict.fromkeys(spec.METRICS, 0.001)
    summary.update({name: value, 'finite': True})
    monkeypatch.setattr(execute.simulation, 'simulate', lambda *args: None)
    monkeypatch.setattr(execute.metrics, 'scalar_summary', lambda run, names: dict(summary))
    row = execute.run_one(study.plan_runs(loaded)[0])
    assert (row['status'], row['reason']) == ('failed', reason)


# --- spec: the grid's duplicate check is linear ------------------------------------------------

class CountedText(str):
    """A string that counts the comparisons made with it."""

    comparisons = 0

    def __eq__(self, other):
        CountedText.comparisons += 1
        return str.__eq__(self, other)

    __hash__ = str.__hash__


def test_grid_duplicate_check_is_linear(tmp_path):
    check = spec._Checker(write(tmp_path, ONE_RUN))
    values = [CountedText(f'file_{index}.csv') for index in range(2000)]
    CountedText.comparisons = 0
    grid = check.grid('vary.grid', {'trajectory.csv_file': values})
    assert grid == (('trajectory.csv_file', tuple(values)),)
    assert CountedText.comparisons <= len(values)   # the quadratic check made 2 million


@pytest.mark.parametrize('values, index', [([1.0, 2.0, 1.0, 2.0], 2), ([1, 2.0, 3, 1.0], 3),
                                           ([5.0, 5], 1), ([0.0, -0.0], 1)])
def test_grid_duplicate_names_the_first_repeat(tmp_path, values, index):
    path = write(tmp_path, f'controllers: {{arc: {{grid: {{arc.k1: {values}}}}}}}\n')
    with pytest.raises(study.StudyError) as caught:
        study.load_study(path)
    assert str(caught.value) == (f'{path}: controllers.arc.grid.arc.k1[{index}]: repeats an '
                                 'earlier value')


@pytest.mark.slow
def test_a_grid_of_100000_values_loads(tmp_path):
    values = [float(index) for index in range(100_000)]
    text = 'controllers: {arc: {grid: {arc.k1: [' + ', '.join(map(repr, values)) + ']}}}\n'
    loaded = study.load_study(write(tmp_path, 'base: {duration: 0.1}\n' + text))
    assert loaded.controllers[0].grid == (('arc.k1', tuple(values)),)
    repeated = write(tmp_path, text.replace(']}}}', ', 99998.0]}}}'), 'repeated.yaml')
    with pytest.raises(study.StudyError, match=r'arc\.k1\[100000\]: repeats an earlier value'):
        study.load_study(repeated)
