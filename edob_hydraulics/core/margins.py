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
Stability margins of a tuned loop: broken at the valve command, over the stroke.

A reviewer's question, answered numerically with the package's own compiled code:

- ``hydraulic_natural_frequency``: the cylinder's hydraulic natural frequency over the
  stroke, ``omega_h^2 = (A1^2 h1(x) + A2^2 h2(x)) / m`` with h1, h2 of eq. 9
  (``beta_e / V1(x)``, ``beta_e / V2(x)``, the chamber volumes of core.model); its minimum
  lies where ``V2 / V1 = (A2 / A1)^(3/2)`` (``natural_frequency_minimum``).
- ``loop_transfer``: the loop transfer ``L(jw) = -C / U`` at the valve command, estimated
  from a periodic multisine ``d`` added to the controller's output ``c`` (``u = c + d``):
  the standard break-the-loop method. ``C`` and ``U`` are the DFTs over whole periods of the
  excitation (synchronous average of the periods after a transient one), at its bins.
- ``margins_of``: from ``L`` the gain crossovers and phase margins, the phase crossovers
  and gain margin, the delay margin ``PM / w_c``, the -3 dB bandwidth of
  ``T = L / (1 + L)`` and the peak of ``|S| = |1 / (1 + L)|``.
- ``smallest_unstable_gain`` and ``smallest_unstable_delay``: the empirical check, by
  simulating the loop with its command multiplied by a gain, or delayed by whole samples
  more, until a pulse's response grows (``grows``).
- ``loop_margins``: all of it for a controller of the table at operating points across
  the stroke range its trajectory visits, with the worst case and the verdict
  (``admitted``: every point stable, the worst phase margin at least
  ADMITTED_PHASE_MARGIN_DEG).

The simulated loop (``_make_loops``) is the data flow of ``core.simulation`` sample for
sample (measure, observer output, law, observer update, ``plant.hold_command``,
``plant.step``) with three additions between the law and the plant: the command gain, the
additive injection and a delay line of whole samples. It calls the very functions the
simulator and the nodes call, so the valve dynamics, the D/A's saturation, the profile's
one-sample computation delay, the sampling and the velocity from the backward difference
are all inside ``L``. With gain 1, no injection and no added delay it reproduces
``simulation.simulate`` to the bit (test/test_margins.py).

Assumptions (docs/MARGINS.md):

- the plant is the profile's, noise-free (``ideal_values``): no measurement noise, no A/D
  or D/A quantisation, which would only blur a small-signal estimate; the true plant's
  mismatch (bulk modulus, flow gain, leakage), the valve dynamics, the delay, the velocity
  by backward difference and the load stay;
- the operating point at position x is the rod passing x at PASSING_SPEED (20 mm/s) on a
  ramp reference, not a hold: at rest the valve sits at its null, where its flow gain
  switches with the sign of u (g1, g2 of eq. 9 differ by 2.2 times at the rest
  pressures) and the friction's tanh band is a 2.5e6 N s/m damper; both make a hold
  anything but linear (measured: L scattered by tens of degrees from bin to bin). At
  20 mm/s the command is 0.28 V off the null, the friction saturated, and the damper's
  slope ``2 b x2`` a fraction of what the run has at its mid-stroke speed (79 mm/s);
- the estimate is taken less the same run without injection, so that the operating
  point's own slow drift along the ramp (36 mm over a run) is not read as response.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Mapping, Sequence

from edob_hydraulics.core import laws, observer, plant, simulation, trajectory
from edob_hydraulics.core.jit import jit_uncached
import numpy as np
import numpy.typing as npt

