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
From one or more recordings to a plant profile: the fits, their validation, the files.

``identify(paths, out, ...)`` reads every bag (recordings.read, refused with one line where
it cannot be identified from), holds out data for validation (the last bag when there are
several, else the last ``holdout`` fraction of the one), fits the valve and the hydraulics
(hydraulic_fit) and the load with both hysteresis models (load_fit), chooses the model of
the smaller held-out force-balance error, and validates the identified plant on the
held-out data:

- k-step-ahead prediction (k = 50 ms): from the recorded state at a start sample (x1, the
  differentiated v, P1, P2, the hysteresis state and the spool along the recording), the
  identified plant (core.plant.step, the very plant of edob-sim) is run open loop under the
  recorded commands for k; the errors of x1, P1 and P2 at its end, over every start;
- the closed-loop replay: edob-sim's closed loop (core.simulation) on the identified
  profile, with the recorded reference (as a trajectory CSV) and the controller the bag
  names, compared with the recording.

It writes ``profile.yaml`` (profile_yaml.py), ``identification.json``, ``REPORT.md`` and the
figures (report.py).
"""

import dataclasses
import json
import math
import os

from edob_hydraulics.core import config, plant
from edob_hydraulics.identification import hydraulic_fit, load_fit, numerics, profile_yaml
from edob_hydraulics.identification import recordings, report
from edob_hydraulics.identification.errors import IdentificationError
import numpy as np

PREDICTION_HORIZON = 0.050     # [s] k of the k-step-ahead prediction
PREDICTION_STRIDE = 0.020      # [s] between its start samples
HOLDOUT = 0.3                  # fraction of a single recording held out for validation
HAC_SECONDS = 0.1              # [s] of residual correlation allowed for in the errors
JSON_FILE = 'identification.json'
GEOMETRY = ('cylinder.mass', 'cylinder.piston_area', 'cylinder.annulus_area',
            'cylinder.dead_volume_piston', 'cylinder.dead_volume_rod',
            'hydraulics.tank_pressure', 'hydraulics.supply_pressure')


def geometry_of(values):
    """Return the known cylinder of the params: ``{mass, piston_area, ...}``."""
    return {name.split('.')[-1]: values[name] for name in GEOMETRY}


@dataclasses.dataclass
class Result:
    """What ``identify`` found: the fits, the chosen model, the validation, the files."""

    hydraulics: object
    loads: dict
    chosen: str
    validation: dict
    files: dict
    summary: dict


def split(segments, holdout=HOLDOUT):
    """Return ``(fit segments, validation segments)``: the last bag, or the last part."""
    if len(segments) > 1:
        return segments[:-1], segments[-1:]
    only = segments[0]
    cut = int(round(len(only) * (1.0 - holdout)))
    return [only.part(0, cut)], [only.part(cut, len(only))]


def identify(paths, out, base_files=None, controller=None, holdout=HOLDOUT, replay=True):
    """
    Identify the plant of the bags ``paths``; write the files into ``out``; return a Result.

    Parameters
    ----------
    paths : sequence of str
        Bags of the topic contract.
    out : str
        Output directory (created).
    base_files : list of str, optional
        Params files of the known cylinder (geometry, mass, Ps) and of the controller's
        gains for the replay: the package's defaults, then these.
    controller : str, optional
        The controller of the replay; the bag's (custom_data) by default, else edobnc.
    holdout : float
        Fraction of a single recording held out for validation.
    replay : bool
        Run the closed-loop replay.

    Raises
    ------
    RefusedRecording
        A bag that cannot be identified from (one line naming what is missing).
    IdentificationError
        The identified values do not make a valid profile.

    """
    base = config.load_parameters(base_files)
    geometry = geometry_of(base)
    segments = [recordings.check(part) for path in paths
                for part in recordings.read_parts(path, geometry['supply_pressure'])]
    rates = {segment.sample_time for segment in segments}
    if len(rates) > 1:
        raise recordings.RefusedRecording('the bags have different sample times: '
                                          + ', '.join(f'{rate:g} s' for rate in sorted(rates)))
    fitting, held_out = split(segments, holdout)
    for segment in fitting + held_out:
        recordings.check(segment, min_duration=recordings.MIN_DURATION / 2.0)
    dt = segments[0].sample_time
    hac = max(1, int(round(HAC_SECONDS / dt)))
    hydraulics = hydraulic_fit.fit(
        [hydraulic_fit.prepare(s, geometry) for s in fitting], geometry, hac,
        static_list=[hydraulic_fit.prepare(s, geometry, hydraulic_fit.STATIC_HALF_WIDTH)
                     for s in fitting])
    fit_signals = [load_fit.prepare(s, geometry) for s in fitting]
    check_signals = [load_fit.prepare(s, geometry) for s in held_out]
    loads = {}
    for model in load_fit.MODELS:
        loads[model] = load_fit.fit(fit_signals, model, hac)
        loads[model].validation_rms = load_fit.validation_rms(loads[model], check_signals)
    chosen = min(loads, key=lambda model: loads[model].validation_rms)
    solenoid = next((s.solenoid_on for s in segments if s.solenoid_on is not None),
                    base['load.solenoid_on'])
    os.makedirs(out, exist_ok=True)
    text, overrides = profile_yaml.profile_text(
        hydraulics, loads[chosen], base, solenoid, noise=noise_levels(segments, dt),
        velocity=velocity_source(segments))
    profile_path = os.path.join(out, profile_yaml.PROFILE_FILE)
    with open(profile_path, 'w', encoding='utf-8') as stream:
        stream.write(text)
    try:
        identified = config.load_parameters(list(base_files or ()) + [profile_path])
    except config.ParameterError as error:
        raise IdentificationError(f'the identified profile is not valid: {error}') from None
    # The profile fills the recorded solenoid state's load values and leaves the state to
    # the run (edob-sim run --solenoid, reproduce's scenarios); the validation is that state.
    identified['load.solenoid_on'] = bool(solenoid)
    validation = {}
    for model, fitted in loads.items():
        values = dict(identified)
        values.update(profile_yaml.load_overrides(fitted, solenoid))
        validation[model] = {'force_balance_rms_n': fitted.validation_rms,
                             'prediction': predict(held_out, values, hydraulics, fitted)}
    chosen_values = identified
    if replay:
        validation['replay'] = report.replay(segments, held_out, chosen_values, out,
                                             controller)
    result = Result(hydraulics=hydraulics, loads=loads, chosen=chosen, validation=validation,
                    files={'profile': profile_path}, summary={})
    result.summary = summary(result, paths, solenoid, overrides)
    # samples the bags lacked (a few lost on the way to the recorder), filled in linearly
    result.summary['samples_filled'] = {segment.path: segment.filled for segment in segments}
    result.summary['_geometry'] = geometry
    result.files.update(report.write(result, held_out, out))
    with open(os.path.join(out, JSON_FILE), 'w', encoding='utf-8') as stream:
        json.dump(_json_ready(result.summary), stream, indent=2, allow_nan=False)
    result.files['json'] = os.path.join(out, JSON_FILE)
    return result


def noise_levels(segments, dt):
    """Return ``{position, pressure}`` noise std [m, Pa]: the residual of a smooth fit."""
    filter_ = numerics.SavitzkyGolay(max(3, int(round(0.01 / dt))), dt)
    position, pressure = [], []
    for segment in segments:
        position.append(filter_.trim(segment.position) - filter_.apply(segment.position))
        pressure.append(filter_.trim(segment.piston_pressure)
                        - filter_.apply(segment.piston_pressure))
    # the residual of a cubic over 2M + 1 samples keeps 1 - (d + 1) / (2M + 1) of the variance
    keep = math.sqrt(1.0 - 4.0 / (2 * filter_.half_width + 1))
    return {'position': float(np.std(np.concatenate(position)) / keep),
            'pressure': float(np.std(np.concatenate(pressure)) / keep)}


def velocity_source(segments):
    """Return whether the recorded velocity is the backward difference of the position."""
    for segment in segments:
        difference = np.diff(segment.position) / segment.sample_time
        recorded = segment.recorded_velocity[1:]
        scale = max(float(np.max(np.abs(recorded))), 1e-9)
        if np.max(np.abs(difference - recorded)) > 1e-6 * scale:
            return False
    return True


def predict(held_out, values, hydraulics, fitted, horizon=PREDICTION_HORIZON,
            stride=PREDICTION_STRIDE):
    """
    Return the k-step-ahead prediction errors on ``held_out`` with the plant of ``values``.

    Returns ``{'rms': {position_m, piston_pressure_pa, rod_pressure_pa}, 'starts': n,
    'horizon_s': k, 'traces': (time, predicted x1, P1, P2) of one segment}``.
    """
    p = plant.plant_params(values)
    errors = {'position_m': [], 'piston_pressure_pa': [], 'rod_pressure_pa': []}
    traces = None
    for segment in held_out:
        dt = segment.sample_time
        steps = int(round(horizon / dt))
        states = _state_estimates(segment, values, hydraulics, fitted)
        delay = values['computation_delay_samples']
        starts = range(states['first'], len(segment) - steps - states['first'],
                       max(1, int(round(stride / dt))))
        predicted_at, predicted = [], []
        for start in starts:
            state = np.zeros(plant.STATE_SIZE)
            index = start - states['first']
            state[plant.ROD_POSITION] = segment.position[start]
            state[plant.ROD_VELOCITY] = states['velocity'][index]
            state[plant.PISTON_PRESSURE] = states['piston_pressure'][index]
            state[plant.ROD_PRESSURE] = states['rod_pressure'][index]
            state[plant.HYSTERESIS] = states['hysteresis'][index]
            state[plant.SPOOL] = states['spool'][index]
            state[plant.SPOOL_RATE] = states['spool_rate'][index]
            for k in range(steps):
                plant.step(state, segment.command[start + k - delay], p)
            end = start + steps
            errors['position_m'].append(state[plant.ROD_POSITION] - segment.position[end])
            errors['piston_pressure_pa'].append(state[plant.PISTON_PRESSURE]
                                                - segment.piston_pressure[end])
            errors['rod_pressure_pa'].append(state[plant.ROD_PRESSURE]
                                             - segment.rod_pressure[end])
            predicted_at.append(segment.time[end])
            predicted.append(state[:4].copy())
        if traces is None and predicted:
            traces = {'time': np.asarray(predicted_at), 'state': np.asarray(predicted),
                      'segment': segment}
    if not errors['position_m']:
        raise IdentificationError('the held-out data are too short for the '
                                  f'{horizon * 1e3:g} ms prediction')
    rms = {name: float(np.sqrt(np.mean(np.square(found)))) for name, found in errors.items()}
    return {'rms': rms, 'starts': len(errors['position_m']), 'horizon_s': horizon,
            'traces': traces}


def _state_estimates(segment, values, hydraulics, fitted):
    """Return the plant's state along the recording, where the differentiator gives it."""
    dt = segment.sample_time
    half = max(3, int(round(hydraulic_fit.HALF_WIDTH / dt)))
    filter_ = numerics.SavitzkyGolay(half, dt)
    velocity = filter_.apply(segment.position, 1)
    valve = hydraulics.valve
    command = np.asarray(segment.command, dtype=float)
    delayed = np.concatenate([np.full(valve.delay, command[0]),
                              command[:command.size - valve.delay]])
    spool = hydraulic_fit.Valve(0, valve.bias, valve.deadband, valve.omega).spool(
        delayed, dt, segment.max_command)
    spool_rate = np.gradient(spool, dt) if valve.omega > 0.0 else np.zeros(spool.size)
    band = fitted.values['friction_velocity_band']
    if fitted.model == load_fit.BOUC_WEN:
        hysteresis = numerics.bouc_wen_state(velocity, dt,
                                             fitted.values['hysteresis_length'], 0.0)
    else:
        extend, retract = load_fit._damping(velocity)
        static = (fitted.values['damping_extend'] * extend
                  + fitted.values['damping_retract'] * retract)
        hysteresis = numerics.first_order_lag(static, dt,
                                              fitted.values['maxwell_time_constant'])
    del band
    # the hysteresis needs its history: start the predictions a travel of it later
    return {'first': half, 'velocity': velocity,
            'piston_pressure': filter_.apply(segment.piston_pressure),
            'rod_pressure': filter_.apply(segment.rod_pressure),
            'hysteresis': hysteresis, 'spool': filter_.trim(spool),
            'spool_rate': filter_.trim(spool_rate)}


