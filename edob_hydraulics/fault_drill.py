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
Fault drills: kill, freeze or restart a node of the running realtime loop, and time the rest.

A drill starts the loop as separate processes in realtime (bag_recorder, edob_observer, the
controller, plant_sim; each in its own process group, as ``edob-run`` does), lets it run,
injects one fault and reads the nodes' logs for what they did about it. Each log line of
rclpy carries its wall-clock stamp, so the time from the fault to the line that ends it
(the plant closing the valve, the controller commanding zero, the loop starting over) is
read off the logs of one run, on one clock.

``tools/fault_drill.py`` runs every fault of FAULTS and prints the table that docs/SAFETY.md
quotes; the tests run a few of them for their outcome (never their times).
"""

import dataclasses
import os
import re
import signal
import time

from edob_hydraulics import node_runs
from edob_hydraulics.core import config, laws, simulation
import yaml

LOG_LINE = re.compile(r'^\[(?P<severity>[A-Z]+)\] \[(?P<stamp>\d+\.\d+)\] '
                      r'\[(?P<name>[^\]]+)\]: (?P<message>.*)$')
LOOP_RUNS = 'sample 0 sent, the loop runs'
VALVE_SAFE = 'valve at its safe value 0 V'
VALVE_RESUMED = 'valve commands resumed'
ZERO_COMMAND = 'zero valve command'
RESTARTED = 'plant restart at sample 0'
SETTLE = 2.0          # [s] of running loop before a fault
WAIT = 20.0           # [s] at most for the line that ends a fault
START_TIMEOUT = 120.0  # [s] at most for the loop to start (numba loads, discovery)


@dataclasses.dataclass(frozen=True)
class Fault:
    """
    One fault: what is done to which node, and which log line ends it.

    Attributes
    ----------
    name : str
        Short name.
    node : str
        The node's executable (``controller``: the controller of the run).
    action : str
        ``kill`` (SIGKILL), ``stop`` (SIGSTOP, then SIGCONT) or ``restart`` (SIGKILL, then
        the same node started again).
    watch : str
        Whose log holds the line that ends the fault.
    line : str
        The text of that line.

    """

    name: str
    node: str
    action: str
    watch: str
    line: str


FAULTS = (
    Fault('kill controller', 'controller', 'kill', 'plant_sim', VALVE_SAFE),
    Fault('freeze controller', 'controller', 'stop', 'plant_sim', VALVE_SAFE),
    Fault('restart controller', 'controller', 'restart', 'plant_sim', VALVE_SAFE),
    Fault('kill observer', 'edob_observer', 'kill', 'plant_sim', VALVE_SAFE),
    Fault('freeze observer', 'edob_observer', 'stop', 'plant_sim', VALVE_SAFE),
    Fault('restart observer', 'edob_observer', 'restart', 'plant_sim', VALVE_SAFE),
    Fault('kill plant', 'plant_sim', 'kill', 'controller', ZERO_COMMAND),
    Fault('freeze plant', 'plant_sim', 'stop', 'controller', ZERO_COMMAND),
    Fault('restart plant', 'plant_sim', 'restart', 'controller', ZERO_COMMAND),
    Fault('kill recorder', 'bag_recorder', 'kill', 'plant_sim', VALVE_SAFE),   # must not come
)
RECORDER_WAIT = 3.0   # [s] the loop must drive on after the recorder died


@dataclasses.dataclass
class Outcome:
    """
    What a drill found.

    Attributes
    ----------
    fault : Fault
        The fault.
    seconds : float or None
        [s] from the fault to the line that ends it (None: it never came within WAIT).
    resumed_seconds : float or None
        ``stop``: [s] from SIGCONT to the loop driving again (the plant's resume line);
        ``restart``: from the new process's first log line (its first sample, for the
        plant) to the loop driving again (the controller's restart, for the plant).
    note : str
        What else was seen.

    """

    fault: Fault
    seconds: object = None
    resumed_seconds: object = None
    note: str = ''


def log_lines(path):
    """Return ``[(stamp, severity, name, message)]`` of an rclpy console log file."""
    try:
        with open(path, encoding='utf-8', errors='replace') as stream:
            text = stream.read()
    except OSError:
        return []
    found = []
    for line in text.splitlines():
        match = LOG_LINE.match(line)
        if match:
            found.append((float(match['stamp']), match['severity'], match['name'],
                          match['message']))
    return found


class Loop:
    """
    The realtime loop as processes (module docstring).

    Parameters
    ----------
    directory : str
        Where the logs, the params overlay and the bag go.
    env : dict
        The nodes' environment (its own ROS_DOMAIN_ID).
    controller : str
        A controller of the table.

    """

    def __init__(self, directory, env, controller='edobnc'):
        self.directory = directory
        self.env = env
        self.controller = controller
        self.node = laws.controller(controller).node
        self.logs = os.path.join(directory, 'logs')
        os.makedirs(self.logs, exist_ok=True)
        self.bag = os.path.join(directory, f'{controller}_bag')
        values = simulation.configure(
            config.load_parameters(overrides={'clock_mode': 'realtime'}), controller)
        overlay = node_runs.overlay(values, controller, 0.0, self.bag, 'mcap')
        self.params = os.path.join(directory, 'run_params.yaml')
        with open(self.params, 'w', encoding='utf-8') as stream:
            yaml.safe_dump(overlay, stream, sort_keys=True)
        self.processes = {}
        self.generation = {}

    def name(self, node):
        """Return the executable of ``node`` (``controller``: this run's)."""
        return self.node if node == 'controller' else node

    def start_node(self, node):
        """Start ``node`` in its own process group (a restart logs to a new file)."""
        name = self.name(node)
        self.generation[name] = self.generation.get(name, 0) + 1
        logs = self.logs if self.generation[name] == 1 else os.path.join(
            self.logs, f'run{self.generation[name]}')
        os.makedirs(logs, exist_ok=True)
        self.processes[name] = node_runs.NodeProcess(
            name, [config.default_params_file(), self.params], logs, self.env)
        return self.processes[name]

    def start(self):
        """Start every node, the plant last; return once the loop has run SETTLE seconds."""
        for name, _ in node_runs.processes(self.controller):
            self.start_node(name)
        stamp = self.wait_for('plant_sim', LOOP_RUNS, 0.0, START_TIMEOUT)
        if stamp is None:
            raise node_runs.RunError(f'the loop did not start; see {self.logs}')
        time.sleep(SETTLE)

    def lines(self, node):
        """Return the log lines of the current process of ``node``."""
        return log_lines(self.processes[self.name(node)].log_path)

    def wait_for(self, node, text, after, timeout=WAIT):
        """Return the stamp of the first line of ``node`` holding ``text`` after ``after``."""
        deadline = time.monotonic() + timeout
        while True:
            for stamp, _, _, message in self.lines(node):
                if stamp > after and text in message:
                    return stamp
            if time.monotonic() > deadline:
                return None
            time.sleep(0.05)

    def signal(self, node, number):
        """Send ``number`` to the process group of ``node``; return the wall time."""
        process = self.processes[self.name(node)].process
        now = time.time()
        os.killpg(process.pid, number)
        return now

    def stop(self):
        """End every process group (SIGCONT first: a stopped process cannot take SIGINT)."""
        for process in self.processes.values():
            if process.poll() is None:
                try:
                    os.killpg(process.process.pid, signal.SIGCONT)
                except ProcessLookupError:
                    pass
        codes = {}
        for name, process in reversed(list(self.processes.items())):
            codes[name] = process.stop()
        return codes


def drill(fault, directory, env, controller='edobnc'):
    """Run one fault against a fresh loop; return its Outcome."""
    loop = Loop(directory, env, controller)
    try:
        loop.start()
        return _inject(loop, fault)
    finally:
        loop.stop()


def _inject(loop, fault):
    outcome = Outcome(fault)
    wait = RECORDER_WAIT if fault.node == 'bag_recorder' else WAIT
    if fault.action == 'stop':
        started = loop.signal(fault.node, signal.SIGSTOP)
        outcome.seconds = _since(loop.wait_for(fault.watch, fault.line, started), started)
        time.sleep(1.0)
        resumed = loop.signal(fault.node, signal.SIGCONT)
        outcome.resumed_seconds = _since(loop.wait_for('plant_sim', VALVE_RESUMED, resumed),
                                         resumed)
        return outcome
    killed = loop.signal(fault.node, signal.SIGKILL)
    loop.processes[loop.name(fault.node)].stop()
    if fault.action == 'restart':
        loop.start_node(fault.node)
    outcome.seconds = _since(loop.wait_for(fault.watch, fault.line, killed, wait), killed)
    if fault.action == 'restart':
        # From the new process's first word on: the loop must pick it up at once.
        if fault.node == 'plant_sim':
            begun = loop.wait_for('plant_sim', LOOP_RUNS, killed, START_TIMEOUT)
            back = loop.wait_for('controller', RESTARTED, killed, START_TIMEOUT)
        else:
            begun = loop.wait_for(fault.node, 'ready (', killed, START_TIMEOUT)
            back = loop.wait_for('plant_sim', VALVE_RESUMED, killed, START_TIMEOUT)
        outcome.resumed_seconds = None if None in (begun, back) else back - begun
    if fault.node == 'bag_recorder':
        outcome.note = _recorder_note(loop, killed)
    return outcome


def _since(stamp, start):
    return None if stamp is None else stamp - start


def _recorder_note(loop, killed):
    """Say what the killed recorder left: the samples it kept and the last second lost."""
    from edob_hydraulics import evaluation
    from edob_hydraulics.bag.errors import BagError
    try:
        recording = evaluation.read_bag(loop.bag, evaluation.default_options())
    except BagError as error:
        return f'bag unreadable: {error}'
    measurement = recording.topics.get('measurement')
    if measurement is None or not measurement.stamp_ns.size:
        return 'bag holds no measurement'
    last = measurement.stamp_ns[-1] / 1e9
    return (f'bag readable: {measurement.stamp_ns.size} samples, the last '
            f'{killed - last:.3f} s before the kill lost')