ADMITTED_PHASE_MARGIN_DEG = 30.0   # [deg] a tuning with a smaller one is not admitted
OPERATING_POINTS = 5               # spread over the visited stroke range
SETTLE_TIME = 0.3                  # [s] on the reference before anything is injected
PERIOD_TIME = 0.5                  # [s] of one excitation period: 2 Hz resolution
AVERAGED_PERIODS = 2               # periods averaged after one transient period
LOWEST_FREQUENCY = 2.0             # [Hz] of the excitation
HIGHEST_FRACTION = 0.9             # of the Nyquist frequency: highest excited frequency
COMPONENTS = 60                    # log-spaced excited bins (fewer where they coincide)
# [V] each: about 0.04 V peak, well inside the 0.28 V command of PASSING_SPEED.
COMPONENT_AMPLITUDE = 2.0e-3
PULSE_AMPLITUDE = 0.01             # [V] over one sample, the empirical check's perturbation
WATCH_TIME = 1.0                   # [s] after the pulse: the growth criterion's span
WINDOW_TIME = 0.1                  # [s] of the early and late windows of ``grows``
SATURATED = 0.999                  # of valve.max_command: the command at the limit
MAX_GAIN = 64.0                    # command gain searched up to (doubling, then bisection)
GAIN_TOLERANCE = 0.01              # relative width of the bisection's final bracket
MAX_ADDED_DELAY = 50               # [samples] added delay searched up to
HALF_POWER = 1.0 / math.sqrt(2.0)  # -3 dB
PASSING_SPEED = 0.02               # [m/s] of the rod through an operating point: u off null


# -- The hydraulic natural frequency -------------------------------------------------------

def hydraulic_natural_frequency(params: Any, position: float | npt.NDArray[np.float64]
                                ) -> float | npt.NDArray[np.float64]:
    """
    Return the hydraulic natural frequency omega_h [rad/s] at rod ``position`` [m].

    ``omega_h^2 = beta_e / m (A1^2 / V1(x) + A2^2 / V2(x))`` with ``V1 = V01 + A1 x`` and
    ``V2 = V02 - A2 x`` (eq. 9's h1, h2; the coefficient of x2 in actuator.force_drift over
    m): the locked-valve stiffness of the two oil columns on the moving mass.

    Parameters
    ----------
    params : NamedTuple
        Any tuple with ``bulk_modulus``, ``mass``, ``piston_area``, ``annulus_area``,
        ``dead_volume_piston``, ``dead_volume_rod`` and ``stroke`` (plant.PlantParams: the
        true plant, with the profile's bulk modulus).
    position : float or ndarray
        Rod position [m], kept within the stroke as chamber_stiffness does.

    """
    x = np.clip(np.asarray(position, dtype=float), 0.0, params.stroke)
    piston_volume = params.dead_volume_piston + params.piston_area * x
    rod_volume = params.dead_volume_rod - params.annulus_area * x
    stiffness = params.bulk_modulus * (params.piston_area ** 2 / piston_volume
                                       + params.annulus_area ** 2 / rod_volume)
    return np.sqrt(stiffness / params.mass)


def natural_frequency_minimum(params: Any) -> tuple[float, float]:
    """
    Return ``(x, omega_h)``: where [m] in the stroke omega_h is least, and that least [rad/s].

    ``d/dx (A1^2 / V1 + A2^2 / V2) = 0`` gives ``V2 / V1 = (A2 / A1)^(3/2)``, so
    ``x = (V02 - r V01) / (A2 + r A1)`` with ``r = (A2 / A1)^(3/2)``, kept within the stroke.
    """
    ratio = (params.annulus_area / params.piston_area) ** 1.5
    position = ((params.dead_volume_rod - ratio * params.dead_volume_piston)
                / (params.annulus_area + ratio * params.piston_area))
    position = min(max(position, 0.0), params.stroke)
    return position, float(hydraulic_natural_frequency(params, position))


# -- Excitation and the estimate of L ------------------------------------------------------

