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
The rig's realtime target, emulated: the core plant behind the bench protocol, no ROS.

RigEmulator is pure numerics and bookkeeping: bytes in (``on_command``), bytes out
(``sample``), times passed in by the caller; the wall-clock loop and the sockets are
``bench.target``'s. It plays what the test bench of Guo et al. (Section 5) has between the
cylinder and the network:

- the plant of the core (``core.plant.step``) with the parameters of plant_sim's section,
  so the bench plays the same cylinder and load as plant_sim, with the 2nd-order servo
  valve on by default (``emulator.valve_dynamics``);
- a bipolar D/A of ``emulator.dac_bits`` over +-10 V for the valve voltage (two's
  complement: 0 counts is exactly 0 V);
- transducers with Gaussian noise into a unipolar A/D of ``emulator.adc_bits`` per channel
  (position over [position_min, position_max], pressures over [0, pressure_full_scale]);
- its own safety controller (docs/BENCH_PROTOCOL.md, "Safety controller"):

  * the valve follows the commands only once armed: a valid command with enable 0, then
    one with enable 1. Enable 0 holds the valve at 0 V and disarms;
  * watchdog: no valid command for ``emulator.watchdog_time`` (counted in measurements
    sent: the target's sample clock) disarms, sends the valve to
    0 V and latches STATUS_WATCHDOG_TRIPPED; a valid enable-0 command acknowledges it (the
    flag clears) and the following enable 1 arms again. A stream that resumes with enable
    1 does not drive the valve: the bridge must have seen the trip. A trip ends the command
    session: the next one starts at any sequence (a restarted bridge), with a command that
    answers a recent measurement (an old packet replayed does not);
  * pressure limit: a measured P1, P2 or Ps above ``emulator.pressure_max`` does the same
    with STATUS_PRESSURE_LIMIT (acknowledged only once every pressure is below again);
  * stroke limits: while the measured position lies outside [stroke_margin_low, stroke -
    stroke_margin_high], STATUS_STROKE_LIMIT is set and only a voltage that drives the rod
    back inward reaches the valve (>= 0 V extends, at the retracted end; <= 0 V at the
    extended end); an outward one is replaced by 0 V. Not latched: driving out of a limit
    needs no re-arm, and driving further in is impossible;
  * STATUS_SENSOR_FAULT while a channel reads at the end of its converter's range.

Sample k (``sample(now_ns)``): the voltage of the newest command, through the safety
controller and the D/A, is held over the interval ending now (the zero-order hold of the
paper's loop, as plant_sim's realtime mode holds it), the plant advances by one sample,
the transducers are read and the packet of sample k goes out. Sample 0 is the initial state.
With ``computation_delay_samples`` 1 (a plant profile's, ``rig``) the command newest at the
previous sample acts instead (``plant.hold_command``, as plant_sim applies it): a target
whose D/A is written at the sample instants.

Its own deadlines (``OwnTiming``): the caller's loop says when each measurement went out
(``note_sent``). A measurement sent more than ``LATE_FRACTION`` of a sample after its
deadline, and every whole sample skipped by an overrun, is a sample at which the emulator
itself was late: the bridge lost that part of its time through no fault of its own. They
are counted apart from the deadline misses (the bridge's, as the target sees them), and a
run where the emulator was late itself in more than ``OWN_LATE_BOUND`` (0.1 %) of its armed
samples is not valid (``validity``): its figures judge the host, not the loop.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from edob_hydraulics.bench import protocol
from edob_hydraulics.core import plant
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.errors import EdobError
import numpy as np
import numpy.typing as npt

SECTION = 'bench_emulator'
# The A/D channels in packet order, with the noise parameter of each.
NOISE_KEYS = tuple(f'emulator.noise_std.{channel}' for channel in protocol.CHANNELS)
DROP_REASONS = (protocol.WRONG_SIZE, protocol.WRONG_MAGIC, protocol.WRONG_VERSION,
                protocol.BAD_CRC, protocol.BAD_VOLTAGE, protocol.REPLAYED, 'foreign')
_NS = 1_000_000_000
ROUND_TRIP_LIMIT = 3_600_000   # round trips kept: an hour at 1 kHz
# A measurement sent more than half a sample after its deadline left the bridge less than
# half its sample to answer: the emulator's lateness, not the bridge's.
LATE_FRACTION = 0.5
OWN_LATE_BOUND = 0.001   # late itself in more than 0.1 % of the armed samples: not valid


class EmulatorError(EdobError, RuntimeError):
    """The emulated plant cannot go on (its state is no longer finite); one line."""


def dac_scale(bits: int) -> protocol.ChannelScale:
    """Return the ChannelScale of a bipolar two's-complement D/A over +-MAX_VOLTAGE."""
    half = 1 << (bits - 1)
    return protocol.ChannelScale(scale=protocol.MAX_VOLTAGE / half, offset=0.0,
                                 low=-half, high=half - 1)


def channel_scales(values: Mapping[str, Any]) -> tuple[protocol.ChannelScale, ...]:
    """
    Return the ChannelScale of each A/D channel (protocol.CHANNELS order) of ``values``.

    The bridge needs the same scales to turn the counts back into SI units.
    """
    bits = values['emulator.adc_bits']
    pressure = protocol.full_scale(0.0, values['emulator.pressure_full_scale'], bits)
    position = protocol.full_scale(values['emulator.position_min'],
                                   values['emulator.position_max'], bits)
    return (position, pressure, pressure, pressure)


@dataclasses.dataclass(frozen=True)
class EmulatorSettings:
    """
    The target's converters, transducer noise and safety controller.

    Attributes
    ----------
    sample_time : float
        [s] of the target's loop.
    watchdog_time : float
        [s] without a valid command before the watchdog trips.
    stroke_low, stroke_high : float
        [m] the stroke limits (the safe range of the measured position).
    pressure_max : float
        [Pa] limit of every measured pressure.
    channel_scales : tuple of ChannelScale
        The A/D of each channel, protocol.CHANNELS order.
    dac : ChannelScale
        The valve D/A.
    noise_std : tuple of float
        Transducer noise standard deviation per channel, SI units.
    noise_seed : int
        Seed of the noise generator.
    initial_position : float
        [m] the rod at rest at sample 0.

    """

    sample_time: float
    watchdog_time: float
    stroke_low: float
    stroke_high: float
    pressure_max: float
    channel_scales: tuple[protocol.ChannelScale, ...]
    dac: protocol.ChannelScale
    noise_std: tuple[float, ...]
    noise_seed: int
    initial_position: float


def emulator_settings(values: Mapping[str, Any]) -> EmulatorSettings:
    """
    Return the EmulatorSettings of validated flat parameters (config.load_parameters).

    Raises
    ------
    ParameterError
        Parameters valid alone but not together (stroke limits that leave no stroke, an
        empty position range, a watchdog shorter than two samples).

    """
    stroke = values['cylinder.stroke']
    low = values['emulator.stroke_margin_low']
    high = stroke - values['emulator.stroke_margin_high']
    if not low < high:
        raise ParameterError(f'emulator.stroke_margin_low + emulator.stroke_margin_high '
                             f'({low + values["emulator.stroke_margin_high"]:g} m) must be '
                             f'below cylinder.stroke ({stroke:g} m)')
    if not values['emulator.position_min'] < values['emulator.position_max']:
        raise ParameterError('emulator.position_min must be below emulator.position_max')
    if values['emulator.watchdog_time'] < 2.0 * values['sample_time']:
        raise ParameterError(f'emulator.watchdog_time ({values["emulator.watchdog_time"]:g} s) '
                             f'must be at least two samples ({2.0 * values["sample_time"]:g} s)')
    return EmulatorSettings(
        sample_time=values['sample_time'], watchdog_time=values['emulator.watchdog_time'],
        stroke_low=low, stroke_high=high, pressure_max=values['emulator.pressure_max'],
        channel_scales=channel_scales(values), dac=dac_scale(values['emulator.dac_bits']),
        noise_std=tuple(values[key] for key in NOISE_KEYS),
        noise_seed=values['emulator.noise_seed'],
        initial_position=values['initial_position'])


def rig_plant_params(values: Mapping[str, Any],
                     profile_valve: bool = False) -> plant.PlantParams:
    """
    Return the core's PlantParams for the bench: plant_sim's physics, the bench's valve.

    The core's own sensor models and D/A are off: the emulator reads the true state through
    its own transducers and A/D (counts, not SI values) and drives the valve through its own
    D/A, so nothing is quantised twice. The valve dynamics are ``emulator.valve_dynamics``'s;
    with ``profile_valve`` (a plant profile played, ``bench_emulator --profile``) those of
    the profile's plant (``valve_dynamics.enabled``), so that the bench and
    ``edob-sim run --profile`` have the same valve.
    """
    valve = values['valve_dynamics.enabled' if profile_valve else 'emulator.valve_dynamics']
    return plant.plant_params(values)._replace(
        valve_dynamics=valve, quantisation=False, noise=False, velocity_from_difference=False,
        dac_quantisation=False)


@dataclasses.dataclass
class OwnTiming:
    """
    The target's own deadlines: the samples at which the emulator itself was late.

    A sample is late when its measurement went out more than ``tolerance_ns`` after its
    deadline; each whole sample an overrun skipped is late as well (it never went out), and
    the sample taken after them is judged on its own deadline.
    Counted over every sample due, and over those due while the valve was armed (the run
    the loop is judged on).

    Attributes
    ----------
    tolerance_ns : int
        [ns] after its deadline a measurement still counts as on time.
    samples, late : int
        Samples due (sent and skipped) and, of them, late.
    armed_samples, armed_late : int
        The same while the valve was armed.
    overruns : int
        Samples taken a whole period or more late (each skipped some).
    max_lateness_ns : int
        [ns] the latest a measurement went out after its deadline.

    """

    tolerance_ns: int
    samples: int = 0
    late: int = 0
    armed_samples: int = 0
    armed_late: int = 0
    overruns: int = 0
    max_lateness_ns: int = 0

    def note(self, lateness_ns: int, skipped: int, armed: bool) -> bool:
        """
        Count one measurement sent ``lateness_ns`` after its deadline; return whether late.

        ``skipped``: the whole samples before it that an overrun skipped (late, unsent);
        ``armed``: whether the valve was armed over the interval it samples.
        """
        late = lateness_ns > self.tolerance_ns
        due = 1 + skipped
        count = skipped + (1 if late else 0)
        self.samples += due
        self.late += count
        if armed:
            self.armed_samples += due
            self.armed_late += count
        self.overruns += skipped > 0
        self.max_lateness_ns = max(self.max_lateness_ns, lateness_ns)
        return late

    def judged(self) -> tuple[int, int, bool]:
        """Return ``(late, due, armed)``: the armed samples' figures, all samples' if none."""
        if self.armed_samples:
            return self.armed_late, self.armed_samples, True
        return self.late, self.samples, False

    def validity(self, bound: float = OWN_LATE_BOUND) -> tuple[bool, str]:
        """
        Return ``(valid, why)``: whether the emulator was late itself in at most ``bound``.

        Judged over the armed samples, over every sample where none was armed.
        """
        late, due, armed = self.judged()
        fraction = late / due if due else 0.0
        which = 'armed samples' if armed else 'samples, none armed'
        figure = f'{late} of {due} {which} ({fraction * 100:.3f} %'
        if fraction > bound:
            return False, (f'the emulator itself was late in {figure}, more than '
                           f'{bound * 100:g} %): its figures judge the host, not the loop')
        return True, f'the emulator itself was late in {figure}, at most {bound * 100:g} %)'


class RigEmulator:
    """
    The rig's realtime target (module docstring): commands in, measurement packets out.

    Parameters
    ----------
    plant_params : core.plant.PlantParams
        The plant (``rig_plant_params``).
    settings : EmulatorSettings
        Converters, noise and safety controller (``emulator_settings``).

    Attributes
    ----------
    state : numpy.ndarray
        The true plant state (core.plant layout).
    applied_voltage : float
        [V] the D/A output held over the last sample.
    status : int
        The status flags of the last measurement packet.
    sequence : int
        The sequence of the last measurement packet (before any: -1).
    counters : dict
        ``samples``, ``commands_ok``, ``dropped`` ({reason: count}, every reason of
        DROP_REASONS), ``lost_commands`` and ``command_gaps`` (sequence gaps of the command
        stream), ``watchdog_trips`` (``watchdog_trips_armed``: of them, while the valve was
        armed), ``pressure_trips``, ``skipped_samples``, and while armed ``answered`` and
        ``deadline_misses`` (the previous measurement answered, or not, before the next
        sample; ``deadline_misses_own_late``: of them, of a measurement the emulator itself
        sent late).
    round_trips_ns : list of int
        [ns] while armed, each measurement's time to its first answer (the whole loop:
        bridge, ROS, controller and back), from when it went out (``note_sent``).
    timing : OwnTiming
        The emulator's own deadlines, as the caller's loop reports them (``note_sent``).

    """

    def __init__(self, plant_params: plant.PlantParams, settings: EmulatorSettings) -> None:
        self.params = plant_params
        self.settings = settings
        self.state: npt.NDArray[np.float64]
        self.state = plant.initial_state(plant_params, settings.initial_position)
        self.applied_voltage = 0.0
        self.status = 0
        self.sequence = -1
        self.counters: dict[str, Any]   # counts, and 'dropped': {reason: count}
        self.counters = {'samples': 0, 'commands_ok': 0,
                         'dropped': dict.fromkeys(DROP_REASONS, 0),
                         'lost_commands': 0, 'command_gaps': 0, 'watchdog_trips': 0,
                         'watchdog_trips_armed': 0, 'pressure_trips': 0,
                         'skipped_samples': 0, 'answered': 0, 'deadline_misses': 0,
                         'deadline_misses_own_late': 0}
        self.timing = OwnTiming(tolerance_ns=int(LATE_FRACTION * sample_period_ns(settings)))
        # [ns] measurement sent to its answer taken, while armed: the loop's round trip.
        self.round_trips_ns: list[int] = []
        # Armed commands: how many samples older than the newest measurement sent is the one
        # each answers (0: the newest, which is what the bridge answers when it keeps up).
        self.answered_ages: list[int] = []
        self._sent_ns: int | None = None   # when the last measurement went out (or was made)
        self._answered = -1           # the newest measurement sequence a command answered
        self._rng = np.random.default_rng(settings.noise_seed)
        self._commands = protocol.SequenceTracker()
        self._command: protocol.Command | None = None   # the newest valid Command
        self._command_ns: int | None = None   # when it came
        self._started_ns: int | None = None   # sample 0: the watchdog counts from here before any
        self._sent_since_command = 0  # measurements sent since the last valid command
        self._watchdog_samples = max(1, int(round(settings.watchdog_time / settings.sample_time)))
        self._armable = False         # a valid enable 0 came since the last fault
        self._enabled = False
        self._latched = 0             # STATUS_WATCHDOG_TRIPPED | STATUS_PRESSURE_LIMIT
        self._estop = False
        self._over_pressure = False
        self._stroke = 0              # -1 below the low limit, +1 beyond the high one
        self._armed_sample = False    # the valve was armed over the interval just sampled
        self._sent_late = False       # the last measurement went out late (note_sent)
        self._held = np.zeros(1)      # the previous command, for computation_delay_samples
        plant.step(self.state.copy(), 0.0, plant_params)   # compile now, not at sample 1
        if plant_params.computation_delay_samples:
            plant.hold_command(self._held.copy(), 0.0, plant_params)

    @classmethod
    def from_values(cls, values: Mapping[str, Any], profile_valve: bool = False) -> RigEmulator:
        """
        Return the emulator of validated flat parameters (config.load_parameters).

        ``profile_valve``: the valve dynamics of the plant profile played
        (``rig_plant_params``).
        """
        return cls(rig_plant_params(values, profile_valve), emulator_settings(values))

    # -- commands -------------------------------------------------------------------------

    def on_command(self, data: bytes, now_ns: int) -> protocol.Command | None:
        """
        Take a command datagram that came at ``now_ns``; return its Command, or None.

        A datagram that is not a valid command, or whose sequence is not newer than the
        last one taken, is dropped and counted by reason (``counters['dropped']``). The
        first command of a session (at power-up, after a watchdog trip) must answer one of
        the measurements of the last watchdog time; an older one counts as replayed.
        """
        try:
            command = protocol.decode_command(data)
            if self._commands.last is None and not self._recent(command.measurement_echo):
                # A session starts only with an answer to a recent measurement: an old
                # packet replayed after a trip (which ends the session) cannot start one.
                raise protocol.ProtocolError(protocol.REPLAYED, 'answers no recent sample')
            self._commands.take(command.sequence)
        except protocol.ProtocolError as error:
            self.counters['dropped'][error.reason] += 1
            return None
        self.counters['commands_ok'] += 1
        self.counters['lost_commands'] = self._commands.lost
        self.counters['command_gaps'] = self._commands.gaps
        self._command = command
        self._command_ns = now_ns
        self._sent_since_command = 0
        if (command.measurement_echo == self.sequence and self._answered != self.sequence
                and self._enabled and len(self.round_trips_ns) < ROUND_TRIP_LIMIT):
            self.round_trips_ns.append(now_ns - self._sent_ns)  # type: ignore[operator]  # sent
        if self._enabled and command.enable and len(self.answered_ages) < ROUND_TRIP_LIMIT:
            self.answered_ages.append(protocol.sequence_ahead(self.sequence,
                                                              command.measurement_echo))
        if command.measurement_echo == self.sequence:
            self._answered = self.sequence
        if not command.enable:
            self._enabled = False
            if not self._over_pressure:
                self._latched &= ~protocol.STATUS_PRESSURE_LIMIT
            self._latched &= ~protocol.STATUS_WATCHDOG_TRIPPED   # the bridge saw it
            self._armable = not self._latched and not self._estop
        elif self._armable:
            self._enabled = True
        return command

    def _recent(self, measurement_echo: int) -> bool:
        """Return whether ``measurement_echo`` names a measurement of the watchdog time."""
        if self.sequence < 0:
            return False
        age = protocol.sequence_ahead(self.sequence, measurement_echo)
        return 0 <= age <= self.settings.watchdog_time / self.settings.sample_time

    def count_foreign(self, count: int = 1) -> None:
        """Count datagrams from a sender other than the bridge (the transport drops them)."""
        self.counters['dropped']['foreign'] += count

    def press_estop(self) -> None:
        """Press the emergency stop: valve at 0 V, disarmed, STATUS_ESTOP until released."""
        self._estop = True
        self._disarm()

    def release_estop(self) -> None:
        """Release the emergency stop; the bridge re-arms (enable 0, then 1)."""
        self._estop = False

    def _disarm(self) -> None:
        self._enabled = False
        self._armable = False

    def _trip(self, flag: int) -> None:
        if not self._latched & flag:
            key = 'watchdog_trips' if flag == protocol.STATUS_WATCHDOG_TRIPPED else \
                'pressure_trips'
            self.counters[key] += 1
            if key == 'watchdog_trips' and self._enabled:
                self.counters['watchdog_trips_armed'] += 1
        self._latched |= flag
        self._disarm()

    # -- one sample -----------------------------------------------------------------------

    def sample(self, now_ns: int, skipped: int = 0) -> bytes:
        """
        Advance the plant to ``now_ns`` and return the measurement packet of this sample.

        ``skipped``: whole samples the caller's loop missed since the last (an overrun);
        the plant advances through them under the held voltage and the sequence skips
        them, so the bridge sees the gap. The first call returns sample 0 (the initial
        state) and steps nothing.
        """
        if self._started_ns is None:
            self._started_ns = now_ns
            steps = 0
        else:
            steps = 1 + skipped
            self.counters['skipped_samples'] += skipped
        self._check_watchdog(now_ns)
        self._armed_sample = bool(steps and self._enabled)
        if self._armed_sample:
            # Armed, the previous measurement had to be answered before this sample.
            key = 'answered' if self._answered == self.sequence else 'deadline_misses'
            self.counters[key] += 1
            if key == 'deadline_misses' and self._sent_late:
                self.counters['deadline_misses_own_late'] += 1
        self._sent_late = False
        self.applied_voltage = self._valve_voltage()
        for _ in range(steps):
            plant.step(self.state, self.applied_voltage, self.params)
        if not np.all(np.isfinite(self.state)):
            raise EmulatorError(f'the plant state is no longer finite at sample '
                                f'{self.sequence + steps}')
        self.sequence += max(steps, 1)
        self.counters['samples'] += 1
        counts = self._read_transducers()
        self.status = self._status(counts)
        echo = self._command.sequence if self._command is not None else 0
        self._sent_ns = now_ns
        self._sent_since_command += 1
        return protocol.encode_measurement(self.sequence, now_ns, self.status, echo, counts)

    def note_sent(self, sent_ns: int, lateness_ns: int, skipped: int = 0) -> None:
        """
        Say when the last ``sample``'s measurement went out, ``lateness_ns`` after its deadline.

        ``skipped`` as given to ``sample``. The round trip of this measurement counts from
        ``sent_ns``, and its lateness goes to ``timing``: the emulator's own deadlines.
        """
        self._sent_ns = sent_ns
        self._sent_late = self.timing.note(lateness_ns, skipped, self._armed_sample)

    def _check_watchdog(self, now_ns: int) -> None:
        # Counted in measurements sent, the target's sample clock: a bridge can answer only
        # what it was sent, so an emulator that a busy host delays (a real target is not)
        # does not take its own lateness for a silent bridge.
        if self._sent_since_command >= self._watchdog_samples:
            if not self._latched & protocol.STATUS_WATCHDOG_TRIPPED:
                self._commands.reset()   # the session is over: a new one may start anew
            self._trip(protocol.STATUS_WATCHDOG_TRIPPED)

    def _valve_voltage(self) -> float:
        """Return the D/A output: the command through the safety controller."""
        voltage = self._command.voltage if self._command is not None else 0.0
        if self.params.computation_delay_samples:
            # The command newest at the last sample acts now; the safety controller at once.
            voltage = plant.hold_command(self._held, voltage, self.params)
        if not self._enabled or self._command is None:
            return 0.0
        if self._stroke * voltage > 0.0:   # outward beyond a stroke limit
            voltage = 0.0
        dac = self.settings.dac
        return dac.to_si(dac.to_counts(voltage))

    def _read_transducers(self) -> list[int]:
        """Return the A/D counts of the state (noise, then the converter)."""
        values = (self.state[plant.ROD_POSITION], self.state[plant.PISTON_PRESSURE],
                  self.state[plant.ROD_PRESSURE], self.params.supply_pressure)
        counts = []
        for value, scale, std in zip(values, self.settings.channel_scales,
                                     self.settings.noise_std):
            if std > 0.0:
                value += std * self._rng.standard_normal()
            counts.append(scale.to_counts(value))
        return counts

    def _status(self, counts: list[int]) -> int:
        """Return the status flags of the counts just read; trip on a pressure limit."""
        scales = self.settings.channel_scales
        position = scales[0].to_si(counts[0])
        self._stroke = (-1 if position < self.settings.stroke_low
                        else 1 if position > self.settings.stroke_high else 0)
        self._over_pressure = any(scale.to_si(count) > self.settings.pressure_max
                                  for scale, count in zip(scales[1:], counts[1:]))
        if self._over_pressure:
            self._trip(protocol.STATUS_PRESSURE_LIMIT)
        status = self._latched
        if self._enabled:
            status |= protocol.STATUS_VALVE_ENABLED
        if self._stroke:
            status |= protocol.STATUS_STROKE_LIMIT
        if self._estop:
            status |= protocol.STATUS_ESTOP
        if any(count in (scale.low, scale.high) for scale, count in zip(scales, counts)):
            status |= protocol.STATUS_SENSOR_FAULT
        return status

    # -- reporting ------------------------------------------------------------------------

    @property
    def enabled(self) -> bool:
        """Return whether the valve follows the commands (armed, no fault)."""
        return self._enabled

    def validity(self) -> tuple[bool, str]:
        """Return ``(valid, why)``: whether the emulator kept its own deadlines (OwnTiming)."""
        return self.timing.validity()

    def figures(self) -> dict[str, Any]:
        """
        Return the run's figures as plain JSON values, SI units (``--summary-file``).

        The keys: ``samples`` (measurements sent), ``armed_samples``, ``answered``,
        ``deadline_misses`` and ``deadline_miss_fraction`` (of the armed samples; None with
        none), ``deadline_misses_own_late``, ``own_late_samples`` of ``own_late_of``
        (``own_late_fraction``, judged over the armed samples, all where none was armed;
        ``own_late_over``: which), ``own_late_bound``, ``own_late_tolerance_s``,
        ``own_late_samples_all`` of ``samples_due_all``, ``max_own_lateness_s``,
        ``overruns``, ``skipped_samples``, ``watchdog_trips``, ``watchdog_trips_armed``,
        ``pressure_trips``, ``commands_ok``, ``lost_commands``, ``dropped`` (by reason),
        ``round_trip_p50_s``, ``round_trip_p99_s``, ``round_trip_max_s`` (None without
        one), ``answered_age_p50``, ``answered_age_p99``, ``answered_age_max`` (samples
        between the newest measurement sent and the one each armed command answered),
        ``armed_at_end``, ``flags_at_end``, ``valid`` and ``why``.
        """
        counters = self.counters
        timing = self.timing
        armed = counters['answered'] + counters['deadline_misses']
        late, due, judged_armed = timing.judged()
        valid, why = self.validity()
        result = {
            'samples': counters['samples'],
            'armed_samples': armed,
            'answered': counters['answered'],
            'deadline_misses': counters['deadline_misses'],
            'deadline_miss_fraction': counters['deadline_misses'] / armed if armed else None,
            'deadline_misses_own_late': counters['deadline_misses_own_late'],
            'own_late_samples': late,
            'own_late_of': due,
            'own_late_over': 'armed samples' if judged_armed else 'all samples',
            'own_late_fraction': late / due if due else 0.0,
            'own_late_bound': OWN_LATE_BOUND,
            'own_late_tolerance_s': timing.tolerance_ns / _NS,
            'own_late_samples_all': timing.late,
            'samples_due_all': timing.samples,
            'max_own_lateness_s': timing.max_lateness_ns / _NS,
            'overruns': timing.overruns,
            'skipped_samples': counters['skipped_samples'],
            'watchdog_trips': counters['watchdog_trips'],
            'watchdog_trips_armed': counters['watchdog_trips_armed'],
            'pressure_trips': counters['pressure_trips'],
            'commands_ok': counters['commands_ok'],
            'lost_commands': counters['lost_commands'],
            'dropped': dict(counters['dropped']),
            'armed_at_end': self._enabled,
            'flags_at_end': list(protocol.status_names(self.status)),
            'valid': valid,
            'why': why,
        }
        result.update(self._round_trip_figures())
        result.update(self._age_figures())
        return result

    def _age_figures(self) -> dict[str, Any]:
        """Return ``answered_age_p50/p99/max`` [samples] of the armed commands (None: none)."""
        keys = ('answered_age_p50', 'answered_age_p99', 'answered_age_max')
        if not self.answered_ages:
            return dict.fromkeys(keys)
        ages = np.asarray(self.answered_ages, dtype=float)
        return dict(zip(keys, (float(np.percentile(ages, 50)), float(np.percentile(ages, 99)),
                               float(ages.max()))))

    def summary(self) -> str:
        """Return the counters in one line."""
        counters = self.counters
        dropped = ', '.join(f'{reason} {count}' for reason, count in counters['dropped'].items())
        late, due, armed = self.timing.judged()
        return (f'{counters["samples"]} samples, {counters["commands_ok"]} commands ok, '
                f'dropped: {dropped}, lost commands {counters["lost_commands"]}, '
                f'watchdog trips {counters["watchdog_trips"]} '
                f'({counters["watchdog_trips_armed"]} while armed), pressure trips '
                f'{counters["pressure_trips"]}, skipped samples {counters["skipped_samples"]}, '
                f'deadline misses {counters["deadline_misses"]} of '
                f'{counters["answered"] + counters["deadline_misses"]} armed samples'
                f'{self._round_trip_text()}, late itself {late} of {due} '
                f'{"armed " if armed else ""}samples (apart from the deadline misses), '
                f'at the end: valve {"armed" if self._enabled else "disarmed"} at '
                f'{self.applied_voltage:g} V, '
                f'flags {", ".join(protocol.status_names(self.status)) or "none"}')

    def _round_trip_figures(self) -> dict[str, Any]:
        if not self.round_trips_ns:
            return dict.fromkeys(('round_trip_p50_s', 'round_trip_p99_s', 'round_trip_max_s'))
        trips = np.asarray(self.round_trips_ns) / _NS
        p50, p99 = np.percentile(trips, [50, 99])
        return {'round_trip_p50_s': float(p50), 'round_trip_p99_s': float(p99),
                'round_trip_max_s': float(trips.max())}

    def _round_trip_text(self) -> str:
        if not self.round_trips_ns:
            return ''
        trips = self._round_trip_figures()
        return (f', round trip p50 {trips["round_trip_p50_s"] * 1e3:.3f} ms, p99 '
                f'{trips["round_trip_p99_s"] * 1e3:.3f} ms, max '
                f'{trips["round_trip_max_s"] * 1e3:.3f} ms')


def sample_period_ns(settings: EmulatorSettings) -> int:
    """Return the target's sample period [ns]."""
    return int(round(settings.sample_time * _NS))
