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
The sample sequence of a controller node: which sample to compute next, with what.

A controller computes u_k from the measurement of sample k and, for a law that runs with the
observer, the observer's estimates of k. The two arrive on different topics, in either
order. ControllerSequencer pairs them:

- a measurement is judged by a SampleGate (gate.py): a repeat is answered with the messages
  already sent, a restart starts the law over from its initial state, a dropped one is
  counted by its reason;
- estimates are kept by sample until their measurement is there, and paired with it only
  when the stamps agree; estimates of a sample already computed, or older than the oldest
  waiting measurement, are stale and counted;
- lockstep waits for the estimates of the oldest waiting sample, so the run is the offline
  simulation's. Realtime does not wait: the command of sample k must go out within the
  sample, and the observer is one more hop away than the plant. So k is computed as soon as
  its measurement is in, with the newest estimates at most ``estimate_age`` samples older
  (the estimates of k itself when they are in already; ``estimates_older`` counts the
  others). A sample with no estimates that young waits; once estimates of a newer sample
  are in, it is skipped (``skipped_no_estimates``): its deadline has passed anyway.

No rclpy: the node feeds it messages and publishes what ``next_ready`` returns.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from edob_hydraulics.sequencing import gate

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    Vector = npt.NDArray[np.float64]
    # next_ready's ``(sample, stamp_ns, measurement, estimates, age)``.
    Ready = tuple[int, int, Vector, Vector | None, int]

SKIPPED_NO_ESTIMATES = 'skipped_no_estimates'
ESTIMATES_OLDER = 'estimates_older'
STALE_ESTIMATES = 'stale_estimates'
ESTIMATE_STAMP_MISMATCH = 'estimate_stamp_mismatch'
# Estimates of samples far ahead of every measurement are forgotten beyond this many.
ESTIMATE_HORIZON = 64


class ControllerSequencer(gate.GatedSequence):
    """
    Pairs measurements with estimates and hands out the samples to compute, oldest first.

    Parameters
    ----------
    settings : gate.GateSettings
        How incoming samples are judged.
    needs_estimates : bool
        The law runs with the observer.
    estimate_age : int
        Realtime: how many samples older than the measurement the estimates may be (0: the
        sample's own only).

    Attributes
    ----------
    last_computed : int or None
        The last sample handed out by ``next_ready``.

    """

    def __init__(self, settings: gate.GateSettings, needs_estimates: bool,
                 estimate_age: int = 0) -> None:
        super().__init__(settings)
        self.needs_estimates = needs_estimates
        self.estimate_age = 0 if settings.lockstep else estimate_age
        self.last_computed: int | None = None
        self._estimates: dict[int, tuple[int, Vector]] = {}   # sample -> (stamp_ns, estimates)

    def start_over(self, sample: int) -> None:
        """Void the old run's estimates (those of the new sample may be in already)."""
        self._estimates = {key: value for key, value in self._estimates.items()
                           if key == sample}
        self.last_computed = None

    def on_estimates(self, sample: int, stamp_ns: int, estimates: Vector) -> bool:
        """Take the observer's estimates of a sample; return False when they are stale."""
        oldest = next(iter(self._pending), None)
        if (self.last_computed is not None and sample <= self.last_computed
                and self.estimate_age == 0) or (
                oldest is not None and sample < oldest - self.estimate_age):
            self.counts[STALE_ESTIMATES] += 1
            return False
        self._estimates[sample] = (stamp_ns, estimates)
        while len(self._estimates) > ESTIMATE_HORIZON:
            del self._estimates[min(self._estimates)]
        return True

    def next_ready(self) -> Ready | None:
        """
        Return the next sample to compute: ``(sample, stamp_ns, measurement, estimates, age)``.

        None while its inputs are incomplete. ``estimates`` is None for a law without the
        observer; ``age`` is how many samples older than the measurement they are (0 in
        lockstep). The sample counts as computed once returned.
        """
        while self._pending:
            sample = next(iter(self._pending))
            estimates, age = None, 0
            if self.needs_estimates:
                found = self._usable_estimates(sample)
                if found is None:
                    if self.lockstep or not any(key > sample for key in self._estimates):
                        return None   # wait for the observer
                    del self._pending[sample]
                    self.counts[SKIPPED_NO_ESTIMATES] += 1
                    continue
                estimates, age = found
                if age:
                    self.counts[ESTIMATES_OLDER] += 1
            stamp_ns, measurement = self._pending.pop(sample)
            # Keep what the next samples may still use: their own, or young enough.
            for key in [key for key in self._estimates if key < sample - self.estimate_age
                        or (key <= sample and age == 0 and self.estimate_age == 0)]:
                del self._estimates[key]
            self.last_computed = sample
            return sample, stamp_ns, measurement, estimates, age
        return None

    def _usable_estimates(self, sample: int) -> tuple[Vector, int] | None:
        """Return ``(estimates, age)`` for ``sample``, or None while there are none."""
        stamp_ns, _ = self._pending[sample]
        paired = self._estimates.get(sample)
        if paired is not None and paired[0] != stamp_ns:
            del self._estimates[sample]   # same counter, another stamp: not this one's
            self.counts[ESTIMATE_STAMP_MISMATCH] += 1
            paired = None
        if paired is not None:
            return paired[1], 0
        older = [key for key in self._estimates if sample - self.estimate_age <= key < sample]
        if not older:
            return None
        newest = max(older)
        return self._estimates[newest][1], sample - newest

    @property
    def waiting_for_estimates(self) -> bool:
        """Return whether a measurement waits for its estimates."""
        return self.needs_estimates and bool(self._pending)
