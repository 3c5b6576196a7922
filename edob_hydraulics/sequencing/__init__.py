"""
The protocol logic of the nodes, as plain classes: lockstep and realtime sequencing.

No rclpy here: the nodes feed messages in and publish what comes out, and the unit tests
drive the same classes in milliseconds (repeats, gaps, restarts, stale and forged data).
"""

from edob_hydraulics.sequencing.controller import ControllerSequencer
from edob_hydraulics.sequencing.gate import GateSettings, SampleGate
from edob_hydraulics.sequencing.observer import ObserverSequencer
from edob_hydraulics.sequencing.plant import (LockstepPlant, LockstepSettings, RealtimePlant,
                                              RealtimeSettings)

__all__ = ['ControllerSequencer', 'GateSettings', 'LockstepPlant', 'LockstepSettings',
           'ObserverSequencer', 'RealtimePlant', 'RealtimeSettings', 'SampleGate']
