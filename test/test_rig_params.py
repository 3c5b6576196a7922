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