def excited_bins(period: int, sample_time: float, lowest: float = LOWEST_FREQUENCY,
                 highest: float | None = None,
                 count: int = COMPONENTS) -> npt.NDArray[np.int_]:
    """
    Return the DFT bins (integers, ascending, unique) of a log-spaced multisine.

    Bin b of a ``period``-sample window is ``b / (period sample_time)`` Hz; ``highest``
    defaults to HIGHEST_FRACTION of the Nyquist frequency.
    """
    resolution = 1.0 / (period * sample_time)
    highest = HIGHEST_FRACTION * 0.5 / sample_time if highest is None else highest
    low = max(1, int(round(lowest / resolution)))
    high = min(period // 2 - 1, int(round(highest / resolution)))
    return np.unique(np.round(np.geomspace(low, high, count)).astype(int))


def multisine(period: int, bins: npt.NDArray[np.int_] | Sequence[int],
              amplitude: float = COMPONENT_AMPLITUDE, periods: int = 1) -> npt.NDArray[np.float64]:
    """
    Return ``periods`` periods of ``sum amplitude cos(2 pi b k / period + phi_b)`` [V].

    Schroeder phases (trajectory.schroeder_phases) keep the crest factor low, so the peak
    stays near ``amplitude sqrt(2 len(bins))`` instead of ``amplitude len(bins)``.
    """
    k = np.arange(period * periods)
    signal = np.zeros(k.size)
    for b, phase in zip(bins, trajectory.schroeder_phases(bins)):
        signal += amplitude * np.cos(2.0 * math.pi * b * k / period + phase)
    return signal


def loop_transfer(applied: npt.ArrayLike, returned: npt.ArrayLike, period: int,
                  bins: npt.NDArray[np.int_],
                  periods: int = AVERAGED_PERIODS) -> npt.NDArray[np.complex128]:
    """
    Return ``L = -C / U`` at ``bins`` from the applied ``u`` and the returned ``c``.

    The loop is broken at the valve command: ``u = c + d`` with ``d`` the periodic
    injection. The last ``periods`` whole periods of both signals are averaged
    synchronously (what is not periodic in them averages out), then transformed.

    Parameters
    ----------
    applied, returned : ndarray
        ``u`` and ``c`` over the same samples, ending at the end of an excitation period.
    period : int
        Samples of one excitation period.
    bins : ndarray
        The excited DFT bins.
    periods : int
        Periods averaged.

    """
    span = period * periods
    u = np.asarray(applied, dtype=float)[-span:].reshape(periods, period).mean(axis=0)
    c = np.asarray(returned, dtype=float)[-span:].reshape(periods, period).mean(axis=0)
    return -np.fft.rfft(c)[bins] / np.fft.rfft(u)[bins]


def _crossing(f1: float, f2: float, y1: float, y2: float,
              level: float = 0.0) -> tuple[float, float]:
    """Return where the line through (log f1, y1), (log f2, y2) takes ``level``."""
    weight = (level - y1) / (y2 - y1)
    return math.exp(math.log(f1) + weight * (math.log(f2) - math.log(f1))), weight


def _wrap(angle: float) -> float:
    """Return ``angle`` [rad] in (-pi, pi]."""
    return angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi))


@dataclasses.dataclass(frozen=True)
class LoopMargins:
    """
    The margins read off one frequency response L(jw).

    Attributes
    ----------
    crossover_frequency_hz : float
        The gain crossover (|L| = 1) of the smallest phase margin; NaN without one.
    phase_margin_deg : float
        The smallest phase margin over the gain crossovers, in (-180, 180]; NaN without one.
    phase_crossover_frequency_hz : float
        The phase crossover (L on the negative real axis, |L| < 1) of the gain margin.
    gain_margin : float
        ``1 / |L|`` there: the gain increase that makes the loop marginal; inf without one.
    delay_margin_s : float
        The least ``PM / w_c`` over the gain crossovers with a positive margin.
    bandwidth_hz : float
        Where ``|T| = |L / (1 + L)|`` first falls below -3 dB; NaN when it does not.
    peak_sensitivity : float
        ``max |1 / (1 + L)|`` over the excited frequencies.

    """

    crossover_frequency_hz: float
    phase_margin_deg: float
    phase_crossover_frequency_hz: float
    gain_margin: float
    delay_margin_s: float
    bandwidth_hz: float
    peak_sensitivity: float

    @property
    def gain_margin_db(self) -> float:
        """Return the gain margin in dB."""
        return 20.0 * math.log10(self.gain_margin) if self.gain_margin > 0.0 else -math.inf


