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
The hardware bridge's protocol logic, no rclpy: packets in, the loop's samples out.

BridgeCore turns each measurement datagram of the rig's target (bench protocol v1,
protocol.py) into the sample plant_sim publishes, and each valve command into a command
packet:

- the sample counter k follows the target's sequence: k = sequence - first sequence (serial
  arithmetic, so it runs on through the 2^32 wrap), so a gap of lost packets leaves k, and
  the stamp (``anchor + k * sample_time``), where the rig's time is. The loss is counted
  (SequenceTracker: gaps and packets lost).
- a sequence behind the newest one is a replay (or a reordered packet): dropped and counted
  as ``replayed``. When ``restart_confirm`` consecutive packets continue from such a
  sequence, the target restarted: the bridge re-syncs to the new sequence, k runs on from
  where it was (the loop sees no restart, its time goes on) and ``restarts`` says so; the
  packets that confirmed it are no longer counted as replayed.
- the counts become SI values by each channel's ChannelScale (range and offset from the
  params); a count outside its converter's range is no reading: ``counts_out_of_range``.
- the velocity is the backward difference of the position over the rig's sample spacing
  (Guo et al. 2015, Section 5: position, P1, P2, Ps through 16-bit A/D, velocity by
  backward difference at 1 ms), ``(x_k - x_j) / ((k - j) * sample_time)`` for the previous
  sample j taken, optionally through a first-order low-pass (``velocity_time_constant``; 0,
  the default, is the plain difference). The first sample (and the first after a restart)
  has velocity 0.
- every datagram that is not a valid measurement is dropped and counted by its
  ProtocolError reason (``drops``), never raised.

The bridge answers only the newest measurement (docs/BENCH_PROTOCOL.md, "Timing"): each
time it wakes it drains what the transport has queued and hands the datagrams to
``take_queued`` at once. Every valid one becomes a Sample, in order (the loop publishes them
all, so that the observer and the controller step through the backlog with their fixed
sample time), but only the newest is answered; the older ones are counted as ``skipped``.
``Responder`` says which Sample a command packet answers while the bridge is active.

