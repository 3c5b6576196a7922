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
A thread of a loop node that raises ends the node clearly: safe first, then ERROR, exit 1.

plant_sim, edob_observer and bag_recorder have no thread of their own: their callbacks run
in the executor's thread (the runner's), as the controllers' do; a controller also polls
its watchdog from a thread of its own. One scenario per thread (faulty_nodes.py injects the
fault in a node process, realtime), each checking the order from the node's own stamps (the
source timestamps of what it published, one clock):

- cascade_controller, executor (its law raises): after the law's last command only zero
  valve commands (sample -1, 0 V) come, the first before the ERROR naming the cause on
  /diagnostics;
- pi_controller, watchdog (every poll raises): the same, once two polls in a row failed;
- plant_sim, executor (its step raises): no measurement after the sample the ERROR names;
- edob_observer, executor (its output raises): no estimates after the sample it names;
- bag_recorder, executor (its drain raises): the bag is closed (metadata.yaml) when the
  ERROR comes.

Each ends with exit code 1, the ERROR line in its log and no traceback. A probe plays
whatever the node needs (the plant's measurements, the observer's estimates). The scenarios
start together, each node process with its probe on a ROS_DOMAIN_ID leased for it (the
process starts are most of the time), and each test judges its own. No assertion depends on
how long something took.

The rules themselves run in the fast loop too, without ROS, on stand-ins for the nodes: a
guarded callback that raises calls ``worker_failed``; each node's ``worker_failed`` makes
its output safe before its ``fatal``, once; ``fatal`` publishes the ERROR and waits for the
acknowledgements before the shutdown; the watchdog tolerates one failed poll, not two in a
row; the recorder closes its bag once, even when the drain fails.
"""

import contextlib
import os
import sys
import threading
import types

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from domains import lease
from edob_hydraulics.nodes import bag_recorder, base, controller, edob_observer, plant_sim
import faulty_nodes
import msg_adapters
from msg_adapters import wire
import numpy as np
import pytest
from ros_harness import Harness, wait_for
from ros_install import Process, traces
from std_msgs.msg import Float64MultiArray

SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'faulty_nodes.py')
MEASUREMENT = '/cylinder/measurement'
ESTIMATES = '/edob_observer/estimates'
COMMANDS = '/valve_controller/commands'
MEASURED = (0.05, 0.0, 3.0e6, 5.88e6, 2.5e7)   # at rest mid-stroke
ESTIMATED = (0.0, 3.54e6, 2.45e6, 0.0, 0.0)
PLAY_PERIOD = 0.005   # [s] the probe's measurement (and estimates) timer: 200 Hz is plenty
# What each scenario's probe plays: measurements, and estimates for a law with the observer.
PLAYS = {'plant_sim': (), 'bag_recorder': (MEASUREMENT,), 'edob_observer': (MEASUREMENT,),
         'cascade_controller': (MEASUREMENT, ESTIMATES), 'pi_controller': (MEASUREMENT,)}
VALVES = ('servo_valve',)
# The callbacks the faulty call runs in (the law: whichever of its inputs came last).
CALLBACKS = {'plant_sim': ('realtime_tick',), 'edob_observer': ('on_measurement',),
             'cascade_controller': ('on_measurement', 'on_estimates'),
             'bag_recorder': ('drain',)}


def stamped_layout(topic):
    """Return the msg_adapters layout of a stamped topic the probe plays or watches."""
    return msg_adapters.MEASUREMENT if topic == MEASUREMENT else msg_adapters.ESTIMATES


class Probe:
    """Plays the node's inputs; keeps what it publishes, with the node's source stamps."""

    def __init__(self, domain, plays):
        self.harness = Harness(domain, {})
        self.received = {MEASUREMENT: [], ESTIMATES: [], COMMANDS: []}   # (sample, value, ns)
        self.errors = []       # (status, source ns, metadata.yaml there when it came)
        self.bag = None
        try:
            probe = self.harness.probe
            for topic in self.received:
                if topic not in plays:
                    probe.create_subscription(Float64MultiArray, topic, self._keeper(topic),
                                              base.LOOP_QOS)
            probe.create_subscription(DiagnosticArray, '/diagnostics', self._diagnostics,
                                      base.LOOP_QOS)
            self.publishers = {topic: probe.create_publisher(Float64MultiArray, topic,
                                                             base.DATA_QOS)
                               for topic in plays}
            self.sample = 0
            if plays:
                probe.create_timer(PLAY_PERIOD, self._play)
            self.harness.start()
        except BaseException:
            self.harness.close()
            raise

    def _keeper(self, topic):
        def keep(message, info):
            if topic == COMMANDS:
                sample, _, values = msg_adapters.decode_valve_command(message, VALVES)
            else:
                sample, _, values = msg_adapters.decode_stamped(message, stamped_layout(topic))
            self.received[topic].append((sample, float(values[0]), info['source_timestamp']))
        return keep

    def _diagnostics(self, array, info):
        for status in array.status:
            if status.level == DiagnosticStatus.ERROR:
                there = self.bag is not None and os.path.isfile(
                    os.path.join(self.bag, 'metadata.yaml'))
                self.errors.append((status, info['source_timestamp'], there))

    def _play(self):
        if not all(publisher.get_subscription_count() for publisher in self.publishers.values()):
            return
        stamp_ns = self.harness.probe.get_clock().now().nanoseconds
        for topic, publisher in self.publishers.items():
            values = MEASURED if topic == MEASUREMENT else ESTIMATED
            publisher.publish(msg_adapters.encode_stamped(stamped_layout(topic), self.sample,
                                                          stamp_ns, values))
        self.sample += 1

    def error(self, cause):
        """Return ``(status, source ns, bag closed)`` of the first ERROR naming ``cause``."""
        return next((entry for entry in list(self.errors) if cause in entry[0].message), None)

    def close(self):
        """Stop the probe."""
        self.harness.close()


def arguments(node, tmp_path):
    """Return the node's ROS arguments: realtime, and what it needs to run alone."""
    settings = ['clock_mode:=realtime']
    if node == 'plant_sim':
        settings += ['start_subscribers:=1', 'start_delay:=0.0']
    if node == 'bag_recorder':
        settings += [f'bag.output:={tmp_path / "bag"}']
    return ['--ros-args'] + [word for setting in settings for word in ('-p', setting)]


