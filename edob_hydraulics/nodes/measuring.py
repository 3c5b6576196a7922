"""
The measurement side of the observer and the controllers: decode, pair, hand on.

A MeasuringNode subscribes to the rod's JointState and the chamber pressures, decodes both
with msg_adapters (a malformed message is dropped and counted by topic and reason), pairs
them by stamp with msg_adapters.MeasurementAssembler and hands each complete sample to the
subclass's ``take(sample, stamp_ns, measurement)``.
"""

from edob_hydraulics.nodes import base
from edob_hydraulics.sequencing import GateSettings
import msg_adapters
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


class MeasuringNode(base.EdobNode):
    """A node that takes the plant's measurement of every sample (module docstring)."""

    def subscribe_measurement(self):
        """Subscribe to both halves of the measurement."""
        self.joint_name = self.value('joint_name')
        self.assembler = msg_adapters.MeasurementAssembler()
        self.data_subscription(JointState, self.value('topics.joint_states'), self.on_joint)
        self.data_subscription(
            Float64MultiArray, self.value('topics.chamber_pressures'), self.on_pressures)

    def gate_settings(self):
        """Return how this node's SampleGate judges incoming samples (parameters)."""
        return GateSettings(sample_ns=int(round(self.value('sample_time') * 1e9)),
                            lockstep=self.lockstep, window=self.value('sample_window'))

    def now_ns(self):
        """Return the node's clock [ns] in realtime (for the future-stamp check), else None."""
        return None if self.lockstep else self.get_clock().now().nanoseconds

    def on_joint(self, message):
        """Take the rod's JointState half of a measurement."""
        decoded = self.decode('joint_states', msg_adapters.decode_joint_state, message,
                              self.joint_name)
        if decoded is not None:
            self._assembled(self.assembler.add_joint(*decoded[:3]))

    def on_pressures(self, message):
        """Take the chamber-pressure half of a measurement."""
        decoded = self.decode('chamber_pressures', msg_adapters.decode_stamped, message,
                              msg_adapters.CHAMBER_PRESSURES)
        if decoded is not None:
            self._assembled(self.assembler.add_pressures(*decoded))

    def _assembled(self, assembled):
        if assembled is not None:
            self.take(*assembled)

    def take(self, sample, stamp_ns, measurement):
        """Take one complete measurement sample (subclasses)."""
        raise NotImplementedError
