"""The reproduction package without simulating: claims as data, verdicts, scenarios, report."""

from edob_hydraulics.core import laws
from edob_hydraulics.reproduction import claims, matrix, report, verdict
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
                 '(0.2 mm)', 'holds': True}]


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
                                          '* EDOBNC rms_error_m', 'holds': True}]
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
    """Every quantity of a claim names a scenario and a controller the matrix runs."""
    runs = {(scenario.name, controller) for scenario in matrix.scenarios()
            for controller in matrix.scenario_controllers(scenario.name)}
    for claim in claims.CLAIMS:
        for quantity in claims.quantities(claim):
            assert verdict.matching_runs(quantity, dict.fromkeys(runs)), (claim.text, quantity)


def test_the_matrix_names_controllers_of_the_table():
    named = set(matrix.CONTROLLERS).union(*matrix.EXTRA_CONTROLLERS.values())
    assert named <= set(laws.CONTROLLERS)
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