def environment(domain):
    """Return the environment of a node process on ``domain``."""
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                PYTHONUNBUFFERED='1')


def after(entries, source_ns):
    """Return the entries published after ``source_ns``."""
    return [entry for entry in entries if entry[2] > source_ns]


# -- the rules, without ROS ------------------------------------------------------------------


class StandIn:
    """A node's stand-in: records the calls its fault path makes, in order."""

    exit_code = 0

    def __init__(self, **attributes):
        self.calls = []
        self.context = types.SimpleNamespace(try_shutdown=lambda: self.calls.append('shutdown'),
                                             ok=lambda: True)
        self.__dict__.update(attributes)

    def __getattr__(self, name):
        """Record a call of any method the stand-in does not define."""
        if name.startswith('__'):
            raise AttributeError(name)
        return lambda *args, **kwargs: self.calls.append((name,) + args) or self

    def error(self, message, **kwargs):
        """Record an ERROR log line (``get_logger()`` returns the stand-in)."""
        self.calls.append(('log error', message))


FAULT = RuntimeError('a fault')
NODE_MODULES = (plant_sim, edob_observer, controller, bag_recorder)


def test_a_guarded_callback_that_raises_ends_its_node_and_one_that_returns_passes():
    node = StandIn()

    def on_sample(message):
        raise FAULT
    assert base.guarded(node, on_sample)('message') is None
    assert node.calls == [('worker_failed', 'executor (on_sample)', FAULT)]
    assert base.guarded(node, lambda message: message)('message') == 'message'


def test_fatal_publishes_the_error_and_waits_for_the_acks_before_the_shutdown():
    node = StandIn()
    base.EdobNode.fatal(node, 'thread x', 'thread x failed')   # every node's
    assert [call if isinstance(call, str) else call[0] for call in node.calls] == [
        'condition', 'get_logger', 'log error', 'publish_diagnostics', 'wait_for_acks',
        'shutdown']
    assert node.exit_code == 1


