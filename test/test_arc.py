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

"""Adaptive robust controller (core/laws/arc.py): known answer, projection, invariants."""

from edob_hydraulics.core import config, simulation
from edob_hydraulics.core.laws import arc
from edob_hydraulics.core.metrics import summary
from invariants import assert_physical
import numpy as np
import pytest

DURATION = 20.0          # two periods of the slow trajectory
IDEAL_TOLERANCE = 5.0e-6  # exact model and estimates, adaptation off
# Adaptation on: the reversal transients excite the estimates (dn^ swings by about 1 kN with
# the solenoid off), which leaves some tens of micrometres.
ADAPTIVE_IDEAL_TOLERANCE = 5.0e-5
ESTIMATES = ('b1', 'b2', 'friction', 'd')
ADAPTATION_OFF = {f'arc.adaptation_gain.{name}': 0.0 for name in arc.PARAMETER_NAMES}


def _ideal(values_off=False):
    """Exact design model: no friction, no hysteresis, true initial estimates."""
    base = config.load_parameters()
    on = 'load.solenoid_off_values.' if values_off else 'load.solenoid_on_values.'
    return {'load.coulomb_friction': 0.0, 'load.hysteresis_model': 'none',
            'load.solenoid_on': not values_off,
            'arc.initial_estimate.b1': base[on + 'damping_extend'],
            'arc.initial_estimate.b2': base[on + 'damping_retract'],
            'arc.initial_estimate.friction': 0.0, 'arc.initial_estimate.disturbance': 0.0}


def _run(overrides, duration=DURATION):
    return simulation.simulate(config.load_parameters(overrides=overrides), 'arc', duration)


@pytest.mark.parametrize('solenoid_off', [False, True])
@pytest.mark.parametrize('adaptation', [True, False])
def test_ideal_conditions_track_to_micrometres(solenoid_off, adaptation):
    overrides = _ideal(solenoid_off)
    if not adaptation:
        overrides.update(ADAPTATION_OFF)
    result = _run(overrides)
    assert_physical(result)
    tolerance = ADAPTIVE_IDEAL_TOLERANCE if adaptation else IDEAL_TOLERANCE
    assert summary(result)['max_abs_error_m'] < tolerance


@pytest.fixture(scope='module')
def paper_run():
    """Slow trajectory, solenoid on, the default (paper) disturbances, 40 s."""
    return simulation.simulate(config.load_parameters(), 'arc', 40.0)


def test_paper_disturbances_keep_invariants(paper_run):
    assert_physical(paper_run)
    assert summary(paper_run)['finite']


def test_paper_disturbances_keep_estimates_bounded(paper_run):
    metrics = summary(paper_run)
    assert set(metrics['estimates_bounded']) == set(ESTIMATES)
    assert all(metrics['estimates_bounded'].values())
    low, high = metrics['estimate_ranges']['b1']
    assert low < high  # the estimates adapt


def test_paper_disturbances_track_better_than_a_millimetre(paper_run):
    metrics = summary(paper_run)
    assert metrics['max_abs_error_m'] < 1.0e-3
    assert metrics['last_cycle_rms_error_m'] < metrics['max_abs_error_m']


@pytest.mark.parametrize('name, bound_name, bound', [
    ('b1', 'upper_bound.b1', 4.0e6),             # true 7.08e6 pulls b1^ up
    ('d', 'lower_bound.disturbance', -1000.0),    # dn^ settles near -3.5 kN without the bound
])
def test_projection_keeps_estimate_at_its_bound(name, bound_name, bound):
    result = _run({f'arc.{bound_name}': bound})
    assert_physical(result)
    metrics = summary(result)
    assert metrics['estimates_bounded'][name]
    low, high = metrics['estimate_ranges'][name]
    reached = high if bound_name.startswith('upper') else low
    assert reached == pytest.approx(bound, rel=1e-12)


def test_projection_of_one_sample_stops_at_the_bound():
    values = config.load_parameters()
    params = arc.build_params(values)
    state = arc.initial_state(values)
    state[0] = params.upper_bound[0]
    out = np.empty(len(arc.FIELDS))
    # Extending slower than desired: the adaptation asks for a larger b1^.
    measurement = np.array([0.1, 0.05, 1.5e7, 1.0e7])
    reference = np.array([0.1, 0.08, 0.0, 0.0])
    arc.control(measurement, np.zeros(5), reference, state, params, out)
    assert state[0] == params.upper_bound[0]
    assert state[arc.PARAMETER_COUNT] == 0.0  # the projected rate


def test_initial_estimate_outside_bounds_is_clamped():
    values = config.load_parameters(overrides={'arc.initial_estimate.b1': 5.0e7})
    assert arc.initial_state(values)[0] == values['arc.upper_bound.b1']


def test_inverted_bounds_are_rejected():
    values = config.load_parameters(overrides={'arc.lower_bound.b1': 2.0e7})
    with pytest.raises(config.ParameterError, match='arc.lower_bound.b1'):
        arc.build_params(values)


def test_internal_fields_are_reported():
    run = simulation.simulate(config.load_parameters(), 'arc', 0.01)
    assert set(arc.FIELDS) <= set(run.names)
    assert all(run.unit(name) == arc.UNITS[name] for name in arc.FIELDS)
