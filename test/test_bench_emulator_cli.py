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
bench_emulator's command line in process: what it refuses, in one line and status 2.

test_bench_emulator.py runs the same refusals as processes (and the emulator for real); here
``main`` is called directly, so that the fast loop covers the command-line module too: its
refusals, --profile (the plant played) and --summary-file (a 50 ms run on this process).
"""

import json
import signal

from edob_hydraulics.bench import emulator as rig
from edob_hydraulics.bench import emulator_run
from edob_hydraulics.cli import bench_emulator
from edob_hydraulics.core import config
import pytest

# What --summary-file holds (the figures), whatever else it adds.
SUMMARY_KEYS = ('armed_samples', 'answered', 'deadline_misses', 'own_late_samples',
                'own_late_of', 'own_late_fraction', 'watchdog_trips_armed', 'round_trip_p50_s',
                'round_trip_p99_s', 'round_trip_max_s', 'valid', 'why', 'profile', 'finished')


@pytest.mark.parametrize('arguments, culprit', [
    (['--listen', 'nohost'], '--listen'),
    (['--bridge', '127.0.0.1:70000'], '--bridge'),
    (['--duration', 'nan'], '--duration'),
    (['--duration', '-1'], '--duration'),
    (['--set', 'emulator.watchdog_time=9.0'], 'emulator.watchdog_time'),
    (['--set', 'no_such=1'], 'no_such'),
    (['--params', '/nonexistent/params.yaml'], '/nonexistent/params.yaml')])
def test_a_refused_argument_is_one_line_and_status_2(capsys, arguments, culprit):
    code = bench_emulator.main(['--duration', '0.01', '--listen', '127.0.0.1:0', *arguments])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.out == ''
    assert captured.err.count('\n') == 1
    assert captured.err.startswith('bench_emulator: error: ') and culprit in captured.err


def test_help_names_the_protocol(capsys):
    assert bench_emulator.main(['--help']) == 0
    assert 'usage: bench_emulator' in capsys.readouterr().out


def test_an_address_is_host_and_port():
    assert bench_emulator.address('127.0.0.1:0') == ('127.0.0.1', 0)
    assert bench_emulator.address('localhost:47210') == ('localhost', 47210)


@pytest.fixture
def signals_kept():
    """Give back the signal handlers ``emulator_run.run`` sets in this process."""
    kept = {number: signal.getsignal(number) for number in (signal.SIGINT, signal.SIGTERM)}
    yield
    for number, handler in kept.items():
        signal.signal(number, handler)


def test_an_unknown_profile_is_one_line_and_status_2(capsys, signals_kept):
    code = bench_emulator.main(['--profile', 'no_such_rig', '--listen', '127.0.0.1:0',
                                '--duration', '0.01'])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == ''
    assert captured.err.count('\n') == 1
    assert captured.err.startswith('bench_emulator: error: unknown profile')
    assert all(name in captured.err for name in config.profile_names())


def test_the_profiles_plant_is_the_one_played():
    args = bench_emulator.build_parser().parse_args(['--profile', 'rig_large_signal',
                                                     '--set', 'load.solenoid_on=false'])
    values = bench_emulator.parameters(args)
    profile = config.load_parameters(config.profile_file('rig_large_signal'),
                                     ['load.solenoid_on=false'])
    assert values == profile   # as edob-sim run --profile loads it, --set applied after
    played = rig.RigEmulator.from_values(values, profile_valve=True).params
    assert played.valve_dynamics and played.computation_delay_samples == 1
    assert played.natural_frequency == profile['valve_dynamics.natural_frequency']
    assert played.natural_frequency != config.load_parameters()['valve_dynamics.natural_frequency']
    assert played.bulk_modulus == pytest.approx(
        profile['mismatch.bulk_modulus_factor'] * profile['hydraulics.bulk_modulus'])


def test_the_summary_file_has_the_runs_figures(tmp_path, capsys, signals_kept):
    path = tmp_path / 'summary.json'
    code = bench_emulator.main(['--listen', '127.0.0.1:0', '--duration', '0.05', '--profile',
                                'rig', '--summary-file', str(path)])
    printed = capsys.readouterr().out
    assert code == 0
    figures = json.loads(path.read_text())
    assert set(SUMMARY_KEYS) <= set(figures)
    assert figures['finished'] is True and figures['profile'] == 'rig'
    assert figures['armed_samples'] == 0 and figures['round_trip_p50_s'] is None   # no bridge
    assert figures['samples'] > 0 and figures['own_late_over'] == 'all samples'
    stopped = [line for line in printed.splitlines() if line.startswith('bench_emulator: stopped')]
    assert len(stopped) == 1
    assert stopped[0].endswith(('valid: ' if figures['valid'] else 'NOT VALID: ') + figures['why'])
    assert [p.name for p in tmp_path.iterdir()] == ['summary.json']   # no partial file left


def test_the_summary_file_says_not_finished_until_the_end():
    args = bench_emulator.build_parser().parse_args([])
    emulator = rig.RigEmulator.from_values(bench_emulator.parameters(args))
    figures = emulator_run.summary_figures(emulator, None, finished=False)
    assert figures['finished'] is False and figures['valid'] is False
    assert figures['why'] == emulator_run.NOT_FINISHED
    failed = emulator_run.summary_figures(emulator, None, failure='plant not finite')
    assert failed['finished'] is False and 'plant not finite' in failed['why']


def test_a_summary_file_that_cannot_be_written_is_refused_before_the_run(tmp_path, capsys,
                                                                         signals_kept):
    code = bench_emulator.main(['--listen', '127.0.0.1:0', '--duration', '100',
                                '--summary-file', str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 2 and 'listening' not in captured.out
    assert captured.err.count('\n') == 1
    assert captured.err.startswith(f'bench_emulator: error: --summary-file {tmp_path}')
    assert list(tmp_path.iterdir()) == []
