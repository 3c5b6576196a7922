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

A run returns a RunResult: the bag, and what the verdicts of ``edob-run`` rest on (``judge``):
the far end's figures (bench_emulator's ``--summary-file``: armed samples, deadline misses,
watchdog trips while armed, its own lateness) for *loop valid*, and the samples a bag should
hold with the messages the plant process's bounded publishing queue dropped (the line
``PUBLISHING_QUEUE`` matches in its log; no such line: no queue, nothing dropped) for
*recording complete*.
"""

import contextlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import NamedTuple

from edob_hydraulics.bag import run_info
from edob_hydraulics.core import config, laws, simulation
from edob_hydraulics.core.laws import loop
from edob_hydraulics.errors import EdobError
import yaml

STOP_GRACE = 10.0             # [s] wall time a node gets to exit after SIGINT
LOCKSTEP_WALL_PER_SIM = 30.0  # plant_sim wall-time budget per simulated second (lockstep)
START_BUDGET = 60.0           # [s] plus this for start-up and discovery
POLL_PERIOD = 0.2             # [s]
TOPICS = 'topics'    # edob_container's --loop: every message through ROS ...
DIRECT = 'direct'    # ... or one thread per sample (sequencing/direct.py)
EMULATOR = 'bench_emulator'   # the bench's far end (loop.Plant.far_end)
READY = ': listening on'      # a far end's line once it listens, after its name
EMULATOR_READY = EMULATOR + READY
LOCALHOST = '127.0.0.1'
# The plant process's last word on its bounded publishing queue (the direct loop).
PUBLISHING_QUEUE = re.compile(r'direct loop: (\d+) messages queued for publishing, '
                              r'(\d+) dropped')
LOOP_VALID = 'loop valid'
RECORDING_COMPLETE = 'recording complete'
MAX_SUMMARY_BYTES = 1 << 20   # [bytes] a far end's summary file larger than this is not one


class RunError(EdobError):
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


def processes(controller, composed=False, plant=loop.DEFAULT_PLANT, loop_mode=TOPICS):
    """
    Return ``[(executable, arguments)]`` to start for a run, the plant's process last.

    ``loop_mode`` DIRECT is edob_container's direct loop (so composed too), with the recorder
    in a process of its own: in the loop's process it would share the interpreter's lock
    with the sample thread.
    """
    if loop_mode == DIRECT:
        return [('bag_recorder', []),
                ('edob_container', ['--controller', controller, '--plant', plant,
                                    '--loop', DIRECT])]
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


def write_overlay(path, sections):
    """Write an ``overlay`` as a params file, its keys nested (``nested``)."""
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump({section: {'ros__parameters': nested(body['ros__parameters'])}
                        for section, body in sections.items()}, stream, sort_keys=True)


def nested(flat):
    """
    Return ``{'a.b': v}`` as ``{'a': {'b': v}}``, the form params files write.

    rcl's parser lets a dotted key of a later file lose to the nested form of the same
    parameter in an earlier one (``bridge.target_port`` against params/rig.yaml's
    ``bridge: {target_port: ...}``): the run's own values must be written nested to win.
    """
    result = {}
    for name, value in flat.items():
        *groups, leaf = name.split('.')
        level = result
        for group in groups:
            level = level.setdefault(group, {})
        level[leaf] = value
    return result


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


def emulator_arguments(values, ports, profile=None, summary_file=None):
    """
    Return bench_emulator's arguments: the run's changed parameters, the two ports.

    ``profile``: the plant profile it plays (``--profile``); ``summary_file``: where it
    writes its figures (``--summary-file``). With ``realtime_priority`` on, the emulator runs
    one priority above the loop: it plays a target that is a machine of its own, so its
    lateness must not come from the loop it judges.
    """
    defaults = config.load_parameters()
    values = dict(values)
    if values.get('realtime_priority', 0) > 0:
        values['realtime_priority'] = min(values['realtime_priority'] + 1, 99)
    settings = [f'{name}={_set_text(value)}' for name, value in sorted(values.items())
                if value != defaults[name]]
    arguments = ['--listen', f'{LOCALHOST}:{ports[0]}', '--bridge', f'{LOCALHOST}:{ports[1]}']
    arguments += ['--profile', profile] if profile else []
    arguments += ['--summary-file', summary_file] if summary_file else []
    for setting in settings:
        arguments += ['--set', setting]
    return arguments


def _set_text(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(str(item) for item in value) + ']'
    return str(value)


class RunResult(NamedTuple):
    """
    What one run left: its bag and the figures its verdicts rest on (``judge``).

    Attributes
    ----------
    bag : str
        The bag's directory.
    plant_log : str
        The log of the plant's process (plant_sim, hardware_bridge or edob_container).
    far_end : dict or None
        The far end's figures (bench_emulator's summary file), None for a plant without one.
    expected_samples : int
        The samples the run should have recorded: its duration over the sample time.
    queue : tuple of int or None
        ``(queued, dropped)`` of the plant process's bounded publishing queue, None
        without one.

    """

    bag: str
    plant_log: str
    far_end: dict
    expected_samples: int
    queue: tuple


def run_controller(values, controller, duration, clock_mode, storage, directory, env,
                   params=None, composed=False, plant=loop.DEFAULT_PLANT, profile=None,
                   loop_mode=TOPICS):
    """
    Run one controller through the nodes; return its RunResult.

    ``plant``: a plant of the loop description: 'sim' (plant_sim) or 'bench'
    (hardware_bridge against a bench_emulator, its far end). ``profile``: the plant profile
    ``values`` were loaded with, for the far end to play too (bench_emulator ``--profile``);
    the nodes get its values through the run's params file.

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
    write_overlay(run_params, overlay(values, controller, duration, bag, storage, plant, ports))
    given = [params] if isinstance(params, str) else list(params or ())
    params_files = [config.default_params_file()] + given + [run_params]
    *others, (last, arguments) = processes(controller, composed, plant, loop_mode)
    summary = os.path.join(logs, f'{entry.far_end}.json') if entry.far_end else None
    started = []
    try:
        if entry.far_end:   # first: the plant's link needs it up
            with interrupts_deferred():   # a Ctrl-C never falls between start and record
                started.append(NodeProcess(
                    entry.far_end, [], logs, env,
                    emulator_arguments(values, ports, profile, summary), ros=False))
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
    plant_log = os.path.join(logs, f'{last}.log')
    return RunResult(bag=bag, plant_log=plant_log,
                     far_end=far_end_figures(summary, entry.far_end) if summary else None,
                     expected_samples=int(round(duration / values['sample_time'])),
                     queue=publishing_queue(plant_log))


