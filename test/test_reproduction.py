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

"""The reproduction package without simulating: claims as data, verdicts, scenarios, report."""

import dataclasses

from edob_hydraulics.core import config, laws
from edob_hydraulics.core.metrics import json_ready
from edob_hydraulics.reproduction import claims, matrix, report, variants, verdict
from edob_hydraulics.reproduction.claims import ANY, Claim, Condition, Quantity
import pytest

RMS = 'rms_error_m'


def metrics(rms, **extra):
    """Return a minimal metrics dict of one run."""
    return {'rms_error_m': rms, 'finite': True, 'valve_saturated_fraction': 0.0, **extra}


RUNS = {
    ('on_slow', 'edobnc'): metrics(1.0e-4),
    ('on_slow', 'dobnc'): metrics(2.0e-4),
    ('off_slow', 'edobnc'): metrics(0.5e-4),
    ('off_slow', 'dobnc'): metrics(0.6e-4, finite=False),
}


def beats(winner, loser, scenario='on_slow'):
    """Return the claim that ``winner`` has the smaller RMS error than ``loser``."""
    return Claim(f'{winner} beats {loser}', 'test', (
        Condition(Quantity(scenario, winner, RMS), '<', Quantity(scenario, loser, RMS)),))


def test_a_claim_that_holds():
    result = verdict.evaluate_claim(beats('edobnc', 'dobnc'), RUNS)
    assert result['held'] is True
    assert result['missing'] == []
    assert result['scenarios'] == ['on_slow']
    assert result['numbers'] == {'on_slow EDOBNC rms_error_m': 1.0e-4,
                                 'on_slow DOBNC rms_error_m': 2.0e-4}
    assert result['checks'] == [{
        'check': 'on_slow EDOBNC rms_error_m (0.1 mm) < on_slow DOBNC rms_error_m '
                 '(0.2 mm)', 'holds': True, 'margin': pytest.approx(0.5)}]
    assert result['margin'] == pytest.approx(0.5)   # 0.1 mm is half of 0.2 mm from failing


def test_a_claim_that_fails():
    result = verdict.evaluate_claim(beats('dobnc', 'edobnc'), RUNS)
    assert result['held'] is False
    assert [check['holds'] for check in result['checks']] == [False]
    assert result['missing'] == []


def test_one_failing_condition_fails_the_claim():
    claim = Claim('both', 'test', beats('edobnc', 'dobnc').conditions
                  + beats('dobnc', 'edobnc', 'off_slow').conditions)
    result = verdict.evaluate_claim(claim, RUNS)
    assert [check['holds'] for check in result['checks']] == [True, False]
    assert result['held'] is False
    assert result['scenarios'] == ['off_slow', 'on_slow']


def test_a_failing_claims_margin_is_its_farthest_failing_check():
    claim = Claim('both', 'test', beats('edobnc', 'dobnc').conditions      # holds, +50 %
                  + beats('dobnc', 'edobnc').conditions                     # fails, -100 %
                  + beats('dobnc', 'edobnc', 'off_slow').conditions)        # fails, -20 %
    result = verdict.evaluate_claim(claim, RUNS)
    assert [check['margin'] for check in result['checks']] == pytest.approx([0.5, -1.0, -0.2])
    assert result['held'] is False and result['margin'] == pytest.approx(-1.0)


@pytest.mark.parametrize('relation, left, bound, expected', [
    ('<', 1.0, 4.0, 0.75), ('<=', 5.0, 4.0, -0.25), ('>', 5.0, 4.0, 0.25),
    ('>=', 1.0, -2.0, 1.5), ('==', 1.0, 1.0, None), ('<', 1.0, 0.0, None),
    ('==', True, True, None)])
def test_the_margin_is_the_room_relative_to_the_threshold(relation, left, bound, expected):
    value = verdict.margin(relation, left, bound)
    assert value == (pytest.approx(expected) if expected is not None else None)
    if value is not None:   # its sign is whether the condition holds
        assert (value >= 0.0) == verdict.OPERATORS[relation](left, bound)


def test_a_factor_scales_the_right_side():
    claim = Claim('alike', 'test', (Condition(Quantity('on_slow', 'dobnc', RMS), '<=',
                                              Quantity('on_slow', 'edobnc', RMS), 2.0),))
    result = verdict.evaluate_claim(claim, RUNS)
    assert result['held'] is True
    assert ' <= 2 x on_slow EDOBNC rms_error_m ' in result['checks'][0]['check']


