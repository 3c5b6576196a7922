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
Figures of merit of a run: tracking error, per cycle, saturation, pressures, estimates.

``summary`` takes a RunData, so the offline simulator and the offline bag evaluation report
the same figures, computed the same way, in the same units (SI: m, Pa, V; fractions in
[0, 1]).
"""

from __future__ import annotations

import math
from typing import Any, cast, Sequence, TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from edob_hydraulics.core.rundata import RunData


def tracking_figures(error: npt.ArrayLike) -> tuple[float, float]:
    """Return ``(max |e|, RMS e)`` of an error trace [m]."""
    error = np.asarray(error, dtype=float)
    if error.size == 0:
        return math.nan, math.nan
    return float(np.max(np.abs(error))), float(np.sqrt(np.mean(error * error)))


def cycles(time: npt.ArrayLike, period: float | None,
           start_time: float | None = None) -> list[tuple[int, int]]:
    """
    Return ``[(start, end), ...]`` index ranges of the complete cycles of ``period``.

    Cycle i covers ``[t0 + i period, t0 + (i + 1) period)``; an incomplete last cycle is left
    out. ``start_time`` defaults to the first time.
    """
    time = np.asarray(time, dtype=float)
    if period is None or period <= 0.0 or time.size == 0:
        return []
    t0 = time[0] if start_time is None else start_time
    # A sample stands for the interval up to the next one: samples 0 .. T - dt cover [0, T).
    interval = float(np.median(np.diff(time))) if time.size > 1 else 0.0
    count = int(math.floor((time[-1] + interval - t0) / period + 1e-9))
    bounds = np.searchsorted(time, t0 + period * np.arange(count + 1) - 1e-9 * period)
    return [(int(bounds[i]), int(bounds[i + 1])) for i in range(count)
            if bounds[i + 1] > bounds[i]]


def per_cycle_figures(time: npt.ArrayLike, error: npt.ArrayLike,
                      period: float | None) -> list[dict[str, Any]]:
    """Return a list of per-cycle dicts: cycle index, start and end time, max |e|, RMS e."""
    time = np.asarray(time, dtype=float)
    error = np.asarray(error, dtype=float)
    figures: list[dict[str, Any]] = []
    for index, (first, last) in enumerate(cycles(time, period)):
        peak, rms = tracking_figures(error[first:last])
        figures.append({'cycle': index, 'start_s': float(time[first]),
                        'end_s': float(time[last - 1]), 'max_abs_error_m': peak,
                        'rms_error_m': rms})
    return figures


def saturated_fraction(valve_command: npt.ArrayLike, max_command: float) -> float:
    """Return the fraction of samples at the valve limit."""
    valve_command = np.asarray(valve_command, dtype=float)
    if valve_command.size == 0:
        return math.nan
    return float(np.mean(np.abs(valve_command) >= max_command * (1.0 - 1e-9)))


# [Hz] Valve command content above this is chatter or amplified noise: a reference below
# 1 Hz needs next to none of it, and a valve of 50-100 Hz bandwidth (the rig's, Section 5)
# still passes it to the spool.
CHATTER_FREQUENCY = 50.0


def high_frequency_rms(signal: npt.ArrayLike, sample_time: float,
                       frequency: float = CHATTER_FREQUENCY) -> float:
    """
    Return the RMS of the part of ``signal`` above ``frequency`` [Hz] (the unit of signal).

    By Parseval over the discrete Fourier transform of the whole trace (its mean removed):
    the mean square of the bins above ``frequency``. NaN for fewer than two samples.
    """
    signal = np.asarray(signal, dtype=float)
    if signal.size < 2 or not np.all(np.isfinite(signal)):
        return math.nan
    spectrum = np.fft.rfft(signal - np.mean(signal))
    weight = np.full(spectrum.size, 2.0)   # each bin but DC and Nyquist stands for two
    weight[0] = 1.0
    if signal.size % 2 == 0:
        weight[-1] = 1.0
    above = np.fft.rfftfreq(signal.size, sample_time) > frequency
    power = weight[above] * np.abs(spectrum[above]) ** 2
    return float(np.sqrt(np.sum(power)) / signal.size)


# A simulation's 0/1 per sample: the plant's pressure clamp acted (core.simulation).
PRESSURE_CLAMP_SIGNAL = 'pressure_clamp_active'


def clamp_fraction(active: npt.ArrayLike) -> float:
    """
    Return the fraction of samples whose plant step clamped a pressure at Pt or Ps.

    While the clamp acts the pressure equations (eq. 2) do not conserve the oil's mass, so
    a run whose fraction is not small relies on the clamp, not on the model.
    """
    active = np.asarray(active, dtype=float)
    if active.size == 0:
        return math.nan
    return float(np.mean(active > 0.0))


def pressure_signals(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    """
    Return ``(P1, P2)`` [Pa] for the pressure figures of a run.

    The true pressures where the run has them (a simulation with sensor models must be
    judged on the physics, not on the quantised, noisy measurement), else the measured ones.
    """
    if 'true_piston_pressure' in run and 'true_rod_pressure' in run:
        return run['true_piston_pressure'], run['true_rod_pressure']
    return run['piston_pressure'], run['rod_pressure']


def true_error_figures(run: RunData) -> dict[str, Any]:
    """
    Return the error figures of the true position, ``true_position - reference_position``.

    With sensor models on, ``tracking_error`` is the measured position's error (quantised,
    noisy): the true error is the physics. Returns ``{}`` for a run without ``true_position``
    (a recording); the keys are those of ``summary`` prefixed ``true_``, per cycle too.
    """
    if 'true_position' not in run or 'reference_position' not in run:
        return {}
    error = (np.asarray(run['true_position'], dtype=float)
             - np.asarray(run['reference_position'], dtype=float))
    peak, rms = tracking_figures(error)
    per_cycle = per_cycle_figures(run.time, error, run.info.period)
    last = per_cycle[-1] if per_cycle else {'max_abs_error_m': peak, 'rms_error_m': rms}
    return {'true_max_abs_error_m': peak, 'true_rms_error_m': rms,
            'true_last_cycle_max_abs_error_m': last['max_abs_error_m'],
            'true_last_cycle_rms_error_m': last['rms_error_m'],
            'true_per_cycle': [{'true_max_abs_error_m': cycle['max_abs_error_m'],
                                'true_rms_error_m': cycle['rms_error_m']}
                               for cycle in per_cycle]}


def pressure_margins(piston: npt.ArrayLike, rod: npt.ArrayLike, tank: float,
                     supply: float) -> dict[str, float]:
    """
    Return the least distance of P1 and P2 [Pa] to the tank and supply pressures.

    ``{'p1_above_tank_pa', 'p1_below_supply_pa', 'p2_above_tank_pa', 'p2_below_supply_pa',
    'min_pa', 'min_fraction'}``: the minima over the run of ``P - Pt`` and ``Ps - P``, their
    least, and that least relative to ``Ps - Pt``. Negative or zero: the pressure reached a
    limit (the plant clamps it there).
    """
    margins: dict[str, float] = {}
    for name, pressure in (('p1', piston), ('p2', rod)):
        pressure = np.asarray(pressure, dtype=float)
        margins[f'{name}_above_tank_pa'] = float(np.min(pressure - tank)) if pressure.size \
            else math.nan
        margins[f'{name}_below_supply_pa'] = float(np.min(supply - pressure)) if pressure.size \
            else math.nan
    least = min(margins.values())
    margins['min_pa'] = least
    margins['min_fraction'] = least / (supply - tank) if supply > tank else math.nan
    return margins


def sum_pressure_figures(time: npt.ArrayLike, piston: npt.ArrayLike, rod: npt.ArrayLike,
                         period: float | None, tank: float, supply: float) -> dict[str, Any]:
    """
    Return how the sum pressure P1 + P2 (x4 of Section 3.1, the internal dynamics) behaves.

    ``min_pa``, ``max_pa``; ``margin_fraction``, the least distance of P1 + P2 to 2 Pt and
    2 Ps relative to ``2 (Ps - Pt)``, and ``last_cycle_margin_fraction`` the same over the
    last complete cycle (the whole run without one), where the initial pressures no longer
    count; ``cycle_means_pa``; and ``last_drift_fraction``, the
    change of the cycle mean from the next-to-last to the last cycle relative to Ps (None
    with fewer than 2 cycles). A bounded internal dynamics keeps away from the limits and
    does not drift.
    """
    total = np.asarray(piston, dtype=float) + np.asarray(rod, dtype=float)
    if total.size == 0:
        return {'min_pa': math.nan, 'max_pa': math.nan, 'margin_fraction': math.nan,
                'last_cycle_margin_fraction': math.nan, 'cycle_means_pa': [],
                'last_drift_fraction': None}

    def margin(values: npt.ArrayLike) -> float:
        return (min(float(np.min(values)) - 2.0 * tank, 2.0 * supply - float(np.max(values)))
                / (2.0 * (supply - tank)))

    spans = cycles(time, period)
    first, last = spans[-1] if spans else (0, total.size)
    means = [float(np.mean(total[begin:end])) for begin, end in spans]
    return {'min_pa': float(np.min(total)), 'max_pa': float(np.max(total)),
            'margin_fraction': margin(total),
            'last_cycle_margin_fraction': margin(total[first:last]),
            'cycle_means_pa': means,
            'last_drift_fraction': abs(means[-1] - means[-2]) / supply if len(means) >= 2
            else None}


def reversal_windows(velocity: npt.ArrayLike,
                     half_width: int) -> dict[str, list[tuple[int, int]]]:
    """
    Return the sample windows around the velocity reversals, by direction.

    ``{'positive_to_negative': [(first, last), ...], 'negative_to_positive': [...]}``: a
    reversal is a sign change of ``velocity`` (the reference velocity); its window is
    ``half_width`` samples either side, cut at the run's ends.
    """
    velocity = np.asarray(velocity, dtype=float)
    sign = np.sign(velocity)
    windows: dict[str, list[tuple[int, int]]] = {'positive_to_negative': [],
                                                 'negative_to_positive': []}
    for index in np.flatnonzero(sign[:-1] * sign[1:] < 0) + 1:
        kind = 'positive_to_negative' if sign[index - 1] > 0 else 'negative_to_positive'
        windows[kind].append((max(0, int(index) - half_width),
                              min(velocity.size, int(index) + half_width)))
    return windows


def reversal_errors(error: npt.ArrayLike, velocity: npt.ArrayLike,
                    half_width: int) -> dict[str, dict[str, Any]]:
    """
    Return max |e| and RMS e [m] around the velocity reversals, by direction.

    ``{direction: {'max_abs_error_m', 'rms_error_m', 'count'}}`` over the windows of
    ``reversal_windows`` (NaN without a reversal of that direction). The paper finds the
    error larger at the positive-to-negative reversal (Section 4: friction).
    """
    error = np.asarray(error, dtype=float)
    result: dict[str, dict[str, Any]] = {}
    for kind, spans in reversal_windows(velocity, half_width).items():
        picked = np.concatenate([error[first:last] for first, last in spans]) if spans \
            else np.empty(0)
        peak, rms = tracking_figures(picked)
        result[kind] = {'max_abs_error_m': peak, 'rms_error_m': rms, 'count': len(spans)}
    return result


def reversal_jump(signal: npt.ArrayLike, velocity: npt.ArrayLike,
                  half_width: int) -> dict[str, float]:
    """
    Return the mean change of ``signal`` across the velocity reversals, by direction.

    The change is ``signal`` at the window's end minus at its start (``reversal_windows``):
    a force that jumps at the reversal (friction, Fig. 17) changes by about twice the jump.
    """
    signal = np.asarray(signal, dtype=float)
    result: dict[str, float] = {}
    for kind, spans in reversal_windows(velocity, half_width).items():
        changes = [signal[last - 1] - signal[first] for first, last in spans]
        result[kind] = float(np.mean(changes)) if changes else math.nan
    return result


def loop_width_at_zero_velocity(force: npt.ArrayLike, velocity: npt.ArrayLike) -> float:
    """
    Return the width [N] of a force-velocity loop at v = 0 (Figs. 3, 5).

    The mean force where the velocity crosses zero from positive to negative minus the mean
    force where it crosses from negative to positive; a loop without hysteresis has width 0.
    The force is interpolated linearly at each crossing.
    """
    force = np.asarray(force, dtype=float)
    velocity = np.asarray(velocity, dtype=float)
    crossings: dict[bool, list[float]] = {True: [], False: []}
    for index in np.flatnonzero(np.sign(velocity[:-1]) * np.sign(velocity[1:]) < 0):
        v0, v1 = velocity[index], velocity[index + 1]
        weight = v0 / (v0 - v1)
        crossings[bool(v0 > 0)].append(force[index] + weight * (force[index + 1] - force[index]))
    if not crossings[True] or not crossings[False]:
        return math.nan
    return float(np.mean(crossings[True]) - np.mean(crossings[False]))


def summary(run: RunData) -> dict[str, Any]:
    """
    Return the metrics dictionary of a run (the common keys of every metrics.json).

    Parameters
    ----------
    run : RunData
        A simulated or recorded run. Its ``info`` gives the valve limit, the reference
        period (None: the last-cycle figures are those of the whole run) and the estimates
        with their bounds.

    Returns
    -------
    dict
        Error figures [m], per cycle, valve saturation, the valve command's RMS above
        CHATTER_FREQUENCY (``valve_command_hf_rms_v``: chatter), pressure range [Pa], finiteness,
        the fraction of samples under the pressure clamp (``pressure_clamp_fraction``, a
        simulation only), and the estimates' final values, ranges and whether they stayed
        bounded.

    """
    info = run.info
    time = np.asarray(run.time, dtype=float)
    error = np.asarray(run.error, dtype=float)
    valve_command = np.asarray(run['valve_command'], dtype=float)
    pressures = np.column_stack(pressure_signals(run)).astype(float)
    peak, rms = tracking_figures(error)
    per_cycle = per_cycle_figures(time, error, info.period)
    last = per_cycle[-1] if per_cycle else {'max_abs_error_m': peak, 'rms_error_m': rms}
    result: dict[str, Any] = {
        'samples': int(time.size),
        'duration_s': float(time[-1] - time[0]) if time.size else 0.0,
        'max_abs_error_m': peak,
        'rms_error_m': rms,
        'last_cycle_max_abs_error_m': last['max_abs_error_m'],
        'last_cycle_rms_error_m': last['rms_error_m'],
        'per_cycle': per_cycle,
        'valve_saturated_fraction': saturated_fraction(valve_command,
                                                       cast(float, info.max_command)),
        'max_abs_valve_command_v': float(np.max(np.abs(valve_command))) if valve_command.size
        else math.nan,
        'valve_command_hf_rms_v': high_frequency_rms(
            valve_command, float(np.median(np.diff(time))) if time.size > 1 else math.nan),
        'min_pressure_pa': float(np.min(pressures)) if pressures.size else math.nan,
        'max_pressure_pa': float(np.max(pressures)) if pressures.size else math.nan,
        'finite': bool(np.all(np.isfinite(error)) and np.all(np.isfinite(valve_command))
                       and np.all(np.isfinite(pressures))),
    }
    if PRESSURE_CLAMP_SIGNAL in run:
        result['pressure_clamp_fraction'] = clamp_fraction(run[PRESSURE_CLAMP_SIGNAL])
    estimates = {name: np.asarray(run[signal], dtype=float)
                 for name, signal, _ in info.estimates if signal in run}
    if estimates:
        result['final_estimates'] = {name: float(values[-1]) for name, values in estimates.items()}
        result['estimate_ranges'] = {name: [float(np.min(values)), float(np.max(values))]
                                     for name, values in estimates.items()}
        bounded = {name: bool(np.all(np.isfinite(values))) for name, values in estimates.items()}
        for name, _, bounds in info.estimates:
            if bounds is not None and name in estimates:
                low, high = bounds
                values = estimates[name]
                bounded[name] = bounded[name] and bool(np.all((values >= low) & (values <= high)))
        result['estimates_bounded'] = bounded
    result['controller'] = info.controller
    result['trajectory'] = info.trajectory
    result['solenoid_on'] = info.solenoid_on
    return result


def json_ready(value: Any) -> Any:
    """Return ``value`` with numpy scalars as Python numbers and NaN or inf as None."""
    if isinstance(value, dict):
        return {str(key): json_ready(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(item) for item in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


# The tracking-error metrics of ``summary`` (each has a ``true_`` twin on the true error).
ERROR_METRICS = ('max_abs_error_m', 'rms_error_m', 'last_cycle_max_abs_error_m',
                 'last_cycle_rms_error_m')
# The scalar metrics of ``summary`` that ``scalar_summary`` computes alone: the one list of
# what a study can collect (SI units in the names; valve_saturated_fraction is the fraction
# of samples at the valve limit, 0..1; valve_command_hf_rms_v the valve command's RMS above
# CHATTER_FREQUENCY: chatter).
SCALAR_METRICS = ERROR_METRICS + ('valve_saturated_fraction', 'max_abs_valve_command_v',
                                  'valve_command_hf_rms_v', 'min_pressure_pa',
                                  'max_pressure_pa')


def scalar_summary(run: RunData, names: Sequence[str] = SCALAR_METRICS) -> dict[str, Any]:
    """
    Return the scalar metrics ``names`` of ``summary``, and ``finite``, computed alone.

    The study's path: only what is asked for, with the same numpy operations on the same
    arrays as ``summary``, so every value equals ``summary``'s bit for bit (tested), at a
    fraction of its cost (no per-cycle list, no estimates, no copied pressure table).

    Parameters
    ----------
    run : RunData
        A simulated or recorded run.
    names : sequence of str
        Names of SCALAR_METRICS.

    Returns
    -------
    dict
        ``{name: float}`` of ``names`` and ``finite`` (bool), as ``summary`` gives them.

    Raises
    ------
    KeyError
        A name is not one of SCALAR_METRICS.

    """
    unknown = [name for name in names if name not in SCALAR_METRICS]
    if unknown:
        raise KeyError(f'not a scalar metric: {unknown[0]}')
    info = run.info
    time = np.asarray(run.time, dtype=float)
    error = np.asarray(run.error, dtype=float)
    valve_command = np.asarray(run['valve_command'], dtype=float)
    piston, rod = (np.asarray(signal, dtype=float) for signal in pressure_signals(run))
    result: dict[str, float] = {}
    wanted = set(names)
    if wanted & {'max_abs_error_m', 'rms_error_m', 'last_cycle_max_abs_error_m',
                 'last_cycle_rms_error_m'}:
        peak, rms = tracking_figures(error)
        result['max_abs_error_m'], result['rms_error_m'] = peak, rms
        if wanted & {'last_cycle_max_abs_error_m', 'last_cycle_rms_error_m'}:
            spans = cycles(time, info.period)
            if spans:
                first, last = spans[-1]
                peak, rms = tracking_figures(error[first:last])
            result['last_cycle_max_abs_error_m'] = peak
            result['last_cycle_rms_error_m'] = rms
    if 'valve_saturated_fraction' in wanted:
        result['valve_saturated_fraction'] = saturated_fraction(valve_command,
                                                                cast(float, info.max_command))
    if 'max_abs_valve_command_v' in wanted:
        result['max_abs_valve_command_v'] = (float(np.max(np.abs(valve_command)))
                                             if valve_command.size else math.nan)
    if 'valve_command_hf_rms_v' in wanted:
        result['valve_command_hf_rms_v'] = high_frequency_rms(
            valve_command, float(np.median(np.diff(time))) if time.size > 1 else math.nan)
    if 'min_pressure_pa' in wanted:
        result['min_pressure_pa'] = (float(min(np.min(piston), np.min(rod))) if piston.size
                                     else math.nan)
    if 'max_pressure_pa' in wanted:
        result['max_pressure_pa'] = (float(max(np.max(piston), np.max(rod))) if piston.size
                                     else math.nan)
    collected: dict[str, Any] = {name: result[name] for name in names}
    collected['finite'] = bool(np.isfinite(error).all() and np.isfinite(valve_command).all()
                               and np.isfinite(piston).all() and np.isfinite(rod).all())
    return collected
