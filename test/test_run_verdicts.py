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
edob-run's verdicts, *loop valid* and *recording complete*, as pure functions and as wired.

``node_runs.judge`` and its parts get made-up figures (a far end's summary, a plant log, a
bag's sample count); ``run.main`` runs with ``node_runs.run_controller`` (and the
evaluation) replaced, so nothing starts: what it prints, and its exit code. Also the
``--profile`` of edob-run: refused when unknown, and reaching plant_sim (the run's params
file) and bench_emulator (its arguments).
"""

import json

from edob_hydraulics import node_runs
from edob_hydraulics.cli import run
from edob_hydraulics.core import config
import pytest

BOUND = 0.05
SECRET = 'do-not-print-this-42'


def figures(**changes):
    """Return a far end's figures of a valid run of 1000 armed samples, with ``changes``."""
    result = {'finished': True, 'valid': True, 'armed_samples': 1000, 'deadline_misses': 10,
              'watchdog_trips_armed': 0,
              'why': 'the emulator itself was late in 0 of 1000 armed samples (0.000 %, at '
                     'most 0.1 %)'}
    result.update(changes)
    return result


def result(far_end=None, expected=3000, queue=None, bag='bag'):
    return node_runs.RunResult(bag=bag, plant_log='plant.log', far_end=far_end,
                               expected_samples=expected, queue=queue)


# -- loop valid -------------------------------------------------------------------------------

def test_a_loop_within_its_bound_is_valid_with_its_figures():
    verdict = node_runs.loop_verdict(figures(), BOUND)
    assert verdict.passed is True
    assert 'deadline misses 10 of 1000 armed samples (1.000 %, bound 5 %)' in verdict.figure
    assert 'no watchdog trip while armed' in verdict.figure
    assert verdict.text().startswith('loop valid: yes: deadline misses 10')


@pytest.mark.parametrize('misses, valid', [(50, True), (51, False)])
def test_deadline_misses_beyond_the_bound_are_not_valid(misses, valid):
    verdict = node_runs.loop_verdict(figures(deadline_misses=misses), BOUND)
    assert verdict.passed is valid
    if not valid:
        assert verdict.figure == 'deadline misses 51 of 1000 armed samples (5.100 %, bound 5 %)'
        assert verdict.text().startswith('loop valid: NO: ')


@pytest.mark.parametrize('changes, named', [
    ({'watchdog_trips_armed': 1}, '1 watchdog trip while armed'),
    ({'watchdog_trips_armed': 3}, '3 watchdog trips while armed'),
    ({'armed_samples': 0, 'deadline_misses': 0}, 'the valve was never armed'),
    ({'valid': False, 'why': 'the emulator itself was late in 5 of 1000 armed samples'},
     'the emulator itself was late in 5 of 1000'),
    ({'finished': False, 'valid': False, 'why': 'bench_emulator has not finished'},
     'bench_emulator has not finished'),
])
def test_each_failure_is_named_with_its_figure(changes, named):
    verdict = node_runs.loop_verdict(figures(**changes), BOUND)
    assert verdict.passed is False and named in verdict.figure


def test_every_failure_is_named_at_once():
    verdict = node_runs.loop_verdict(figures(watchdog_trips_armed=1, deadline_misses=600,
                                             valid=False, why='late itself'), BOUND)
    assert verdict.figure.split('; ') == [
        '1 watchdog trip while armed',
        'deadline misses 600 of 1000 armed samples (60.000 %, bound 5 %)', 'late itself']


def test_a_loop_without_a_far_end_is_not_judged():
    verdict = node_runs.loop_verdict(None, BOUND)
    assert verdict.passed is None and verdict.text().startswith('loop valid: not judged: ')


# -- recording complete -----------------------------------------------------------------------

@pytest.mark.parametrize('recorded, queue, complete, figure', [
    (3000, None, True, '0 of 3000 samples missing from the bag, no publishing queue '
                       '(nothing dropped)'),
    (3001, (9000, 0), True, '0 of 3000 samples missing from the bag, 0 of 9000 messages '
                            'dropped by the publishing queue'),
    (2990, None, False, '10 of 3000 samples missing from the bag'),
    (3000, (9000, 4), False, '4 of 9000 messages dropped by the publishing queue'),
])
def test_the_recording_is_complete_without_missing_samples_or_drops(recorded, queue, complete,
                                                                    figure):
    verdict = node_runs.recording_verdict(3000, recorded, queue)
    assert verdict.passed is complete and figure in verdict.figure