def summary(result, paths, solenoid, overrides):
    """Return the JSON-ready summary of ``result`` (identification.json)."""
    hydraulics = result.hydraulics

    def entry(value, error, source, identified=True, unit=''):
        found = {'value': value, 'standard_error': error, 'unit': unit, 'source': source}
        if identified is not True:
            found['identified'] = False
            found['why'] = identified
        return found

    valve = {}
    for name, unit in (('null_bias', 'V'), ('deadband', 'V'), ('natural_frequency', 'rad/s'),
                       ('computation_delay_samples', 'samples')):
        valve[name] = entry(hydraulics.values[name], hydraulics.standard_errors[name],
                            hydraulic_fit.SOURCE, hydraulics.identified.get(name, True), unit)
    hydraulic = {}
    for name, unit in (('bulk_modulus', 'Pa'), ('leakage_coefficient', 'm^3/(s Pa)'),
                       ('flow_gain_piston', 'm^3/(s V sqrt(Pa))'),
                       ('flow_gain_rod', 'm^3/(s V sqrt(Pa))')):
        hydraulic[name] = entry(hydraulics.values[name], hydraulics.standard_errors[name],
                                hydraulic_fit.SOURCE, hydraulics.identified.get(name, True),
                                unit)
    loads = {}
    for model, fitted in result.loads.items():
        loads[model] = {
            'values': {name: entry(value, fitted.standard_errors[name], load_fit.SOURCE,
                                   unit=load_fit.UNITS.get(name, ''))
                       for name, value in fitted.values.items()},
            'least_squares_without_instruments': fitted.ols,
            'fit_residual_rms_n': fitted.residual_rms,
            'validation': {key: value for key, value in result.validation[model].items()
                           if key != 'prediction'},
            'prediction_rms': result.validation[model]['prediction']['rms']}
    validation = {'chosen_model': result.chosen,
                  'chosen_by': 'the smaller RMS of the force balance on the held-out data'}
    if 'replay' in result.validation:
        validation['replay'] = {key: value for key, value in result.validation['replay'].items()
                                if key not in ('run', 'segment')}
    return {'bags': [str(path) for path in paths], 'solenoid_on': solenoid,
            'valve': valve, 'hydraulics': hydraulic, 'load': loads,
            'validation': validation, 'profile_overrides': overrides,
            'hydraulic_residual': {'rms': hydraulics.residual_rms,
                                   'static_valve_rms': hydraulics.residual_static}}


def _json_ready(value):
    """Return ``value`` with non-finite floats as None and numpy scalars as Python's."""
    if isinstance(value, dict):
        return {str(key): _json_ready(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(item) for item in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
