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
Parameters of the nodes through the rcl_interfaces services that ``ros2 param`` calls.

cascade_controller and edob_observer run in-process (own Context, a leased
ROS_DOMAIN_ID, localhost discovery, no plant); a probe node calls /<node>/describe_parameters,
list_parameters, get_parameters, set_parameters and set_parameters_atomically. A change that
is accepted must reach the node's snapshot and the next sample: the controller's sample
method (``compute``, the one its subscriptions call) is run in the executor for the same
inputs before and after, and the command it publishes on /valve_controller/commands is
compared with the core's law evaluated with the old and the new gains. A refused change must
come back with its reason and leave the snapshot object as it was.
"""

import functools
import math
import os

from edob_hydraulics.core import config
from edob_hydraulics.core.laws import cascade
from edob_hydraulics.core.trajectory import trajectory_from_parameters
from edob_hydraulics.nodes.controller import ControllerNode
from edob_hydraulics.nodes.edob_observer import EdobObserver
import msg_adapters
import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import (DescribeParameters, GetParameters, ListParameters,
                                SetParameters, SetParametersAtomically)
from rclpy.parameter import Parameter, parameter_value_to_python
from ros_harness import Harness, wait_for
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.ros

CONTROLLER = 'cascade_controller'
OBSERVER = 'edob_observer'
SAMPLE = 500                         # the sample fed to the controller, t = 0.5 s
# Inputs of that sample: 0.1 mm and 1 mm/s off the reference, unsaturated command.
POSITION_OFFSET = 1.0e-4
VELOCITY_OFFSET = 1.0e-3
PRESSURES = (5.0e6, 9.0e6)
# Estimates after the velocity estimate (which is the reference velocity): b1, b2, d, F_l.
ESTIMATES = (3.54e6, 2.45e6, 0.0, 1000.0)
SERVICES = {'describe': ('describe_parameters', DescribeParameters),
            'get': ('get_parameters', GetParameters),
            'list': ('list_parameters', ListParameters),
            'set': ('set_parameters', SetParameters),
            'atomic': ('set_parameters_atomically', SetParametersAtomically)}
RESTORED = ('controller.k', 'controller.c1', 'controller.c2', 'controller.c3',
            'controller.acceleration_source', 'observer.k13', 'observer.disturbance_min',
            'observer.disturbance_max', 'trajectory.kind', 'trajectory.csv_file',
            'state_timeout_samples')
SECRET = 'hunter2-secret'


@pytest.fixture(scope='module')
def ros(ros_domain):
    """Run both nodes and a probe with parameter clients and a valve-command subscription."""
    # No start blend (trajectory.blend_time 0): the probe's samples are not where the
    # reference starts, and these tests compare the law's output with the raw reference.
    harness = Harness(ros_domain, {
        CONTROLLER: functools.partial(ControllerNode, CONTROLLER, parameter_overrides=[
            Parameter('trajectory.blend_time', value=0.0)]),
        OBSERVER: EdobObserver})
    try:
        probe = harness.probe
        harness.clients = {
            (role, kind): probe.create_client(service_type, f'/{role}/{service}')
            for role in (CONTROLLER, OBSERVER)
            for kind, (service, service_type) in SERVICES.items()}
        harness.commands = []
        probe.create_subscription(Float64MultiArray, '/valve_controller/commands',
                                  harness.commands.append, 1000)
        harness.start()
        controller = harness.nodes[CONTROLLER]
        assert wait_for(lambda: controller.pub_command.get_subscription_count() >= 1)
    except BaseException:
        harness.close()
        raise
    yield harness
    harness.close()


@pytest.fixture(autouse=True)
def restore_defaults(ros):
    """Set every parameter a test may change back to its default after the test."""
    yield
    defaults = config.parse_params_file(config.default_params_file())
    schema = config.load_schema()
    for role in (CONTROLLER, OBSERVER):
        node = ros.nodes[role]
        declared = config.node_parameters(schema, role)
        changed = [Parameter(name, value=defaults[name]) for name in RESTORED
                   if name in declared and node.value(name) != defaults[name]]
        if changed:
            response = atomic(ros, role, changed)
            assert response.result.successful, response.result.reason


def set_one(ros, role, name, value, kind=None):
    """Set one parameter through /<role>/set_parameters; return its SetParametersResult."""
    parameter = Parameter(name, kind, value) if kind else Parameter(name, value=value)
    request = SetParameters.Request(parameters=[parameter.to_parameter_msg()])
    response = ros.call(ros.clients[role, 'set'], request)
    assert len(response.results) == 1
    return response.results[0]


def atomic(ros, role, parameters):
    """Call /<role>/set_parameters_atomically with rclpy Parameters; return the response."""
    request = SetParametersAtomically.Request(
        parameters=[parameter.to_parameter_msg() for parameter in parameters])
    return ros.call(ros.clients[role, 'atomic'], request)


def get_values(ros, role, names):
    """Return ``{name: value}`` through /<role>/get_parameters."""
    response = ros.call(ros.clients[role, 'get'], GetParameters.Request(names=list(names)))
    return {name: parameter_value_to_python(value)
            for name, value in zip(names, response.values)}


def sample_inputs():
    """Return ``(measurement, estimates, reference)`` of SAMPLE for the default trajectory."""
    values = config.load_parameters()
    reference = trajectory_from_parameters(values).reference(SAMPLE * values['sample_time'])[0]
    measurement = np.array([reference[0] + POSITION_OFFSET, reference[1] + VELOCITY_OFFSET,
                            PRESSURES[0], PRESSURES[1]])
    estimates = np.array((reference[1],) + ESTIMATES)
    return measurement, estimates, reference


def expected_command(overrides):
    """Return the core law's command of SAMPLE with the defaults and ``overrides``."""
    values = dict(config.load_parameters(), **overrides)
    measurement, estimates, reference = sample_inputs()
    return cascade.control(measurement, estimates, reference, np.zeros(0),
                           cascade.build_params(values), np.empty(len(cascade.FIELDS)))


