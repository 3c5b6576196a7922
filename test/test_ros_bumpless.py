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
The controller node's bumpless re-arm: it reads the bridge's safety records.

pi_controller runs in-process (own Context, a leased ROS_DOMAIN_ID, localhost discovery);
the probe plays the plant and the bridge: it publishes each sample's measurement and, once
the controller has answered it, that sample's safety record, as the bridge does. While the
records say the valve is held (the e-stop), the reference stands at the measured position
and the PI integral does not move; after the release the reference blends from there.
"""

import functools

from edob_hydraulics.bench import supervisor
from edob_hydraulics.core import config, trajectory
from edob_hydraulics.nodes import base
from edob_hydraulics.nodes.controller import ControllerNode, SAFETY
import msg_adapters
import pytest
from ros_harness import Harness, wait_for
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.ros

CONTROLLER = 'pi_controller'
START = (0.05, 0.0, 3.0e6, 5.88e6, 2.5e7)   # on the reference's start, at rest
AWAY = (0.12, 0.0, 3.0e6, 5.88e6, 2.5e7)    # where the rod stands after the e-stop
ESTOP = float(supervisor.TRIP_BITS[supervisor.ESTOP])
ARMED = 1.0   # the target's status: valve_enabled


@pytest.fixture(scope='module')
def ros(ros_domain):
    """Run the controller and a probe that plays plant and bridge."""
    harness = Harness(ros_domain, {CONTROLLER: functools.partial(ControllerNode, CONTROLLER)})
    try:
        values = config.load_parameters()
        probe = harness.probe
        harness.measurement = probe.create_publisher(
            Float64MultiArray, values['topics.measurement'], base.DATA_QOS)
        harness.safety = probe.create_publisher(
            Float64MultiArray, values['topics.bridge_safety'], base.DATA_QOS)
        harness.references, harness.states = {}, {}
        probe.create_subscription(
            Float64MultiArray, values['topics.reference'],
            lambda message: keep(harness.references, message, msg_adapters.REFERENCE),
            base.LOOP_QOS)
        controller = harness.nodes[CONTROLLER]
        probe.create_subscription(
            Float64MultiArray, values['topics.controller_state'],
            lambda message: keep(harness.states, message, controller.state_wire.layout),
            base.LOOP_QOS)
        harness.start()
        for publisher in (harness.measurement, harness.safety):
            assert wait_for(lambda: publisher.get_subscription_count() >= 1)
        assert wait_for(lambda: controller.pub_reference.get_subscription_count() >= 1)
    except BaseException:
        harness.close()
        raise
    yield harness
    harness.close()


def keep(into, message, layout):
    """Keep a stamped message's values by sample."""
    sample, _, values = msg_adapters.decode_stamped(message, layout)
    into[sample] = list(values)


def run_sample(ros, sample, measured, held):
    """Publish the measurement of ``sample``; once answered, its safety record."""
    stamp_ns = sample * 1_000_000
    ros.measurement.publish(msg_adapters.encode_stamped(
        msg_adapters.MEASUREMENT, sample, stamp_ns, measured))
    assert wait_for(lambda: sample in ros.references and sample in ros.states)
    record = [0.0, 0.0, 1.0, ESTOP if held else 0.0, ARMED, 0.0]
    ros.safety.publish(msg_adapters.encode_stamped(SAFETY, sample, stamp_ns, record))
    bumpless = ros.nodes[CONTROLLER].bumpless
    assert wait_for(lambda: bumpless.record_sample == sample)


def test_an_estop_holds_the_reference_and_the_integral_and_the_release_blends(ros):
    path = trajectory.trajectory_from_parameters(config.load_parameters())
    for sample in range(10):
        run_sample(ros, sample, START, held=False)
        assert ros.references[sample] == list(path.reference(sample * 1e-3)[0])
    for sample in range(10, 30):   # the e-stop: held from the record of sample 10 on
        run_sample(ros, sample, AWAY, held=True)
    integral = ros.states[11][2]   # up to sample 11: sample 10 ran before its record came
    for sample in range(11, 30):
        assert ros.references[sample][:2] == pytest.approx([AWAY[0], 0.0], abs=1e-12)
        assert ros.states[sample][2] == integral, 'the PI integral froze behind the hold'
    for sample in range(30, 60):   # released: the reference blends from where the rod is
        run_sample(ros, sample, AWAY, held=False)
    # Sample 30 still had the held record of 29: the blend starts there, at rest.
    assert ros.references[30][:2] == pytest.approx([AWAY[0], 0.0], abs=1e-12)
    gaps = trajectory.blend_gaps(path.reference(0.030)[0], AWAY[0], 0.0)
    expected = [trajectory.blend_reference(path.reference(sample * 1e-3)[0], gaps,
                                           sample * 1e-3 - 0.030, 2.0)
                for sample in range(31, 60)]
    for sample, row in zip(range(31, 60), expected):
        assert ros.references[sample] == pytest.approx(list(row), rel=1e-12, abs=1e-15)
    assert ros.references[59][0] == pytest.approx(AWAY[0], abs=1e-4)   # a slow start
    assert ros.nodes[CONTROLLER].bumpless.rearms == 1