def test_the_controller_sends_its_zero_command_once_then_the_error():
    node = StandIn(failure=None, command_lock=threading.RLock(), pub_command='commands',
                   zero_command='zero')
    controller.ControllerNode.worker_failed(node, 'executor (on_measurement)', FAULT)
    controller.ControllerNode.worker_failed(node, 'pi_controller_watchdog', FAULT)
    send, fatal = node.calls
    assert send == ('send', 'commands', 'zero')
    assert fatal[:2] == ('fatal', 'thread executor (on_measurement)')
    assert 'RuntimeError: a fault' in fatal[2] and 'zero valve command sent' in fatal[2]
    assert node.failure == 'thread executor (on_measurement)'   # compute sends nothing more

    def send_fails(publisher, message):
        raise RuntimeError('publisher gone')
    node = StandIn(failure=None, command_lock=threading.RLock(), pub_command='commands',
                   zero_command='zero', send=send_fails)
    controller.ControllerNode.worker_failed(node, 'executor (on_measurement)', FAULT)
    assert 'could not be sent (RuntimeError: publisher gone' in node.calls[-1][2]


def test_the_plant_stops_sampling_before_its_error_naming_the_last_sample():
    measurement = msg_adapters.MEASUREMENT
    wire_ = wire.StampedWire(measurement)
    sent = wire_.encode(41, 0, MEASURED)
    for last_sent, said in ((None, 'no sample was published'),
                            ([('measurement', sent)], 'no sample published after sample 41')):
        node = StandIn(sequence=types.SimpleNamespace(finished=False),
                       held_command=np.ones(1), last_sent=last_sent, measurement_wire=wire_)
        plant_sim.PlantSim.worker_failed(node, 'executor (realtime_tick)', FAULT)
        assert node.sequence.finished and node.held_command[0] == 0.0
        assert len(node.calls) == 1 and said in node.calls[0][2]


def test_the_observer_names_the_last_estimates_it_published():
    wire_ = wire.StampedWire(msg_adapters.ESTIMATES)
    node = StandIn(last_message=wire_.encode(7, 0, ESTIMATED), estimates_wire=wire_)
    edob_observer.EdobObserver.worker_failed(node, 'executor (on_measurement)', FAULT)
    node.exit_code = 1
    edob_observer.EdobObserver.worker_failed(node, 'executor (on_measurement)', FAULT)
    assert len(node.calls) == 1
    assert 'no estimates published after sample 7' in node.calls[0][2]


def test_the_recorder_closes_its_bag_once_then_the_error_even_when_the_drain_fails():
    def drain():
        raise FAULT
    writer = StandIn()
    node = StandIn(closed=None, drain=drain, writer=writer, output='bag', counts={'/a': 3})
    node.close_bag = lambda: bag_recorder.BagRecorder.close_bag(node)
    bag_recorder.BagRecorder.worker_failed(node, 'executor (drain)', FAULT)
    assert writer.calls == [('close',)]
    assert node.calls[-1][0] == 'fatal'
    assert 'bag closed: bag (3 messages) (the last drain failed: RuntimeError: a fault' \
        in node.calls[-1][2]
    assert node.close_bag() == node.closed and writer.calls == [('close',)]   # once

    def close():
        raise OSError('disk full')
    node = StandIn(closed=None, drain=lambda: None, writer=StandIn(close=close), output='bag',
                   counts={})
    assert 'could not be closed (OSError: disk full' in \
        bag_recorder.BagRecorder.close_bag(node)


@pytest.mark.parametrize('polls, ends', [
    (['ok', 'fail', 'ok', 'fail', 'ok'], False),   # one failure at a time: reported
    (['ok', 'fail', 'fail'], True),                # two in a row: the node ends
])
def test_the_watchdog_tolerates_one_failed_poll_not_two_in_a_row(polls, ends):
    node = StandIn(watchdog=types.SimpleNamespace(period=lambda samples: 0.0),
                   value=lambda name: 50, get_name=lambda: 'pi_controller')
    thread = controller.WatchdogThread(node)
    script = list(polls)

    def poll_watchdog():
        if not script:
            thread.stopped.set()
            return
        if script.pop(0) == 'fail':
            raise FAULT
    node.poll_watchdog = poll_watchdog
    thread.run()   # in this thread: until the script ends or the node is ended
    failed = [call for call in node.calls if call[0] == 'worker_failed']
    conditions = [call[1:] for call in node.calls if call[0] == 'condition']
    if ends:
        assert failed == [('worker_failed', 'pi_controller_watchdog', FAULT)]
    else:
        assert not failed
        assert conditions[0][:2] == ('watchdog_poll', DiagnosticStatus.WARN)
        assert conditions[1] == ('watchdog_poll', None)   # cleared by the next good poll