def test_judge_gives_both_verdicts_and_leaves_an_unread_bag_unjudged():
    loop_valid, recording = node_runs.judge(result(figures(), queue=(10, 0)), 2999, BOUND)
    assert (loop_valid.name, loop_valid.passed) == ('loop valid', True)
    assert (recording.name, recording.passed) == ('recording complete', False)
    assert '1 of 3000 samples missing' in recording.figure
    _, unread = node_runs.judge(result(figures()), None, BOUND)
    assert unread.passed is None


# -- what the verdicts read -------------------------------------------------------------------

def test_the_publishing_queue_is_the_last_line_of_the_plant_log(tmp_path):
    log = tmp_path / 'edob_container.log'
    log.write_text('[INFO] ready\n'
                   '[INFO] direct loop: 100 messages queued for publishing, 1 dropped\n'
                   '[INFO] [x] direct loop: 5000 messages queued for publishing, 7 dropped\n'
                   '[INFO] stopped\n')
    assert node_runs.publishing_queue(str(log)) == (5000, 7)
    log.write_text('[INFO] ready\n[INFO] stopped\n')
    assert node_runs.publishing_queue(str(log)) is None   # the topic loop: no queue
    assert node_runs.publishing_queue(str(tmp_path / 'none.log')) is None


def test_a_far_ends_summary_is_read_and_never_quoted(tmp_path):
    path = tmp_path / 'bench_emulator.json'
    path.write_text(json.dumps(figures()))
    assert node_runs.far_end_figures(str(path)) == figures()
    for text, why in ((f'{{"a": [{SECRET}', 'cannot be read as JSON'),
                      (f'["{SECRET}"]', 'no JSON object'),
                      (' ' * (node_runs.MAX_SUMMARY_BYTES + 1), 'too large')):
        path.write_text(text)
        read = node_runs.far_end_figures(str(path))
        assert read['valid'] is False and why in read['why'] and SECRET not in read['why']
        assert node_runs.loop_verdict(read, BOUND).passed is False
    missing = node_runs.far_end_figures(str(tmp_path / 'none.json'))
    assert 'bench_emulator wrote no summary file' in missing['why']


def test_the_emulator_gets_the_profile_and_its_summary_file():
    values = config.load_parameters(config.profile_file('rig'))
    arguments = node_runs.emulator_arguments(values, (47210, 47211), 'rig', 'logs/x.json')
    assert arguments[4:8] == ['--profile', 'rig', '--summary-file', 'logs/x.json']
    assert 'mismatch.bulk_modulus_factor=0.7' in arguments
    assert '--profile' not in node_runs.emulator_arguments(values, (1, 2))


def test_plant_sim_takes_a_profile_through_the_runs_params_file():
    values = config.load_parameters(config.profile_file('rig_large_signal'))
    overlay = node_runs.overlay(values, 'edobnc', 1.0, 'bag', 'mcap')
    plant = overlay['plant_sim']['ros__parameters']
    assert plant['valve_dynamics.enabled'] is True
    assert plant['valve_dynamics.natural_frequency'] == \
        values['valve_dynamics.natural_frequency']
    assert plant['computation_delay_samples'] == 1
    assert overlay['/**']['ros__parameters']['supply_pressure_measured'] is True


# -- edob-run, wired --------------------------------------------------------------------------

METRICS = {'max_abs_error_m': 1e-4, 'rms_error_m': 5e-5, 'last_cycle_max_abs_error_m': 1e-4,
           'last_cycle_rms_error_m': 5e-5, 'valve_saturated_fraction': 0.0, 'samples': 3000}


@pytest.fixture
def fake_runs(monkeypatch, tmp_path):
    """Replace the runs (and the evaluation) of edob-run; return what each run was given."""
    calls = []
    far_end = {'figures': figures()}

    def run_controller(values, controller, duration, clock_mode, storage, directory, env,
                       params=None, composed=False, plant='sim', profile=None,
                       loop_mode=node_runs.TOPICS):
        calls.append({'values': values, 'plant': plant, 'profile': profile,
                      'loop_mode': loop_mode})
        return result(far_end['figures'] if plant == 'bench' else None,
                      expected=int(round(duration / values['sample_time'])))

    def evaluate(argv):
        out = argv[argv.index('--out') + 1]
        (tmp_path / 'out' / 'evaluation').mkdir(parents=True)
        with open(f'{out}/metrics.json', 'w', encoding='utf-8') as stream:
            json.dump(METRICS, stream)
        return 0

    monkeypatch.setattr(node_runs, 'run_controller', run_controller)
    monkeypatch.setattr(run.evaluate, 'main', evaluate)
    return calls, far_end


def _main(tmp_path, *arguments):
    return run.main(['--duration', '3', '--out', str(tmp_path / 'out'), *arguments])


