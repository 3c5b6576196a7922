"""
The paper's claims, as data: what Guo et al. (2015) say, as conditions on measured numbers.

A claim (Claim) is a text, its source in the paper and conditions (Condition) on metrics of
the runs of the matrix. A Quantity is one metric (a dotted path into a run's metrics.json)
of one run, named by scenario and controller; either may be ANY, and the condition must then
hold in every run that matches. ``verdict`` decides the claims; nothing here measures or
formats.

The paper gives no numbers for its qualitative claims ("alike", "well estimated"); the
criteria below are how they are read here.
"""

import dataclasses

from edob_hydraulics.core import laws

ALIKE_FACTOR = 1.25            # "alike", "almost unchanged": within 25 % of each other
NONCONSTANT_FRACTION = 0.01    # an estimate that still moves by > 1 % of its mean per cycle
LOAD_ESTIMATE_FRACTION = 0.1   # "well estimated": RMS error below 10 % of the RMS load force
ISSUE_MAX_ERROR = 2.0e-4       # [m] issue 2: slow, solenoid on, EDOBNC last-cycle max |e|

ANY = '*'
RELATIONS = ('<', '<=', '>', '>=', '==')

RMS = 'rms_error_m'
PEAK = 'max_abs_error_m'
LAST_PEAK = 'last_cycle_max_abs_error_m'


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
        return (f'{scenario or self.scenario} {laws.label(controller or self.controller)} '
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
    beside the deciding numbers but decide nothing.
    """

    text: str
    source: str
    conditions: tuple
    context: tuple = ()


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
    Claim(f'Solenoid on, slow: EDOBNC last-cycle max error <= {ISSUE_MAX_ERROR * 1e3:g} mm',
          'issue 2 (paper gains, 1 ms sampling)',
          (Condition(_q('on_slow', 'edobnc', LAST_PEAK), '<=', ISSUE_MAX_ERROR),)),
    Claim('Solenoid on: the tracking error improves with the adaptation over the first two '
          'cycles (3rd-cycle RMS below 1st-cycle RMS)', 'Section 4, Fig. 9',
          (Condition(_q('on_slow', 'edobnc', 'per_cycle.2.rms_error_m'), '<',
                     _q('on_slow', 'edobnc', 'per_cycle.0.rms_error_m')),),
          (_q('on_slow', 'edobnc', 'per_cycle.0.max_abs_error_m'),
           _q('on_slow', 'edobnc', 'per_cycle.2.max_abs_error_m'))),
    Claim('The estimates stay bounded: finite, d^ within [dmin, dmax] (eq. 15)',
          'Section 4, Figs. 8, 10, 14, 19',
          tuple(Condition(_q(ANY, 'edobnc', f'estimates_bounded.{name}'), '==', True)
                for name in ('b1', 'b2', 'd')),
          (_q('on_slow', 'edobnc', 'estimate_ranges.d'),)),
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
          _better('off_slow', 'edobnc', ['pi'], RMS) + _better('on_slow', 'edobnc', ['pi'], RMS)
          + _better('off_slow', 'edobnc', ['pi'], PEAK)
          + _better('on_slow', 'edobnc', ['pi'], PEAK)),
    Claim(f'Switching the solenoid on increases the errors of PI and DOBNC while EDOBNC stays '
          f'almost unchanged (last-cycle max error within a factor {ALIKE_FACTOR:g})',
          'Section 5, Fig. 18',
          (Condition(_q('on_slow', 'pi', RMS), '>', _q('off_slow', 'pi', RMS)),
           Condition(_q('on_slow', 'dobnc', RMS), '>', _q('off_slow', 'dobnc', RMS)),
           Condition(_q('on_slow', 'edobnc', LAST_PEAK), '<=', _q('off_slow', 'edobnc', LAST_PEAK),
                     ALIKE_FACTOR)),
          (_q('off_slow', 'edobnc', RMS), _q('on_slow', 'edobnc', RMS))),
    Claim(f'The load force is well estimated: RMS(F_l^ - F_l) below '
          f'{LOAD_ESTIMATE_FRACTION:.0%} of RMS(F_l), EDOBNC, solenoid off and on',
          'Section 5, Figs. 17, 20',
          tuple(Condition(_q(scenario, 'edobnc', 'load_force_estimation.relative_rms_error'),
                          '<', LOAD_ESTIMATE_FRACTION) for scenario in ('off_slow', 'on_slow'))),
    Claim('Pressures stay within [Pt, Ps] and |u| within the valve limit in every run',
          'Section 5, Figs. 15, 16; Assumption 1',
          (Condition(_q(ANY, ANY, 'pressures_within_limits'), '==', True),
           Condition(_q(ANY, ANY, 'valve_within_limit'), '==', True),
           Condition(_q(ANY, ANY, 'finite'), '==', True))),
    Claim('Fast trajectory, solenoid on: EDOBNC has a smaller tracking error than DOBNC and PI '
          '(RMS and max error)', 'Section 5, Fig. 21',
          _better('on_fast', 'edobnc', ['dobnc', 'pi'], RMS)
          + _better('on_fast', 'edobnc', ['dobnc', 'pi'], PEAK),
          _saturation('on_fast', ('edobnc', 'dobnc', 'pi'))),
    Claim(f'ARC performs close to EDOBNC (RMS error within a factor {ALIKE_FACTOR:g}), '
          f'solenoid on, slow', 'Section 5, Fig. 22', _alike('on_slow', 'arc', 'edobnc', RMS)),
    Claim('OBCC has the largest error of EDOBNC, ARC and OBCC, solenoid on, slow',
          'Section 5, Fig. 22',
          tuple(Condition(_q('on_slow', other, RMS), '<', _q('on_slow', 'obcc', RMS))
                for other in ('edobnc', 'arc'))
          + tuple(Condition(_q('on_slow', other, PEAK), '<', _q('on_slow', 'obcc', PEAK))
                  for other in ('edobnc', 'arc'))),
)


def quantities(claim):
    """Return every Quantity a claim names: both sides of its conditions, then its context."""
    named = []
    for condition in claim.conditions:
        named.append(condition.left)
        if isinstance(condition.right, Quantity):
            named.append(condition.right)
    return tuple(named) + tuple(claim.context)
