"""
edob_observer: the extended disturbance observer (eqs. 12-16, 26) as a node.

EDOB, DOB (observer.k11 = k12 = 0) and no observer (k11 = k12 = k13 = 0, for the NC) are
its gain configurations. Per sample k it publishes the estimates of k (observer.output) as
soon as the measurement of k is in, and advances its state to k+1 (observer.update) with
the controller's sliding variable s_k from the sliding-variable topic, which eq. 26 needs.
The order of these steps is ObserverSequencer's (sequencing/observer.py).
"""

from diagnostic_msgs.msg import DiagnosticStatus
from edob_hydraulics.core import observer
from edob_hydraulics.nodes import measuring, runner
from edob_hydraulics.sequencing import gate, ObserverSequencer
import msg_adapters
from msg_adapters import wire
import numpy as np
from std_msgs.msg import Float64MultiArray

NODE_NAME = 'edob_observer'


class EdobObserver(measuring.MeasuringNode):
    """The core's observer behind ROS topics."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.sequence = ObserverSequencer(self.gate_settings())
        self.state = observer.initial_state(self.parameters.values)
        self.estimates = np.empty(observer.ESTIMATE_SIZE)
        self.current_params = None     # the snapshot of the current sample's output
        self.last_message = None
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
            self.sequence.on_sliding_variable(decoded[0], float(decoded[2][0]))
        self.process()

    def take(self, sample, stamp_ns, measurement):
        """Judge a complete measurement; answer a repeat with the same estimates."""
        verdict = self.sequence.on_measurement(sample, stamp_ns, measurement, self.now_ns())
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
                observer.update(self.state, measurement, value, self.current_params)
            else:
                _, sample, stamp_ns, measurement = step
                self.output(sample, stamp_ns, measurement)
            step = self.sequence.next_step()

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
        values = {'sample': current[0] if current else -1}
        values.update({f'samples {key}': count for key, count in self.sequence.counts.items()})
        if current is not None:
            values.update(zip(observer.ESTIMATE_FIELDS, self.estimates.tolist()))
        return values


def main(args=None):
    """Run edob_observer."""
    return runner.main_for(NODE_NAME, EdobObserver, args)


if __name__ == '__main__':
    raise SystemExit(main())
