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
What a controller does when its commands stop: the watchdog's policy, without rclpy.

The controller node polls a CommandWatchdog from a thread of its own (so that a slow
callback cannot starve it) every half ``state_timeout_samples`` sample times. Each poll
returns a Verdict: the condition to report on /diagnostics (or none) and whether to publish
the zero valve command. The conditions, each with its own name and level:

- ``waiting`` (OK): no measurement has come yet; nothing to command, nothing sent.
- ``idle`` (OK, lockstep): no new sample for a while. In lockstep the plant's time stands
  still while it waits, so the valve cannot run away; the plant paused, finished, or waits
  for another node, and reports a stall itself. No zero command: the plant would ignore it.
- ``waiting_for_estimates`` (WARN, lockstep): a measurement has waited for the observer's
  estimates for a while; the loop stands still until they come.
- ``stale`` (WARN, realtime): no command for ``state_timeout_samples`` sample times of the
  wall clock (no measurement, or no estimates). The zero command goes out at every poll,
  with sample -1, until commands resume; the plant's own command timeout is the second
  line of defence.
"""

from __future__ import annotations

import dataclasses

OK = 'OK'
WARN = 'WARN'
WAITING = 'waiting'
IDLE = 'idle'
WAITING_FOR_ESTIMATES = 'waiting_for_estimates'
STALE = 'stale'
CONDITIONS = (WAITING, IDLE, WAITING_FOR_ESTIMATES, STALE)
LOCKSTEP_QUIET = 1.0   # [s] of wall time without a sample before lockstep reports idle


@dataclasses.dataclass(frozen=True)
class Verdict:
    """
    One poll of the watchdog.

    Attributes
    ----------
    condition : str or None
        One of CONDITIONS, or None: commands flow, nothing to report.
    level : str
        OK or WARN.
    message : str
        What /diagnostics and the log say.
    send_zero : bool
        Publish the zero valve command now.

    """

    condition: str | None = None
    level: str = OK
    message: str = ''
    send_zero: bool = False


HEALTHY = Verdict()


class CommandWatchdog:
    """
    Watches a controller's commands (module docstring).

    Parameters
    ----------
    lockstep : bool
        The loop runs in lockstep (no zero commands, module docstring).
    sample_time : float
        [s].

    """

    def __init__(self, lockstep: bool, sample_time: float) -> None:
        self.lockstep = lockstep
        self.sample_time = sample_time
        self.last_measurement: float | None = None   # wall time [s] of the newest measurement
        self.last_command: float | None = None       # wall time [s] of the newest command sent
        self.zero_commands = 0

    def measured(self, now: float) -> None:
        """Note a measurement taken at ``now``."""
        self.last_measurement = now

    def commanded(self, now: float) -> None:
        """Note a command sent at ``now``."""
        self.last_command = now

    def timeout(self, timeout_samples: int) -> float:
        """Return the realtime timeout [s] of ``timeout_samples`` sample times."""
        return timeout_samples * self.sample_time

    def period(self, timeout_samples: int) -> float:
        """Return how often [s] to poll: twice per timeout, so it follows a changed timeout."""
        return self.timeout(timeout_samples) / 2.0

    def poll(self, now: float, timeout_samples: int, waiting_for_estimates: bool,
             dropped: int = 0) -> Verdict:
        """
        Return the Verdict at ``now``.

        Parameters
        ----------
        now : float
            Wall time [s].
        timeout_samples : int
            The current ``state_timeout_samples``.
        waiting_for_estimates : bool
            A measurement waits for the observer's estimates.
        dropped : int
            Messages dropped since the last command (named in the reason).

        """
        if self.last_measurement is None:
            return Verdict(WAITING, OK, 'waiting for the first measurement')
        since = self.last_command if self.last_command is not None else self.last_measurement
        silence = now - since
        what = ('observer estimates' if waiting_for_estimates else 'measurement')
        drops = f'; {dropped} messages dropped meanwhile' if dropped else ''
        if self.lockstep:
            if silence <= LOCKSTEP_QUIET:
                return HEALTHY
            if waiting_for_estimates:
                return Verdict(WAITING_FOR_ESTIMATES, WARN,
                               f'lockstep: a measurement has waited {silence:.1f} s for its '
                               f'observer estimates{drops}')
            return Verdict(IDLE, OK, f'lockstep: no new sample for {silence:.1f} s (the plant '
                                     f'paused, finished or waits){drops}')
        timeout = self.timeout(timeout_samples)
        if silence <= timeout:
            return HEALTHY
        self.zero_commands += 1
        return Verdict(STALE, WARN,
                       f'no {what} for {silence:.3f} s (state_timeout_samples '
                       f'{timeout_samples} = {timeout:g} s): zero valve command{drops}',
                       send_zero=True)