@pytest.mark.parametrize('claim', [
    beats('edobnc', 'arc'),                         # the right side's run is missing
    beats('arc', 'edobnc'),                         # the left side's run is missing
    Claim('no run at all', 'test', (Condition(Quantity('on_fast', ANY, RMS), '<', 1.0),)),
])
def test_a_claim_with_a_missing_run_is_not_evaluated(claim):
    result = verdict.evaluate_claim(claim, RUNS)
    assert result['held'] is None
    assert result['missing']
    assert verdict.verdict(result['held']) == 'NOT EVALUATED'


def test_a_claim_with_a_missing_metric_is_not_evaluated():
    claim = Claim('cycle', 'test', (Condition(
        Quantity('on_slow', 'edobnc', 'per_cycle.2.rms_error_m'), '<', 1.0e-3),))
    result = verdict.evaluate_claim(claim, RUNS)
    assert result['held'] is None
    assert result['missing'] == ['on_slow EDOBNC per_cycle.2.rms_error_m < 1 mm']


def test_an_any_condition_holds_in_every_matching_run():
    claim = Claim('small everywhere', 'test', (
        Condition(Quantity(ANY, 'edobnc', RMS), '<', 2.0e-4),))
    result = verdict.evaluate_claim(claim, RUNS)
    assert result['held'] is True
    assert result['checks'] == [{'check': 'rms_error_m < 0.2 mm in all 2 runs of '
                                          '* EDOBNC rms_error_m', 'holds': True,
                                 'margin': pytest.approx(0.5)}]   # the closest run's
    assert result['numbers'] == {}  # a wildcard check lists no single run's number


def test_an_any_condition_fails_naming_the_runs():
    claim = Claim('finite everywhere', 'test', (Condition(Quantity(ANY, ANY, 'finite'), '==',
                                                          True),))
    result = verdict.evaluate_claim(claim, RUNS)
    assert result['held'] is False
    check = result['checks'][0]
    assert check['holds'] is False
    assert 'in all 4 runs' in check['check']
    assert check['check'].endswith(' - fails in off_slow DOBNC')


def test_context_numbers_decide_nothing():
    claim = Claim('with context', 'test', beats('edobnc', 'dobnc').conditions,
                  (Quantity('off_slow', 'dobnc', RMS), Quantity('on_fast', 'pi', RMS)))
    result = verdict.evaluate_claim(claim, RUNS)
    assert result['held'] is True
    assert result['numbers']['off_slow DOBNC rms_error_m'] == 0.6e-4
    assert not any('on_fast' in label for label in result['numbers'])


def test_a_condition_refuses_an_unknown_relation():
    with pytest.raises(ValueError, match='=<'):
        Condition(Quantity('on_slow', 'edobnc', RMS), '=<', 1.0)


@pytest.mark.parametrize('value, metric, text', [
    (1.3579e-4, 'rms_error_m', '0.1358 mm'), (1.0e-2, 'max_abs_error_m', '10 mm'),
    (0.2308, 'valve_saturated_fraction', '23.08%'), (4.658e6, 'final_estimates.b1', '4.658e+06'),
    (True, 'finite', 'true'), (None, 'rms_error_m', 'n/a'),
    ([1.0e-4, 2.0e-4], 'rms_error_m', '[0.1 mm, 0.2 mm]')])
def test_quantity_text_is_in_the_report_units(value, metric, text):
    assert verdict.quantity_text(value, metric) == text


def test_the_claims_name_runs_of_the_matrix():
    """Every quantity of a claim names a case and a controller the matrix runs."""
    runs = {(case.name, controller) for case in matrix.cases()
            for controller in matrix.scenario_controllers(case.name)}
    for claim in claims.CLAIMS:
        for quantity in claims.quantities(claim):
            assert verdict.matching_runs(quantity, dict.fromkeys(runs)), (claim.text, quantity)


def test_the_matrix_names_controllers_of_the_table():
    named = set(matrix.CONTROLLERS).union(*matrix.EXTRA_CONTROLLERS.values())
    assert {variants.controller_of(name) for name in named} <= set(laws.CONTROLLERS)
    assert named - set(laws.CONTROLLERS) <= set(variants.VARIANTS)
    for extra in matrix.EXTRA_COMPARISONS:
        assert extra.scenario in matrix.EXTRA_CONTROLLERS


