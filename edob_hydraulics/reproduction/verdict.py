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
Deciding a claim (claims.Claim) against the metrics of the runs: HELD, NOT HELD or not evaluated.

The runs are ``{(scenario, controller): metrics}``, the metrics.json dictionaries of
``runs.run_metrics``. A condition on named runs is one check; a condition on ANY is one check
over every run it matches, which fails naming the runs where it does not hold. A claim whose
run or metric is missing (e.g. the Fig. 22 claims when on_slow was not run) is not evaluated:
``held`` is None.

The checks are kept as text with their numbers in the report's units (mm, %), so that
summary.json and REPORT.md show the same deciding numbers.

A condition on a tracking-error metric of the measured position is checked again on the true
position's error (``true_metric``) where both runs have it and it differs (sensor models on:
the rig); the claim holds only if both hold. Every claim lists the max and RMS error of each
run it names (``errors``), measured and true.
"""

import operator

from edob_hydraulics import display
from edob_hydraulics.core.metrics import ERROR_METRICS   # each has a true_ twin: true_metric
from edob_hydraulics.reproduction import variants
from edob_hydraulics.reproduction.claims import ANY, CLAIMS, Condition, quantities, Quantity

OPERATORS = {'<': operator.lt, '<=': operator.le, '>': operator.gt, '>=': operator.ge,
             '==': operator.eq}
VERDICTS = {True: 'HELD', False: 'NOT HELD', None: 'NOT EVALUATED'}
SIGNIFICANT_DIGITS = 4  # of a number in a check


def verdict(held):
    """Return the word for a claim's ``held``: HELD, NOT HELD or NOT EVALUATED."""
    return VERDICTS[held]


def metric_value(metrics, path):
    """
    Return the value at the dotted ``path`` of a metrics dict, or None when it is absent.

    A list is indexed by an integer part, negative from the end: ``per_cycle.-1.x``.
    """
    value = metrics
    for part in path.split('.'):
        if isinstance(value, dict) and part in value:
            value = value[part]
        elif isinstance(value, list) and part.lstrip('-').isdigit() and \
                -len(value) <= int(part) < len(value):
            value = value[int(part)]
        else:
            return None
    return value


def matching_runs(quantity, runs):
    """Return the ``(scenario, controller)`` keys of ``runs`` that ``quantity`` names."""
    return [key for key in runs if quantity.scenario in (key[0], ANY)
            and quantity.controller in (key[1], ANY)]


def _is_fraction(metric):
    return (metric.endswith('fraction') or metric.endswith('relative_rms_error')
            or 'variation' in metric or 'drift' in metric and not metric.endswith('means'))


def quantity_text(value, metric):
    """
    Return a metric's value as text in the report's units.

    Lengths (metrics ending ``_m``) in mm, fractions (saturation, relative errors, estimate
    variation and drift) in %, anything else as a plain number; lists item by item.
    """
    if value is None:
        return display.MISSING
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list):
        return '[' + ', '.join(quantity_text(item, metric) for item in value) + ']'
    if metric.endswith('_m'):
        return f'{display.mm(value, SIGNIFICANT_DIGITS, significant=True)} mm'
    if _is_fraction(metric):
        return f'{display.percent(value, 2)}%'
    return f'{value:.{SIGNIFICANT_DIGITS}g}'


# The error figures every claim shows for each run it names: (label, metric).
ERROR_FIGURES = (('max', 'max_abs_error_m'), ('RMS', 'rms_error_m'),
                 ('true max', 'true_max_abs_error_m'), ('true RMS', 'true_rms_error_m'))


def true_metric(metric):
    """
    Return the path of the true-error twin of a tracking-error metric, or None.

    ``rms_error_m`` -> ``true_rms_error_m``, ``per_cycle.1.rms_error_m`` ->
    ``true_per_cycle.1.true_rms_error_m``, ``velocity_reversal.measured.X`` ->
    ``velocity_reversal.true.X`` (``metrics.true_error_figures``, ``runs.reversal_metrics``).
    """
    parts = metric.split('.')
    if metric in ERROR_METRICS:
        return 'true_' + metric
    if len(parts) == 3 and parts[0] == 'per_cycle' and parts[2] in ERROR_METRICS:
        return f'true_per_cycle.{parts[1]}.true_{parts[2]}'
    if parts[:2] == ['velocity_reversal', 'measured']:
        return '.'.join(['velocity_reversal', 'true'] + parts[2:])
    return None


