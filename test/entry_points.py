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
Every entry point that takes a path from its user, in one list: the file tests walk it.

``ENTRY_POINTS`` holds, for each command line that reads a file a user names, how to build
that command line for a given path, what the file is (a params file, a study, a bag's
metadata.yaml, a trajectory CSV), the bound of its size, and whether the command starts a
node (then its test is marked ``ros`` and runs on a leased ROS_DOMAIN_ID). The leak test
and the size tests of test_file_inputs.py run every entry with every bad file; and
``test_every_command_is_listed`` holds the list against the installed console scripts, so
a new command, or a new node of the controller table, is covered when it is added.

Each command runs as ``python -c 'from MODULE import FUNCTION as main; ...'`` with the
arguments, in its own session, with its working directory, ROS_HOME and ROS_LOG_DIR in a
directory of its own, so that every file it writes can be scanned afterwards.
"""

import dataclasses
import os
import signal
import subprocess
import sys

from edob_hydraulics.bag import recording
from edob_hydraulics.core import config, laws, trajectory

PARAMS = 'params file'
STUDY = 'study'
METADATA = 'metadata.yaml'
CSV = 'trajectory CSV'
YAML_KINDS = (PARAMS, STUDY, METADATA)
TIMEOUT = 120.0   # [s] generous: only so that a command that hangs cannot hang the suite
SHORT = '0.01'    # [s] of a run, should a command take its file after all
INPUTS = 'inputs'   # the directory, in a run's directory, of the files given to the command


def _out(work):
    return os.path.join(work, 'out')


@dataclasses.dataclass(frozen=True)
class EntryPoint:
    """
    One command line that reads a file its user names.

    ``arguments(path, work)`` returns the program's arguments for the file ``path``, run in
    the directory ``work`` (it may write more inputs into ``work/inputs``, such as a study
    naming ``path``); ``named(path, work)`` the strings a refusal's line must hold to name
    the file.
    """

    name: str
    program: str      # what its error line starts with
    target: str       # MODULE:FUNCTION of its main
    kind: str         # PARAMS, STUDY, METADATA or CSV
    arguments: object
    starts_node: bool = False
    named: object = None

    @property
    def limit(self):
        """Return the bound of the file's size [bytes]."""
        return {PARAMS: config.MAX_PARAMS_FILE_SIZE, STUDY: config.MAX_PARAMS_FILE_SIZE,
                METADATA: recording.MAX_YAML_SIZE, CSV: trajectory.CSV_LIMIT}[self.kind]

    def command(self, path, work):
        """Return the whole command line that runs this entry point on ``path``."""
        module, _, function = self.target.partition(':')
        code = f'import sys; from {module} import {function} as main; sys.exit(main())'
        return [sys.executable, '-c', code, *self.arguments(path, work)]

    def names(self, path, work):
        """Return the strings that name the file in a refusal's line."""
        return self.named(path, work) if self.named else [path]


def _study_naming(path, work):
    """Write a study whose base.params_file is ``path``; return its arguments to sweep."""
    study = os.path.join(work, INPUTS, 'study.yaml')
    os.makedirs(os.path.dirname(study), exist_ok=True)
    with open(study, 'w', encoding='utf-8') as stream:
        stream.write(f'controllers: [pi]\nbase:\n  duration: {SHORT}\n'
                     f'  params_file: {os.path.abspath(path)}\n')
    return ['sweep', study, '--out', _out(work), '--workers', '0', '--no-progress']


def _bag_holding(path, work, name='metadata.yaml'):
    """
    Make a bag directory whose ``name`` is a copy of ``path``; return the bag.

    For the sidecar of a recorder that was killed (``recording.SIDECAR``), the bag has no
    metadata.yaml and an empty storage file, as such a recorder leaves it.
    """
    bag = os.path.join(work, INPUTS, 'bag')
    os.makedirs(bag, exist_ok=True)
    with open(path, 'rb') as source, open(os.path.join(bag, name), 'wb') as copy:
        copy.write(source.read())
    if name == recording.SIDECAR:
        open(os.path.join(bag, 'bag.mcap'), 'wb').close()
    return bag


def _node(name, target):
    return EntryPoint(f'{name} --params-file', name, target, PARAMS,
                      lambda path, work: ['--ros-args', '--params-file', path],
                      starts_node=True)


SIM = 'edob_hydraulics.cli.sim:main'
RUN_ARGUMENTS = ['--duration', SHORT]

