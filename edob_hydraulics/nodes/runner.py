"""
Running nodes: ``main`` of every executable, the demo_nodes_py shape.

A bad parameter (file or command line) ends the process with one line naming it and exit
code 2, not a traceback; Ctrl-C and shutdown end it quietly with exit code 0.
"""

import sys

from edob_hydraulics.core.errors import ParameterError, TrajectoryError
import rclpy
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

EXIT_BAD_PARAMETER = 2
BAD_PARAMETER_ERRORS = (ParameterError, TrajectoryError, InvalidParameterValueException,
                        InvalidParameterTypeException, ParameterException)


def one_line(error):
    """Return the message of ``error`` folded onto one line."""
    return ' '.join(str(error).split())


def main_for(name, factory, args=None):
    """
    Run the node ``factory()`` makes until Ctrl-C or shutdown; return the exit code.

    Parameters
    ----------
    name : str
        The executable's name, for the error line.
    factory : callable
        Returns the node (after rclpy.init).
    args : list of str, optional
        The command line (default: sys.argv).

    """
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = factory()
        spin_until_shutdown(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except BAD_PARAMETER_ERRORS as error:
        print(f'{name}: error: {one_line(error)}', file=sys.stderr)
        code = EXIT_BAD_PARAMETER
    finally:
        if node is not None:
            node.on_shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def spin_until_shutdown(node):
    """Spin ``node`` until Ctrl-C, SIGTERM or an rclpy shutdown."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    finally:
        executor.shutdown()