Command packets echo the sequence of the newest measurement taken, count their own
sequence, and carry the enable flag (False: the target holds the valve at 0 V).
"""

from __future__ import annotations

import collections
import dataclasses
from typing import Iterable

from edob_hydraulics.bench import protocol
import numpy as np
import numpy.typing as npt

COUNTS_OUT_OF_RANGE = 'counts_out_of_range'
RESTART = 'restart'
# The fields of the bridge's safety record per sample (after sample, stamp_sec,
# stamp_nanosec): what the recording needs to see every trip and what reached the valve.
SAFETY_FIELDS = ('applied_command', 'requested_command', 'enabled', 'trip_mask',
                 'device_status', 'packets_lost')
SAFETY_UNITS = {'applied_command': 'V', 'requested_command': 'V', 'enabled': '1',
                'trip_mask': '1', 'device_status': '1', 'packets_lost': '1'}


@dataclasses.dataclass(frozen=True)
class BridgeSettings:
    """
    How BridgeCore reads the target's packets.

    Attributes
    ----------
    sample_time : float
        [s] the target's sample time (its sequence counts samples).
    scales : tuple of protocol.ChannelScale
        One per channel of protocol.CHANNELS: position [m], P1, P2, Ps [Pa].
    velocity_time_constant : float
        [s] of the first-order low-pass on the backward difference; 0: none.
    restart_confirm : int
        Consecutive packets behind the newest one that make a target restart.

    """

    sample_time: float
    scales: tuple[protocol.ChannelScale, ...]
    velocity_time_constant: float = 0.0
    restart_confirm: int = 3


@dataclasses.dataclass(frozen=True)
class Sample:
    """
    One measurement sample, as the loop gets it.

    Attributes
    ----------
    sample : int
        The counter k.
    stamp_ns : int
        ``anchor + k * sample_time`` [ns].
    measurement : numpy.ndarray
        x1 [m], x2 [m/s], P1, P2, Ps [Pa] (core.plant.MEASUREMENT_FIELDS).
    sequence : int
        The target's sequence of the packet.
    status : int
        The target's status flags (protocol.STATUS_*).
    command_echo : int
        The sequence of the last command packet the target applied.
    lost : int
        Packets lost just before this one.
    restarted : bool
        The target restarted; this is the first sample after the re-sync.

    """

    sample: int
    stamp_ns: int
    measurement: npt.NDArray[np.float64]
    sequence: int
    status: int
    command_echo: int
    lost: int = 0
    restarted: bool = False


@dataclasses.dataclass(frozen=True)
class Batch:
    """
    What one wake-up of the bridge took: the datagrams queued, in order.

    Attributes
    ----------
    samples : tuple of Sample
        Every valid measurement, in order: each is published.
    errors : tuple of protocol.ProtocolError
        One per datagram dropped (its reason), in order.
    skipped : int
        Samples not answered, because a newer one was queued behind them.

    """

    samples: tuple[Sample, ...] = ()
    errors: tuple[protocol.ProtocolError, ...] = ()
    skipped: int = 0

    @property
    def newest(self) -> Sample | None:
        """Return the Sample to answer (the newest taken), or None when none was valid."""
        return self.samples[-1] if self.samples else None


def scale_of(offset: float, span: float, bits: int = 16,
             signed: bool = False) -> protocol.ChannelScale:
    """Return the ChannelScale of a converter: ``offset`` at its lowest count, ``span`` all."""
    return protocol.full_scale(offset, offset + span, bits, signed)


class BridgeCore:
    """The bridge's side of the protocol (module docstring) with BridgeSettings."""

    def __init__(self, settings: BridgeSettings) -> None:
        if len(settings.scales) != protocol.CHANNEL_COUNT:
            raise ValueError(f'{protocol.CHANNEL_COUNT} channel scales expected')
        self.settings = settings
        self.sample_ns = int(round(settings.sample_time * 1e9))
        self.drops: collections.Counter[str] = collections.Counter()
        self.restarts = 0
        self.samples = 0
        self.skipped = 0          # samples taken but not answered: a newer one was queued
        self.command_sequence = 0
        # The ProtocolError of the datagram last dropped.
        self.last_error: protocol.ProtocolError | None = None
        self.tracker = protocol.SequenceTracker()
        self.reset()

    def reset(self) -> None:
        """Forget the stream (a new session after configure): k starts at 0 again."""
        self.tracker = protocol.SequenceTracker()
        self.sample: int | None = None   # k of the newest sample taken
        self.anchor_ns: int | None = None   # stamp of k = 0
        self.last: Sample | None = None   # newest Sample taken
        self._previous: tuple[int, float] | None = None   # (k, position) for the difference
        self._velocity = 0.0
        self._candidate: tuple[int, int] | None = None   # (next sequence, run) of a restart
        self._run_from: int | None = None   # start_run: the k the old count had reached

    def start_run(self) -> None:
        """
        Start the run (activate): the next sample taken is k = 0, stamped when it comes.

        The reference of a controller starts at k = 0 and the observer and the controllers
        start over from their initial state when the counter goes back, as for a restarted
        plant. The stream itself goes on: the sequence tracking and the backward difference
        keep their memory (the previous position becomes that of k = -1 or earlier).
        """
        self._run_from = self.sample   # k of the old count, to shift the difference's memory
        self.sample = None
        self.anchor_ns = None

    # -- measurements ---------------------------------------------------------------------

    @property
    def lost(self) -> int:
        """Return how many packets the sequence gaps of this session skipped."""
        return self.tracker.lost

    @property
    def gaps(self) -> int:
        """Return how often the sequence jumped in this session."""
        return self.tracker.gaps

    def decode(self, datagram: bytes) -> protocol.Measurement:
        """
        Return the decoded measurement packet of ``datagram``, its counts in range.

        Raises
        ------
        protocol.ProtocolError
            Not a valid measurement (its reason), or ``counts_out_of_range``.

        """
        packet = protocol.decode_measurement(datagram)
        for name, scale, counts in zip(protocol.CHANNELS, self.settings.scales, packet.counts):
            if not scale.in_range(counts):
                raise protocol.ProtocolError(COUNTS_OUT_OF_RANGE,
                                             f'{name} {counts} outside [{scale.low}, '
                                             f'{scale.high}]')
        return packet

    def take(self, datagram: bytes, now_ns: int) -> Sample | None:
        """
        Return the Sample of a datagram, or None once it is dropped and counted.

        ``now_ns`` is the receiver's clock [ns]: the first sample anchors the stamps there.
        """
        self.last_error = None
        try:
            packet = self.decode(datagram)
        except protocol.ProtocolError as error:
            self.drops[error.reason] += 1
            self.last_error = error
            return None
        restarted = False
        try:
            lost = self.tracker.take(packet.sequence)
        except protocol.ProtocolError as error:
            if not self._restart_confirmed(packet.sequence):
                self.drops[error.reason] += 1
                self.last_error = error
                return None
            restarted = True
            lost = 0
        else:
            self._candidate = None
        return self._sample(packet, lost, restarted, now_ns)

    def take_queued(self, datagrams: Iterable[bytes], now_ns: int) -> Batch:
        """
        Return the Batch of the datagrams queued at one wake-up, oldest first.

        Each datagram is taken as ``take`` takes it (the sequence tracking, the velocity's
        difference and the drops see every one); of the valid samples only the newest is
        to be answered, the others are counted in ``skipped``.
        """
        samples: list[Sample] = []
        errors: list[protocol.ProtocolError] = []
        for datagram in datagrams:
            sample = self.take(datagram, now_ns)
            if sample is None:
                errors.append(self.last_error)  # type: ignore[arg-type]  # take set it
            else:
                samples.append(sample)
        skipped = max(len(samples) - 1, 0)
        self.skipped += skipped
        return Batch(tuple(samples), tuple(errors), skipped)

    def _restart_confirmed(self, sequence: int) -> bool:
        """Return whether ``sequence`` (behind the newest) confirms a target restart."""
        candidate = self._candidate
        if candidate is not None and sequence == candidate[0]:
            candidate = ((sequence + 1) % protocol.SEQUENCE_MODULUS, candidate[1] + 1)
        else:
            candidate = ((sequence + 1) % protocol.SEQUENCE_MODULUS, 1)
        if candidate[1] < self.settings.restart_confirm:
            self._candidate = candidate
            return False
        # The run's earlier packets were counted as replays: they were the restart.
        remaining = self.drops[protocol.REPLAYED] - (candidate[1] - 1)
        if remaining > 0:
            self.drops[protocol.REPLAYED] = remaining
        else:
            self.drops.pop(protocol.REPLAYED, None)
        self._candidate = None
        self.restarts += 1
        self.tracker.reset()
        self.tracker.take(sequence)
        self._previous = None
        self._velocity = 0.0
        return True

    def _sample(self, packet: protocol.Measurement, lost: int, restarted: bool,
                now_ns: int) -> Sample:
        if self.sample is None:
            k = 0
            self.anchor_ns = int(now_ns)
            if self._previous is not None and self._run_from is not None:
                # This sample is k_old = run_from + lost + 1 of the old count.
                shift = self._run_from + lost + 1
                self._previous = (self._previous[0] - shift, self._previous[1])
            self._run_from = None
        else:
            k = self.sample + lost + 1
        if restarted:
            # The target was away: move the anchor up to the present, never back.
            self.anchor_ns = max(self.anchor_ns,  # type: ignore[type-var]  # set at k = 0
                                 int(now_ns) - k * self.sample_ns)
        scales = self.settings.scales
        values = [scale.to_si(counts) for scale, counts in zip(scales, packet.counts)]
        position = values[0]
        velocity = 0.0
        if self._previous is not None:
            raw = (position - self._previous[1]) / ((k - self._previous[0])
                                                    * self.settings.sample_time)
            tau = self.settings.velocity_time_constant
            if tau > 0.0:
                elapsed = (k - self._previous[0]) * self.settings.sample_time
                raw = self._velocity + elapsed / (tau + elapsed) * (raw - self._velocity)
            velocity = raw
        self._velocity = velocity
        self._previous = (k, position)
        self.sample = k
        self.samples += 1
        measurement = np.array([position, velocity, values[1], values[2], values[3]])
        self.last = Sample(k, self.anchor_ns + k * self.sample_ns,  # type: ignore[operator]
                           measurement,
                           packet.sequence, packet.status, packet.command_echo, lost, restarted)
        return self.last

    # -- commands -------------------------------------------------------------------------

    def command_packet(self, voltage: float, enable: bool, answers: Sample | None = None) -> bytes:
        """
        Return the bytes of the next command packet: ``voltage`` [V], ``enable``.

        It answers the Sample ``answers``, by default the newest taken (sequence 0 before
        any). A voltage beyond the packet's +-10 V, or not finite, is sent as 0 V with
        enable off.
        """
        self.command_sequence = (self.command_sequence + 1) % protocol.SEQUENCE_MODULUS
        answers = self.last if answers is None else answers
        echo = answers.sequence if answers is not None else 0
        try:
            return protocol.encode_command(self.command_sequence, echo, voltage, enable)
        except protocol.ProtocolError:
            return protocol.encode_command(self.command_sequence, echo, 0.0, False)


