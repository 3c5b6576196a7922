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
Malformed input to edob_observer and cascade_controller: dropped, counted, never passed on.

Both nodes run in-process (own Context, a leased ROS_DOMAIN_ID, localhost discovery,
no plant, lockstep). A probe node publishes hand-made broken messages on their input topics
(NaN and infinite values, wrong lengths, wrong layout labels, no layout, invalid sample
stamps, 200 000 labels, physically impossible values), then a valid sample, then forged
counters and a restarted counter, and records every message on the nodes' output topics,
/diagnostics and /rosout. It shows that each broken message is dropped and counted under its
topic and reason, that /diagnostics reports the counts and the log says so at most once per
reason and period, that a valid sample after them still gets a finite command, that a forged
counter cannot freeze the loop and a restarted one starts it over at once, and that in
lockstep the watchdog reports an idle loop (OK) without zero commands. No message either
node publishes holds a non-finite value.

The probe publishes on two of the topics it records (the estimates and the sliding
variable), so it sets aside the messages it sent itself (same layout and the same data bits).
"""

import functools
import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from edob_hydraulics.core import input_limits
from edob_hydraulics.nodes import base
from edob_hydraulics.nodes.controller import ControllerNode
from edob_hydraulics.nodes.edob_observer import EdobObserver
import msg_adapters
import numpy as np
import pytest
from rcl_interfaces.msg import Log
from ros_harness import Harness, wait_for
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

pytestmark = pytest.mark.ros

CONTROLLER = 'cascade_controller'
OBSERVER = 'edob_observer'
SAMPLE_TIME = 0.001
VALVES = ('servo_valve',)
VALID_SAMPLE = 10
# A measurement at rest at the start of the slow sinusoid (xd(0) = 0.05 m).
POSITION, VELOCITY, PRESSURES, SUPPLY = 0.05, 0.0, (3.0e6, 5.88e6), 2.5e7
MEASURED = (POSITION, VELOCITY) + PRESSURES + (SUPPLY,)
MEASUREMENT = '/cylinder/measurement'
ESTIMATES = '/edob_observer/estimates'
COMMANDS = '/valve_controller/commands'
STATE = '/controller/state'
SLIDING = '/controller/sliding_variable'
REFERENCE = '/reference'
OUTPUTS = (ESTIMATES, COMMANDS, STATE, SLIDING, REFERENCE)
CASCADE_STATE = msg_adapters.controller_state_layout('cascade')


def stamp(sample):
    """Return the lockstep stamp [ns] of a sample."""
    return msg_adapters.sample_stamp_ns(sample, SAMPLE_TIME)


def measurement(sample):
    """Return a valid measurement of a sample."""
    return msg_adapters.encode_stamped(msg_adapters.MEASUREMENT, sample, stamp(sample), MEASURED)


def stamped(layout, sample, values, data=None, labels=None):
    """Return a valid stamped array, then replace its ``data`` or its labels if given."""
    message = msg_adapters.encode_stamped(layout, sample, stamp(sample), values)
    if data is not None:
        message.data = [float(value) for value in data]
    if labels is not None:
        for dim, label in zip(message.layout.dim, labels):
            dim.label = label
    return message


def with_data(message, index, value):
    """Return ``message`` with ``data[index]`` replaced (NaN cannot go through the encoder)."""
    data = list(message.data)
    data[index] = value
    message.data = data
    return message


def huge(sample):
    """Return a measurement of ``sample`` whose layout has 200 000 labels (megabytes)."""
    message = measurement(sample)
    message.layout.dim = [MultiArrayDimension(label=f'x{index}', size=1, stride=1)
                          for index in range(200_000)]
    return message


def impossible(index, value, sample=2):
    """Return a measurement whose value at ``index`` cannot be physical, though finite."""
    values = list(MEASURED)
    values[index] = value
    return msg_adapters.encode_stamped(msg_adapters.MEASUREMENT, sample, stamp(sample), values)


def broken_measurements():
    """Return ``[(message, reason)]``: measurements that both nodes must drop."""
    layout = msg_adapters.MEASUREMENT
    swapped = layout.labels[:3] + layout.labels[:2:-1]
    plain = Float64MultiArray(data=[2.0, 0.0, 2.0e6] + list(MEASURED))   # no layout at all
    out_of_range = input_limits.OUT_OF_RANGE
    return [
        (huge(2), 'too_large'),
        (impossible(1, 5.0), out_of_range),                  # |x2| above max_speed
        (impossible(2, 2.1 * SUPPLY), out_of_range),         # P1 above 2 Ps
        (impossible(3, -1.0e5), out_of_range),               # P2 below 0
        (impossible(4, 1.0e301), out_of_range),              # Ps
        (with_data(measurement(2), 3, math.nan), 'non_finite'),
        (with_data(measurement(2), 6, math.inf), 'non_finite'),
        (stamped(layout, 2, MEASURED, data=[2.0, 0.0, 2.0e6] + list(MEASURED[:4])),
         'wrong_length'),
        (stamped(layout, 2, MEASURED, labels=swapped), 'wrong_layout'),
        (stamped(msg_adapters.CHAMBER_PRESSURES, 2, PRESSURES), 'wrong_layout'),
        (plain, 'wrong_layout'),
        (with_data(measurement(2), 0, 2.5), 'bad_stamp'),
        (with_data(measurement(2), 0, -2.0), 'bad_stamp'),
        (with_data(measurement(2), 2, 1.0e9), 'bad_stamp'),
    ]


def broken_estimates():
    """Return ``[(message, reason)]``: estimates that the controller must drop."""
    layout = msg_adapters.ESTIMATES
    values = (0.0, 3.54e6, 2.45e6, 0.0, 0.0)
    return [
        (with_data(stamped(layout, 3, values), 6, math.nan), 'non_finite'),
        (stamped(layout, 3, values, data=[3.0, 0.0, 3.0e6] + list(values) + [0.0]),
         'wrong_length'),
        (stamped(CASCADE_STATE, 3, (0.0,) * 5), 'wrong_layout'),
        (with_data(stamped(layout, 3, values), 2, 3.0e6 + 0.5), 'bad_stamp'),
    ]


def broken_sliding_variables():
    """Return ``[(message, reason)]``: sliding variables (eq. 26) the observer must drop."""
    layout = msg_adapters.SLIDING_VARIABLE
    renamed = layout.labels[:3] + ('s',)
    return [
        (with_data(stamped(layout, 4, (0.03,)), 3, math.nan), 'non_finite'),
        (stamped(layout, 4, (0.03,), labels=renamed), 'wrong_layout'),
        (stamped(CASCADE_STATE, 4, (0.1, 1.0e-4, 0.03, 0.0, 0.0)), 'wrong_layout'),
        (stamped(layout, 4, (0.03,), data=[4.0, 0.0, 4.0e6]), 'wrong_length'),
        (with_data(stamped(layout, 4, (0.03,)), 0, -4.0), 'bad_stamp'),
        (stamped(layout, 4, (1.0e301,)), input_limits.OUT_OF_RANGE),
    ]


def expected_drops(*groups):
    """Return ``{'topic: reason': count}`` of ``(topic, [(message, reason)])`` groups."""
    counts = {}
    for topic, messages in groups:
        for _, reason in messages:
            key = f'{topic}: {reason}'
            counts[key] = counts.get(key, 0) + 1
    return counts


def content(message):
    """Return a Float64MultiArray's layout and the bits of its data: NaN equals NaN here."""
    return (tuple((dim.label, dim.size, dim.stride) for dim in message.layout.dim),
            message.layout.data_offset, np.asarray(message.data, dtype=float).tobytes())