def command_of_sample(ros):
    """
    Run the controller's sample method for SAMPLE in its executor; return the command sent.

    ``compute`` takes the node's current snapshot itself, as it does for every sample; the
    command is the one that arrives on /valve_controller/commands.
    """
    controller = ros.nodes[CONTROLLER]
    measurement, estimates, _ = sample_inputs()
    start = len(ros.commands)
    stamp_ns = msg_adapters.sample_stamp_ns(SAMPLE, controller.snapshot.sample_time)
    ros.run_in_executor(controller.compute, SAMPLE, stamp_ns, measurement, estimates)

    def decoded():
        return [msg_adapters.decode_valve_command(message, controller.valve_names)
                for message in ros.commands[start:]]
    assert wait_for(lambda: any(sample == SAMPLE for sample, _, _ in decoded()))
    commands = [values[0] for sample, _, values in decoded() if sample == SAMPLE]
    assert len(commands) == 1
    return float(commands[0])


def test_describe_parameters_gives_the_schema(ros):
    names = ['controller.k', 'sample_time', 'controller.acceleration_source',
             'cylinder.mass']
    response = ros.call(ros.clients[CONTROLLER, 'describe'],
                        DescribeParameters.Request(names=names))
    schema = config.load_schema()
    described = {descriptor.name: descriptor for descriptor in response.descriptors}
    assert sorted(described) == sorted(names)
    gain = described['controller.k']
    assert gain.description == schema['controller.k'].describe()
    assert gain.description.startswith('Sliding surface slope k (eq. 19) [1/s]')
    assert gain.type == ParameterType.PARAMETER_DOUBLE
    assert not gain.read_only
    assert len(gain.floating_point_range) == 1
    assert gain.floating_point_range[0].from_value == 0.0
    assert gain.floating_point_range[0].to_value == 1.0e5
    sample_time = described['sample_time']
    assert sample_time.read_only
    assert (sample_time.floating_point_range[0].from_value,
            sample_time.floating_point_range[0].to_value) == (1.0e-4, 1.0e-2)
    assert described['cylinder.mass'].read_only
    source = described['controller.acceleration_source']
    assert source.type == ParameterType.PARAMETER_STRING
    assert source.additional_constraints == 'one of: desired, observer'
    assert list(source.floating_point_range) == []


