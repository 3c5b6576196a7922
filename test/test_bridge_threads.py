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
hardware_bridge under hostile use: every topic echoed, plain commands, failing threads, stalls.

- Every topic the bridge publishes, taken from the ROS graph at run time, is subscribed with
  the QoS ``ros2 topic echo`` picks (its ``sensor_data`` preset made reliable and transient
  local where every publisher offers it), while configured and again while active: the
  bridge keeps answering the target and publishing (the JointState's effort once killed its
  receive thread at the first subscriber).
- In each lifecycle state (unconfigured, inactive, active) every topic and every service the
  graph shows is walked (graph_walk): each topic echoed (those that stream in that state get
  fresh messages), each service called with a default request (the e-stop before the reset:
  the walk ends released), every parameter listed, got and described; the bridge stays in
  its state, alive, and goes on to the next.
- A valve command without layout or sample label (a probe's, and ``ros2 topic pub --once``)
  is dropped and counted by an active bridge and by plant_sim; both go on.
- A worker thread that raises (fault injected by faulty_bridge.py in a node process, or by
  monkeypatch in process) ends the node clearly: the safe command (0 V, enable 0) reaches the
  target, an ERROR naming the cause is on /diagnostics and in the log, the lifecycle goes
  through errorprocessing to finalized, and the process exits 1.
- A stall of the receive thread (50 ms, injected in its transport) while the target streams
  on: every queued measurement is published in order, only the newest is answered (every
  command echoes it) and the skipped count grows by N - 1 for the N queued.

The bridge runs as a process (its own process group, ended as a group) or in process, on
leased ROS_DOMAIN_IDs with localhost discovery; the test plays the target (UDP on ephemeral
ports) and, from a probe node, the controller. No assertion depends on how long something
took.
"""

import os
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from edob_hydraulics.bench import protocol
from edob_hydraulics.bench.transport import UdpTransport
from edob_hydraulics.core import config
from edob_hydraulics.nodes import base
from edob_hydraulics.nodes.hardware_bridge import HardwareBridge
from edob_hydraulics.nodes.plant_sim import PlantSim
import faulty_bridge
import graph_walk
from lifecycle_msgs.msg import Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState
import msg_adapters
from msg_adapters import wire
import numpy as np
import pytest
import rclpy
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSPresetProfiles, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from ros_harness import Harness, wait_for
from ros_install import import_tool, need_ros2, Process, ros2_cli, traces
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.ros
# ros2 topic echo's own type lookup; it comes with the ROS command line (../shared's here).
get_message = import_tool('rosidl_runtime_py.utilities').get_message

NODE = 'hardware_bridge'
VALVES = ('servo_valve',)
COMMANDS = '/valve_controller/commands'
MEASUREMENT = '/cylinder/measurement'
JOINT_STATES = '/cylinder/joint_states'
COUNTS = (18724, 5617, 11035, 46810)   # 0.2 m, 3.0e6, 5.9e6, 2.5e7 Pa: inside every limit
CONTROLLER_VOLTAGE = 1.0
PLAIN_VOLTAGE = 10.0                   # what a plain command asks: never reaches the valve
PLAIN_COMMAND = f'{{data: [{PLAIN_VOLTAGE}]}}'
NO_SAMPLE = f'dropped valve_command: {wire.NO_SAMPLE}'
STALL = 0.05                           # [s] the receive thread is held this long
BIN = os.path.dirname(sys.executable)
BRIDGE = os.path.join(BIN, 'hardware_bridge')
FAULTY = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'faulty_bridge.py')
WINDOW = 100                           # packets or messages that show a stream goes on
SUCCESS = TransitionCallbackReturn.SUCCESS


class FakeTarget:
    """The rig's target: once the bridge spoke, a measurement every millisecond; commands kept."""

    def __init__(self):
        self.transport = UdpTransport(('127.0.0.1', 0), ('127.0.0.1', 9))
        self.transport.open()
        self.port = self.transport.address[1]
        self.commands = []          # decoded command packets, in order
        self.sequence = 0
        self.streaming = threading.Event()
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.paused = False
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        """Answer the bridge: once it spoke, stream measurements (unless paused)."""
        next_at = time.monotonic()
        while not self.stop.is_set():
            got = self.transport.receive(0.0005)
            if got is not None:
                self.transport.remote = got[1]
                self.streaming.set()
                try:
                    self.commands.append(protocol.decode_command(got[0]))
                except protocol.ProtocolError:
                    pass
            if not self.streaming.is_set() or time.monotonic() < next_at:
                continue
            next_at = max(next_at + 0.001, time.monotonic() - 0.001)   # no catch-up burst
            with self.lock:
                if not self.paused:
                    self.sequence += 1
                    self.transport.send(protocol.encode_measurement(
                        self.sequence, self.sequence * 1_000_000, 0, 0, COUNTS))

    def pause(self):
        """Stop streaming; return the sequence of the last measurement sent."""
        with self.lock:
            self.paused = True
            return self.sequence

    def resume(self):
        """Stream again."""
        with self.lock:
            self.paused = False

    def commands_from(self, start):
        """Return the command packets received from index ``start``."""
        return list(self.commands[start:])

    def close(self):
        """Stop and close."""
        self.stop.set()
        self.thread.join(5.0)
        self.transport.close()


def expected_effort():
    """Return A1 P1 - A2 P2 [N] of COUNTS with the default scales and areas."""
    values = config.load_parameters()
    scale = protocol.full_scale(0.0, 3.5e7, 16)
    return (values['cylinder.piston_area'] * scale.to_si(COUNTS[1])
            - values['cylinder.annulus_area'] * scale.to_si(COUNTS[2]))


def echo_qos(node, topic):
    """
    Return the QoS ``ros2 topic echo TOPIC`` subscribes with, given no QoS option.

    ros2topic's choose_qos: the ``sensor_data`` preset, reliable if every publisher offers
    reliable (else best effort), transient local if every one offers it (else volatile).
    """
    preset = QoSPresetProfiles.SENSOR_DATA.value
    qos = QoSProfile(history=preset.history, depth=preset.depth,
                     reliability=preset.reliability, durability=preset.durability)
    offered = [info.qos_profile for info in node.get_publishers_info_by_topic(topic)]
    if not offered:
        return qos
    qos.reliability = (ReliabilityPolicy.RELIABLE
                       if all(profile.reliability == ReliabilityPolicy.RELIABLE
                              for profile in offered) else ReliabilityPolicy.BEST_EFFORT)
    qos.durability = (DurabilityPolicy.TRANSIENT_LOCAL
                      if all(profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                             for profile in offered) else DurabilityPolicy.VOLATILE)
    return qos


def bridge_topics(node):
    """Return ``{topic: type name}`` of what /hardware_bridge publishes, from the graph."""
    try:
        found = node.get_publisher_names_and_types_by_node(NODE, '/')
    except Exception:  # noqa: B902 - rclpy raises while the node is not discovered yet
        return {}
    return {topic: types[0] for topic, types in found}


def status_of(arrays, name=f'{NODE}: status'):
    """Return the newest DiagnosticStatus ``name`` in ``arrays``, or None."""
    for array in reversed(list(arrays)):
        for status in array.status:
            if status.name == name:
                return status
    return None


def figures(status):
    """Return a DiagnosticStatus's key-values as a dict ({} for None)."""
    return {} if status is None else {value.key: value.value for value in status.values}


class Echoes:
    """Raw subscriptions to topics of the probe, counting messages per topic."""

    def __init__(self, probe, topics):
        self.counts = dict.fromkeys(topics, 0)
        self.last = {}
        self.subscriptions = []
        for topic, type_name in topics.items():
            self.subscriptions.append(probe.create_subscription(
                get_message(type_name), topic, self._counter(topic), echo_qos(probe, topic),
                raw=True))

    def _counter(self, topic):
        def count(raw):
            self.counts[topic] += 1
            self.last[topic] = raw
        return count

    def snapshot(self):
        """Return the counts now."""
        return dict(self.counts)


# -- the bridge as a process, lifecycle from the probe ---------------------------------------


def environment(domain):
    """Return the environment of a bridge process and of the ros2 command line."""
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                PYTHONUNBUFFERED='1')


