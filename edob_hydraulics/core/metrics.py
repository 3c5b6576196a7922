"""
Figures of merit of a run: tracking error, per cycle, saturation, pressures, estimates.

``summary`` takes a RunData, so the offline simulator and the offline bag evaluation report
the same figures, computed the same way, in the same units (SI: m, Pa, V; fractions in
[0, 1]).
"""

import math

import numpy as np


def tracking_figures(error):
    """Return ``(max |e|, RMS e)`` of an error trace [m]."""
    error = np.asarray(error, dtype=float)
    if error.size == 0:
        return math.nan, math.nan
    return float(np.max(np.abs(error))), float(np.sqrt(np.mean(error * error)))


def cycles(time, period, start_time=None):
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


def per_cycle_figures(time, error, period):
    """Return a list of per-cycle dicts: cycle index, start and end time, max |e|, RMS e."""
    time = np.asarray(time, dtype=float)
    error = np.asarray(error, dtype=float)
    figures = []
    for index, (first, last) in enumerate(cycles(time, period)):
        peak, rms = tracking_figures(error[first:last])
        figures.append({'cycle': index, 'start_s': float(time[first]),
                        'end_s': float(time[last - 1]), 'max_abs_error_m': peak,
                        'rms_error_m': rms})
    return figures


def saturated_fraction(valve_command, max_command):
    """Return the fraction of samples at the valve limit."""
    valve_command = np.asarray(valve_command, dtype=float)
    if valve_command.size == 0:
        return math.nan
    return float(np.mean(np.abs(valve_command) >= max_command * (1.0 - 1e-9)))


# A simulation's 0/1 per sample: the plant's pressure clamp acted (core.simulation).
PRESSURE_CLAMP_SIGNAL = 'pressure_clamp_active'


def clamp_fraction(active):
    """
    Return the fraction of samples whose plant step clamped a pressure at Pt or Ps.

    While the clamp acts the pressure equations (eq. 2) do not conserve the oil's mass, so
    a run whose fraction is not small relies on the clamp, not on the model.
    """
    active = np.asarray(active, dtype=float)
    if active.size == 0:
        return math.nan
    return float(np.mean(active > 0.0))


def pressure_signals(run):
    """
    Return ``(P1, P2)`` [Pa] for the pressure figures of a run.

    The true pressures where the run has them (a simulation with sensor models must be
    judged on the physics, not on the quantised, noisy measurement), else the measured ones.
    """
    if 'true_piston_pressure' in run and 'true_rod_pressure' in run:
        return run['true_piston_pressure'], run['true_rod_pressure']
    return run['piston_pressure'], run['rod_pressure']


def summary(run):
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
        Error figures [m], per cycle, valve saturation, pressure range [Pa], finiteness,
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
    result = {
        'samples': int(time.size),
        'duration_s': float(time[-1] - time[0]) if time.size else 0.0,
        'max_abs_error_m': peak,
        'rms_error_m': rms,
        'last_cycle_max_abs_error_m': last['max_abs_error_m'],
        'last_cycle_rms_error_m': last['rms_error_m'],
        'per_cycle': per_cycle,
        'valve_saturated_fraction': saturated_fraction(valve_command, info.max_command),
        'max_abs_valve_command_v': float(np.max(np.abs(valve_command))) if valve_command.size
        else math.nan,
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


def json_ready(value):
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
