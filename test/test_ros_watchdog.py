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
The controller's watchdog in realtime: zero commands when its inputs stop, from its own thread.

cascade_controller runs in-process in realtime (own Context, a leased ROS_DOMAIN_ID,
localhost discovery, no plant, no observer): the probe plays both, publishing measurements
and estimates stamped with the present. It shows the watchdog's conditions, each with its
name and level: ``waiting`` (OK, no zero command) before the first measurement; commands
while samples come; ``stale`` (WARN) with the zero command (sample -1) once no command could
be sent for ``state_timeout_samples`` sample times, naming what is missing; and that the
zero commands keep going out while the executor is held by a slow callback, since the
watchdog polls from a thread of its own.
"""

import functools
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from edob_hydraulics.nodes import base
from edob_hydraulics.nodes.controller import ControllerNode
import msg_adapters
import pytest
from rcl_interfaces.msg import Log
from rclpy.parameter import Parameter
from ros_harness import Harness, wait_for
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.ros

CONTROLLER = 'cascade_controller'
VALVES = ('servo_valve',)
MEASURED = (0.05, 0.0, 3.0e6, 5.88e6, 2.5e7)
ESTIMATED = (0.0, 3.54e6, 2.45e6, 0.0, 0.0)
MEASUREMENT = '/cylinder/measurement'
ESTIMATES = '/edob_observer/estimates'
COMMANDS = '/valve_controller/commands'
TIMEOUT_SAMPLES = 20


@pytest.fixture(scope='module')
def ros(ros_domain):
    """Run the controller in realtime and a probe that plays plant and observer."""
    harness = Harness(ros_domain, {CONTROLLER: functools.partial(
        ControllerNode, CONTROLLER, parameter_overrides=[
            Parameter('clock_mode', value='realtime'),
            Parameter('state_timeout_samples', value=TIMEOUT_SAMPLES)])})
    try:
        probe = harness.probe
        harness.publishers = {topic: probe.create_publisher(Float64MultiArray, topic,
                                                            base.DATA_QOS)
                              for topic in (MEASUREMENT, ESTIMATES)}
        harness.commands = []
        harness.diagnostics = []
        harness.logs = []
        probe.create_subscription(Log, '/rosout', harness.logs.append, base.LOOP_QOS)
        probe.create_subscription(Float64MultiArray, COMMANDS, harness.commands.append,
                                  base.LOOP_QOS)
        probe.create_subscription(DiagnosticArray, '/diagnostics', harness.diagnostics.append,
                                  base.LOOP_QOS)
        harness.start()
        controller = harness.nodes[CONTROLLER]
        for publisher in harness.publishers.values():
            assert wait_for(lambda: publisher.get_subscription_count() >= 1)
        assert wait_for(lambda: controller.pub_command.get_subscription_count() >= 1)
    except BaseException:
        harness.close()
        raise
    yield harness
    harness.close()


def samples_of(ros, start=0):
    """Return the samples of the valve commands received from index ``start``."""
    return [msg_adapters.decode_valve_command(message, VALVES)[0]
            for message in ros.commands[start:]]


def statuses(ros, start=0):
    """Return the controller's statuses on /diagnostics from index ``start``."""
    return [status for array in ros.diagnostics[start:] for status in array.status
            if status.name == f'{CONTROLLER}: status']


def values_of(status):
    """Return a status's key-value pairs as a dict."""
    return {value.key: value.value for value in status.values}


def send_sample(ros, sample, estimates=True):
    """Publish a measurement (and its estimates) of ``sample``, stamped now."""
    stamp_ns = ros.nodes[CONTROLLER].get_clock().now().nanoseconds
    ros.publishers[MEASUREMENT].publish(msg_adapters.encode_stamped(
        msg_adapters.MEASUREMENT, sample, stamp_ns, MEASURED))
    if estimates:
        ros.publishers[ESTIMATES].publish(msg_adapters.encode_stamped(
            msg_adapters.ESTIMATES, sample, stamp_ns, ESTIMATED))


@pytest.fixture(scope='module')
def waiting(ros):
    """Before any measurement: the diagnostics received once ``waiting`` was reported."""
    assert wait_for(lambda: any('waiting for the first measurement' in status.message
                                for status in statuses(ros)))
    return {'statuses': list(statuses(ros)), 'commands': len(ros.commands),
            'zero_commands': ros.nodes[CONTROLLER].watchdog.zero_commands}


