"""Figures of merit (core/metrics.py)."""

import math

from edob_hydraulics.core import metrics
from edob_hydraulics.core.metrics import summary
from edob_hydraulics.core.rundata import RunData, RunInfo, units_of
import numpy as np
import pytest

SAMPLE_TIME = 1.0e-3
PERIOD = 10.0


def test_tracking_figures():
    peak, rms = metrics.tracking_figures([3.0, -4.0, 0.0, 0.0])
    assert peak == 4.0
    assert rms == pytest.approx(2.5)
    assert all(math.isnan(value) for value in metrics.tracking_figures([]))


@pytest.mark.parametrize('samples, complete', [(40000, 4), (39999, 3), (40001, 4), (9999, 0),
                                               (10000, 1)])
def test_cycles_count_complete_periods(samples, complete):
    """Samples 0 .. T - dt cover the period [0, T): 40 s of 1 ms samples hold four cycles."""
    time = np.arange(samples) * SAMPLE_TIME
    spans = metrics.cycles(time, PERIOD)
    assert len(spans) == complete
    for index, (first, last) in enumerate(spans):
        assert last - first == int(round(PERIOD / SAMPLE_TIME))
        assert time[first] == pytest.approx(index * PERIOD)


@pytest.mark.parametrize('period', [None, 0.0, -1.0])
def test_no_cycles_without_a_period(period):
    assert metrics.cycles(np.arange(100) * SAMPLE_TIME, period) == []


def test_per_cycle_figures_see_each_cycle():
    time = np.arange(30000) * SAMPLE_TIME
    error = np.where(time < PERIOD, 2.0e-3, 1.0e-3)
    error[-1] = -5.0e-3
    figures = metrics.per_cycle_figures(time, error, PERIOD)
    assert [entry['max_abs_error_m'] for entry in figures] == [2.0e-3, 1.0e-3, 5.0e-3]
    assert figures[0]['rms_error_m'] == pytest.approx(2.0e-3)


def test_saturated_fraction():
    assert metrics.saturated_fraction([10.0, -10.0, 5.0, 0.0], 10.0) == 0.5
    assert math.isnan(metrics.saturated_fraction([], 10.0))


def run_of(error, command, pressures, period=None, estimates=(), true_pressures=None):
    """Return a RunData of the given signals at 1 ms sampling."""
    time = np.arange(len(error)) * SAMPLE_TIME
    signals = {'tracking_error': np.asarray(error, dtype=float),
               'valve_command': np.asarray(command, dtype=float),
               'piston_pressure': pressures[:, 0], 'rod_pressure': pressures[:, 1]}
    if true_pressures is not None:
        signals['true_piston_pressure'] = true_pressures[:, 0]
        signals['true_rod_pressure'] = true_pressures[:, 1]
    for _, signal, values, _ in estimates:
        signals[signal] = values
    info = RunInfo(controller='edobnc', max_command=10.0, period=period,
                   estimates=tuple((name, signal, bounds)
                                   for name, signal, _, bounds in estimates))
    return RunData(time, signals, info, units_of(signals))


def test_summary_keys_and_bounds():
    time = np.arange(20000) * SAMPLE_TIME
    pressures = np.column_stack([np.full(time.size, 1.0e6), np.full(time.size, 2.0e7)])
    estimates = (('b1', 'damping_extend_estimate', np.full(time.size, 3.0e6), None),
                 ('b2', 'damping_retract_estimate', np.full(time.size, 2.0e6), None),
                 ('d', 'disturbance_estimate', np.linspace(-3.0e4, 0.0, time.size),
                  (-2.0e4, 2.0e4)))
    result = summary(run_of(1.0e-4 * np.sin(time), np.full(time.size, 1.0), pressures, PERIOD,
                            estimates))
    for key in ('max_abs_error_m', 'rms_error_m', 'last_cycle_max_abs_error_m',
                'last_cycle_rms_error_m', 'valve_saturated_fraction', 'min_pressure_pa',
                'max_pressure_pa', 'final_estimates', 'finite'):
        assert key in result
    assert len(result['per_cycle']) == 2
    assert result['min_pressure_pa'] == 1.0e6 and result['max_pressure_pa'] == 2.0e7
    assert result['final_estimates'] == {'b1': 3.0e6, 'b2': 2.0e6, 'd': 0.0}
    assert result['estimates_bounded'] == {'b1': True, 'b2': True, 'd': False}
    assert result['finite']
    assert result['controller'] == 'edobnc'


def test_summary_without_period_uses_the_whole_run():
    error = np.linspace(0.0, 1.0e-3, 100)
    result = summary(run_of(error, np.zeros(100), np.ones((100, 2))))
    assert result['last_cycle_max_abs_error_m'] == result['max_abs_error_m']
    assert 'final_estimates' not in result


def test_summary_flags_non_finite():
    error = np.zeros(10)
    error[3] = math.nan
    assert not summary(run_of(error, np.zeros(10), np.ones((10, 2))))['finite']


def test_summary_judges_the_true_pressures_where_there_are_any():
    """A simulation with sensor models is judged on the physics, not on the noisy reading."""
    measured = np.full((10, 2), 3.0e7)   # a quantised, noisy reading above Ps
    true = np.full((10, 2), 2.0e7)
    assert summary(run_of(np.zeros(10), np.zeros(10), measured))['max_pressure_pa'] == 3.0e7
    assert summary(run_of(np.zeros(10), np.zeros(10), measured,
                          true_pressures=true))['max_pressure_pa'] == 2.0e7