def probe_harness(domain, target):
    """Return a started probe Harness that plays the controller and records diagnostics."""
    harness = Harness(domain, {})
    try:
        probe = harness.probe
        harness.target = target
        harness.diagnostics, harness.measurements, harness.transitions = [], [], []
        harness.voltage = None          # the controller's command, None: silent
        harness.command_publisher = probe.create_publisher(Float64MultiArray, COMMANDS,
                                                           base.DATA_QOS)

        def control(message):
            harness.measurements.append(message)
            if harness.voltage is not None:
                sample, stamp_ns, _ = msg_adapters.decode_stamped(message,
                                                                  msg_adapters.MEASUREMENT)
                harness.command_publisher.publish(msg_adapters.encode_valve_command(
                    VALVES, [harness.voltage], sample, stamp_ns))
        # The newest only, as a realtime controller subscribes: a probe that fell behind on a
        # loaded machine would answer samples the bridge must refuse as stale.
        probe.create_subscription(Float64MultiArray, MEASUREMENT, control, base.REALTIME_QOS)
        probe.create_subscription(DiagnosticArray, '/diagnostics', harness.diagnostics.append,
                                  base.LOOP_QOS)
        probe.create_subscription(TransitionEvent, f'/{NODE}/transition_event',
                                  harness.transitions.append, base.LOOP_QOS)
        harness.change_state = probe.create_client(ChangeState, f'/{NODE}/change_state')
        harness.start()
    except BaseException:
        harness.close()
        raise
    return harness


