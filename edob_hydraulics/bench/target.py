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
The bench emulator's wall-clock loop: a RigEmulator behind a Transport, one sample a period.

Absolute deadlines on ``time.monotonic_ns``: sample k is due at ``start + k period``. Until
it is due the loop waits on the transport and hands every command to the emulator (and,
woken late, every command waiting); at the deadline it takes the sample and sends the
measurement. A sample taken a whole period or more after its deadline is an overrun: the
missed deadlines are skipped, not made up by a burst of samples (the plant advances through
them, the sequence skips them, so the bridge counts them as lost), and the loop goes on
from the next deadline on the grid.

Right after each send the loop tells the emulator when the measurement went out
(``RigEmulator.note_sent``): its lateness after its own deadline is the emulator's, counted
apart from the bridge's deadline misses, and the round trip counts from there.
"""

from __future__ import annotations

import ctypes
import dataclasses
import sys
import time
from typing import Callable, TYPE_CHECKING

if TYPE_CHECKING:
    from edob_hydraulics.bench.emulator import RigEmulator
    from edob_hydraulics.bench.transport import Transport

PR_SET_TIMERSLACK = 29    # prctl(2)
TIMER_SLACK_NS = 1000     # [ns] Linux's default 50 us delays every wake-up by that much


@dataclasses.dataclass
class LoopFigures:
    """
    What the loop did.

    Attributes
    ----------
    samples : int
        Measurement packets sent.
    overruns : int
        Samples taken a whole period or more late.
    max_lateness_ns : int
        The latest a sample was taken after its deadline.

    """

    samples: int = 0
    overruns: int = 0
    max_lateness_ns: int = 0


def fine_timer_slack(slack_ns: int = TIMER_SLACK_NS) -> bool:
    """
    Let this process's timed waits end within ``slack_ns`` of their time (Linux); return if so.

    The default timer slack (50 us) lets the kernel wake a waiting process that much late,
    to batch wake-ups: 5 % of a 1 ms sample, on every sample. Elsewhere, or refused: False.
    """
    if not sys.platform.startswith('linux'):
        return False
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(PR_SET_TIMERSLACK, slack_ns, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


class TargetLoop:
    """
    Runs ``emulator`` behind ``transport`` every ``period_ns`` until stopped.

    ``clock`` returns nanoseconds of a monotonic clock (``time.monotonic_ns``).
    """

    def __init__(self, emulator: RigEmulator, transport: Transport, period_ns: int,
                 clock: Callable[[], int] = time.monotonic_ns,
                 report: Callable[[str], object] | None = None) -> None:
        self.emulator = emulator
        self.report = report      # called with one line when the valve is armed or trips
        self._armed = False
        self._trips = 0
        self.transport = transport
        self.period_ns = period_ns
        self.clock = clock
        self.figures = LoopFigures()
        self._stopping = False
        self._foreign = 0

    def stop(self) -> None:
        """Ask the loop to end after the current wait (safe from a signal handler)."""
        self._stopping = True

    def run(self, duration: float = 0.0) -> None:
        """Run for ``duration`` [s] of wall clock (0: until stopped)."""
        period = self.period_ns
        start = self.clock()
        end = start + int(duration * 1e9) if duration > 0.0 else None
        deadline = start
        while not self._stopping and (end is None or deadline < end):
            now = self._wait_until(deadline)
            if self._stopping:
                break
            late = now - deadline
            skipped = late // period
            if skipped:
                self.figures.overruns += 1
                deadline += skipped * period
            self.figures.max_lateness_ns = max(self.figures.max_lateness_ns, late)
            self.transport.send(self.emulator.sample(now, skipped))
            sent = self.clock()
            self.emulator.note_sent(sent, sent - deadline, skipped)
            self.figures.samples += 1
            self._report_changes()
            deadline += period
        self._count_foreign()

    def _report_changes(self) -> None:
        """Say when the valve is armed or disarmed, and every watchdog trip."""
        if self.report is None:
            return
        emulator = self.emulator
        trips = emulator.counters['watchdog_trips']
        if trips != self._trips:
            self._trips = trips
            self.report(f'watchdog tripped at sample {emulator.sequence}: no valid command '
                        f'for {emulator.settings.watchdog_time * 1e3:g} ms; valve at 0 V, fault '
                        'latched until the bridge re-arms (enable 0, then 1)')
        if emulator.enabled != self._armed:
            self._armed = emulator.enabled
            self.report(f'valve {"armed" if self._armed else "disarmed (0 V)"} at sample '
                        f'{emulator.sequence}')

    def _wait_until(self, deadline: int) -> int:
        """Take commands until ``deadline``; return the time then."""
        now = self.clock()
        while now < deadline and not self._stopping:
            received = self.transport.receive((deadline - now) * 1e-9)
            now = self.clock()
            if received is not None:
                self.emulator.on_command(received[0], now)
        # Woken late, or at the deadline: what came meanwhile is taken before the sample,
        # so the target's own lateness never looks like a silent bridge to its watchdog.
        while not self._stopping:
            received = self.transport.receive(0.0)
            if received is None:
                break
            now = self.clock()
            self.emulator.on_command(received[0], now)
        self._count_foreign()
        return now

    def _count_foreign(self) -> None:
        # The transport drops datagrams of other senders itself; the emulator counts them.
        foreign = getattr(self.transport, 'foreign', 0)
        if foreign > self._foreign:
            self.emulator.count_foreign(foreign - self._foreign)
            self._foreign = foreign