@pytest.mark.parametrize('name', ['on_slow', 'off_fast', 'on_point_to_point', 'off_csv'])
def test_scenario_names_round_trip(name):
    scenario = matrix.Scenario.parse(name)
    assert scenario.name == name
    values = scenario.apply({'load.solenoid_on': None, 'trajectory.kind': None})
    assert matrix.Scenario.of(values) == scenario


@pytest.mark.parametrize('name', ['sideways_slow', 'on_slowly', 'on', ''])
def test_unknown_scenario_names_are_refused(name):
    with pytest.raises(matrix.ScenarioError, match='unknown scenario'):
        matrix.Scenario.parse(name)


def fake_summary(held, saturated=0.0):
    """Return a reproduce summary of two on_fast runs and one claim."""
    runs = {f'on_fast_{name}': {
        'scenario': {'name': 'on_fast', 'controller': name}, 'max_abs_error_m': 1e-3,
        'rms_error_m': 5e-4, 'last_cycle_max_abs_error_m': 1e-3, 'last_cycle_rms_error_m': 5e-4,
        'valve_saturated_fraction': saturated, 'max_abs_valve_command_v': 10.0,
        'figures': ['tracking_error.png']} for name in ('edobnc', 'pi')}
    capacity = {'peak_speed_m_s': 0.12, **{direction: {
        'damping_force_n': 7e4, 'load_force_n': 7.5e4, 'available_force_n': 6.4e4,
        'feasible': False} for direction in ('extend', 'retract')}}
    claim = verdict.evaluate_claim(beats('edobnc', 'pi', 'on_fast'), {
        ('on_fast', 'edobnc'): metrics(5e-4 if held else 6e-4),
        ('on_fast', 'pi'): metrics(5.5e-4)})
    return {'duration_s': 2.0, 'sample_time_s': 0.001, 'parameters_differing_from_defaults': {},
            'runs': runs, 'capacity': {'on_fast': capacity}, 'claims': [claim],
            'comparison_figures': ['compare_on_fast.png'], 'extra_comparisons': []}


@pytest.mark.parametrize('held, word', [(True, '**HELD**'), (False, '**NOT HELD**')])
def test_report_marks_the_verdict(held, word):
    text = '\n'.join(report.report_lines(fake_summary(held)))
    assert f'1. {word}: edobnc beats pi (test).' in text
    other = '**NOT HELD**' if held else '**HELD**'
    assert other not in text


def test_report_flags_the_saturated_scenario():
    calm = '\n'.join(report.report_lines(fake_summary(True, saturated=0.0)))
    saturated = '\n'.join(report.report_lines(fake_summary(True, saturated=0.2)))
    assert 'NOT FEASIBLE' in calm and 'NOT FEASIBLE' in saturated
    assert 'caveat: decided under heavy valve saturation in on_fast' in saturated
    assert 'caveat' not in calm
    assert 'Valve saturated: EDOBNC 20.0 %, PI 20.0 %.' in saturated
    assert '| on_fast | EDOBNC | 1.0000 | 0.5000 | 1.0000 | 0.5000 | 20.0 |' in saturated


# The cases of the matrix: Section 4 on the ideal plant, Section 5 on the rig.

def _plant_of(name):
    return {case.name: case.plant for case in matrix.cases()}[name]


def test_the_sections_claims_name_their_plants():
    """Section 4 claims decide on ideal runs only, Section 5 claims on rig runs only."""
    for claim in claims.CLAIMS:
        named = {side.scenario for condition in claim.conditions
                 for side in (condition.left, condition.right)
                 if isinstance(side, Quantity) and side.scenario != ANY}
        plants = {_plant_of(name) for name in named}
        if claim.source.startswith('Section 4'):
            assert plants == {'ideal'}, claim.text
        elif claim.source.startswith('Section 5'):
            assert plants == {'rig'}, claim.text


def test_the_experimental_claims_are_decided_on_the_rig():
    """Claims 9-11 and 13-15 (and the new Section 5 ones) decide on rig runs."""
    for index in (9, 10, 11, 13, 14, 15, 17, 19):
        claim = claims.CLAIMS[index - 1]
        assert 'Section 5' in claim.source
        assert all(_plant_of(condition.left.scenario) == 'rig'
                   for condition in claim.conditions
                   if condition.left.scenario != ANY), claim.text


