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
- lockstep waits for the estimates of the oldest waiting sample. Realtime does not: once
  estimates of a newer sample are in, an older sample whose estimates never came is skipped
  (``skipped_no_estimates``), since its deadline has passed anyway.

No rclpy: the node feeds it messages and publishes what ``next_ready`` returns.
"""

from edob_hydraulics.sequencing import gate

SKIPPED_NO_ESTIMATES = 'skipped_no_estimates'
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

    Attributes
    ----------
    last_computed : int or None
        The last sample handed out by ``next_ready``.

    """

    def __init__(self, settings, needs_estimates):
        super().__init__(settings)
        self.needs_estimates = needs_estimates
        self.last_computed = None
        self._estimates = {}                           # sample -> (stamp_ns, estimates)

    def start_over(self, sample):
        """Void the old run's estimates (those of the new sample may be in already)."""
        self._estimates = {key: value for key, value in self._estimates.items()
                           if key == sample}
        self.last_computed = None

    def on_estimates(self, sample, stamp_ns, estimates):
        """Take the observer's estimates of a sample; return False when they are stale."""
        oldest = next(iter(self._pending), None)
        if (self.last_computed is not None and sample <= self.last_computed) or (
                oldest is not None and sample < oldest):
            self.counts[STALE_ESTIMATES] += 1
            return False
        self._estimates[sample] = (stamp_ns, estimates)
        while len(self._estimates) > ESTIMATE_HORIZON:
            del self._estimates[min(self._estimates)]
        return True

    def next_ready(self):
        """
        Return the next sample to compute, ``(sample, stamp_ns, measurement, estimates)``.

        None while its inputs are incomplete. ``estimates`` is None for a law without the
        observer. The sample counts as computed once returned.
        """
        while self._pending:
            sample = next(iter(self._pending))
            estimates = None
            if self.needs_estimates:
                stamp_ns, _ = self._pending[sample]
                paired = self._estimates.get(sample)
                if paired is not None and paired[0] != stamp_ns:
                    del self._estimates[sample]   # same counter, another stamp: not this one's
                    self.counts[ESTIMATE_STAMP_MISMATCH] += 1
                    paired = None
                if paired is None:
                    if self.lockstep or not any(key > sample for key in self._estimates):
                        return None   # wait for the observer
                    del self._pending[sample]
                    self.counts[SKIPPED_NO_ESTIMATES] += 1
                    continue
                estimates = paired[1]
            stamp_ns, measurement = self._pending.pop(sample)
            for key in [key for key in self._estimates if key <= sample]:
                del self._estimates[key]
            self.last_computed = sample
            return sample, stamp_ns, measurement, estimates
        return None

    @property
    def waiting_for_estimates(self):
        """Return whether a measurement waits for its estimates."""
        return self.needs_estimates and bool(self._pending)