def test_list_parameters_lists_the_nodes_parameters(ros):
    schema = config.load_schema()
    for role, own, foreign in ((CONTROLLER, 'controller.c1', 'observer.k13'),
                               (OBSERVER, 'observer.k13', 'controller.c1')):
        response = ros.call(ros.clients[role, 'list'], ListParameters.Request(depth=0))
        names = set(response.result.names)
        declared = set(config.node_parameters(schema, role))
        assert declared <= names
        assert {own, 'sample_time', 'use_sim_time'} <= names
        assert foreign not in names
    response = ros.call(ros.clients[CONTROLLER, 'list'],
                        ListParameters.Request(prefixes=['controller'], depth=0))
    assert {'controller.k', 'controller.c1', 'controller.c3'} <= set(response.result.names)
    assert 'sample_time' not in response.result.names


def test_get_parameters_gives_the_defaults(ros):
    assert get_values(ros, CONTROLLER, ['controller.k', 'controller.acceleration_source',
                                        'valve_names']) == {
        'controller.k': 320.0, 'controller.acceleration_source': 'desired',
        'valve_names': ['servo_valve']}


def test_gain_change_takes_effect_at_the_next_sample(ros):
    controller = ros.nodes[CONTROLLER]
    assert controller.snapshot.params.c3 == 160.0
    before = command_of_sample(ros)
    assert before == pytest.approx(expected_command({}), rel=1e-12, abs=1e-15)
    result = set_one(ros, CONTROLLER, 'controller.c3', 400.0)
    assert result.successful, result.reason
    assert controller.snapshot.params.c3 == 400.0
    assert get_values(ros, CONTROLLER, ['controller.c3']) == {'controller.c3': 400.0}
    after = command_of_sample(ros)
    assert after == pytest.approx(expected_command({'controller.c3': 400.0}), rel=1e-12,
                                  abs=1e-15)
    assert abs(after - before) > 0.1   # the same inputs: -0.21 V instead of 0.14 V


def test_atomic_change_applies_all_gains_together(ros):
    controller = ros.nodes[CONTROLLER]
    gains = {'controller.k': 640.0, 'controller.c1': 300.0, 'controller.c2': 20.0,
             'controller.c3': 400.0}
    response = atomic(ros, CONTROLLER, [Parameter(name, value=value)
                                        for name, value in gains.items()])
    assert response.result.successful, response.result.reason
    params = controller.snapshot.params
    assert (params.k, params.c1, params.c2, params.c3) == (640.0, 300.0, 20.0, 400.0)
    assert get_values(ros, CONTROLLER, list(gains)) == gains
    assert command_of_sample(ros) == pytest.approx(expected_command(gains), rel=1e-12,
                                                   abs=1e-15)


def test_atomic_change_with_one_invalid_value_applies_none(ros):
    controller = ros.nodes[CONTROLLER]
    snapshot = controller.snapshot
    response = atomic(ros, CONTROLLER, [Parameter('controller.k', value=500.0),
                                        Parameter('controller.c1', value=-1.0),
                                        Parameter('controller.c3', value=300.0)])
    assert not response.result.successful
    assert 'controller.c1' in response.result.reason
    assert 'out of range' in response.result.reason
    assert controller.snapshot is snapshot
    assert (snapshot.params.k, snapshot.params.c1, snapshot.params.c3) == (320.0, 380.0, 160.0)
    assert get_values(ros, CONTROLLER, ['controller.k', 'controller.c3']) == {
        'controller.k': 320.0, 'controller.c3': 160.0}
    response = atomic(ros, CONTROLLER, [Parameter('controller.k', value=500.0),
                                        Parameter('controller.acceleration_source',
                                                  value='bogus')])
    assert not response.result.successful
    assert "'bogus' is not one of desired, observer" in response.result.reason
    assert controller.snapshot is snapshot


