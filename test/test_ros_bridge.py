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
hardware_bridge as a process, driven through the real lifecycle services, against a fake target.

The test plays the rig's target itself (protocol.encode_measurement over a UdpTransport on
an ephemeral port: no bench emulator) and, from a probe node, the controller. The bridge runs
in its own process group on a leased ROS_DOMAIN_ID with localhost discovery; the lifecycle
goes through ``ros2 lifecycle set|get|list`` (the venv's ros2; skipped without it). Shown:
inactive answers every measurement with 0 V and enable 0; active forwards the controller's
command; a silent controller leaves the valve at 0 V within the timeout (WARN on
/diagnostics); the e-stop latches until reset; short, malformed, foreign and replayed
datagrams and sequence gaps are counted on /diagnostics; deactivate and cleanup send the safe
value (cleanup then stops); SIGTERM sends the safe value and exits 0. No assertion depends on
how long something took.
"""

import os
import signal
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from edob_hydraulics.bench import protocol
from edob_hydraulics.bench.transport import UdpTransport
from edob_hydraulics.nodes import base
import msg_adapters
import pytest
from ros_harness import Harness, wait_for
from ros_install import need_ros2, Process, ros2_cli, traces
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

pytestmark = pytest.mark.ros

NODE = '/hardware_bridge'
VALVES = ('servo_valve',)
COMMANDS = '/valve_controller/commands'
MEASUREMENT = '/cylinder/measurement'
COUNTS = (18724, 5617, 11035, 46810)   # 0.2 m, 3.0e6, 5.9e6, 2.5e7 Pa: inside every limit
TIMEOUT_SAMPLES = 20
DOMAIN = []   # the module's leased ROS_DOMAIN_ID while its tests run
BRIDGE = os.path.join(os.path.dirname(sys.executable), 'hardware_bridge')


class FakeTarget:
    """The rig's target: a measurement every millisecond, the command packets kept."""

    def __init__(self):
        self.transport = UdpTransport(('127.0.0.1', 0), ('127.0.0.1', 9))
        self.transport.open()
        self.port = self.transport.address[1]
        self.commands = []          # decoded command packets, in order
        self.sequence = 0
        self.streaming = threading.Event()
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        """Answer the bridge: once it spoke, stream measurements."""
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
            if self.streaming.is_set() and time.monotonic() >= next_at:
                next_at += 0.001
                with self.lock:
                    self.sequence += 1
                    self.transport.send(protocol.encode_measurement(
                        self.sequence, self.sequence * 1_000_000, 0, 0, COUNTS))

    def send(self, datagram):
        """Send one datagram of the test's choosing."""
        with self.lock:
            self.transport.send(datagram)

    def skip(self, count):
        """Leave out ``count`` sequence numbers (lost packets)."""
        with self.lock:
            self.sequence += count

    def close(self):
        """Stop and close."""
        self.stop.set()
        self.thread.join(5.0)
        self.transport.close()


@pytest.fixture(autouse=True, scope='module')
def _domain(ros_domain):
    """Lease the module's domain; environment() and the probe take it."""
    DOMAIN.append(ros_domain)
    yield
    DOMAIN.clear()


def environment():
    """Return the environment of the bridge and the ros2 commands."""
    return dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN[0]),
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')


def lifecycle(*arguments):
    """Run ``ros2 lifecycle ...`` (again while it has not found the node); return its output."""
    result = ros2_cli('lifecycle', *arguments, env=environment(), timeout=60)
    return result.stdout + result.stderr


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    """Start the fake target, the bridge process and a probe node that plays the controller."""
    need_ros2()   # ros2 lifecycle
    target = FakeTarget()
    log = tmp_path_factory.mktemp('bridge') / 'hardware_bridge.log'
    bridge = Process([BRIDGE, '--ros-args', '-p', 'clock_mode:=realtime',
                      '-p', f'bridge.target_port:={target.port}', '-p', 'bridge.local_port:=0',
                      '-p', f'supervisor.command_timeout_samples:={TIMEOUT_SAMPLES}'],
                     environment(), log)
    harness = None
    try:
        assert bridge.wait_for_output('ready'), bridge.output()
        harness = Harness(DOMAIN[0], {})
        probe = harness.probe
        harness.target, harness.bridge = target, bridge
        harness.diagnostics, harness.measurements = [], []
        harness.voltage = None          # the controller's command, None: silent
        publisher = probe.create_publisher(Float64MultiArray, COMMANDS, base.DATA_QOS)

        def control(message):           # the controller: a command per measurement
            harness.measurements.append(message)
            if harness.voltage is not None:
                sample, stamp_ns, _ = msg_adapters.decode_stamped(message,
                                                                  msg_adapters.MEASUREMENT)
                publisher.publish(msg_adapters.encode_valve_command(
                    VALVES, [harness.voltage], sample, stamp_ns))
        probe.create_subscription(Float64MultiArray, MEASUREMENT, control, base.REALTIME_QOS)
        probe.create_subscription(DiagnosticArray, '/diagnostics', harness.diagnostics.append,
                                  base.LOOP_QOS)
        harness.estop = probe.create_client(Trigger, f'{NODE}/estop')
        harness.reset = probe.create_client(Trigger, f'{NODE}/reset')
        harness.start()
        assert wait_for(lambda: publisher.get_subscription_count() >= 1)
    except BaseException:
        if harness is not None:
            harness.close()
        bridge.kill()
        target.close()
        raise
    yield harness
    harness.close()
    bridge.kill()
    target.close()