def transition(harness, transition_id):
    """Run a lifecycle transition of the bridge through its service; return success."""
    request = ChangeState.Request()
    request.transition.id = transition_id
    return harness.call(harness.change_state, request, timeout=60.0).success


def activated(harness):
    """Configure (if not yet) and activate the bridge; return success."""
    if harness.state == 'unconfigured':
        if not transition(harness, Transition.TRANSITION_CONFIGURE):
            return False
        harness.state = 'inactive'
    if harness.state == 'inactive':
        if not transition(harness, Transition.TRANSITION_ACTIVATE):
            return False
        harness.state = 'active'
    return True


def stream_goes_on(harness, echoes, enabled, voltage):
    """Return True once WINDOW more commands of ``enabled``/``voltage`` and messages came."""
    target = harness.target
    start = len(target.commands)
    counts = echoes.snapshot()
    if not wait_for(lambda: sum(1 for command in target.commands_from(start)
                                if command.enable == enabled and command.voltage == voltage)
                    >= WINDOW):
        return False
    return wait_for(lambda: all(echoes.counts[topic] >= counts[topic] + WINDOW
                                for topic in (MEASUREMENT, JOINT_STATES)))


CHANGE_STATE = f'/{NODE}/change_state'


def walk(rig):
    """
    Echo every topic and call every service of the bridge, from the graph, in its state.

    Unconfigured, only /diagnostics streams; configured, every topic but the event-like ones:
    each gets a fresh message (one: the bridge's /diagnostics come once a second). That the
    streams go on after the services, the caller shows. Return the services' answers.
    """
    state = rig.state
    graph = graph_walk.offered(rig.probe, [NODE], ours=('probe', 'graph_walk_echo'))
    topics, services = graph[NODE]
    assert CHANGE_STATE in services
    del services[CHANGE_STATE]   # its default request: test_a_change_state_of_no_transition...
    echo = rclpy.create_node('graph_walk_echo', context=rig.context)
    echoes = graph_walk.Echoes(echo, topics)
    try:
        if state == 'unconfigured':
            assert wait_for(lambda: echoes.poll().fresh['/diagnostics'] >= 1)
        else:
            assert echoes.wait_for_fresh(1), f'{state}: no fresh messages on {echoes.silent()}'
        answers = graph_walk.call_every_service(rig, services)
        assert set(services) <= set(answers)
        assert not graph_walk.check_parameter_answers(answers)
        assert answers[f'/{NODE}/get_state'].current_state.label == state
        assert answers[f'/{NODE}/estop'].success and answers[f'/{NODE}/reset'].success
        # Released again: the newest status of the bridge comes after the reset, no ERROR.
        reset_at = len(rig.diagnostics)
        assert wait_for(lambda: status_of(rig.diagnostics[reset_at:]) is not None)
        assert status_of(rig.diagnostics[reset_at:]).level < DiagnosticStatus.ERROR
    finally:
        echoes.close(echo)
        echo.destroy_node()
    assert rig.process.process.poll() is None, rig.process.output()
    return answers


