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

"""params/rig.yaml, the file a rig user starts from: strict keys, realtime, SCHED_FIFO asked."""

import os

from edob_hydraulics.core import config, laws
from edob_hydraulics.core.laws import loop
from edob_hydraulics.nodes import startup

RIG = os.path.join(os.path.dirname(config.default_params_file()), 'rig.yaml')


def test_every_node_of_the_bench_loop_takes_it_with_the_defaults():
    nodes = [node.node for node in loop.loop(laws.controller('edobnc'), 'bench', recorder=True)]
    arguments = startup.ros_arguments(['hardware_bridge', '--ros-args', '--params-file',
                                       config.default_params_file(), '--params-file', RIG])
    startup.check_parameters(nodes, arguments)   # raises on a key a node would ignore


def test_it_runs_on_the_wall_clock_and_asks_for_sched_fifo():
    values = config.load_parameters(RIG)
    assert values['clock_mode'] == 'realtime'
    assert values['realtime_priority'] > 0
    assert not values['bridge.autostart']   # a person configures and activates a rig
