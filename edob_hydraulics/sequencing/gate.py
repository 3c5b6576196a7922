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
Which incoming sample a node takes: repeats, gaps, jumps, restarts and forged counters.

Every sample of the loop carries the plant's counter k and its stamp. A SampleGate decides,
for the observer and the controllers alike, what a newly arrived sample is to them:

- ``next`` / ``gap``: a newer sample (``gap``: some samples in between never came, which
  happens in realtime when a node falls behind);
- ``repeat``: the sample last taken again (a lockstep resend): answer it the same way;
- ``restart``: the counter or the stamp went back, so the plant started again: start over
  from the initial state, at once;
- ``resync``: the plant is far ahead (this node was stopped, say), confirmed by several
  consecutive samples: continue from there;
- dropped, each counted by its reason: ``inconsistent_stamp`` (in lockstep the stamp must be
  k times the sample time), ``future_stamp`` (in realtime a stamp beyond the receiver's clock),
  ``sample_jump`` (beyond the window ahead, not (yet) confirmed).

One forged message with an absurd counter can therefore not freeze the loop: it is dropped,
and the real samples that follow are taken as before.
"""

from __future__ import annotations

import collections
import dataclasses
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

NEXT = 'next'
GAP = 'gap'
REPEAT = 'repeat'
RESTART = 'restart'
RESYNC = 'resync'
START = 'start'
INCONSISTENT_STAMP = 'inconsistent_stamp'
FUTURE_STAMP = 'future_stamp'
SAMPLE_JUMP = 'sample_jump'

TAKEN = frozenset((START, NEXT, GAP, RESTART, RESYNC))
DROPPED = frozenset((INCONSISTENT_STAMP, FUTURE_STAMP, SAMPLE_JUMP))
STARTS_OVER = frozenset((RESTART, RESYNC))   # the receiver forgets the old run


@dataclasses.dataclass(frozen=True)
class GateSettings:
    """
    How a SampleGate judges a sample.

    Attributes
    ----------
    sample_ns : int
        The sample time [ns].
    lockstep : bool
        Lockstep: the stamp must be exactly ``k * sample_ns``.
    window : int
        Largest forward step in samples that is taken without confirmation.
    confirm : int
        Consecutive samples beyond the window that confirm a real jump (resync).
    future_tolerance_ns : int
        Realtime: how far a stamp may lie ahead of the receiver's clock.

    """

    sample_ns: int
    lockstep: bool = True
    window: int = 1000
    confirm: int = 3
    future_tolerance_ns: int = 1_000_000_000


class SampleGate:
    """Classify incoming samples (module docstring); remembers the last one taken."""

    def __init__(self, settings: GateSettings) -> None:
        self.settings = settings
        self.last_sample: int | None = None
        self.last_stamp_ns: int | None = None
        # (first sample beyond the window, run length)
        self._candidate: tuple[int, int] | None = None

    def reset(self) -> None:
        """Forget the last sample: the next one starts a new run."""
        self.last_sample = None
        self.last_stamp_ns = None
        self._candidate = None

    def judge(self, sample: int, stamp_ns: int, now_ns: int | None = None) -> str:
        """
        Return what sample ``sample`` stamped ``stamp_ns`` is, and take it if it is new.

        Parameters
        ----------
        sample : int
            The plant's counter k.
        stamp_ns : int
            The sample stamp [ns].
        now_ns : int, optional
            The receiver's clock [ns] (realtime), for the future-stamp check.

        Returns
        -------
        str
            One of the verdicts of the module docstring; those in TAKEN update the gate.

        """
        settings = self.settings
        if settings.lockstep and stamp_ns != sample * settings.sample_ns:
            return INCONSISTENT_STAMP
        if (not settings.lockstep and now_ns is not None
                and stamp_ns > now_ns + settings.future_tolerance_ns):
            return FUTURE_STAMP
        last = self.last_sample
        if last is None:
            return self._take(START, sample, stamp_ns)
        if sample == last and stamp_ns == self.last_stamp_ns:
            return REPEAT
        if sample <= last or stamp_ns <= self.last_stamp_ns:  # type: ignore[operator]  # set
            return self._take(RESTART, sample, stamp_ns)
        if sample - last <= settings.window:
            return self._take(NEXT if sample == last + 1 else GAP, sample, stamp_ns)
        return self._beyond_window(sample, stamp_ns)

    def _beyond_window(self, sample: int, stamp_ns: int) -> str:
        candidate = self._candidate
        if candidate is not None and sample == candidate[0] + candidate[1]:
            self._candidate = (candidate[0], candidate[1] + 1)
        else:
            self._candidate = (sample, 1)
        if self._candidate[1] >= self.settings.confirm:
            return self._take(RESYNC, sample, stamp_ns)
        return SAMPLE_JUMP

    def _take(self, verdict: str, sample: int, stamp_ns: int) -> str:
        self.last_sample = sample
        self.last_stamp_ns = stamp_ns
        self._candidate = None
        return verdict


class GatedSequence:
    """
    What the observer's and the controllers' sequencers share: a gate in front of a queue.

    ``on_measurement`` judges a sample, counts what is not simply taken, starts over on a
    restart or resync (``start_over``, which subclasses extend) and queues what is taken.

    Attributes
    ----------
    counts : collections.Counter
        ``{verdict or reason: count}`` of what was not simply taken.

    """

    def __init__(self, settings: GateSettings) -> None:
        self.gate = SampleGate(settings)
        self.lockstep = settings.lockstep
        self.counts: collections.Counter[str] = collections.Counter()
        # sample -> (stamp_ns, measurement)
        self._pending: collections.OrderedDict[int, tuple[int, npt.NDArray[np.float64]]] = \
            collections.OrderedDict()

    def on_measurement(self, sample: int, stamp_ns: int, measurement: npt.NDArray[np.float64],
                       now_ns: int | None = None) -> str:
        """
        Take the measurement of a sample; return the gate's verdict.

        A verdict in STARTS_OVER means the caller must reset its state (observer, law)
        before the next step.
        """
        verdict = self.gate.judge(sample, stamp_ns, now_ns)
        if verdict in DROPPED or verdict in STARTS_OVER:
            self.counts[verdict] += 1
        if verdict in STARTS_OVER:
            self._pending.clear()
            self.start_over(sample)
        if verdict in TAKEN:
            self._pending[sample] = (stamp_ns, measurement)
        return verdict

    def start_over(self, sample: int) -> None:
        """Forget what belongs to the old run; ``sample`` starts the new one."""


def command_label_fresh(sample: int, present: int, window: int) -> bool:
    """
    Return whether a command labelled ``sample`` may be taken at sample ``present``.

    Not ahead of the present sample, and not more than ``window`` samples (the command
    timeout) behind it: a replayed or delayed command (``ros2 bag play`` of sample 5 during
    a run at sample 40 000) answers nothing that is still going on.
    """
    return present - window <= sample <= present