def margins_of(frequencies: npt.ArrayLike, response: npt.ArrayLike) -> LoopMargins:
    """
    Return the LoopMargins of ``response`` L at ``frequencies`` [Hz] (ascending).

    Between neighbouring frequencies log|L| and the phase are interpolated linearly in
    log f; the phase of each step is its change wrapped to (-pi, pi] (the frequency grid
    must be fine enough that the phase moves less than pi between neighbours).
    """
    frequencies = np.asarray(frequencies, dtype=float)
    response = np.asarray(response, dtype=complex)
    log_gain = np.log(np.abs(response))
    phase = np.angle(response)
    best_pm = (math.nan, math.nan)
    delay_margin = math.inf
    gain_margin = (math.inf, math.nan)
    bandwidth = math.nan
    closed = np.abs(response / (1.0 + response))
    for i in range(frequencies.size - 1):
        f1, f2 = frequencies[i], frequencies[i + 1]
        step = _wrap(phase[i + 1] - phase[i])
        if (log_gain[i] >= 0.0) != (log_gain[i + 1] >= 0.0):
            crossover, weight = _crossing(f1, f2, log_gain[i], log_gain[i + 1])
            margin = math.degrees(_wrap(phase[i] + weight * step + math.pi))
            if math.isnan(best_pm[1]) or margin < best_pm[1]:
                best_pm = (crossover, margin)
            if margin > 0.0:
                delay_margin = min(delay_margin,
                                   math.radians(margin) / (2.0 * math.pi * crossover))
        # The negative real axis: the phase, taken in [0, 2 pi), passes pi.
        start = phase[i] % (2.0 * math.pi)
        if (start - math.pi) * (start + step - math.pi) <= 0.0 and step != 0.0:
            crossover, weight = _crossing(f1, f2, start, start + step, math.pi)
            magnitude = math.exp(log_gain[i] + weight * (log_gain[i + 1] - log_gain[i]))
            if magnitude < 1.0 and 1.0 / magnitude < gain_margin[0]:
                gain_margin = (1.0 / magnitude, crossover)
        if math.isnan(bandwidth) and closed[i] >= HALF_POWER > closed[i + 1]:
            bandwidth, _ = _crossing(f1, f2, closed[i], closed[i + 1], HALF_POWER)
    return LoopMargins(
        crossover_frequency_hz=float(best_pm[0]), phase_margin_deg=float(best_pm[1]),
        phase_crossover_frequency_hz=float(gain_margin[1]), gain_margin=float(gain_margin[0]),
        delay_margin_s=float(delay_margin), bandwidth_hz=float(bandwidth),
        peak_sensitivity=float(np.max(1.0 / np.abs(1.0 + response))))


# -- The empirical check -------------------------------------------------------------------

def grows(response: npt.ArrayLike, pulse_index: int, window: int) -> bool:
    """
    Return whether a pulse's ``response`` grows: the loop is not stable.

    ``response`` is the returned command of the pulsed run less that of the same run
    without the pulse. The loop counts as unstable when the response is not finite, or
    when its largest magnitude over the last ``window`` samples exceeds the largest over
    the ``window`` samples that end halfway between the pulse and the end: by then the
    pulse's fast first response is over, and a stable loop's modes decay from there on
    while an unstable one's grows (until the valve's limit holds it in a limit cycle).
    """
    response = np.asarray(response, dtype=float)
    if not np.all(np.isfinite(response)):
        return True
    middle = (pulse_index + 1 + response.size) // 2
    earlier = np.max(np.abs(response[max(pulse_index + 1, middle - window):middle]))
    late = np.max(np.abs(response[-window:]))
    return bool(late > earlier)


