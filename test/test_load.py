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

"""The simulated load (core/load.py): damping of eq. 7, friction, hysteresis."""

import math

from edob_hydraulics.core import load
import pytest

B1 = 3.54e6
B2 = 2.45e6
BAND = 1.0e-3
DELTA = 2.0e-3


@pytest.mark.parametrize('velocity, expected', [
    (0.1, B1 * 0.01), (-0.1, -B2 * 0.01), (0.0, 0.0)])
def test_quadratic_damping_eq_7(velocity, expected):
    assert load.quadratic_damping(velocity, B1, B2) == pytest.approx(expected)


@pytest.mark.parametrize('velocity', [-1.0, -0.01, 0.01, 1.0])
def test_friction_opposes_motion_and_saturates(velocity):
    force = load.friction_force(velocity, 2500.0, BAND)
    assert math.copysign(1.0, force) == math.copysign(1.0, velocity)
    assert abs(force) == pytest.approx(2500.0, rel=1e-6)


def test_friction_is_smooth_through_zero():
    assert load.friction_force(0.0, 2500.0, BAND) == 0.0
    assert abs(load.friction_force(1e-5, 2500.0, BAND)) < 2500.0 * 0.02


@pytest.mark.parametrize('velocity', [0.05, -0.05])
def test_bouc_wen_state_travels_to_the_sign_of_velocity(velocity):
    z = 0.0
    step = 1.0e-4
    for _ in range(10000):  # travel 50 mm = 25 delta
        z += step * load.hysteresis_rate(load.HYSTERESIS_BOUC_WEN, z, velocity, B1, B2, DELTA,
                                         0.01)
        assert -1.0 <= z <= 1.0
    assert z == pytest.approx(math.copysign(1.0, velocity), abs=1e-6)


def test_bouc_wen_is_rate_independent():
    """The same travel gives the same z whatever the speed."""
    finals = []
    for velocity in (0.01, 0.1):
        z = 0.0
        steps = 1000
        step = 1.0e-3 / velocity / steps  # 1 mm of travel
        for _ in range(steps):
            z += step * load.hysteresis_rate(load.HYSTERESIS_BOUC_WEN, z, velocity, B1, B2,
                                             DELTA, 0.01)
        finals.append(z)
    assert finals[0] == pytest.approx(finals[1], rel=1e-9)


def _turned(velocity, factor, travel=1.0e-3, steps=1000):
    """Return z after ``travel`` from z = 0 at ``velocity`` with the retraction factor."""
    z = 0.0
    step = travel / abs(velocity) / steps
    for _ in range(steps):
        z += step * load.hysteresis_rate(load.HYSTERESIS_BOUC_WEN, z, velocity, B1, B2, DELTA,
                                         0.01, factor)
        assert -1.0 <= z <= 1.0     # the asymmetry keeps the state bounded
    return z


def test_the_symmetric_hysteresis_is_the_default_to_the_bit():
    for velocity in (0.05, -0.05):
        for z in (-0.7, 0.0, 0.3):
            assert load.hysteresis_rate(load.HYSTERESIS_BOUC_WEN, z, velocity, B1, B2, DELTA,
                                        0.01) == load.hysteresis_rate(
                load.HYSTERESIS_BOUC_WEN, z, velocity, B1, B2, DELTA, 0.01, 1.0)


def test_the_retraction_factor_scales_only_the_retracting_travel():
    assert _turned(0.05, 0.25) == _turned(0.05, 1.0)              # extending: unchanged
    # retracting over a quarter of the travel: 1 mm turns z as far as 4 mm would
    assert _turned(-0.05, 0.25) == pytest.approx(_turned(-0.05, 1.0, travel=4.0e-3), rel=1e-6)
    assert abs(_turned(-0.05, 0.25)) > abs(_turned(-0.05, 1.0))


def test_maxwell_force_lags_to_the_static_curve():
    force = 0.0
    velocity = 0.1
    tau = 0.01
    for _ in range(10000):
        force += 1.0e-5 * load.hysteresis_rate(load.HYSTERESIS_MAXWELL, force, velocity, B1, B2,
                                               DELTA, tau)
    assert force == pytest.approx(load.quadratic_damping(velocity, B1, B2), rel=1e-3)


@pytest.mark.parametrize('model', [load.HYSTERESIS_NONE, load.HYSTERESIS_BOUC_WEN,
                                   load.HYSTERESIS_MAXWELL])
def test_load_force_is_the_sum_of_its_parts(model):
    velocity = -0.03
    state = 0.5 if model != load.HYSTERESIS_MAXWELL else -1234.0
    hysteresis = 1500.0
    friction = load.friction_force(velocity, 2500.0, BAND)
    expected = {load.HYSTERESIS_NONE: load.quadratic_damping(velocity, B1, B2) + friction,
                load.HYSTERESIS_BOUC_WEN: load.quadratic_damping(velocity, B1, B2)
                + hysteresis * state + friction,
                load.HYSTERESIS_MAXWELL: state + friction}[model]
    assert load.load_force(model, state, velocity, B1, B2, hysteresis, 2500.0, BAND) == \
        pytest.approx(expected)


def test_no_hysteresis_has_no_state_rate():
    assert load.hysteresis_rate(load.HYSTERESIS_NONE, 0.3, 0.1, B1, B2, DELTA, 0.01) == 0.0


def test_model_names_match_the_schema():
    from edob_hydraulics.core import config
    assert set(load.HYSTERESIS_MODELS) == set(
        config.load_schema()['load.hysteresis_model'].choices)