class TestAnActiveBridgeUnderEveryEcho:
    """One bridge process and target for the echo and plain-command tests, then ended."""

    @pytest.fixture(scope='class')
    def rig(self, ros_domain, tmp_path_factory):
        """Start the fake target, the bridge process (unconfigured) and the probe."""
        target = FakeTarget()
        log = tmp_path_factory.mktemp('bridge_threads') / 'hardware_bridge.log'
        process = Process([BRIDGE, '--ros-args', '-p', 'clock_mode:=realtime',
                           '-p', f'bridge.target_port:={target.port}',
                           '-p', 'bridge.local_port:=0',
                           '-p', 'supervisor.command_timeout_samples:=50'],
                          environment(ros_domain), log)
        harness = None
        try:
            assert process.wait_for_output('ready'), process.output()
            harness = probe_harness(ros_domain, target)
            harness.process, harness.domain = process, ros_domain
            harness.state = 'unconfigured'
            assert wait_for(lambda: JOINT_STATES in bridge_topics(harness.probe), timeout=60.0)
            yield harness
        finally:
            if harness is not None:
                harness.close()
            process.kill()
            target.close()

    def test_every_topic_and_service_in_every_lifecycle_state(self, rig):
        walk(rig)   # unconfigured
        assert transition(rig, Transition.TRANSITION_CONFIGURE), rig.process.output()
        rig.state = 'inactive'
        walk(rig)
        topics = bridge_topics(rig.probe)
        assert {MEASUREMENT, JOINT_STATES, '/hardware_bridge/safety', '/diagnostics',
                '/rosout'} <= set(topics)
        configured = Echoes(rig.probe, topics)
        assert stream_goes_on(rig, configured, False, 0.0), rig.process.output()
        joint = deserialize_message(configured.last[JOINT_STATES], JointState)
        assert joint.name == ['rod'] and np.isfinite(joint.effort[0])
        assert joint.effort[0] == pytest.approx(expected_effort(), rel=1e-9)

        rig.voltage = CONTROLLER_VOLTAGE
        assert activated(rig), rig.process.output()
        active = Echoes(rig.probe, bridge_topics(rig.probe))   # new subscribers while active
        assert stream_goes_on(rig, active, True, CONTROLLER_VOLTAGE), rig.process.output()
        walk(rig)   # active: the e-stop and the reset too, then the controller drives again
        assert stream_goes_on(rig, active, True, CONTROLLER_VOLTAGE), \
            'after the walk: ' + rig.process.output()
        assert stream_goes_on(rig, configured, True, CONTROLLER_VOLTAGE)
        assert rig.process.process.poll() is None
        assert wait_for(lambda: status_of(rig.diagnostics) is not None)
        status = status_of(rig.diagnostics)
        assert status.level < DiagnosticStatus.ERROR, status
        assert not any(key.startswith('condition thread') for key in figures(status))
        assert not traces(rig.process.output())

    def test_a_plain_command_is_dropped_and_counted_and_the_loop_goes_on(self, rig):
        need_ros2()   # ros2 topic pub
        assert activated(rig), rig.process.output()
        # The controller pauses meanwhile: the bridge keeps only the newest two commands
        # queued (realtime QoS), so a busy bridge could lose the plain one among them.
        rig.voltage = None
        start = len(rig.target.commands)

        def dropped():
            return int(figures(status_of(rig.diagnostics)).get(NO_SAMPLE, 0))
        rig.command_publisher.publish(Float64MultiArray(data=[PLAIN_VOLTAGE]))
        assert wait_for(lambda: dropped() == 1, timeout=30.0), \
            figures(status_of(rig.diagnostics))
        result = ros2_cli('topic', 'pub', '--times', '5', '--rate', '20', COMMANDS,
                          'std_msgs/msg/Float64MultiArray', PLAIN_COMMAND,
                          env=environment(rig.domain), timeout=120)   # see the plant's case
        assert result.returncode == 0, result.stdout + result.stderr
        assert wait_for(lambda: dropped() >= 2, timeout=30.0), figures(status_of(rig.diagnostics))
        rig.voltage = CONTROLLER_VOLTAGE
        following = len(rig.target.commands)
        assert wait_for(lambda: sum(1 for command in rig.target.commands_from(following)
                                    if command.enable
                                    and command.voltage == CONTROLLER_VOLTAGE) >= WINDOW)
        assert all(command.voltage != PLAIN_VOLTAGE
                   for command in rig.target.commands_from(start))
        assert rig.process.process.poll() is None
        assert 'dropped a message on valve_command: no_sample' in rig.process.output()
        assert not traces(rig.process.output())

    def test_a_change_state_of_no_transition_is_refused_and_the_bridge_goes_on(self, rig):
        """The default request (transition 0, no label), as the graph walk calls it: last."""
        assert activated(rig), rig.process.output()
        client = rig.probe.create_client(ChangeState, CHANGE_STATE)
        assert client.wait_for_service(timeout_sec=30.0)
        future = client.call_async(ChangeState.Request())
        assert wait_for(lambda: future.done() or rig.process.process.poll() is not None,
                        timeout=30.0)
        assert rig.process.process.poll() is None, rig.process.output()[-2000:]
        assert future.done() and not future.result().success
        assert stream_goes_on(rig, Echoes(rig.probe, bridge_topics(rig.probe)), True,
                              CONTROLLER_VOLTAGE)