def unstable(run: Callable[..., tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]],
             gain: float, added_delay: int, settle: int, watch: int, window: int,
             pulse: float = PULSE_AMPLITUDE, limit: float | None = None) -> bool:
    """
    Return whether the loop ``run`` is unstable at command ``gain`` and ``added_delay``.

    ``run(injection, gain, added_delay, centre)`` returns ``(applied, returned)`` over the
    samples of ``injection`` (``centre``: the sample the operating point is passed at).
    A pulse of ``pulse`` [V] over the sample ``settle`` is compared with the unpulsed run
    (``grows``) over ``watch`` samples after it. With ``limit`` [V] a run whose applied
    command reaches it after ``settle`` is unstable as well: far beyond its margin a loop
    is in its limit cycle at the valve's limit in both runs, whose difference then need
    not grow.
    """
    injection = np.zeros(settle + watch)
    centre = settle + watch // 2
    quiet_applied, quiet = run(injection, gain, added_delay, centre)
    injection[settle] = pulse
    applied, pulsed = run(injection, gain, added_delay, centre)
    if limit is not None and max(np.max(np.abs(quiet_applied[settle:])),
                                 np.max(np.abs(applied[settle:]))) >= limit:
        return True
    return grows(pulsed - quiet, settle, window)


def smallest_unstable_gain(is_unstable: Callable[[float], bool], high: float = MAX_GAIN,
                           tolerance: float = GAIN_TOLERANCE) -> float | None:
    """
    Return the smallest command gain above 1 for which ``is_unstable(gain)``, or None.

    The gain doubles from 1 until the loop is unstable (None when it is still stable at
    ``high``), then bisection narrows the bracket to a relative width ``tolerance``; the
    bracket's upper end is returned. Assumes one stable-to-unstable change above 1.
    """
    low, upper = 1.0, 2.0
    while not is_unstable(upper):
        if upper >= high:
            return None
        low, upper = upper, min(2.0 * upper, high)
    while upper - low > tolerance * low:
        middle = 0.5 * (low + upper)
        if is_unstable(middle):
            upper = middle
        else:
            low = middle
    return upper


def smallest_unstable_delay(is_unstable: Callable[[int], bool],
                            most: int = MAX_ADDED_DELAY) -> int | None:
    """Return the fewest whole samples of added delay for which ``is_unstable``, or None."""
    for samples in range(1, most + 1):
        if is_unstable(samples):
            return samples
    return None


# -- The package's loop --------------------------------------------------------------------

def _make_loops(control: Any) -> tuple[Any, Any]:
    """
    Return the compiled loops of a law (with the observer, without), as core.simulation's.

    Between the law and ``plant.hold_command``: ``u = gain c + injection[k]``, then a delay
    line of ``added_delay`` samples. ``applied`` receives u, ``returned`` c, per sample.
    """

    @jit_uncached
    def with_observer(law_p: Any, law_state: npt.NDArray[np.float64], law_size: int,
                      observer_state: npt.NDArray[np.float64], observer_p: Any, sliding: int,
                      plant_state: npt.NDArray[np.float64], sensor_state: npt.NDArray[np.float64],
                      plant_p: Any, references: npt.NDArray[np.float64],
                      injection: npt.NDArray[np.float64], gain: float, added_delay: int,
                      applied: npt.NDArray[np.float64], returned: npt.NDArray[np.float64]) -> None:
        measurement = np.empty(plant.MEASUREMENT_SIZE)
        held = np.zeros(1)
        line = np.zeros(max(added_delay, 1))
        estimates = np.empty(observer.ESTIMATE_SIZE)
        law_out = np.empty(law_size)
        for k in range(injection.shape[0]):
            reference = references[k]
            plant.measure(plant_state, sensor_state, plant_p, measurement)
            observer.output(observer_state, measurement, observer_p, estimates)
            command = control(measurement, estimates, reference, law_state, law_p, law_out)
            observer.update(observer_state, measurement, law_out[sliding], observer_p)
            returned[k] = command
            valve = gain * command + injection[k]
            applied[k] = valve
            if added_delay > 0:
                slot = k % added_delay
                valve, line[slot] = line[slot], valve
            plant.step(plant_state, plant.hold_command(held, valve, plant_p), plant_p)

    @jit_uncached
    def alone(law_p: Any, law_state: npt.NDArray[np.float64], law_size: int,
              plant_state: npt.NDArray[np.float64], sensor_state: npt.NDArray[np.float64],
              plant_p: Any, references: npt.NDArray[np.float64],
              injection: npt.NDArray[np.float64], gain: float, added_delay: int,
              applied: npt.NDArray[np.float64], returned: npt.NDArray[np.float64]) -> None:
        measurement = np.empty(plant.MEASUREMENT_SIZE)
        held = np.zeros(1)
        line = np.zeros(max(added_delay, 1))
        no_estimates = np.full(observer.ESTIMATE_SIZE, np.nan)
        law_out = np.empty(law_size)
        for k in range(injection.shape[0]):
            reference = references[k]
            plant.measure(plant_state, sensor_state, plant_p, measurement)
            command = control(measurement, no_estimates, reference, law_state, law_p, law_out)
            returned[k] = command
            valve = gain * command + injection[k]
            applied[k] = valve
            if added_delay > 0:
                slot = k % added_delay
                valve, line[slot] = line[slot], valve
            plant.step(plant_state, plant.hold_command(held, valve, plant_p), plant_p)

    return with_observer, alone


