"""
Pairing the two halves of a measurement sample: the rod's JointState and the pressures.

The JointState carries the sample stamp in ``header.stamp`` (it has no sample counter); the
chamber pressures carry counter and stamp. A sample is complete when both halves with the
same stamp are in, in either order.
"""

import collections

import numpy as np


def measurement(position, velocity, pressures):
    """Return the core's measurement vector ``[x1, x2, P1, P2]``."""
    return np.array([position, velocity, pressures[0], pressures[1]], dtype=float)


class MeasurementAssembler:
    """
    Pairs the rod's JointState with the chamber pressures of the same sample stamp.

    ``add_joint`` and ``add_pressures`` return ``(sample, stamp_ns, measurement)`` once both
    halves of a sample are in, else None. Unpaired halves beyond the newest ``horizon`` of
    each kind are forgotten, oldest first, so a half whose partner never comes cannot grow
    the store.
    """

    def __init__(self, horizon=64):
        self._joints = collections.OrderedDict()
        self._pressures = collections.OrderedDict()
        self._horizon = horizon

    def add_joint(self, stamp_ns, position, velocity):
        """Add the JointState half of a sample."""
        pressures = self._pressures.pop(stamp_ns, None)
        if pressures is None:
            self._remember(self._joints, stamp_ns, (position, velocity))
            return None
        sample, values = pressures
        return sample, stamp_ns, measurement(position, velocity, values)

    def add_pressures(self, sample, stamp_ns, values):
        """Add the chamber-pressure half of a sample."""
        joint = self._joints.pop(stamp_ns, None)
        if joint is None:
            self._remember(self._pressures, stamp_ns, (sample, values))
            return None
        return sample, stamp_ns, measurement(joint[0], joint[1], values)

    def clear(self):
        """Forget every unpaired half (after a restart of the plant)."""
        self._joints.clear()
        self._pressures.clear()

    def _remember(self, store, key, value):
        store[key] = value
        while len(store) > self._horizon:
            store.popitem(last=False)
