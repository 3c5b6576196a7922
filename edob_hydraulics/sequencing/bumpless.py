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
A bumpless start and re-arm: when the controller's command reaches the valve again.

A controller computes its command every sample, also while the valve does not follow it:
the bridge inactive (enable 0), the e-stop latched, a supervisor trip that sends the safe
value (stroke, pressure, command timeout), the target disarmed (its watchdog, its pressure
limit). Run on, the reference and the law wind up behind the held valve, and the release
applies the wound-up command at once (measured: +10 V after a 9 s e-stop, a 7 cm lurch).

BumplessStart keeps them consistent with what the valve does:

- while the valve is held (``valve_held`` of the bridge's safety record, the newest one
  received), every sample anchors the reference at the rod's measured position and
  velocity (a rod held still: at rest) and says so (``Step.held``): the node then keeps
  the law state from winding up behind the held valve (the law's ``WHILE_HELD``: the
  cascade law starts over, dropping the previous estimates of eq. 29's rate terms; the PI
  integrator is frozen; the observer's estimates may run on). So the command the bridge
  holds at the release is the one that keeps the rod on its present course;
- from the first sample whose newest record says the valve follows the controller again,
  the reference blends from the last anchor into the trajectory over ``blend_time``
  (core.trajectory.blend_reference: all four columns continuous);
- the first sample of a run (and after a plant restart, ``start_over``) anchors too when
  the rod is more than ``trajectory.START_TOLERANCE`` from the trajectory: a first activate away
  from the reference's start. A run that starts on its reference is left untouched, so
  that lockstep equals the offline simulator bit for bit.

No rclpy: the node feeds it the safety records and asks it for each sample's reference.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

from edob_hydraulics.bench import supervisor
from edob_hydraulics.core import trajectory

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

# The supervisor's trips that send the safe value instead of the controller's command.
HELD_TRIPS = (supervisor.ESTOP, supervisor.STROKE_LIMIT, supervisor.PRESSURE_LIMIT,
              supervisor.COMMAND_TIMEOUT)
HELD_MASK = sum(supervisor.TRIP_BITS[name] for name in HELD_TRIPS)
VALVE_ENABLED = 1   # the target's status bit valve_enabled (bench.protocol.STATUS_*)


def valve_held(enabled: float, trip_mask: float, device_status: float) -> bool:
    """
    Return whether the valve did not follow the controller's command in this sample.

    Parameters
    ----------
    enabled : float
        The bridge's enable flag of the command it sent (1 active, 0 inactive).
    trip_mask : float
        The supervisor's TRIP_BITS of the sample.
    device_status : float
        The target's status flags of the sample (bench protocol).

    Raises
    ------
    ValueError
        A flag that is not a finite integer >= 0.

    """
    flags = []
    for name, value in (('enabled', enabled), ('trip_mask', trip_mask),
                        ('device_status', device_status)):
        if not (math.isfinite(value) and value >= 0.0 and value == int(value)):
            raise ValueError(f'safety record: {name} {value!r} is not an integer >= 0')
        flags.append(int(value))
    enabled, trip_mask, device_status = flags
    return (not enabled or bool(trip_mask & HELD_MASK)
            or not device_status & VALVE_ENABLED)


@dataclasses.dataclass(frozen=True)
class Step:
    """
    What one sample computes with.

    Attributes
    ----------
    reference : ndarray
        ``[xd, xd', xd'', xd''']`` (blended or the trajectory's own row).
    held : bool
        The valve was held at the newest safety record: the law state must not advance
        (the law's WHILE_HELD).

    """

    reference: npt.NDArray[np.float64]
    held: bool


class BumplessStart:
    """
    Decides each sample's reference and law restart (module docstring).

    Parameters
    ----------
    blend_time : float
        [s] the blend from the measured position into the trajectory (0: none).

    Attributes
    ----------
    anchor : tuple or None
        ``(time, (g0, g1))`` of the present blend (core.trajectory.blend_gaps), None
        without one.
    rearms : int
        How many times the valve came back to the controller after being held.

    """

    def __init__(self, blend_time: float) -> None:
        self.blend_time = check_blend_time(blend_time)
        self.anchor: tuple[float, tuple[float, float]] | None = None
        self.rearms = 0
        self.start_over()

    def start_over(self) -> None:
        """Start a new run: the next sample is a first one, no safety record known."""
        self.anchor = None
        self.held = False
        self._started = False
        self._record_sample: int | None = None
        self._was_held = False

    def on_safety(self, sample: int, enabled: float, trip_mask: float, device_status: float,
                  last_computed: int | None) -> bool:
        """
        Take the bridge's safety record of ``sample``; return False when it is ignored.

        A record older than one taken already, or of a sample not yet computed (one of an
        earlier run, after a restart), is ignored. ValueError for bad flags.
        """
        held = valve_held(enabled, trip_mask, device_status)
        if last_computed is None or sample > last_computed or (
                self._record_sample is not None and sample < self._record_sample):
            return False
        self._record_sample = sample
        self.held = held
        return True

    @property
    def record_sample(self) -> int | None:
        """Return the sample of the newest safety record taken, None before any."""
        return self._record_sample

    def step(self, time: float, position: float, velocity: float,
             reference: npt.NDArray[np.float64]) -> Step:
        """
        Return the Step of the sample at ``time`` [s]: the rod's measured state, the reference.

        ``position`` [m] and ``velocity`` [m/s] are measured; ``reference`` is the
        trajectory's row at ``time``, returned as is unless a blend runs.
        """
        if self.held:
            self.anchor = (time, trajectory.blend_gaps(reference, position, velocity))
            self._was_held = True
        else:
            if self._was_held:
                self.rearms += 1
                self._was_held = False
            if not self._started and abs(position - reference[0]) > trajectory.START_TOLERANCE:
                self.anchor = (time, trajectory.blend_gaps(reference, position, velocity))
        self._started = True
        if self.anchor is None:
            return Step(reference, self.held)
        elapsed = time - self.anchor[0]
        if elapsed >= self.blend_time or elapsed < 0.0:
            self.anchor = None
            return Step(reference, self.held)
        return Step(trajectory.blend_reference(reference, self.anchor[1], elapsed,
                                               self.blend_time), self.held)

    def set_blend_time(self, blend_time: float) -> None:
        """Take a new ``blend_time`` (a parameter change); the present blend uses it."""
        self.blend_time = check_blend_time(blend_time)


def check_blend_time(blend_time: float) -> float:
    """Return ``blend_time`` as a float; ValueError unless it is finite and >= 0."""
    value = float(blend_time)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f'trajectory.blend_time: {blend_time!r} s is not a finite time >= 0')
    return value