class Responder:
    """
    Which Sample each command packet of an active bridge answers: always the newest taken.

    The newest Sample of each Batch waits (``pending``) for the controller's command that
    answers it (``commanded``). When the next Batch comes first, the command held meanwhile
    must go out at once (``arrived`` returns True; ``late`` counts it), answering the new
    newest Sample, which then waits for its own command in turn: so every packet echoes the
    newest sequence received, and a late controller costs it one sample, never a packet
    that answers the past.
    """

    def __init__(self) -> None:
        self.pending: Sample | None = None   # the newest Sample, while no command answered it
        self.late = 0         # Batches that came before the previous one was answered

    def arrived(self, newest: Sample) -> bool:
        """Take the newest Sample of a Batch; return whether the held command goes out now."""
        late = self.pending is not None
        if late:
            self.late += 1
        self.pending = newest
        return late

    def commanded(self, sample: int) -> Sample | None:
        """
        Return the Sample a controller's command for ``sample`` answers, or None.

        ``sample`` < 0 is a controller's watchdog command: it answers the pending Sample,
        whichever it is. Any other command answers only the pending one of its number; a
        command for an older sample is only held (None).
        """
        pending = self.pending
        if pending is not None and (sample < 0 or sample == pending.sample):
            self.pending = None
            return pending
        return None

    def clear(self) -> Sample | None:
        """Forget the pending Sample (the bridge leaves active); return it, or None."""
        pending, self.pending = self.pending, None
        return pending
