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
The sample sequence of the plant side (plant_sim, and the hardware bridge later).

Two clock modes, two classes, no rclpy:

- LockstepPlant: sample k+1 is computed only once the valve command of sample k has come.
  It starts once enough subscribers have matched (and a start delay has passed, so that
  the other pairs of nodes have matched too), resends an unanswered sample after a period
  (a late subscriber still gets it), and reports itself stalled when no answer comes.
- RealtimePlant: samples on the wall clock and applies the newest command. A sample whose
  command did not come before the next sample is a deadline miss; the state-to-command
  latency is kept; its own late ticks are overruns. No fresh command for
  ``command_timeout`` sends the valve to its safe value and says so, so a dead or silent
  controller cannot leave the cylinder driving.

Times are seconds of a monotonic clock, passed in by the caller.
"""

from __future__ import annotations

import collections
import dataclasses
from typing import Any

from edob_hydraulics.sequencing.gate import command_label_fresh
import numpy as np

START = 'start'
RESEND = 'resend'
ADVANCE = 'advance'
# Why a command was not taken.
NOT_STARTED = 'not_started'
FINISHED = 'finished'
NOT_THIS_SAMPLE = 'not_this_sample'
WATCHDOG_COMMAND = 'watchdog_command'
STALE_COMMAND = 'stale_command'   # labelled older than the command timeout, or ahead


class StartGate:
    """
    When the plant may send its first sample: enough subscribers, then a delay.

    The plant sees only its own matches; the delay lets the others (controller to recorder,
    observer to controller) complete too. Subscribers going away restart the delay.
    """

    def __init__(self, min_subscribers: int, start_delay: float) -> None:
        self.min_subscribers = min_subscribers
        self.start_delay = start_delay
        self._since: float | None = None

    def ready(self, now: float, subscribers: int) -> bool:
        """Return whether the first sample may go out now."""
        if subscribers < self.min_subscribers:
            self._since = None
            return False
        if self._since is None:
            self._since = now
        return now - self._since >= self.start_delay


@dataclasses.dataclass(frozen=True)
class LockstepSettings:
    """
    How the lockstep plant starts, resends and judges a stall.

    Attributes
    ----------
    min_subscribers : int
        Subscribers to the measurement before sample 0 goes out.
    start_delay : float
        [s] after that, for the rest of discovery.
    resend_period : float
        [s] without an answer before the sample is sent again.
    stall_after : float
        [s] without an answer before the loop counts as stalled.
    max_samples : int
        Samples to run (0: until stopped).

    """

    min_subscribers: int
    start_delay: float
    resend_period: float
    stall_after: float
    max_samples: int = 0


class LockstepPlant:
    """Lockstep sequencing of the plant (module docstring) with LockstepSettings."""

    def __init__(self, settings: LockstepSettings) -> None:
        self.settings = settings
        self.sample = 0
        self.started = False
        self.finished = False
        self.resends = 0
        self._start = StartGate(settings.min_subscribers, settings.start_delay)
        self._sent_at: float | None = None
        self._waiting_since: float | None = None

    def poll(self, now: float, subscribers: int) -> str | None:
        """Return START (send sample 0), RESEND (send the current sample again) or None."""
        if self.finished:
            return None
        if not self.started:
            if not self._start.ready(now, subscribers):
                return None
            self.started = True
            self._sent_at = self._waiting_since = now
            return START
        if now - self._sent_at > self.settings.resend_period:  # type: ignore[operator]  # started
            self._sent_at = now
            self.resends += 1
            return RESEND
        return None

    def on_command(self, sample: int | None, now: float) -> str:
        """
        Return ADVANCE when the command answers the current sample, else why not.

        After ADVANCE the caller steps the plant and sends the new current sample, unless
        ``finished`` is now set (``max_samples`` reached).
        """
        if sample is not None and sample < 0:
            return WATCHDOG_COMMAND   # a controller's zero command answers no sample
        if not self.started:
            return NOT_STARTED
        if self.finished:
            return FINISHED
        if sample != self.sample:
            return NOT_THIS_SAMPLE    # a repeat, a late or a foreign answer
        self.sample += 1
        if self.settings.max_samples and self.sample >= self.settings.max_samples:
            self.finished = True
        self._sent_at = self._waiting_since = now
        return ADVANCE

    def stalled_for(self, now: float) -> float:
        """Return [s] the current sample has waited for its command beyond ``stall_after``."""
        if not self.started or self.finished or self._waiting_since is None:
            return 0.0
        waited = now - self._waiting_since
        return waited if waited > self.settings.stall_after else 0.0


@dataclasses.dataclass(frozen=True)
class RealtimeSettings:
    """
    The realtime plant's clock, command timeout and statistics.

    Attributes
    ----------
    sample_time : float
        [s].
    command_timeout : float
        [s] without a fresh command before the valve goes to ``safe_command``.
    safe_command : float
        The valve's safe value [V] (0 V: closed, centred spool).
    overrun_factor : float
        A tick later than this many sample times after the previous is an overrun.
    latency_horizon : int
        Samples whose send time is kept for the latency of a late command.
    latency_window : int
        The newest latencies kept for the percentiles (bounded memory in a long run).
    max_samples : int
        Samples to run (0: until stopped).
    min_subscribers : int
        Subscribers to the measurement before the clock starts (a rig starts its loop once
        it is connected; the misses count from there).
    start_delay : float
        [s] after that.

    """

    sample_time: float
    command_timeout: float
    safe_command: float = 0.0
    overrun_factor: float = 1.5
    latency_horizon: int = 1000
    latency_window: int = 100_000
    max_samples: int = 0
    min_subscribers: int = 0
    start_delay: float = 0.0


class RealtimePlant:
    """Realtime sequencing of the plant (module docstring) with RealtimeSettings."""

    def __init__(self, settings: RealtimeSettings) -> None:
        self.settings = settings
        self.sample = 0
        self.started = False
        self.finished = False
        self._start = StartGate(settings.min_subscribers, settings.start_delay)
        self.started_at: float | None = None
        self.last_tick: float | None = None
        self.deadline_misses = 0
        self.overruns = 0
        self.commands = 0
        self.timed_out = False
        self.timeouts = 0
        self.watchdog_commands = 0
        self.stale_commands = 0
        self._stale_window = int(np.ceil(settings.command_timeout / settings.sample_time))
        self.latencies: collections.deque[float] = collections.deque(
            maxlen=settings.latency_window)
        self.latency_max = 0.0
        self.answered = 0
        self._command = settings.safe_command
        self._command_at: float | None = None
        self._answered = True
        # sample -> time its measurement went out
        self._sent: collections.OrderedDict[int, float] = collections.OrderedDict()

    def tick(self, now: float, subscribers: int = 0) -> tuple[bool, float] | None:
        """
        Return ``(advance, command)`` for a tick of the sample timer, None before the start.

        ``advance``: step the plant from the current sample under ``command`` before sending
        the next measurement (False on the first tick: sample 0 is sent as it is).
        """
        if not self.started:
            if not self._start.ready(now, subscribers):
                return None
            self.started = True
            self.started_at = self.last_tick = now
            return False, self.settings.safe_command
        if (now - self.last_tick  # type: ignore[operator]  # started
                > self.settings.overrun_factor * self.settings.sample_time):
            self.overruns += 1
        self.last_tick = now
        if not self._answered:
            self.deadline_misses += 1
        self._answered = False
        self.sample += 1
        if self.settings.max_samples and self.sample >= self.settings.max_samples:
            self.finished = True
        return True, self.command(now)

    def sent(self, sample: int, now: float) -> None:
        """Note that the measurement of ``sample`` went out at ``now``."""
        self._sent[sample] = now
        while len(self._sent) > self.settings.latency_horizon:
            self._sent.popitem(last=False)

    def on_command(self, sample: int | None, value: float, now: float) -> str:
        """
        Take a valve command (``sample`` None: one without a sample, held as well).

        A controller's watchdog command (sample < 0) sends the valve to its safe value at
        once, whatever value it carries, but is no fresh command: the timeout runs on. One
        labelled older than the command timeout or ahead of the present sample is not taken
        (STALE_COMMAND): the timeout runs on too.
        """
        if sample is not None and sample < 0:
            self._command = self.settings.safe_command
            self.watchdog_commands += 1
            return WATCHDOG_COMMAND
        if sample is not None and not command_label_fresh(sample, self.sample,
                                                          self._stale_window):
            self.stale_commands += 1
            return STALE_COMMAND
        self.commands += 1
        self._command = value
        self._command_at = now
        if self.timed_out:
            self.timed_out = False
        sent = self._sent.pop(sample, None) if sample is not None else None
        if sent is not None:
            latency = now - sent                 # late ones count too
            self.latencies.append(latency)
            self.latency_max = max(self.latency_max, latency)
            self.answered += 1
        if sample == self.sample:
            self._answered = True
        return ADVANCE

    @property
    def held(self) -> float:
        """Return the command held before any timeout: the newest, or the safe value."""
        return self._command

    def command(self, now: float) -> float:
        """Return the command to hold now: the newest, or the safe value after the timeout."""
        since = self._command_at if self._command_at is not None else self.started_at
        if since is not None and now - since > self.settings.command_timeout:
            if not self.timed_out:
                self.timed_out = True
                self.timeouts += 1
            return self.settings.safe_command
        return self._command

    def figures(self) -> dict[str, Any]:
        """
        Return the realtime statistics: samples, misses, overruns, latency percentiles.

        The percentiles are those of the newest ``latency_window`` commands, the maximum
        that of the whole run.
        """
        samples = max(self.sample, 1)
        figures = {'samples': self.sample, 'deadline_misses': self.deadline_misses,
                   'deadline_miss_percent': 100.0 * self.deadline_misses / samples,
                   'commands_received': self.commands,
                   'commands_answering_a_sample': self.answered,
                   'sample_overruns': self.overruns, 'command_timeouts': self.timeouts,
                   'watchdog_commands': self.watchdog_commands}
        # last_tick is set with started_at.
        if (self.started_at is not None
                and self.last_tick > self.started_at):  # type: ignore[operator]
            figures['achieved_sample_rate_hz'] = self.sample / (
                self.last_tick - self.started_at)  # type: ignore[operator]
        if self.latencies:
            latencies = np.asarray(self.latencies) * 1e3
            figures.update({'latency_p50_ms': float(np.percentile(latencies, 50)),
                            'latency_p99_ms': float(np.percentile(latencies, 99)),
                            'latency_max_ms': self.latency_max * 1e3})
        return figures
