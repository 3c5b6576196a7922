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
The fast loop's guard: coverage per module and the count of tests, against their floors.

``EDOB_COVERAGE_FLOORS=check bash tools/run_tests -m "not slow"`` (the fast loop over the
whole suite, with the guard asked for: measuring costs about a third more time, so the plain
fast loop leaves it out) measures the statement coverage of every module of the package
(coverage.py, in this process) and fails when a module falls
below its floor in ``coverage_floors.json``, when a module has no floor, or when fewer tests
are collected (in all, or in the fast loop) than the file records. A floor is what the fast
loop measured when it was set, less a small margin; numba-compiled bodies run as machine
code, which coverage.py cannot see, so the core's floors are lower than its tests are good.

``EDOB_COVERAGE_FLOORS=update`` writes the file anew from this run (then review the diff:
a floor that falls is a test that went away); ``off`` (the default) leaves the guard out
(the test of the tests runs the fast loop on a broken copy, where only the tests' verdict
matters).
"""

import contextlib
import glob
import json
import os
import shutil
import tempfile

import pytest
from ros_install import ros2

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
FLOORS_FILE = os.path.join(HERE, 'coverage_floors.json')
PACKAGES = ('edob_hydraulics', 'msg_adapters')
FAST_LOOP = 'not slow'
MARGIN = 2.0   # [percentage points] below what was measured, for harmless changes
SWITCH = 'EDOB_COVERAGE_FLOORS'
WORKER_DATA = 'EDOB_FAST_LOOP_DATA'   # under xdist: where each worker leaves its measurement

_state = {'coverage': None, 'folder': None, 'total': 0, 'fast': 0, 'lines': [],
          'failed': False}


def _whole_suite(config):
    """Return True when the run covers the whole test directory, unfiltered but by -m."""
    if config.getoption('keyword') or config.getoption('deselect', None):
        return False
    here = os.path.realpath(HERE)
    for argument in config.args:
        path = argument if os.path.isabs(argument) else os.path.join(
            str(config.invocation_params.dir), argument)
        if os.path.realpath(path) != here:
            return False
    return bool(config.args)


def active(config):
    """Return True when this run is the fast loop over the whole suite, with the guard on."""
    return (os.environ.get(SWITCH, 'off') in ('check', 'update')
            and config.getoption('markexpr') == FAST_LOOP
            and _whole_suite(config))


def _worker(config):
    return hasattr(config, 'workerinput')


def _sources():
    # By directory, not by package name: a module that runpy runs first (setup.py's way of
    # reading console.py and the controller table, which tests copy) would otherwise be
    # judged by its '<run_path>' name and left out for the rest of the run.
    return [os.path.join(ROOT, package) for package in PACKAGES]


def _start(data_file):
    import coverage
    measured = coverage.Coverage(source=_sources(), data_file=data_file,
                                 data_suffix=data_file is not None, config_file=False)
    measured.start()
    return measured


def configure(config):
    """
    Start measuring coverage of the package, before any test module imports it.

    Alone, this process measures. Under xdist the controller only decides (and names a
    folder in the environment its workers inherit); each worker measures and saves there.
    """
    if _worker(config):
        folder = os.environ.get(WORKER_DATA)
        if folder:
            _state['folder'] = folder
            _state['coverage'] = _start(os.path.join(folder, 'coverage'))
        return
    if not active(config):
        return
    if getattr(config.option, 'numprocesses', None):
        _state['folder'] = tempfile.mkdtemp(prefix='edob-fast-loop-')
        os.environ[WORKER_DATA] = _state['folder']
    else:
        _state['coverage'] = _start(None)


def collected(config, items):
    """Remember how many tests there are in all, and how many the fast loop keeps."""
    _state['total'] = len(items)
    _state['fast'] = sum(1 for item in items if item.get_closest_marker('slow') is None)
    if _worker(config) and _state['folder']:
        name = os.path.join(_state['folder'], f'counts.{config.workerinput["workerid"]}.json')
        with open(name, 'w', encoding='utf-8') as stream:
            json.dump({'total': _state['total'], 'fast': _state['fast']}, stream)


def _modules():
    """Yield ``(dotted name, path)`` of every module of the package's sources."""
    for package in PACKAGES:
        for folder, _, files in os.walk(os.path.join(ROOT, package)):
            for name in sorted(files):
                if name.endswith('.py'):
                    path = os.path.join(folder, name)
                    dotted = os.path.relpath(path, ROOT)[:-len('.py')].replace(os.sep, '.')
                    yield dotted, path


