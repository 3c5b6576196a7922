"""
hardware_bridge: the loop's plant side on a real test bench, a lifecycle node.

It takes plant_sim's place: the observer, the controllers, the recorder and the evaluation
see the same topics, layouts and stamps (README, "Topic contract"). Between it and the
rig's realtime target run the packets of the bench protocol (edob_hydraulics/bench,
docs/BENCH_PROTOCOL.md) over a Transport (``bridge.transport``: udp). The protocol logic is
``bench.bridge.BridgeCore``, the safety logic ``sequencing.supervisor.SafetySupervisor``;
this node is the plumbing between them and ROS.

Lifecycle (``ros2 lifecycle set|get|list /hardware_bridge``):

- configure: opens the transport and waits up to ``bridge.configure_timeout`` for a valid
  measurement packet of protocol version 1 (sending safe command packets meanwhile, so a
  target that waits for its peer starts); fails, with one line saying why, otherwise.
- inactive: every measurement packet is published (``/cylinder/measurement``, the
  JointState when someone subscribes) and the newest is answered with the safe value (0 V,
  enable 0; its safety record too).
- activate (refused while the target reports a fault: it re-arms with the enable-0
  answers of the inactive state, then a target reports clean): the run starts at sample 0
  (its reference from the beginning; the observer and the controller start over, as for a
  restarted plant), and from then on the newest measurement is answered with the
  controller's newest valve command through the supervisor (stroke, pressure, slew,
  timeout, e-stop), as soon as the command answering it arrives; when the next measurement
  comes first, the command held meanwhile answers that one at once, and it waits for its
  own command in turn (``bench.bridge.Responder``).
- The bridge answers only the newest measurement: each time the receive thread wakes it
  drains the socket, publishes every measurement it found queued, in order (the observer
  and the controller step through a backlog sample by sample), and answers the newest only,
  so every command packet echoes the newest sequence received and the supervisor judges
  the present. The measurements left unanswered are counted (``measurements_skipped`` on
  /diagnostics and in the summary when it stops), as are the late answers
  (``late_answers``: the held command went out because the controller's did not come
  before the next measurement).
- deactivate: the safe value at once, then inactive again. cleanup, shutdown and error: the
  safe value, then the transport is closed.

Services ``~/estop`` (latches the e-stop: 0 V until ``~/reset``) and ``~/reset``
(std_srvs/Trigger). Every trip is a condition on /diagnostics with its cause, reported the
moment it starts and ends, and each sample's trip mask is on ``topics.bridge_safety``.
With ``bridge.autostart`` it configures and activates by itself once
``bridge.start_subscribers`` nodes subscribe to the measurement and ``bridge.start_delay``
has passed, as plant_sim starts; with ``bridge.run_duration`` it goes safe after that much
of the run and exits 0, as plant_sim does (edob-run). It reports the latency it adds
(datagram in to measurement published, valve command in to packet sent; p50/p99) on
/diagnostics and when it stops.
Realtime only: ``clock_mode: lockstep`` is refused (a rig cannot wait for a command).
SIGINT/SIGTERM: the safe value is sent, the transport closed, exit 0.

A valve command without the sample label (a plain ``ros2 topic pub``) answers no sample:
it is dropped and counted (``dropped valve_command: no_sample``), as any malformed one.
No worker thread dies silently: one that raises (the receive thread ``bridge_receive``,
``bridge_finish``) sends the safe value (0 V, enable 0) to the target at once, reports the
cause as an ERROR on the log and /diagnostics, and the node goes through ErrorProcessing
(shutting down fails with ERROR, the error callback closes the transport) to finalized; the
process exits 1.
"""

import threading
import time
import typing

from diagnostic_msgs.msg import DiagnosticStatus
from edob_hydraulics.bench import bridge, protocol
from edob_hydraulics.bench.transport import TransportError, UdpTransport
from edob_hydraulics.core import actuator
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.nodes import base, runner
from edob_hydraulics.sequencing import gate
from edob_hydraulics.sequencing import supervisor as safety
from edob_hydraulics.sequencing.plant import StartGate
import msg_adapters
from msg_adapters import wire
import numpy as np
import rclpy
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