@pytest.fixture(scope='module')
def ros(ros_domain):
    """Run both nodes and a probe that publishes their inputs and records their outputs."""
    harness = Harness(ros_domain, {
        OBSERVER: EdobObserver, CONTROLLER: functools.partial(ControllerNode, CONTROLLER)})
    try:
        probe = harness.probe
        harness.publishers = {
            topic: probe.create_publisher(message_type, topic, base.DATA_QOS)
            for topic, message_type in ((MEASUREMENT, Float64MultiArray),
                                        (ESTIMATES, Float64MultiArray),
                                        (SLIDING, Float64MultiArray))}
        harness.sent = set()   # content() of the arrays the probe published itself
        harness.received = {topic: [] for topic in OUTPUTS + ('/diagnostics', '/rosout')}
        types = {'/diagnostics': DiagnosticArray, '/rosout': Log}
        for topic, received in harness.received.items():
            probe.create_subscription(types.get(topic, Float64MultiArray), topic,
                                      received.append, base.LOOP_QOS)
        harness.start()
        observer, controller = harness.nodes[OBSERVER], harness.nodes[CONTROLLER]
        matched = (  # each input reaches both nodes, each output reaches the probe
            (harness.publishers[MEASUREMENT], 2),
            (harness.publishers[ESTIMATES], 2), (harness.publishers[SLIDING], 2),
            (observer.pub_estimates, 2), (controller.pub_state, 1),
            (controller.pub_sliding, 2),
            (controller.pub_command, 1), (controller.pub_reference, 1))
        for publisher, count in matched:
            assert wait_for(lambda: publisher.get_subscription_count() >= count), \
                publisher.topic_name
    except BaseException:
        harness.close()
        raise
    yield harness
    harness.close()


