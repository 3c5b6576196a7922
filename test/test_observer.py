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

"""The extended disturbance observer (core/observer.py), eqs. 12-16 and 26."""

from edob_hydraulics.core import config, observer, simulation
from edob_hydraulics.core.metrics import summary
import numpy as np
import pytest


@pytest.fixture(scope='module')
def values():
    """Return the default parameters."""
    return config.load_parameters()


def measurement(velocity, piston_pressure=1.0e7, rod_pressure=1.0e7):
    """Return a measurement vector ``[x1, x2, P1, P2, Ps]``."""
    return np.array([0.2, velocity, piston_pressure, rod_pressure, 2.5e7])


@pytest.mark.parametrize('velocity, expected', [(0.1, 'extend'), (-0.1, 'retract')])
def test_output_is_the_load_estimate_of_eq_12(values, velocity, expected):
    state = observer.initial_state(values)
    state[observer.DISTURBANCE_ESTIMATE] = 123.0
    out = np.empty(observer.ESTIMATE_SIZE)
    observer.output(state, measurement(velocity), observer.observer_params(values), out)
    b = values['observer.initial_b1'] if expected == 'extend' else -values['observer.initial_b2']
    assert out[observer.LOAD_FORCE_ESTIMATE] == pytest.approx(b * velocity ** 2 + 123.0)
    np.testing.assert_array_equal(out[:observer.STATE_SIZE], state)


@pytest.mark.parametrize('direction', [1.0, -1.0])
@pytest.mark.parametrize('k13', [6.0e6, 1.0e11])
def test_projection_keeps_d_inside_its_bounds(values, direction, k13):
    """A large disturbance (huge velocity error) and a large k13 drive d^ into its bound."""
    tuned = dict(values, **{'observer.k13': k13})
    p = observer.observer_params(tuned)
    state = observer.initial_state(tuned)
    for _ in range(2000):
        state[observer.VELOCITY_ESTIMATE] = -direction * 1.0  # x2~ = x2 - x2^ = +-1 m/s
        observer.update(state, measurement(0.0), 0.0, p)
        d = state[observer.DISTURBANCE_ESTIMATE]
        assert p.disturbance_min <= d <= p.disturbance_max
    # d^' = -k13 x2~ / m: a positive velocity error drives d^ down, onto dmin
    assert d == (p.disturbance_min if direction > 0 else p.disturbance_max)


def test_initial_disturbance_is_projected(values):
    state = observer.initial_state(dict(values, **{'observer.initial_d': 1.0e6}))
    assert state[observer.DISTURBANCE_ESTIMATE] == values['observer.disturbance_max']


@pytest.mark.parametrize('variant', ['dob', 'none'])
def test_zeroed_gains_freeze_the_damping_estimates(values, variant):
    tuned = dict(values)
    for name in observer.VARIANT_ZEROED_GAINS[variant]:
        tuned[name] = 0.0
    p = observer.observer_params(tuned)
    state = observer.initial_state(tuned)
    for velocity in (0.1, -0.1, 0.05):
        observer.update(state, measurement(velocity), 0.3, p)
    assert state[observer.DAMPING_EXTEND_ESTIMATE] == values['observer.initial_b1']
    assert state[observer.DAMPING_RETRACT_ESTIMATE] == values['observer.initial_b2']
    moved = state[observer.DISTURBANCE_ESTIMATE] != values['observer.initial_d']
    assert moved == (variant == 'dob')


def test_adaptation_directions_of_eq_14(values):
    """Faster than estimated while extending: the load is lower than modelled, b1^ falls."""
    p = observer.observer_params(values)
    state = observer.initial_state(values)
    state[observer.VELOCITY_ESTIMATE] = 0.09
    observer.update(state, measurement(0.1), 0.0, p)
    assert state[observer.DAMPING_EXTEND_ESTIMATE] < values['observer.initial_b1']
    assert state[observer.DAMPING_RETRACT_ESTIMATE] == values['observer.initial_b2']
    state = observer.initial_state(values)
    state[observer.VELOCITY_ESTIMATE] = -0.09
    observer.update(state, measurement(-0.1), 0.0, p)  # faster retracting: x2~ < 0
    assert state[observer.DAMPING_RETRACT_ESTIMATE] < values['observer.initial_b2']


