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
What running nodes offer, taken from the ROS graph: every topic echoed, every service called.

For the tests that walk a running loop (test_ros_graph_walk) or the bridge in each lifecycle
state (test_bridge_threads). Nothing here lists a topic or a service of the package:

- ``offered(node, expected)``: every node of the graph (but the test's own), with the topics
  it publishes and the services it offers as the graph reports them
  (``get_publisher_names_and_types_by_node``, ``get_service_names_and_types_by_node``),
  once the graph has settled with the ``expected`` nodes in it;
- ``echo_qos(node, topic)``: the QoS ``ros2 topic echo TOPIC`` subscribes with: ros2topic's
  own ``choose_qos`` (the ``sensor_data`` preset, reliable and transient local where every
  publisher offers it), given the command line's defaults;
- ``Echoes``: a subscription of that QoS to every topic, on a node no executor spins (so the
  probe's executor is not swamped by 1 kHz topics); ``poll`` takes what came and counts what
  was published after the subscription (by the source timestamp: the history a transient
  local publisher hands a late subscriber says nothing of the present);
- ``call_every_service(harness, services)``: each service called with a default request
  from the harness's probe; then each node's parameters listed, got and described, by name.

Event-like topics (``EVENT_TYPES``: ROS's own parameter events, log and lifecycle
transitions) carry a message only when something happens; for them the walk only shows that
a subscriber does not break the node.
"""

import argparse
import time

from rcl_interfaces.msg import ParameterType
from rclpy.qos import QoSPresetProfiles, QoSProfile
from rclpy.serialization import deserialize_message
from ros_harness import wait_for
from ros_install import import_tool

# The ros2 command line's own pieces; with it missing the module is skipped (ros_install).
EchoVerb = import_tool('ros2topic.verb.echo').EchoVerb
utilities = import_tool('rosidl_runtime_py.utilities')

EVENT_TYPES = ('rcl_interfaces/msg/ParameterEvent', 'rcl_interfaces/msg/Log',
               'lifecycle_msgs/msg/TransitionEvent')
SETTLE_PERIOD = 0.5   # [s] between two reads of the graph that must agree
FRESH = 3             # messages published after subscribing that show a topic streams


def _by_node(call, name, namespace):
    try:
        return {topic: types[0] for topic, types in call(name, namespace)}
    except Exception:  # noqa: B902 - rclpy raises while the node is not discovered yet
        return None


def offered(node, expected, ours=(), timeout=60.0):
    """
    Return ``{node name: (topics, services)}``, each ``{name: type}``, from the graph.

    Every node ``node`` sees but those named in ``ours`` (the test's), read until two reads
    SETTLE_PERIOD apart agree, with every ``expected`` node there and each node's publishers
    known (discovery hands a node's endpoints over one by one).
    """
    def read():
        names = sorted((name, namespace) for name, namespace
                       in node.get_node_names_and_namespaces() if name not in ours)
        if not set(expected) <= {name for name, _ in names}:
            return None
        found = {}
        for name, namespace in names:
            topics = _by_node(node.get_publisher_names_and_types_by_node, name, namespace)
            services = _by_node(node.get_service_names_and_types_by_node, name, namespace)
            if not topics or services is None:
                return None
            found[name] = (topics, services)
        return found

    last = [None]

    def settled():
        now = read()
        agreed = now is not None and now == last[0]
        last[0] = now
        if not agreed:
            time.sleep(SETTLE_PERIOD)
        return agreed
    assert wait_for(settled, timeout=timeout), f'the graph did not settle: {last[0]}'
    return last[0]


def echo_qos(node, topic):
    """Return the QoS of ``ros2 topic echo TOPIC`` (its own choose_qos, default arguments)."""
    parser = argparse.ArgumentParser()
    verb = EchoVerb()
    verb.add_arguments(parser, 'ros2 topic echo')
    preset = QoSPresetProfiles.get_from_short_key('sensor_data')
    saved = (preset.reliability, preset.durability)
    try:   # choose_qos adjusts the preset itself (fine in a one-shot command, not here)
        chosen = verb.choose_qos(node, parser.parse_args([topic]))
        return QoSProfile(history=chosen.history, depth=chosen.depth,
                          reliability=chosen.reliability, durability=chosen.durability)
    finally:
        preset.reliability, preset.durability = saved


class Echoes:
    """
    ``ros2 topic echo`` of every topic of ``topics`` (``{name: type}``), on ``node``.

    ``node`` is spun by nobody: ``poll`` takes what came. ``fresh[topic]`` counts the
    messages published after the subscription, ``last[topic]`` is the newest (raw bytes),
    and ``kept[topic]`` every message of the topics of ``keep``, deserialized.
    """

    def __init__(self, node, topics, keep=()):
        self.topics = dict(topics)
        self.fresh = dict.fromkeys(topics, 0)
        self.last = {}
        self.kept = {topic: [] for topic in keep}
        self.subscriptions = {}
        for topic, type_name in topics.items():
            self.subscriptions[topic] = (node.create_subscription(
                utilities.get_message(type_name), topic, lambda _: None,
                echo_qos(node, topic), raw=True), time.time_ns())

    def poll(self):
        """Take every message that came since the last poll; return self."""
        for topic, (subscription, since_ns) in self.subscriptions.items():
            with subscription.handle:
                while True:
                    taken = subscription.handle.take_message(subscription.msg_type, True)
                    if taken is None:
                        break
                    raw, info = taken
                    self.last[topic] = raw
                    if info['source_timestamp'] > since_ns:
                        self.fresh[topic] += 1
                    if topic in self.kept:
                        self.kept[topic].append(deserialize_message(
                            raw, subscription.msg_type))
        return self

    def streaming(self):
        """Return the topics that are not event-like (EVENT_TYPES)."""
        return [topic for topic, type_name in self.topics.items()
                if type_name not in EVENT_TYPES]

    def wait_for_fresh(self, count=FRESH, timeout=30.0):
        """Return True once every streaming topic has ``count`` more fresh messages."""
        wanted = {topic: self.fresh[topic] + count for topic in self.streaming()}
        return wait_for(lambda: all(self.poll().fresh[topic] >= wanted[topic]
                                    for topic in wanted), timeout=timeout)

    def silent(self):
        """Return the streaming topics without a fresh message so far."""
        return [topic for topic in self.streaming() if not self.poll().fresh[topic]]

    def close(self, node):
        """Destroy the subscriptions."""
        for subscription, _ in self.subscriptions.values():
            node.destroy_subscription(subscription)
        self.subscriptions = {}


def call_every_service(harness, services, timeout=30.0):
    """
    Call every service of ``services`` (``{name: type}``) with a default request.

    Then, for every ListParameters service, call the node's GetParameters and
    DescribeParameters services (of ``services``, same node) with every name it listed.
    Return ``{name: response}`` (the by-name calls under ``name + ' (listed)'``).
    """
    probe = harness.probe
    clients = {name: (probe.create_client(utilities.get_service(type_name), name), type_name)
               for name, type_name in services.items()}
    answers = {}
    try:
        for name, (client, _) in sorted(clients.items()):
            answers[name] = harness.call(client, client.srv_type.Request(), timeout=timeout)
        for name, (client, type_name) in sorted(clients.items()):
            if type_name != 'rcl_interfaces/srv/ListParameters':
                continue
            names = list(answers[name].result.names)
            prefix = name[:-len('list_parameters')]
            for other in ('get_parameters', 'describe_parameters'):
                client = clients[prefix + other][0]
                answers[f'{prefix}{other} (listed)'] = harness.call(
                    client, client.srv_type.Request(names=names), timeout=timeout)
    finally:
        for client, _ in clients.values():
            probe.destroy_client(client)
    return answers


def check_parameter_answers(answers):
    """Return what is wrong with the by-name parameter answers of call_every_service."""
    wrong = []
    for name, response in answers.items():
        if not name.endswith(' (listed)'):
            continue
        service = name[:-len(' (listed)')]
        prefix = service[:service.rindex('/') + 1]
        listed = list(answers[prefix + 'list_parameters'].result.names)
        if not listed:
            wrong.append(f'{prefix}list_parameters: no parameters')
        if service.endswith('/get_parameters'):
            unset = [parameter for parameter, value in zip(listed, response.values)
                     if value.type == ParameterType.PARAMETER_NOT_SET]
            if len(response.values) != len(listed) or unset:
                wrong.append(f'{service}: {len(response.values)} values for {len(listed)} '
                             f'names, not set: {unset}')
        elif [descriptor.name for descriptor in response.descriptors] != listed:
            wrong.append(f'{service}: descriptors of other names than listed')
    return wrong