ENTRY_POINTS = (
    EntryPoint('edob-sim run --params', 'edob-sim', SIM, PARAMS,
               lambda path, work: ['run', '--params', path, *RUN_ARGUMENTS,
                                   '--out', _out(work)]),
    EntryPoint('edob-sim reproduce --params', 'edob-sim', SIM, PARAMS,
               lambda path, work: ['reproduce', '--params', path, '--scenario', 'off_slow',
                                   '--figures', 'comparison', *RUN_ARGUMENTS,
                                   '--out', _out(work)]),
    EntryPoint('edob-sim sweep STUDY', 'edob-sim', SIM, STUDY,
               lambda path, work: ['sweep', path, '--out', _out(work), '--workers', '0',
                                   '--no-progress']),
    EntryPoint('edob-sim sweep, base.params_file', 'edob-sim', SIM, PARAMS, _study_naming,
               named=lambda path, work: [os.path.abspath(path),
                                         os.path.join(work, INPUTS, 'study.yaml')]),
    EntryPoint('edob-sim run --set trajectory.csv_file', 'edob-sim', SIM, CSV,
               lambda path, work: ['run', '--set', 'trajectory.kind=csv', '--set',
                                   f'trajectory.csv_file={path}', *RUN_ARGUMENTS,
                                   '--out', _out(work)]),
    EntryPoint('edob-evaluate BAG', 'edob-evaluate', 'edob_hydraulics.cli.evaluate:main',
               METADATA, lambda path, work: [_bag_holding(path, work), '--out', _out(work)],
               named=lambda path, work: [os.path.join(work, INPUTS, 'bag'), 'metadata.yaml']),
    EntryPoint('edob-evaluate BAG, sidecar of an unclosed bag', 'edob-evaluate',
               'edob_hydraulics.cli.evaluate:main', METADATA,
               lambda path, work: [_bag_holding(path, work, recording.SIDECAR), '--out',
                                   _out(work)],
               named=lambda path, work: [os.path.join(work, INPUTS, 'bag'), recording.SIDECAR]),
    EntryPoint('edob-evaluate --params', 'edob-evaluate', 'edob_hydraulics.cli.evaluate:main',
               PARAMS, lambda path, work: [os.path.join(work, 'no_bag'), '--out', _out(work),
                                           '--params', path]),
    EntryPoint('bench_emulator --params', 'bench_emulator',
               'edob_hydraulics.cli.bench_emulator:main', PARAMS,
               lambda path, work: ['--params', path, '--listen', '127.0.0.1:0',
                                   '--bridge', '127.0.0.1:9', '--duration', SHORT]),
    EntryPoint('edob-run --params', 'edob-run', 'edob_hydraulics.cli.run:main', PARAMS,
               lambda path, work: ['--params', path, '--controller', 'pi', *RUN_ARGUMENTS,
                                   '--no-evaluate', '--out', _out(work)],
               starts_node=True),
    _node('plant_sim', 'edob_hydraulics.nodes.plant_sim:main'),
    _node('edob_observer', 'edob_hydraulics.nodes.edob_observer:main'),
    *(_node(node, f'edob_hydraulics.nodes.controller:main_{node}') for node in laws.nodes()),
    _node('bag_recorder', 'edob_hydraulics.nodes.bag_recorder:main'),
    _node('edob_container', 'edob_hydraulics.nodes.container:main'),
    _node('hardware_bridge', 'edob_hydraulics.nodes.hardware_bridge:main'),
)
# Commands that take no file from their user: none so far.
TAKES_NO_FILE = ()


def entry_ids(entries):
    """Return the pytest ids of ``entries``."""
    return [entry.name for entry in entries]


@dataclasses.dataclass(frozen=True)
class Outcome:
    """What a command did: its exit code, what it printed, and every file it wrote."""

    code: int
    stdout: str
    stderr: str
    files: dict   # {path relative to its directory: bytes}

    def lines(self):
        """Return the lines of stderr."""
        return self.stderr.strip().splitlines()


def environment(work, domain=None):
    """Return a command's environment: logs into ``work``, localhost, the ``domain`` given."""
    env = {name: value for name, value in os.environ.items()
           if not name.startswith('ROS_SECURITY')}
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_HOME'] = os.path.join(work, 'ros_home')
    env['ROS_LOG_DIR'] = os.path.join(work, 'ros_log')
    if domain is not None:
        env['ROS_DOMAIN_ID'] = str(domain)
    return env


def _kill_group(process):
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    process.wait(TIMEOUT)


def _written(work):
    """Return ``{relative path: bytes}`` of every file under ``work`` but the inputs."""
    found = {}
    for root, directories, names in os.walk(work):
        directories[:] = [name for name in directories
                          if os.path.join(root, name) != os.path.join(work, INPUTS)]
        for name in names:
            path = os.path.join(root, name)
            if os.path.isfile(path) and not os.path.islink(path):
                with open(path, 'rb') as stream:
                    found[os.path.relpath(path, work)] = stream.read()
    return found


def run(entry, path, work, domain=None, timeout=TIMEOUT, preexec=None):
    """
    Run ``entry`` on the file ``path`` in the directory ``work``; return its Outcome.

    A command still running after ``timeout`` is killed (its whole session) and reported
    with the code None. ``preexec`` runs in the child before the command (a resource bound).
    """
    os.makedirs(work, exist_ok=True)
    process = subprocess.Popen(entry.command(path, work), cwd=work, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, errors='replace',
                               env=environment(work, domain), start_new_session=True,
                               preexec_fn=preexec)
    try:
        stdout, stderr = process.communicate(timeout=timeout)
        code = process.returncode
    except subprocess.TimeoutExpired:
        _kill_group(process)
        stdout, stderr = process.communicate()
        code = None
    finally:
        _kill_group(process)
    return Outcome(code, stdout, stderr, _written(work))