# -- a worker thread that raises, in a node process -------------------------------------------


@pytest.mark.parametrize('thread', faulty_bridge.THREADS)
def test_a_worker_thread_that_raises_ends_the_bridge_safe_with_an_error(thread, lease_domain,
                                                                        tmp_path):
    domain = lease_domain()
    target = FakeTarget()
    arguments = ['--ros-args', '-p', 'clock_mode:=realtime',
                 '-p', f'bridge.target_port:={target.port}', '-p', 'bridge.local_port:=0',
                 '-p', 'bridge.autostart:=true', '-p', 'bridge.start_subscribers:=1',
                 '-p', 'supervisor.command_timeout_samples:=50']
    if thread == 'bridge_finish':
        arguments += ['-p', 'bridge.run_duration:=0.3']
    process = Process([sys.executable, FAULTY, thread] + arguments, environment(domain),
                      tmp_path / 'faulty_bridge.log')
    harness = None
    try:
        harness = probe_harness(domain, target)
        harness.voltage = CONTROLLER_VOLTAGE   # autostart starts once the probe subscribes
        code, _ = process.wait()
        output = process.output()
        assert code == 1, output
        cause = f'{faulty_bridge.FAULT} in {thread}'
        assert f'thread {thread} failed: RuntimeError: {cause}' in output
        assert not traces(output), output
        assert any(command.enable and command.voltage == CONTROLLER_VOLTAGE
                   for command in target.commands), 'the run was armed before the fault'
        assert wait_for(lambda: not target.commands[-1].enable
                        and target.commands[-1].voltage == 0.0), 'the safe command came'
        assert wait_for(lambda: any(
            status.level == DiagnosticStatus.ERROR and cause in status.message
            for array in list(harness.diagnostics) for status in array.status))
        assert wait_for(lambda: [event.goal_state.label for event in harness.transitions][-2:]
                        == ['errorprocessing', 'finalized']), \
            [event.goal_state.label for event in harness.transitions]
    finally:
        if harness is not None:
            harness.close()
        process.kill()
        target.close()


# -- the bridge in process: a failing receive thread while inactive, a stall ------------------


def bridge_harness(domain, target, **overrides):
    """Return a started Harness of the bridge (unconfigured) and a probe (probe_harness's)."""
    settings = {'clock_mode': 'realtime', 'bridge.target_port': target.port,
                'bridge.local_port': 0, 'supervisor.command_timeout_samples': 1000}
    settings.update(overrides)
    parameters = [Parameter(name, value=value) for name, value in settings.items()]
    harness = Harness(domain, {NODE: lambda context: HardwareBridge(
        context=context, parameter_overrides=parameters)})
    try:
        probe = harness.probe
        harness.target = target
        harness.measurements = []
        harness.voltage = None
        publisher = probe.create_publisher(Float64MultiArray, COMMANDS, base.DATA_QOS)

        def control(message):
            harness.measurements.append(message)
            if harness.voltage is not None:
                sample, stamp_ns, _ = msg_adapters.decode_stamped(message,
                                                                  msg_adapters.MEASUREMENT)
                publisher.publish(msg_adapters.encode_valve_command(
                    VALVES, [harness.voltage], sample, stamp_ns))
        probe.create_subscription(Float64MultiArray, MEASUREMENT, control, base.LOOP_QOS)
        harness.start()
        assert wait_for(lambda: publisher.get_subscription_count() >= 1)
    except BaseException:
        harness.close()
        raise
    return harness


