"""
Runs of a scenario through the ROS nodes as separate processes: start, watch, stop, record.

For scripted comparisons (``edob-run``); ``ros2 launch edob_hydraulics edob_sim.launch.py``
starts the same nodes.

For a controller it starts, each in its own process and process group, with the installed
params file plus a per-run overlay params file (a later ``--params-file`` wins; a
node-specific section of the first file would beat ``-p``): bag_recorder, edob_observer
(controllers that run with it), the controller node, and plant_sim last. Composed, they
run in one process instead (edob_container).
plant_sim stops by itself after the duration; the others are then stopped with SIGINT to
their process group (SIGKILL to the group if one does not end in time: ``ros2 run`` and
wrappers do not pass signals on), so no node outlives a run.
"""

import os
import shutil
import signal
import subprocess
import sys
import time

from edob_hydraulics.bag import run_info
from edob_hydraulics.core import config, laws, simulation
import yaml

STOP_GRACE = 10.0             # [s] wall time a node gets to exit after SIGINT
LOCKSTEP_WALL_PER_SIM = 30.0  # plant_sim wall-time budget per simulated second (lockstep)
START_BUDGET = 60.0           # [s] plus this for start-up and discovery
POLL_PERIOD = 0.2             # [s]


class RunError(Exception):
    """A run cannot be done; the message says why in one line."""


def executable(name):
    """Return the path of an installed node executable."""
    beside = os.path.join(os.path.dirname(sys.executable), name)
    found = beside if os.access(beside, os.X_OK) else shutil.which(name)
    if not found:
        raise RunError(f'executable {name} not found (is the package installed?)')
    return found


def node_names(controller):
    """Return the nodes a run of ``controller`` has, plant_sim last."""
    entry = laws.controller(controller)
    names = ['bag_recorder'] + (['edob_observer'] if entry.observer is not None else [])
    return names + [entry.node, 'plant_sim']


def processes(controller, composed=False):
    """Return ``[(executable, arguments)]`` to start for a run, the plant's process last."""
    if composed:   # the recorder too: drained by a timer, it adds no callback per message
        return [('edob_container', ['--controller', controller, '--recorder'])]
    return [(name, []) for name in node_names(controller)]


def overlay(values, controller, duration, bag, storage):
    """
    Return the per-run params file content: every value that differs from the defaults.

    Each parameter goes into the section the schema gives it (``/**`` or its node's); the
    recorder's bag gets the run's description (bag.run_info) as its custom_data.
    """
    schema = config.load_schema()
    defaults = config.load_parameters()
    changed = {name: value for name, value in values.items() if value != defaults[name]}
    changed['run_duration'] = float(duration)
    changed['start_subscribers'] = len(node_names(controller)) - 1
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
    """One node in its own process group, logging to a file."""

    def __init__(self, name, params_files, logs, env, arguments=()):
        command = [executable(name), *arguments, '--ros-args']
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


def run_controller(values, controller, duration, clock_mode, storage, directory, env,
                   params=None, composed=False):
    """
    Run one controller through the nodes; return the bag path.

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
    with open(run_params, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(overlay(values, controller, duration, bag, storage), stream,
                       sort_keys=True)
    params_files = [config.default_params_file()] + ([params] if params else []) + [run_params]
    *others, (last, arguments) = processes(controller, composed)
    started = []
    try:
        for name, extra in others:
            started.append(NodeProcess(name, params_files, logs, env, extra))
        plant = NodeProcess(last, params_files, logs, env, arguments)
        started.append(plant)
        _wait_for_plant(plant, started[:-1], duration, clock_mode, logs)
    finally:
        codes = {process.name: process.stop() for process in reversed(started)}
    if codes.get(last) != 0:
        raise RunError(f'{last} failed (exit code {codes.get(last)}); see {logs}/{last}.log')
    if not os.path.isfile(os.path.join(bag, 'metadata.yaml')):
        raise RunError(f'the recorder wrote no complete bag; see {logs}/bag_recorder.log')
    return bag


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
