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
The package built with colcon into a temporary install space, and processes started from it.

``ros2 run`` and ``ros2 launch`` find a package through the ament index of an install space,
which the editable install of the venv does not have. The suite builds one (conftest.py's
``installed`` fixture) and runs what a user with a sourced ``install/setup.bash`` runs.

Every process starts in a session (process group) of its own and is ended as a group:
``ros2 run`` and ``ros2 launch`` do not pass every signal on to the nodes they start.
"""

import importlib
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = 'edob_hydraulics'
VENV_BIN = os.path.dirname(sys.executable)
VENV_PREFIX = os.path.dirname(VENV_BIN)
STOP_TIMEOUT = 30.0   # [s] a generous deadline for a process to end after a signal
# What a Python traceback, and rclpy's report of an exception in a callback, print.
TRACE_MARKS = ('Traceback', "Exception in '", 'Error occurred at')


def traces(output):
    """Return the lines of ``output`` that show a traceback or a callback's exception."""
    return [line for line in output.splitlines() if any(mark in line for mark in TRACE_MARKS)]


def colcon_env():
    """Return the environment of the colcon calls: the venv's tools first on PATH."""
    env = dict(os.environ)
    env['PATH'] = VENV_BIN + os.pathsep + env.get('PATH', '')
    return env


def colcon(*arguments, cwd):
    """Run the venv's colcon; return the completed process."""
    return subprocess.run([os.path.join(VENV_BIN, 'colcon'), *arguments], cwd=cwd,
                          env=colcon_env(), capture_output=True, text=True, check=False)


class Installed:
    """The install space of one colcon build of the package."""

    def __init__(self, base):
        self.base = base
        self.install = base / 'install'

    def build(self):
        """Build the package into ``base``; return the completed colcon process."""
        return colcon('--log-base', str(self.base / 'log'), 'build', '--base-paths', ROOT,
                      '--build-base', str(self.base / 'build'), '--install-base',
                      str(self.install), cwd=str(self.base))

    @property
    def prefix(self):
        """Return the install prefix of the package (isolated layout)."""
        return self.install / PACKAGE

    @property
    def site_packages(self):
        """Return the install's site-packages directory."""
        found = sorted((self.prefix / 'lib').glob('python3*/site-packages'))
        assert found, f'no site-packages under {self.prefix / "lib"}'
        return found[0]

    def executable(self, name):
        """Return where an installed executable is: lib/<package>/<name>."""
        return self.prefix / 'lib' / PACKAGE / name

    def env(self, domain):
        """
        Return what ``source install/setup.bash`` gives a fresh process, on ``domain``.

        The venv's prefix stays on AMENT_PREFIX_PATH, where the ROS wheels keep their
        packages (std_msgs, ...), as a system install would be there in a real Jazzy.
        """
        env = {key: value for key, value in os.environ.items()
               if key not in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'EDOB_HYDRAULICS_PARAMS_DIR')}
        env['PATH'] = VENV_BIN + os.pathsep + env.get('PATH', '')
        env['PYTHONPATH'] = str(self.site_packages)
        env['AMENT_PREFIX_PATH'] = os.pathsep.join((str(self.prefix), VENV_PREFIX))
        env['ROS_DOMAIN_ID'] = str(domain)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env['PYTHONUNBUFFERED'] = '1'
        return env


def ros2():
    """Return the path of the ros2 command line, or None where it is not installed."""
    beside = os.path.join(VENV_BIN, 'ros2')
    return beside if os.access(beside, os.X_OK) else shutil.which('ros2')


# .ci/run sets this after it installed the ROS command line and launch: then a test that
# needs them fails where it would skip, so CI never passes by skipping them.
TOOLS_REQUIRED = 'EDOB_REQUIRE_ROS_TOOLS'


def missing(what):
    """
    Skip for the missing ``what`` (a Jazzy install has it), or fail where it must be there.

    Callable at module level too (a module-level skip or a collection error).
    """
    reason = f'{what} is not installed (a Jazzy install has it)'
    if os.environ.get(TOOLS_REQUIRED) == '1':
        pytest.fail(f'{reason}, but {TOOLS_REQUIRED}=1 says it was installed', pytrace=False)
    pytest.skip(reason, allow_module_level=True)


def need_ros2():
    """Return the path of the ros2 command line; skip (or fail, see missing) without it."""
    found = ros2()
    if found is None:
        missing('the ros2 command line')
    return found


def import_tool(name):
    """Return the ROS tool module ``name`` (launch, launch_ros, ...), as missing() says."""
    try:
        return importlib.import_module(name)
    except ImportError:
        missing(name)


DAEMON = 'ros2cli.daemon.daemonize'


def stop_ros2_daemons(domain):
    """
    End the ros2 daemons of ``domain`` that a test's ``ros2`` calls left running.

    The first ``ros2 param|node|topic ...`` call on a domain starts a daemon in a session
    of its own, beyond any process group a test ends; a leased domain takes it along.
    """
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/cmdline', 'rb') as stream:
                words = stream.read().decode(errors='replace').split('\0')
        except OSError:
            continue
        if any(DAEMON in word for word in words) and _domain_of(words) == str(domain):
            try:
                os.kill(int(entry), signal.SIGKILL)
            except ProcessLookupError:
                pass


def _domain_of(words):
    for index, word in enumerate(words[:-1]):
        if word == '--ros-domain-id':
            return words[index + 1]
    return None


CLI_ATTEMPTS = 5   # a fresh ros2 process may not have discovered the node yet
CLI_RETRY_PAUSE = 0.5   # [s]


def ros2_cli(*arguments, env=None, timeout=120):
    """
    Run ``ros2 ARGUMENTS`` in a session of its own and return the completed process.

    Each call is a new ros2 process with discovery of its own (no daemon): one that has not
    seen the node yet says "Node not found" (more likely on a loaded machine), so such a call
    is made again, a few times. Any other answer, right or wrong, is returned as it is.
    """
    for _ in range(CLI_ATTEMPTS):
        result = subprocess.run([ros2(), *arguments], env=env, capture_output=True, text=True,
                                timeout=timeout, check=False, start_new_session=True)
        if 'Node not found' not in result.stdout + result.stderr:
            break
        time.sleep(CLI_RETRY_PAUSE)
    return result


class Process:
    """A process in its own session, its output in a file; ended as a process group."""

    def __init__(self, command, env, log_path, cwd=None):
        self.log_path = log_path
        self.log = open(log_path, 'w', encoding='utf-8')
        self.started = time.monotonic()
        self.process = subprocess.Popen([str(part) for part in command], env=env, cwd=cwd,
                                        stdout=self.log, stderr=subprocess.STDOUT,
                                        start_new_session=True)

    def output(self):
        """Return what the process wrote so far."""
        self.log.flush()
        with open(self.log_path, encoding='utf-8', errors='replace') as stream:
            return stream.read()

    def wait_for_output(self, text, timeout=60.0):
        """Return True once ``text`` is in the output, False after ``timeout`` or an exit."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.process.poll() is not None:
                return text in self.output()
            time.sleep(0.05)
        return False

    def signal(self, number, group=False):
        """Send ``number`` to the process (or to its whole group, as a terminal's Ctrl-C)."""
        if group:
            os.killpg(self.process.pid, number)
        else:
            self.process.send_signal(number)

    def wait(self, timeout=STOP_TIMEOUT):
        """Return ``(exit code, seconds it took)``; None as the code if it did not end."""
        start = time.monotonic()
        try:
            code = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            code = None
        return code, time.monotonic() - start

    def kill(self):
        """End the whole process group, whatever is left of it, and close the log."""
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.process.wait()
        self.log.close()
