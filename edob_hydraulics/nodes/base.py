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
The base of the package's nodes: parameters, QoS, drop counters, conditions, diagnostics.

Parameters are declared from params/schema.yaml with the defaults of
params/edob_hydraulics.yaml (the installed share/ copy), so ``ros2 param describe`` shows
each description, unit and range, and ``--params-file`` overrides them as usual; the
snapshot swap is in ``parameters``. A node only does the plumbing: it decodes with
msg_adapters, sequences with ``edob_hydraulics.sequencing``, makes one core call per sample
and publishes.
"""

import collections
import functools
import threading
import time
import traceback

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from edob_hydraulics.core import config
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.nodes.parameters import descriptor, SnapshotSwap
from msg_adapters import MessageError
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Every package topic is published reliable (lockstep must not lose a sample) with the last
# 1000 samples kept: a reliable writer keeps them for resending anyway, and transient-local
# durability hands them to a subscriber that asks for them when it matches late.
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The loop's subscribers want the present only (volatile), with a deep queue in lockstep...
LOOP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
# ... and in realtime only the newest messages, so a late node catches up on the present
# instead of working through a backlog (a late sample is a missed deadline anyway).
REALTIME_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
# The recorder asks for what it missed: a topic whose publisher it matched late (discovery
# takes a while on a loaded machine) is still recorded from its first sample.
# Its depth (10 s at 1 kHz) lets a starved recorder (it drains every bag.drain_period)
# catch up without losing a message.
RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS_PERIOD = 1.0   # s of wall time between /diagnostics reports
# [s] a node that ends waits this long at most for its reliable subscribers (the recorder)
# to acknowledge what it published last: its writer's end would otherwise lose it.
ACK_TIMEOUT = 1.0
DROP_LOG_PERIOD = 5.0      # s between log lines about dropped messages
LOCKSTEP = 'lockstep'
LEVEL_NAMES = {DiagnosticStatus.OK: 'OK', DiagnosticStatus.WARN: 'WARN',
               DiagnosticStatus.ERROR: 'ERROR', DiagnosticStatus.STALE: 'STALE'}


def wall_time():
    """Return a monotonic wall-clock time [s] for latency and timeout figures."""
    return time.monotonic()


def failure_text(error):
    """Return ``Type: message (at file:line in function)`` of an exception, on one line."""
    text = f'{type(error).__name__}: ' + ' '.join(str(error).split())
    frames = traceback.extract_tb(error.__traceback__)
    if frames:
        frame = frames[-1]
        text += f' (at {frame.filename}:{frame.lineno} in {frame.name})'
    return text


def publish_quietly(publisher, message):
    """Publish ``message``; let a publish that the shutdown overtook go (EdobNode.send)."""
    try:
        publisher.publish(message)
    except rclpy_implementation.RCLError:
        if rclpy.ok():
            raise


def guarded(node, callback):
    """Return ``callback`` made to end ``node`` (its ``worker_failed``) should it raise."""
    name = getattr(callback, '__name__', type(callback).__name__)

    @functools.wraps(callback)
    def run(*args):
        try:
            return callback(*args)
        except Exception as error:  # noqa: B902 - every failure ends the node clearly
            node.worker_failed(f'executor ({name})', error)
    return run


def key_values(figures):
    """Return diagnostic KeyValue pairs of a ``{name: value}`` mapping."""
    return [KeyValue(key=str(key), value=f'{value:.6g}' if isinstance(value, float)
                     else str(value)) for key, value in figures.items()]


class EdobNode(Node):
    """
    Base of the package's nodes.

    Subclasses pass their node name and implement ``build_snapshot(values)``, which turns
    the flat parameter values into the immutable snapshot the sample loop reads (NamedTuples
    of the core). Values valid alone but not together raise ParameterError or
    TrajectoryError there and are refused.
    """

    SCHEDULING_ROLE = 'background'   # scheduling.CRITICAL for the nodes on the command's path
    exit_code = 0                    # what the process exits with once the node stopped it

    def __init__(self, node_name, router=None, **kwargs):
        super().__init__(node_name, **kwargs)
        # The direct loop (sequencing/direct.py): the loop's topics are delivered in-process
        # and published off the critical path; None: every topic goes through ROS.
        self.router = router
        # Set by Ctrl-C or SIGTERM (runner.main_for shares its own): a callback that waits
        # (the bridge's handshake) gives up when it is set.
        self.stop_requested = threading.Event()
        specs = config.node_parameters(config.load_schema(), node_name)
        defaults = config.parse_params_file(config.default_params_file())
        for name, spec in sorted(specs.items()):
            value = defaults[name]
            self.declare_parameter(name, list(value) if spec.type == 'string_array' else value,
                                   descriptor(spec))
        values = {name: self._read(specs[name], name) for name in specs}
        self.parameters = SnapshotSwap(specs, values, self.build_snapshot)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.lockstep = values.get('clock_mode', LOCKSTEP) == LOCKSTEP
        if router is not None and self.lockstep:
            Node.destroy_node(self)   # a subclass's teardown would find nothing of its own
            raise ParameterError('clock_mode: lockstep: the direct loop (--loop direct) runs '
                                 'in realtime only (in lockstep the plant waits for each '
                                 'command, which the direct loop would answer inside its own '
                                 'publish); set clock_mode: realtime')
        self.wall_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self.dropped = collections.Counter()      # 'topic: reason' -> count
        self._conditions = {}                     # key -> (level, message)
        self._conditions_lock = threading.Lock()  # a watchdog thread sets conditions too
        self._last_drop_log = {}
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._diagnostics_timer = self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics,
                                                    clock=self.wall_clock)

    # -- parameters -------------------------------------------------------------------------

    def _read(self, spec, name):
        value = self.get_parameter(name).value
        return tuple(value) if spec.type == 'string_array' else value

    def build_snapshot(self, values):
        """Return the immutable parameter snapshot of the sample loop (subclasses)."""
        raise NotImplementedError

    @property
    def snapshot(self):
        """Return the parameter snapshot of the current sample."""
        return self.parameters.snapshot

    def value(self, name):
        """Return the current value of one of this node's parameters."""
        return self.parameters.values[name]

    def _validate_parameters(self, parameters):
        reason = self.parameters.validate({item.name: item.value for item in parameters})
        return SetParametersResult(successful=reason is None, reason=reason or '')

    def _apply_parameters(self, parameters):
        changes = {item.name: item.value for item in parameters
                   if item.name in self.parameters.specs}
        if not changes:
            return
        self.parameters.apply(changes)
        self.on_parameters_applied(changes)
        self.get_logger().info('parameters applied: ' + ', '.join(
            f'{name}={value!r}' for name, value in changes.items()))

    def on_parameters_applied(self, changes):
        """React to applied parameter changes beyond the snapshot (subclasses)."""

    # -- topics -------------------------------------------------------------------------------

    def create_subscription(self, message_type, topic, callback, *args, **kwargs):
        """Subscribe with ``callback`` guarded: should it raise, the node ends (worker_failed)."""
        return super().create_subscription(message_type, topic, guarded(self, callback),
                                           *args, **kwargs)

    def create_timer(self, period, callback, *args, **kwargs):
        """Create a timer with ``callback`` guarded, as ``create_subscription``."""
        return super().create_timer(period, guarded(self, callback), *args, **kwargs)

    def data_publisher(self, message_type, topic):
        """
        Return a publisher of a package topic (DATA_QOS).

        Without rclpy's default QoS-event handlers: each is one more waitable that the
        executor rebuilds its wait set with on every callback, which bounds lockstep speed.
        """
        publisher = self.create_publisher(
            message_type, topic, DATA_QOS,
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        if self.router is not None:
            self.router.publisher(topic, publisher)
        return publisher

    def clock_ns(self):
        """
        Return the node's ROS clock [ns], without rclpy's Time objects (the sample path's).

        Its sim time when ``use_sim_time``, else the system time, as rcl's ROS clock is then.
        """
        clock = self.get_clock()
        if clock.ros_time_is_active:
            return clock.now().nanoseconds
        return time.time_ns()

    def subscriber_count(self, publisher):
        """Return the subscribers of ``publisher``: through ROS, and in-process (direct)."""
        count = publisher.get_subscription_count()
        if self.router is not None:
            count += self.router.consumers(publisher)
        return count

    def wait_for_acks(self, timeout=ACK_TIMEOUT):
        """
        Wait until the reliable subscribers have every message published; return True if so.

        Called as the node ends (runner, and before a plant shuts the context down at
        ``run_duration``): the last samples reach the recorder even as the process exits.
        """
        deadline = time.monotonic() + timeout
        acked = True
        for publisher in list(self.publishers):
            left = max(deadline - time.monotonic(), 0.0)
            try:
                acked = publisher.wait_for_all_acked(Duration(seconds=left)) and acked
            except Exception:  # noqa: B902 - a publisher already gone has nothing to send
                continue
        return acked

    def data_subscription(self, message_type, topic, callback, qos=None, raw=False):
        """
        Return a subscription to a package topic (LOOP_QOS, or REALTIME_QOS in realtime).

        In the direct loop the router delivers the topic in-process instead (None: no ROS
        subscription, so nothing from outside the process reaches the loop).
        """
        if self.router is not None:   # guarded as a subscription is: this node's failure
            self.router.subscribe(topic, guarded(self, callback))
            return None
        if qos is None:
            qos = LOOP_QOS if self.lockstep else REALTIME_QOS
        return self.create_subscription(
            message_type, topic, callback, qos, raw=raw,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))

    def send(self, publisher, message):
        """
        Publish ``message``; a publish the shutdown has overtaken is let go quietly.

        After Ctrl-C the executor may still run a callback whose context is already shut
        down; its publish then fails, and there is nothing left to tell. In the direct loop
        the router hands it to the in-process subscribers and queues its publish.
        """
        if self.router is not None:
            self.router.send(publisher, message)
            return
        self.publish_now(publisher, message)

    def publish_now(self, publisher, message):
        """Publish ``message`` now (``send`` without the router)."""
        try:
            publisher.publish(message)
        except rclpy_implementation.RCLError:
            if self.context.ok():
                raise

    # -- what went wrong ------------------------------------------------------------------------

    def drop(self, topic, error):
        """Count a dropped message by topic and reason; log it, at most every few seconds."""
        reason = error.reason if isinstance(error, MessageError) else str(error)
        key = f'{topic}: {reason}'
        self.dropped[key] += 1
        now = wall_time()
        if now - self._last_drop_log.get(key, -DROP_LOG_PERIOD) >= DROP_LOG_PERIOD:
            self._last_drop_log[key] = now
            detail = ' '.join(str(error).split())[:200]
            self.get_logger().warning(f'dropped a message on {topic}: {detail} '
                                      f'({self.dropped[key]} so far)')

    def decode(self, topic, decoder, message, *args):
        """Return ``decoder(message, *args)``, or None once the message is dropped and counted."""
        try:
            return decoder(message, *args)
        except MessageError as error:
            self.drop(topic, error)
            return None

    def condition(self, key, level, message=''):
        """Set a named condition reported on /diagnostics; level None clears it."""
        with self._conditions_lock:
            if level is None:
                self._conditions.pop(key, None)
            else:
                self._conditions[key] = (level, message)

    def fatal(self, key, message):
        """
        End the node and its process: ERROR ``message`` on the log and /diagnostics, exit 1.

        The condition ``key`` holds the message; the context is shut down, so the runner's
        spin ends and the process exits with ``exit_code`` 1 (plant_sim's non-finite state,
        a worker thread that raised). A node with outputs to make safe does that first. The
        ERROR, and what went before it (the safe value), are acknowledged by the reliable
        subscribers first (ACK_TIMEOUT at most): a message still in its writer when the
        process ends is lost.
        """
        self.condition(key, DiagnosticStatus.ERROR, message)
        self.get_logger().error(message)
        self.publish_diagnostics()
        self.wait_for_acks()
        self.exit_code = 1
        rclpy.try_shutdown(context=self.context)

    def start_worker(self, target, name, *args):
        """
        Start a daemon thread ``name`` that runs ``target(*args)``; return the Thread.

        No worker dies silently: one that raises calls ``worker_failed`` with its name and
        the exception (in that thread).
        """
        def run():
            try:
                target(*args)
            except Exception as error:  # noqa: B902 - every failure ends the node clearly
                self.worker_failed(name, error)
        thread = threading.Thread(target=run, name=name, daemon=True)
        thread.start()
        return thread

    def worker_failed(self, name, error):
        """End the node for a worker thread that raised (subclasses go safe first)."""
        self.fatal(f'thread {name}', f'thread {name} failed: {failure_text(error)}; the node '
                                     'stops')

    def has_condition(self, key):
        """Return whether condition ``key`` is set."""
        return key in self._conditions

    def conditions(self):
        """Return ``{key: (level, message)}`` of the conditions set now."""
        with self._conditions_lock:
            return dict(self._conditions)

    # -- diagnostics ----------------------------------------------------------------------------

    def diagnostic_values(self):
        """Return extra ``{key: value}`` pairs for /diagnostics (subclasses extend)."""
        return {}

    def status(self):
        """Return this node's DiagnosticStatus: the worst condition decides the level."""
        level = DiagnosticStatus.OK
        messages = []
        conditions = sorted(self.conditions().items())
        for key, (condition_level, message) in conditions:
            level = max(level, condition_level)
            messages.append(message or key)
        dropped = dict(self.dropped)
        if dropped:
            level = max(level, DiagnosticStatus.WARN)
            messages.append(f'{sum(dropped.values())} messages dropped (malformed, impossible '
                            'or out of sequence)')
        values = {f'dropped {key}': count for key, count in sorted(dropped.items())}
        values.update({f'condition {key}': LEVEL_NAMES[condition_level]
                       for key, (condition_level, _) in conditions})
        values.update(self.diagnostic_values())
        return DiagnosticStatus(level=level, name=f'{self.get_name()}: status',
                                message='; '.join(messages) or 'ok',
                                hardware_id='edob_hydraulics', values=key_values(values))

    def extra_statuses(self):
        """Return further DiagnosticStatus messages to publish (subclasses extend)."""
        return []

    def publish_diagnostics(self):
        """Publish this node's status (and its extra statuses) on /diagnostics."""
        array = DiagnosticArray(status=[self.status()] + list(self.extra_statuses()))
        array.header.stamp = self.get_clock().now().to_msg()
        self.publish_now(self._diagnostics, array)

    def flush_direct(self):
        """Publish what the direct loop queued (the thread that drives it, per sample)."""
        if self.router is None:
            return
        self.router.flush()
        if self.router.broken and 'publishing' not in self._conditions:
            # The valve is still driven; what is lost is every topic of the loop (the bag,
            # the echoes): said once, as an ERROR, and on /diagnostics until the end.
            text = ("publishing: the direct loop's publishing process has ended; the loop "
                    'runs on, its topics are no longer published')
            self.condition('publishing', DiagnosticStatus.ERROR, text)
            self.get_logger().error(text)

    def last_words(self):
        """
        Close what the node holds and return its last lines, for stderr (subclasses extend).

        Called once the executor has stopped: by then the context may be shut down and the
        rosout logger gone, so the runner prints the lines itself.
        """
        return []
