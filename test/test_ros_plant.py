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
plant_sim's own safety: command timeout, watchdog commands, stalls, a non-finite state.

plant_sim runs in-process (own Context, a leased ROS_DOMAIN_ID, localhost discovery);
the probe plays the controller. In realtime, one +2 V command and then silence must end with
the valve at 0 V after ``command_timeout_samples`` sample times, said on the log and on
/diagnostics (ERROR), and the rod at rest inside its stroke (the defect: it ran on at
0.1 m/s into the end stop); a controller's watchdog command (sample -1) closes the valve at
once. In lockstep, an unanswered sample is reported as a stall. A state that is no longer
finite stops the plant with one line and exit code 1, publishing nothing non-finite.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from edob_hydraulics.core import plant as core_plant
from edob_hydraulics.nodes import base
from edob_hydraulics.nodes.plant_sim import PlantSim
import msg_adapters
import numpy as np
import pytest
from rcl_interfaces.msg import Log
import rclpy
from rclpy.parameter import Parameter
from ros_harness import Harness, wait_for
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.ros

PLANT = 'plant_sim'
VALVES = ('servo_valve',)
MEASUREMENT = '/cylinder/measurement'
COMMANDS = '/valve_controller/commands'
STROKE = 0.7
OPEN_COMMAND = 2.0   # [V] moves the rod at about 0.1 m/s


def plant_harness(domain, **overrides):
    """Return a started Harness of plant_sim with parameter ``overrides`` and a probe."""
    parameters = [Parameter(name, value=value) for name, value in overrides.items()]
    harness = Harness(domain, {
        PLANT: lambda context: PlantSim(context=context, parameter_overrides=parameters)})
    try:
        probe = harness.probe
        harness.command_publisher = probe.create_publisher(Float64MultiArray, COMMANDS,
                                                           base.DATA_QOS)
        harness.measurements, harness.diagnostics, harness.logs = [], [], []
        probe.create_subscription(Float64MultiArray, MEASUREMENT, harness.measurements.append,
                                  base.REALTIME_QOS if overrides.get('clock_mode') ==
                                  'realtime' else base.LOOP_QOS)
        probe.create_subscription(DiagnosticArray, '/diagnostics', harness.diagnostics.append,
                                  base.LOOP_QOS)
        probe.create_subscription(Log, '/rosout', harness.logs.append, base.LOOP_QOS)
        harness.start()
        assert wait_for(lambda: harness.command_publisher.get_subscription_count() >= 1)
    except BaseException:
        harness.close()
        raise
    return harness


def measured(ros, start=0):
    """Return ``(sample, position, velocity)`` of the measurements from index ``start``."""
    decoded = [msg_adapters.decode_stamped(message, msg_adapters.MEASUREMENT)
               for message in list(ros.measurements[start:])]
    return [(sample, values[0], values[1]) for sample, _, values in decoded]


def statuses(ros, start=0):
    """Return plant_sim's statuses on /diagnostics from index ``start``."""
    return [status for array in list(ros.diagnostics[start:]) for status in array.status
            if status.name == f'{PLANT}: status']


def command(ros, sample, value):
    """Publish a valve command of ``sample`` from the probe."""
    ros.command_publisher.publish(msg_adapters.encode_valve_command(
        VALVES, [value], sample, 0 if sample < 0 else msg_adapters.sample_stamp_ns(sample,
                                                                                   0.001)))


@pytest.fixture(scope='module')
def realtime(ros_domain):
    """plant_sim in realtime, started, after one +2 V command and then silence."""
    ros = plant_harness(ros_domain, clock_mode='realtime', start_delay=0.0)
    try:
        sequence = ros.nodes[PLANT].sequence
        # No command since the start: the first timeout; then the one command.
        assert wait_for(lambda: sequence.figures()['command_timeouts'] == 1)
        ros.logs_before = len(ros.logs)
        ros.after_command = len(ros.measurements)
        # Labelled with the plant's present sample, as a controller answers it: a label
        # older than the command timeout would be dropped as stale.
        command(ros, sequence.sample, OPEN_COMMAND)
        assert wait_for(lambda: sequence.figures()['command_timeouts'] == 2)
    except BaseException:
        ros.close()
        raise
    yield ros
    ros.close()


def test_silence_after_one_command_closes_the_valve_and_says_so(realtime):
    def timeout_logs():
        return [log for log in list(realtime.logs[realtime.logs_before:])
                if log.name == PLANT and 'valve at its safe value 0 V' in log.msg]
    assert wait_for(timeout_logs)
    log = timeout_logs()[0]
    assert log.level == Log.WARN
    assert 'no valve command for 5 sample times' in log.msg
    assert wait_for(lambda: any(status.level == DiagnosticStatus.ERROR and
                                'valve at its safe value 0 V' in status.message
                                for status in statuses(realtime)))
    node = realtime.nodes[PLANT]
    assert node.sequence.timed_out
    assert node.sequence.figures()['commands_received'] == 1


