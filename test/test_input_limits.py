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

"""Physical plausibility of the loop's inputs (core/input_limits.py)."""

from edob_hydraulics.core import config, input_limits
import numpy as np
import pytest

SUPPLY = 2.5e7


@pytest.fixture(scope='module')
def limits():
    """Return the InputLimits of the defaults."""
    return input_limits.input_limits(config.load_parameters())


def measurement(**changes):
    """Return a plausible measurement [x1, x2, P1, P2, Ps], with the named values changed."""
    values = {'position': 0.2, 'velocity': 0.05, 'piston': 5.0e6, 'rod': 9.0e6,
              'supply': SUPPLY}
    values.update(changes)
    return np.array(list(values.values()))


def test_the_default_limits(limits):
    assert limits.max_pressure == 2.0 * SUPPLY
    assert limits.max_speed == 2.0
    assert limits.max_sliding_variable == 1000.0


@pytest.mark.parametrize('changes', [
    {}, {'velocity': -2.0}, {'velocity': 2.0}, {'piston': 0.0}, {'rod': 2.0 * SUPPLY},
    {'supply': 0.0}, {'position': -5.0},   # position is not judged: a sensor may read off
])
def test_plausible_measurements_pass(limits, changes):
    assert input_limits.measurement_fault(measurement(**changes), limits) is None


@pytest.mark.parametrize('changes, names', [
    ({'velocity': 2.01}, 'rod_velocity'),
    ({'velocity': -1.0e301}, 'rod_velocity'),
    ({'piston': -1.0}, 'piston_pressure'),
    ({'piston': 2.0 * SUPPLY * (1 + 1e-9)}, 'piston_pressure'),
    ({'rod': 1.0e301}, 'rod_pressure'),
    ({'supply': -1.0e5}, 'supply_pressure'),
])
def test_implausible_measurements_are_named(limits, changes, names):
    fault = input_limits.measurement_fault(measurement(**changes), limits)
    assert fault is not None and names in fault
    assert str(list(changes.values())[0]) not in fault   # names the limit, not the value


@pytest.mark.parametrize('value, refused', [
    (0.0, False), (999.0, False), (-1000.0, False), (1000.5, True), (-1.0e301, True)])
def test_sliding_variable_limit(limits, value, refused):
    fault = input_limits.sliding_variable_fault(value, limits)
    assert (fault is not None) == refused
    if refused:
        assert 'input_limits.max_sliding_variable' in fault


def test_a_controller_without_the_sliding_limit_takes_any_s():
    values = {name: value for name, value in config.load_parameters().items()
              if name != 'input_limits.max_sliding_variable'}
    limits = input_limits.input_limits(values)
    assert input_limits.sliding_variable_fault(1.0e300, limits) is None