@pytest.mark.parametrize('name, kind, value, reason', [
    ('controller.k', Parameter.Type.DOUBLE, -1.0, 'Parameter controller.k out of range'),
    ('controller.c3', Parameter.Type.DOUBLE, math.nan, 'Parameter controller.c3 out of range'),
    ('controller.c3', Parameter.Type.DOUBLE, math.inf, 'Parameter controller.c3 out of range'),
    ('controller.c1', Parameter.Type.INTEGER, 5,
     "Wrong parameter type, expected 'Type.DOUBLE' got 'Type.INTEGER'"),
    ('controller.c2', Parameter.Type.STRING, '10.0',
     "Wrong parameter type, expected 'Type.DOUBLE' got 'Type.STRING'"),
    ('controller.acceleration_source', Parameter.Type.STRING, 'bogus',
     "controller.acceleration_source: 'bogus' is not one of desired, observer"),
    ('controller.acceleration_source', Parameter.Type.DOUBLE, 1.0,
     "Wrong parameter type, expected 'Type.STRING' got 'Type.DOUBLE'"),
    # A reference beyond the 0.7 m stroke (what ros2 param set ... trajectory.offset 5.0 does).
    ('trajectory.offset', Parameter.Type.DOUBLE, 5.0,
     'trajectory.offset and trajectory.amplitude: the reference spans [4.875, 5.125] m, '
     'beyond [0.01, 0.69] m'),
    ('trajectory.amplitude', Parameter.Type.DOUBLE, 0.17,
     'trajectory.offset and trajectory.amplitude: the reference spans [0.005, 0.345] m'),
])
def test_invalid_value_is_refused_with_its_reason(ros, name, kind, value, reason):
    controller = ros.nodes[CONTROLLER]
    snapshot = controller.snapshot
    old = get_values(ros, CONTROLLER, [name])
    result = set_one(ros, CONTROLLER, name, value, kind)
    assert not result.successful
    assert reason in result.reason
    assert controller.snapshot is snapshot
    assert controller.snapshot.params == snapshot.params
    assert get_values(ros, CONTROLLER, [name]) == old


@pytest.mark.parametrize('role, name, value', [
    (CONTROLLER, 'sample_time', 0.002),
    (CONTROLLER, 'cylinder.mass', 100.0),
    (CONTROLLER, 'topics.measurement', '/elsewhere'),
    (OBSERVER, 'sample_time', 0.002),
    (OBSERVER, 'observer.initial_b1', 1.0e6),
])
def test_read_only_parameter_is_refused(ros, role, name, value):
    node = ros.nodes[role]
    snapshot = node.snapshot
    old = get_values(ros, role, [name])
    result = set_one(ros, role, name, value)
    assert not result.successful
    assert result.reason == f'Trying to set a read-only parameter: {name}.'
    assert 'read-only' in result.reason
    assert node.snapshot is snapshot
    assert get_values(ros, role, [name]) == old


def test_observer_gain_change_takes_effect(ros):
    observer = ros.nodes[OBSERVER]
    assert observer.snapshot.k13 == 6.0e6
    result = set_one(ros, OBSERVER, 'observer.k13', 3.0e6)
    assert result.successful, result.reason
    assert observer.snapshot.k13 == 3.0e6
    assert observer.value('observer.k13') == 3.0e6
    assert get_values(ros, OBSERVER, ['observer.k13']) == {'observer.k13': 3.0e6}


