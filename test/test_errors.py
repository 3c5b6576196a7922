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
One base under the package's errors (edob_hydraulics.errors), and the one line of a CLI.

Every public exception class of every module of edob_hydraulics and msg_adapters that
imports without rclpy is an EdobError: the walk imports them in a process of its own, where
rclpy cannot be imported (a module that needs it, or an optional extra that is missing,
is left out and listed). Each command line's ``main`` turns an EdobError its dispatch
raises into one line ``<program>: error: <message>`` on stderr and its documented status.
"""

import json
import os
import subprocess
import sys

from edob_hydraulics.bench import emulator as rig
from edob_hydraulics.bench import emulator_run, transport
from edob_hydraulics.cli import bench_emulator
from edob_hydraulics.cli import evaluate as evaluate_cli
from edob_hydraulics.cli import run as run_cli
from edob_hydraulics.cli import sim
from edob_hydraulics.errors import EdobError, UsageError
from edob_hydraulics.reproduction import finite
from edob_hydraulics.study import errors as study_errors
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ('edob_hydraulics', 'msg_adapters')
# What a module may be left out for: rclpy (the nodes), or an optional extra (setup.py).
LEFT_OUT_FOR = ('rclpy', 'pyarrow', 'dask', 'distributed', 'optuna')
MESSAGE = 'the culprit,\n  on two lines'
LINE = 'the culprit, on two lines'

# Run in a process of its own: rclpy blocked, every module imported, its errors listed.
WALK = """
import importlib, importlib.abc, inspect, json, pkgutil, sys


class NoRclpy(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] == 'rclpy':
            raise ModuleNotFoundError(f'No module named {name!r}', name=name)
        return None


sys.meta_path.insert(0, NoRclpy())
from edob_hydraulics.errors import EdobError
found = {'classes': [], 'left_out': [], 'modules': []}
for package in sys.argv[1:]:
    names = [package] + [info.name for info in pkgutil.walk_packages(
        importlib.import_module(package).__path__, package + '.')]
    for name in names:
        try:
            module = importlib.import_module(name)
        except ImportError as error:
            found['left_out'].append([name, error.name or str(error)])
            continue
        found['modules'].append(name)
        for attribute, value in vars(module).items():
            if (inspect.isclass(value) and issubclass(value, BaseException)
                    and value.__module__ == name and not attribute.startswith('_')):
                found['classes'].append([name, attribute, issubclass(value, EdobError)])
print(json.dumps(found))
"""


@pytest.fixture(scope='module')
def walked():
    """Return what the walk found: the exception classes, the modules, those left out."""
    import edob_hydraulics
    tree = os.path.dirname(os.path.dirname(os.path.abspath(edob_hydraulics.__file__)))
    path = os.pathsep.join(filter(None, [tree, os.environ.get('PYTHONPATH')]))
    process = subprocess.run([sys.executable, '-c', WALK, *PACKAGES], cwd=ROOT,
                             env=dict(os.environ, PYTHONPATH=path), capture_output=True,
                             text=True, timeout=300, check=False)
    assert process.returncode == 0, process.stderr[-3000:]
    return json.loads(process.stdout)


def test_every_public_error_is_an_edob_error(walked):
    outside = {(module, name) for module, name, edob in walked['classes'] if not edob}
    assert outside == set(), 'not derived from edob_hydraulics.errors.EdobError'


def test_the_walk_saw_every_errors_module(walked):
    checked = set(walked['modules'])
    for module in ('edob_hydraulics.errors', 'edob_hydraulics.core.errors',
                   'edob_hydraulics.bench.emulator_run', 'edob_hydraulics.reproduction.finite',
                   'edob_hydraulics.cli.sim', 'msg_adapters.errors'):
        assert module in checked
    assert ('edob_hydraulics.errors', 'UsageError', True) in map(tuple, walked['classes'])


def test_only_rclpy_or_a_missing_extra_leaves_a_module_out(walked):
    for module, missing in walked['left_out']:
        assert missing.split('.')[0] in LEFT_OUT_FOR, (module, missing)


def refused_line(capsys):
    """Return the one line on stderr, after checking that it is one and stdout is empty."""
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err.count('\n') == 1 and 'Traceback' not in captured.err
    return captured.err.rstrip('\n')


def raising(error):
    """Return a dispatch function that raises ``error``."""
    def dispatch(*_, **__):
        raise error
    return dispatch


@pytest.mark.parametrize('error, status', [
    (EdobError(MESSAGE), 2), (UsageError(MESSAGE), 2), (study_errors.StudyError(MESSAGE), 2),
    (finite.NotFiniteError(MESSAGE), 1), (study_errors.SchedulerLostError(MESSAGE), 1)])
def test_edob_sim_turns_an_edob_error_into_one_line(tmp_path, capsys, monkeypatch, error,
                                                    status):
    monkeypatch.setattr(sim, 'command_run', raising(error))
    assert sim.main(['run', '--out', str(tmp_path)]) == status
    assert refused_line(capsys) == f'edob-sim: error: {LINE}'


def test_edob_evaluate_turns_an_edob_error_into_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(evaluate_cli, 'run', raising(EdobError(MESSAGE)))
    assert evaluate_cli.main([str(tmp_path / 'bag'), '--out', str(tmp_path / 'out')]) == 2
    assert refused_line(capsys) == f'edob-evaluate: error: {LINE}'


@pytest.mark.parametrize('error, status', [
    (EdobError(MESSAGE), 2), (UsageError(MESSAGE), 2), (rig.EmulatorError(MESSAGE), 1),
    (transport.TransportError(MESSAGE), 1), (emulator_run.OutputError(MESSAGE), 1)])
def test_bench_emulator_turns_an_edob_error_into_one_line(capsys, monkeypatch, error, status):
    monkeypatch.setattr(emulator_run, 'run', raising(error))
    assert bench_emulator.main(['--listen', '127.0.0.1:0', '--duration', '0.01']) == status
    assert refused_line(capsys) == f'bench_emulator: error: {LINE}'


def test_edob_run_turns_an_edob_error_into_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(run_cli, 'run_scenarios', raising(EdobError(MESSAGE)))
    assert run_cli.main(['--out', str(tmp_path / 'out')]) == 2
    assert refused_line(capsys) == f'edob-run: error: {LINE}'


@pytest.mark.parametrize('main, argv, program', [
    (sim.main, ['run', '--controller', 'nope', '--out', 'x'], 'edob-sim'),
    (evaluate_cli.main, ['bag'], 'edob-evaluate'),
    (bench_emulator.main, ['--listen', 'nohost'], 'bench_emulator'),
    (run_cli.main, ['--duration', 'soon'], 'edob-run')])
def test_a_bad_argument_is_one_line_and_status_2_in_every_cli(capsys, main, argv, program):
    """The one parser (cli.parsing.OneLineParser) of every command line."""
    assert main(argv) == 2
    line = refused_line(capsys)
    assert line.startswith(f'{program}: error: ') and line.endswith('--help)')