def publish(ros, topic, message):
    """Publish ``message`` from the probe and remember it as the probe's own."""
    if isinstance(message, Float64MultiArray):
        ros.sent.add(content(message))
    ros.publishers[topic].publish(message)


def diagnostics_of(ros, role, start=0):
    """Return the ``<role>: status`` entries received on /diagnostics from index ``start``."""
    return [status for array in ros.received['/diagnostics'][start:]
            for status in array.status if status.name == f'{role}: status']


@pytest.fixture(scope='module')
def bad_input(ros):
    """
    Publish every broken message; return the drop counters each node must reach.

    Also returns, under ``'end'``, how many messages the probe had received per topic once
    both nodes counted every drop: what the nodes published until then answers no sample.
    """
    measurements = broken_measurements()
    estimates, slidings = broken_estimates(), broken_sliding_variables()
    for topic, group in ((MEASUREMENT, measurements), (ESTIMATES, estimates),
                         (SLIDING, slidings)):
        for message, _ in group:
            publish(ros, topic, message)
    expected = {
        OBSERVER: expected_drops(('measurement', measurements), ('sliding_variable', slidings)),
        CONTROLLER: expected_drops(('measurement', measurements), ('estimates', estimates)),
    }
    for role, counts in expected.items():
        wait_for(lambda: ros.nodes[role].dropped == counts)
    end = {topic: len(received) for topic, received in ros.received.items()}
    return {'expected': expected, 'end': end}


@pytest.fixture(scope='module')
def valid_sample(ros, bad_input):
    """Publish a valid sample; return the received counts before it."""
    start = {topic: len(received) for topic, received in ros.received.items()}
    publish(ros, MEASUREMENT, measurement(VALID_SAMPLE))
    assert wait_for(lambda: VALID_SAMPLE in command_samples(ros, start[COMMANDS]))
    return start


def command_samples(ros, start):
    """Return the samples of the valve commands received from index ``start``."""
    return [msg_adapters.decode_valve_command(message, VALVES)[0]
            for message in ros.received[COMMANDS][start:]]


def estimated_samples(ros, start):
    """Return the samples of the observer's own estimates received from index ``start``."""
    return [msg_adapters.decode_stamped(message, msg_adapters.ESTIMATES)[0]
            for message in ros.received[ESTIMATES][start:] if content(message) not in ros.sent]


FORGED = 10 ** 15   # a counter 30 000 years ahead
FORGERIES = {'sample_jump': 1, 'inconsistent_stamp': 1}


@pytest.fixture(scope='module')
def forged(ros, valid_sample):
    """
    After the valid sample: forged counters, the next real sample, then a restarted plant.

    A counter far ahead (consistent stamp) and a stamp that is not k T are dropped; the real
    sample VALID_SAMPLE + 1 must still be computed, and sample 0 after it (a plant that
    started again) must be computed at once, from the initial state.
    """
    before = {role: dict(ros.nodes[role].dropped) for role in (OBSERVER, CONTROLLER)}
    publish(ros, MEASUREMENT, measurement(FORGED))
    publish(ros, MEASUREMENT, msg_adapters.encode_stamped(
        msg_adapters.MEASUREMENT, VALID_SAMPLE + 1, stamp(VALID_SAMPLE + 2), MEASURED))
    for role in (OBSERVER, CONTROLLER):
        node = ros.nodes[role]
        assert wait_for(lambda: all(
            node.dropped[f'measurement: {reason}'] - before[role].get(
                f'measurement: {reason}', 0) == count for reason, count in FORGERIES.items()))
    start = {topic: len(received) for topic, received in ros.received.items()}
    publish(ros, MEASUREMENT, measurement(VALID_SAMPLE + 1))
    assert wait_for(lambda: VALID_SAMPLE + 1 in command_samples(ros, start[COMMANDS]))
    restart = {topic: len(received) for topic, received in ros.received.items()}
    publish(ros, MEASUREMENT, measurement(0))
    assert wait_for(lambda: 0 in command_samples(ros, restart[COMMANDS]))
    return {'before': before, 'start': start, 'restart': restart}


