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
The controller nodes: one class for every law of the controller table.

``cascade_controller`` (EDOBNC, DOBNC or NC, by the observer's gains), ``pi_controller``,
``arc_controller``, ``obcc_controller`` and whatever else the table (core/laws/table.py)
names are this one node with another law. Each generates the reference at the sample time
k T, computes the valve command of sample k once its inputs are in (the measurement, and
the observer's estimates for a law that runs with the observer; ControllerSequencer pairs
them), and publishes the command, the reference, the controller state and, for a law with a
sliding variable, s_k for the observer (eq. 26).

Bumpless start and re-arm (sequencing/bumpless.py): the node subscribes to the bridge's
per-sample safety record (``topics.bridge_safety``). While it says the valve is held (bridge
inactive, e-stop, a trip that sends the safe value, the target disarmed), each sample
anchors the reference at the measured position and starts the law state over, so nothing
winds up; once the valve follows the controller again, the reference blends from there into
the trajectory over ``trajectory.blend_time``. The first sample of a run blends too when the
rod is away from the reference's start. Without a bridge (plant_sim) no record comes, and a
run that starts on its reference is the offline simulator's, bit for bit.

Safety: a non-finite command is never published (the core returns 0 for it and the encoder
refuses NaN). The watchdog (sequencing/watchdog.py) runs in a thread of its own, so that a
slow callback cannot starve it: in realtime, no command for ``state_timeout_samples`` sample
times (no measurement, or no estimates) sends the zero command, with sample -1, and
/diagnostics says why; in lockstep it only reports, since the plant's time stands still.

Faults: a callback that raises (the executor's thread) or a watchdog whose poll fails twice
in a row (a whole ``state_timeout_samples``: it could no longer send a zero command that
was due) ends the node clearly: the zero command first, and no command of the law after
it, then an ERROR with the cause on the log and /diagnostics, and exit code 1. A controller
that looks alive while its law or its watchdog is dead is the failure to avoid.
"""

import dataclasses
import functools
import threading

from diagnostic_msgs.msg import DiagnosticStatus
from edob_hydraulics.bench import bridge
from edob_hydraulics.core import laws, observer, trajectory
from edob_hydraulics.nodes import base, measuring, runner
from edob_hydraulics.sequencing import bumpless, ControllerSequencer, gate, watchdog
import msg_adapters
from msg_adapters import wire
import numpy as np
from std_msgs.msg import Float64MultiArray


@dataclasses.dataclass(frozen=True)
class ControllerSnapshot:
    """The parameters of one sample: the law's parameters and the reference trajectory."""

    sample_time: float
    params: tuple
    trajectory: trajectory.Trajectory
    blend_time: float


class ControllerNode(measuring.MeasuringNode):
    """
    One controller of the table (core/laws/table.py) behind ROS topics.

    Takes the measurement (and the observer's estimates where its law needs them), runs its
    compiled law once per sample on the snapshot of its parameters, and publishes the valve
    command labelled with the sample it answers, its reference, sliding variable and state.
    A watchdog thread sends a zero command when measurements stop. README, "Nodes".
    """

    SCHEDULING_ROLE = 'critical'

    def __init__(self, node_name, **kwargs):
        self.entry = laws.node_entry(node_name)
        self.law = laws.law_module(self.entry)
        self.needs_estimates = self.entry.observer is not None
        self.state_wire = wire.StampedWire(
            msg_adapters.controller_state_layout(msg_adapters.law_name(self.entry.law)))
        self.reference_wire = wire.StampedWire(msg_adapters.REFERENCE)
        self.sliding_wire = wire.StampedWire(msg_adapters.SLIDING_VARIABLE)
        self.estimates_wire = wire.StampedWire(msg_adapters.ESTIMATES)
        self.safety_wire = wire.StampedWire(SAFETY)
        # A thread that failed (worker_failed): from then on no command of the law goes out.
        self.failure = None
        self.command_lock = threading.RLock()
        super().__init__(node_name, **kwargs)
        self.bumpless = bumpless.BumplessStart(self.snapshot.blend_time)
        self.sequence = ControllerSequencer(
            self.gate_settings(), self.needs_estimates,
            self.value('estimate_age') if self.needs_estimates else 0)
        self.fresh_estimates = np.empty(observer.ESTIMATE_SIZE)
        self.law_state = self.initial_law_state()
        self.internals = np.empty(len(self.law.FIELDS))
        self.last_messages = ()
        self.watchdog = watchdog.CommandWatchdog(self.lockstep, self.value('sample_time'))
        self.watchdog_condition = None
        self.drops_at_command = 0
        self.commands_sent = 0
        self.valve_names = self.value('valve_names')
        self.command_wire = wire.ValveCommandWire(self.valve_names)
        self.pub_command = self.data_publisher(
            Float64MultiArray, self.value('topics.valve_command'))
        self.pub_reference = self.data_publisher(Float64MultiArray, self.value('topics.reference'))
        self.pub_state = self.data_publisher(
            Float64MultiArray, self.value('topics.controller_state'))
        self.pub_sliding = None
        if self.law.SLIDING_VARIABLE is not None and self.needs_estimates:
            self.pub_sliding = self.data_publisher(
                Float64MultiArray, self.value('topics.sliding_variable'))
        self.subscribe_measurement()
        self.warm_up()
        if self.needs_estimates:
            self.data_subscription(
                Float64MultiArray, self.value('topics.estimates'), self.on_estimates, raw=True)
        self.data_subscription(Float64MultiArray, self.value('topics.bridge_safety'),
                               self.on_safety, raw=True)
        self.watchdog_thread = WatchdogThread(self)
        self.watchdog_thread.start()

    def build_snapshot(self, values):
        """Return the law's parameters and the trajectory of a sample."""
        return ControllerSnapshot(values['sample_time'], self.law.build_params(values),
                                  trajectory.trajectory_from_parameters(values),
                                  bumpless.check_blend_time(values['trajectory.blend_time']))

    def initial_law_state(self):
        """Return the law's initial state (at rest)."""
        return self.law.initial_state(self.parameters.values, 0.0)

    def warm_up(self):
        """Load the compiled law now, with the argument types of a sample."""
        raw = self.measurement_wire.encode(0, 0, np.zeros(len(msg_adapters.MEASUREMENT.fields)))
        _, _, measurement = self.measurement_wire.decode(raw)
        estimates = _NO_ESTIMATES
        if self.needs_estimates:
            _, _, estimates = self.estimates_wire.decode(self.estimates_wire.encode(
                0, 0, np.zeros(len(msg_adapters.ESTIMATES.fields))))
        snapshot = self.snapshot
        self.law.control(measurement, estimates, snapshot.trajectory.reference(0.0)[0],
                         self.law_state.copy(), snapshot.params, self.internals.copy())
        if self.needs_estimates and not self.lockstep:
            observer.reevaluate(estimates, measurement, self.fresh_estimates)
            self.law.control(measurement, self.fresh_estimates,
                             snapshot.trajectory.reference(0.0)[0], self.law_state.copy(),
                             snapshot.params, self.internals.copy())

    def on_estimates(self, raw):
        """Take the observer's estimates of a sample."""
        decoded = self.decode('estimates', self.estimates_wire.decode, raw)
        if decoded is not None and self.sequence.on_estimates(*decoded):
            self.process()

    def on_safety(self, raw):
        """Take the bridge's safety record of a sample: whether the valve was held (bumpless)."""
        decoded = self.decode('bridge_safety', self.safety_wire.decode, raw)
        if decoded is None:
            return
        sample, _, values = decoded
        try:
            self.bumpless.on_safety(sample, values[SAFETY_ENABLED], values[SAFETY_MASK],
                                    values[SAFETY_STATUS], self.sequence.last_computed)
        except ValueError as error:
            self.drop('bridge_safety', error)

    def take(self, sample, stamp_ns, measurement):
        """Judge a complete measurement; answer a repeat with the same messages."""
        verdict = self.sequence.on_measurement(sample, stamp_ns, measurement, self.now_ns())
        if verdict in gate.DROPPED:
            self.gate_drop(verdict, sample, stamp_ns)
            return
        self.watchdog.measured(base.wall_time())
        if verdict == gate.REPEAT:
            for publisher, message in self.last_messages:
                self.send(publisher, message)
            return
        if verdict in gate.STARTS_OVER:
            self.law_state = self.initial_law_state()
            self.bumpless.start_over()
            self.last_messages = ()
            self.get_logger().warning(f'plant {verdict} at sample {sample}: the law starts '
                                      'over from its initial state')
            self.condition('restart', DiagnosticStatus.OK,
                           f'{verdict} at sample {sample}: started over from the initial state')
        self.process()

    def process(self):
        """Compute every sample whose inputs are complete, oldest first."""
        ready = self.sequence.next_ready()
        while ready is not None:
            self.compute(*ready)
            ready = self.sequence.next_ready()

    def compute(self, sample, stamp_ns, measurement, estimates, age=0):
        """Run the law for one sample and publish its messages."""
        snapshot = self.snapshot   # this sample's parameters, every change at once
        if age:   # realtime: an earlier sample's estimates, the load force at this velocity
            observer.reevaluate(estimates, measurement, self.fresh_estimates)
            estimates = self.fresh_estimates
        time = sample * snapshot.sample_time
        self.bumpless.set_blend_time(snapshot.blend_time)
        rearms = self.bumpless.rearms
        step = self.bumpless.step(time, measurement[0], measurement[1],
                                  snapshot.trajectory.reference_row(time))
        reference = step.reference
        law_state = self.law_state
        if step.held:   # anti-windup: nothing advances behind a held valve
            if self.law.WHILE_HELD == laws.HOLD_FREEZE:
                law_state = self.law_state.copy()
            else:
                law_state = self.law_state = self.initial_law_state()
        if self.bumpless.rearms != rearms:
            blend = ('' if self.bumpless.anchor is None else
                     f'; the reference blends into the trajectory over {snapshot.blend_time:g} s')
            self.get_logger().info(f'sample {sample}: the valve follows the controller '
                                   f'again{blend}')
        command = self.law.control(measurement, estimates if estimates is not None else
                                   _NO_ESTIMATES, reference, law_state, snapshot.params,
                                   self.internals)
        try:
            messages = [(self.pub_command, self.command_wire.encode([command], sample,
                                                                    stamp_ns))]
            if self.pub_sliding is not None:
                messages.append((self.pub_sliding, self.sliding_wire.encode(
                    sample, stamp_ns, [self.internals[self.law.SLIDING_VARIABLE]])))
            messages += [
                (self.pub_reference, self.reference_wire.encode(sample, stamp_ns, reference)),
                (self.pub_state, self.state_wire.encode(sample, stamp_ns, self.internals))]
        except msg_adapters.MessageError as error:
            self.condition('non_finite', DiagnosticStatus.ERROR,
                           f'sample {sample}: non-finite output, nothing published ({error})')
            return
        # The loop's messages first: the command releases the plant's next sample, s_k the
        # observer's; the reference and the controller state are for logging.
        with self.command_lock:
            if self.failure is not None:
                return   # the node stops: its zero command was its last
            for publisher, message in messages:
                self.send(publisher, message)
        self.last_messages = messages
        self.commands_sent += 1
        self.watchdog.commanded(base.wall_time())
        self.drops_at_command = sum(self.dropped.values())
        if self.watchdog_condition is not None:
            warned = self.watchdog_condition in (watchdog.STALE, watchdog.WAITING_FOR_ESTIMATES)
            self.report_watchdog(watchdog.HEALTHY)
            if warned:
                self.get_logger().info(f'commands resumed at sample {sample}')

    def poll_watchdog(self):
        """Poll the watchdog (from its thread): report, and send the zero command if due."""
        verdict = self.watchdog.poll(
            base.wall_time(), self.value('state_timeout_samples'),
            self.sequence.waiting_for_estimates,
            sum(self.dropped.values()) - self.drops_at_command)
        if verdict.send_zero:
            self.send(self.pub_command, self.zero_command)
        self.report_watchdog(verdict)

    def report_watchdog(self, verdict):
        """Set the watchdog's condition; log when it changes to a warning."""
        previous, self.watchdog_condition = self.watchdog_condition, verdict.condition
        for name in watchdog.CONDITIONS:
            if name != verdict.condition:
                self.condition(name, None)
        if verdict.condition is None:
            return
        self.condition(verdict.condition, _LEVELS[verdict.level], verdict.message)
        if verdict.condition != previous and verdict.level == watchdog.WARN:
            self.get_logger().warning(verdict.message)

    @functools.cached_property
    def zero_command(self):
        """Return the watchdog's zero valve command: sample -1, answering no sample."""
        return self.command_wire.encode([0.0] * len(self.valve_names),
                                        msg_adapters.STALE_SAMPLE, 0)

    def diagnostic_values(self):
        """Report the last sample, commands sent, zero commands and the sequencer's counts."""
        last = self.sequence.last_computed
        values = {'sample': -1 if last is None else last, 'commands_sent': self.commands_sent,
                  'zero_commands_sent': self.watchdog.zero_commands}
        values.update({f'samples {key}': count for key, count in self.sequence.counts.items()
                       if key not in gate.DROPPED})   # those are in the drop counts
        return values

    def destroy_node(self):
        """Stop the watchdog thread, then destroy the node."""
        self.watchdog_thread.stop()
        super().destroy_node()

    # -- faults ------------------------------------------------------------------------------

    def worker_failed(self, name, error):
        """
        End the node for a thread that raised: the zero command first, then the ERROR, exit 1.

        Under the command lock, so that no command of the law follows the zero command.
        """
        with self.command_lock:
            if self.failure is not None:
                return   # the node is ending already
            self.failure = f'thread {name}'
            try:
                self.send(self.pub_command, self.zero_command)
                safe = 'zero valve command sent (sample -1)'
            except Exception as send_error:  # noqa: B902 - the report must go out regardless
                safe = (f'the zero command could not be sent ({base.failure_text(send_error)});'
                        " the plant's command timeout sends the valve to 0 V")
        self.fatal(self.failure, f'thread {name} failed: {base.failure_text(error)}; {safe}; '
                                 'the node stops (exit 1)')


# Failed polls in a row that end the node: two polls per state timeout, so a watchdog that
# failed this often could not have sent a zero command that was due. One alone (a race
# with a parameter change, say) is reported and the next poll tried.
WATCHDOG_FAILURES = 2


class WatchdogThread(threading.Thread):
    """
    Polls a controller's watchdog, on a thread of its own.

    The executor runs one callback at a time; a slow one (a huge message, a stalled law)
    must not keep the zero command from going out. The period follows a change of
    ``state_timeout_samples`` at the next poll. A watchdog that cannot poll is no safety:
    WATCHDOG_FAILURES failed polls in a row (or a failure outside the poll) end the node
    through ``worker_failed``, the zero command first.
    """

    def __init__(self, node):
        super().__init__(name=f'{node.get_name()}_watchdog', daemon=True)
        self.node = node
        self.stopped = threading.Event()
        self.period = None   # [s] the wait before the next poll

    def run(self):
        """Poll until stopped or the context is shut down; end the node if it cannot poll."""
        try:
            self.poll_until_stopped()
        except Exception as error:  # noqa: B902 - the watchdog never dies quietly
            if not self.stopped.is_set():
                self.node.worker_failed(self.name, error)

    def poll_until_stopped(self):
        """Poll every period; raise the error of the last of WATCHDOG_FAILURES in a row."""
        node = self.node
        failures = 0
        while True:
            self.period = node.watchdog.period(node.value('state_timeout_samples'))
            if self.stopped.wait(self.period) or not node.context.ok():
                return
            try:
                node.poll_watchdog()
            except Exception as error:  # noqa: B902 - counted; WATCHDOG_FAILURES end the node
                if not node.context.ok():
                    return
                failures += 1
                if failures >= WATCHDOG_FAILURES:
                    raise
                message = (f'watchdog poll failed ({failures} in a row, {WATCHDOG_FAILURES} end '
                           f'the node): {base.failure_text(error)}')
                node.condition('watchdog_poll', DiagnosticStatus.WARN, message)
                node.get_logger().error(message)
                continue
            if failures:
                failures = 0
                node.condition('watchdog_poll', None)

    def stop(self):
        """Stop polling and wait for the thread."""
        self.stopped.set()
        if self.is_alive() and threading.current_thread() is not self:
            self.join(timeout=2.0)


# The bridge's safety record (hardware_bridge.SAFETY): what reached the valve, per sample.
SAFETY = msg_adapters.StampedLayout('bridge_safety', bridge.SAFETY_FIELDS)
SAFETY_ENABLED = bridge.SAFETY_FIELDS.index('enabled')
SAFETY_MASK = bridge.SAFETY_FIELDS.index('trip_mask')
SAFETY_STATUS = bridge.SAFETY_FIELDS.index('device_status')

_LEVELS = {watchdog.OK: DiagnosticStatus.OK, watchdog.WARN: DiagnosticStatus.WARN}


# What a law without the observer gets for estimates (it reads none).
_NO_ESTIMATES = np.full(observer.ESTIMATE_SIZE, np.nan)


def main(node_name, args=None):
    """Run the controller node ``node_name`` of the table."""
    return runner.main_for(node_name, functools.partial(ControllerNode, node_name), args)


# One entry point per controller node of the table (setup.py names them main_<node>).
for _node in laws.nodes():
    globals()[f'main_{_node}'] = functools.partial(main, _node)
