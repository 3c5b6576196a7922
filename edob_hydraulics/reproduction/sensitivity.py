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
Issue 13: the form of a3' in eq. 29, and the disturbance bounds of Assumption 2.

Four studies of the cascade controller (EDOBNC, DOBNC, NC), each a list of rows (dicts) that
a report can print:

- ``a3_form_table``: last-cycle max / RMS tracking error and valve saturation with a3' as
  eq. 29 has it (``controller.a3_rate_terms: eq29``, the estimate rates in) and without the
  estimate rates (``slow_estimates``);
- ``disturbance_demand``: what d must absorb in each configuration (Assumption 2), run with
  the projection of eq. 15 opened wide so that it does not shape the answer::

      d_needed = F_l - (b1^ sg(x2) x2^2 - b2^ sg(-x2) x2^2)        (eqs. 7, 12)

  with the true load force F_l of the simulation, the measured x2 and the damping estimates
  b1^, b2^ of the run (fixed at their initial values in DOBNC and NC, adapted in EDOBNC);
  also the range d^ itself reaches;
- ``model_demand``: the same from the model alone, along the reference: the lumped d of the
  configuration's design model, ``(b - b_model) x2^2 +- (Fc + H)`` with x2 = xd', where
  b_model is the true b for EDOBNC (the paper's d of eq. 10, once b^ has converged) and the
  initial b^ for DOBNC and NC (fixed there). ``proposed_bounds`` adds a margin to it;
- ``bound_sensitivity``: last-cycle figures of EDOBNC and DOBNC for symmetric bounds;
- ``designed_bounds``: the per-configuration bounds a designer derives without the
  simulated plant (the defaults of ``observer.edob.*``, ``observer.dob.*``).

``report_data`` gathers the last two for ``edob-sim reproduce``, and ``section_lines``
writes them as REPORT.md's disturbance-bounds section.

Each run is ``simulation.simulate`` with the default parameters and the overrides given.
"""

import dataclasses
import math

from edob_hydraulics import display
from edob_hydraulics.core import config, laws, load, metrics, observer, simulation
from edob_hydraulics.core.trajectory import trajectory_from_parameters
from edob_hydraulics.study import engine
import numpy as np

A3_FORMS = ('eq29', 'slow_estimates')
CASCADE_CONTROLLERS = ('edobnc', 'dobnc', 'nc')
TRAJECTORIES = ('slow', 'fast')
SOLENOID = (False, True)
# Bounds of the sensitivity study [N] (docs/MODEL_CHOICES.md): symmetric, +-value.
SENSITIVITY_BOUNDS = (5.0e3, 7.5e3, 1.0e4, 1.5e4, 2.0e4, 3.0e4, 3.5e4, 5.0e4)
# Opened bounds for the demand study [N]: no run reaches them.
OPEN_BOUND = 1.0e6
DURATION = 40.0
# What a designer knows of the load (Section 4), not the simulated plant's parameters.
SECTION4_FRICTION = 2500.0       # [N] "2500 sgn(x2)"
FIG5_HYSTERESIS = 3000.0         # [N] solenoid on, as read from Fig. 5 (docs/MODEL.md section 2)
SOLENOID_DAMPING_FACTOR = 2.0    # "almost twofold" with the solenoid on (Section 4)
BOUND_MARGIN = 1.25              # on the expected |d|, rounded up to BOUND_STEP
BOUND_STEP = 2.5e3               # [N]


def scenario_values(trajectory, solenoid_on, overrides=()):
    """Return the validated parameters of a scenario, with ``overrides`` (``NAME=VALUE``)."""
    return config.load_parameters(overrides=[
        f'trajectory.kind={trajectory}', f'load.solenoid_on={str(bool(solenoid_on)).lower()}',
        *overrides])


def _bounds(value):
    return [f'observer.disturbance_min={-value!r}', f'observer.disturbance_max={value!r}']


def figures(run):
    """Return the last-cycle max / RMS error [m], the saturated fraction and d^'s range [N]."""
    result = metrics.summary(run)
    d_range = result['estimate_ranges'].get('d', [math.nan, math.nan])
    return {'last_cycle_max_abs_error_m': result['last_cycle_max_abs_error_m'],
            'last_cycle_rms_error_m': result['last_cycle_rms_error_m'],
            'valve_saturated_fraction': result['valve_saturated_fraction'],
            'finite': result['finite'], 'd_estimate_min_n': d_range[0],
            'd_estimate_max_n': d_range[1]}


def _scenarios():
    return [(trajectory, solenoid) for trajectory in TRAJECTORIES for solenoid in SOLENOID]


def a3_form_table(duration=DURATION, controllers=CASCADE_CONTROLLERS, overrides=()):
    """Return one row per controller, scenario and a3' form (``controller.a3_rate_terms``)."""
    rows = []
    for trajectory, solenoid in _scenarios():
        for controller in controllers:
            for form in A3_FORMS:
                values = scenario_values(trajectory, solenoid,
                                         [f'controller.a3_rate_terms={form}', *overrides])
                run = simulation.simulate(values, controller, duration)
                rows.append({'controller': controller, 'trajectory': trajectory,
                             'solenoid_on': solenoid, 'a3_rate_terms': form, **figures(run)})
    return rows


def needed_disturbance(run):
    """Return ``F_l - (b1^ sg(x2) x2^2 - b2^ sg(-x2) x2^2)`` [N] per sample: what d must carry."""
    velocity = run['rod_velocity']
    damping = np.array([load.quadratic_damping(v, b1, b2) for v, b1, b2 in zip(
        velocity, run['damping_extend_estimate'], run['damping_retract_estimate'])])
    return run['true_load_force'] - damping


def _scenario_load(values):
    group = ('load.solenoid_on_values.' if values['load.solenoid_on']
             else 'load.solenoid_off_values.')
    return (values[group + 'damping_extend'], values[group + 'damping_retract'],
            values['load.coulomb_friction'] + values[group + 'hysteresis_force'])


def model_demand(values, controller, duration=DURATION):
    """
    Return ``(d_min, d_max)`` [N]: the range of d in the design model of ``controller``.

    ``d = (b1 - b1m) sg(x2) x2^2 - (b2 - b2m) sg(-x2) x2^2 + F_other`` with x2 = xd' and
    ``|F_other| <= Fc + H`` (Coulomb friction plus the hysteresis force of the scenario);
    (b1m, b2m) is the true damping for EDOBNC (its b^ carries the damping) and the initial
    estimates for DOBNC and NC.
    """
    b1, b2, other = _scenario_load(values)
    if controller == 'edobnc':
        b1m, b2m = b1, b2
    else:
        b1m, b2m = values['observer.initial_b1'], values['observer.initial_b2']
    reference = trajectory_from_parameters(values)
    times = np.arange(int(round(duration / values['sample_time']))) * values['sample_time']
    velocity = reference.reference(times)[:, 1]
    parametric = np.where(velocity >= 0.0, (b1 - b1m), -(b2 - b2m)) * velocity * velocity
    return float(parametric.min() - other), float(parametric.max() + other)


def _last_cycle(run):
    ranges = metrics.cycles(np.asarray(run.time, dtype=float), run.info.period)
    return slice(*ranges[-1]) if ranges else slice(None)


def _demand_row(run, values, controller, duration):
    """Return the row of ``disturbance_demand`` of one simulated ``run``."""
    needed = needed_disturbance(run)
    last = _last_cycle(run)
    estimate = run['disturbance_estimate']
    model_min, model_max = model_demand(values, controller, duration)
    return {'needed_min_n': float(needed.min()), 'needed_max_n': float(needed.max()),
            'needed_last_cycle_min_n': float(needed[last].min()),
            'needed_last_cycle_max_n': float(needed[last].max()),
            'estimate_min_n': float(estimate.min()), 'estimate_max_n': float(estimate.max()),
            'model_min_n': model_min, 'model_max_n': model_max}


@dataclasses.dataclass(frozen=True)
class SensitivityRun:
    """One simulation of these studies, as the studies' engine hands it to a worker."""

    run_id: str
    kind: str               # 'demand' or 'figures'
    values: dict
    controller: str
    duration: float


def run_item(item):
    """Simulate ``item``; return its figures (``figures``) or its demand (``_demand_row``)."""
    run = simulation.simulate(item.values, item.controller, item.duration)
    if item.kind == 'demand':
        return _demand_row(run, item.values, item.controller, item.duration)
    return figures(run)


def _failed_item(item, failure):
    return failure


def _run_all(items, running):
    """Return the result of each of ``items``, in order: here, or on the engine ``running``."""
    if running is None:
        return [run_item(item) for item in items]
    results = {}
    for batch in running.results(items, len(items), run_item, _failed_item):
        for item, result in batch:
            if isinstance(result, engine.Failure):
                if isinstance(result.error, Exception):
                    raise result.error
                raise RuntimeError(f'{item.run_id}: {result.reason}')
            results.setdefault(item.run_id, result)
    return [results[item.run_id] for item in items]


def disturbance_demand(duration=DURATION, controllers=CASCADE_CONTROLLERS, overrides=(),
                       running=None):
    """
    Return, per controller and scenario, the range of d it must absorb and of d^ [N].

    Run with the bounds of eq. 15 at +-OPEN_BOUND. ``needed_*``: the range of
    ``needed_disturbance`` over the run and over its last cycle; ``estimate_*``: d^'s;
    ``model_*``: ``model_demand``. ``running``: a started scheduler of the studies' engine
    to run the simulations on (default: one after the other, here).
    """
    keys, items = [], []
    for trajectory, solenoid in _scenarios():
        for controller in controllers:
            values = scenario_values(trajectory, solenoid, [*_bounds(OPEN_BOUND), *overrides])
            keys.append({'controller': controller, 'trajectory': trajectory,
                         'solenoid_on': solenoid})
            items.append(SensitivityRun(f'demand_{len(items)}', 'demand', values, controller,
                                        duration))
    return [dict(key, **result) for key, result in zip(keys, _run_all(items, running))]


def proposed_bounds(rows, margin=1.25, step=2.5e3):
    """
    Return ``{(controller, trajectory, solenoid_on): bound}``: symmetric +-bound [N].

    The bound covers the design model's d (``model_min_n``, ``model_max_n`` of
    ``disturbance_demand``), times ``margin``, rounded up to ``step``.
    """
    return {(row['controller'], row['trajectory'], row['solenoid_on']):
            step * math.ceil(margin * max(-row['model_min_n'], row['model_max_n']) / step)
            for row in rows}


def _round_up(value, margin=BOUND_MARGIN, step=BOUND_STEP):
    return step * math.ceil(margin * value / step)


def designed_bounds(values):
    """
    Return ``{'edob': bound, 'dob': bound}`` [N]: symmetric +-bound of eq. 15 per configuration.

    From what a designer knows, not from the simulated plant: Table 2's b^(0)
    (``observer.initial_b1``, ``initial_b2``), the Section 4 load (SECTION4_FRICTION,
    FIG5_HYSTERESIS, SOLENOID_DAMPING_FACTOR) and the peak speed of the Fig. 6 reference
    (``trajectory.amplitude`` x ``trajectory.slow_angular_frequency``). With b^ adapting
    (EDOB) d is friction plus hysteresis (eq. 10); with b^ fixed at b^(0) (DOB) it also
    carries (b - b^(0)) x2^2, b = SOLENOID_DAMPING_FACTOR b^(0) at the peak speed. Each
    times BOUND_MARGIN, rounded up to BOUND_STEP.
    """
    speed = values['trajectory.amplitude'] * values['trajectory.slow_angular_frequency']
    other = SECTION4_FRICTION + FIG5_HYSTERESIS
    parametric = ((SOLENOID_DAMPING_FACTOR - 1.0) * speed * speed
                  * max(values['observer.initial_b1'], values['observer.initial_b2']))
    return {'edob': _round_up(other), 'dob': _round_up(parametric + other)}


def bound_sensitivity(bounds=SENSITIVITY_BOUNDS, duration=DURATION,
                      controllers=('edobnc', 'dobnc'), overrides=(), running=None):
    """Return one row per bound, controller and scenario: ``figures`` with +-bound [N]."""
    keys, items = [], []
    for bound in bounds:
        for trajectory, solenoid in _scenarios():
            for controller in controllers:
                values = scenario_values(trajectory, solenoid, [*_bounds(bound), *overrides])
                keys.append({'bound_n': bound, 'controller': controller,
                             'trajectory': trajectory, 'solenoid_on': solenoid})
                items.append(SensitivityRun(f'bound_{len(items)}', 'figures', values,
                                            controller, duration))
    return [dict(key, **result) for key, result in zip(keys, _run_all(items, running))]


def report_data(duration=DURATION, bounds=SENSITIVITY_BOUNDS, running=None):
    """
    Return what REPORT.md's disturbance-bounds section shows (JSON-ready).

    ``demand``: ``disturbance_demand`` with ``proposed_bound_n`` per row (``proposed_bounds``);
    ``sensitivity``: ``bound_sensitivity`` over ``bounds``; the defaults' bounds and the
    duration. ``running``: a started scheduler of the studies' engine (``edob-sim
    reproduce`` shares its own), else every simulation here.
    """
    values = config.load_parameters()
    demand = disturbance_demand(duration, running=running)
    proposed = proposed_bounds(demand)
    for row in demand:
        row['proposed_bound_n'] = proposed[(row['controller'], row['trajectory'],
                                            row['solenoid_on'])]
    return {'duration_s': duration, 'demand': demand,
            'sensitivity': bound_sensitivity(bounds, duration, running=running),
            'default_bounds_n': [values['observer.disturbance_min'],
                                 values['observer.disturbance_max']],
            'configuration_bounds_n': {
                configuration: [values[low], values[high]] for configuration, (low, high)
                in observer.VARIANT_DISTURBANCE_BOUNDS.items()},
            'designed_bounds_n': designed_bounds(values)}


def _case(row):
    return f'{"on" if row["solenoid_on"] else "off"}_{row["trajectory"]}'


def _kn(value):
    return display.MISSING if value is None else f'{value * display.KN_PER_N:.1f}'


def section_lines(data):
    """Return REPORT.md's section on the disturbance bounds from ``report_data``'s content."""
    low, high = data['default_bounds_n']
    per = data.get('configuration_bounds_n', {})
    per_text = ''.join(f', {name.upper()} [{_kn(pair[0])}, {_kn(pair[1])}] kN'
                       for name, pair in per.items())
    designed = data.get('designed_bounds_n', {})
    designed_text = ', '.join(f'{name.upper()} +-{_kn(value)} kN'
                              for name, value in designed.items())
    lines = ['', '## Disturbance bounds (Assumption 2, eq. 15)', '',
             f'The paper gives no dmin, dmax. The defaults: common [{_kn(low)}, {_kn(high)}] '
             f'kN{per_text} (docs/MODEL_CHOICES.md)'
             + (f'; derived from the nominal model, Table 2 and Section 4 alone: '
                f'{designed_text}' if designed_text else '')
             + '. What d must absorb per configuration (ideal plant, '
             f'{data["duration_s"]:g} s, the bounds opened so that they shape nothing): from '
             'the design model along the reference ((b - b_model) x2^2 +- (Fc + H); b_model '
             'the true b for EDOBNC, the initial b^ for DOBNC and NC), and in the run '
             '(F_l - b^ x2^2); the bound Assumption 2 asks of each (the model demand x 1.25, '
             'rounded up to 2.5 kN). [kN]', '']
    header = ['case', 'controller', 'model d min .. max', 'run d min .. max',
              'd^ min .. max', 'bound +-']
    rows = [[_case(row), laws.label(row['controller']),
             f'{_kn(row["model_min_n"])} .. {_kn(row["model_max_n"])}',
             f'{_kn(row["needed_min_n"])} .. {_kn(row["needed_max_n"])}',
             f'{_kn(row["estimate_min_n"])} .. {_kn(row["estimate_max_n"])}',
             _kn(row['proposed_bound_n'])] for row in data['demand']]
    lines += display.markdown_table(header, rows)
    cases = list(dict.fromkeys(_case(row) for row in data['sensitivity']))
    controllers = list(dict.fromkeys(row['controller'] for row in data['sensitivity']))
    lines += ['', 'Sensitivity: last-cycle RMS error [mm] with symmetric bounds +-B (the same '
                  'runs otherwise; a `*` marks a run whose d^ reached a bound):', '']
    header = ['B [kN]'] + [f'{case} {laws.label(name)}' for case in cases
                           for name in controllers]
    by_key = {(row['bound_n'], _case(row), row['controller']): row
              for row in data['sensitivity']}
    rows = []
    for bound in dict.fromkeys(row['bound_n'] for row in data['sensitivity']):
        cells = [_kn(bound)]
        for case in cases:
            for name in controllers:
                row = by_key[(bound, case, name)]
                rms = row['last_cycle_rms_error_m']
                at_bound = (row['d_estimate_max_n'] is not None and row['d_estimate_min_n']
                            is not None and max(abs(row['d_estimate_min_n']),
                                                abs(row['d_estimate_max_n'])) >= bound * 0.999)
                cells.append(display.MISSING if rms is None else
                             f'{rms * display.MM_PER_M:.4f}' + ('*' if at_bound else ''))
        rows.append(cells)
    lines += display.markdown_table(header, rows)
    return lines