def test_each_broken_message_is_dropped_and_counted(ros, bad_input):
    for role, counts in bad_input['expected'].items():
        assert ros.nodes[role].dropped == counts
    assert ros.nodes[OBSERVER].dropped['measurement: wrong_layout'] == 3
    assert ros.nodes[CONTROLLER].dropped['measurement: bad_stamp'] == 3
    assert ros.nodes[CONTROLLER].dropped['estimates: non_finite'] == 1
    assert ros.nodes[OBSERVER].dropped['sliding_variable: wrong_layout'] == 2


def test_broken_messages_produce_no_output(ros, bad_input):
    end = bad_input['end']
    for topic in (ESTIMATES, STATE, SLIDING, REFERENCE):
        own = [message for message in ros.received[topic][:end[topic]]
               if content(message) not in ros.sent]
        assert own == [], topic
    assert command_samples(ros, 0)[:end[COMMANDS]] == []   # lockstep: no zero commands


@pytest.mark.parametrize('role', [OBSERVER, CONTROLLER])
def test_diagnostics_report_the_drops(ros, bad_input, role):
    counts = bad_input['expected'][role]
    total = sum(counts.values())

    def reported():
        return [status for status in diagnostics_of(ros, role)
                if {value.key: value.value for value in status.values if
                    value.key.startswith('dropped ')} == {
                        f'dropped {key}': str(count) for key, count in counts.items()}]
    assert wait_for(lambda: reported())
    status = reported()[0]
    assert status.level == DiagnosticStatus.WARN
    assert f'{total} messages dropped' in status.message
    values = {value.key: value.value for value in status.values}
    if values['sample'] == '-1':   # nothing estimated or commanded yet: no figures of it
        assert not [key for key in values if key.endswith('_estimate')]


def test_valid_sample_still_gets_a_finite_command(ros, valid_sample):
    estimates = [msg_adapters.decode_stamped(message, msg_adapters.ESTIMATES)
                 for message in ros.received[ESTIMATES][valid_sample[ESTIMATES]:]
                 if content(message) not in ros.sent]
    assert [sample for sample, _, _ in estimates] == [VALID_SAMPLE]
    assert np.all(np.isfinite(estimates[0][2]))
    assert wait_for(lambda: len(ros.received[STATE]) > valid_sample[STATE])
    commands = [msg_adapters.decode_valve_command(message, VALVES)
                for message in ros.received[COMMANDS][valid_sample[COMMANDS]:]]
    answers = [(sample, stamp_ns, values) for sample, stamp_ns, values in commands
               if sample == VALID_SAMPLE]
    assert len(answers) == 1
    sample, stamp_ns, values = answers[0]
    assert stamp_ns == stamp(VALID_SAMPLE)
    assert values.shape == (1,) and np.isfinite(values[0])
    assert abs(values[0]) <= 10.0
    state = msg_adapters.decode_stamped(ros.received[STATE][valid_sample[STATE]],
                                        CASCADE_STATE)
    assert state[0] == VALID_SAMPLE
    assert state[2][0] == values[0]   # the state's valve_command is the command sent
    assert ros.nodes[CONTROLLER].sequence.last_computed == VALID_SAMPLE
    # The observer took s of the valid sample and advanced its state: no drop was added.
    assert wait_for(lambda: ros.nodes[OBSERVER].sequence.advanced)


def test_forged_counters_are_dropped_and_counted(ros, forged):
    for role in (OBSERVER, CONTROLLER):
        dropped = ros.nodes[role].dropped
        for reason, count in FORGERIES.items():
            key = f'measurement: {reason}'
            assert dropped[key] - forged['before'][role].get(key, 0) == count, (role, key)


def test_a_forged_counter_does_not_freeze_the_loop(ros, forged):
    after = command_samples(ros, forged['start'][COMMANDS])
    assert after[:after.index(0)] == [VALID_SAMPLE + 1]   # one command, then the restart's
    assert FORGED not in command_samples(ros, 0)
    assert FORGED not in estimated_samples(ros, 0)
    assert VALID_SAMPLE + 1 in estimated_samples(ros, forged['start'][ESTIMATES])


