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
One simulated run as the reproduction records it: its metrics and its files.

``run_metrics`` is ``metrics.summary`` (the figures every run has, simulated or recorded)
plus what the paper's claims read of a simulation: the scenario, the parameters that differ
from the defaults, whether the physical limits held, the true load parameters, and for a run
with the observer the load-force estimation error and how the estimates move over the cycles
(the limit cycles of Figs. 10, 19). ``simulate_and_write`` runs one simulation and writes its
``metrics.json`` and figures (``plotting.run_figures``) into a directory.
"""

import json
import math
import os

from edob_hydraulics import plotting
from edob_hydraulics.core import capacity, config, metrics, simulation
from edob_hydraulics.reproduction import force_filter
import numpy as np

METRICS_FILE = 'metrics.json'
# The damping estimates whose cycle-to-cycle motion the claims read: (metric name, signal).
DAMPING_ESTIMATES = (('b1', 'damping_extend_estimate'), ('b2', 'damping_retract_estimate'))
# The windows around a velocity reversal, as fractions of the reference period: for the
# tracking error there (Section 4: larger at the positive-to-negative reversal) and for the
# force jump (Fig. 17), which is narrower so that the damping force b v^2 adds little.
REVERSAL_ERROR_WINDOW = 0.05
REVERSAL_JUMP_WINDOW = 0.01


def _rms(values):
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values * values))) if values.size else math.nan


def differing_parameters(values, defaults):
    """Return ``{name: value}`` of the parameters whose value differs from the default."""
    return {name: value for name, value in sorted(values.items())
            if defaults.get(name) != value}


def true_load_parameters(values):
    """Return the true damping coefficients ``{'b1', 'b2'}`` [N s^2/m^2] of the scenario."""
    group = ('load.solenoid_on_values.' if values['load.solenoid_on']
             else 'load.solenoid_off_values.')
    return {'b1': values[group + 'damping_extend'], 'b2': values[group + 'damping_retract']}


def _estimation_figures(estimate, true):
    error = _rms(estimate - true)
    size = _rms(true)
    return {'rms_error_n': error, 'rms_load_force_n': size,
            'relative_rms_error': error / size if size > 0.0 else math.nan}


def _filtered(run, signal):
    """Return ``signal`` of ``run`` through the force claims' low-pass (``force_filter``)."""
    return force_filter.zero_phase_lowpass(run[signal], run.parameters['sample_time'])


def load_force_estimation(run):
    """
    Return the RMS error of F_l^ against the true F_l [N], absolute and relative.

    The raw signals, and under ``filtered`` both through ``force_filter.zero_phase_lowpass``
    (as Figs. 17, 20 show them; ``cutoff_hz`` its corner).
    """
    estimate = np.asarray(run['load_force_estimate'], dtype=float)
    true = np.asarray(run['true_load_force'], dtype=float)
    result = _estimation_figures(estimate, true)
    result['filtered'] = dict(
        _estimation_figures(_filtered(run, 'load_force_estimate'),
                            _filtered(run, 'true_load_force')),
        cutoff_hz=force_filter.FORCE_FILTER_CUTOFF)
    return result


def last_cycle_variation(run, spans):
    """
    Return the peak-to-peak of b1^, b2^ over the last cycle, relative to their mean there.

    Above a few per cent the estimates have not settled to constants (Figs. 10, 19). Without
    a complete cycle the whole run counts.
    """
    first, last = spans[-1] if spans else (0, run.time.size)
    variation = {}
    for name, signal in DAMPING_ESTIMATES:
        window = run[signal][first:last]
        mean = abs(float(np.mean(window)))
        variation[name] = float(np.ptp(window)) / mean if mean > 0.0 else math.nan
    return variation


def estimate_drift(run, spans):
    """
    Return how the cycle means of b1^, b2^ move: per cycle, first and last change.

    ``first`` is the change of the mean from cycle 1 to 2, ``last`` from the next-to-last to
    the last cycle, both relative to the first cycle's mean; None with fewer than 3 cycles.
    A shrinking change means the estimates settle into a limit cycle (Figs. 10, 19).
    """
    drift = {}
    for name, signal in DAMPING_ESTIMATES:
        means = [float(np.mean(run[signal][first:last])) for first, last in spans]
        entry = {'cycle_means': means, 'first': None, 'last': None}
        if len(means) >= 3 and means[0] != 0.0:
            entry['first'] = abs(means[1] - means[0]) / abs(means[0])
            entry['last'] = abs(means[-1] - means[-2]) / abs(means[0])
        drift[name] = entry
    return drift


