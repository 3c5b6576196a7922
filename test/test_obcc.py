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

"""Observer-based cascade controller (core/laws/obcc.py): known answer, estimate, invariants."""

from edob_hydraulics.core import config, simulation
from edob_hydraulics.core.laws import obcc
from edob_hydraulics.core.metrics import summary
from invariants import assert_physical
import numpy as np
import pytest

DURATION = 20.0           # two periods of the slow trajectory
NO_LOAD_TOLERANCE = 1.0e-6   # no load: the lumped model is exact
IDEAL_TOLERANCE = 2.0e-5     # damper only: the observer lag leaves micrometres
NO_LOAD_ESTIMATE_TOLERANCE = 10.0   # N


def _run(overrides, duration=DURATION, solenoid_on=True):
    overrides = dict(overrides, **{'load.solenoid_on': solenoid_on})
    return simulation.simulate(config.load_parameters(overrides=overrides), 'obcc', duration)


IDEAL = {'load.coulomb_friction': 0.0, 'load.hysteresis_model': 'none'}


def test_no_load_tracks_to_sub_micrometre():
    overrides = dict(IDEAL)
    for name in ('damping_extend', 'damping_retract'):
        overrides[f'load.solenoid_on_values.{name}'] = 0.0
    result = _run(overrides)
    assert_physical(result, ('disturbance_estimate',))
    assert summary(result)['max_abs_error_m'] < NO_LOAD_TOLERANCE
    # Only the start-up transient of the filters, against a load of tens of kN otherwise.
    assert np.max(np.abs(result['disturbance_estimate'])) < NO_LOAD_ESTIMATE_TOLERANCE


@pytest.mark.parametrize('solenoid_on', [True, False])
def test_ideal_conditions_track_to_micrometres(solenoid_on):
    result = _run(IDEAL, solenoid_on=solenoid_on)
    assert_physical(result, ('disturbance_estimate',))
    assert summary(result)['max_abs_error_m'] < IDEAL_TOLERANCE


@pytest.mark.parametrize('solenoid_on', [True, False])
def test_paper_disturbances_keep_invariants_and_bounded_estimate(solenoid_on):
    result = _run({}, duration=40.0, solenoid_on=solenoid_on)
    assert_physical(result, ('disturbance_estimate',))
    metrics = summary(result)
    assert metrics['finite']
    assert metrics['estimates_bounded'] == {'d_lumped': True}
    assert metrics['max_abs_error_m'] < 1.0e-3


def test_estimate_follows_the_true_load():
    result = _run({})
    traces = result.signals
    load = traces['true_load_force']
    estimate = traces['disturbance_estimate']
    # The lumped estimate is the load seen through a low-pass filter: same size, small lag.
    peak = np.max(np.abs(load))
    assert np.max(np.abs(estimate)) == pytest.approx(peak, rel=0.1)
    assert np.sqrt(np.mean((estimate - load) ** 2)) < 0.1 * peak


def test_initial_state_gives_the_initial_estimate():
    values = config.load_parameters(overrides={'obcc.initial_disturbance': 1234.0})
    params = obcc.build_params(values)
    state = obcc.initial_state(values)
    out = np.empty(len(obcc.FIELDS))
    obcc.control(np.array([0.05, 0.0, 0.0, 0.0]), np.zeros(5), np.zeros(4), state, params, out)
    assert out[obcc.DISTURBANCE_ESTIMATE] == pytest.approx(1234.0)


def test_internal_fields_are_reported():
    run = simulation.simulate(config.load_parameters(), 'obcc', 0.01)
    assert set(obcc.FIELDS) <= set(run.names)
    assert all(run.unit(name) == obcc.UNITS[name] for name in obcc.FIELDS)