NODE_NAME = 'hardware_bridge'
UDP = 'udp'
SAFETY = msg_adapters.StampedLayout('bridge_safety', bridge.SAFETY_FIELDS)
RECEIVE_PERIOD = 0.05    # [s] the receive thread looks at its stop request this often
DRAIN_LIMIT = 4096       # datagrams taken at one wake-up at most (4 s at 1 kHz)
FAILURE_WATCH_PERIOD = 0.05   # [s] the executor looks for a worker thread's failure this often
FAILURE_GRACE = 2.0      # [s] then the failed thread shuts the process down by itself
WAKE_PERIOD = 0.01       # [s] configure sends a safe command this often while it waits
AUTOSTART_PERIOD = 0.1   # [s] autostart tries to configure and activate this often
LATENCY_LIMIT = 3_600_000   # latencies kept per path: an hour at 1 kHz
LEVELS = {safety.WARN: DiagnosticStatus.WARN, safety.ERROR: DiagnosticStatus.ERROR}
SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR


class CylinderAreas(typing.NamedTuple):
    """The cylinder's areas [m^2], as ``actuator.force`` takes them (a compiled function)."""

    piston_area: float
    annulus_area: float


class BridgeSnapshot(typing.NamedTuple):
    """The bridge's parameters as its sample path reads them."""

    core: bridge.BridgeSettings
    supervisor: safety.SupervisorSettings
    areas: CylinderAreas


def bridge_snapshot(values):
    """Return the BridgeSnapshot of the flat parameter ``values`` (ParameterError if bad)."""
    bits, signed = values['scales.adc_bits'], values['scales.adc_signed']
    scales = tuple(protocol.full_scale(values[f'scales.{name}.offset'],
                                       values[f'scales.{name}.offset']
                                       + values[f'scales.{name}.range'], bits, signed)
                   for name in protocol.CHANNELS)
    core = bridge.BridgeSettings(values['sample_time'], scales,
                                 values['bridge.velocity_time_constant'],
                                 values['bridge.restart_confirm'])
    limits = safety.SupervisorSettings(
        sample_time=values['sample_time'], stroke=values['cylinder.stroke'],
        stroke_margin=values['supervisor.stroke_margin'],
        approach_margin=values['supervisor.approach_margin'],
        pressure_max=values['supervisor.pressure_max'],
        slew_rate=values['supervisor.slew_rate'],
        command_timeout_samples=values['supervisor.command_timeout_samples'],
        max_command=min(values['valve.max_command'], protocol.MAX_VOLTAGE))
    try:
        limits.check()
    except ValueError as error:
        raise ParameterError(f'supervisor.stroke_margin, supervisor.approach_margin: {error}') \
            from None
    return BridgeSnapshot(core, limits, CylinderAreas(float(values['cylinder.piston_area']),
                                                      float(values['cylinder.annulus_area'])))


def _transition(name):
    """Wrap a transition callback: an exception is one log line and ERROR, not silence."""
    def wrap(method):
        def callback(self, state):
            try:
                return method(self, state)
            except Exception as error:  # noqa: B902 - rclpy would swallow it without a word
                self.get_logger().error(f'{name}: {runner.one_line(error)}')
                return ERROR
        callback.__doc__ = method.__doc__
        callback.__name__ = method.__name__
        return callback
    return wrap


