"""
Runs of a scenario through the ROS nodes as separate processes: start, watch, stop, record.

For scripted comparisons (``edob-run``); ``ros2 launch edob_hydraulics edob_sim.launch.py``
starts the same nodes.

For a controller it starts, each in its own process and process group, with the installed
params file plus a per-run overlay params file (a later ``--params-file`` wins; a
node-specific section of the first file would beat ``-p``): bag_recorder, edob_observer
(controllers that run with it), the controller node, and plant_sim last (the loop
description, core/laws/loop.py). Composed, they run in one process instead
(edob_container).
On the bench (``plant='bench'``) the plant is hardware_bridge, against a bench_emulator
process started first (a plain process playing the rig's target over UDP on free local
ports): the bridge configures and activates by itself once the loop subscribes
(``bridge.autostart``), the run starts at its sample 0, and it ends after the duration.
plant_sim (or the bridge) stops by itself after the duration; the others (the emulator last)
are then stopped with SIGINT to their process group (SIGKILL to the group if one does not
end in time: ``ros2 run`` and wrappers do not pass signals on), so no node outlives a run.
"""

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

from edob_hydraulics.bag import run_info
from edob_hydraulics.core import config, laws, simulation
from edob_hydraulics.core.laws import loop
import yaml

STOP_GRACE = 10.0             # [s] wall time a node gets to exit after SIGINT
LOCKSTEP_WALL_PER_SIM = 30.0  # plant_sim wall-time budget per simulated second (lockstep)
START_BUDGET = 60.0           # [s] plus this for start-up and discovery
POLL_PERIOD = 0.2             # [s]
EMULATOR = 'bench_emulator'   # the bench's far end (loop.Plant.far_end)
READY = ': listening on'      # a far end's line once it listens, after its name
EMULATOR_READY = EMULATOR + READY
LOCALHOST = '127.0.0.1'


class RunError(Exception):
    """A run cannot be done; the message says why in one line."""


def executable(name):
    """Return the path of an installed node executable."""
    beside = os.path.join(os.path.dirname(sys.executable), name)
    found = beside if os.access(beside, os.X_OK) else shutil.which(name)
    if not found:
        raise RunError(f'executable {name} not found (is the package installed?)')
    return found


def node_names(controller, plant=loop.DEFAULT_PLANT):
    """Return the nodes of a run of ``controller`` (loop.loop, with the recorder), plant last."""
    return [node.node for node in loop.loop(laws.controller(controller), plant, recorder=True)]


def processes(controller, composed=False, plant=loop.DEFAULT_PLANT):
    """Return ``[(executable, arguments)]`` to start for a run, the plant's process last."""
    if composed:   # the recorder too: drained by a timer, it adds no callback per message
        return [('edob_container', ['--controller', controller, '--recorder',
                                    '--plant', plant])]
    return [(name, []) for name in node_names(controller, plant)]


def free_udp_ports(count):
    """Return ``count`` UDP ports of localhost free just now (the bench's, for one run)."""
    sockets = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(count)]
    try:
        for each in sockets:
            each.bind((LOCALHOST, 0))
        return [each.getsockname()[1] for each in sockets]
    finally:
        for each in sockets:
            each.close()


def overlay(values, controller, duration, bag, storage, plant=loop.DEFAULT_PLANT, ports=None):
    """
    Return the per-run params file content: every value that differs from the defaults.

    Each parameter goes into the section the schema gives it (``/**`` or its node's); the
    recorder's bag gets the run's description (bag.run_info) as its custom_data. The plant
    gets the run's duration and the count of the other nodes to wait for, a lifecycle plant
    its autostart, and a plant with a far end ``ports``, the far end's and its own UDP ports
    (loop.Plant: their parameter names).
    """
    schema = config.load_schema()
    defaults = config.load_parameters()
    changed = {name: value for name, value in values.items() if value != defaults[name]}
    entry = loop.plant(plant)
    changed[entry.duration_parameter] = float(duration)
    changed[entry.subscribers_parameter] = len(node_names(controller, plant)) - 1
    if entry.autostart_parameter is not None:
        changed[entry.autostart_parameter] = True
    if entry.port_parameters:
        changed.update(zip(entry.port_parameters, ports))
    sections = {}
    for name, value in sorted(changed.items()):
        section = schema[name].section
        section = config.SHARED_SECTION if section == 'shared' else section
        value = list(value) if isinstance(value, tuple) else value
        sections.setdefault(section, {})[name] = value
    custom = run_info.to_custom_data(simulation.run_info(values, controller))
    sections.setdefault('bag_recorder', {}).update({
        'bag.output': bag, 'bag.storage': storage,
        'bag.custom_data': [f'{key}={text}' for key, text in custom.items()]})
    return {section: {'ros__parameters': body} for section, body in sections.items()}


def environment(domain_id=None):
    """Return the nodes' environment: own domain if given, localhost-only discovery."""
    result = dict(os.environ)
    if domain_id is not None:
        result['ROS_DOMAIN_ID'] = str(domain_id)
    result.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return result


