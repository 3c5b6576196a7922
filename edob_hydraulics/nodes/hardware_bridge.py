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
hardware_bridge: the loop's plant side on a real test bench, a lifecycle node.

It takes plant_sim's place (the same topics, layouts and stamps: docs/TOPICS.md)
and speaks the bench protocol (docs/BENCH_PROTOCOL.md) with the rig's realtime target over
a Transport (``bridge.transport``: udp). The session with the target, its handshake, the
pending sample, the held command, the trips and the safe-value send, is
``bench.session.BridgeSession``, the supervisor ``bench.supervisor``; this node is the
plumbing between them and ROS: parameters, the lifecycle, topics, services, /diagnostics.

- Lifecycle (``ros2 lifecycle set /hardware_bridge ...``): configure opens the transport
  and waits for the target; inactive answers every sample with the safe value
  (``valve.safe_command``, enable 0); activate arms and answers the newest measurement with
  the controller's newest command through the supervisor; deactivate, cleanup, shutdown
  and error send the safe value first.
- Services ``~/estop`` (latched, the safe value until ``~/reset``) and ``~/reset``.
- Each receive drains the socket, publishes every measurement and answers the newest only
  (``measurements_skipped``); a plain command without its sample label is dropped and
  counted; a worker thread that raises sends the safe value, reports an ERROR and ends the
  node through ErrorProcessing, exit 1.

