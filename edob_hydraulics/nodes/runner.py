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
Running nodes: ``main`` of every executable, one or several nodes in one executor.

Ctrl-C (SIGINT) and SIGTERM only ask the spin to stop: the handlers set a flag, and the
executor, spun in rounds of SPIN_TIMEOUT, sees it at the end of the round, so a sample in
progress finishes and nothing raises inside a callback. (rclpy's own handlers raise
KeyboardInterrupt wherever the main thread is; inside a callback of the EventsExecutor that
is reported as an exception in the callback, with its stack.) Then both signals are
ignored, so that a second Ctrl-C cannot break the teardown; the nodes close what they hold
and say their last words on stderr, are destroyed, the context is shut down, and the
process exits 0, within a second. Should that teardown hang (rcl, the middleware), after
TEARDOWN_TIMEOUT the stacks of every thread are written to stderr and the process exits 1.
A bad parameter (file or command line) ends it with one line naming the parameter and exit
code 2, not a traceback.

Before rclpy.init, ``startup.check`` has rcl parse the ROS arguments and reads the params
files: ROS arguments rcl refuses (a bad ``-r`` rule), a params file that is missing,
unreadable or malformed, or a key in it (or a ``-p``) that the node would silently ignore,
end the process the same way, as does ROS 2 security asked for (Enforce) without a
keystore. What rcl refuses in ``rclpy.init`` or when a node is created (security the
middleware cannot provide) is one line and exit code 2 too: what rcl writes to stderr
meanwhile is held, and dropped when it fails (it is written out when it succeeds). A node
never starts without security when Enforce was asked for.

The executor is the ``executor`` parameter (read-only):

- ``events`` (default): rclpy.experimental.EventsExecutor. Measured here it costs about a
  tenth of the CPU per callback in one process and about half across processes. Its
  ``spin()`` in this rclpy runs no callbacks and ignores signals, so it is always spun with a
  timeout (``spin_until_future_complete`` on a future that never completes).
- ``single_threaded``: rclpy's SingleThreadedExecutor, for an rclpy whose EventsExecutor
  differs.

