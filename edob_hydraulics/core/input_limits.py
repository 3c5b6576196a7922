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

"""
Physical plausibility of the loop's inputs: what no sensor of a working rig can report.

A decoded message may be finite and well formed and still impossible: a chamber pressure
far above the supply, a rod speed no valve can drive, a sliding variable of 1e300. Fed to the
observer such values drive its estimates anywhere (b^ to 1e301 was seen), so the observer
and the controllers refuse them, and the message is dropped and counted as out_of_range.

The limits are parameters (``input_limits.*``) except the pressures': [0, 2 Ps]. Below 0 is
no absolute pressure at all; above, a single-rod cylinder would have to intensify the supply
by more than its area ratio (about 2 here).
"""

from __future__ import annotations

from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np
import numpy.typing as npt

OUT_OF_RANGE = 'out_of_range'
PRESSURE_FACTOR = 2.0   # pressures within [0, 2 Ps]
_PRESSURE_FIELDS = ((2, 'piston_pressure'), (3, 'rod_pressure'), (4, 'supply_pressure'))


class InputLimits(NamedTuple):
    """The plausible range of the loop's inputs."""

    max_pressure: float        # [Pa] 2 Ps
    max_speed: float           # [m/s] |x2|
    max_sliding_variable: float  # [m/s] |s|


def input_limits(values: Mapping[str, Any]) -> InputLimits:
    """Return the InputLimits of the flat parameters (those a node declares)."""
    return InputLimits(
        max_pressure=PRESSURE_FACTOR * values['hydraulics.supply_pressure'],
        max_speed=values['input_limits.max_speed'],
        max_sliding_variable=values.get('input_limits.max_sliding_variable', np.inf))


def measurement_fault(measurement: npt.NDArray[np.float64] | Sequence[float],
                      limits: InputLimits) -> str | None:
    """
    Return why a measurement (x1, x2, P1, P2, Ps) is implausible, or None.

    The text names the field and the limit, never the other fields.
    """
    if abs(measurement[1]) > limits.max_speed:
        return f'|rod_velocity| above input_limits.max_speed ({limits.max_speed:g} m/s)'
    for index, name in _PRESSURE_FIELDS:
        if not 0.0 <= measurement[index] <= limits.max_pressure:
            return (f'{name} outside [0, {limits.max_pressure:g}] Pa (twice '
                    'hydraulics.supply_pressure)')
    return None


def sliding_variable_fault(value: float, limits: InputLimits) -> str | None:
    """Return why a sliding variable s (eq. 19) is implausible, or None."""
    if abs(value) > limits.max_sliding_variable:
        return (f'|s| above input_limits.max_sliding_variable '
                f'({limits.max_sliding_variable:g} m/s)')
    return None