def test_a_case_applies_its_profile_and_load():
    from edob_hydraulics.core import capacity, config
    common = config.load_parameters()
    case = matrix.Case('rig', matrix.Scenario('on', 'fast'), matrix.FEASIBLE_DAMPING_FACTOR)
    assert case.name == 'rig_on_fast_damping1.5x' and case.section == 5
    values = case.apply(common)
    assert values['valve_dynamics.enabled'] is True
    assert values['load.solenoid_on_values.damping_retract'] == pytest.approx(
        1.5 * values['load.solenoid_off_values.damping_retract'])
    # Claim 13 is decided where the cylinder has the force; the paper's twofold load is not.
    feasible = capacity.capacity(values)
    assert feasible['extend']['feasible'] and feasible['retract']['feasible']
    twofold = capacity.capacity(matrix.Case('rig', matrix.Scenario('on', 'fast')).apply(common))
    assert not twofold['retract']['feasible']
    assert twofold['retract']['load_force_n'] > twofold['retract']['available_force_n']
    ideal = matrix.Case('ideal', matrix.Scenario('on', 'slow'))
    assert ideal.name == 'on_slow' and ideal.apply(common)['valve_dynamics.enabled'] is False
    assert ideal.duration(2.0) >= 100.0
    assert matrix.Case('ideal', matrix.Scenario('on', 'fast')).duration(2.0) == 2.0


def test_the_cases_of_a_subset():
    names = [case.name for case in matrix.cases([matrix.Scenario('on', 'fast')])]
    assert names == ['on_fast', 'rig_on_fast_damping1.5x', 'rig_on_fast']


def test_claim_13_is_decided_on_the_feasible_load():
    claim = claims.CLAIMS[12]
    decided = {condition.left.scenario for condition in claim.conditions}
    assert decided == {claims.FEASIBLE_FAST}
    assert any('feasible' in condition.left.metric for condition in claim.conditions)
    shown = {quantity.scenario for quantity in claim.context}
    assert claims.INFEASIBLE_FAST in shown


# Every claim can fail: fed made-up metrics that contradict it, it is NOT HELD.

def _set(metrics_dict, path, value):
    parts = path.split('.')
    for index, part in enumerate(parts[:-1]):
        following = parts[index + 1]
        if part.lstrip('-').isdigit():
            part = int(part)
            while len(metrics_dict) <= part:
                metrics_dict.append({})
            if not isinstance(metrics_dict[part], (dict, list)):
                metrics_dict[part] = {}
            metrics_dict = metrics_dict[part]
            continue
        default = [] if following.lstrip('-').isdigit() else {}
        metrics_dict = metrics_dict.setdefault(part, default)
    last = parts[-1]
    if last.lstrip('-').isdigit():
        while len(metrics_dict) <= int(last):
            metrics_dict.append(None)
        metrics_dict[int(last)] = value
    else:
        metrics_dict[last] = value


def _contradicting_runs(claim):
    """
    Return made-up runs where the first condition of ``claim`` fails and the others hold.

    Each run's metric is set so that a condition holds (or, for the first, fails): the left
    side 1 and the right side 2 (or the reverse), constants met by choice of the left side.
    """
    runs = {case_key: {} for case_key in
            {(case.name, controller) for case in matrix.cases()
             for controller in matrix.scenario_controllers(case.name)}}
    for index, condition in enumerate(claim.conditions):
        fail = index == 0
        relation = condition.relation
        wants_small = relation in ('<', '<=')
        if isinstance(condition.right, Quantity):
            small, large = 1.0, 4.0
            left, right = (small, large) if wants_small != fail else (large, small)
            if relation == '==':
                left, right = (1.0, 2.0) if fail else (1.0, 1.0)
            for key in verdict.matching_runs(condition.right, runs):
                _set(runs[key], condition.right.metric, right / condition.factor
                     if condition.factor != 1.0 else right)
        elif isinstance(condition.right, bool):
            left = (not condition.right) if fail else condition.right
        else:
            bound = condition.right
            step = abs(bound) + 1.0
            if relation == '==':
                left = bound + step if fail else bound
            else:
                left = bound - step if wants_small != fail else bound + step
        for key in verdict.matching_runs(condition.left, runs):
            _set(runs[key], condition.left.metric, left)
    return runs