docs/BENCH.md has the lifecycle in full, autostart, the safety figures and
the rig's params file.
"""

import functools
import threading
import time
import typing

from diagnostic_msgs.msg import DiagnosticStatus
from edob_hydraulics.bench import bridge, protocol, session
from edob_hydraulics.bench import supervisor as safety
from edob_hydraulics.bench.transport import TransportError, UdpTransport
from edob_hydraulics.core import actuator
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.nodes import base, runner
from edob_hydraulics.sequencing.plant import StartGate
from lifecycle_msgs.srv import ChangeState
import msg_adapters
from msg_adapters import wire
import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation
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
AUTOSTART_PERIOD = 0.1   # [s] autostart tries to configure and activate this often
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
        max_command=min(values['valve.max_command'], protocol.MAX_VOLTAGE),
        safe_command=values['valve.safe_command'])
    if abs(limits.safe_command) > limits.max_command:
        raise ParameterError(f'valve.safe_command: {limits.safe_command:g} V is beyond the '
                             f'valve command range +-{limits.max_command:g} V')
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


class HardwareBridge(base.EdobNode, LifecycleNode, session.SessionListener):
    """
    The rig behind plant_sim's topics: a lifecycle node, the plumbing of a BridgeSession.

    Parameters, lifecycle transitions, the e-stop services and /diagnostics are here; the
    session with the target is ``bench.session``. docs/BENCH.md.
    """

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
        run_samples = int(round(self.value('bridge.run_duration') / self.value('sample_time')))
        self.session = session.BridgeSession(snapshot.core, snapshot.supervisor, self,
                                             run_samples, clock=base.wall_time)
        self.lifecycle_state = 'unconfigured'
        self._foreign = 0
        self._thread = None
        self._stop = threading.Event()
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
        self._guard_change_state()
        self.start_gate = StartGate(self.value('bridge.start_subscribers'),
                                    self.value('bridge.start_delay'))
        self.failure = None               # why a worker thread failed: the node stops
        self._failure_handled = threading.Event()
        self.create_timer(FAILURE_WATCH_PERIOD, self.watch_failure, clock=self.wall_clock)
        # The JointState's effort is compiled for the areas' type at its first call: now.
        actuator.force(0.0, 0.0, snapshot.areas)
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

    def _guard_change_state(self):
        """
        Refuse a ChangeState the present state does not offer, instead of dying of it.

        rclpy's own service raises for a transition id the state lacks (a default request,
        id 0, from ``ros2 service call``), which would end the process with a traceback:
        its callback is wrapped so that the request is answered ``success: false``.
        """
        for service in self.services:
            if service.srv_type is ChangeState:
                service.callback = functools.partial(self._change_state_guarded,
                                                     service.callback)

    def _change_state_guarded(self, inner, request, response):
        try:
            return inner(request, response)
        except rclpy_implementation.RCLError as error:
            self.get_logger().warning(
                f'change_state: transition id {request.transition.id} '
                f'{request.transition.label!r} refused in state {self.lifecycle_state} '
                f'({runner.one_line(error)})')
            response.success = False
            return response

    def where(self):
        """Return ``host:port`` of the target."""
        return f'{self.target[0]}:{self.target[1]}'

    def safe_text(self):
        """Return the safe value as the log says it."""
        return f'{self.session.safe_command:g} V, enable 0'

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
        timeout = self.value('bridge.configure_timeout')
        self.get_logger().info(f'configure: waiting up to {timeout:g} s for the target at '
                               f'{self.where()}, sending {self.safe_text()}')
        reason = self.session.handshake(transport, timeout, self.stop_requested, self.where())
        if reason is not None:
            transport.close()
            self.get_logger().error(f'configure: {reason}')
            return FAILURE
        self.session.start(transport)
        self._foreign = 0
        self.condition('device_silent', None)
        self._stop = threading.Event()
        self._thread = self.start_worker(self.receive_loop, 'bridge_receive', transport,
                                         self._stop)
        local = transport.address
        self.lifecycle_state = 'inactive'
        self.get_logger().info(f'configured: target {self.where()} answers (protocol version '
                               f'{protocol.VERSION}), receiving on {local[0]}:{local[1]}; '
                               f'inactive: valve at {self.safe_text()}')
        return SUCCESS

    @_transition('activate')
    def on_activate(self, state):
        """Forward the controller's valve commands through the supervisor."""
        refusal = self.session.arm(self.value('bridge.device_timeout'))
        if refusal is not None:
            self.get_logger().error(f'activate: {refusal}')
            return FAILURE
        self.lifecycle_state = 'active'
        self.get_logger().info('active: the run starts at sample 0; valve commands are '
                               'forwarded through the supervisor')
        return SUCCESS

    @_transition('deactivate')
    def on_deactivate(self, state):
        """Send the safe value at once; inactive again."""
        self.session.disarm()
        self.lifecycle_state = 'inactive'
        self.get_logger().info(f'inactive: valve at {self.safe_text()}')
        return SUCCESS

    @_transition('cleanup')
    def on_cleanup(self, state):
        """Send the safe value, close the transport."""
        self.close('cleanup')
        self.lifecycle_state = 'unconfigured'
        return SUCCESS

    @_transition('shutdown')
    def on_shutdown(self, state):
        """Send the safe value, close the transport (ERROR after a worker's failure)."""
        self.close('shutdown')
        if self.failure is not None:
            self.get_logger().error('shutdown: a worker thread failed (above); errorprocessing')
            return ERROR
        self.lifecycle_state = 'finalized'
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
            self.lifecycle_state = 'finalized'
            return FAILURE
        self.lifecycle_state = 'unconfigured'
        return SUCCESS

    def autostart(self):
        """Configure and activate (``bridge.autostart``); try again until both succeed."""
        if self.failure is not None:
            return
        if not self.start_gate.ready(base.wall_time(),
                                     self.subscriber_count(self.pub_measurement)):
            return
        if self.lifecycle_state == 'unconfigured':
            if self.trigger_configure() != SUCCESS:
                return
        if self.lifecycle_state == 'inactive' and self.trigger_activate() != SUCCESS:
            return
        self._autostart_timer.cancel()   # active, or a person took over

    def close(self, why):
        """Stop the receive thread, send the safe value, close the transport."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(5.0)
        self._thread = None
        if self.session.close():
            self.get_logger().info(f'{why}: safe value ({self.safe_text()}) sent to '
                                   f'{self.where()}, transport closed')
            return True
        return False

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
            if stop.is_set():
                return
            self.resumed()
            try:
                outcome = self.session.take_batch([datagram for datagram, _ in queued],
                                                  self.clock_ns(), arrived)
            except TransportError as error:
                self.condition('transport', DiagnosticStatus.ERROR,
                               f'transport: {runner.one_line(error)}')
                continue
            self.flush_direct()   # the direct loop's messages, once the command is out
            if outcome == session.FINISHED:
                self.finish()
                return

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
        silent = self.session.silent_for()
        if silent is None or self.has_condition('device_silent'):
            return
        if silent > silence:
            message = (f'no measurement from {self.where()} for {silence:g} s '
                       '(bridge.device_timeout): no commands go out; the target holds its '
                       'valve by its own watchdog')
            self.condition('device_silent', DiagnosticStatus.WARN, message)
            self.get_logger().warning(message)

    def resumed(self):
        """Clear the silence once measurements come again."""
        if self.has_condition('device_silent'):
            self.condition('device_silent', None)
            self.get_logger().info(f'measurements from {self.where()} resumed')

    def finish(self):
        """Stop at bridge.run_duration: safe value, report, shut down so the process exits."""
        self.get_logger().info(f'run_duration reached after {self.session.run_samples} '
                               f'samples: valve at {self.safe_text()}; '
                               f'{self.session.stream_text()}')
        self.publish_diagnostics()
        self.start_worker(self._end, 'bridge_finish')

    def _end(self):
        self.wait_for_acks()   # the last samples reach the recorder before the context ends
        rclpy.try_shutdown(context=self.context)

    # -- SessionListener: what the session says -------------------------------------------------

    def publish_sample(self, sample):
        """Publish a sample as plant_sim does: the loop's message first."""
        self.send(self.pub_measurement, self.measurement_wire.encode(
            sample.sample, sample.stamp_ns, sample.measurement))
        if self.pub_joint.get_subscription_count():
            position, velocity, piston_pressure, rod_pressure, _ = sample.measurement
            self.send(self.pub_joint, msg_adapters.encode_joint_state(
                self.joint_name, sample.stamp_ns, position, velocity,
                actuator.force(piston_pressure, rod_pressure, self.snapshot.areas)))

    def publish_record(self, sample, applied, requested, enabled, mask):
        """Publish the safety record of ``sample`` (for the recording and bumpless re-arm)."""
        self.send(self.pub_safety, self.safety_wire.encode(
            sample.sample, sample.stamp_ns,
            [applied, requested, 1.0 if enabled else 0.0, float(mask), float(sample.status),
             float(sample.lost)]))

    def trips_changed(self, trips, started, cleared):
        """Keep a condition per active trip; log and report at once when they change."""
        for trip in trips:
            self.condition(f'trip {trip.name}', LEVELS[trip.level], f'{trip.name}: {trip.cause}')
        for trip in trips:
            if trip.name in started:
                self.get_logger().warning(f'trip {trip.name}: {trip.cause}')
        for name in cleared:
            self.condition(f'trip {name}', None)
            self.get_logger().info(f'trip {name} cleared')
        if started or cleared:
            self.publish_diagnostics()

    def device_status_changed(self, status):
        """Report the target's fault flags as a condition, once when they change."""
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

    def target_restarted(self, sample, replayed):
        """Say that the target restarted and the bridge re-synced."""
        if replayed:
            self.dropped[f'device: {protocol.REPLAYED}'] = replayed
        else:
            self.dropped.pop(f'device: {protocol.REPLAYED}', None)
        message = (f'the target restarted (sequence {sample.sequence}): re-synced, the loop '
                   f'goes on at sample {sample.sample} ({self.session.core.restarts} restarts)')
        self.condition('device_restart', DiagnosticStatus.WARN, message)
        self.get_logger().warning(message)

    def datagram_dropped(self, reason, text):
        """Count a datagram that was no valid measurement."""
        self.drop('device', msg_adapters.MessageError(reason, text))

    # -- the controller's commands, services ------------------------------------------------------

    def on_command(self, message):
        """Take the valve command; answer the pending sample when it answers that one."""
        arrived = time.monotonic_ns()
        decoded = self.decode('valve_command', self.command_wire.decode_sampled, message)
        if decoded is None:
            return
        sample, _, commands = decoded
        refused = self.session.command(sample, float(commands[0]), arrived)
        if refused is not None:
            self.drop('valve_command', msg_adapters.MessageError(*refused))

    def on_estop(self, request, response):
        """Latch the e-stop: the safe value until ~/reset."""
        latched = self.session.estop(f'{self.get_name()}/estop service')
        if latched:
            self.condition(f'trip {safety.ESTOP}', DiagnosticStatus.ERROR,
                           f'{safety.ESTOP}: e-stop latched by the estop service; call the '
                           'reset service to release it')
            self.get_logger().warning(f'e-stop latched: valve at {self.safe_text()} until '
                                      'reset')
            self.publish_diagnostics()
        response.success = True
        response.message = (f'e-stop latched: valve at {self.session.safe_command:g} V until '
                            'reset' if latched else 'e-stop was latched already')
        return response

    def on_reset(self, request, response):
        """Release the e-stop latch; the command ramps up from the safe value."""
        released = self.session.reset()
        if released:
            self.condition(f'trip {safety.ESTOP}', None)
            self.get_logger().info('e-stop released')
            self.publish_diagnostics()
        response.success = True
        response.message = 'e-stop released' if released else 'the e-stop was not latched'
        return response

    # -- diagnostics, the end ---------------------------------------------------------------------

    def diagnostic_values(self):
        """Report the lifecycle state, the stream and the supervisor's figures."""
        values = {'lifecycle_state': self.lifecycle_state, 'target': self.where()}
        values.update(self.session.figures())
        return values

    def last_words(self):
        """Send the safe value and close the transport (Ctrl-C, SIGTERM)."""
        if self.session.transport is None:
            return []
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
        self.session.close()
        latency = self.session.latency_text()
        return [f'stopped: safe value ({self.safe_text()}) sent to {self.where()}, transport '
                f'closed; {self.session.stream_text()}'
                + (f'; added latency: {latency}' if latency else '')]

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
            sent = self.session.disarm()
            safe = (f'safe value ({self.safe_text()}) sent to {self.where()}' if sent else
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
        if self.lifecycle_state in ('unconfigured', 'inactive', 'active'):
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