def _half_width(run, fraction):
    """Return ``fraction`` of the reference period in samples (at least 1)."""
    period = run.info.period or 0.0
    return max(1, int(round(fraction * period / run.parameters['sample_time'])))


def _last_cycle(run):
    spans = metrics.cycles(run.time, run.info.period)
    return spans[-1] if spans else (0, run.time.size)


def reversal_metrics(run):
    """
    Return the tracking error around the reference's velocity reversals, by direction.

    ``{'measured': ..., 'true': ...}`` of ``metrics.reversal_errors`` in windows of
    REVERSAL_ERROR_WINDOW periods either side, with the measured and (if the run has it)
    the true position's error; ``ratio``, the positive-to-negative max |e| over the
    negative-to-positive one, of the true error where there is one.
    """
    velocity = run['reference_velocity']
    width = _half_width(run, REVERSAL_ERROR_WINDOW)
    result = {'measured': metrics.reversal_errors(run.error, velocity, width)}
    chosen = result['measured']
    if 'true_position' in run:
        result['true'] = metrics.reversal_errors(
            run['true_position'] - run['reference_position'], velocity, width)
        chosen = result['true']
    low = chosen['negative_to_positive']['max_abs_error_m']
    high = chosen['positive_to_negative']['max_abs_error_m']
    result['ratio'] = high / low if low and math.isfinite(low) and low > 0.0 else math.nan
    return result


def _tracking_figures(driving, estimate, run):
    size = _rms(driving)
    width = _half_width(run, REVERSAL_JUMP_WINDOW)
    velocity = run['reference_velocity']
    jumps = {}
    for name, signal in (('driving', driving), ('estimate', estimate)):
        changes = metrics.reversal_jump(signal, velocity, width)
        jumps[name] = float(np.nanmean([abs(value) for value in changes.values()])) \
            if any(math.isfinite(value) for value in changes.values()) else math.nan
    return {'relative_rms_difference': _rms(driving - estimate) / size if size > 0.0
            else math.nan,
            'driving_jump_n': jumps['driving'], 'estimate_jump_n': jumps['estimate'],
            'jump_ratio': jumps['estimate'] / jumps['driving'] if jumps['driving'] else math.nan}


def load_force_tracking(run):
    """
    Return how the estimated load force F_l^ follows the cylinder's driving force (Fig. 17).

    ``relative_rms_difference``: RMS(F_d - F_l^) / RMS(F_d), F_d = (P1 - a P2) A1 of the
    measured pressures; ``driving_jump_n`` and ``estimate_jump_n``: the mean magnitude of
    their change across the velocity reversals (REVERSAL_JUMP_WINDOW periods either side,
    both directions); ``jump_ratio``: estimate over driving force. Of the raw signals, and
    under ``filtered`` of both through ``force_filter.zero_phase_lowpass`` (``cutoff_hz``).
    """
    driving = np.asarray(run['driving_force'], dtype=float)
    estimate = np.asarray(run['load_force_estimate'], dtype=float)
    result = _tracking_figures(driving, estimate, run)
    result['filtered'] = dict(
        _tracking_figures(_filtered(run, 'driving_force'), _filtered(run, 'load_force_estimate'),
                          run),
        cutoff_hz=force_filter.FORCE_FILTER_CUTOFF)
    return result


def force_velocity_loop(run):
    """
    Return the shape of the true load force against the true velocity (Figs. 3, 5).

    Over the last cycle: ``width_at_zero_velocity_n`` (``metrics.loop_width_at_zero_velocity``,
    positive when the force lags the velocity, a hysteresis loop) and ``peak_force_n``, the
    largest |F_l|.
    """
    first, last = _last_cycle(run)
    force = np.asarray(run['true_load_force'], dtype=float)[first:last]
    velocity = np.asarray(run['true_velocity'], dtype=float)[first:last]
    return {'width_at_zero_velocity_n': metrics.loop_width_at_zero_velocity(force, velocity),
            'peak_force_n': float(np.max(np.abs(force))) if force.size else math.nan}