@pytest.mark.parametrize('index', range(len(claims.CLAIMS)))
def test_every_claim_can_fail(index):
    claim = claims.CLAIMS[index]
    result = verdict.evaluate_claim(claim, _contradicting_runs(claim))
    assert result['held'] is False, (index + 1, claim.text, result['checks'])


def test_claim_12_fails_on_a_run_with_a_clamp():
    claim = claims.CLAIMS[11]
    good = {'pressure_margins': {'min_fraction': 0.05}, 'pressure_clamp_fraction': 0.0,
            'valve_saturated_fraction': 0.0, 'finite': True}
    runs = {(scenario, name): {**good} for scenario in claims.RIG_SLOW
            for name in claims.PAPER_CONTROLLERS}
    assert verdict.evaluate_claim(claim, runs)['held'] is True
    runs[('rig_on_slow', 'edobnc')] = {**good, 'pressure_clamp_fraction': 0.002,
                                       'pressure_margins': {'min_fraction': 0.0}}
    result = verdict.evaluate_claim(claim, runs)
    assert result['held'] is False
    failing = [check['check'] for check in result['checks'] if not check['holds']]
    assert any('pressure_clamp_fraction' in text and 'rig_on_slow EDOBNC' in text
               for text in failing)


def test_a_true_error_check_joins_where_it_differs():
    claim = beats('edobnc', 'dobnc', 'rig_on_slow')
    runs = {('rig_on_slow', 'edobnc'): {RMS: 1.0e-4, 'true_rms_error_m': 3.0e-4,
                                        'max_abs_error_m': 2e-4},
            ('rig_on_slow', 'dobnc'): {RMS: 2.0e-4, 'true_rms_error_m': 2.0e-4}}
    result = verdict.evaluate_claim(claim, runs)
    assert result['held'] is False     # the measured error holds, the true one does not
    assert [check['holds'] for check in result['checks']] == [True, False]
    assert 'true_rms_error_m' in result['checks'][1]['check']
    assert result['errors']['rig_on_slow EDOBNC'] == {'max': 2e-4, 'RMS': 1.0e-4,
                                                      'true RMS': 3.0e-4}
    same = {key: {**value, 'true_rms_error_m': value[RMS]} for key, value in runs.items()}
    assert len(verdict.evaluate_claim(claim, same)['checks']) == 1   # no twin when equal


@pytest.mark.parametrize('metric, twin', [
    ('rms_error_m', 'true_rms_error_m'),
    ('per_cycle.1.rms_error_m', 'true_per_cycle.1.true_rms_error_m'),
    ('velocity_reversal.measured.positive_to_negative.max_abs_error_m',
     'velocity_reversal.true.positive_to_negative.max_abs_error_m'),
    ('valve_saturated_fraction', None)])
def test_true_metric(metric, twin):
    assert verdict.true_metric(metric) == twin


def test_report_shows_each_claims_errors_and_criterion():
    claim = Claim('edobnc beats pi', 'test', beats('edobnc', 'pi', 'on_fast').conditions,
                  note='why this criterion')
    summary = fake_summary(True)
    summary['claims'] = [verdict.evaluate_claim(claim, {
        ('on_fast', 'edobnc'): metrics(5e-4, max_abs_error_m=1e-3),
        ('on_fast', 'pi'): metrics(6e-4, max_abs_error_m=2e-3)})]
    text = '\n'.join(report.report_lines(summary))
    assert '    - errors, on_fast EDOBNC: max 1, RMS 0.5 mm' in text
    assert '    - criterion: why this criterion' in text


# The matrix runs through the studies' engine: the same results on a pool as in process.

def _matrix_items(tmp_path, durations):
    common = config.load_parameters()
    case = matrix.Case('ideal', matrix.Scenario('on', 'fast'))
    values = case.apply(common)
    return [matrix.MatrixRun(run_id=matrix.run_name(case.name, name), case=case.name,
                             controller=name,
                             values=variants.values_for(values, case.plant, name),
                             duration=duration, directory=str(tmp_path / name),
                             defaults=common, params_file=None, with_figures=False)
            for name, duration in durations]


