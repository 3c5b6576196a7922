"""
Running nodes: ``main`` of every executable, one or several nodes in one executor.

Ctrl-C (SIGINT) and SIGTERM only ask the spin to stop: the handlers set a flag, and the
executor, spun in rounds of SPIN_TIMEOUT, sees it at the end of the round, so a sample in
progress finishes and nothing raises inside a callback. (rclpy's own handlers raise
KeyboardInterrupt wherever the main thread is; inside a callback of the EventsExecutor that
is reported as an exception in the callback, with its stack.) Then both signals are
ignored, so that a second Ctrl-C cannot break the teardown; the nodes close what they hold
and say their last words on stderr, are destroyed, the context is shut down, and the
process exits 0, within a second. A bad parameter (file or command line) ends it with one
line naming the parameter and exit code 2, not a traceback.

The executor is the ``executor`` parameter (read-only):

- ``events`` (default): rclpy.experimental.EventsExecutor. Measured here it costs about a
  tenth of the CPU per callback in one process and about half across processes. Its
  ``spin()`` in this rclpy runs no callbacks and ignores signals, so it is always spun with a
  timeout (``spin_until_future_complete`` on a future that never completes).
- ``single_threaded``: rclpy's SingleThreadedExecutor, for an rclpy whose EventsExecutor
  differs.

Both run one callback at a time, which the parameter snapshot swap relies on.
"""

import gc
import signal
import sys
import threading

from edob_hydraulics.core.errors import ParameterError, TrajectoryError
from edob_hydraulics.nodes import scheduling
import rclpy
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

EXIT_BAD_PARAMETER = 2
BAD_PARAMETER_ERRORS = (ParameterError, TrajectoryError, InvalidParameterValueException,
                        InvalidParameterTypeException, ParameterException)
EVENTS = 'events'
SINGLE_THREADED = 'single_threaded'
EXECUTORS = (EVENTS, SINGLE_THREADED)
SPIN_TIMEOUT = 0.25   # [s] the executor returns this often to see a stop request


def one_line(error):
    """Return the message of ``error`` folded onto one line."""
    return ' '.join(str(error).split())


def make_executor(kind, context=None):
    """Return an executor of ``kind`` (one of EXECUTORS)."""
    if kind == EVENTS:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin(executor, stop, context=None):
    """Spin ``executor`` until ``stop`` (a threading.Event) is set or the context shuts down."""
    never = Future()
    while not stop.is_set() and rclpy.ok(context=context):
        if isinstance(executor, SingleThreadedExecutor):
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        else:
            executor.spin_until_future_complete(never, timeout_sec=SPIN_TIMEOUT)


def main_for(name, factories, args=None):
    """
    Run the nodes ``factories`` make, in one executor, until Ctrl-C or shutdown.

    Parameters
    ----------
    name : str
        The executable's name, for the error line.
    factories : callable or sequence of callable
        Each returns a node (after rclpy.init); the first node's ``executor`` parameter
        chooses the executor.
    args : list of str, optional
        The command line (default: sys.argv).

    Returns
    -------
    int
        The exit code: 0, or EXIT_BAD_PARAMETER.

    """
    factories = [factories] if callable(factories) else list(factories)
    stop = threading.Event()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda *_: stop.set())
    nodes = []
    executor = None
    code = 0
    try:
        for factory in factories:
            nodes.append(factory())
        # What start-up made (modules, numba's machine code, rclpy's types) stays: the
        # collector need not walk it again, and a full collection stays short.
        gc.collect()
        gc.freeze()
        kind = nodes[0].value('executor')
        executor = make_executor(kind)
        done = scheduling.apply(nodes[0].value('realtime_priority'),
                                [node.SCHEDULING_ROLE for node in nodes])
        if done:
            nodes[0].get_logger().info(f'realtime_priority: {done}')
        for node in nodes:
            executor.add_node(node)
            mode = node.parameters.values.get('clock_mode')
            node.get_logger().info(f'ready ({kind} executor' + (f', {mode})' if mode else ')'))
        spin(executor, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except BAD_PARAMETER_ERRORS as error:
        print(f'{name}: error: {one_line(error)}', file=sys.stderr)
        code = EXIT_BAD_PARAMETER
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            for line in node.last_words():
                print(f'[{node.get_name()}] {line}', file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
