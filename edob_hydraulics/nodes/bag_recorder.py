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
bag_recorder: records the package's topics to a standard rosbag2 bag with ``rosbags``.

It subscribes to each topic raw, so what it stores are the CDR bytes the middleware
delivered, exactly as ``ros2 bag record`` stores them, with the same topic names, types,
type hashes and metadata (version 9); mcap by default, sqlite3 on request. The bag's
custom_data says which run it is (``bag.custom_data``, ``key=value`` entries) so the offline
evaluation can label it.

The recorder is no part of the loop and must not slow it. Its subscriptions belong to a
reader node that no executor spins, so a message wakes nobody; every ``bag.drain_period``
a timer takes what has come, topic by topic, and writes it with the time the middleware
received it. (One callback per message would cost the machine about 0.1 ms each, on every
message of the loop.) The subscriptions ask for what was published before they matched
(transient local), so a topic matched late is still recorded from its first sample.

A recording survives the recorder being killed (SIGKILL, the OOM killer), losing at most
about the last ``bag.flush_period``: the bag is written by
:class:`edob_hydraulics.bag.recording.RecoverableWriter`, which ends what is written at least
that often (mcap: closes the open chunk and flushes the file; sqlite3: commits) and keeps a
small sidecar beside the storage file with what metadata.yaml would say (topics, types, the
custom_data run description). ``edob-evaluate`` recovers such a bag
(:mod:`edob_hydraulics.bag.recovery`) and says so.

