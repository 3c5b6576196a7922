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

"""The PI controller with velocity feed-forward (core/laws/pi.py), eq. 35."""

import math

from edob_hydraulics.core import config
from edob_hydraulics.core.laws import pi
import numpy as np
import pytest


@pytest.fixture(scope='module')
def params():
    """Return the PI parameters of the defaults."""
    return pi.build_params(config.load_parameters())


def control(params, position, reference, integral=0.0):
    """Return ``(u, integral after, internals)`` of one call."""
    state = np.array([integral])
    out = np.empty(len(pi.FIELDS))
    u = pi.control(np.array([position, 0.0, 1.0e7, 1.0e7]), np.zeros(5),
                   np.asarray(reference, dtype=float), state, params, out)
    return u, state[0], out


@pytest.mark.parametrize('position, reference, integral', [
    (0.2, (0.2005, 0.01, 0.0, 0.0), 0.0), (0.2, (0.199, -0.02, 0.0, 0.0), 1.0e-3),
    (0.3, (0.3, 0.0, 0.0, 0.0), -2.0e-3)])
def test_eq_35(params, position, reference, integral):
    u, after, out = control(params, position, reference, integral)
    error = reference[0] - position
    assert u == pytest.approx(params.kp * error + params.ki * integral + params.kv * reference[1])
    assert after == pytest.approx(integral + params.sample_time * error)
    assert out[1] == pytest.approx(-error)  # reported as x1 - xd like the other controllers
    assert out[2] == integral


@pytest.mark.parametrize('offset', [1.0, -1.0])
def test_saturation(params, offset):
    u, _, _ = control(params, 0.3, (0.3 + offset, 0.0, 0.0, 0.0))
    assert u == math.copysign(params.max_command, offset)


def test_non_finite_gives_zero(params):
    u, _, _ = control(params, math.nan, (0.3, 0.0, 0.0, 0.0))
    assert u == 0.0
