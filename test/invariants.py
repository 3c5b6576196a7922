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

"""The physical invariants every simulated run must keep, shared by the law tests."""

import numpy as np


def assert_physical(run, also_finite=()):
    """
    Assert that a simulated run stayed physical.

    The valve command is finite and within its limit, the tracking error finite, the true
    pressures within [Pt, Ps] and the rod within its stroke; the signals ``also_finite``
    are finite too.
    """
    values = run.parameters
    for name in ('valve_command', 'tracking_error') + tuple(also_finite):
        assert np.all(np.isfinite(run[name])), name
    assert np.max(np.abs(run['valve_command'])) <= values['valve.max_command']
    low, high = values['hydraulics.tank_pressure'], values['hydraulics.supply_pressure']
    for name in ('true_piston_pressure', 'true_rod_pressure'):
        assert np.all((run[name] >= low) & (run[name] <= high)), name
    assert np.all((run['true_position'] >= 0.0)
                  & (run['true_position'] <= values['cylinder.stroke']))
