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
The safety supervisor of the valve command: what reaches the valve, and why not more.

Plain Python, no rclpy: the hardware bridge runs it once per sample of the rig, between the
controller's newest command and the command packet; the unit tests drive it in
milliseconds. Its checks, each a *trip* with a name, a level and a cause in words:

- ``estop`` (ERROR, latched): the e-stop service (or the caller) tripped it; the valve is
  held at its safe value until ``reset``.
- ``stroke_limit`` (ERROR): the rod is beyond a soft stroke limit (``stroke_margin`` inside
  each end stop, 0 and ``stroke``): the valve goes to its safe value.
- ``stroke_approach`` (WARN): the rod is within ``approach_margin`` of a soft limit and the
  command drives it further out: that command is refused (held at the safe value); a
  command back inwards passes.
- ``pressure_limit`` (ERROR): P1, P2 or Ps above ``pressure_max``: safe value.
- ``command_timeout`` (WARN): no fresh command for ``command_timeout_samples`` samples
  (counted in the rig's samples, so a lost packet counts as the time it stands for): safe
  value, as plant_sim's realtime command timeout does.
- ``slew_limit`` (WARN): the command changes faster than ``slew_rate`` [V/s]: it is ramped.
  Going to the safe value is never ramped. The ramp is per rig sample: a sample answered
  twice (the held command when the next measurement came, then the controller's own) ramps
  both answers from the output of the sample before, so it cannot take two steps.

The safe value (``safe_command``, the parameter ``valve.safe_command``, 0 V by default) is
the valve's null: the centred spool of the servo valve, which holds the rod (the paper's
rig, Guo et al. 2015, Section 5: a +-10 V valve through a 16-bit D/A). 0 V is the null only
of a valve without null bias. A positive
command extends the rod (it opens P1 to supply, eq. 6), a negative one retracts it.

The defaults (params/edob_hydraulics.yaml, section hardware_bridge) do not bind in the
paper's scenarios (measured with edob-sim, 40 s each): the rod stays within 0.050-0.501 m
of the 0.7 m stroke, the chamber pressures below 24.9 MPa (Ps = 25 MPa) and the command
changes at most 3.3 V/s (slow sinusoid), 1.1e3 V/s (fast) and 2.7e3 V/s (point-to-point
move), so a bench run behaves as a plant_sim run until something is wrong.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Sequence, TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

ESTOP = 'estop'
STROKE_LIMIT = 'stroke_limit'
STROKE_APPROACH = 'stroke_approach'
PRESSURE_LIMIT = 'pressure_limit'
COMMAND_TIMEOUT = 'command_timeout'
SLEW_LIMIT = 'slew_limit'
TRIPS = (ESTOP, STROKE_LIMIT, STROKE_APPROACH, PRESSURE_LIMIT, COMMAND_TIMEOUT, SLEW_LIMIT)
# Bit of each trip in the trip mask a recording carries (bit i: TRIPS[i]).
TRIP_BITS = {name: 1 << index for index, name in enumerate(TRIPS)}
WARN = 'WARN'
ERROR = 'ERROR'
PRESSURE_FIELDS = ((2, 'piston_pressure P1'), (3, 'rod_pressure P2'), (4, 'supply_pressure Ps'))


@dataclasses.dataclass(frozen=True)
class SupervisorSettings:
    """
    The supervisor's limits.

    Attributes
    ----------
    sample_time : float
        [s] of one sample of the rig.
    stroke : float or None
        [m] the end stops are at 0 and ``stroke``; None: no stroke limits.
    stroke_margin : float
        [m] from each end stop to its soft limit; beyond it the valve is safe.
    approach_margin : float
        [m] inside a soft limit in which a command driving further out is refused.
    pressure_max : float
        [Pa] highest P1, P2 and Ps; inf: no pressure limit.
    slew_rate : float
        [V/s] fastest change of the command; inf: none.
    command_timeout_samples : int
        Samples without a fresh command before the valve is safe.
    max_command : float
        [V] the command is held within +-max_command.
    safe_command : float
        [V] the safe value.

    """

    sample_time: float
    stroke: float | None = None
    stroke_margin: float = 0.01
    approach_margin: float = 0.02
    pressure_max: float = math.inf
    slew_rate: float = math.inf
    command_timeout_samples: int = 5
    max_command: float = 10.0
    safe_command: float = 0.0

    def check(self) -> None:
        """Raise ValueError where the limits contradict each other (the message says which)."""
        if self.stroke is not None:
            inner = self.stroke - 2.0 * (self.stroke_margin + self.approach_margin)
            if inner <= 0.0:
                raise ValueError(f'stroke margins ({self.stroke_margin:g} m + approach '
                                 f'{self.approach_margin:g} m at each end) leave no stroke of '
                                 f'the {self.stroke:g} m')
        if self.command_timeout_samples < 1:
            raise ValueError('command_timeout_samples must be at least 1')


@dataclasses.dataclass(frozen=True)
class Trip:
    """One active trip: its name (TRIPS), level (WARN or ERROR) and cause."""

    name: str
    level: str
    cause: str


@dataclasses.dataclass(frozen=True)
class Decision:
    """
    What goes to the valve for one sample.

    Attributes
    ----------
    voltage : float
        [V] to apply.
    requested : float
        [V] the controller's command held for this sample (the safe value without one).
    trips : tuple of Trip
        The trips active in this sample.

    """

    voltage: float
    requested: float
    trips: tuple[Trip, ...] = ()

    @property
    def mask(self) -> int:
        """Return the sum of the TRIP_BITS of the trips of this sample."""
        return sum(TRIP_BITS[trip.name] for trip in self.trips)


class SafetySupervisor:
    """
    Supervises the valve command (module docstring) with SupervisorSettings.

    Attributes
    ----------
    onsets : collections.Counter
        ``{trip name: how many times it started}``.
    latched_cause : str or None
        Why the e-stop is latched, None when it is not.

    """

    def __init__(self, settings: SupervisorSettings) -> None:
        settings.check()
        self.settings = settings
        self.onsets: collections.Counter[str] = collections.Counter()
        self.latched_cause: str | None = None
        self.commands = 0
        self.watchdog_commands = 0
        self._active: frozenset[str] = frozenset()
        self.arm(0)

    def arm(self, sample: int) -> None:
        """Start supervising at ``sample``: no command held, the timeout runs from here."""
        self._held = self.settings.safe_command
        self._fresh_sample = sample
        self._last_output = self.settings.safe_command
        self._last_sample = sample
        self._ramp_from = self.settings.safe_command   # the output before this sample
        self._ramp_samples = 1                          # the samples this one's ramp spans

    # -- inputs ---------------------------------------------------------------------------

    def command(self, value: float, sample: int) -> bool:
        """
        Take a fresh controller command ``value`` [V] that arrived at rig sample ``sample``.

        Returns False (and holds nothing new) when ``value`` is not finite.
        """
        if not math.isfinite(value):
            return False
        self.commands += 1
        self._held = float(value)
        self._fresh_sample = sample
        return True

    def watchdog_command(self) -> None:
        """Take a controller's watchdog command: safe value at once, but no fresh command."""
        self.watchdog_commands += 1
        self._held = self.settings.safe_command

    def estop(self, cause: str) -> bool:
        """Latch the e-stop with ``cause``; return False if it was latched already."""
        if self.latched_cause is not None:
            return False
        self.latched_cause = cause
        return True

    def reset(self) -> bool:
        """Release the e-stop latch; the command then ramps up from the safe value."""
        was = self.latched_cause is not None
        self.latched_cause = None
        return was

    # -- one sample -----------------------------------------------------------------------

    def step(self, sample: int,
             measurement: npt.NDArray[np.float64] | Sequence[float]) -> Decision:
        """
        Return what goes to the valve at rig sample ``sample`` (``measurement``: x1 .. Ps).

        ``onsets`` counts each trip that was not active in the previous step. A second step
        of the same ``sample`` (answered again) ramps from where the first one did.
        """
        settings = self.settings
        trips = []
        if self.latched_cause is not None:
            trips.append(Trip(ESTOP, ERROR, f'e-stop latched ({self.latched_cause}); call '
                              'the reset service to release it'))
        position = float(measurement[0])
        lower = upper = None
        if settings.stroke is not None:
            lower = settings.stroke_margin
            upper = settings.stroke - settings.stroke_margin
            if not lower <= position <= upper:
                trips.append(Trip(STROKE_LIMIT, ERROR, f'rod at {position:.4f} m, beyond the '
                                  f'soft stroke limits [{lower:g}, {upper:g}] m: valve safe'))
        for index, name in PRESSURE_FIELDS:
            if float(measurement[index]) > settings.pressure_max:
                trips.append(Trip(PRESSURE_LIMIT, ERROR, f'{name} {measurement[index]:.4g} Pa '
                                  f'above {settings.pressure_max:g} Pa: valve safe'))
                break
        silent = sample - self._fresh_sample
        if silent > settings.command_timeout_samples:
            trips.append(Trip(COMMAND_TIMEOUT, WARN, f'no valve command for {silent} samples '
                              f'(command_timeout_samples {settings.command_timeout_samples}): '
                              f'valve at its safe value {settings.safe_command:g} V'))
        requested = self._held
        if sample != self._last_sample:
            self._ramp_from = self._last_output
            self._ramp_samples = max(sample - self._last_sample, 1)
            self._last_sample = sample
        if trips:
            return self._decide(settings.safe_command, requested, trips)
        value = min(max(requested, -settings.max_command), settings.max_command)
        if lower is not None:
            if position < lower + settings.approach_margin and value < 0.0:
                trips.append(Trip(STROKE_APPROACH, WARN, f'rod at {position:.4f} m, within '
                                  f'{settings.approach_margin:g} m of the soft limit {lower:g} m'
                                  f': command {value:.3g} V (retracting) refused'))
                value = settings.safe_command
            elif (position > upper - settings.approach_margin  # type: ignore[operator]
                  and value > 0.0):   # upper is set with lower
                trips.append(Trip(STROKE_APPROACH, WARN, f'rod at {position:.4f} m, within '
                                  f'{settings.approach_margin:g} m of the soft limit {upper:g} m'
                                  f': command {value:.3g} V (extending) refused'))
                value = settings.safe_command
        step = settings.slew_rate * settings.sample_time * self._ramp_samples
        change = value - self._ramp_from
        if abs(change) > step:
            limited = self._ramp_from + math.copysign(step, change)
            trips.append(Trip(SLEW_LIMIT, WARN, f'command {value:.3g} V ramped to '
                              f'{limited:.3g} V (slew_rate {settings.slew_rate:g} V/s)'))
            value = limited
        return self._decide(value, requested, trips)

    def _decide(self, voltage: float, requested: float, trips: list[Trip]) -> Decision:
        names = frozenset(trip.name for trip in trips)
        for name in names - self._active:
            self.onsets[name] += 1
        self._active = names
        self._last_output = voltage
        return Decision(float(voltage), float(requested), tuple(trips))

    def safe(self) -> float:
        """Return the safe value and note it as applied (the ramp restarts from it)."""
        self._last_output = self._ramp_from = self.settings.safe_command
        return self.settings.safe_command

    @property
    def active(self) -> frozenset[str]:
        """Return the names of the trips active in the last step."""
        return self._active