_LOOPS: dict[str, tuple[Any, tuple[Any, Any]]] = {}


def _loops(law: laws.Law) -> tuple[Any, Any]:
    if law.name not in _LOOPS or _LOOPS[law.name][0] is not law.control:
        _LOOPS[law.name] = (law.control, _make_loops(law.control))
    return _LOOPS[law.name][1]


def ideal_values(values: Mapping[str, Any], keep_load: bool = True) -> dict[str, Any]:
    """
    Return a copy of ``values`` with the plant's noise and quantisation off.

    Without ``keep_load`` the load dissipates nothing: no Coulomb friction, no hysteresis
    and no quadratic damping in either solenoid state (module docstring: the least damped
    cylinder, as at a reversal of the rod). Everything else of the profile stays.
    """
    ideal = dict(values)
    ideal.update({'sensors.noise': False, 'sensors.quantisation': False,
                  'valve.dac_quantisation': False})
    if not keep_load:
        ideal.update({'load.coulomb_friction': 0.0, 'load.hysteresis_model': 'none'})
        for state in ('on', 'off'):
            for name in ('damping_extend', 'damping_retract'):
                ideal[f'load.solenoid_{state}_values.{name}'] = 0.0
    return ideal


def passing_loop(values: Mapping[str, Any], controller: str, position: float,
                 speed: float = PASSING_SPEED
                 ) -> Callable[..., tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]:
    """
    Return ``run(injection, gain, added_delay, centre) -> (applied, returned)``.

    The operating point: the rod passing ``position`` [m] at ``speed`` [m/s] (module
    docstring), on the reference ``xd = x + speed (t - t_centre)``, its velocity ``speed``,
    its acceleration and jerk 0, with ``t_centre`` the time of sample ``centre``. Every call
    starts anew, the rod at rest at ``xd(0)`` with the rest pressures (plant.initial_state).
    ``values`` are used as given (``ideal_values`` makes them noise-free).
    """
    entry = laws.controller(controller)
    law = laws.law_module(entry)
    values = simulation.configure(values, controller)
    plant_p = plant.plant_params(values)
    law_p = law.build_params(values)
    sample_time = values['sample_time']
    with_observer, alone = _loops(law)
    observer_p = observer.observer_params(values) if entry.observer is not None else None

    def run(injection: npt.ArrayLike, gain: float = 1.0, added_delay: int = 0,
            centre: int = 0) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        injection = np.ascontiguousarray(injection, dtype=float)
        times = (np.arange(injection.size) - centre) * sample_time
        references = np.zeros((injection.size, trajectory.REFERENCE_SIZE))
        references[:, 0] = position + speed * times
        references[:, 1] = speed
        applied = np.empty(injection.size)
        returned = np.empty(injection.size)
        plant_state = plant.initial_state(plant_p, references[0, 0])
        sensor_state = plant.initial_sensor_state(plant_state)
        plant.seed_noise(values['sensors.noise_seed'])
        law_state = law.initial_state(values, 0.0)
        common = (plant_state, sensor_state, plant_p, references, injection, float(gain),
                  int(added_delay), applied, returned)
        if observer_p is not None:
            with_observer(law_p, law_state, len(law.FIELDS), observer.initial_state(values),
                          observer_p, law.SLIDING_VARIABLE, *common)
        else:
            alone(law_p, law_state, len(law.FIELDS), *common)
        return applied, returned

    return run


