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
edob_observer reports an estimate that its projection holds at a bound.

The observer runs in-process in lockstep (own Context, a leased ROS_DOMAIN_ID,
localhost discovery) with observer.damping_max just above b1^(0); the probe plays plant and
controller, sending measurements of an extending rod and a sliding variable that drives b1^
up (eq. 26). The published b1^ never passes the bound, /diagnostics says which estimate sits
at which bound (WARN), and the condition clears when the observer starts over.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from edob_hydraulics.nodes import base
from edob_hydraulics.nodes.edob_observer import EdobObserver
import msg_adapters
import pytest
from rclpy.parameter import Parameter
from ros_harness import Harness, wait_for
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.ros

OBSERVER = 'edob_observer'
MEASUREMENT = '/cylinder/measurement'
SLIDING = '/controller/sliding_variable'
ESTIMATES = '/edob_observer/estimates'
DAMPING_MAX = 3.55e6   # b1^(0) = 3.54e6 (Table 2)
MEASURED = (0.2, 0.05, 5.0e6, 9.0e6, 2.5e7)
SAMPLES = 8


@pytest.fixture(scope='module')
def ros(ros_domain):
    """Run the observer with a tight damping bound; feed SAMPLES samples through it."""
    harness = Harness(ros_domain, {OBSERVER: lambda context: EdobObserver(
        context=context, parameter_overrides=[Parameter('observer.damping_max',
                                                        value=DAMPING_MAX)])})
    try:
        probe = harness.probe
        harness.publishers = {topic: probe.create_publisher(Float64MultiArray, topic,
                                                            base.DATA_QOS)
                              for topic in (MEASUREMENT, SLIDING)}
        harness.estimates, harness.diagnostics = [], []
        probe.create_subscription(Float64MultiArray, ESTIMATES, harness.estimates.append,
                                  base.LOOP_QOS)
        probe.create_subscription(DiagnosticArray, '/diagnostics', harness.diagnostics.append,
                                  base.LOOP_QOS)
        harness.start()
        for publisher in harness.publishers.values():
            assert wait_for(lambda: publisher.get_subscription_count() >= 1)
        assert wait_for(lambda: harness.nodes[OBSERVER].pub_estimates.get_subscription_count())
        for sample in range(SAMPLES):
            stamp_ns = msg_adapters.sample_stamp_ns(sample, 0.001)
            harness.publishers[MEASUREMENT].publish(msg_adapters.encode_stamped(
                msg_adapters.MEASUREMENT, sample, stamp_ns, MEASURED))
            assert wait_for(lambda: len(harness.estimates) > sample)
            # s < 0 while extending: eq. 26's corrector drives b1^ up.
            harness.publishers[SLIDING].publish(msg_adapters.encode_stamped(
                msg_adapters.SLIDING_VARIABLE, sample, stamp_ns, [-50.0]))
        assert wait_for(lambda: harness.nodes[OBSERVER].sequence.advanced)
    except BaseException:
        harness.close()
        raise
    yield harness
    harness.close()


def b1_estimates(ros):
    """Return b1^ of every estimates message received."""
    return [msg_adapters.decode_stamped(message, msg_adapters.ESTIMATES)[2][1]
            for message in ros.estimates]


def statuses(ros):
    """Return the observer's statuses on /diagnostics."""
    return [status for array in list(ros.diagnostics) for status in array.status
            if status.name == f'{OBSERVER}: status']


def test_the_projection_holds_b1_at_its_bound(ros):
    estimates = b1_estimates(ros)
    assert len(estimates) == SAMPLES
    assert all(value <= DAMPING_MAX for value in estimates)
    assert estimates[-1] == DAMPING_MAX
    assert ros.nodes[OBSERVER].samples_at_bound >= 1


def test_an_estimate_at_a_bound_is_reported(ros):
    def reported():
        return [status for status in statuses(ros)
                if 'b1^ at observer.damping_max (3.55e+06)' in status.message]
    assert wait_for(reported)
    status = reported()[0]
    assert status.level == DiagnosticStatus.WARN
    values = {value.key: value.value for value in status.values}
    assert values['condition damping_at_bound'] == 'WARN'
    assert int(values['samples_at_bound']) >= 1


def test_the_report_clears_when_the_observer_starts_over(ros):
    node = ros.nodes[OBSERVER]
    ros.publishers[MEASUREMENT].publish(msg_adapters.encode_stamped(
        msg_adapters.MEASUREMENT, 0, 0, MEASURED))   # the plant started again
    assert wait_for(lambda: node.sequence.counts['restart'] == 1)
    assert wait_for(lambda: not node.has_condition('damping_at_bound'))