class NodeProcess:
    """One node (or, with ``ros=False``, a plain process) in its own process group."""

    def __init__(self, name, params_files, logs, env, arguments=(), ros=True):
        command = [executable(name), *arguments]
        if ros:
            command.append('--ros-args')
            for path in params_files:
                command += ['--params-file', path]
        self.name = name
        self.log_path = os.path.join(logs, f'{name}.log')
        self.log = open(self.log_path, 'w', encoding='utf-8')
        self.process = subprocess.Popen(command, stdout=self.log, stderr=subprocess.STDOUT,
                                        env=env, start_new_session=True)

    def poll(self):
        """Return the exit code, None while running."""
        return self.process.poll()

    def wait_for_line(self, text, timeout):
        """Wait until the log has a line starting with ``text``; raise RunError otherwise."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with open(self.log_path, encoding='utf-8', errors='replace') as stream:
                if any(line.startswith(text) for line in stream):
                    return
            if self.poll() is not None:
                raise RunError(f'{self.name} exited (code {self.poll()}); see {self.log_path}')
            time.sleep(POLL_PERIOD / 4)
        raise RunError(f'{self.name} not ready within {timeout:g} s; see {self.log_path}')

    def stop(self, grace=STOP_GRACE):
        """End the process group: SIGINT, then SIGKILL after ``grace``; return the code."""
        try:
            if self.process.poll() is None:
                _signal_group(self.process.pid, signal.SIGINT)
                try:
                    self.process.wait(grace)
                except subprocess.TimeoutExpired:
                    pass
            # Whatever is left of the group (a child of a wrapper) goes too.
            _signal_group(self.process.pid, signal.SIGKILL)
            self.process.wait()
        finally:
            self.log.close()
        return self.process.returncode


def _signal_group(pgid, number):
    try:
        os.killpg(pgid, number)
    except ProcessLookupError:
        pass


def emulator_arguments(values, ports):
    """Return bench_emulator's arguments: the run's changed parameters, the two ports."""
    defaults = config.load_parameters()
    settings = [f'{name}={_set_text(value)}' for name, value in sorted(values.items())
                if value != defaults[name]]
    arguments = ['--listen', f'{LOCALHOST}:{ports[0]}', '--bridge', f'{LOCALHOST}:{ports[1]}']
    for setting in settings:
        arguments += ['--set', setting]
    return arguments


def _set_text(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(str(item) for item in value) + ']'
    return str(value)


def run_controller(values, controller, duration, clock_mode, storage, directory, env,
                   params=None, composed=False, plant=loop.DEFAULT_PLANT):
    """
    Run one controller through the nodes; return the bag path.

    ``plant``: a plant of the loop description: 'sim' (plant_sim) or 'bench'
    (hardware_bridge against a bench_emulator, its far end).

    Raises
    ------
    RunError
        A node ended early, the plant did not finish in time or failed, or no bag was
        written; the message names the log to read.

    """
    values = simulation.configure(values, controller)
    logs = os.path.join(directory, 'logs')
    os.makedirs(logs, exist_ok=True)
    bag = os.path.join(directory, f'{controller}_bag')  # its name names its evaluation
    run_params = os.path.join(directory, 'run_params.yaml')
    entry = loop.plant(plant)
    ports = free_udp_ports(len(entry.port_parameters)) if entry.far_end else None
    with open(run_params, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(overlay(values, controller, duration, bag, storage, plant, ports), stream,
                       sort_keys=True)
    params_files = [config.default_params_file()] + ([params] if params else []) + [run_params]
    *others, (last, arguments) = processes(controller, composed, plant)
    started = []
    try:
        if entry.far_end:   # first: the plant's link needs it up
            with interrupts_deferred():   # a Ctrl-C never falls between start and record
                started.append(NodeProcess(entry.far_end, [], logs, env,
                                           emulator_arguments(values, ports), ros=False))
            started[-1].wait_for_line(entry.far_end + READY, START_BUDGET)
        for name, extra in others:
            with interrupts_deferred():
                started.append(NodeProcess(name, params_files, logs, env, extra))
        with interrupts_deferred():
            started.append(NodeProcess(last, params_files, logs, env, arguments))
        _wait_for_plant(started[-1], started[:-1], duration, clock_mode, logs)
    finally:
        with interrupts_deferred():   # a second Ctrl-C must not cut the stop short
            codes = {process.name: process.stop() for process in reversed(started)}
    if codes.get(last) != 0:
        raise RunError(f'{last} failed (exit code {codes.get(last)}); see {logs}/{last}.log')
    if not os.path.isfile(os.path.join(bag, 'metadata.yaml')):
        raise RunError(f'the recorder wrote no complete bag; see {logs}/bag_recorder.log')
    return bag


@contextlib.contextmanager
def interrupts_deferred():
    """
    Hold Ctrl-C (SIGINT) for the block and raise it as KeyboardInterrupt at its end.

    So that a process started is always one this run ends, and a second Ctrl-C (a user
    pressing it twice) never leaves a node running or a bag open: the stop goes to its end.
    Off the main thread, where no signal handler can be set, it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda number, frame: caught.append(number))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


def _wait_for_plant(plant, others, duration, clock_mode, logs):
    budget = START_BUDGET + duration * (LOCKSTEP_WALL_PER_SIM if clock_mode == 'lockstep'
                                        else 1.0)
    started = time.monotonic()
    while plant.poll() is None:
        dead = [process for process in others if process.poll() is not None]
        if dead:
            raise RunError(f'{dead[0].name} exited early (code {dead[0].poll()}); see {logs}')
        if time.monotonic() - started > budget:
            raise RunError(f'{plant.name} did not finish within {budget:.0f} s; see {logs}')
        time.sleep(POLL_PERIOD)
