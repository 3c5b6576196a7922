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
The hardware bridge's session with the rig's target, no rclpy: what goes out, and when.

BridgeSession holds everything between the target's datagrams and the command packets that
answer them: the transport, BridgeCore (packets to samples, protocol.py), the
SafetySupervisor (supervisor.py), the Responder (which sample a command answers), the
handshake, arming and disarming, the e-stop, the safe-value send and the figures (latency,
late answers, trips). The hardware_bridge node is the plumbing around it: its lifecycle
callbacks call ``start``, ``arm``, ``disarm`` and ``close``; its receive thread hands each
wake-up's datagrams to ``take_batch``; the controller's valve commands go to ``command``.

What the session has to say goes to its listener (SessionListener; the node): each sample
to publish, each safety record, trips that start or end, the target's status, a target
restart, a dropped datagram. In the direct loop (sequencing/direct.py) publishing a sample
computes its command in the same thread, so ``command`` is called from inside
``take_batch``: the lock is re-entrant.

The answers (docs/BENCH_PROTOCOL.md, "Timing"): disarmed, the newest measurement is
answered with the safe value, enable 0; armed, with the controller's command for it through
the supervisor, as soon as it comes; when the next measurement comes first, the command held
meanwhile answers it at once (``late_answers``). The safe value is the valve's null
(``valve.safe_command``, 0 V by default), what the supervisor holds.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable, Iterable, TYPE_CHECKING

from edob_hydraulics.bench import bridge, protocol
from edob_hydraulics.bench import supervisor as safety
from edob_hydraulics.sequencing import gate
import numpy as np

if TYPE_CHECKING:
    from edob_hydraulics.bench.transport import Transport

LATENCY_LIMIT = 3_600_000   # latencies kept per path: an hour at 1 kHz
WAKE_PERIOD = 0.01          # [s] the handshake sends a safe command this often
STALE_LABEL = 'stale_label'
# take_batch's outcomes
NOTHING = 'nothing'         # no valid measurement in the datagrams
PUBLISHED = 'published'     # samples published
FINISHED = 'finished'       # the run reached its length: disarmed, the node stops


class SessionListener:
    """What a BridgeSession tells its node (every method may be called under its lock)."""

    def publish_sample(self, sample: bridge.Sample) -> None:
        """Publish one Sample (measurement, joint state)."""

    def publish_record(self, sample: bridge.Sample, applied: float, requested: float,
                       enabled: bool, mask: int) -> None:
        """Publish the safety record of ``sample``: what reached the valve and why."""

    def trips_changed(self, trips: tuple[safety.Trip, ...], started: frozenset[str],
                      cleared: frozenset[str]) -> None:
        """Report the trips of the last answer (Trip tuple), those that started and ended."""

    def device_status_changed(self, status: int) -> None:
        """Report the target's new status flags (protocol.STATUS_*)."""

    def target_restarted(self, sample: bridge.Sample, replayed: int) -> None:
        """Report that the target restarted; ``replayed``: datagrams dropped as replays."""

    def datagram_dropped(self, reason: str, text: str) -> None:
        """Count a datagram that was no valid measurement (ProtocolError reason)."""