def _true_twin(condition):
    """Return the condition on the true error of a condition on the measured one, or None."""
    left = true_metric(condition.left.metric)
    if left is None:
        return None
    right = condition.right
    if isinstance(right, Quantity):
        twin = true_metric(right.metric)
        if twin is None:
            return None
        right = Quantity(right.scenario, right.controller, twin)
    return Condition(Quantity(condition.left.scenario, condition.left.controller, left),
                     condition.relation, right, condition.factor)


def run_errors(runs, keys):
    """
    Return ``{run label: {max, RMS, true max, true RMS}}`` [m] of the runs ``keys``.

    The true figures are left out where the run has none or they equal the measured ones.
    """
    result = {}
    for scenario, controller in keys:
        if (scenario, controller) not in runs:
            continue
        figures = {label: metric_value(runs[(scenario, controller)], metric)
                   for label, metric in ERROR_FIGURES}
        if (figures['true max'], figures['true RMS']) == (figures['max'], figures['RMS']):
            del figures['true max'], figures['true RMS']   # exact sensors: the same
        result[f'{scenario} {variants.label(controller)}'] = {
            label: value for label, value in figures.items() if value is not None}
    return result


def _named_keys(claim, runs):
    """Return the ``(scenario, controller)`` of the runs a claim names, in order."""
    keys = []
    for quantity in quantities(claim):
        keys += matching_runs(quantity, runs) if not quantity.wildcard else []
    return list(dict.fromkeys(keys))


def _holds(condition, left, right):
    bound = right * condition.factor if condition.factor != 1.0 else right
    return bool(OPERATORS[condition.relation](left, bound))


def margin(relation, left, bound):
    """
    Return how far ``left`` is from flipping ``left relation bound``, relative to |bound|.

    Positive: the condition holds with that much room; negative: it fails by that much
    (``(bound - left) / |bound|`` for < and <=, the reverse for > and >=). None for ==, for
    booleans and for a bound of 0, where no relative distance exists.
    """
    if (relation == '==' or isinstance(left, bool) or isinstance(bound, bool)
            or not isinstance(left, (int, float)) or not isinstance(bound, (int, float))
            or bound == 0.0):
        return None
    room = (bound - left) if relation in ('<', '<=') else (left - bound)
    return float(room / abs(bound))


def _margin_of(condition, left, right):
    if isinstance(right, bool) or not isinstance(right, (int, float)):
        return None
    return margin(condition.relation, left, right * condition.factor)


def claim_margin(checks):
    """
    Return a claim's margin from its checks' ``margin``: how far it is from flipping.

    A held claim flips when its closest check fails: the least margin. A claim not held
    flips only when every failing check holds: the most negative margin. None when a check
    that decides it has no margin.
    """
    held = all(check['holds'] for check in checks)
    deciding = checks if held else [check for check in checks if not check['holds']]
    values = [check.get('margin') for check in deciding]
    if not values or any(value is None for value in values):
        return None
    return min(values)


def _check_text(condition, left_label, left, right_label, right):
    factor = f'{condition.factor:g} x ' if condition.factor != 1.0 else ''
    text = (f'{left_label} ({quantity_text(left, condition.left.metric)}) '
            f'{condition.relation} {factor}{right_label}')
    if isinstance(condition.right, Quantity):
        text += f' ({quantity_text(right, condition.right.metric)})'
    return text


def _right_side(condition, runs):
    """Return ``(label, value)`` of a condition's right side; value None when missing."""
    if not isinstance(condition.right, Quantity):
        return quantity_text(condition.right, condition.left.metric), condition.right
    key = (condition.right.scenario, condition.right.controller)
    value = metric_value(runs[key], condition.right.metric) if key in runs else None
    return condition.right.label(), value


def _measured_metric(metric):
    """Return the measured-error metric whose true twin is ``metric``."""
    if metric.startswith('true_per_cycle.'):
        parts = metric.split('.')
        return f'per_cycle.{parts[1]}.{parts[2][len("true_"):]}'
    if metric.startswith('true_'):
        return metric[len('true_'):]
    return metric.replace('velocity_reversal.true.', 'velocity_reversal.measured.')


