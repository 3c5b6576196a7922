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


@pytest.mark.parametrize('samples', [10000, 10001])   # even: a Nyquist bin; odd: none
def test_high_frequency_rms_sees_only_what_is_above_the_cutoff(samples):
    time = np.arange(samples) * SAMPLE_TIME
    slow = 2.0 + np.sin(2.0 * np.pi * 0.1 * time)             # the tracking command
    chatter = 0.3 * np.sin(2.0 * np.pi * 200.0 * time)
    # Not a whole number of periods in the odd case: a little leakage, 1e-5 of the amplitude.
    assert metrics.high_frequency_rms(slow, SAMPLE_TIME) == pytest.approx(0.0, abs=1e-5)
    both = metrics.high_frequency_rms(slow + chatter, SAMPLE_TIME)
    assert both == pytest.approx(0.3 / math.sqrt(2.0), rel=1e-3)   # a sine's RMS
    # Parseval: everything above 0 Hz is the trace's standard deviation.
    assert metrics.high_frequency_rms(slow + chatter, SAMPLE_TIME, frequency=-1.0) == \
        pytest.approx(np.std(slow + chatter), rel=1e-9)
    assert metrics.high_frequency_rms(3.0 * chatter, SAMPLE_TIME) == pytest.approx(3.0 * both,
                                                                                   rel=1e-3)
    assert math.isnan(metrics.high_frequency_rms([1.0], SAMPLE_TIME))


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


# Figures of the reproduction's claims.

def test_true_error_figures_use_the_true_position():
    time = np.arange(20000) * SAMPLE_TIME
    reference = np.zeros(time.size)
    measured_error = np.full(time.size, 2.0e-5)     # the measured position's error
    run = run_of(measured_error, np.zeros(time.size), np.ones((time.size, 2)), PERIOD)
    assert metrics.true_error_figures(run) == {}    # a recording: no true position
    run.signals['reference_position'] = reference
    run.signals['true_position'] = np.full(time.size, -1.0e-5)
    result = metrics.true_error_figures(run)
    assert result['true_max_abs_error_m'] == pytest.approx(1.0e-5)
    assert result['true_rms_error_m'] == pytest.approx(1.0e-5)
    assert result['true_last_cycle_max_abs_error_m'] == pytest.approx(1.0e-5)
    assert len(result['true_per_cycle']) == 2
    assert result['true_per_cycle'][1]['true_rms_error_m'] == pytest.approx(1.0e-5)


def test_pressure_margins():
    piston = np.array([2.0e6, 1.0e7, 2.4e7])
    rod = np.array([5.0e6, 5.0e5, 1.0e7])
    margins = metrics.pressure_margins(piston, rod, 0.0, 2.5e7)
    assert margins['p1_above_tank_pa'] == 2.0e6
    assert margins['p1_below_supply_pa'] == pytest.approx(1.0e6)
    assert margins['p2_above_tank_pa'] == 5.0e5
    assert margins['min_pa'] == 5.0e5
    assert margins['min_fraction'] == pytest.approx(0.02)
    clamped = metrics.pressure_margins(np.array([0.0, 1.0e7]), rod[:2], 0.0, 2.5e7)
    assert clamped['min_pa'] == 0.0 and clamped['min_fraction'] == 0.0


def test_sum_pressure_figures_see_drift_and_limits():
    time = np.arange(30000) * SAMPLE_TIME
    steady = metrics.sum_pressure_figures(time, np.full(time.size, 1.0e7),
                                          np.full(time.size, 5.0e6), PERIOD, 0.0, 2.5e7)
    assert steady['last_drift_fraction'] == 0.0
    assert steady['margin_fraction'] == pytest.approx(1.5e7 / 5.0e7)
    assert steady['last_cycle_margin_fraction'] == pytest.approx(1.5e7 / 5.0e7)
    drifting = metrics.sum_pressure_figures(time, np.linspace(1.0e7, 2.5e7, time.size),
                                            np.full(time.size, 5.0e6), PERIOD, 0.0, 2.5e7)
    assert drifting['last_drift_fraction'] == pytest.approx(0.2, rel=1e-3)
    assert drifting['last_cycle_margin_fraction'] == pytest.approx(0.4, rel=1e-3)  # 2e7..3e7
    assert len(drifting['cycle_means_pa']) == 3
    assert metrics.sum_pressure_figures(time[:10], np.ones(10), np.ones(10), PERIOD, 0.0,
                                        2.5e7)['last_drift_fraction'] is None


def _sine(samples=20000):
    time = np.arange(samples) * SAMPLE_TIME
    return time, np.cos(2.0 * np.pi * time / PERIOD)   # reverses + to - at T/4, - to + at 3T/4


def test_reversal_errors_by_direction():
    time, velocity = _sine()
    error = np.zeros(time.size)
    error[2500] = 3.0e-4      # at the positive-to-negative reversal (t = 2.5 s)
    error[7500] = -1.0e-4     # at the negative-to-positive one
    result = metrics.reversal_errors(error, velocity, 100)
    assert result['positive_to_negative']['max_abs_error_m'] == 3.0e-4
    assert result['negative_to_positive']['max_abs_error_m'] == 1.0e-4
    assert result['positive_to_negative']['count'] == 2
    none = metrics.reversal_errors(error, np.ones(time.size), 100)
    assert math.isnan(none['positive_to_negative']['max_abs_error_m'])


def test_reversal_jump_and_loop_width():
    time, velocity = _sine()
    friction = 2500.0 * np.sign(velocity)
    jumps = metrics.reversal_jump(friction, velocity, 50)
    assert jumps['positive_to_negative'] == pytest.approx(-5000.0)
    assert jumps['negative_to_positive'] == pytest.approx(5000.0)
    # A force that lags the velocity (hysteresis) has a positive width at v = 0; a force
    # that is a function of the velocity alone has none.
    lagging = 1000.0 * np.cos(2.0 * np.pi * time / PERIOD - 0.3)
    assert metrics.loop_width_at_zero_velocity(lagging, velocity) > 0.0
    assert metrics.loop_width_at_zero_velocity(3.0 * velocity, velocity) == pytest.approx(
        0.0, abs=1e-6)
    leading = 1000.0 * np.cos(2.0 * np.pi * time / PERIOD + 0.3)
    assert metrics.loop_width_at_zero_velocity(leading, velocity) < 0.0
    assert math.isnan(metrics.loop_width_at_zero_velocity(velocity, np.ones(time.size)))