def test_the_rod_comes_to_rest_inside_its_stroke(realtime):
    start = len(realtime.measurements)
    assert wait_for(lambda: len(realtime.measurements) >= start + 300)   # 0.3 s later
    samples = measured(realtime, realtime.after_command)
    moving = max(abs(velocity) for _, _, velocity in samples)
    assert moving > 1.0e-3   # the +2 V command did move it
    _, position, velocity = measured(realtime)[-1]
    assert abs(velocity) < 1.0e-3
    assert 0.0 < position < STROKE
    assert abs(position - samples[0][1]) < 0.01   # a few samples of motion, not a run


def test_a_watchdog_command_closes_the_valve_at_once(realtime):
    node = realtime.nodes[PLANT]
    figures = node.sequence.figures
    timeouts = figures()['command_timeouts']
    command(realtime, node.sequence.sample, OPEN_COMMAND)    # moving again, timeout cleared
    command(realtime, msg_adapters.STALE_SAMPLE, 3.0)   # its value does not matter
    assert wait_for(lambda: figures()['watchdog_commands'] == 1)
    assert figures()['commands_received'] == 2
    # Held at the safe value at once; not a fresh command: the timeout still runs out.
    assert node.sequence.held == 0.0
    assert wait_for(lambda: figures()['command_timeouts'] == timeouts + 1)


def test_a_command_beyond_the_valve_or_stale_is_dropped_and_counted(realtime):
    """1e308 V is malformed, not clamped to 10 V; sample 5 replayed now answers nothing."""
    node = realtime.nodes[PLANT]
    held = node.sequence.held
    received = node.sequence.figures()['commands_received']
    sample = measured(realtime)[-1][0]
    command(realtime, sample, 1e308)
    assert wait_for(lambda: node.dropped['valve_command: out_of_range'] == 1)
    command(realtime, 5, 2.0)
    assert wait_for(lambda: node.dropped['valve_command: stale_label'] == 1)
    assert node.sequence.held == held
    assert node.sequence.figures()['commands_received'] == received


def test_an_unanswered_lockstep_sample_is_reported_as_stalled(lease_domain):
    ros = plant_harness(lease_domain(), start_delay=0.0, lockstep_resend_period=0.05)
    try:
        assert wait_for(lambda: len(ros.measurements) >= 1)
        assert wait_for(lambda: any('stalled: no command for sample 0' in status.message
                                    for status in statuses(ros)))
        status = next(status for status in statuses(ros) if 'stalled' in status.message)
        assert status.level == DiagnosticStatus.WARN
        assert {sample for sample, _, _ in measured(ros)} == {0}   # resent, never advanced
        command(ros, 0, 0.0)
        assert wait_for(lambda: any(sample == 1 for sample, _, _ in measured(ros)))
    finally:
        ros.close()


def test_a_non_finite_state_stops_the_plant_with_one_line(monkeypatch, lease_domain):
    real_step = core_plant.step

    def diverging_step(state, command, params):
        clamped = real_step(state, command, params)
        state[1] = np.nan
        return clamped
    ros = plant_harness(lease_domain(), start_delay=0.0)
    try:
        node = ros.nodes[PLANT]
        assert wait_for(lambda: len(ros.measurements) >= 1)
        monkeypatch.setattr(core_plant, 'step', diverging_step)
        command(ros, 0, 1.0)
        assert wait_for(lambda: not ros.context.ok())
        assert node.exit_code == 1
        assert node.has_condition('non_finite_state')
        assert all(sample == 0 for sample, _, _ in measured(ros))   # nothing after it
        for message in ros.measurements:
            assert np.all(np.isfinite(message.data))
    finally:
        ros.close()


def test_a_timer_due_after_the_run_ended_does_nothing(lease_domain):
    """finish() shuts the context down; a watch or tick already due must not raise then."""
    for clock_mode in ('lockstep', 'realtime'):
        ros = plant_harness(lease_domain(), clock_mode=clock_mode, start_delay=0.0)
        try:
            node = ros.nodes[PLANT]
            node.sequence.finished = True
            rclpy.try_shutdown(context=ros.context)
            if clock_mode == 'lockstep':
                node.lockstep_watch()   # raised RCLError: the publisher's context is invalid
            else:
                node.realtime_tick()
        finally:
            ros.close()