def test_a_receive_thread_that_raises_while_inactive_goes_through_errorprocessing(
        lease_domain, monkeypatch):
    states = []
    real_on_error = HardwareBridge.on_error

    def on_error(self, state):
        states.append(self._state_machine.current_state[1])
        return real_on_error(self, state)
    monkeypatch.setattr(HardwareBridge, 'on_error', on_error)
    target = FakeTarget()
    ros = bridge_harness(lease_domain(), target)
    try:
        node = ros.nodes[NODE]
        assert ros.run_in_executor(node.trigger_configure) == SUCCESS
        assert wait_for(lambda: len(target.commands) >= WINDOW)

        def take_queued(datagrams, now_ns):
            raise RuntimeError(f'{faulty_bridge.FAULT} in bridge_receive')
        monkeypatch.setattr(node.session.core, 'take_queued', take_queued)
        assert wait_for(lambda: not ros.context.ok())
        assert node.exit_code == 1
        assert states == ['errorprocessing']
        assert node._state_machine.current_state[1] == 'finalized'
        level, message = node.conditions()['thread bridge_receive']
        assert level == DiagnosticStatus.ERROR
        assert f'RuntimeError: {faulty_bridge.FAULT} in bridge_receive' in message
        assert 'safe value (0 V, enable 0) sent' in message
        assert wait_for(lambda: not target.commands[-1].enable
                        and target.commands[-1].voltage == 0.0)
        assert node.session.transport is None
    finally:
        ros.close()
        target.close()


class Stall:
    """A transport's receive that, once armed, holds the receive thread until released."""

    def __init__(self, receive):
        self.receive = receive
        self.armed = threading.Event()
        self.waiting = threading.Event()
        self.release = threading.Event()

    def __call__(self, timeout):
        """Wait for the release once armed, then receive."""
        if self.armed.is_set():
            self.armed.clear()
            self.waiting.set()
            self.release.wait(30.0)
        return self.receive(timeout)


def stall_and_burst(ros, answered):
    """
    Hold the receive thread for STALL while the target streams on; return what followed.

    Returns ``(queued, newest, taken, answers, skipped, samples)``: the measurements queued
    meanwhile, the sequence of the newest, how many datagrams the bridge took at its next
    wake-up, the command packets it sent from then on (the target paused until
    ``answered(answers)`` holds), the growth of its skipped count and the samples of the
    last ``queued`` measurements it published.
    """
    node, target = ros.nodes[NODE], ros.target
    stall = Stall(node.session.transport.receive)
    real_take = node.session.core.take_queued
    wake_ups = []   # (command sequence, datagrams) when the bridge takes a queue

    def take_queued(datagrams, now_ns):
        wake_ups.append((node.session.core.command_sequence, len(datagrams)))
        return real_take(datagrams, now_ns)
    node.session.transport.receive = stall
    try:
        stall.armed.set()
        assert stall.waiting.wait(10.0)
        before = node.session.core.last.sequence     # the newest taken before the stall
        skipped = node.session.core.skipped
        node.session.core.take_queued = take_queued
        time.sleep(STALL)                    # the target streams on: its measurements queue
        newest = target.pause()
        stall.release.set()
        assert wait_for(lambda: node.session.core.last.sequence == newest)
        mark, taken = wake_ups[0]            # answers after it saw the queue: sequence > mark

        def answers():
            return [command for command in target.commands_from(0) if command.sequence > mark]
        assert wait_for(lambda: answered(answers())), answers()
        queued = newest - before
        assert wait_for(lambda: msg_adapters.decode_stamped(
            ros.measurements[-1], msg_adapters.MEASUREMENT)[0] == node.session.core.sample)
        samples = [msg_adapters.decode_stamped(message, msg_adapters.MEASUREMENT)[0]
                   for message in ros.measurements[-queued:]]
        return queued, newest, taken, answers(), node.session.core.skipped - skipped, samples
    finally:
        node.session.transport.receive = stall.receive
        node.session.core.take_queued = real_take
        target.resume()


