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
The paper's claims, as data: what Guo et al. (2015) say, as conditions on measured numbers.

A claim (Claim) is a text, its source in the paper and conditions (Condition) on metrics of
the runs of the matrix. A Quantity is one metric (a dotted path into a run's metrics.json)
of one run, named by scenario and controller; either may be ANY, and the condition must then
hold in every run that matches. ``verdict`` decides the claims; nothing here measures or
formats.

The paper gives no numbers for its qualitative claims ("alike", "well estimated"); the
criteria below are how they are read here. A claim of Section 4 (the simulation) names the
runs of the ``ideal`` plant (scenario names such as ``on_slow``), one of Section 5 (the
experiments) those of the ``rig`` plant (``rig_on_slow``; ``matrix.cases``).
"""

import dataclasses

from edob_hydraulics.reproduction import variants
from edob_hydraulics.reproduction.force_filter import FORCE_FILTER_TEXT

ALIKE_FACTOR = 1.25            # "alike", "almost unchanged": within 25 % of each other
NONCONSTANT_FRACTION = 0.01    # an estimate that still moves by > 1 % of its mean per cycle
LOAD_ESTIMATE_FRACTION = 0.1   # "well estimated": RMS error below 10 % of the RMS load force
# [m] slow, solenoid on, EDOBNC last-cycle max |e|: a stated engineering bound (the paper
# gives no number for Fig. 9)
MAX_ERROR_BOUND = 2.0e-4
PRESSURE_MARGIN_FRACTION = 0.01  # P1, P2 keep 1 % of Ps - Pt (0.25 MPa) away from Pt and Ps
REVERSAL_FACTOR = 1.1          # "relatively large": 10 % above the other reversal's max |e|
SUM_PRESSURE_MARGIN = 0.05     # P1 + P2 keeps 5 % of 2 (Ps - Pt) away from 2 Pt and 2 Ps
SUM_PRESSURE_DRIFT = 0.01      # and its cycle mean moves by < 1 % of Ps per cycle at the end
FORCE_FOLLOW_FRACTION = 0.1    # Fig. 17: RMS(F_d - F_l^) below 10 % of RMS(F_d)
TWOFOLD = (1.5, 2.5)           # "nearly twofold": a ratio within these

ANY = '*'
RELATIONS = ('<', '<=', '>', '>=', '==')

RMS = 'rms_error_m'
PEAK = 'max_abs_error_m'
LAST_PEAK = 'last_cycle_max_abs_error_m'
LAST_RMS = 'last_cycle_rms_error_m'


@dataclasses.dataclass(frozen=True)
class Quantity:
    """
    A measured number: ``metric`` of the run of ``controller`` in ``scenario``.

    Attributes
    ----------
    scenario : str
        A scenario name (``on_slow``) or ANY.
    controller : str
        A name of the controller table (``edobnc``) or ANY.
    metric : str
        A dotted path into the run's metrics.json: ``per_cycle.2.rms_error_m`` is the RMS
        error of the third cycle.

    """

    scenario: str
    controller: str
    metric: str

    @property
    def wildcard(self):
        """Return whether the quantity names several runs (ANY scenario or controller)."""
        return ANY in (self.scenario, self.controller)

    def label(self, scenario=None, controller=None):
        """Return a readable name, e.g. ``on_slow EDOBNC rms_error_m``, of one matching run."""
        return (f'{scenario or self.scenario} {variants.label(controller or self.controller)} '
                f'{self.metric}')


@dataclasses.dataclass(frozen=True)
class Condition:
    """
    ``left relation factor * right``; ``right`` is a Quantity or a constant (SI, or a bool).

    Raises
    ------
    ValueError
        ``relation`` is not one of RELATIONS.

    """

    left: Quantity
    relation: str
    right: object
    factor: float = 1.0

    def __post_init__(self):
        """Refuse an unknown relation when the claim is written, not when it is decided."""
        if self.relation not in RELATIONS:
            raise ValueError(f'relation {self.relation!r} is not one of {", ".join(RELATIONS)}')


@dataclasses.dataclass(frozen=True)
class Claim:
    """
    One of the paper's claims.

    ``conditions`` must all hold for the claim to be HELD; ``context`` quantities are shown
    beside the deciding numbers but decide nothing; ``note`` says why the criterion is
    what it is (shown in the report).
    """

    text: str
    source: str
    conditions: tuple
    context: tuple = ()
    note: str = ''


def _q(scenario, controller, metric):
    return Quantity(scenario, controller, metric)


def _better(scenario, winner, losers, metric):
    """Return the conditions ``winner < loser`` in ``metric`` for every loser."""
    return tuple(Condition(_q(scenario, winner, metric), '<', _q(scenario, loser, metric))
                 for loser in losers)


def _alike(scenario, first, second, metric):
    """Return the conditions that ``first`` and ``second`` are within ALIKE_FACTOR."""
    return (Condition(_q(scenario, first, metric), '<=', _q(scenario, second, metric),
                      ALIKE_FACTOR),
            Condition(_q(scenario, second, metric), '<=', _q(scenario, first, metric),
                      ALIKE_FACTOR))


def _saturation(scenario, controllers):
    return tuple(_q(scenario, name, 'valve_saturated_fraction') for name in controllers)


def _each(scenarios, controller, metric, relation, right):
    """Return ``metric relation right`` in every listed scenario (controller may be ANY)."""
    return tuple(Condition(_q(scenario, controller, metric), relation, right)
                 for scenario in scenarios)


RIG_SLOW = ('rig_off_slow', 'rig_on_slow')
SLOW = ('off_slow', 'on_slow') + RIG_SLOW
FEASIBLE_FAST = 'rig_on_fast_damping1.5x'
INFEASIBLE_FAST = 'rig_on_fast'
REVERSAL = 'velocity_reversal.measured.'
PAPER_CONTROLLERS = ('edobnc', 'dobnc', 'nc', 'pi')
_TRACKING = 'load_force_tracking.filtered.'

CLAIMS = (
    Claim('Solenoid off: EDOBNC and DOBNC beat NC (RMS error)', 'Section 4, Fig. 7',
          _better('off_slow', 'edobnc', ['nc'], RMS) + _better('off_slow', 'dobnc', ['nc'], RMS),
          (_q('off_slow', 'edobnc', PEAK), _q('off_slow', 'dobnc', PEAK),
           _q('off_slow', 'nc', PEAK))),
    Claim(f'Solenoid off: EDOBNC and DOBNC perform alike (RMS error within a factor '
          f'{ALIKE_FACTOR:g})', 'Section 4, Figs. 7, 13',
          _alike('off_slow', 'edobnc', 'dobnc', RMS)),
    Claim('Solenoid on: EDOBNC beats DOBNC and NC, and DOBNC beats NC (RMS and max error)',
          'Section 4, Figs. 9, 18',
          _better('on_slow', 'edobnc', ['dobnc', 'nc'], RMS)
          + _better('on_slow', 'dobnc', ['nc'], RMS)
          + _better('on_slow', 'edobnc', ['dobnc', 'nc'], PEAK)),
    Claim(f'Solenoid on, slow: EDOBNC last-cycle max error <= {MAX_ERROR_BOUND * 1e3:g} mm',
          'Section 4, Fig. 9; a stated engineering bound (paper gains, 1 ms sampling)',
          (Condition(_q('on_slow', 'edobnc', LAST_PEAK), '<=', MAX_ERROR_BOUND),), (),
          f'The paper gives no number for Fig. 9; {MAX_ERROR_BOUND * 1e3:g} mm is the bound '
          "this reproduction holds the paper's gains to on its simulation."),
    Claim('Solenoid on: the tracking error improves with the adaptation over the first two '
          'cycles (3rd-cycle RMS below 1st-cycle RMS)', 'Section 4, Fig. 9',
          (Condition(_q('on_slow', 'edobnc', 'per_cycle.2.rms_error_m'), '<',
                     _q('on_slow', 'edobnc', 'per_cycle.0.rms_error_m')),),
          (_q('on_slow', 'edobnc', 'per_cycle.0.max_abs_error_m'),
           _q('on_slow', 'edobnc', 'per_cycle.2.max_abs_error_m'))),
    Claim('The estimates stay bounded: finite, d^ within [dmin, dmax] (eq. 15), both plants',
          'Sections 4, 5, Figs. 8, 10, 14, 19',
          tuple(Condition(_q(ANY, 'edobnc', f'estimates_bounded.{name}'), '==', True)
                for name in ('b1', 'b2', 'd')),
          (_q('on_slow', 'edobnc', 'estimate_ranges.d'),
           _q('rig_on_slow', 'edobnc', 'estimate_ranges.d'))),
    Claim(f'Solenoid on: b1^ and b2^ do not converge to constants but keep moving in limit '
          f'cycles (last-cycle peak-to-peak above {NONCONSTANT_FRACTION:.0%} of the mean)',
          'Section 4, Figs. 10, 19',
          tuple(Condition(_q('on_slow', 'edobnc', f'last_cycle_estimate_variation.{name}'),
                          '>', NONCONSTANT_FRACTION) for name in ('b1', 'b2')),
          (_q('on_slow', 'edobnc', 'final_estimates.b1'),
           _q('on_slow', 'edobnc', 'true_load_parameters.b1'),
           _q('on_slow', 'edobnc', 'final_estimates.b2'),
           _q('on_slow', 'edobnc', 'true_load_parameters.b2'))),
    Claim('Solenoid on: the estimates approach limit cycles (the change of the cycle mean of '
          'b1^, b2^ shrinks from the first to the last pair of cycles)',
          'Section 4, Figs. 10, 19',
          tuple(Condition(_q('on_slow', 'edobnc', f'estimate_drift.{name}.last'), '<',
                          _q('on_slow', 'edobnc', f'estimate_drift.{name}.first'))
                for name in ('b1', 'b2')),
          tuple(_q('on_slow', 'edobnc', f'estimate_drift.{name}.cycle_means')
                for name in ('b1', 'b2'))),
    Claim('EDOBNC beats PI (RMS and max error), solenoid off and on', 'Section 5, Figs. 13, 18',
          _better('rig_off_slow', 'edobnc', ['pi'], RMS)
          + _better('rig_on_slow', 'edobnc', ['pi'], RMS)
          + _better('rig_off_slow', 'edobnc', ['pi'], PEAK)
          + _better('rig_on_slow', 'edobnc', ['pi'], PEAK)),
    Claim(f'Switching the solenoid on increases the errors of PI and DOBNC (RMS) while EDOBNC '
          f'stays almost unchanged (last-cycle max error within a factor {ALIKE_FACTOR:g})',
          'Section 5, Fig. 18',
          (Condition(_q('rig_on_slow', 'pi', RMS), '>', _q('rig_off_slow', 'pi', RMS)),
           Condition(_q('rig_on_slow', 'dobnc', RMS), '>', _q('rig_off_slow', 'dobnc', RMS)),
           Condition(_q('rig_on_slow', 'edobnc', LAST_PEAK), '<=',
                     _q('rig_off_slow', 'edobnc', LAST_PEAK), ALIKE_FACTOR)),
          (_q('rig_off_slow', 'edobnc', RMS), _q('rig_on_slow', 'edobnc', RMS),
           _q('rig_off_slow', 'pi', PEAK), _q('rig_on_slow', 'pi', PEAK),
           _q('rig_off_slow', 'dobnc', PEAK), _q('rig_on_slow', 'dobnc', PEAK))),
    Claim(f'The load force is well estimated: RMS(F_l^ - F_l) below '
          f'{LOAD_ESTIMATE_FRACTION:.0%} of RMS(F_l), both through the {FORCE_FILTER_TEXT}, '
          f'EDOBNC, solenoid off and on', 'Section 5, Figs. 17, 20',
          _each(RIG_SLOW, 'edobnc', 'load_force_estimation.filtered.relative_rms_error', '<',
                LOAD_ESTIMATE_FRACTION),
          tuple(_q(scenario, 'edobnc', 'load_force_estimation.relative_rms_error')
                for scenario in RIG_SLOW)
          + (_q('off_slow', 'edobnc', 'load_force_estimation.filtered.relative_rms_error'),
             _q('on_slow', 'edobnc', 'load_force_estimation.filtered.relative_rms_error')),
          'Decided on the filtered forces, as Figs. 17, 20 show them; the raw ones '
          '(relative_rms_error without filtered) are shown beside them and decide nothing.'),
    Claim(f'P1, P2 and u stay bounded as assumed: on the slow reference, EDOBNC, DOBNC, NC '
          f'and PI keep P1 and P2 at least {PRESSURE_MARGIN_FRACTION:.0%} of Ps - Pt away from '
          f"Pt and Ps, never need the plant's pressure clamp and never saturate the valve",
          'Section 5, Figs. 15, 16; Assumption 1',
          tuple(condition for name in PAPER_CONTROLLERS for condition in
                _each(RIG_SLOW, name, 'pressure_margins.min_fraction', '>',
                      PRESSURE_MARGIN_FRACTION)
                + _each(RIG_SLOW, name, 'pressure_clamp_fraction', '<=', 0.0)
                + _each(RIG_SLOW, name, 'valve_saturated_fraction', '<=', 0.0))
          + (Condition(_q(ANY, ANY, 'finite'), '==', True),),
          (_q(INFEASIBLE_FAST, 'edobnc', 'pressure_margins.min_fraction'),
           _q(INFEASIBLE_FAST, 'edobnc', 'pressure_clamp_fraction'),
           _q(INFEASIBLE_FAST, 'edobnc', 'valve_saturated_fraction'),
           _q('rig_on_slow', 'arc', 'valve_saturated_fraction'),
           _q('rig_on_slow', 'obcc', 'valve_saturated_fraction')),
          'The plant clamps P1, P2 to [Pt, Ps] and u is limited by construction, so "within '
          'the limits" cannot fail; the margins, the clamp time and the saturation can. The '
          'paper shows EDOBNC (Figs. 15, 16); its baselines are held to the same. The '
          'infeasible fast case and our ARC, OBCC reconstructions are shown for contrast.'),
    Claim('Fast trajectory, solenoid on: EDOBNC has a smaller tracking error than DOBNC and PI '
          '(RMS and max error), decided at 1.5x the solenoid-off damping, where the cylinder '
          'has the force the reference needs',
          'Section 5, Fig. 21',
          _better(FEASIBLE_FAST, 'edobnc', ['dobnc', 'pi'], RMS)
          + _better(FEASIBLE_FAST, 'edobnc', ['dobnc', 'pi'], PEAK)
          + tuple(Condition(_q(FEASIBLE_FAST, 'edobnc', f'capacity.{direction}.feasible'),
                            '==', True) for direction in ('extend', 'retract')),
          (_q(FEASIBLE_FAST, 'edobnc', 'capacity.retract.load_force_n'),
           _q(FEASIBLE_FAST, 'edobnc', 'capacity.retract.available_force_n'))
          + _saturation(FEASIBLE_FAST, ('edobnc', 'dobnc', 'pi'))
          + (_q(INFEASIBLE_FAST, 'edobnc', 'capacity.retract.load_force_n'),
             _q(INFEASIBLE_FAST, 'edobnc', 'capacity.retract.available_force_n'))
          + tuple(_q(INFEASIBLE_FAST, name, metric) for name in ('edobnc', 'dobnc', 'pi')
                  for metric in (RMS, PEAK, 'valve_saturated_fraction')),
          "At the paper's twofold damping (rig_on_fast) retracting at the peak speed needs "
          'more force than Ps A2 - Pt A1: that case is infeasible and is shown, not decided. '
          'At 1.5x the valve saturation is shown, not a condition: the force margin at the '
          "peak speed is small, and the acceleration and the controllers' transients add "
          'to it.'),
    Claim(f'ARC performs close to EDOBNC (RMS error within a factor {ALIKE_FACTOR:g}), '
          f'solenoid on, slow', 'Section 5, Fig. 22',
          _alike('rig_on_slow', 'arc', 'edobnc', RMS),
          (_q('rig_on_slow', 'arc', PEAK), _q('rig_on_slow', 'edobnc', PEAK))),
    Claim('OBCC has the largest error of EDOBNC, ARC and OBCC, solenoid on, slow',
          'Section 5, Fig. 22',
          tuple(Condition(_q('rig_on_slow', other, RMS), '<', _q('rig_on_slow', 'obcc', RMS))
                for other in ('edobnc', 'arc'))
          + tuple(Condition(_q('rig_on_slow', other, PEAK), '<', _q('rig_on_slow', 'obcc', PEAK))
                  for other in ('edobnc', 'arc')),
          (_q('rig_on_slow', 'edobnc_tuned', RMS), _q('rig_on_slow', 'edobnc_tuned', PEAK))
          + _saturation('rig_on_slow', ('edobnc', 'arc', 'obcc', 'edobnc_tuned')),
          'ARC and OBCC run with the gains tuned on the rig (Fig. 22 section); EDOBNC tuned '
          "(the same procedure) is shown, not decided: the claim is about the paper's gains."),
    Claim(f'Solenoid on: the tracking error is larger at the positive-to-negative velocity '
          f'reversal than at the negative-to-positive one (EDOBNC, max |e| within 5 % of a '
          f'period of the reversals, at least {REVERSAL_FACTOR:g} x)', 'Section 4, Fig. 9',
          (Condition(_q('on_slow', 'edobnc', REVERSAL + 'positive_to_negative.max_abs_error_m'),
                     '>', _q('on_slow', 'edobnc',
                             REVERSAL + 'negative_to_positive.max_abs_error_m'),
                     REVERSAL_FACTOR),),
          tuple(_q('on_slow', 'edobnc', REVERSAL + f'{kind}.rms_error_m')
                for kind in ('positive_to_negative', 'negative_to_positive'))
          + tuple(_q('on_slow', name, 'velocity_reversal.ratio') for name in ('dobnc', 'nc')),
          '"Relatively large" is read as 10 % above the other reversal: a 1 % difference is '
          'within what the cycle-to-cycle spread makes of it.'),
    Claim(f'Experiments, solenoid on: the improvement is reached within the first cycle (2nd-'
          f"cycle RMS below the 1st's) and the remaining updates change little (last-cycle "
          f"RMS within a factor {ALIKE_FACTOR:g} of the 2nd cycle's)", 'Section 5, Figs. 18, 19',
          (Condition(_q('rig_on_slow', 'edobnc', 'per_cycle.1.rms_error_m'), '<',
                     _q('rig_on_slow', 'edobnc', 'per_cycle.0.rms_error_m')),
           Condition(_q('rig_on_slow', 'edobnc', LAST_RMS), '<=',
                     _q('rig_on_slow', 'edobnc', 'per_cycle.1.rms_error_m'), ALIKE_FACTOR),
           Condition(_q('rig_on_slow', 'edobnc', 'per_cycle.1.rms_error_m'), '<=',
                     _q('rig_on_slow', 'edobnc', LAST_RMS), ALIKE_FACTOR))),
    Claim(f'The internal dynamics is stable: the sum pressure P1 + P2 stays at least '
          f'{SUM_PRESSURE_MARGIN:.0%} of 2 (Ps - Pt) from 2 Pt and 2 Ps (whole run and last '
          f'cycle) and its cycle mean moves '
          f'by less than {SUM_PRESSURE_DRIFT:.0%} of Ps in the last cycle (EDOBNC, slow, both '
          f'plants)', 'Section 3.1',
          _each(SLOW, 'edobnc', 'sum_pressure.margin_fraction', '>', SUM_PRESSURE_MARGIN)
          + _each(SLOW, 'edobnc', 'sum_pressure.last_cycle_margin_fraction', '>',
                  SUM_PRESSURE_MARGIN)
          + _each(SLOW, 'edobnc', 'sum_pressure.last_drift_fraction', '<', SUM_PRESSURE_DRIFT),
          tuple(_q(scenario, 'edobnc', f'sum_pressure.{name}')
                for scenario in ('on_slow', 'rig_on_slow') for name in ('min_pa', 'max_pa'))),
    Claim(f'The estimated load force follows the cylinder driving force (P1 - a P2) A1: RMS '
          f'difference below {FORCE_FOLLOW_FRACTION:.0%} of RMS(F_d), and the jump at the '
          f'velocity reversal (change within 1 % of a period either side) of F_l^ within a '
          f'factor {ALIKE_FACTOR:g} of that of F_d, both through the {FORCE_FILTER_TEXT} '
          f'(EDOBNC, solenoid off)', 'Section 5, Fig. 17',
          (Condition(_q('rig_off_slow', 'edobnc', _TRACKING + 'relative_rms_difference'),
                     '<', FORCE_FOLLOW_FRACTION),
           Condition(_q('rig_off_slow', 'edobnc', _TRACKING + 'jump_ratio'), '>=',
                     1.0 / ALIKE_FACTOR),
           Condition(_q('rig_off_slow', 'edobnc', _TRACKING + 'jump_ratio'), '<=',
                     ALIKE_FACTOR)),
          (_q('rig_off_slow', 'edobnc', _TRACKING + 'driving_jump_n'),
           _q('rig_off_slow', 'edobnc', _TRACKING + 'estimate_jump_n'))
          + tuple(_q('rig_off_slow', 'edobnc', f'load_force_tracking.{name}') for name in
                  ('relative_rms_difference', 'jump_ratio', 'driving_jump_n',
                   'estimate_jump_n')),
          'Decided on the filtered forces, as Fig. 17 shows them; the raw ones '
          '(load_force_tracking without filtered) are shown beside them and decide nothing.'),
    Claim(f'The force-velocity loops (true F_l against x2, last cycle) are hysteresis loops, '
          f'wider with the solenoid on, and the peak force is nearly twofold with the solenoid '
          f'on (ratio within [{TWOFOLD[0]:g}, {TWOFOLD[1]:g}])', 'Section 4, Figs. 3, 5',
          (Condition(_q('off_slow', 'edobnc', 'force_velocity_loop.width_at_zero_velocity_n'),
                     '>', 0.0),
           Condition(_q('on_slow', 'edobnc', 'force_velocity_loop.width_at_zero_velocity_n'),
                     '>', _q('off_slow', 'edobnc',
                             'force_velocity_loop.width_at_zero_velocity_n')),
           Condition(_q('on_slow', 'edobnc', 'force_velocity_loop.peak_force_n'), '>=',
                     _q('off_slow', 'edobnc', 'force_velocity_loop.peak_force_n'), TWOFOLD[0]),
           Condition(_q('on_slow', 'edobnc', 'force_velocity_loop.peak_force_n'), '<=',
                     _q('off_slow', 'edobnc', 'force_velocity_loop.peak_force_n'), TWOFOLD[1])),
          (), 'The width is the force at v = 0 when slowing from positive speed minus that '
          'when slowing from negative speed: positive for a force that lags the velocity.'),
)


@dataclasses.dataclass(frozen=True)
class Cause:
    """
    The suspected cause of a claim's verdict, and the runs that change that cause alone.

    ``edob-sim reproduce`` runs ``runs`` (``(case, run label)``) again with the change and
    decides claim number ``claim`` (1-based) on them: the cause is shown only where the
    verdict flips. The change: the ``bounds`` choice of the matrix (None: the headline's),
    the gains without the rig's tuning (``untuned``), and ``overrides`` of parameters.
    """

    claim: int
    text: str
    runs: tuple
    overrides: tuple = ()       # ((parameter, value), ...)
    bounds: object = None
    untuned: bool = False

    @property
    def change(self):
        """Return the change in words, e.g. ``sensors.velocity_from_difference = False``."""
        words = [f'{name} = {value:g}' if isinstance(value, float) else f'{name} = {value}'
                 for name, value in self.overrides]
        if self.bounds:
            words.append(f'the {self.bounds} disturbance bound')
        if self.untuned:
            words.append("the parameters' default gains instead of the rig's tuned ones")
        return '; '.join(words)


_FASTER_EDOB = (('observer.w1', 4.0e4), ('observer.k13', 4.0e8))   # poles near 100 rad/s
CAUSES = (
    Cause(3, "EDOBNC's own disturbance bound (Assumption 2 of the EDOB) holds d^ back in the "
          'first cycle, while b^ is still far from the damping: its first-cycle error peak '
          "exceeds DOBNC's.", (('on_slow', 'edobnc'),), bounds='common'),
    Cause(7, "With EDOBNC's own, narrower disturbance bound b1^ settles: d^ at its bound "
          'takes the part of the load that would keep b^ moving.', (('on_slow', 'edobnc'),),
          bounds='common'),
    Cause(13, "EDOBNC's own disturbance bound clips d^ at the fast reference's reversals, "
          "where the load is largest: its error peak there exceeds DOBNC's.",
          ((FEASIBLE_FAST, 'edobnc'),), bounds='common'),
    Cause(14, "ARC's adaptation and robust term act on the backward-differenced velocity, "
          'whose count noise drives its valve command into saturation.',
          (('rig_on_slow', 'arc'),), (('sensors.velocity_from_difference', False),)),
    Cause(15, 'OBCC runs with gains tuned on this rig (the paper gives none), which makes it '
          'the best of the three here.', (('rig_on_slow', 'obcc'),), untuned=True),
    Cause(16, "Section 4's load is symmetric at the reversals: the Bouc-Wen hysteresis turns "
          'over the same travel both ways, so nothing makes one reversal harder than the '
          'other.', (('on_slow', 'edobnc'),), (('load.hysteresis_retract_factor', 0.25),)),
    Cause(19, 'The EDOB as printed has error poles near 10 and 15 rad/s, too slow to follow '
          "the load force's jump at a velocity reversal.", (('rig_off_slow', 'edobnc'),),
          _FASTER_EDOB),
)


def quantities(claim):
    """Return every Quantity a claim names: both sides of its conditions, then its context."""
    named = []
    for condition in claim.conditions:
        named.append(condition.left)
        if isinstance(condition.right, Quantity):
            named.append(condition.right)
    return tuple(named) + tuple(claim.context)