@pytest.fixture(scope='module')
def stale(ros, waiting):
    """Two samples, then silence: the index of the first command after the samples."""
    for sample in (0, 1):
        send_sample(ros, sample)
        assert wait_for(lambda: sample in samples_of(ros))
    start = len(ros.commands)
    assert wait_for(lambda: msg_adapters.STALE_SAMPLE in samples_of(ros, start))
    return start


def test_waiting_for_the_first_measurement_is_ok_and_sends_nothing(ros, waiting):
    status = next(status for status in waiting['statuses']
                  if 'waiting for the first measurement' in status.message)
    assert status.level == DiagnosticStatus.OK
    assert values_of(status)['condition waiting'] == 'OK'
    assert waiting['zero_commands'] == 0
    assert waiting['commands'] == 0


def test_silence_sends_the_zero_command(ros, stale):
    commands = [msg_adapters.decode_valve_command(message, VALVES)
                for message in ros.commands[stale:]]
    zero = next(command for command in commands if command[0] == msg_adapters.STALE_SAMPLE)
    assert zero[1] == 0 and list(zero[2]) == [0.0]
    start = len(ros.diagnostics)
    assert wait_for(lambda: any('zero valve command' in status.message
                                for status in statuses(ros, start)))
    status = next(status for status in statuses(ros, start)
                  if 'zero valve command' in status.message)
    assert status.level == DiagnosticStatus.WARN
    assert 'no measurement for' in status.message
    assert f'state_timeout_samples {TIMEOUT_SAMPLES} = 0.02 s' in status.message
    values = values_of(status)
    assert values['condition stale'] == 'WARN'
    assert values['sample'] == '1'
    assert int(values['zero_commands_sent']) >= 1


def test_missing_estimates_are_named(ros, stale):
    start = len(ros.diagnostics)
    # A measurement with no estimates within estimate_age samples: it waits for them.
    send_sample(ros, 50, estimates=False)
    assert wait_for(lambda: any('no observer estimates for' in status.message
                                for status in statuses(ros, start)))
    send_sample(ros, 51)
    assert wait_for(lambda: 51 in samples_of(ros, stale))
    # Sample 50 was skipped (its deadline passed): counted as such, not as a dropped message.
    controller = ros.nodes[CONTROLLER]
    assert controller.sequence.counts['skipped_no_estimates'] == 1
    assert not controller.dropped
    values = controller.diagnostic_values()
    assert values['samples skipped_no_estimates'] == 1
    assert 'messages dropped' not in controller.status().message


def test_commands_resume_and_say_so(ros, stale):
    silent = len(ros.commands)
    assert wait_for(lambda: msg_adapters.STALE_SAMPLE in samples_of(ros, silent))
    send_sample(ros, 100)
    assert wait_for(lambda: 100 in samples_of(ros, stale))
    assert wait_for(lambda: any(log.name == CONTROLLER and 'commands resumed at sample 100'
                                in log.msg for log in ros.logs))
    warnings = [log for log in ros.logs if log.name == CONTROLLER and log.level == Log.WARN
                and 'zero valve command' in log.msg]
    assert warnings   # the change to stale was logged


def test_a_held_executor_does_not_stop_the_zero_commands(ros, stale):
    controller = ros.nodes[CONTROLLER]
    release = threading.Event()
    held = threading.Event()

    def slow_callback():   # holds the only executor thread, as a huge message once did
        held.set()
        release.wait(20.0)
    blocker = threading.Thread(target=ros.run_in_executor, args=(slow_callback,),
                               kwargs={'timeout': 30.0}, daemon=True)
    blocker.start()
    try:
        assert held.wait(10.0)
        before = controller.watchdog.zero_commands
        assert wait_for(lambda: controller.watchdog.zero_commands >= before + 3)
        assert blocker.is_alive()   # the executor is still held
    finally:
        release.set()
        blocker.join(30.0)
    start = len(ros.commands)
    assert wait_for(lambda: msg_adapters.STALE_SAMPLE in samples_of(ros, start))