def physics_metrics(run):
    """
    Return the reproduction's figures of the physics of a simulated run.

    ``pressure_margins`` (``metrics.pressure_margins`` of the true P1, P2),
    ``sum_pressure`` (``metrics.sum_pressure_figures``), ``velocity_reversal``
    (``reversal_metrics``), ``force_velocity_loop`` and ``capacity`` (``core.capacity``),
    and the true error figures (``metrics.true_error_figures``).
    """
    values = run.parameters
    low, high = values['hydraulics.tank_pressure'], values['hydraulics.supply_pressure']
    piston, rod = metrics.pressure_signals(run)
    result = metrics.true_error_figures(run)
    result['pressure_margins'] = metrics.pressure_margins(piston, rod, low, high)
    result['sum_pressure'] = metrics.sum_pressure_figures(run.time, piston, rod,
                                                          run.info.period, low, high)
    if 'reference_velocity' in run:
        result['velocity_reversal'] = reversal_metrics(run)
    if 'true_load_force' in run and 'true_velocity' in run:
        result['force_velocity_loop'] = force_velocity_loop(run)
    result['capacity'] = capacity.capacity(values)
    return result


def run_metrics(run, scenario, defaults, params_file=None):
    """
    Return the metrics.json dictionary of a simulated run.

    Parameters
    ----------
    run : RunData
        A simulation (``simulation.simulate``): ``run.parameters`` are the parameters it ran
        with, the controller's zeroed observer gains included.
    scenario : str
        Its scenario name (``on_slow``).
    defaults : dict
        The default parameters, against which the differing ones are listed.
    params_file : str, optional
        The params file the parameters came from, recorded as given.

    Returns
    -------
    dict
        ``metrics.summary(run)`` (with ``final_estimates`` None for a run without estimates),
        ``scenario``, ``parameters_differing_from_defaults``, ``pressure_limits_pa``,
        ``pressures_within_limits``, ``valve_within_limit``, ``true_load_parameters``, and
        with the observer ``load_force_estimation``, ``load_force_tracking``,
        ``last_cycle_estimate_variation`` and ``estimate_drift``; and ``physics_metrics``.

    """
    values = run.parameters
    summary = metrics.summary(run)
    summary.setdefault('final_estimates', None)
    low, high = values['hydraulics.tank_pressure'], values['hydraulics.supply_pressure']
    summary['scenario'] = {
        'name': scenario, 'controller': run.info.controller,
        'trajectory': values['trajectory.kind'], 'solenoid_on': values['load.solenoid_on'],
        'duration_s': float(run.time[-1] + values['sample_time']),
        'sample_time_s': values['sample_time'], 'params_file': params_file}
    summary['parameters_differing_from_defaults'] = differing_parameters(values, defaults)
    summary['pressure_limits_pa'] = [low, high]
    summary['pressures_within_limits'] = bool(
        summary['min_pressure_pa'] >= low and summary['max_pressure_pa'] <= high)
    summary['valve_within_limit'] = bool(
        summary['max_abs_valve_command_v'] <= values['valve.max_command'])
    if 'load_force_estimate' in run:
        # Only the observer estimates F_l (eq. 26); its b1^, b2^ come with it.
        summary['load_force_estimation'] = load_force_estimation(run)
        summary['load_force_tracking'] = load_force_tracking(run)
        spans = metrics.cycles(run.time, run.info.period)
        summary['last_cycle_estimate_variation'] = last_cycle_variation(run, spans)
        summary['estimate_drift'] = estimate_drift(run, spans)
    summary['true_load_parameters'] = true_load_parameters(values)
    summary.update(physics_metrics(run))
    return summary


def write_metrics(summary, directory):
    """Write ``summary`` as ``directory``/metrics.json (NaN as null); return the path."""
    path = os.path.join(directory, METRICS_FILE)
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(metrics.json_ready(summary), stream, indent=2)
    return path


def simulate_and_write(values, controller, duration, directory, scenario, defaults=None,
                       params_file=None, with_figures=True):
    """
    Run one simulation; write its metrics.json and (``with_figures``) its figures.

    Parameters
    ----------
    values : dict
        Validated flat parameters of the scenario.
    controller : str
        A name of the controller table.
    duration : float
        Simulated time [s], at least one sample.
    directory : str
        Where to write; created if needed.
    scenario : str
        The scenario name recorded in the metrics.
    defaults : dict, optional
        The default parameters (loaded when not given).
    params_file : str, optional
        The params file the values came from.
    with_figures : bool
        Write the run's figures (``plotting.run_figures``).

    Returns
    -------
    tuple
        ``(metrics dict, RunData)``; the dict lists the figures written under ``figures``.

    """
    run = simulation.simulate(values, controller, duration)
    os.makedirs(directory, exist_ok=True)
    summary = run_metrics(run, scenario, config.load_parameters() if defaults is None
                          else defaults, params_file)
    summary['figures'] = plotting.run_figures(run, directory) if with_figures else []
    write_metrics(summary, directory)
    return summary, run
