"""
edob_container: the loop's nodes in one process and one executor (manual composition).

ROS 2's manual composition, as in rclpy: plant_sim, edob_observer (for a controller that
needs it, in its gain configuration) and the controller's node are the same separate nodes
as ever, with their own names, parameters and topics, but they share one process and one
executor, so a sample's messages never leave the process. Usage (one command line)::

    ros2 run edob_hydraulics edob_container --controller edobnc [--recorder]
        [--plant sim|bench] --ros-args --params-file <params>

``--plant`` is a plant of the loop description (core/laws/loop.py): ``bench`` puts
hardware_bridge in plant_sim's place (realtime, a rig's target or bench_emulator on the
other end of the UDP link).

``--recorder`` adds bag_recorder to the process. It costs the loop little there: its
subscriptions are drained by a timer, not called per message, and a publish that only
reaches its own process is cheaper than one that reaches another. Parameters reach each
node by its name as usual (``--params-file`` sections, ``-p``); the executor is the plant's
``executor`` parameter.
"""

import argparse
import functools
import importlib
import sys

from edob_hydraulics.core import laws, observer
from edob_hydraulics.core.laws import loop
from edob_hydraulics.nodes import runner, startup
from rclpy.parameter import Parameter

NAME = 'edob_container'
EXIT_USAGE = 2


class _UsageError(Exception):
    """A bad command-line argument; the message is the one line printed."""


class _Parser(argparse.ArgumentParser):

    def error(self, message):
        raise _UsageError(message)


def _parser():
    parser = _Parser(prog=NAME, description=__doc__.split('\n\n')[0])
    parser.add_argument('--controller', default='edobnc', choices=laws.names(),
                        help='controller of the table (default %(default)s)')
    parser.add_argument('--recorder', action='store_true',
                        help='also run bag_recorder in this process')
    parser.add_argument('--bag', help="the recorder's bag.output (it wins over params files)")
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'),
                        help="the recorder's bag.storage")
    parser.add_argument('--plant', default=loop.DEFAULT_PLANT, choices=loop.plant_names(),
                        help=f'{loop.summary()} (default %(default)s)')
    return parser


def node_class(path):
    """Return the class a loop description's ``package.module:Class`` names."""
    module, _, name = path.partition(':')
    return getattr(importlib.import_module(module), name)


def factories(controller, recorder=False, bag=None, storage=None, plant=loop.DEFAULT_PLANT):
    """Return the node factories of the composed loop of ``controller`` (loop.loop)."""
    *others, plant_node = loop.loop(laws.controller(controller), plant, recorder)
    # The plant first: runner.main_for takes the process's executor and scheduling from the
    # first node. The recorder last.
    made = []
    for node in [plant_node] + sorted(others, key=lambda node: node.role == 'recorder'):
        overrides = []
        if node.observer is not None:
            overrides = [Parameter(name, value=0.0)
                         for name in observer.VARIANT_ZEROED_GAINS[node.observer]]
        if node.role == 'recorder':
            given = {'bag.output': bag, 'bag.storage': storage}
            overrides = [Parameter(name, value=value) for name, value in given.items() if value]
        keywords = {'parameter_overrides': overrides} if overrides else {}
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
    except _UsageError as error:
        print(f'{NAME}: error: {error}', file=sys.stderr)
        return EXIT_USAGE
    return runner.main_for(NAME, factories(own.controller, own.recorder, own.bag, own.storage,
                                           own.plant), argv)


if __name__ == '__main__':
    raise SystemExit(main())