def test_the_matrix_on_the_pool_equals_the_matrix_in_process(tmp_path):
    items = _matrix_items(tmp_path, [('edobnc', 0.3), ('pi', 0.3)])
    here = matrix.run_matrix(items, workers=0)
    pooled = matrix.run_matrix(items, workers=2)
    assert set(here) == set(pooled) == {'on_fast_edobnc', 'on_fast_pi'}
    for name, (summary, errors) in here.items():
        assert json_ready(pooled[name][0]) == json_ready(summary)   # NaN as None: NaN != NaN
        assert list(pooled[name][1].error) == list(errors.error)
        assert set(errors.names) == {'tracking_error'}   # only what the overlays draw


def test_a_failing_matrix_run_raises_its_own_error(tmp_path):
    items = _matrix_items(tmp_path, [('edobnc', 1.0e-6)])   # shorter than one sample
    with pytest.raises(ValueError, match='shorter than one sample'):
        matrix.run_matrix(items, workers=0)


def test_the_bound_studies_on_the_engine_equal_them_in_process():
    from edob_hydraulics.reproduction import sensitivity
    from edob_hydraulics.study import engine
    here = sensitivity.bound_sensitivity((5.0e3,), 0.3, ('edobnc',))
    with engine.Inline(sensitivity.run_item, None) as running:   # the engine's own path
        there = sensitivity.bound_sensitivity((5.0e3,), 0.3, ('edobnc',), running=running)
        demand = sensitivity.disturbance_demand(0.3, ('nc',), running=running)
    assert json_ready(there) == json_ready(here) and len(here) == 4
    assert json_ready(demand) == json_ready(sensitivity.disturbance_demand(0.3, ('nc',)))


# The report's saturation sentence: the plant's capacity only where the reference needs more.

def test_a_feasible_scenario_names_the_saturating_controller():
    summary = fake_summary(True, saturated=0.2)
    for direction in ('extend', 'retract'):
        summary['capacity']['on_fast'][direction]['feasible'] = True
    summary['runs']['on_fast_pi']['valve_saturated_fraction'] = 0.0
    text = '\n'.join(report.report_lines(summary))
    assert 'more force than the plant has' not in text
    assert ('EDOBNC (20.0 %) has the valve at its limit for a large part of the run, though '
            'the plant has the force the reference needs') in text
    infeasible = '\n'.join(report.report_lines(fake_summary(True, saturated=0.2)))
    assert 'the reference needs more force than the plant has (extending and retracting)' \
        in infeasible


def test_a_claims_source_is_the_paper_or_a_stated_bound():
    for claim in claims.CLAIMS:
        assert 'issue' not in claim.source.lower(), claim.text
        assert claim.source.startswith('Section'), claim.text


def test_the_report_gives_each_claim_its_margin():
    text = '\n'.join(report.report_lines(fake_summary(True)))
    # EDOBNC 0.5 mm against PI 0.55 mm: 9.09 % of the threshold from failing
    assert 'Margin +9.09 % (the closest check, from failing).' in text
    assert 'on_fast PI rms_error_m (0.55 mm): yes (margin +9.09 %)' in text


# The force claims are decided on the filtered forces, the raw ones beside them.

@pytest.mark.parametrize('number', [11, 19])
def test_the_force_claims_decide_on_the_filtered_forces(number):
    claim = claims.CLAIMS[number - 1]
    assert all('.filtered.' in condition.left.metric for condition in claim.conditions)
    shown = {quantity.metric for quantity in claim.context}
    for condition in claim.conditions:   # each deciding metric's raw twin is shown
        assert condition.left.metric.replace('filtered.', '') in shown
    assert 'zero-phase low-pass at 10 Hz' in claim.text and 'filtered' in claim.note


# The disturbance bounds per observer configuration.

def test_the_bound_defaults_are_what_a_designer_derives():
    """Table 2, Section 4 and the reference alone give the params' per-configuration bounds."""
    from edob_hydraulics.core import observer
    from edob_hydraulics.reproduction import sensitivity
    values = config.load_parameters()
    designed = sensitivity.designed_bounds(values)
    for configuration, (low, high) in observer.VARIANT_DISTURBANCE_BOUNDS.items():
        assert (values[low], values[high]) == (-designed[configuration], designed[configuration])
    # the common bound is the widest of them (DOBNC's), so it holds Assumption 2 for all
    assert values['observer.disturbance_max'] == max(designed.values())
    # not read from the simulated plant: another true load gives the same bounds
    changed = dict(values, **{'load.solenoid_on_values.damping_extend': 1.0e8,
                              'load.coulomb_friction': 0.0})
    assert sensitivity.designed_bounds(changed) == designed