Both run one callback at a time, which the parameter snapshot swap relies on.
"""

import contextlib
import faulthandler
import functools
import gc
import os
import signal
import sys
import tempfile
import threading

from edob_hydraulics.core.errors import ParameterError, TrajectoryError
from edob_hydraulics.nodes import scheduling, startup
import rclpy
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

EXIT_BAD_PARAMETER = 2
BAD_PARAMETER_ERRORS = (ParameterError, TrajectoryError, InvalidParameterValueException,
                        InvalidParameterTypeException, ParameterException)
STARTUP_ERRORS = (startup.StartupError, ParameterError)
RCL_ERRORS = (RuntimeError,)   # rclpy's RCLError, UnknownROSArgsError, ... are RuntimeErrors
EVENTS = 'events'
SINGLE_THREADED = 'single_threaded'
EXECUTORS = (EVENTS, SINGLE_THREADED)
SPIN_TIMEOUT = 0.25   # [s] the executor returns this often to see a stop request
TEARDOWN_TIMEOUT = 3.0   # [s] destroying the nodes and shutting rclpy down, at most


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
    """
    Spin ``executor`` until ``stop`` (a threading.Event) is set or the context shuts down.

    The EventsExecutor's timeout does not end a spin while callbacks keep coming (a lockstep
    loop in one process never idles), but a future that completes does: a thread completes
    one when ``stop`` is set, so a stop request ends even the busiest spin.
    """
    stopped = Future()

    def complete_on_stop():
        stop.wait()
        stopped.set_result(True)
    threading.Thread(target=complete_on_stop, name='stop_request', daemon=True).start()
    try:
        while not stop.is_set() and rclpy.ok(context=context):
            if isinstance(executor, SingleThreadedExecutor):
                executor.spin_once(timeout_sec=SPIN_TIMEOUT)
            else:
                executor.spin_until_future_complete(stopped, timeout_sec=SPIN_TIMEOUT)
    finally:
        stop.set()   # releases the thread when the context ended the spin


def node_name_of(factory):
    """
    Return the name of the node ``factory`` makes, or None when it does not tell.

    The ``NODE_NAME`` of the class (or of its module), else the first positional argument
    bound by ``functools.partial`` (``partial(ControllerNode, 'cascade_controller')``).
    """
    bound = ()
    while isinstance(factory, functools.partial):
        bound = factory.args + bound
        factory = factory.func
    module = sys.modules.get(getattr(factory, '__module__', None) or '')
    named = getattr(factory, 'NODE_NAME', None) or getattr(module, 'NODE_NAME', None)
    if isinstance(named, str):
        return named
    if bound and isinstance(bound[0], str):
        return bound[0]
    return None


@contextlib.contextmanager
def held_stderr(dropped_on=()):
    """
    Hold what the block writes to the stderr file descriptor (rcl's log lines too).

    It is written out when the block ends, unless the block raises one of ``dropped_on``: then
    the caller reports the failure in one line of its own. Where stderr cannot be duplicated
    (or no temporary file made), nothing is held.
    """
    sys.stderr.flush()
    try:
        held = tempfile.TemporaryFile()
    except OSError:
        yield
        return
    try:
        saved = os.dup(2)
    except OSError:
        held.close()
        yield
        return
    os.dup2(held.fileno(), 2)
    keep = True
    try:
        yield
    except dropped_on:
        keep = False
        raise
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)
        if keep:
            held.seek(0)
            _write_all(2, held)
        held.close()


def _write_all(descriptor, stream):
    try:
        for chunk in iter(lambda: stream.read(65536), b''):
            while chunk:
                chunk = chunk[os.write(descriptor, chunk):]
    except OSError:
        pass


def start_failure(error, environ=None):
    """Return the one line of an rcl error in rclpy.init or node creation."""
    environ = os.environ if environ is None else environ
    reason = startup.rcl_reason(error) or type(error).__name__
    if startup.security_requested(environ)[0]:
        return startup.security_unavailable(environ, reason)
    return reason


def routers_of(nodes):
    """Return the DirectRouters of ``nodes``, each once (the direct loop's)."""
    routers = {id(node.router): node.router for node in nodes
               if getattr(node, 'router', None) is not None}
    return list(routers.values())


def main_for(name, factories, args=None, node_names=None):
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
    node_names : sequence of str, optional
        The names of the nodes ``factories`` make, for the start-up checks of params files
        (default: ``node_name_of`` each factory; ``name`` for a single one that does not tell).

    Returns
    -------
    int
        The exit code: 0, EXIT_BAD_PARAMETER, or the largest ``exit_code`` of a node that
        ended the run (plant_sim: 1 on a state that is no longer finite).

    """
    factories = [factories] if callable(factories) else list(factories)
    if node_names is None:
        node_names = [node_name_of(factory) or (name if len(factories) == 1 else None)
                      for factory in factories]
    try:
        with held_stderr(dropped_on=STARTUP_ERRORS):   # rcl warns as it refuses a -r rule
            startup.check([node for node in node_names if node],
                          sys.argv if args is None else list(args))
    except STARTUP_ERRORS as error:
        print(f'{name}: error: {one_line(error)}', file=sys.stderr)
        return EXIT_BAD_PARAMETER
    stop = threading.Event()
    initialized = False
    nodes = []
    executor = None
    code = 0
    try:
        try:
            # rcl logs while it fails (the security directory it found, for one): held, so
            # that a failure is the one line below.
            with held_stderr(dropped_on=RCL_ERRORS + BAD_PARAMETER_ERRORS):
                rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
                initialized = True
                for number in (signal.SIGINT, signal.SIGTERM):
                    signal.signal(number, lambda *_: stop.set())
                for factory in factories:
                    nodes.append(factory())
                    if hasattr(nodes[-1], 'stop_requested'):
                        nodes[-1].stop_requested = stop   # a waiting callback gives up
        except BAD_PARAMETER_ERRORS:
            raise
        except RCL_ERRORS as error:
            print(f'{name}: error: {start_failure(error)}', file=sys.stderr)
            return EXIT_BAD_PARAMETER
        # What start-up made (modules, numba's machine code, rclpy's types) stays: the
        # collector need not walk it again, and a full collection stays short.
        gc.collect()
        gc.freeze()
        for router in routers_of(nodes):
            router.start(nodes[0].get_namespace())   # the direct loop's publishing process
        kind = nodes[0].value('executor')
        executor = make_executor(kind)
        done = scheduling.apply(nodes[0].value('realtime_priority'),
                                [node.SCHEDULING_ROLE for node in nodes])
        if done:
            text, granted = done
            log = nodes[0].get_logger()
            (log.info if granted else log.warning)(f'realtime_priority: {text}')
        for node in nodes:
            executor.add_node(node)
            mode = node.parameters.values.get('clock_mode')
            node.get_logger().info(f'ready ({kind} executor' + (f', {mode})' if mode else ')'))
        spin(executor, stop)
        code = max([code] + [node.exit_code for node in nodes])   # a node that failed
    except (KeyboardInterrupt, ExternalShutdownException):
        code = max([code] + [node.exit_code for node in nodes])   # one that shut it down
    except BAD_PARAMETER_ERRORS as error:
        print(f'{name}: error: {one_line(error)}', file=sys.stderr)
        code = EXIT_BAD_PARAMETER
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if executor is not None:
            executor.shutdown()
        routers = routers_of(nodes)
        for router in routers:
            router.flush()   # the direct loop's last messages, for the recorder
            router.close()
        for node in nodes:
            node.wait_for_acks()
        for node in nodes:
            for line in node.last_words():
                print(f'[{node.get_name()}] {line}', file=sys.stderr)
        for router in routers:
            print(f'[{name}] {router.summary()}', file=sys.stderr)
        # What the nodes hold is closed; what is left is rcl's and the middleware's teardown,
        # which once hung (a bag_recorder in CI, SIGTERM ignored here, so launch had to
        # SIGKILL it). Bounded: past TEARDOWN_TIMEOUT every thread's stack goes to stderr and
        # the process exits 1 (faulthandler's own thread: it needs no GIL).
        faulthandler.dump_traceback_later(TEARDOWN_TIMEOUT, exit=True)
        try:
            for node in nodes:
                node.destroy_node()
            if initialized:
                rclpy.try_shutdown()
        finally:
            faulthandler.cancel_dump_traceback_later()
    return code