def test_observer_consistency_rule_is_enforced(ros):
    observer = ros.nodes[OBSERVER]
    result = set_one(ros, OBSERVER, 'observer.disturbance_min', 0.0)
    assert result.successful, result.reason   # 0 N is still below the default dmax
    snapshot = observer.snapshot
    default_max = config.load_parameters()['observer.disturbance_max']
    assert default_max > 0.0
    assert (snapshot.disturbance_min, snapshot.disturbance_max) == (0.0, default_max)
    result = set_one(ros, OBSERVER, 'observer.disturbance_max', 0.0)
    assert not result.successful
    assert result.reason == ('observer.disturbance_min (0 N) must be below '
                             'observer.disturbance_max (0 N)')
    assert observer.snapshot is snapshot
    response = atomic(ros, OBSERVER, [Parameter('observer.disturbance_min', value=-1.0e3),
                                      Parameter('observer.disturbance_max', value=0.0),
                                      Parameter('observer.k13', value=1.0e6)])
    assert response.result.successful, response.result.reason   # -1e3 < 0 together
    assert (observer.snapshot.disturbance_min, observer.snapshot.disturbance_max,
            observer.snapshot.k13) == (-1.0e3, 0.0, 1.0e6)


def secret_files(tmp_path):
    """Return files a trajectory CSV must not be: their contents must never come back."""
    passwd = tmp_path / 'passwd'
    passwd.write_text(f'root:x:0:0:{SECRET}:/root:/bin/bash\n')
    header = tmp_path / 'header.csv'
    header.write_text(f'time,{SECRET}\n0,1\n1,2\n')
    return [str(passwd), str(header), '/etc/passwd', '/proc/self/environ', '/dev/zero']


def lines_of(path):
    """Return the lines (or NUL-separated entries) of a readable file, else []."""
    try:
        with open(path, 'rb') as stream:
            if not os.path.isfile(path):
                return []
            text = stream.read(1 << 20).decode('utf-8', 'replace')
    except OSError:
        return []
    return [line for line in text.replace('\0', '\n').splitlines() if len(line) > 3]


def test_a_trajectory_file_refusal_never_echoes_its_contents(ros, tmp_path):
    controller = ros.nodes[CONTROLLER]
    snapshot = controller.snapshot
    for path in secret_files(tmp_path):
        if not os.path.exists(path):
            continue
        # The service path of `ros2 param set ... csv_file`, then `... kind csv`.
        assert set_one(ros, CONTROLLER, 'trajectory.csv_file', path).successful
        result = set_one(ros, CONTROLLER, 'trajectory.kind', 'csv')
        assert not result.successful, path
        assert path in result.reason
        assert SECRET not in result.reason
        reason = result.reason.replace(path, '')
        assert [line for line in lines_of(path) if line in reason] == [], path
        assert controller.snapshot.trajectory == snapshot.trajectory
        response = atomic(ros, CONTROLLER, [Parameter('trajectory.kind', value='csv'),
                                            Parameter('trajectory.csv_file', value=path)])
        assert not response.result.successful
        assert SECRET not in response.result.reason


def test_state_timeout_is_bounded_in_samples(ros):
    controller = ros.nodes[CONTROLLER]
    for value in (1000, 1, 0):
        result = set_one(ros, CONTROLLER, 'state_timeout_samples', value)
        assert not result.successful
        assert 'state_timeout_samples out of range' in result.reason
    result = set_one(ros, CONTROLLER, 'state_timeout_samples', 10.0, Parameter.Type.DOUBLE)
    assert not result.successful
    assert controller.value('state_timeout_samples') == 50


def test_the_watchdog_period_follows_the_timeout(ros):
    controller = ros.nodes[CONTROLLER]
    thread = controller.watchdog_thread
    sample_time = controller.value('sample_time')
    assert wait_for(lambda: thread.period == pytest.approx(50 * sample_time / 2.0))
    assert set_one(ros, CONTROLLER, 'state_timeout_samples', 4).successful
    assert wait_for(lambda: thread.period == pytest.approx(4 * sample_time / 2.0))