def test_corrector_term_of_eq_26(values):
    """With no velocity error, b1^ moves by -k11 / k2 / m x2^2 s T."""
    p = observer.observer_params(values)
    state = observer.initial_state(values)
    state[observer.VELOCITY_ESTIMATE] = 0.1
    observer.update(state, measurement(0.1), 0.01, p)
    expected = (values['observer.initial_b1'] - p.sample_time * p.k11 / p.k2 / p.mass
                * 0.01 * 0.01)
    assert state[observer.DAMPING_EXTEND_ESTIMATE] == pytest.approx(expected)


def test_closed_loop_with_tight_bounds_stays_inside(values):
    tuned = config.load_parameters(overrides=['observer.disturbance_min=-1000.0',
                                              'observer.disturbance_max=1000.0',
                                              'observer.k13=1.0e9'])
    result = simulation.simulate(tuned, 'edobnc', 5.0)
    d = result['disturbance_estimate']
    assert np.all((d >= -1000.0) & (d <= 1000.0))
    assert d.max() == 1000.0 or d.min() == -1000.0  # the projection was active
    assert summary(result)['estimates_bounded']['d']


def test_reevaluate_gives_the_load_estimate_at_the_new_velocity():
    """Eq. 12 at this sample's velocity, with the parameters the observer last gave."""
    values = config.load_parameters()
    state = observer.initial_state(values)
    p = observer.observer_params(values)
    earlier = np.empty(observer.ESTIMATE_SIZE)
    observer.output(state, measurement(0.02), p, earlier)
    now = np.empty(observer.ESTIMATE_SIZE)
    observer.output(state, measurement(-0.05), p, now)
    again = np.empty(observer.ESTIMATE_SIZE)
    observer.reevaluate(earlier, measurement(-0.05), again)
    np.testing.assert_array_equal(again, now)
    assert again[observer.LOAD_FORCE_ESTIMATE] != earlier[observer.LOAD_FORCE_ESTIMATE]


@pytest.mark.parametrize('sliding_variable', [-999.0, 999.0])
def test_projection_keeps_the_damping_estimates_physical(values, sliding_variable):
    """
    Inputs at the edge of the input limits, for long: b1^, b2^ stay in their bounds.

    The defect: estimates driven to about 1e301, with negative damping. Each step's flags
    name the bound the projection holds.
    """
    p = observer.observer_params(values)
    state = observer.initial_state(values)
    flags = set()
    for step in range(20000):
        velocity = 1.9 if step % 2 == 0 else -1.9      # just inside input_limits.max_speed
        flags.add(observer.update(state, measurement(velocity, 4.9e7, 0.0), sliding_variable, p))
        assert np.all(np.isfinite(state))
        for index in (observer.DAMPING_EXTEND_ESTIMATE, observer.DAMPING_RETRACT_ESTIMATE):
            assert p.damping_min <= state[index] <= p.damping_max
    b1 = state[observer.DAMPING_EXTEND_ESTIMATE]
    assert b1 in (p.damping_min, p.damping_max)   # driven onto a bound, and held there
    flag = observer.B1_AT_MAX if b1 == p.damping_max else observer.B1_AT_MIN
    assert any(value & flag for value in flags)


def test_update_reports_no_bound_inside_the_ranges(values):
    p = observer.observer_params(values)
    state = observer.initial_state(values)
    assert observer.update(state, measurement(0.05), 0.001, p) == 0


def test_initial_damping_is_projected(values):
    tuned = dict(values, **{'observer.initial_b1': 1.0e9, 'observer.damping_max': 1.0e7,
                            'observer.initial_b2': 0.0, 'observer.damping_min': 1.0e5})
    state = observer.initial_state(tuned)
    assert state[observer.DAMPING_EXTEND_ESTIMATE] == 1.0e7
    assert state[observer.DAMPING_RETRACT_ESTIMATE] == 1.0e5


def test_default_damping_bounds_leave_the_paper_scenario_alone(values):
    """The wide default bounds are never reached by the EDOBNC in the paper's scenario."""
    run = simulation.simulate(values, 'edobnc', 8.0)
    for signal in ('damping_extend_estimate', 'damping_retract_estimate'):
        assert values['observer.damping_min'] < run[signal].min()
        assert run[signal].max() < values['observer.damping_max']
    assert summary(run)['estimates_bounded'] == {'b1': True, 'b2': True, 'd': True}
