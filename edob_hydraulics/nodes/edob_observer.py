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
edob_observer: the extended disturbance observer (eqs. 12-16, 26) as a node.

EDOB, DOB (observer.k11 = k12 = 0) and no observer (k11 = k12 = k13 = 0, for the NC) are
its gain configurations. Per sample k it publishes the estimates of k (observer.output) as
soon as the measurement of k is in, and advances its state to k+1 (observer.update) with
the controller's sliding variable s_k from the sliding-variable topic, which eq. 26 needs.
The order of these steps is ObserverSequencer's (sequencing/observer.py).

Inputs outside physical ranges (core/input_limits.py: pressures outside [0, 2 Ps], |x2|,
|s| beyond ``input_limits``) are dropped and counted, and the projection keeps b1^, b2^ and
d^ within their bounds; /diagnostics reports an estimate the projection holds at a bound
(b1^ or b2^: WARN, the adaptation is driven somewhere unphysical; d^: OK, eq. 15 at work).

A callback that raises (they run in the executor's thread) ends the observer clearly: no
estimates after the last ones published (the controller's watchdog then sends its zero
command, as for a silent observer), an ERROR with the cause on the log and /diagnostics,
and exit code 1.
"""


from diagnostic_msgs.msg import DiagnosticStatus
from edob_hydraulics.core import input_limits, observer
from edob_hydraulics.nodes import base, measuring, runner
from edob_hydraulics.sequencing import gate, ObserverSequencer
import msg_adapters
from msg_adapters import wire
import numpy as np
from std_msgs.msg import Float64MultiArray

NODE_NAME = 'edob_observer'


class EdobObserver(measuring.MeasuringNode):
    """
    The extended disturbance observer (core/observer.py, eqs. 12-16, 26) behind ROS topics.

    Steps the observer once per measured sample (through any backlog, sample by sample) and
    publishes its estimates (velocity, b1 hat and b2 hat, d hat, the load force estimate)
    labelled with the sample. README, "Nodes".
    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.sequence = ObserverSequencer(self.gate_settings())
        self.state = observer.initial_state(self.parameters.values)
        self.estimates = np.empty(observer.ESTIMATE_SIZE)
        self.current_params = None     # the snapshot of the current sample's output
        self.last_message = None
        self.at_bound = 0                 # observer.AT_BOUND flags of the last update
        self.samples_at_bound = 0
        self.estimates_wire = wire.StampedWire(msg_adapters.ESTIMATES)
        self.sliding_wire = wire.StampedWire(msg_adapters.SLIDING_VARIABLE)
        self.pub_estimates = self.data_publisher(Float64MultiArray, self.value('topics.estimates'))
        self.subscribe_measurement()
        self.warm_up()
        self.data_subscription(Float64MultiArray, self.value('topics.sliding_variable'),
                               self.on_sliding_variable, raw=True)

    def build_snapshot(self, values):
        """Return the ObserverParams of the core."""
        return observer.observer_params(values)

    def warm_up(self):
        """Load the compiled observer now, with the argument types of a sample."""
        raw = self.measurement_wire.encode(0, 0, np.zeros(len(msg_adapters.MEASUREMENT.fields)))
        _, _, measurement = self.measurement_wire.decode(raw)
        state = self.state.copy()
        observer.output(state, measurement, self.snapshot, self.estimates)
        observer.update(state, measurement, 0.0, self.snapshot)

    def on_sliding_variable(self, raw):
        """Take s_k from the controller."""
        decoded = self.decode('sliding_variable', self.sliding_wire.decode, raw)
        if decoded is not None:
            value = float(decoded[2][0])
            fault = input_limits.sliding_variable_fault(value, self.input_limits)
            if fault is None:
                self.sequence.on_sliding_variable(decoded[0], value)
            else:
                self.drop('sliding_variable', msg_adapters.MessageError(
                    input_limits.OUT_OF_RANGE, f'sample {decoded[0]}: {fault}'))
        self.process()

    def take(self, sample, stamp_ns, measurement):
        """Judge a complete measurement; answer a repeat with the same estimates."""
        verdict = self.sequence.on_measurement(sample, stamp_ns, measurement, self.now_ns())
        if verdict in gate.DROPPED:
            self.gate_drop(verdict, sample, stamp_ns)
            return
        if verdict == gate.REPEAT:
            if self.last_message is not None:
                self.send(self.pub_estimates, self.last_message)
            return
        if verdict in (gate.RESTART, gate.RESYNC):
            self.restart(verdict, sample)
        self.process()

    def restart(self, verdict, sample):
        """Start over from the initial estimates: the plant restarted (or ran ahead)."""
        self.state = observer.initial_state(self.parameters.values)
        self.last_message = None
        if self.at_bound:
            self.report_bounds(0)
        self.get_logger().warning(f'plant {verdict} at sample {sample}: observer starts over '
                                  'from its initial estimates')
        self.condition('restart', DiagnosticStatus.OK,
                       f'{verdict} at sample {sample}: started over from the initial estimates')

    def process(self):
        """Run every step the sequencer has ready: update past k, then the output of k+1."""
        step = self.sequence.next_step()
        while step is not None:
            if step[0] == 'update':
                _, _, measurement, value = step
                at_bound = observer.update(self.state, measurement, value, self.current_params)
                if at_bound != self.at_bound:
                    self.report_bounds(at_bound)
                if at_bound:
                    self.samples_at_bound += 1
            else:
                _, sample, stamp_ns, measurement = step
                self.output(sample, stamp_ns, measurement)
            step = self.sequence.next_step()

    def report_bounds(self, at_bound):
        """Report which estimates the projection holds at a bound (conditions)."""
        self.at_bound = at_bound
        params = self.snapshot
        held = {name: [] for name in ('b1^', 'b2^', 'd^')}
        for name, bound, flag in observer.AT_BOUND:
            if at_bound & flag:
                held[name].append(f'{name} at observer.{bound} ({getattr(params, bound):g})')
        damping = held['b1^'] + held['b2^']
        self.condition('damping_at_bound', DiagnosticStatus.WARN if damping else None,
                       '; '.join(damping) + ': the damping adaptation is held by its projection')
        self.condition('disturbance_at_bound', DiagnosticStatus.OK if held['d^'] else None,
                       '; '.join(held['d^']) + ' (eq. 15 projection)')

    def output(self, sample, stamp_ns, measurement):
        """Publish the estimates of one sample (observer.output)."""
        params = self.snapshot   # this sample's parameters, for its output and its update
        observer.output(self.state, measurement, params, self.estimates)
        try:
            message = self.estimates_wire.encode(sample, stamp_ns, self.estimates)
        except msg_adapters.MessageError as error:
            self.condition('non_finite', DiagnosticStatus.ERROR,
                           f'estimates of sample {sample} not finite: not published, observer '
                           f'reset ({error})')
            self.state = observer.initial_state(self.parameters.values)
            self.sequence.forget_current()
            return
        self.current_params = params
        self.send(self.pub_estimates, message)
        self.last_message = message

    def diagnostic_values(self):
        """Report the last estimated sample, its estimates and the sequencer's counts."""
        current = self.sequence.current
        values = {'sample': current[0] if current else -1,
                  'samples_at_bound': self.samples_at_bound}
        values.update({f'samples {key}': count for key, count in self.sequence.counts.items()
                       if key not in gate.DROPPED})   # those are in the drop counts
        if current is not None:
            values.update(zip(observer.ESTIMATE_FIELDS, self.estimates.tolist()))
        return values

    # -- faults -------------------------------------------------------------------------------

    def worker_failed(self, name, error):
        """End the observer for a callback that raised: no estimates after, then the ERROR."""
        if self.exit_code:
            return   # the node is ending already
        if self.last_message is None:
            last = 'no estimates were published'
        else:
            last = (f'no estimates published after sample '
                    f'{self.estimates_wire.decode(self.last_message)[0]}')
        self.fatal(f'thread {name}', f'thread {name} failed: {base.failure_text(error)}; '
                                     f'{last}; the node stops (exit 1)')


def main(args=None):
    """Run edob_observer."""
    return runner.main_for(NODE_NAME, EdobObserver, args)


if __name__ == '__main__':
    raise SystemExit(main())