def _same_as_measured(condition, runs, scenario, controller, left, right):
    """Return whether a true-error check has the numbers of its measured twin (no sensors)."""
    measured_left = metric_value(runs[(scenario, controller)],
                                 _measured_metric(condition.left.metric))
    if measured_left != left:
        return False
    if isinstance(condition.right, Quantity):
        key = (condition.right.scenario, condition.right.controller)
        return metric_value(runs[key], _measured_metric(condition.right.metric)) == right
    return True


def evaluate_claim(claim, runs):
    """
    Decide one claim against ``runs``.

    Parameters
    ----------
    claim : claims.Claim
        The claim.
    runs : dict
        ``{(scenario, controller): metrics dict}``.

    Returns
    -------
    dict
        ``text``, ``source``; ``held`` (True, False, or None when a run or metric it needs
        is missing); ``numbers`` (``{label: value}`` of the quantities of named runs, SI);
        ``checks`` (each condition as text with its outcome, ``holds``, and ``margin``);
        ``margin`` (``claim_margin``, None when not evaluated); ``missing`` (what
        could not be compared); ``scenarios`` (those of the named runs it compared);
        ``errors`` (``run_errors`` of the runs it names); ``note`` (the claim's).

    """
    numbers = {}
    checks = []
    missing = []
    scenarios = set()
    conditions = []
    for condition in claim.conditions:
        conditions.append((condition, False))
        twin = _true_twin(condition)
        if twin is not None:
            conditions.append((twin, True))
    for condition, optional in conditions:
        keys = matching_runs(condition.left, runs)
        if not keys:
            missing.append(condition.left.label())
            continue
        failed = []
        margins = []
        checked = 0
        for scenario, controller in keys:
            left = metric_value(runs[(scenario, controller)], condition.left.metric)
            left_label = condition.left.label(scenario, controller)
            right_label, right = _right_side(condition, runs)
            if optional and (left is None or right is None or _same_as_measured(
                    condition, runs, scenario, controller, left, right)):
                continue  # no true error, or the same as the measured one
            if left is None or right is None:
                missing.append(f'{left_label} {condition.relation} {right_label}')
                continue
            holds = _holds(condition, left, right)
            checked += 1
            margins.append(_margin_of(condition, left, right))
            if condition.left.wildcard:
                if not holds:
                    failed.append(f'{scenario} {variants.label(controller)}')
                continue
            scenarios.add(scenario)
            numbers[left_label] = left
            if isinstance(condition.right, Quantity):
                scenarios.add(condition.right.scenario)
                numbers[right_label] = right
            checks.append({'check': _check_text(condition, left_label, left, right_label,
                                                right), 'holds': holds,
                           'margin': margins[-1]})
        if condition.left.wildcard and checked:
            text = (f'{condition.left.metric} {condition.relation} '
                    f'{quantity_text(condition.right, condition.left.metric)} in all '
                    f'{checked} runs of {condition.left.label()}')
            if failed:
                text += ' - fails in ' + ', '.join(failed)
            known = [value for value in margins if value is not None]
            checks.append({'check': text, 'holds': not failed,
                           'margin': min(known) if len(known) == len(margins) else None})
    for quantity in claim.context:
        for scenario, controller in matching_runs(quantity, runs):
            numbers[quantity.label(scenario, controller)] = metric_value(
                runs[(scenario, controller)], quantity.metric)
    missing = list(dict.fromkeys(missing))
    held = None if missing or not checks else all(check['holds'] for check in checks)
    return {'text': claim.text, 'source': claim.source, 'held': held, 'numbers': numbers,
            'checks': checks, 'margin': claim_margin(checks) if held is not None else None,
            'missing': missing, 'scenarios': sorted(scenarios),
            'errors': run_errors(runs, _named_keys(claim, runs)), 'note': claim.note}


def evaluate_claims(runs, claims=CLAIMS):
    """Return the evaluation (evaluate_claim) of every claim of ``claims``, in order."""
    return [evaluate_claim(claim, runs) for claim in claims]