def test_a_run_gets_the_bounds_of_its_configuration():
    values = config.load_parameters(overrides=['observer.edob.disturbance_min=-1000.0',
                                               'observer.dob.disturbance_max=2.0e4'])
    assert matrix.disturbance_bounds(matrix.bounds_for(values, 'edobnc')) == (-1000.0, 7500.0)
    assert matrix.disturbance_bounds(matrix.bounds_for(values, 'edobnc_tuned')) == (
        -1000.0, 7500.0)
    assert matrix.disturbance_bounds(matrix.bounds_for(values, 'dobnc')) == (-3.5e4, 2.0e4)
    common = (values['observer.disturbance_min'], values['observer.disturbance_max'])
    for name in ('nc', 'pi', 'arc'):   # d^ = 0, or no observer at all: untouched
        assert matrix.disturbance_bounds(matrix.bounds_for(values, name)) == common
    assert matrix.disturbance_bounds(matrix.bounds_for(values, 'edobnc', 'common')) == common
    assert values['observer.edob.disturbance_min'] == -1000.0   # the input is not changed
    with pytest.raises(matrix.ScenarioError, match='unknown bound choice'):
        matrix.bounds_for(values, 'edobnc', 'wide')


def test_a_configuration_refuses_crossed_bounds():
    from edob_hydraulics.core import observer
    values = config.load_parameters(overrides=['observer.edob.disturbance_min=0.0',
                                               'observer.edob.disturbance_max=0.0'])
    with pytest.raises(ValueError, match='observer.edob.disturbance_min .* must be below'):
        observer.with_configuration_bounds(values, 'edob')


def _seeded_item(tmp_path, noise):
    item = _matrix_items(tmp_path, [('edobnc', 0.3)])[0]
    return dataclasses.replace(item, values=dict(item.values, **{
        'sensors.noise': noise, 'sensors.noise_seed': 7}))


def test_a_run_with_noise_runs_again_on_the_following_seeds(tmp_path):
    item = _seeded_item(tmp_path, True)
    again = matrix.seed_runs(item, 3)
    assert [run.values['sensors.noise_seed'] for run in again] == [8, 9]
    assert [run.run_id for run in again] == ['on_fast_edobnc@seed8', 'on_fast_edobnc@seed9']
    assert all(not run.with_figures for run in again)
    assert len({run.directory for run in again} | {item.directory}) == 3
    for run in again:   # only the seed differs
        assert {name for name in item.values if run.values[name] != item.values[name]} == {
            'sensors.noise_seed'}


def test_a_run_without_noise_has_no_seed_runs(tmp_path):
    assert matrix.seed_runs(_seeded_item(tmp_path, False), 5) == []


def test_each_claim_counts_the_seeds_it_holds_on(tmp_path):
    noisy = dataclasses.replace(_seeded_item(tmp_path, True), case='on_slow')
    noisy = dataclasses.replace(noisy, controller='edobnc')
    seeded = [matrix.seed_runs(noisy, 3)]
    # the headline: EDOBNC 1e-4 < DOBNC 2e-4; seed 8 holds too, seed 9 does not
    results = {seeded[0][0].run_id: (metrics(1.5e-4), None),
               seeded[0][1].run_id: (metrics(3.0e-4), None)}
    checked = [beats('edobnc', 'dobnc'), beats('edobnc', 'dobnc', 'off_slow')]
    decided = verdict.evaluate_claims(RUNS, checked)
    seeds = matrix._noise_seeds(decided, [noisy], seeded, RUNS, results, checked)
    assert seeds['seeds'] == [8, 9]
    assert decided[0]['noise_seeds'] == {'independent': False, 'held': 2, 'decided': 3}
    assert decided[1]['noise_seeds']['independent']    # off_slow's runs have no seed runs
    assert 'Holds on 2 of 3 noise seeds' in report._seeds_text(decided[0])
    assert 'no sensor noise' in report._seeds_text(decided[1])


def test_one_seed_counts_nothing(tmp_path):
    decided = verdict.evaluate_claims(RUNS, [beats('edobnc', 'dobnc')])
    assert matrix._noise_seeds(decided, [], [], RUNS, {}) is None
    assert report._seeds_text(decided[0]) == ''