class HardwareBridge(base.EdobNode, LifecycleNode):
    """The rig behind plant_sim's topics (module docstring)."""

    SCHEDULING_ROLE = 'critical'

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        refusal = None
        if self.lockstep:
            refusal = ('clock_mode: lockstep: hardware_bridge runs on the wall clock only (a rig '
                       'cannot wait for a command); set clock_mode: realtime')
        elif self.value('bridge.transport') != UDP:
            refusal = (f'bridge.transport: {self.value("bridge.transport")!r} is not available '
                       f'(one of: {UDP})')
        if refusal is not None:
            self.destroy_node()
            raise ParameterError(refusal)
        snapshot = self.snapshot
        self.core = bridge.BridgeCore(snapshot.core)
        self.supervisor = safety.SafetySupervisor(snapshot.supervisor)
        self.lock = threading.RLock()     # the receive thread against the executor's callbacks
        self.transport = None
        self.active = False
        self.responder = bridge.Responder()   # which Sample the controller's command answers
        self.answered = 0
        self.device_status = 0
        self.last_packet_at = None
        self._foreign = 0
        self._thread = None
        self._stop = threading.Event()
        self._trips = frozenset()
        self.target = (self.value('bridge.target_address'), self.value('bridge.target_port'))
        self.valve_names = self.value('valve_names')
        self.command_wire = wire.ValveCommandWire(self.valve_names,
                                                  self.snapshot.supervisor.max_command)
        self.measurement_wire = wire.StampedWire(msg_adapters.MEASUREMENT)
        self.safety_wire = wire.StampedWire(SAFETY)
        self.joint_name = self.value('joint_name')
        self.pub_measurement = self.data_publisher(Float64MultiArray,
                                                   self.value('topics.measurement'))
        self.pub_joint = self.data_publisher(JointState, self.value('topics.joint_states'))
        self.pub_safety = self.data_publisher(Float64MultiArray,
                                              self.value('topics.bridge_safety'))
        self.data_subscription(Float64MultiArray, self.value('topics.valve_command'),
                               self.on_command, raw=True)
        self.create_service(Trigger, '~/estop', self.on_estop)
        self.create_service(Trigger, '~/reset', self.on_reset)
        self.run_samples = int(round(self.value('bridge.run_duration')
                                     / self.value('sample_time')))
        self.start_gate = StartGate(self.value('bridge.start_subscribers'),
                                    self.value('bridge.start_delay'))
        self.finished = False
        self.failure = None               # why a worker thread failed: the node stops
        self._failure_handled = threading.Event()
        self.create_timer(FAILURE_WATCH_PERIOD, self.watch_failure, clock=self.wall_clock)
        # The JointState's effort is compiled for the areas' type at its first call: now.
        actuator.force(0.0, 0.0, snapshot.areas)
        # [ns] the latency the bridge adds: datagram in to measurement published, valve
        # command in to its packet sent.
        self.latency_ns = {'measurement': [], 'command': []}
        self._autostart_timer = None
        if self.value('bridge.autostart'):
            self._autostart_timer = self.create_timer(AUTOSTART_PERIOD, self.autostart,
                                                      clock=self.wall_clock)
            self.get_logger().info(f'autostart: configure and activate, target {self.where()}')
        else:
            self.get_logger().info(f'unconfigured: target {self.where()}; configure and '
                                   'activate with ros2 lifecycle set')

    def build_snapshot(self, values):
        """Return the BridgeSnapshot."""
        return bridge_snapshot(values)

    def where(self):
        """Return ``host:port`` of the target."""
        return f'{self.target[0]}:{self.target[1]}'

    # -- lifecycle ----------------------------------------------------------------------------

    def make_transport(self):
        """Return the (unopened) Transport of ``bridge.transport``."""
        return UdpTransport((self.value('bridge.local_address'), self.value('bridge.local_port')),
                            self.target)

    @_transition('configure')
    def on_configure(self, state):
        """Open the transport; succeed once the target answers with protocol version 1."""
        transport = self.make_transport()
        try:
            transport.open()
        except TransportError as error:
            self.get_logger().error(f'configure: {runner.one_line(error)}')
            return FAILURE
        reason = self.handshake(transport)
        if reason is not None:
            transport.close()
            self.get_logger().error(f'configure: {reason}')
            return FAILURE
        with self.lock:
            self.core.reset()
            self.responder.clear()
            self.active = False
            self.transport = transport
            self._foreign = 0
            self.last_packet_at = base.wall_time()
        self.condition('device_silent', None)
        self._stop = threading.Event()
        self._thread = self.start_worker(self.receive_loop, 'bridge_receive', transport,
                                         self._stop)
        local = transport.address
        self.get_logger().info(f'configured: target {self.where()} answers (protocol version '
                               f'{protocol.VERSION}), receiving on {local[0]}:{local[1]}; '
                               'inactive: valve at 0 V, enable 0')
        return SUCCESS

    def handshake(self, transport):
        """Return None once a valid measurement packet came, else why not (one line)."""
        timeout = self.value('bridge.configure_timeout')
        self.get_logger().info(f'configure: waiting up to {timeout:g} s for the target at '
                               f'{self.where()}, sending 0 V, enable 0')
        deadline = base.wall_time() + timeout
        refused = {}
        version = None
        while True:
            left = deadline - base.wall_time()
            if left <= 0.0:
                break
            if self.stop_requested.is_set():   # Ctrl-C: no waiting out configure_timeout
                return 'interrupted (Ctrl-C or SIGTERM): the node stops'
            transport.send(self.core.command_packet(0.0, False))
            got = transport.receive(min(WAKE_PERIOD, left))
            if got is None:
                continue
            try:
                packet = self.core.decode(got[0])
            except protocol.ProtocolError as error:
                refused[error.reason] = refused.get(error.reason, 0) + 1
                if error.reason == protocol.WRONG_VERSION and len(got[0]) >= 6:
                    version = int.from_bytes(bytes(got[0][4:6]), 'little')
                continue
            # Activate judges the target's flags: those of this first packet until more come.
            self.on_device_status(packet.status)
            return None
        if version is not None:
            return (f'protocol version {version} from {self.where()}, expected '
                    f'{protocol.VERSION}')
        if refused:
            reasons = ', '.join(f'{reason} {count}' for reason, count in sorted(refused.items()))
            return (f'no valid measurement from {self.where()} within {timeout:g} s '
                    f'({reasons})')
        foreign = f' ({transport.foreign} from other hosts)' if transport.foreign else ''
        return f'no answer from {self.where()} within {timeout:g} s{foreign}'

    @_transition('activate')
    def on_activate(self, state):
        """Forward the controller's valve commands through the supervisor."""
        with self.lock:
            if self.supervisor.latched_cause is not None:
                self.get_logger().error('activate: the e-stop is latched '
                                        f'({self.supervisor.latched_cause}); call '
                                        f'{self.get_name()}/reset first')
                return FAILURE
            faults = protocol.status_names(self.device_status & protocol.FAULTS)
            if faults:
                # Inactive, the bridge answers with enable 0, which acknowledges a tripped
                # watchdog: the target reports clean a sample later, then activate succeeds.
                self.get_logger().error('activate: the target reports '
                                        f'{", ".join(faults)}; not armed')
                return FAILURE
            silent = base.wall_time() - (self.last_packet_at or 0.0)
            if silent > self.value('bridge.device_timeout'):
                self.get_logger().error(f'activate: no measurement from {self.where()} for '
                                        f'{silent:.3f} s')
                return FAILURE
            self.core.start_run()
            self.responder.clear()
            self.supervisor.arm(0)
            self.active = True
        self.get_logger().info('active: the run starts at sample 0; valve commands are '
                               'forwarded through the supervisor')
        return SUCCESS

    @_transition('deactivate')
    def on_deactivate(self, state):
        """Send the safe value at once; inactive again."""
        self.go_safe()
        self.get_logger().info('inactive: valve at 0 V, enable 0')
        return SUCCESS

    @_transition('cleanup')
    def on_cleanup(self, state):
        """Send the safe value, close the transport."""
        self.close('cleanup')
        return SUCCESS

    @_transition('shutdown')
    def on_shutdown(self, state):
        """Send the safe value, close the transport (ERROR after a worker's failure)."""
        self.close('shutdown')
        if self.failure is not None:
            self.get_logger().error('shutdown: a worker thread failed (above); errorprocessing')
            return ERROR
        return SUCCESS

    def on_error(self, state):
        """Send the safe value, close the transport; unconfigured again (finalized: failed)."""
        try:
            self.close('error')
        except Exception as error:  # noqa: B902 - the transport is gone either way
            self.get_logger().error(f'error: {runner.one_line(error)}')
        if self.failure is not None:
            self.get_logger().error('error: a worker thread failed; finalized, the process '
                                    'exits 1')
            return FAILURE
        return SUCCESS

    def autostart(self):
        """Configure and activate (``bridge.autostart``); try again until both succeed."""
        state = self._state_machine.current_state[1]
        if self.failure is not None:
            return
        if not self.start_gate.ready(base.wall_time(),
                                     self.pub_measurement.get_subscription_count()):
            return
        if state == 'unconfigured':
            if self.trigger_configure() != SUCCESS:
                return
            state = 'inactive'
        if state == 'inactive' and self.trigger_activate() != SUCCESS:
            return
        self._autostart_timer.cancel()   # active, or a person took over

    def go_safe(self):
        """Leave active: answer the newest sample with the safe value now; return if sent."""
        with self.lock:
            self.active = False
            answers = self.responder.clear() or self.core.last
            sent = self.transport is not None
            if sent:
                self.transport.send(self.core.command_packet(self.supervisor.safe(), False,
                                                             answers))
            self.clear_trips()
            return sent

    def close(self, why):
        """Stop the receive thread, send the safe value, close the transport."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(5.0)
        self._thread = None
        self.go_safe()
        with self.lock:
            transport, self.transport = self.transport, None
        if transport is None:
            return False
        transport.close()
        self.get_logger().info(f'{why}: safe value (0 V, enable 0) sent to {self.where()}, '
                               'transport closed')
        return True

    # -- packets ------------------------------------------------------------------------------

    def receive_loop(self, transport, stop):
        """Take the target's packets until ``stop`` (a thread of its own), all queued at once."""
        silence = self.value('bridge.device_timeout')
        while not stop.is_set():
            try:
                got = transport.receive(min(RECEIVE_PERIOD, silence))
                queued = [] if got is None else [got] + transport.drain(DRAIN_LIMIT - 1)
            except (TransportError, AttributeError):
                if stop.is_set():
                    return       # closed meanwhile
                raise            # the node cannot hear the target: it stops (worker_failed)
            arrived = time.monotonic_ns()
            self.count_foreign(transport)
            if not queued:
                self.check_silence(silence)
                continue
            with self.lock:
                if stop.is_set():
                    return
                try:
                    if self.take_batch([datagram for datagram, _ in queued]):
                        self._keep('measurement', time.monotonic_ns() - arrived)
                except TransportError as error:
                    self.condition('transport', DiagnosticStatus.ERROR,
                                   f'transport: {runner.one_line(error)}')

    def count_foreign(self, transport):
        """Count the datagrams the transport skipped as foreign (not from the target)."""
        if transport.foreign != self._foreign:
            self.drop('device', msg_adapters.MessageError(
                'foreign', f'{transport.foreign - self._foreign} datagrams not from '
                           f'{self.target[0]}'))
            self.dropped['device: foreign'] = transport.foreign
            self._foreign = transport.foreign

    def check_silence(self, silence):
        """Report a silent target once it has been silent for ``bridge.device_timeout``."""
        since = self.last_packet_at
        if since is None or self.has_condition('device_silent'):
            return
        if base.wall_time() - since > silence:
            message = (f'no measurement from {self.where()} for {silence:g} s '
                       '(bridge.device_timeout): no commands go out; the target holds its '
                       'valve by its own watchdog')
            self.condition('device_silent', DiagnosticStatus.WARN, message)
            self.get_logger().warning(message)

    def take_batch(self, datagrams):
        """
        Take the datagrams queued at one wake-up: publish every sample, answer the newest.

        Return whether a sample was published. The answer goes out before the backlog is
        published: the safe value while inactive, the held command while active when the
        controller's command for the previous newest sample did not come (Responder).
        """
        if self.finished:
            return False
        batch = self.core.take_queued(datagrams, self.get_clock().now().nanoseconds)
        for error in batch.errors:
            self.drop('device', msg_adapters.MessageError(error.reason, str(error)))
        newest = batch.newest
        if newest is None:
            return False
        self.last_packet_at = base.wall_time()
        if self.has_condition('device_silent'):
            self.condition('device_silent', None)
            self.get_logger().info(f'measurements from {self.where()} resumed')
        for sample in batch.samples:
            if sample.restarted:
                self.on_restart(sample)
            if sample.status != self.device_status:
                self.on_device_status(sample.status)
        if self.active and 0 < self.run_samples <= newest.sample:
            for sample in batch.samples:
                if sample.sample >= self.run_samples:
                    break
                self.publish_sample(sample)
            self.finish()
            return False
        if not self.active:
            self.send_safe(newest)
        elif self.responder.arrived(newest):
            self.answer(newest)   # its controller's command did not come in time: the held one
        for sample in batch.samples:
            self.publish_sample(sample)
        return True

    def finish(self):
        """Stop at bridge.run_duration: safe value, report, shut down so the process exits."""
        self.finished = True
        self.go_safe()
        self.get_logger().info(f'run_duration reached after {self.run_samples} samples: '
                               f'valve at 0 V, enable 0; {self.stream_text()}')
        self.publish_diagnostics()
        self.start_worker(self._end, 'bridge_finish')

    def _end(self):
        self.wait_for_acks()   # the last samples reach the recorder before the context ends
        rclpy.try_shutdown(context=self.context)

    def stream_text(self):
        """Return the measurements taken, skipped and answered late, as one phrase."""
        return (f'{self.core.samples} measurements taken, {self.core.skipped} skipped (a newer '
                f'one was queued behind them), {self.responder.late} answered late with the '
                'held command')

    def _keep(self, path, nanoseconds):
        kept = self.latency_ns[path]
        if len(kept) < LATENCY_LIMIT:
            kept.append(nanoseconds)

    def latency_text(self):
        """Return the added latencies as ``path p50/p99 [ms]`` text (empty before any)."""
        parts = []
        for path, kept in self.latency_ns.items():
            if kept:
                p50, p99 = np.percentile(np.asarray(kept) / 1e6, [50, 99])
                parts.append(f'{path} in to out p50 {p50:.3f} ms, p99 {p99:.3f} ms')
        return '; '.join(parts)

    def on_restart(self, sample):
        """Say that the target restarted and the bridge re-synced."""
        replayed = self.core.drops.get(protocol.REPLAYED, 0)
        if replayed:
            self.dropped[f'device: {protocol.REPLAYED}'] = replayed
        else:
            self.dropped.pop(f'device: {protocol.REPLAYED}', None)
        message = (f'the target restarted (sequence {sample.sequence}): re-synced, the loop '
                   f'goes on at sample {sample.sample} ({self.core.restarts} restarts)')
        self.condition('device_restart', DiagnosticStatus.WARN, message)
        self.get_logger().warning(message)

    def on_device_status(self, status):
        """Report the target's fault flags as a condition, once when they change."""
        self.device_status = status
        faults = protocol.status_names(status & protocol.FAULTS)
        if faults:
            message = 'target reports: ' + ', '.join(faults)
            if status & protocol.STATUS_WATCHDOG_TRIPPED:
                message += ' (deactivate and activate to re-arm)'
            self.condition('device_status', DiagnosticStatus.ERROR, message)
            self.get_logger().warning(message)
        elif self.has_condition('device_status'):
            self.condition('device_status', None)
            self.get_logger().info('target reports no fault')

    def publish_sample(self, sample):
        """Publish a sample as plant_sim does: the loop's message first."""
        self.send(self.pub_measurement, self.measurement_wire.encode(
            sample.sample, sample.stamp_ns, sample.measurement))
        if self.pub_joint.get_subscription_count():
            position, velocity, piston_pressure, rod_pressure, _ = sample.measurement
            self.send(self.pub_joint, msg_adapters.encode_joint_state(
                self.joint_name, sample.stamp_ns, position, velocity,
                actuator.force(piston_pressure, rod_pressure, self.snapshot.areas)))

    def send_safe(self, sample):
        """Answer ``sample`` with the safe value, enable 0 (inactive)."""
        voltage = self.supervisor.safe()
        self.transport.send(self.core.command_packet(voltage, False, sample))
        self.record(sample, voltage, voltage, False, 0)

    def answer(self, sample):
        """
        Answer ``sample`` with the supervised command (active).

        A latched e-stop disarms the valve too (enable 0, as inactive): the target holds its
        safe value whatever the voltage, and re-arms only when reset lets enable 1 through.
        """
        decision = self.supervisor.step(sample.sample, sample.measurement)
        enabled = self.supervisor.latched_cause is None
        self.transport.send(self.core.command_packet(decision.voltage, enabled, sample))
        self.answered += 1
        self.record(sample, decision.voltage, decision.requested, enabled, decision.mask)
        self.report_trips(decision.trips)

    def record(self, sample, applied, requested, enabled, mask):
        """Publish the safety record of ``sample`` (for the recording)."""
        self.send(self.pub_safety, self.safety_wire.encode(
            sample.sample, sample.stamp_ns,
            [applied, requested, 1.0 if enabled else 0.0, float(mask), float(sample.status),
             float(sample.lost)]))

    def report_trips(self, trips):
        """Keep a condition per active trip; log and report at once when they change."""
        names = frozenset(trip.name for trip in trips)
        for trip in trips:
            self.condition(f'trip {trip.name}', LEVELS[trip.level], f'{trip.name}: {trip.cause}')
        if names == self._trips:
            return
        for trip in trips:
            if trip.name not in self._trips:
                self.get_logger().warning(f'trip {trip.name}: {trip.cause}')
        for name in self._trips - names:
            self.condition(f'trip {name}', None)
            self.get_logger().info(f'trip {name} cleared')
        self._trips = names
        self.publish_diagnostics()

    def clear_trips(self):
        """Clear the trip conditions (inactive), but the latched e-stop's."""
        for name in self._trips:
            if name != safety.ESTOP:
                self.condition(f'trip {name}', None)
        self._trips = frozenset(name for name in self._trips if name == safety.ESTOP)

    # -- the controller's commands, services ------------------------------------------------------

    def on_command(self, message):
        """Take the valve command; answer the pending sample when it answers that one."""
        arrived = time.monotonic_ns()
        decoded = self.decode('valve_command', self.command_wire.decode_sampled, message)
        if decoded is None:
            return
        sample, _, commands = decoded
        with self.lock:
            present = self.core.sample or 0
            if sample >= 0 and not gate.command_label_fresh(
                    sample, present, self.snapshot.supervisor.command_timeout_samples):
                self.drop('valve_command', msg_adapters.MessageError(
                    wire.STALE_LABEL,
                    f'valve command of sample {sample} at sample {present}: older than the '
                    'command timeout or ahead of the present sample'))
                return
            if sample < 0:
                self.supervisor.watchdog_command()
            elif not self.supervisor.command(float(commands[0]), self.core.sample or 0):
                return
            if not self.active or self.transport is None:
                return
            answers = self.responder.commanded(sample)
            if answers is not None:
                self.answer(answers)
                self._keep('command', time.monotonic_ns() - arrived)

    def on_estop(self, request, response):
        """Latch the e-stop: 0 V until ~/reset."""
        with self.lock:
            latched = self.supervisor.estop(f'{self.get_name()}/estop service')
            pending = self.responder.clear()
            if pending is not None and self.active and self.transport is not None:
                self.answer(pending)
        if latched:
            self.condition(f'trip {safety.ESTOP}', DiagnosticStatus.ERROR,
                           f'{safety.ESTOP}: e-stop latched by the estop service; call the '
                           'reset service to release it')
            self.get_logger().warning('e-stop latched: valve at 0 V until reset')
            self.publish_diagnostics()
        response.success = True
        response.message = ('e-stop latched: valve at 0 V until reset' if latched
                            else 'e-stop was latched already')
        return response

    def on_reset(self, request, response):
        """Release the e-stop latch; the command ramps up from 0 V."""
        with self.lock:
            released = self.supervisor.reset()
        if released:
            self.condition(f'trip {safety.ESTOP}', None)
            self._trips = self._trips - {safety.ESTOP}
            self.get_logger().info('e-stop released')
            self.publish_diagnostics()
        response.success = True
        response.message = 'e-stop released' if released else 'the e-stop was not latched'
        return response

    # -- diagnostics, the end ---------------------------------------------------------------------

    def diagnostic_values(self):
        """Report the lifecycle state, the stream and the supervisor's figures."""
        values = {'lifecycle_state': self._state_machine.current_state[1],
                  'target': self.where(), 'sample': self.core.sample,
                  'samples': self.core.samples, 'packets_lost': self.core.lost,
                  'sequence_gaps': self.core.gaps, 'device_restarts': self.core.restarts,
                  'commands_sent_active': self.answered,
                  'measurements_skipped': self.core.skipped,
                  'late_answers': self.responder.late,
                  'valve_commands_received': self.supervisor.commands,
                  'watchdog_commands': self.supervisor.watchdog_commands,
                  'device_status': ', '.join(protocol.status_names(self.device_status)) or
                  'none'}
        values.update({f'trips {name}': count
                       for name, count in sorted(self.supervisor.onsets.items())})
        if self.latency_text():
            values['added latency'] = self.latency_text()
        return values

    def last_words(self):
        """Send the safe value and close the transport (Ctrl-C, SIGTERM)."""
        if self.transport is None:
            return []
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
        with self.lock:
            self.active = False
            answers = self.responder.clear() or self.core.last
            self.transport.send(self.core.command_packet(self.supervisor.safe(), False,
                                                         answers))
            self.transport.close()
            self.transport = None
        latency = self.latency_text()
        return [f'stopped: safe value (0 V, enable 0) sent to {self.where()}, transport closed'
                f'; {self.stream_text()}' + (f'; added latency: {latency}' if latency else '')]

    # -- a worker thread that failed ----------------------------------------------------------

    def worker_failed(self, name, error):
        """
        End the node for a worker thread that raised (in that thread): the valve safe first.

        The safe value (enable 0) goes to the target at once, then the ERROR with the cause
        on the log and /diagnostics; the executor's failure watch takes the lifecycle
        through ErrorProcessing and shuts the process down (exit 1), or, should the executor
        not do so within FAILURE_GRACE, a timer thread shuts it down.
        """
        try:
            sent = self.go_safe()
            safe = (f'safe value (0 V, enable 0) sent to {self.where()}' if sent else
                    'no transport open, nothing sent (the target holds its valve by its own '
                    'watchdog)')
        except Exception as send_error:  # noqa: B902 - the report must go out regardless
            safe = (f'the safe value could not be sent ({base.failure_text(send_error)}); the '
                    'target holds its valve by its own watchdog')
        message = (f'thread {name} failed: {base.failure_text(error)}; {safe}; the node '
                   'stops (errorprocessing, exit 1)')
        self.condition(f'thread {name}', DiagnosticStatus.ERROR, message)
        self.get_logger().error(message)
        self.publish_diagnostics()
        self.failure = message   # after the report: the watch may end the context at once
        fallback = threading.Timer(FAILURE_GRACE, self._end_failed)
        fallback.daemon = True
        fallback.start()

    def watch_failure(self):
        """Take a worker's failure through ErrorProcessing and end the process (a timer)."""
        if self.failure is None or self._failure_handled.is_set():
            return
        self._failure_handled.set()
        if self._state_machine.current_state[1] in ('unconfigured', 'inactive', 'active'):
            self.trigger_shutdown()   # on_shutdown returns ERROR: errorprocessing, finalized
        self.exit_code = 1
        rclpy.try_shutdown(context=self.context)

    def _end_failed(self):
        if not self._failure_handled.is_set():
            self._failure_handled.set()
            self.exit_code = 1
            rclpy.try_shutdown(context=self.context)


def main(args=None):
    """Run hardware_bridge."""
    return runner.main_for(NODE_NAME, HardwareBridge, args)


if __name__ == '__main__':
    raise SystemExit(main())
