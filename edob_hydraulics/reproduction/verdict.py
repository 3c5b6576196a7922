"""
Deciding a claim (claims.Claim) against the metrics of the runs: HELD, NOT HELD or not evaluated.

The runs are ``{(scenario, controller): metrics}``, the metrics.json dictionaries of
``runs.run_metrics``. A condition on named runs is one check; a condition on ANY is one check
over every run it matches, which fails naming the runs where it does not hold. A claim whose
run or metric is missing (e.g. the Fig. 22 claims when on_slow was not run) is not evaluated:
``held`` is None.

The checks are kept as text with their numbers in the report's units (mm, %), so that
summary.json and REPORT.md show the same deciding numbers.
"""

import operator

from edob_hydraulics import display
from edob_hydraulics.core import laws
from edob_hydraulics.reproduction.claims import ANY, CLAIMS, Quantity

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


def _holds(condition, left, right):
    bound = right * condition.factor if condition.factor != 1.0 else right
    return bool(OPERATORS[condition.relation](left, bound))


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
        ``checks`` (each condition as text with its outcome, ``holds``); ``missing`` (what
        could not be compared); ``scenarios`` (those of the named runs it compared).

    """
    numbers = {}
    checks = []
    missing = []
    scenarios = set()
    for condition in claim.conditions:
        keys = matching_runs(condition.left, runs)
        if not keys:
            missing.append(condition.left.label())
            continue
        failed = []
        for scenario, controller in keys:
            left = metric_value(runs[(scenario, controller)], condition.left.metric)
            left_label = condition.left.label(scenario, controller)
            right_label, right = _right_side(condition, runs)
            if left is None or right is None:
                missing.append(f'{left_label} {condition.relation} {right_label}')
                continue
            holds = _holds(condition, left, right)
            if condition.left.wildcard:
                if not holds:
                    failed.append(f'{scenario} {laws.label(controller)}')
                continue
            scenarios.add(scenario)
            numbers[left_label] = left
            if isinstance(condition.right, Quantity):
                scenarios.add(condition.right.scenario)
                numbers[right_label] = right
            checks.append({'check': _check_text(condition, left_label, left, right_label,
                                                right), 'holds': holds})
        if condition.left.wildcard:
            text = (f'{condition.left.metric} {condition.relation} '
                    f'{quantity_text(condition.right, condition.left.metric)} in all '
                    f'{len(keys)} runs of {condition.left.label()}')
            if failed:
                text += ' - fails in ' + ', '.join(failed)
            checks.append({'check': text, 'holds': not failed})
    for quantity in claim.context:
        for scenario, controller in matching_runs(quantity, runs):
            numbers[quantity.label(scenario, controller)] = metric_value(
                runs[(scenario, controller)], quantity.metric)
    missing = list(dict.fromkeys(missing))
    held = None if missing or not checks else all(check['holds'] for check in checks)
    return {'text': claim.text, 'source': claim.source, 'held': held, 'numbers': numbers,
            'checks': checks, 'missing': missing, 'scenarios': sorted(scenarios)}


def evaluate_claims(runs, claims=CLAIMS):
    """Return the evaluation (evaluate_claim) of every claim of ``claims``, in order."""
    return [evaluate_claim(claim, runs) for claim in claims]
