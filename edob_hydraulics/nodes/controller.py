"""
The controller nodes: one class for every law of the controller table.

``cascade_controller`` (EDOBNC, DOBNC or NC, by the observer's gains), ``pi_controller``,
``arc_controller``, ``obcc_controller`` and whatever else the table (core/laws/table.py)
names are this one node with another law. Each generates the reference at the sample time
k T, computes the valve command of sample k once its inputs are in (the measurement, and
the observer's estimates for a law that runs with the observer; ControllerSequencer pairs
them), and publishes the command, the reference, the controller state and, for a law with a
sliding variable, s_k for the observer (eq. 26).

Safety: a non-finite command is never published (the core returns 0 for it and the encoder
refuses NaN). If no command could be sent for longer than ``state_timeout`` (no state, or
no estimates), a zero command goes out and /diagnostics says why; it carries sample -1, so
a lockstep plant never takes it for an answer.
"""

import dataclasses
import functools

from diagnostic_msgs.msg import DiagnosticStatus
from edob_hydraulics.core import laws, observer, trajectory
from edob_hydraulics.nodes import base, measuring, runner
from edob_hydraulics.sequencing import ControllerSequencer, gate
import msg_adapters
import numpy as np
from std_msgs.msg import Float64MultiArray


@dataclasses.dataclass(frozen=True)
class ControllerSnapshot:
    """The parameters of one sample: the law's parameters and the reference trajectory."""

    sample_time: float
    params: tuple
    trajectory: trajectory.Trajectory


class ControllerNode(measuring.MeasuringNode):
    """The law of a controller node of the table behind ROS topics."""

    def __init__(self, node_name, **kwargs):
        self.entry = laws.node_entry(node_name)
        self.law = laws.law_module(self.entry)
        self.needs_estimates = self.entry.observer is not None
        self.layout = msg_adapters.controller_state_layout(msg_adapters.law_name(self.entry.law))
        super().__init__(node_name, **kwargs)
        self.sequence = ControllerSequencer(self.gate_settings(), self.needs_estimates)
        self.law_state = self.initial_law_state()
        self.internals = np.empty(len(self.law.FIELDS))
        self.last_messages = ()
        self.last_command_wall = base.wall_time()
        self.stale = False
        self.commands_sent = 0
        self.zero_commands_sent = 0
        self.valve_names = self.value('valve_names')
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
        if self.needs_estimates:
            self.data_subscription(
                Float64MultiArray, self.value('topics.estimates'), self.on_estimates)
        self.watchdog_timer = self.create_timer(self.value('state_timeout') / 2.0,
                                                self.watchdog, clock=self.wall_clock)

    def build_snapshot(self, values):
        """Return the law's parameters and the trajectory of a sample."""
        return ControllerSnapshot(values['sample_time'], self.law.build_params(values),
                                  trajectory.trajectory_from_parameters(values))

    def initial_law_state(self):
        """Return the law's initial state (at rest)."""
        return self.law.initial_state(self.parameters.values, 0.0)

    def on_estimates(self, message):
        """Take the observer's estimates of a sample."""
        decoded = self.decode('estimates', msg_adapters.decode_stamped, message,
                              msg_adapters.ESTIMATES)
        if decoded is not None and self.sequence.on_estimates(*decoded):
            self.process()

    def take(self, sample, stamp_ns, measurement):
        """Judge a complete measurement; answer a repeat with the same messages."""
        verdict = self.sequence.on_measurement(sample, stamp_ns, measurement, self.now_ns())
        if verdict == gate.REPEAT:
            for publisher, message in self.last_messages:
                publisher.publish(message)
            return
        if verdict in (gate.RESTART, gate.RESYNC):
            self.law_state = self.initial_law_state()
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

    def compute(self, sample, stamp_ns, measurement, estimates):
        """Run the law for one sample and publish its messages."""
        snapshot = self.snapshot   # this sample's parameters, every change at once
        reference = snapshot.trajectory.reference(sample * snapshot.sample_time)[0]
        command = self.law.control(measurement, estimates if estimates is not None else
                                   _NO_ESTIMATES, reference, self.law_state, snapshot.params,
                                   self.internals)
        try:
            messages = [
                (self.pub_reference, msg_adapters.encode_stamped(
                    msg_adapters.REFERENCE, sample, stamp_ns, reference)),
                (self.pub_state, msg_adapters.encode_stamped(
                    self.layout, sample, stamp_ns, self.internals)),
            ]
            if self.pub_sliding is not None:
                messages.append((self.pub_sliding, msg_adapters.encode_stamped(
                    msg_adapters.SLIDING_VARIABLE, sample, stamp_ns,
                    [self.internals[self.law.SLIDING_VARIABLE]])))
            messages.append((self.pub_command, msg_adapters.encode_valve_command(
                self.valve_names, [command], sample, stamp_ns)))
        except msg_adapters.MessageError as error:
            self.condition('non_finite', DiagnosticStatus.ERROR,
                           f'sample {sample}: non-finite output, nothing published ({error})')
            return
        # The command last: in lockstep it releases the plant's next sample.
        for publisher, message in messages:
            publisher.publish(message)
        self.last_messages = messages
        self.commands_sent += 1
        self.last_command_wall = base.wall_time()
        if self.stale:
            self.stale = False
            self.condition('stale', None)
            self.get_logger().info(f'commands resumed at sample {sample}')

    def watchdog(self):
        """No command for longer than state_timeout: command zero and say why."""
        silence = base.wall_time() - self.last_command_wall
        timeout = self.value('state_timeout')
        if silence <= timeout:
            return
        reason = ('no observer estimates' if self.sequence.waiting_for_estimates
                  else 'no state') + (f' for {silence:.3f} s (state_timeout {timeout:g} s): '
                                      'zero valve command')
        if not self.stale:
            self.get_logger().warning(reason)
        self.stale = True
        self.condition('stale', DiagnosticStatus.WARN, reason)
        zero = msg_adapters.encode_valve_command(self.valve_names, [0.0] * len(self.valve_names),
                                                 msg_adapters.STALE_SAMPLE, 0)
        self.pub_command.publish(zero)
        self.zero_commands_sent += 1

    def diagnostic_values(self):
        """Report the last sample, commands sent, zero commands and the sequencer's counts."""
        last = self.sequence.last_computed
        values = {'sample': -1 if last is None else last, 'commands_sent': self.commands_sent,
                  'zero_commands_sent': self.zero_commands_sent}
        values.update({f'samples {key}': count for key, count in self.sequence.counts.items()})
        return values


# What a law without the observer gets for estimates (it reads none).
_NO_ESTIMATES = np.full(observer.ESTIMATE_SIZE, np.nan)


def main(node_name, args=None):
    """Run the controller node ``node_name`` of the table."""
    return runner.main_for(node_name, functools.partial(ControllerNode, node_name), args)


# One entry point per controller node of the table (setup.py names them main_<node>).
for _node in laws.nodes():
    globals()[f'main_{_node}'] = functools.partial(main, _node)
