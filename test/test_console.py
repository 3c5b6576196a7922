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
Ctrl-C at any moment of a command's start: one line or a clean stop, never a traceback.

Every installed command starts under ``edob_hydraulics.console``'s guard. In process: a
module that is interrupted while it is imported, or whose main is, ends with one line and
status 130. As processes (ros): each node and tool of the package gets SIGINT to its
process group (a terminal's Ctrl-C) while it imports numpy and the rest, and later; it
ends with 0 (a node that was up stops cleanly), 2 (a tool that had no arguments) or 130,
prints no traceback, and nothing of its group is left.
"""

import os
import signal
import subprocess
import sys
import time

from edob_hydraulics import console
from edob_hydraulics.core import laws
import pytest

BIN = os.path.dirname(sys.executable)
STOP_TIMEOUT = 60.0   # [s] generous: only so that a command that does not end cannot hang
# [s] after the command began to import numpy (so past the guard, well inside the slow part
# of its start), and later. Before the guard there are the few milliseconds in which the
# interpreter itself starts and imports console.py: a Ctrl-C there is Python's own.
DELAYS = (0.0, 0.6)
HEAVY_IMPORT = '_multiarray_umath'   # numpy's core: loaded only under the guard


def test_every_installed_command_has_an_entry_function():
    for command in {**console.NODES, **console.TOOLS}:
        entry = getattr(console, console.attribute(command))
        assert entry.func is console.run and entry.args[0] == command
    for node in laws.nodes():
        entry = getattr(console, 'main_' + node)
        assert entry.args == (node, console.CONTROLLER_NODE.format(node=node))
    with pytest.raises(AttributeError):
        console.no_such_command   # noqa: B018


def test_ctrl_c_while_importing_ends_at_once_with_one_line(tmp_path, capsys, monkeypatch):
    """A SIGINT during the import calls the guard's handler, which ends the process."""
    (tmp_path / 'slow_to_import.py').write_text(
        'import os, signal\nos.kill(os.getpid(), signal.SIGINT)\n'
        'import time\ntime.sleep(5)\n')   # the handler runs before the sleep
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(sys, 'argv', ['/some/bin/edob-sim'])
    ended = []
    monkeypatch.setattr(console.os, '_exit', lambda code: ended.append(code) or sys.exit(code))
    before = signal.getsignal(signal.SIGINT)   # Python's, or the test runner's own
    with pytest.raises(SystemExit):
        console.run('edob-sim', 'slow_to_import:main')
    assert ended == [console.EXIT_INTERRUPTED]
    assert capsys.readouterr().err == 'edob-sim: interrupted\n'
    assert signal.getsignal(signal.SIGINT) is before   # restored


def test_an_interrupted_main_is_one_line_and_130(tmp_path, monkeypatch, capsys):
    (tmp_path / 'interrupted.py').write_text('def main():\n    raise KeyboardInterrupt\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(sys, 'argv', [])
    assert console.run('edob-run', 'interrupted:main') == console.EXIT_INTERRUPTED
    assert capsys.readouterr().err == 'edob-run: interrupted\n'


def test_main_gets_python_s_ctrl_c_back(tmp_path, monkeypatch):
    """Main runs with the handler the process had (Python's KeyboardInterrupt, in a command)."""
    (tmp_path / 'handler.py').write_text(
        'import signal\ndef main():\n    return signal.getsignal(signal.SIGINT)\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    before = signal.getsignal(signal.SIGINT)
    assert console.run('x', 'handler:main') is before


def test_a_main_that_returns_gives_its_status(tmp_path, monkeypatch):
    (tmp_path / 'fine.py').write_text('def main():\n    return 3\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    assert console.run('x', 'fine:main') == 3


def _commands():
    tools = {'edob-sim': ['run', '--duration', '5'], 'edob-evaluate': [],
             'edob-run': ['--duration', '1'], 'bench_emulator': ['--listen', '127.0.0.1:0']}
    nodes = {name: [] for name in (*console.NODES, *laws.nodes())}
    return {**nodes, **tools}


@pytest.mark.ros
@pytest.mark.ros_any_worker   # a start and a stop: nothing is timed
@pytest.mark.parametrize('delay', DELAYS)
@pytest.mark.parametrize('command', sorted(_commands()))
def test_ctrl_c_while_a_command_starts(tmp_path, lease_domain, command, delay):
    env = dict(os.environ, ROS_DOMAIN_ID=str(lease_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    arguments = _commands()[command]
    if command == 'edob-run':
        arguments = [*arguments, '--out', str(tmp_path / 'run')]
    if command == 'edob-sim':
        arguments = [*arguments, '--out', str(tmp_path / 'sim')]
    process = subprocess.Popen([os.path.join(BIN, command), *arguments], cwd=str(tmp_path),
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, start_new_session=True)
    try:
        _wait_for_heavy_import(process)
        time.sleep(delay)
        try:
            os.killpg(process.pid, signal.SIGINT)
        except ProcessLookupError:
            pass   # it had ended already (a tool refusing its arguments)
        _, stderr = process.communicate(timeout=STOP_TIMEOUT)
        left = _left_of_group(process.pid)
    finally:
        try:
            os.killpg(process.pid, signal.SIGKILL)   # whatever is left of the group
        except ProcessLookupError:
            pass
        process.wait()
    assert not left, f'{command}: processes of its group are left: {left}'
    assert 'Traceback' not in stderr, stderr[-3000:]
    assert process.returncode in (0, 2, console.EXIT_INTERRUPTED), (process.returncode,
                                                                    stderr)
    if process.returncode == console.EXIT_INTERRUPTED:
        assert stderr.strip().splitlines()[-1] == f'{command}: interrupted', stderr


def _wait_for_heavy_import(process, timeout=STOP_TIMEOUT):
    """Return once ``process`` has begun to import numpy (or has ended)."""
    deadline = time.monotonic() + timeout
    while process.poll() is None and time.monotonic() < deadline:
        try:
            with open(f'/proc/{process.pid}/maps', encoding='ascii', errors='replace') as maps:
                if HEAVY_IMPORT in maps.read():
                    return
        except OSError:
            return
        time.sleep(0.002)


def _left_of_group(pgid, grace=10.0):
    """Return the live processes of group ``pgid`` still there after ``grace`` seconds."""
    deadline = time.monotonic() + grace
    while True:
        left = []
        for entry in os.listdir('/proc'):
            try:
                with open(f'/proc/{entry}/stat', encoding='ascii', errors='replace') as stream:
                    fields = stream.read().rsplit(')', 1)[1].split()
            except (OSError, IndexError):
                continue
            if fields[0] != 'Z' and fields[2] == str(pgid):   # state, ppid, pgrp
                left.append(int(entry))
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.1)


def _processes_naming(text):
    """Return the PIDs of live processes whose command line contains ``text``."""
    found = []
    for entry in os.listdir('/proc'):
        try:
            with open(f'/proc/{entry}/cmdline', 'rb') as stream:
                words = stream.read().decode(errors='replace')
            with open(f'/proc/{entry}/stat', encoding='ascii', errors='replace') as stream:
                state = stream.read().rsplit(')', 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if text in words and state != 'Z':
            found.append(int(entry))
    return found


@pytest.mark.ros
@pytest.mark.parametrize('composed', [False, True])
def test_a_double_ctrl_c_on_edob_run_ends_every_node_and_closes_the_bag(
        tmp_path, lease_domain, composed):
    env = dict(os.environ, ROS_DOMAIN_ID=str(lease_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    out = tmp_path / 'run'
    command = [os.path.join(BIN, 'edob-run'), '--duration', '30', '--out', str(out),
               '--no-evaluate'] + (['--composed'] if composed else [])
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        bag = out / 'edobnc' / 'edobnc_bag'
        deadline = time.monotonic() + STOP_TIMEOUT * 2
        while not list(bag.glob('*')) and process.poll() is None:   # the recorder writes
            assert time.monotonic() < deadline, 'the recorder never opened its bag'
            time.sleep(0.05)
        for _ in range(2):   # Ctrl-C twice, as an impatient user does
            os.killpg(process.pid, signal.SIGINT)
            time.sleep(0.05)
        _, stderr = process.communicate(timeout=STOP_TIMEOUT * 2)
        left = [pid for pid in _processes_naming(str(out)) if pid != process.pid]
    finally:
        for pid in _processes_naming(str(out)):
            os.kill(pid, signal.SIGKILL)
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert not left, f'processes of the run are left: {left}'
    assert 'Traceback' not in stderr, stderr[-3000:]
    assert process.returncode == console.EXIT_INTERRUPTED, stderr[-3000:]
    assert stderr.strip().splitlines()[-1] == 'edob-run: interrupted', stderr[-3000:]
    assert (bag / 'metadata.yaml').is_file(), 'the bag was left open'
