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
A node whose destruction never ends, run by the package's runner (runner.main_for).

Run as a script by test_ros_stop: it spins until a signal, says its last words, and then
hangs in destroy_node, as rcl's or the middleware's teardown once did. The runner's
teardown bound must end the process anyway.
"""

import sys
import time
import types

from edob_hydraulics.nodes import runner
from rclpy.node import Node

NODE_NAME = 'hanging_node'
LAST_WORDS = 'everything is closed'


class HangingNode(Node):
    """What the runner asks of a node, and a destroy_node that does not return."""

    SCHEDULING_ROLE = 'background'
    exit_code = 0

    def __init__(self):
        super().__init__(NODE_NAME)
        self.parameters = types.SimpleNamespace(values={})

    def value(self, name):
        """Return the runner's settings: the events executor, no realtime priority."""
        return {'executor': runner.EVENTS, 'realtime_priority': 0}[name]

    def wait_for_acks(self):
        """Return True: nothing is published."""
        return True

    def last_words(self):
        """Return the line the runner prints before the teardown."""
        return [LAST_WORDS]

    def destroy_node(self):
        """Hang (an hour is longer than any test waits)."""
        time.sleep(3600.0)


if __name__ == '__main__':
    sys.exit(runner.main_for(NODE_NAME, HangingNode, sys.argv))