def far_end_figures(path, name=EMULATOR):
    """
    Return the figures a far end wrote into ``path`` (JSON), or why there are none.

    A missing, oversized or unreadable file, or one that is not a JSON object, gives
    ``{'finished': False, 'valid': False, 'why': ...}``, never quoting the file.
    """
    def missing(why):
        return {'finished': False, 'valid': False, 'why': f'{name} {why} ({path})'}
    try:
        if os.path.getsize(path) > MAX_SUMMARY_BYTES:
            return missing('wrote a summary file too large to be its own')
        with open(path, encoding='utf-8') as stream:
            figures = json.load(stream)
    except FileNotFoundError:
        return missing('wrote no summary file')
    except (OSError, UnicodeDecodeError, ValueError):
        return missing('wrote a summary file that cannot be read as JSON')
    return figures if isinstance(figures, dict) else missing('wrote a summary that is no '
                                                             'JSON object')


def publishing_queue(log_path):
    """
    Return ``(queued, dropped)`` of the last PUBLISHING_QUEUE line in a log, or None.

    None: no such line (a loop without a publishing queue drops nothing), or no log.
    """
    found = None
    try:
        with open(log_path, encoding='utf-8', errors='replace') as stream:
            for line in stream:
                match = PUBLISHING_QUEUE.search(line)
                found = (int(match[1]), int(match[2])) if match else found
    except OSError:
        return None
    return found