def test_a_bench_run_prints_both_verdicts_and_exits_0_when_valid(tmp_path, capsys, fake_runs):
    assert _main(tmp_path, '--plant', 'bench') == 0
    captured = capsys.readouterr()
    assert captured.err == ''
    lines = captured.out.splitlines()
    assert lines[-2].startswith('edob-run: edobnc: loop valid: yes: deadline misses 10 of 1000')
    assert lines[-1] == ('edob-run: edobnc: recording complete: yes: 0 of 3000 samples missing '
                         'from the bag, no publishing queue (nothing dropped)')


def test_a_loop_not_valid_exits_1_with_one_line_after_the_evaluation(tmp_path, capsys,
                                                                     fake_runs):
    _, far_end = fake_runs
    far_end['figures'] = figures(deadline_misses=257, watchdog_trips_armed=1)
    assert _main(tmp_path, '--plant', 'bench') == 1
    captured = capsys.readouterr()
    assert (tmp_path / 'out' / 'evaluation' / 'metrics.json').is_file()   # nothing lost
    assert captured.err == ('edob-run: loop not valid: edobnc: 1 watchdog trip while armed; '
                            'deadline misses 257 of 1000 armed samples (25.700 %, bound 5 %)\n')
    assert 'edob-run: edobnc: loop valid: NO: 1 watchdog trip' in captured.out


def test_the_bound_is_the_parameter(tmp_path, capsys, fake_runs):
    _, far_end = fake_runs
    far_end['figures'] = figures(deadline_misses=257)
    assert _main(tmp_path, '--plant', 'bench', '--set', 'verdict.deadline_miss_bound=0.3') == 0
    assert '(25.700 %, bound 30 %)' in capsys.readouterr().out


def test_without_evaluation_the_loop_is_still_judged(tmp_path, capsys, fake_runs):
    _, far_end = fake_runs
    far_end['figures'] = figures(finished=False, valid=False, why='bench_emulator has not '
                                 'finished (still running, or killed before its end)')
    assert _main(tmp_path, '--plant', 'bench', '--no-evaluate') == 1
    captured = capsys.readouterr()
    assert captured.err.count('\n') == 1 and 'has not finished' in captured.err
    assert 'recording complete: not judged: the bag was not evaluated' in captured.out


def test_a_sim_run_judges_no_loop(tmp_path, capsys, fake_runs):
    assert _main(tmp_path) == 0
    out = capsys.readouterr().out
    assert 'edob-run: edobnc: loop valid: not judged: no far end' in out
    assert 'edob-run: edobnc: recording complete: yes' in out


@pytest.mark.parametrize('plant', ['sim', 'bench'])
def test_a_profile_reaches_the_run(tmp_path, capsys, fake_runs, plant):
    calls, _ = fake_runs
    assert _main(tmp_path, '--plant', plant, '--profile', 'rig', '--no-evaluate') == 0
    assert calls[0]['profile'] == 'rig' and calls[0]['plant'] == plant
    assert calls[0]['values'] == config.load_parameters(
        config.profile_file('rig'), ['trajectory.kind=slow', 'load.solenoid_on=True',
                                     'clock_mode=' + calls[0]['values']['clock_mode']])
    assert ', profile rig' in capsys.readouterr().out


def test_an_unknown_profile_is_one_line_and_exit_2(tmp_path, capsys, fake_runs):
    calls, _ = fake_runs
    assert _main(tmp_path, '--profile', 'no_such_rig') == 2
    captured = capsys.readouterr()
    assert captured.err.count('\n') == 1
    assert captured.err.startswith('edob-run: error: unknown profile')
    assert calls == [] and not (tmp_path / 'out').exists()


def test_the_direct_loop_reaches_the_run_and_refuses_lockstep(tmp_path, capsys, fake_runs):
    calls, _ = fake_runs
    assert _main(tmp_path, '--plant', 'bench', '--loop', 'direct', '--no-evaluate') == 0
    assert calls[-1]['loop_mode'] == node_runs.DIRECT
    assert ', direct loop' in capsys.readouterr().out
    assert _main(tmp_path / 'sim', '--loop', 'direct') == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and '--loop direct runs in realtime only' in err
    assert len(calls) == 1


def test_the_emulator_runs_one_priority_above_the_loop():
    values = config.load_parameters(overrides=['realtime_priority=20'])
    arguments = node_runs.emulator_arguments(values, (1, 2))
    assert arguments[arguments.index('realtime_priority=21') - 1] == '--set'
    assert not any('realtime_priority' in item for item in
                   node_runs.emulator_arguments(config.load_parameters(), (1, 2)))