def test_a_stalled_bridge_publishes_the_backlog_and_answers_only_the_newest(lease_domain):
    target = FakeTarget()
    ros = bridge_harness(lease_domain(), target)
    node = ros.nodes[NODE]
    try:
        assert ros.run_in_executor(node.trigger_configure) == SUCCESS
        assert wait_for(lambda: len(ros.measurements) >= WINDOW)
        queued, newest, taken, answers, skipped, samples = stall_and_burst(ros, bool)
        assert queued > 1 and taken == queued, 'one wake-up took every queued measurement'
        assert all(command.measurement_echo == newest for command in answers)
        assert all(not command.enable for command in answers)    # inactive: the safe value
        assert skipped == queued - 1
        assert samples == list(range(samples[0], samples[0] + queued))   # all, in order
        assert wait_for(lambda: node.session.core.last.sequence > newest + 1)     # streaming again

        ros.voltage = CONTROLLER_VOLTAGE
        assert ros.run_in_executor(node.trigger_activate) == SUCCESS
        assert wait_for(lambda: sum(1 for command in target.commands[-WINDOW:]
                                    if command.enable) >= WINDOW)
        queued, newest, taken, answers, skipped, samples = stall_and_burst(
            ros, lambda answers: any(command.enable and command.voltage == CONTROLLER_VOLTAGE
                                     for command in answers))   # the controller's, for it
        assert queued > 1 and taken == queued
        assert all(command.measurement_echo == newest for command in answers)
        assert skipped == queued - 1
        assert samples == list(range(samples[0], samples[0] + queued))
        with node.session.lock:   # the receive thread counts on meanwhile
            assert node.diagnostic_values()['measurements_skipped'] == node.session.core.skipped
            assert f'{node.session.core.skipped} skipped' in node.session.stream_text()
    finally:
        node.close('test end')
        ros.close()
        target.close()


# -- plant_sim: a plain command in realtime ---------------------------------------------------


def test_plant_sim_drops_a_plain_command_and_the_loop_goes_on(lease_domain):
    need_ros2()   # ros2 topic pub
    domain = lease_domain()
    parameters = [Parameter('clock_mode', value='realtime'), Parameter('start_delay', value=0.0)]
    ros = Harness(domain, {'plant_sim': lambda context: PlantSim(
        context=context, parameter_overrides=parameters)})
    try:
        node = ros.nodes['plant_sim']
        measurements = []
        ros.probe.create_subscription(Float64MultiArray, MEASUREMENT, measurements.append,
                                      base.REALTIME_QOS)
        publisher = ros.probe.create_publisher(Float64MultiArray, COMMANDS, base.DATA_QOS)
        ros.start()
        assert wait_for(lambda: publisher.get_subscription_count() >= 1)
        assert wait_for(lambda: len(measurements) >= WINDOW)
        publisher.publish(Float64MultiArray(data=[PLAIN_VOLTAGE]))
        assert wait_for(lambda: node.dropped[f'valve_command: {wire.NO_SAMPLE}'] == 1)
        # A few times: discovery may match ros2's publisher before plant_sim's side matches
        # it, and the first message is then lost.
        result = ros2_cli('topic', 'pub', '--times', '5', '--rate', '20', COMMANDS,
                          'std_msgs/msg/Float64MultiArray', PLAIN_COMMAND,
                          env=environment(domain), timeout=120)
        assert result.returncode == 0, result.stdout + result.stderr
        assert wait_for(lambda: node.dropped[f'valve_command: {wire.NO_SAMPLE}'] >= 2)
        assert node.sequence.held != PLAIN_VOLTAGE and node.sequence.commands == 0
        seen = len(measurements)
        assert wait_for(lambda: len(measurements) >= seen + WINDOW)   # the loop goes on
        sample = msg_adapters.decode_stamped(measurements[-1], msg_adapters.MEASUREMENT)[0]
        publisher.publish(msg_adapters.encode_valve_command(VALVES, [0.5], sample, 0))
        assert wait_for(lambda: node.sequence.commands == 1 and node.sequence.held == 0.5)
        assert 'messages dropped' in node.status().message
    finally:
        ros.close()