class Verdict(NamedTuple):
    """
    One verdict of a run: its name, whether it holds, and the figure it rests on.

    ``passed`` is None where the verdict is not judged (a loop without a far end).
    """

    name: str
    passed: bool
    figure: str

    def text(self):
        """Return ``NAME: yes|NO|not judged: FIGURE`` (the line edob-run prints)."""
        word = 'not judged' if self.passed is None else 'yes' if self.passed else 'NO'
        return f'{self.name}: {word}: {self.figure}'


def _count(figures, key):
    """Return ``figures[key]`` as a count (0 where absent or not a whole number)."""
    value = figures.get(key)
    return value if isinstance(value, int) and not isinstance(value, bool) else 0


def _percent(part, whole):
    return f'{part / whole * 100:.3f} %' if whole else 'no samples'


def loop_verdict(figures, bound):
    """
    Return the *loop valid* Verdict of a far end's figures (None: no far end, not judged).

    Valid: the far end finished and says its own timing was valid (the emulator late
    itself in at most 0.1 % of its armed samples), the valve was armed, no watchdog trip
    while armed, and the deadline misses at most ``bound`` (a fraction) of the armed
    samples. The figure names each failure, or the figures when it holds.
    """
    if figures is None:
        return Verdict(LOOP_VALID, None, 'no far end to judge it (plant_sim keeps its own '
                                         'clock; its deadline misses are in its log)')
    if figures.get('finished') is not True:
        return Verdict(LOOP_VALID, False, str(figures.get('why') or 'the far end did not '
                                              'finish'))
    armed = _count(figures, 'armed_samples')
    misses = _count(figures, 'deadline_misses')
    trips = _count(figures, 'watchdog_trips_armed')
    misses_text = (f'deadline misses {misses} of {armed} armed samples '
                   f'({_percent(misses, armed)}, bound {bound * 100:g} %)')
    failures = []
    if not armed:
        failures.append('the valve was never armed')
    if trips:
        failures.append(f'{trips} watchdog trip{"s" if trips > 1 else ""} while armed')
    if armed and misses > bound * armed:
        failures.append(misses_text)
    if figures.get('valid') is not True:
        failures.append(str(figures.get('why') or 'the far end says the run is not valid'))
    if failures:
        return Verdict(LOOP_VALID, False, '; '.join(failures))
    return Verdict(LOOP_VALID, True, f'{misses_text}, no watchdog trip while armed, '
                                     f'{figures.get("why")}')


def recording_verdict(expected, recorded, queue):
    """
    Return the *recording complete* Verdict.

    ``expected``: the samples of the run's duration; ``recorded``: the samples in the bag
    (the evaluation's count); ``queue``: ``(queued, dropped)`` of the plant process's
    publishing queue, None without one. Complete: none missing, none dropped.
    """
    missing = max(0, expected - recorded)
    queued, dropped = queue if queue is not None else (None, 0)
    queue_text = (f'{dropped} of {queued} messages dropped by the publishing queue'
                  if queue is not None else 'no publishing queue (nothing dropped)')
    return Verdict(RECORDING_COMPLETE, missing == 0 and dropped == 0,
                   f'{missing} of {expected} samples missing from the bag, {queue_text}')


def judge(result, recorded, bound):
    """
    Return the ``(loop valid, recording complete)`` Verdicts of a RunResult.

    ``recorded``: the samples in its bag (None: not read, the recording not judged);
    ``bound``: the largest fraction of deadline misses of a valid loop
    (``verdict.deadline_miss_bound``).
    """
    loop_valid = loop_verdict(result.far_end, bound)
    if recorded is None:
        return loop_valid, Verdict(RECORDING_COMPLETE, None, 'the bag was not evaluated')
    return loop_valid, recording_verdict(result.expected_samples, recorded, result.queue)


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
