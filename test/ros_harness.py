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
In-process ROS harness of the node tests: own Context, threaded executor, probe node.

Each test module runs its nodes in a Context of its own, on a ROS_DOMAIN_ID leased for it
(conftest's ``ros_domain``: ``rclpy.init(domain_id=...)``, the environment untouched) with
localhost-only discovery (conftest sets it for the whole suite), so parallel runs and other
modules cannot meet. The nodes and a probe node spin
in one SingleThreadedExecutor in a background thread, as in rclpy's own tests: callbacks run
one at a time, as in the nodes' own ``main``. Waiting is always for an event, with a generous
deadline; no assertion depends on how long something took.
"""

import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor

WAIT_TIMEOUT = 10.0   # [s] generous deadline of every wait for an event
POLL_PERIOD = 0.01    # [s]


def wait_for(condition, timeout=WAIT_TIMEOUT):
    """Return True once ``condition()`` holds, False if it did not within ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        if condition():
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(POLL_PERIOD)


class Harness:
    """
    Nodes under test and a probe node, spinning in their own Context.

    ``factories`` maps each node's name to a callable that makes it: ``factory(context=...)``.
    """

    def __init__(self, domain, factories):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.nodes = {}
        self.probe = None
        self.executor = None
        self.thread = None
        try:
            for name, factory in factories.items():
                self.nodes[name] = factory(context=self.context)
            self.probe = rclpy.create_node('probe', context=self.context)
        except BaseException:
            self._shutdown()
            raise

    def start(self):
        """Spin the nodes and the probe in a background thread."""
        self.executor = SingleThreadedExecutor(context=self.context)
        for node in self.all_nodes():
            self.executor.add_node(node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def all_nodes(self):
        """Return the nodes under test and the probe."""
        return list(self.nodes.values()) + ([self.probe] if self.probe is not None else [])

    def call(self, client, request, timeout=WAIT_TIMEOUT):
        """Call a service from the probe and return its response (the executor answers)."""
        assert client.wait_for_service(timeout_sec=timeout), f'no service {client.srv_name}'
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        assert done.wait(timeout), f'no answer from {client.srv_name}'
        return future.result()

    def run_in_executor(self, function, *args, timeout=WAIT_TIMEOUT):
        """Run ``function(*args)`` in the executor thread, between callbacks; return its result."""
        done = threading.Event()
        task = self.executor.create_task(function, *args)
        task.add_done_callback(lambda _: done.set())
        assert done.wait(timeout), f'{function.__name__} did not run'
        return task.result()

    def close(self):
        """Stop the executor, join its thread, destroy the nodes, shut the Context down."""
        if self.executor is not None:
            self.executor.shutdown()
        if self.thread is not None:
            self.thread.join(WAIT_TIMEOUT)
            assert not self.thread.is_alive(), 'the executor thread did not stop'
        self._shutdown()

    def _shutdown(self):
        for node in self.all_nodes():
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)   # a node under test may have shut it down