# -- Everything for one controller ---------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class PointMargins:
    """
    The figures of one operating point (the rod passing ``position_m``).

    ``hydraulic_frequency_hz`` is omega_h / 2 pi there; ``bandwidth_ratio`` the loop's
    -3 dB bandwidth over it. ``empirical_gain`` is the smallest command gain found
    unstable (None: stable up to MAX_GAIN), ``empirical_delay_samples`` the fewest added
    samples of delay found unstable (None: stable up to MAX_ADDED_DELAY); ``stable``
    whether the simulated loop itself (gain 1, no added delay) is stable.
    """

    position_m: float
    hydraulic_frequency_hz: float
    margins: LoopMargins
    bandwidth_ratio: float
    stable: bool
    empirical_gain: float | None
    empirical_delay_samples: int | None


@dataclasses.dataclass(frozen=True)
class Margins:
    """
    The margins of one controller over the operating points, with the worst case.

    ``frequencies_hz`` are the excited frequencies, ``responses`` L there per point (rows
    in the order of ``points``). ``worst`` maps each figure to its worst value over the
    points and the position [m] of that point: the least phase, gain and delay margins
    and empirical gain and delay, the highest bandwidth ratio and peak sensitivity.
    ``admitted``: every point stable with a phase margin of at least
    ADMITTED_PHASE_MARGIN_DEG.
    """

    controller: str
    sample_time_s: float
    added_delay_samples_of_profile: int
    points: tuple
    frequencies_hz: np.ndarray | None   # None without points
    responses: np.ndarray
    worst: dict
    admitted: bool

    def to_dict(self) -> dict[str, Any]:
        """Return the figures as plain JSON types (NaN and inf as None)."""
        def plain(value: Any) -> Any:
            if isinstance(value, float) and not math.isfinite(value):
                return None
            return value

        points = []
        for point in self.points:
            row = {name: plain(value) for name, value in dataclasses.asdict(point).items()
                   if name != 'margins'}
            row.update({name: plain(value)
                        for name, value in dataclasses.asdict(point.margins).items()})
            row['gain_margin_db'] = plain(point.margins.gain_margin_db)
            points.append(row)
        return {'controller': self.controller, 'sample_time_s': self.sample_time_s,
                'computation_delay_samples': self.added_delay_samples_of_profile,
                'admitted_phase_margin_deg': ADMITTED_PHASE_MARGIN_DEG,
                'admitted': self.admitted, 'points': points,
                'worst': {name: {'value': plain(value), 'position_m': position}
                          for name, (value, position) in self.worst.items()}}


def visited_positions(values: Mapping[str, Any],
                      count: int = OPERATING_POINTS) -> tuple[float, ...]:
    """Return ``count`` positions [m] spread evenly over the range the reference visits."""
    lowest, highest = trajectory.trajectory_from_parameters(values).position_range()
    return tuple(float(x) for x in np.linspace(lowest, highest, count))


# (figure, attribute path, worst is the least)
_WORST = (('phase_margin_deg', True), ('gain_margin', True), ('delay_margin_s', True),
          ('bandwidth_ratio', False), ('peak_sensitivity', False),
          ('empirical_gain', True), ('empirical_delay_samples', True))


def _figure(point: PointMargins, name: str) -> Any:
    if hasattr(point.margins, name):
        return getattr(point.margins, name)
    return getattr(point, name)


def _worst(points: Sequence[PointMargins]) -> dict[str, tuple[Any, Any]]:
    worst: dict[str, tuple[Any, Any]] = {}
    for name, least in _WORST:
        known = [(_figure(p, name), p.position_m) for p in points
                 if _figure(p, name) is not None and not math.isnan(_figure(p, name))]
        if not known:
            worst[name] = (None, None)
            continue
        worst[name] = (min if least else max)(known, key=lambda item: item[0])
    return worst


