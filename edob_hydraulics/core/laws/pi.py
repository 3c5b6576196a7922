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
PI controller with velocity feed-forward, the industrial baseline of eq. 35.

``u = kp (xd - x1) + ki int (xd - x1) dt + kv xd'``, saturated at the valve limit. The
integral is a forward rectangle over the sample.

Anti-windup behind a held valve (``WHILE_HELD``): while the valve does not follow the
command (e-stop, trip; sequencing/bumpless.py) the node runs the law on a copy of the state,
so the integral stays where the hold found it and does not wind up.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, NamedTuple

from edob_hydraulics.core import model
from edob_hydraulics.core.jit import jit
import numpy as np
import numpy.typing as npt

FIELDS = ('valve_command', 'tracking_error', 'error_integral')
UNITS = {'valve_command': 'V', 'tracking_error': 'm', 'error_integral': 'm s'}
WHILE_HELD = 'freeze'


class PIParams(NamedTuple):
    """Gains of eq. 35."""

    sample_time: float
    kp: float
    ki: float
    kv: float
    max_command: float


def build_params(values: Mapping[str, Any]) -> PIParams:
    """Build PIParams from validated flat parameters."""
    return model.gather(values, PIParams, ('', 'pi.', 'valve.'))


def initial_state(values: Mapping[str, Any],
                  initial_velocity: float = 0.0) -> npt.NDArray[np.float64]:
    """Return the state: the integral of the error, zero at the start."""
    return np.zeros(1)


@jit
def control(measurement: npt.NDArray[np.float64], estimates: npt.NDArray[np.float64],
            reference: npt.NDArray[np.float64], state: npt.NDArray[np.float64], p: PIParams,
            out: npt.NDArray[np.float64]) -> float:
    """
    Compute the command of one sample; write FIELDS into ``out``.

    ``state[0]`` holds ``int (xd - x1) dt`` up to this sample and is advanced here;
    ``estimates`` is unused.
    The tracking error reported is ``x1 - xd``, as for the other controllers.
    """
    position_error = reference[0] - measurement[0]
    integral = state[0]
    command = p.kp * position_error + p.ki * integral + p.kv * reference[1]    # eq. 35
    command = min(max(command, -p.max_command), p.max_command)
    if not math.isfinite(command):
        command = 0.0
    state[0] = integral + p.sample_time * position_error
    out[0] = command
    out[1] = -position_error
    out[2] = integral
    return command