class BridgeSession:
    """
    The session with the target (module docstring).

    Parameters
    ----------
    core_settings : bridge.BridgeSettings
        How the target's packets are read.
    supervisor_settings : supervisor.SupervisorSettings
        The supervisor's limits and the safe value.
    listener : SessionListener
        Where samples, records and events go.
    run_samples : int
        Disarm and finish after this many samples of the armed run; 0: never.
    clock : callable
        Monotonic seconds (tests pass their own).

    """

    def __init__(self, core_settings: bridge.BridgeSettings,
                 supervisor_settings: safety.SupervisorSettings, listener: SessionListener,
                 run_samples: int = 0, clock: Callable[[], float] = time.monotonic) -> None:
        self.core = bridge.BridgeCore(core_settings)
        self.supervisor = safety.SafetySupervisor(supervisor_settings)
        self.listener = listener
        self.run_samples = run_samples
        self.clock = clock
        self.lock = threading.RLock()
        self.responder = bridge.Responder()
        self.transport: Transport | None = None
        self.active = False
        self.finished = False
        self.answered = 0
        self.device_status = 0
        self.last_packet_at: float | None = None
        self.trips: frozenset[str] = frozenset()
        # [ns] the latency the bridge adds: datagram in to measurement published, valve
        # command in to its packet sent.
        self.latency_ns: dict[str, list[int]] = {'measurement': [], 'command': []}

    @property
    def safe_command(self) -> float:
        """Return the safe value [V] (the valve's null)."""
        return self.supervisor.settings.safe_command

    # -- the link -----------------------------------------------------------------------------

    def handshake(self, transport: Transport, timeout: float, stop_requested: threading.Event,
                  where: str = 'the target') -> str | None:
        """
        Return None once ``transport`` brought a valid measurement packet, else why not.

        Sends the safe value, enable 0, every WAKE_PERIOD meanwhile, so that a target that
        waits for its peer starts. ``stop_requested`` (threading.Event) cuts the wait short;
        ``where`` names the target in the reason.
        """
        deadline = self.clock() + timeout
        refused: dict[str, int] = {}
        version = None
        while True:
            left = deadline - self.clock()
            if left <= 0.0:
                break
            if stop_requested.is_set():   # Ctrl-C: no waiting out the timeout
                return 'interrupted (Ctrl-C or SIGTERM): the node stops'
            transport.send(self.core.command_packet(self.safe_command, False))
            got = transport.receive(min(WAKE_PERIOD, left))
            if got is None:
                continue
            try:
                packet = self.core.decode(got[0])
            except protocol.ProtocolError as error:
                refused[error.reason] = refused.get(error.reason, 0) + 1
                if error.reason == protocol.WRONG_VERSION and len(got[0]) >= 6:
                    version = int.from_bytes(bytes(got[0][4:6]), 'little')
                continue
            # Arming judges the target's flags: those of this first packet until more come.
            self._status(packet.status)
            return None
        if version is not None:
            return f'protocol version {version} from {where}, expected {protocol.VERSION}'
        if refused:
            reasons = ', '.join(f'{reason} {count}' for reason, count in sorted(refused.items()))
            return f'no valid measurement from {where} within {timeout:g} s ({reasons})'
        # Only UdpTransport counts ``foreign``; another Transport has no such count.
        others = getattr(transport, 'foreign', 0)
        foreign = f' ({others} from other hosts)' if others else ''
        return f'no answer from {where} within {timeout:g} s{foreign}'

    def start(self, transport: Transport) -> None:
        """Take ``transport`` (handshake done): disarmed, the stream starts over."""
        with self.lock:
            self.core.reset()
            self.responder.clear()
            self.active = False
            self.transport = transport
            self.last_packet_at = self.clock()

    def arm(self, device_timeout: float) -> str | None:
        """Arm: the run starts at sample 0; return None, or why not (one line)."""
        with self.lock:
            if self.supervisor.latched_cause is not None:
                return (f'the e-stop is latched ({self.supervisor.latched_cause}); call the '
                        'reset service first')
            faults = protocol.status_names(self.device_status & protocol.FAULTS)
            if faults:
                # Disarmed, the bridge answers with enable 0, which acknowledges a tripped
                # watchdog: the target reports clean a sample later, then arming succeeds.
                return f'the target reports {", ".join(faults)}; not armed'
            silent = self.clock() - (self.last_packet_at or 0.0)
            if silent > device_timeout:
                return f'no measurement from the target for {silent:.3f} s'
            self.core.start_run()
            self.responder.clear()
            self.supervisor.arm(0)
            self.active = True
            return None

    def disarm(self) -> bool:
        """Answer the newest sample with the safe value now, enable 0; return if sent."""
        with self.lock:
            self.active = False
            answers = self.responder.clear() or self.core.last
            sent = self.transport is not None
            if sent:
                self.transport.send(  # type: ignore[union-attr]  # sent: it is not None
                    self.core.command_packet(self.supervisor.safe(), False, answers))
            self._clear_trips()
            return sent

    def close(self) -> bool:
        """Disarm and close the transport; return whether one was open."""
        self.disarm()
        with self.lock:
            transport, self.transport = self.transport, None
        if transport is None:
            return False
        transport.close()
        return True

    def silent_for(self) -> float | None:
        """Return how long [s] the target has been silent (None before its first packet)."""
        since = self.last_packet_at
        return None if since is None else self.clock() - since

    # -- the target's datagrams ---------------------------------------------------------------

    def take_batch(self, datagrams: Iterable[bytes], now_ns: int,
                   arrived_ns: int | None = None) -> str:
        """
        Take the datagrams queued at one wake-up: publish every sample, answer the newest.

        The answer goes out before the backlog is published: the safe value when disarmed,
        the held command when armed and the controller's command for the previous newest
        sample did not come (Responder). Returns NOTHING, PUBLISHED or FINISHED (the run
        reached ``run_samples``: its samples up to there published, then disarmed).
        """
        with self.lock:
            if self.finished:
                return NOTHING
            batch = self.core.take_queued(datagrams, now_ns)
            for error in batch.errors:
                self.listener.datagram_dropped(error.reason, str(error))
            newest = batch.newest
            if newest is None:
                return NOTHING
            self.last_packet_at = self.clock()
            for sample in batch.samples:
                if sample.restarted:
                    self.listener.target_restarted(sample,
                                                   self.core.drops.get(protocol.REPLAYED, 0))
                if sample.status != self.device_status:
                    self._status(sample.status)
            if self.active and 0 < self.run_samples <= newest.sample:
                for sample in batch.samples:
                    if sample.sample >= self.run_samples:
                        break
                    self.listener.publish_sample(sample)
                self.finished = True
                self.disarm()
                return FINISHED
            if not self.active:
                self._send_safe(newest)
            elif self.responder.arrived(newest):
                self._answer(newest)   # its command did not come in time: the held one
            for sample in batch.samples:
                self.listener.publish_sample(sample)
            if arrived_ns is not None:
                self._keep('measurement', time.monotonic_ns() - arrived_ns)
            return PUBLISHED

    # -- the controller's commands, the e-stop ------------------------------------------------

    def command(self, sample: int, value: float,
                arrived_ns: int | None = None) -> tuple[str, str] | None:
        """
        Take the controller's valve command ``value`` [V] for ``sample``; return a refusal.

        ``sample`` < 0 is a controller's watchdog command (the safe value, no fresh
        command). Returns None, or ``(reason, text)`` when it is dropped: a label older
        than the command timeout or ahead of the present sample (STALE_LABEL), or a value
        that is not finite. The pending sample is answered when the command answers it.
        """
        with self.lock:
            present = self.core.sample or 0
            if sample >= 0 and not gate.command_label_fresh(
                    sample, present, self.supervisor.settings.command_timeout_samples):
                return STALE_LABEL, (f'valve command of sample {sample} at sample {present}: '
                                     'older than the command timeout or ahead of the present '
                                     'sample')
            if sample < 0:
                self.supervisor.watchdog_command()
            elif not self.supervisor.command(float(value), present):
                return None   # not finite: the wire refuses those before it comes here
            if not self.active or self.transport is None:
                return None
            answers = self.responder.commanded(sample)
            if answers is not None:
                self._answer(answers)
                if arrived_ns is not None:
                    self._keep('command', time.monotonic_ns() - arrived_ns)
            return None

    def estop(self, cause: str) -> bool:
        """Latch the e-stop (the pending sample is answered disarmed); False if it was."""
        with self.lock:
            latched = self.supervisor.estop(cause)
            pending = self.responder.clear()
            if pending is not None and self.active and self.transport is not None:
                self._answer(pending)
            if latched:
                self.trips = self.trips | {safety.ESTOP}
            return latched

    def reset(self) -> bool:
        """Release the e-stop latch; return whether it was latched."""
        with self.lock:
            released = self.supervisor.reset()
            self.trips = self.trips - {safety.ESTOP}
            return released

    # -- what goes out ------------------------------------------------------------------------

    def _send_safe(self, sample: bridge.Sample) -> None:
        voltage = self.supervisor.safe()
        self.transport.send(  # type: ignore[union-attr]  # a batch comes after start
            self.core.command_packet(voltage, False, sample))
        self.listener.publish_record(sample, voltage, voltage, False, 0)

    def _answer(self, sample: bridge.Sample) -> None:
        """
        Answer ``sample`` with the supervised command (armed).

        A latched e-stop disarms the valve too (enable 0): the target holds its safe value
        whatever the voltage, and re-arms only when reset lets enable 1 through.
        """
        decision = self.supervisor.step(sample.sample, sample.measurement)
        enabled = self.supervisor.latched_cause is None
        self.transport.send(  # type: ignore[union-attr]  # armed: started
            self.core.command_packet(decision.voltage, enabled, sample))
        self.answered += 1
        self.listener.publish_record(sample, decision.voltage, decision.requested, enabled,
                                     decision.mask)
        names = frozenset(trip.name for trip in decision.trips)
        if names != self.trips or decision.trips:
            started, cleared = names - self.trips, self.trips - names
            self.trips = names
            self.listener.trips_changed(decision.trips, started, cleared)

    def _clear_trips(self) -> None:
        """Forget the trips (disarmed), but the latched e-stop's."""
        kept = frozenset(name for name in self.trips if name == safety.ESTOP)
        cleared, self.trips = self.trips - kept, kept
        if cleared:
            self.listener.trips_changed((), frozenset(), cleared)

    def _status(self, status: int) -> None:
        self.device_status = status
        self.listener.device_status_changed(status)

    def _keep(self, path: str, nanoseconds: int) -> None:
        kept = self.latency_ns[path]
        if len(kept) < LATENCY_LIMIT:
            kept.append(nanoseconds)

    # -- figures ------------------------------------------------------------------------------

    def stream_text(self) -> str:
        """Return the measurements taken, skipped and answered late, as one phrase."""
        return (f'{self.core.samples} measurements taken, {self.core.skipped} skipped (a newer '
                f'one was queued behind them), {self.responder.late} answered late with the '
                'held command')

    def latency_text(self) -> str:
        """Return the added latencies as ``path p50/p99 [ms]`` text (empty before any)."""
        parts: list[str] = []
        for path, kept in self.latency_ns.items():
            if kept:
                p50, p99 = np.percentile(np.asarray(kept) / 1e6, [50, 99])
                parts.append(f'{path} in to out p50 {p50:.3f} ms, p99 {p99:.3f} ms')
        return '; '.join(parts)

    def figures(self) -> dict[str, Any]:
        """Return the stream's and the supervisor's figures ``{name: value}``."""
        core, supervisor = self.core, self.supervisor
        values = {'sample': core.sample, 'samples': core.samples, 'packets_lost': core.lost,
                  'sequence_gaps': core.gaps, 'device_restarts': core.restarts,
                  'commands_sent_active': self.answered,
                  'measurements_skipped': core.skipped, 'late_answers': self.responder.late,
                  'valve_commands_received': supervisor.commands,
                  'watchdog_commands': supervisor.watchdog_commands,
                  'device_status': ', '.join(protocol.status_names(self.device_status)) or
                  'none'}
        values.update({f'trips {name}': count
                       for name, count in sorted(supervisor.onsets.items())})
        if self.latency_text():
            values['added latency'] = self.latency_text()
        return values