def test_a_restarted_counter_starts_over_at_once(ros, forged):
    for role in (OBSERVER, CONTROLLER):
        assert ros.nodes[role].sequence.counts['restart'] == 1, role
    estimates = [msg_adapters.decode_stamped(message, msg_adapters.ESTIMATES)
                 for message in ros.received[ESTIMATES][forged['restart'][ESTIMATES]:]
                 if content(message) not in ros.sent]
    assert [sample for sample, _, _ in estimates] == [0]
    values = ros.nodes[OBSERVER].parameters.values
    velocity, b1, b2, disturbance, _ = estimates[0][2]
    # The observer started over from its initial estimates (Table 2), not from sample 11's.
    assert (velocity, b1, b2, disturbance) == (
        0.0, values['observer.initial_b1'], values['observer.initial_b2'],
        values['observer.initial_d'])


@pytest.mark.parametrize('role', [OBSERVER, CONTROLLER])
def test_a_restart_is_logged_and_reported(ros, forged, role):
    def logged():
        return [log for log in ros.received['/rosout'][forged['restart']['/rosout']:]
                if log.name == role and 'plant restart at sample 0' in log.msg]
    assert wait_for(logged)
    assert logged()[0].level == Log.WARN

    def reported():
        return [status for status in diagnostics_of(ros, role, forged['restart']['/diagnostics'])
                if 'restart at sample 0: started over' in status.message]
    assert wait_for(reported)
    values = {value.key: value.value for value in reported()[0].values}
    assert values['condition restart'] == 'OK'


@pytest.mark.parametrize('role', [OBSERVER, CONTROLLER])
def test_drop_logs_are_short_and_rate_limited(ros, bad_input, role):
    def drop_logs(key):
        return [log.msg for log in ros.received['/rosout']
                if log.name == role and f'dropped a message on {key}' in log.msg]
    assert wait_for(lambda: drop_logs('measurement: too_large'))
    for key, count in bad_input['expected'][role].items():
        lines = drop_logs(key)
        assert 1 <= len(lines) <= count, key
        assert all(len(line) < 400 for line in lines), key
    # Four impossible measurements in a burst: one log line for them, not four.
    assert len(drop_logs('measurement: out_of_range')) < 4


def test_lockstep_watchdog_reports_idle_without_zero_commands(ros, valid_sample):
    def idle_reports():
        return [status for status in diagnostics_of(ros, CONTROLLER, valid_sample['/diagnostics'])
                if 'lockstep: no new sample' in status.message]
    assert wait_for(idle_reports)
    values = {value.key: value.value for value in idle_reports()[0].values}
    assert values['condition idle'] == 'OK'
    assert values['zero_commands_sent'] == '0'
    assert 'condition stale' not in values
    assert msg_adapters.STALE_SAMPLE not in command_samples(ros, 0)


def test_no_node_publishes_a_non_finite_value(ros, forged):
    decoders = {
        ESTIMATES: lambda message: msg_adapters.decode_stamped(message, msg_adapters.ESTIMATES),
        STATE: lambda message: msg_adapters.decode_stamped(message, CASCADE_STATE),
        SLIDING: lambda message: msg_adapters.decode_stamped(message,
                                                             msg_adapters.SLIDING_VARIABLE),
        REFERENCE: lambda message: msg_adapters.decode_stamped(message,
                                                               msg_adapters.REFERENCE),
        COMMANDS: lambda message: msg_adapters.decode_valve_command(message, VALVES),
    }
    for topic, decode in decoders.items():
        own = [message for message in ros.received[topic]
               if content(message) not in ros.sent]
        assert own, topic
        for message in own:
            assert np.all(np.isfinite(message.data)), topic
            decode(message)   # raises MessageError on any layout, length or stamp fault
    assert wait_for(lambda: diagnostics_of(ros, OBSERVER) and diagnostics_of(ros, CONTROLLER))
    reports = diagnostics_of(ros, OBSERVER) + diagnostics_of(ros, CONTROLLER)
    for status in reports:
        for value in status.values:
            if value.key not in ('sample', 'commands_sent', 'zero_commands_sent',
                                 'samples_at_bound') and \
                    not value.key.startswith(('dropped ', 'condition ', 'samples ')):
                assert math.isfinite(float(value.value)), value.key
