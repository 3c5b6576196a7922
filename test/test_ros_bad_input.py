"""
Malformed input to edob_observer and cascade_controller: dropped, counted, never passed on.

Both nodes run in-process (own Context, own ROS_DOMAIN_ID in 100-139, localhost discovery,
no plant). A probe node publishes hand-made broken messages on their input topics (NaN and
infinite values, wrong lengths, wrong layout labels, no layout, invalid sample stamps), then
a valid sample, and records every message
on the nodes' output topics and /diagnostics. It shows that each broken message is dropped
and counted under its topic and reason, that /diagnostics reports the counts, that a valid
sample after them still gets a finite command, and that once the state stops arriving for
longer than ``state_timeout`` the controller sends the zero command (sample -1) and says why.
No message either node publishes holds a non-finite value.

The probe publishes on two of the topics it records (the estimates and the sliding
variable), so it sets aside the messages it sent itself (same layout and the same data bits).
"""

import functools
import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from edob_hydraulics.nodes import base
from edob_hydraulics.nodes.controller import ControllerNode
from edob_hydraulics.nodes.edob_observer import EdobObserver
import msg_adapters
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from ros_harness import domain_id, Harness, wait_for
from std_msgs.msg import Float64MultiArray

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


def broken_measurements():
    """Return ``[(message, reason)]``: measurements that both nodes must drop."""
    layout = msg_adapters.MEASUREMENT
    swapped = layout.labels[:3] + layout.labels[:2:-1]
    plain = Float64MultiArray(data=[2.0, 0.0, 2.0e6] + list(MEASURED))   # no layout at all
    return [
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
def ros():
    """Run both nodes and a probe that publishes their inputs and records their outputs."""
    harness = Harness(domain_id(100, 40), {
        OBSERVER: EdobObserver, CONTROLLER: functools.partial(ControllerNode, CONTROLLER)})
    try:
        probe = harness.probe
        harness.publishers = {
            topic: probe.create_publisher(message_type, topic, base.DATA_QOS)
            for topic, message_type in ((MEASUREMENT, Float64MultiArray),
                                        (ESTIMATES, Float64MultiArray),
                                        (SLIDING, Float64MultiArray))}
        harness.sent = set()   # content() of the arrays the probe published itself
        harness.received = {topic: [] for topic in OUTPUTS + ('/diagnostics',)}
        for topic, received in harness.received.items():
            message_type = DiagnosticArray if topic == '/diagnostics' else Float64MultiArray
            probe.create_subscription(message_type, topic, received.append, base.LOOP_QOS)
        harness.parameter_client = probe.create_client(
            SetParameters, f'/{CONTROLLER}/set_parameters')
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
    """Raise state_timeout, publish a valid sample; return the received counts."""
    set_state_timeout(ros, 10.0)
    start = {topic: len(received) for topic, received in ros.received.items()}
    publish(ros, MEASUREMENT, measurement(VALID_SAMPLE))
    assert wait_for(lambda: VALID_SAMPLE in command_samples(ros, start[COMMANDS]))
    return start


def set_state_timeout(ros, value):
    """Set the controller's state_timeout through /cascade_controller/set_parameters."""
    request = SetParameters.Request(
        parameters=[Parameter('state_timeout', value=value).to_parameter_msg()])
    result = ros.call(ros.parameter_client, request).results[0]
    assert result.successful, result.reason
    assert ros.nodes[CONTROLLER].value('state_timeout') == value


def command_samples(ros, start):
    """Return the samples of the valve commands received from index ``start``."""
    return [msg_adapters.decode_valve_command(message, VALVES)[0]
            for message in ros.received[COMMANDS][start:]]


@pytest.fixture(scope='module')
def timed_out(ros, valid_sample):
    """After the valid sample, lower state_timeout and wait for the watchdog's zero command."""
    after_command = len(ros.received[COMMANDS])
    set_state_timeout(ros, 0.2)
    assert wait_for(lambda: msg_adapters.STALE_SAMPLE in command_samples(ros, after_command))
    return after_command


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
    samples = command_samples(ros, 0)[:end[COMMANDS]]
    assert set(samples) <= {msg_adapters.STALE_SAMPLE}   # only the watchdog's zero commands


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
    assert f'{total} malformed messages dropped' in status.message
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


def test_controller_commands_zero_after_the_state_stops(ros, timed_out):
    commands = [msg_adapters.decode_valve_command(message, VALVES)
                for message in ros.received[COMMANDS][timed_out:]]
    zero = next(command for command in commands if command[0] == msg_adapters.STALE_SAMPLE)
    assert zero[1] == 0
    assert list(zero[2]) == [0.0]
    start = len(ros.received['/diagnostics'])

    def stale_reports():
        return [status for status in diagnostics_of(ros, CONTROLLER, start)
                if 'no state' in status.message]
    assert wait_for(lambda: stale_reports())
    status = stale_reports()[0]
    assert status.level == DiagnosticStatus.WARN
    assert 'state_timeout 0.2 s): zero valve command' in status.message
    assert 'no observer estimates' not in status.message
    values = {value.key: value.value for value in status.values}
    assert values['sample'] == str(VALID_SAMPLE)
    assert int(values['zero_commands_sent']) >= 1


def test_no_node_publishes_a_non_finite_value(ros, timed_out):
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
            if value.key not in ('sample', 'commands_sent', 'zero_commands_sent') and \
                    not value.key.startswith(('dropped ', 'condition ', 'samples ')):
                assert math.isfinite(float(value.value)), value.key