def _measure(measured):
    """Return ``{module: percent of statements run}`` for every module of the package."""
    result = {}
    for dotted, path in _modules():
        _, statements, _, missing, _ = measured.analysis2(path)
        run = len(statements) - len(missing)
        result[dotted] = 100.0 * run / len(statements) if statements else 100.0
    return result


def _combined():
    """Return the workers' measurements as one (and their counts), then drop the folder."""
    import coverage
    folder = _state['folder']
    measured = coverage.Coverage(source=_sources(), data_file=os.path.join(folder, 'coverage'),
                                 config_file=False)
    measured.combine([folder])
    for name in glob.glob(os.path.join(folder, 'counts.*.json')):
        with open(name, encoding='utf-8') as stream:
            counts = json.load(stream)
        _state['total'], _state['fast'] = counts['total'], counts['fast']
    percent = _measure(measured)
    shutil.rmtree(folder, ignore_errors=True)
    return percent


def finish(session):
    """Stop measuring; compare with the floors (or write them); fail the session if short."""
    measured = _state['coverage']
    if _worker(session.config):
        if measured is not None:
            measured.stop()
            measured.save()
        return
    if measured is not None:
        measured.stop()
        percent = _measure(measured)
    elif _state['folder']:
        percent = _combined()
    else:
        return
    if os.environ.get(SWITCH) == 'update':
        _write_floors(percent)
        _state['lines'].append(f'fast loop: wrote {os.path.relpath(FLOORS_FILE, ROOT)} '
                               f'({len(percent)} modules, {_state["total"]} tests, '
                               f'{_state["fast"]} fast)')
        return
    if ros2() is None:
        # The floors and counts were measured with the ROS command line and launch installed
        # (as .ci/run and a Jazzy install have them); without them whole modules skip.
        _state['lines'].append('fast loop: coverage floors not judged: the ROS command line '
                               'is not installed, so the modules that need it are skipped')
        return
    problems = _problems(percent, _read_floors())
    lowest = min(percent, key=percent.get)
    if problems:
        _state['failed'] = True
        _state['lines'] += ['fast loop: below the floors of test/coverage_floors.json:',
                            *[f'  {line}' for line in problems]]
        if session.exitstatus == pytest.ExitCode.OK:
            session.exitstatus = pytest.ExitCode.TESTS_FAILED
    else:
        _state['lines'].append(
            f'fast loop: {len(percent)} modules, each at or above its coverage floor '
            f'(lowest {lowest} {percent[lowest]:.0f} %); {_state["fast"]} of '
            f'{_state["total"]} tests run')


def _read_floors():
    with open(FLOORS_FILE, encoding='utf-8') as stream:
        return json.load(stream)


def _write_floors(percent):
    floors = {'tests': {'total': _state['total'], 'fast': _state['fast']},
              'modules': {name: max(0.0, float(int(value - MARGIN)))
                          for name, value in sorted(percent.items())}}
    with open(FLOORS_FILE, 'w', encoding='utf-8') as stream:
        json.dump(floors, stream, indent=1, sort_keys=True)
        stream.write('\n')


def _problems(percent, floors):
    """Return one line per shortfall: a module below or without its floor, fewer tests."""
    problems = []
    modules = floors.get('modules', {})
    for name, value in sorted(percent.items()):
        if value == 0.0:
            problems.append(f'{name}: no statement run: the fast loop must test every module')
        elif name not in modules:
            problems.append(f'{name}: no floor (measured {value:.1f} %); add one '
                            f'({SWITCH}=update)')
        elif value < modules[name]:
            problems.append(f'{name}: {value:.1f} % of statements run, floor {modules[name]:g}')
    for name in sorted(set(modules) - set(percent)):
        problems.append(f'{name}: has a floor but no longer exists; remove it')
    counts = floors.get('tests', {})
    for key, label in (('total', 'tests in all'), ('fast', 'tests in the fast loop')):
        if _state[key] < counts.get(key, 0):
            problems.append(f'{_state[key]} {label}, fewer than the {counts[key]} recorded')
    return problems


@contextlib.contextmanager
def paused():
    """Stop measuring for the ``with`` block (a test that only reads the package's files)."""
    measured = _state['coverage']
    if measured is not None:
        measured.stop()
    try:
        yield
    finally:
        if measured is not None:
            measured.start()


def summary(reporter):
    """Write the verdict lines at the end of the run."""
    for line in _state['lines']:
        reporter.write_line(line, red=_state['failed'], green=not _state['failed'])