A callback that raises (the drain timer, the diagnostics: the executor's thread) ends the
recorder clearly: the bag is closed first (what the drain can still take is written,
metadata.yaml too), then an ERROR with the cause on the log and /diagnostics, and exit code
1. A recorder that looks alive while it records nothing would lose the run unseen.
"""

import datetime
import os

from diagnostic_msgs.msg import DiagnosticArray
from edob_hydraulics.bag import recording
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.nodes import base, runner
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rosbags.typesys import get_typestore, Stores
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

TOPIC_TYPES = {
    'topics.measurement': Float64MultiArray,
    'topics.valve_command': Float64MultiArray,
    'topics.reference': Float64MultiArray,
    'topics.estimates': Float64MultiArray,
    'topics.controller_state': Float64MultiArray,
    'topics.sliding_variable': Float64MultiArray,
    'topics.load_force': Float64MultiArray,
    'topics.bridge_safety': Float64MultiArray,   # on the bench: what reached the valve, trips
}


def ros_type_name(message_class):
    """Return ``pkg/msg/Name`` of a ROS message class."""
    module = message_class.__module__.split('.')[0]
    return f'{module}/msg/{message_class.__name__}'


NODE_NAME = 'bag_recorder'


class BagRecorder(base.EdobNode):
    """
    Records the loop's topics (and /diagnostics, optionally /clock) to one rosbag2 bag.

    Raw subscriptions, the delivered CDR stored as ``ros2 bag record`` stores it, flushed
    every ``bag.flush_period`` so that a SIGKILL loses at most that much; the bag is closed
    on every way out. README, "Nodes"; docs/TOPICS.md.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        output = self.value('bag.output') or os.path.join(
            'bags', datetime.datetime.now().strftime('edob_%Y%m%d_%H%M%S'))
        if os.path.exists(output):
            raise ParameterError(f'bag.output: {output} exists already')
        parent = os.path.dirname(os.path.abspath(output))
        os.makedirs(parent, exist_ok=True)
        self.output = output
        custom = {}
        for entry in self.value('bag.custom_data'):
            key, _, text = entry.partition('=')
            custom[key.strip()] = text.strip()
        self.writer = recording.RecoverableWriter(
            output, self.value('bag.storage'), custom,
            flush_period=self.value('bag.flush_period'))
        if self.writer.flush_note:
            self.get_logger().warning(self.writer.flush_note)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.counts = {}
        self.closed = None       # the line that says the bag is closed, once it is
        self.readers = []        # (subscription, connection, topic)
        # No parameter or type-description services on it: nobody would answer them.
        self.reader = Node(f'{NODE_NAME}_reader', context=self.context,
                           use_global_arguments=False, start_parameter_services=False,
                           enable_rosout=False, parameter_overrides=[
                               Parameter('start_type_description_service', value=False)])
        topics = [(self.value(name), message_class)
                  for name, message_class in TOPIC_TYPES.items()]
        topics.append(('/diagnostics', DiagnosticArray))
        if self.value('bag.record_joint_states'):
            topics.append((self.value('topics.joint_states'), JointState))
        if self.value('bag.record_clock'):
            topics.append(('/clock', Clock))
        for topic, message_class in topics:
            self.subscribe(topic, message_class)
        self.writer.start()   # the sidecar, beside the storage file
        self.create_timer(self.value('bag.drain_period'), self.drain, clock=self.wall_clock)
        self.get_logger().info(f'recording {len(topics)} topics to {output} '
                               f'({self.value("bag.storage")}, flushed every '
                               f'{self.writer.flush_period:g} s)')

    def build_snapshot(self, values):
        """Return nothing: the recorder has no sample loop."""
        return None

    def subscribe(self, topic, message_class):
        """Record ``topic`` raw into its own connection."""
        qos = base.RECORD_QOS if topic not in ('/diagnostics', '/clock') else QoSProfile(depth=100)
        connection = self.writer.add_connection(
            topic, ros_type_name(message_class), typestore=self.typestore,
            offered_qos_profiles=())
        self.counts[topic] = 0
        subscription = self.reader.create_subscription(
            message_class, topic, lambda _: None, qos, raw=True,
            event_callbacks=base.SubscriptionEventCallbacks(use_default_callbacks=False))
        self.readers.append((subscription, connection, topic))

    def drain(self):
        """Write what has come since the last drain, topic by topic; flush when it is time."""
        for subscription, connection, topic in self.readers:
            with subscription.handle:
                while True:
                    taken = subscription.handle.take_message(subscription.msg_type, True)
                    if taken is None:
                        break
                    data, info = taken
                    self.writer.write(connection, info['received_timestamp'], data)
                    self.counts[topic] += 1
        self.writer.tick()

    def diagnostic_values(self):
        """Report the messages recorded per topic and the flushes."""
        figures = {f'recorded {topic}': count for topic, count in self.counts.items()}
        figures['flushes'] = self.writer.flushes
        return figures

    def last_words(self):
        """Write what is left, close the bag (metadata.yaml is written, the sidecar goes)."""
        closed = self.close_bag()
        self.reader.destroy_node()
        return [closed]

    def close_bag(self):
        """Write what is left, close the bag, once; return the line that says so."""
        if self.closed is not None:
            return self.closed
        note = ''
        try:
            self.drain()
        except Exception as error:  # noqa: B902 - what is written must still be closed
            note = f' (the last drain failed: {base.failure_text(error)})'
        try:
            self.writer.close()
        except Exception as error:  # noqa: B902 - said, and the sidecar stays for recovery
            self.closed = (f'the bag {self.output} could not be closed ('
                           f'{base.failure_text(error)}); edob-evaluate recovers it{note}')
        else:
            self.closed = (f'bag closed: {self.output} ({sum(self.counts.values())} '
                           f'messages){note}')
        return self.closed

    # -- faults -------------------------------------------------------------------------------

    def worker_failed(self, name, error):
        """End the recorder for a callback that raised: the bag closed first, then the ERROR."""
        if self.exit_code:
            return   # the node is ending already
        closed = self.close_bag()
        self.fatal(f'thread {name}', f'thread {name} failed: {base.failure_text(error)}; '
                                     f'{closed}; the node stops (exit 1)')


def main(args=None):
    """Run bag_recorder."""
    return runner.main_for(NODE_NAME, BagRecorder, args)


if __name__ == '__main__':
    raise SystemExit(main())
