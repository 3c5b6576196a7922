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
edob_container: the loop's nodes in one process and one executor (manual composition).

ROS 2's manual composition, as in rclpy: plant_sim, edob_observer (for a controller that
needs it, in its gain configuration) and the controller's node are the same separate nodes
as ever, with their own names, parameters and topics, but they share one process and one
executor, so a sample's messages never leave the process. Usage (one command line)::

    ros2 run edob_hydraulics edob_container --controller edobnc [--recorder]
        [--plant sim|bench] [--loop topics|direct] --ros-args --params-file <params>

``--plant`` is a plant of the loop description (core/laws/loop.py): ``bench`` puts
hardware_bridge in plant_sim's place (realtime, a rig's target or bench_emulator on the
other end of the UDP link).

``--loop direct`` (realtime only) runs each sample from measurement to valve command in
the thread that received it, with no topic hop between the loop's nodes (as ros2_control's
controller_manager runs read, update and write): sequencing/direct.py. The nodes, their
parameters, services and topics stay; the topics are published off the critical path, and
the count of what that queue dropped is the process's last line. ``--loop topics`` (the
default) is the design card's shape: every message through ROS.

``--recorder`` adds bag_recorder to the process. It costs the loop little there: its
subscriptions are drained by a timer, not called per message, and a publish that only
reaches its own process is cheaper than one that reaches another. Parameters reach each
node by its name as usual (``--params-file`` sections, ``-p``); the executor is the plant's
``executor`` parameter.
"""

import functools
import importlib
import sys

from edob_hydraulics.cli.parsing import OneLineParser
from edob_hydraulics.core import config, laws, observer
from edob_hydraulics.core.laws import loop
from edob_hydraulics.nodes import base, direct_publisher, runner, startup
from edob_hydraulics.sequencing import direct
from rclpy.parameter import Parameter

NAME = 'edob_container'
TOPICS = 'topics'
DIRECT = 'direct'
LOOPS = (TOPICS, DIRECT)
# [s] the interpreter's thread switch interval in the direct loop: the sample thread gets
# the GIL back this soon from the executor's thread (Python's default: 5 ms, five samples).
DIRECT_SWITCH_INTERVAL = 2e-4


def _parser():
    parser = OneLineParser(prog=NAME, description=__doc__.split('\n\n')[0])
    parser.add_argument('--controller', default='edobnc', choices=laws.names(),
                        help='controller of the table (default %(default)s)')
    parser.add_argument('--recorder', action='store_true',
                        help='also run bag_recorder in this process')
    parser.add_argument('--bag', help="the recorder's bag.output (it wins over params files)")
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'),
                        help="the recorder's bag.storage")
    parser.add_argument('--plant', default=loop.DEFAULT_PLANT, choices=loop.plant_names(),
                        help=f'{loop.summary()} (default %(default)s)')
    parser.add_argument('--loop', default=TOPICS, choices=LOOPS,
                        help='topics: every message through ROS (default); direct: one thread '
                             'per sample, the topics published off the critical path '
                             '(realtime only)')
    return parser


def node_class(path):
    """Return the class a loop description's ``package.module:Class`` names."""
    module, _, name = path.partition(':')
    return getattr(importlib.import_module(module), name)


@functools.lru_cache(maxsize=1)
def defaults():
    """Return the package's default parameters (params/edob_hydraulics.yaml), read once."""
    return config.load_parameters()


def factories(controller, recorder=False, bag=None, storage=None, plant=loop.DEFAULT_PLANT,
              loop_mode=TOPICS):
    """
    Return the node factories of the composed loop of ``controller`` (loop.loop).

    ``loop_mode`` DIRECT gives the plant, the observer and the controller one DirectRouter
    (the recorder records through ROS as ever).
    """
    router = None
    if loop_mode == DIRECT:   # its topics published by a process of their own
        router = direct.DirectRouter(base.publish_quietly,
                                     publishing=direct_publisher.PublishingProcess())
    *others, plant_node = loop.loop(laws.controller(controller), plant, recorder)
    # The plant first: runner.main_for takes the process's executor and scheduling from the
    # first node. The recorder last.
    made = []
    for node in [plant_node] + sorted(others, key=lambda node: node.role == 'recorder'):
        overrides = []
        if node.observer is not None:
            overrides = [Parameter(name, value=0.0)
                         for name in observer.VARIANT_ZEROED_GAINS[node.observer]]
            # the configuration's dmin, dmax (observer.bounds), from the shipped defaults
            overrides += [Parameter(name, value=value) for name, value in
                          observer.configured_bounds(defaults(), node.observer).items()]
        if node.role == 'recorder':
            given = {'bag.output': bag, 'bag.storage': storage}
            overrides = [Parameter(name, value=value) for name, value in given.items() if value]
        keywords = {'parameter_overrides': overrides} if overrides else {}
        if router is not None and node.role != 'recorder':
            keywords['router'] = router
        made_by = node_class(node.node_class)
        made.append(functools.partial(made_by, *node.arguments, **keywords)
                    if node.arguments or keywords else made_by)
    return made


def main(args=None):
    """Run the composed loop; return the exit code (2 on a bad argument, one line)."""
    argv = list(sys.argv if args is None else args)
    try:
        # Not rclpy's remove_ros_args: it parses the params files, before runner.main_for's
        # checks, and its error would quote the file.
        own = _parser().parse_args(startup.without_ros_arguments(argv)[1:])
    except SystemExit as exit_:   # --help (0), or a bad argument: one line printed (2)
        return exit_.code
    if own.loop == DIRECT:
        sys.setswitchinterval(DIRECT_SWITCH_INTERVAL)
    return runner.main_for(NAME, factories(own.controller, own.recorder, own.bag, own.storage,
                                           own.plant, own.loop), argv)


if __name__ == '__main__':
    raise SystemExit(main())