@pytest.mark.parametrize('cause', claims.CAUSES, ids=lambda cause: f'claim{cause.claim}')
def test_a_cause_changes_runs_its_claim_reads(cause):
    claim = claims.CLAIMS[cause.claim - 1]
    read = {(quantity.scenario, quantity.controller) for quantity in claims.quantities(claim)}
    for case, label in cause.runs:
        assert (case, label) in read
        assert label in matrix.scenario_controllers(case)
    assert cause.change and cause.text.endswith('.')
    defaults = config.load_parameters()
    for name, value in cause.overrides:
        assert name in defaults and type(value) is type(defaults[name])


def test_a_cause_run_changes_only_its_cause(tmp_path):
    item = _matrix_items(tmp_path, [('edobnc', 0.3)])[0]
    base = item.values    # as the matrix plans it: the tuned values, then the bounds
    item = dataclasses.replace(item, values=matrix.bounds_for(base, 'edobnc'))
    cause = claims.Cause(1, 'A faster observer.', (('on_fast', 'edobnc'),),
                         (('observer.w1', 4.0e4),))
    changed = matrix.cause_run(cause, item, base, str(tmp_path))
    assert changed.run_id == 'on_fast_edobnc@claim1' and not changed.with_figures
    assert changed.directory == str(tmp_path / matrix.CAUSES_DIRECTORY / 'claim1' /
                                    'on_fast_edobnc')
    assert {name for name in item.values if changed.values[name] != item.values[name]} == {
        'observer.w1'}


def test_a_cause_is_shown_only_where_the_verdict_flips(tmp_path):
    item = dataclasses.replace(_matrix_items(tmp_path, [('edobnc', 0.3)])[0], case='on_slow')
    checked = [beats('edobnc', 'dobnc'), beats('dobnc', 'edobnc')]
    decided = verdict.evaluate_claims(RUNS, checked)     # held, not held
    flips = claims.Cause(2, 'Flips.', (('on_slow', 'edobnc'),))
    stays = claims.Cause(1, 'Stays.', (('on_slow', 'edobnc'),))
    changed = {'flips': (metrics(3.0e-4), None), 'stays': (metrics(0.5e-4), None)}
    runs = [(flips, item, dataclasses.replace(item, run_id='flips')),
            (stays, item, dataclasses.replace(item, run_id='stays'))]
    matrix._causes(decided, runs, RUNS, changed, checked)
    assert decided[1]['cause']['shown'] and decided[1]['cause']['held']
    assert not decided[0]['cause']['shown']
    assert 'Flips. Changed alone' in report._cause_text(decided[1])
    assert 'the claim holds' in report._cause_text(decided[1])
    assert report._cause_text(decided[0]) == ''            # a claim that holds needs none


def test_a_claim_that_fails_without_a_cause_says_so():
    decided = verdict.evaluate_claims(RUNS, [beats('dobnc', 'edobnc')])
    assert report._cause_text(decided[0]) == '    - cause: not measured.'


def test_the_report_gives_the_margins_of_the_fig22_loops():
    common = config.load_parameters()
    case = [found for found in matrix.cases() if found.name == matrix.MARGINS_CASE][0]
    values = case.apply(common)
    item = matrix.MatrixRun(run_id='x', case=case.name, controller='edobnc',
                            values=matrix.bounds_for(values, 'edobnc'), duration=1.0,
                            directory='unused', defaults=common, params_file=None,
                            with_figures=False)
    other = dataclasses.replace(item, case='on_slow')   # not the margins' case: left out
    found = matrix.loop_margins([(item, None), (other, None)])
    assert list(found['runs']) == ['edobnc']
    edobnc = found['runs']['edobnc']
    # docs/MARGINS.md: the paper's gains on the rig, admitted, worst phase margin 40 deg
    assert edobnc['admitted'] and edobnc['stable']
    assert 30.0 <= edobnc['worst']['phase_margin_deg']['value'] < 50.0
    lines = report._margins_section({'margins': found})
    assert any(line.startswith('| EDOBNC | 40.') and line.endswith('| yes | yes |')
               for line in lines)
    assert matrix.loop_margins([(other, None)]) is None
    assert report._margins_section({'margins': None}) == []
