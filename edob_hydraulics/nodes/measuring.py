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
The measurement side of the observer and the controllers: decode, judge, hand on.

A MeasuringNode subscribes to the plant's one-message measurement (msg_adapters.MEASUREMENT:
x1, x2, P1, P2, Ps of one sample, with its counter and stamp) as bytes, decodes it with
msg_adapters.wire (a malformed message is dropped and counted by topic and reason), refuses
a physically implausible one (core/input_limits.py: dropped and counted as out_of_range) and
hands each sample to the subclass's ``take(sample, stamp_ns, measurement)``. One callback
per sample: the JointState the plant also publishes is for the standard tools, not for the
loop.
"""

from edob_hydraulics.core import input_limits
from edob_hydraulics.nodes import base
from edob_hydraulics.sequencing import GateSettings
import msg_adapters
from msg_adapters import wire
from std_msgs.msg import Float64MultiArray


class MeasuringNode(base.EdobNode):
    """A node that takes the plant's measurement of every sample (module docstring)."""

    def subscribe_measurement(self):
        """Subscribe to the measurement topic (raw: bytes)."""
        self.measurement_wire = wire.StampedWire(msg_adapters.MEASUREMENT)
        self.input_limits = input_limits.input_limits(self.parameters.values)
        self.data_subscription(Float64MultiArray, self.value('topics.measurement'),
                               self.on_measurement, raw=True)

    def gate_settings(self):
        """Return how this node's SampleGate judges incoming samples (parameters)."""
        return GateSettings(sample_ns=int(round(self.value('sample_time') * 1e9)),
                            lockstep=self.lockstep, window=self.value('sample_window'))

    def now_ns(self):
        """Return the node's clock [ns] in realtime (for the future-stamp check), else None."""
        return None if self.lockstep else self.clock_ns()

    def on_measurement(self, raw):
        """Take one measurement sample."""
        decoded = self.decode('measurement', self.measurement_wire.decode, raw)
        if decoded is None:
            return
        fault = input_limits.measurement_fault(decoded[2], self.input_limits)
        if fault is not None:
            self.drop('measurement', msg_adapters.MessageError(
                input_limits.OUT_OF_RANGE, f'sample {decoded[0]}: {fault}'))
            return
        self.take(*decoded)

    def take(self, sample, stamp_ns, measurement):
        """Take one complete measurement sample (subclasses)."""
        raise NotImplementedError

    def gate_drop(self, verdict, sample, stamp_ns):
        """Count a sample the gate dropped (forged or out of sequence) as a dropped message."""
        self.drop('measurement', msg_adapters.MessageError(
            verdict, f'sample {sample} stamped {stamp_ns} ns after sample '
                     f'{self.sequence.gate.last_sample}'))
