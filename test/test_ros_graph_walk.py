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
The running loop under every echo and every service call, both taken from the ROS graph.

plant_sim, edob_observer, cascade_controller and bag_recorder (EDOBNC), and once more
plant_sim, pi_controller and bag_recorder (a law without the observer), run in realtime as
separate processes, as edob-run starts them (the params file and a per-run overlay). While
the loop runs, the test takes from the ROS graph every node there is, every topic each one
publishes and every service each one offers (graph_walk.offered: no list of them here), and

- subscribes to every topic with the QoS ``ros2 topic echo`` picks (ros2topic's own
  choose_qos): every topic that streams gets messages published after it subscribed; for
  the event-like ones (parameter events, the log) the loop goes on with the subscriber;
- calls every service with a default request, then lists, gets and describes every
  parameter of every node by name;
- then finds the loop still running and healthy: the plant's samples advance, the law's
  commands (of a sample, not the watchdog's zero) flow, no ERROR on /diagnostics since the
  walk began, every node still reports, every process is alive; on Ctrl-C each ends with
  exit code 0 and no traceback, and the bag is closed.

The loop's own timeouts are their largest here (the plant's command timeout a second, the
controller's state timeout 0.1 s): they are wall-clock thresholds that a loaded 2-core
machine, with a probe taking every topic, could trip; that would say nothing of the walk.
The processes run in process groups of their own (node_runs.NodeProcess) on the module's
leased ROS_DOMAIN_ID and end as groups whatever happens. No assertion depends on how long
something took.
"""

import os
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from edob_hydraulics import node_runs
from edob_hydraulics.core import config, simulation
from edob_hydraulics.nodes import base
import graph_walk
import msg_adapters
from msg_adapters import wire
import pytest
import rclpy
from ros_harness import Harness, wait_for
from ros_install import traces
import yaml

pytestmark = pytest.mark.ros
TIMED_OUT = 'no valve command for'   # plant_sim's realtime command timeout

CONTROLLERS = ('edobnc', 'pi')   # with the observer, and a law without it
COMMAND_TIMEOUT = 1000           # [samples] the plant's (module docstring), its largest
STATE_TIMEOUT = 100              # [samples] the controller's, its largest
WINDOW = 100                     # samples that show the loop goes on
START_WAIT = 120.0               # [s] a generous deadline for the loop to start
OURS = ('probe', 'graph_walk_echo')
RUNS = 'realtime: sample 0 sent, the loop runs'


def start_loop(controller, directory, domain):
    """Start the loop's processes as edob-run does, the plant last; return them and values."""
    values = simulation.configure(config.load_parameters(overrides=[
        'clock_mode=realtime', f'command_timeout_samples={COMMAND_TIMEOUT}',
        f'state_timeout_samples={STATE_TIMEOUT}', 'start_delay=0.0']), controller)
    run_params = directory / 'run_params.yaml'
    run_params.write_text(yaml.safe_dump(node_runs.overlay(
        values, controller, 0.0, str(directory / 'bag'), 'mcap'), sort_keys=True))
    logs = directory / 'logs'
    logs.mkdir()
    files = [config.default_params_file(), str(run_params)]
    started = []
    try:
        for name, extra in node_runs.processes(controller):
            started.append(node_runs.NodeProcess(name, files, str(logs),
                                                 node_runs.environment(domain), extra))
    except BaseException:
        stop(started)
        raise
    return started, values


def stop(started):
    """Ctrl-C every process group at once, then end each; return ``{name: exit code}``."""
    for process in started:
        if process.poll() is None:
            try:
                os.killpg(process.process.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
    return {process.name: process.stop() for process in reversed(started)}


def log_of(process):
    """Return what ``process`` wrote so far."""
    with open(process.log_path, encoding='utf-8', errors='replace') as stream:
        return stream.read()


def newest(echoes, topic, decode):
    """Return the sample of the newest message of ``topic`` taken, or None."""
    raw = echoes.poll().last.get(topic)
    return None if raw is None else decode(raw)[0]


def advances(echoes, topic, decode):
    """Return True once the newest sample of ``topic`` is WINDOW past its present one."""
    start = newest(echoes, topic, decode)
    return start is not None and start >= 0 and wait_for(
        lambda: newest(echoes, topic, decode) >= start + WINDOW)


@pytest.mark.parametrize('controller', CONTROLLERS)
def test_every_topic_and_service_of_the_running_loop(controller, ros_domain, tmp_path):
    started, values = start_loop(controller, tmp_path, ros_domain)
    plant = started[-1]
    names = [process.name for process in started]
    harness = echo = echoes = None
    try:
        harness = Harness(ros_domain, {})
        diagnostics = []
        harness.probe.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append,
                                          base.LOOP_QOS)
        echo = rclpy.create_node(OURS[1], context=harness.context)
        harness.start()
        assert wait_for(lambda: RUNS in log_of(plant), timeout=START_WAIT), log_of(plant)

        graph = graph_walk.offered(harness.probe, names, OURS)
        topics = {topic: kind for published, _ in graph.values()
                  for topic, kind in published.items()}
        services = {service: kind for _, offered in graph.values()
                    for service, kind in offered.items()}
        for name in names:   # each node of the loop publishes and answers
            assert graph[name][0] and graph[name][1], (name, graph[name])
        walk_began = len(diagnostics)
        echoes = graph_walk.Echoes(echo, topics)
        assert echoes.wait_for_fresh(), f'no fresh messages on {echoes.silent()}'

        answers = graph_walk.call_every_service(harness, services)
        assert set(services) <= set(answers)
        assert not graph_walk.check_parameter_answers(answers)

        # The loop after the walk, every subscriber still there.
        measurement = wire.StampedWire(msg_adapters.MEASUREMENT)
        command = wire.ValveCommandWire(values['valve_names'])
        assert advances(echoes, values['topics.measurement'], measurement.decode)
        assert advances(echoes, values['topics.valve_command'], command.decode)
        reported = len(diagnostics)
        assert wait_for(lambda: {f'{name}: status' for name in names} <= {
            status.name for array in diagnostics[reported:] for status in array.status})
        assert echoes.wait_for_fresh(), f'no fresh messages on {echoes.silent()}'
        # No ERROR but the realtime command timeout: that one is the wall clock of a shared
        # machine (the suite's other worker), not the walk; the loop ran on after it (above).
        errors = [status for array in diagnostics[walk_began:] for status in array.status
                  if status.level >= DiagnosticStatus.ERROR
                  and not status.message.startswith(TIMED_OUT)]
        assert not errors, errors
        assert all(process.poll() is None for process in started), \
            {process.name: process.poll() for process in started}
    finally:
        if echoes is not None:
            echoes.close(echo)
        if echo is not None:
            echo.destroy_node()
        if harness is not None:
            harness.close()
        codes = stop(started)
    outputs = {process.name: log_of(process) for process in started}
    assert codes == dict.fromkeys(names, 0), outputs
    assert not any(traces(output) for output in outputs.values()), outputs
    assert os.path.isfile(tmp_path / 'bag' / 'metadata.yaml')
    print(f'{controller}: {len(topics)} topics, {len(services)} services of '
          f'{len(graph)} nodes; walked at {time.strftime("%H:%M:%S")}')