# -- each thread of each node, in a node process ---------------------------------------------


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """Start every scenario at once, each on a domain of its own; end them all afterwards."""
    started = {}
    with contextlib.ExitStack() as stack:
        for node, thread in sorted(faulty_nodes.FAULTS):
            domain = stack.enter_context(lease())
            directory = tmp_path_factory.mktemp(f'{node}_{thread}')
            probe = Probe(domain, PLAYS[node])
            stack.callback(probe.close)
            if node == 'bag_recorder':
                probe.bag = str(directory / 'bag')
            process = Process([sys.executable, SCRIPT, node, thread]
                              + arguments(node, directory), environment(domain),
                              directory / f'{node}.log')
            stack.callback(process.kill)
            started[node, thread] = probe, process
        yield started


@pytest.mark.ros
# No timing: an order of events. On a worker of its own group, beside the realtime ROS tests,
# all on the one start of the module's fixture.
@pytest.mark.ros_any_worker
@pytest.mark.xdist_group('node_thread_faults')
@pytest.mark.parametrize('node, thread', sorted(faulty_nodes.FAULTS))
def test_a_thread_that_raises_ends_the_node_safe_first_then_error_exit_1(node, thread, runs):
    method = faulty_nodes.FAULTS[node, thread][2]
    cause = f'{faulty_nodes.FAULT} in {node} {method}'
    names = ([f'{node}_watchdog'] if thread == 'watchdog' else
             [f'executor ({callback})' for callback in CALLBACKS[node]])
    probe, process = runs[node, thread]
    code, _ = process.wait(timeout=120)
    output = process.output()
    assert code == 1, output
    assert any(f'thread {name} failed: RuntimeError: {cause}' in output
               for name in names), output
    assert not traces(output), output
    assert wait_for(lambda: probe.error(cause) is not None), probe.errors
    status, error_ns, bag_closed = probe.error(cause)
    assert status.name == f'{node}: status'
    # The probe's callbacks of different topics run in any order: what the node published
    # before the ERROR may be taken after it.
    if node.endswith('_controller'):
        commands = probe.received[COMMANDS]

        def zeros():   # after the law's last command: the watchdog's too, while it ends
            law = [index for index, entry in enumerate(commands) if entry[0] >= 0]
            return commands[law[-1] + 1:] if law else []
        assert wait_for(zeros), commands[-5:]
        assert sum(entry[0] >= 0 for entry in commands) >= faulty_nodes.FAULT_AFTER
        assert all(entry[:2] == (msg_adapters.STALE_SAMPLE, 0.0) for entry in zeros())
        assert zeros()[0][2] <= error_ns, 'the zero command went out before the ERROR'
        assert 'zero valve command sent' in status.message
        if thread == 'watchdog':
            assert 'watchdog poll failed (1 in a row' in output
    elif node in ('plant_sim', 'edob_observer'):
        topic = MEASUREMENT if node == 'plant_sim' else ESTIMATES
        sent = probe.received[topic]
        assert wait_for(lambda: sent and f'published after sample {sent[-1][0]};'
                        in status.message), (sent[-1:], status.message)
        assert len(sent) >= faulty_nodes.FAULT_AFTER, 'it published before the fault'
        assert not after(sent, error_ns) and sent[-1][2] <= error_ns
    else:
        assert bag_closed, 'the bag was closed when the ERROR came'
        closed = status.message.split(f'bag closed: {probe.bag} (')[1]
        assert int(closed.split()[0]) >= faulty_nodes.FAULT_AFTER   # messages