def commands_after(rig, start):
    """Return the command packets the target received from index ``start``."""
    return list(rig.target.commands[start:])


def values(rig, start=0):
    """Return the key-values of the bridge's newest status from index ``start``, or {}."""
    for array in reversed(list(rig.diagnostics[start:])):
        for status in array.status:
            if status.name == 'hardware_bridge: status':
                return {value.key: value.value for value in status.values}
    return {}


def status_with(rig, text, start=0):
    """Return True once a status of the bridge says ``text``."""
    return wait_for(lambda: any(text in status.message for array in list(rig.diagnostics[start:])
                                for status in array.status
                                if status.name == 'hardware_bridge: status'))


def command_seen(rig, condition, start=None):
    """Return True once a command packet from ``start`` (default: now) meets ``condition``."""
    start = len(rig.target.commands) if start is None else start
    return wait_for(lambda: any(condition(command) for command in commands_after(rig, start)))


@pytest.fixture(scope='module')
def configured(rig):
    """Configure through the lifecycle service."""
    assert wait_for(lambda: 'unconfigured' in lifecycle('get', NODE), timeout=60.0)
    assert 'configure' in lifecycle('list', NODE)
    output = lifecycle('set', NODE, 'configure')
    assert 'Transitioning successful' in output, output + rig.bridge.output()
    assert 'inactive' in lifecycle('get', NODE)
    return rig


def test_inactive_publishes_measurements_and_commands_the_safe_value(configured):
    rig = configured
    assert wait_for(lambda: len(rig.measurements) >= 10)
    rig.voltage = 3.0              # a controller running already changes nothing
    start = len(rig.target.commands)
    assert wait_for(lambda: len(rig.target.commands) >= start + 50)
    sent = commands_after(rig, start)
    assert all(not command.enable and command.voltage == 0.0 for command in sent)
    sample, _, measured = msg_adapters.decode_stamped(rig.measurements[-1],
                                                      msg_adapters.MEASUREMENT)
    assert measured[0] == pytest.approx(0.2, abs=1e-4)
    assert measured[4] == pytest.approx(2.5e7, rel=1e-4)
    rig.voltage = None


@pytest.fixture(scope='module')
def active(configured):
    """Activate through the lifecycle service."""
    output = lifecycle('set', NODE, 'activate')
    assert 'Transitioning successful' in output, output + configured.bridge.output()
    assert 'active' in lifecycle('get', NODE)
    return configured


def test_active_forwards_the_controllers_command(active):
    rig = active
    rig.voltage = 3.0
    assert command_seen(rig, lambda command: command.enable and command.voltage == 3.0)


def test_a_silent_controller_leaves_the_valve_safe_with_a_warning(active):
    rig = active
    rig.voltage = 2.0
    assert command_seen(rig, lambda command: command.enable and command.voltage == 2.0)
    start_diagnostics = len(rig.diagnostics)
    rig.voltage = None                               # the controller dies
    assert command_seen(rig, lambda command: command.enable and command.voltage == 0.0)
    assert status_with(rig, 'command_timeout: no valve command for', start_diagnostics)
    assert values(rig, start_diagnostics)['condition trip command_timeout'] == 'WARN'
    start = len(rig.target.commands)
    assert wait_for(lambda: len(rig.target.commands) >= start + 20)
    assert all(command.voltage == 0.0 for command in commands_after(rig, start))


def test_the_estop_latches_until_reset(active):
    rig = active
    rig.voltage = 1.5
    assert command_seen(rig, lambda command: command.enable and command.voltage == 1.5)
    assert rig.call(rig.estop, Trigger.Request()).success
    # The service answered once the e-stop was latched and the pending sample answered with
    # it: from then on every packet at the target is 0 V and enable 0 (disarmed).
    start = len(rig.target.commands)
    assert wait_for(lambda: len(rig.target.commands) >= start + 100)
    assert all(command.voltage == 0.0 and not command.enable
               for command in commands_after(rig, start))
    assert status_with(rig, 'e-stop latched')
    response = rig.call(rig.reset, Trigger.Request())
    assert response.success and 'released' in response.message
    assert command_seen(rig, lambda command: command.enable and command.voltage == 1.5)