def point_margins(values: Mapping[str, Any], controller: str, position: float,
                  empirical: bool = True, speed: float = PASSING_SPEED
                  ) -> tuple[PointMargins, npt.NDArray[np.float64], npt.NDArray[np.complex128]]:
    """
    Return ``(PointMargins, frequencies [Hz], L)`` of ``controller`` passing ``position``.

    ``values`` as given (``ideal_values`` first for the reviewer's figures).
    """
    sample_time = values['sample_time']
    run = passing_loop(values, controller, position, speed)
    period = int(round(PERIOD_TIME / sample_time))
    settle = int(round(SETTLE_TIME / sample_time))
    bins = excited_bins(period, sample_time)
    excitation = multisine(period, bins, periods=1 + AVERAGED_PERIODS)
    injection = np.concatenate((np.zeros(settle), excitation))
    # The operating point is passed in the middle of the averaged periods.
    centre = injection.size - period * AVERAGED_PERIODS // 2
    applied, returned = run(injection, centre=centre)
    quiet_applied, quiet_returned = run(np.zeros(injection.size), centre=centre)
    # Less the run without injection: the operating point's own drift is not periodic.
    frequencies = bins / (period * sample_time)
    response = loop_transfer(applied - quiet_applied, returned - quiet_returned, period, bins)
    margins = margins_of(frequencies, response)
    omega = float(hydraulic_natural_frequency(plant.plant_params(values), position))
    frequency = omega / (2.0 * math.pi)
    watch = int(round(WATCH_TIME / sample_time))
    window = int(round(WINDOW_TIME / sample_time))
    limit = SATURATED * values['valve.max_command']

    def at(gain: float, delay: int) -> bool:
        return unstable(run, gain, delay, settle, watch, window, limit=limit)

    stable = not at(1.0, 0)
    gain: float | None = None
    delay: int | None = None
    if empirical and stable:
        gain = smallest_unstable_gain(lambda g: at(g, 0))
        delay = smallest_unstable_delay(lambda n: at(1.0, n))
    point = PointMargins(position_m=float(position), hydraulic_frequency_hz=frequency,
                         margins=margins, bandwidth_ratio=margins.bandwidth_hz / frequency,
                         stable=stable, empirical_gain=gain, empirical_delay_samples=delay)
    return point, frequencies, response


def loop_margins(values: Mapping[str, Any], controller: str,
                 positions: Sequence[float] | None = None, empirical: bool = True,
                 keep_load: bool = True, speed: float = PASSING_SPEED) -> Margins:
    """
    Return the Margins of ``controller`` over ``positions`` (default: ``visited_positions``).

    Parameters
    ----------
    values : dict
        Validated flat parameters (defaults, profile, overrides); made noise-free here
        (``ideal_values``).
    controller : str
        A name of the controller table.
    positions : sequence of float, optional
        Positions [m] of the operating points.
    empirical : bool
        Also search the smallest unstable gain and delay (the slower part).
    keep_load : bool
        Keep the profile's load (``ideal_values``); without it the cylinder carries only its
        mass (docs/MARGINS.md).
    speed : float
        [m/s] the rod passes each position at (``passing_loop``).

    Raises
    ------
    ValueError
        Unknown controller, or a position outside the stroke.

    """
    laws.controller(controller)
    values = ideal_values(values, keep_load)
    positions = visited_positions(values) if positions is None else tuple(positions)
    for position in positions:
        if not 0.0 < position < values['cylinder.stroke']:
            raise ValueError(f'position {position:g} m is not inside the stroke '
                             f'(0, {values["cylinder.stroke"]:g}) m')
    points, responses = [], []
    frequencies: np.ndarray | None = None
    for position in positions:
        point, frequencies, response = point_margins(values, controller, position, empirical,
                                                     speed)
        points.append(point)
        responses.append(response)
    admitted = all(p.stable and p.margins.phase_margin_deg >= ADMITTED_PHASE_MARGIN_DEG
                   for p in points)
    return Margins(controller=controller, sample_time_s=values['sample_time'],
                   added_delay_samples_of_profile=values['computation_delay_samples'],
                   points=tuple(points), frequencies_hz=frequencies,
                   responses=np.array(responses), worst=_worst(points), admitted=admitted)