def test_bad_datagrams_and_gaps_are_counted_on_diagnostics(active):
    rig = active
    good = protocol.encode_measurement(1, 0, 0, 0, COUNTS)
    # Another host (127.0.0.2 is loopback too): the bridge takes only the target's host.
    stranger = UdpTransport(('127.0.0.2', 0), rig.target.transport.remote)
    stranger.open()
    try:
        stranger.send(good)                           # foreign: not from the target's address
    finally:
        stranger.close()
    rig.target.send(good[:20])                        # short
    rig.target.send(b'JUNK' + good[4:])               # malformed
    rig.target.send(good)                             # replayed: sequence 1 is long past
    rig.target.skip(7)                                # a gap of 7 lost packets
    start = len(rig.diagnostics)

    def counted():
        figures = values(rig, start)
        return all(f'dropped device: {reason}' in figures for reason in (
            protocol.WRONG_SIZE, protocol.WRONG_MAGIC, protocol.REPLAYED, 'foreign')) \
            and int(figures.get('packets_lost', 0)) >= 7
    assert wait_for(counted), sorted(values(rig).items())
    figures = values(rig, start)
    assert int(figures['sequence_gaps']) >= 1
    # The newest status is the one whose figures were counted; an earlier one may predate the
    # drops (the bridge publishes on its own period).
    assert 'messages dropped' in [
        status.message for array in list(rig.diagnostics[start:]) for status in array.status
        if status.name == 'hardware_bridge: status'][-1]


def test_deactivate_and_cleanup_send_the_safe_value_then_close(active):
    rig = active
    rig.voltage = 1.0
    assert command_seen(rig, lambda command: command.enable and command.voltage == 1.0)
    start = len(rig.target.commands)
    assert 'Transitioning successful' in lifecycle('set', NODE, 'deactivate')
    assert command_seen(rig, lambda command: not command.enable and command.voltage == 0.0,
                        start)
    assert 'Transitioning successful' in lifecycle('set', NODE, 'cleanup')
    assert 'unconfigured' in lifecycle('get', NODE)
    assert rig.bridge.wait_for_output('cleanup: safe value (0 V, enable 0) sent')
    sent = len(rig.target.commands)
    assert not commands_after(rig, start)[-1].enable
    time.sleep(0.2)                                    # closed: nothing more comes
    assert len(rig.target.commands) == sent
    rig.voltage = None


def test_sigterm_sends_the_safe_value_and_exits_0(rig):
    if 'unconfigured' in lifecycle('get', NODE):
        assert 'Transitioning successful' in lifecycle('set', NODE, 'configure')
    assert 'Transitioning successful' in lifecycle('set', NODE, 'activate')
    rig.voltage = 1.0
    assert command_seen(rig, lambda command: command.enable and command.voltage == 1.0)
    rig.bridge.signal(signal.SIGTERM)
    code, _ = rig.bridge.wait()
    assert code == 0, rig.bridge.output()
    last = rig.target.commands[-1]
    assert not last.enable and last.voltage == 0.0
    assert 'transport closed' in rig.bridge.output()
    assert not traces(rig.bridge.output())
    rig.voltage = None


def test_lockstep_is_refused_in_one_line(tmp_path):
    result = subprocess.run([BRIDGE], env=environment(), capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'clock_mode: lockstep' in lines[0], result.stderr


def test_configure_without_a_target_fails_saying_why(tmp_path):
    need_ros2()   # ros2 lifecycle
    bridge = Process([BRIDGE, '--ros-args', '-p', 'clock_mode:=realtime',
                      '-p', 'bridge.target_port:=9', '-p', 'bridge.local_port:=0',
                      '-p', 'bridge.configure_timeout:=0.2'], environment(),
                     tmp_path / 'bridge.log')
    try:
        assert bridge.wait_for_output('ready'), bridge.output()
        assert wait_for(lambda: 'unconfigured' in lifecycle('get', NODE), timeout=60.0)
        output = lifecycle('set', NODE, 'configure')
        assert 'Transitioning failed' in output, output
        assert bridge.wait_for_output('configure: no answer from 127.0.0.1:9 within 0.2 s')
        assert 'unconfigured' in lifecycle('get', NODE)
    finally:
        bridge.kill()


def test_ctrl_c_during_configure_ends_the_bridge_at_once(tmp_path):
    """The handshake gives up on Ctrl-C: no waiting out bridge.configure_timeout (60 s)."""
    need_ros2()   # ros2 lifecycle
    bridge = Process([BRIDGE, '--ros-args', '-p', 'clock_mode:=realtime',
                      '-p', 'bridge.target_port:=9', '-p', 'bridge.local_port:=0',
                      '-p', 'bridge.configure_timeout:=60.0'], environment(),
                     tmp_path / 'bridge.log')
    configure = None
    try:
        assert bridge.wait_for_output('ready'), bridge.output()
        assert wait_for(lambda: 'unconfigured' in lifecycle('get', NODE), timeout=60.0)
        configure = Process([need_ros2(), 'lifecycle', 'set', NODE, 'configure'],
                            environment(), tmp_path / 'configure.log')
        assert bridge.wait_for_output('configure: waiting up to 60 s'), bridge.output()
        bridge.signal(signal.SIGINT, group=True)
        code, _ = bridge.wait()
        output = bridge.output()
        assert code == 0, output
        assert 'configure: interrupted (Ctrl-C or SIGTERM)' in output, output
        assert 'within 60 s' not in output   # it did not wait the timeout out
        assert not traces(output), output
    finally:
        bridge.kill()
        if configure is not None:
            configure.kill()
