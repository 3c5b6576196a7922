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
Observer-based cascade control (OBCC), the second baseline of Fig. 22.

Pi, Wang, "Observer-based cascade control of a 6-DOF parallel hydraulic manipulator in joint
space coordinate", Mechatronics 20(6) 2010 648-655 (Guo's ref. [30]), reduced to one actuator.
Only the abstract could be read (docs/baselines_research.md, section 3), so this is a
RECONSTRUCTION of its five stated features: a disturbance observer estimates and compensates
one lumped perturbation (Guo: parameter uncertainty and disturbance treated as one), an inner
loop masks the hydraulic dynamics, a standard motion law runs in the outer loop on a nominal
mass, no full load model is needed, and no acceleration is fed back. The labels O1-O6 are the
research note's, not Pi & Wang's equation numbers.

Lumped model (O1): ``m x2' = F_L - D`` with the nominal mass m; D holds the whole load (damper,
hysteresis, friction) and any mass error.

Disturbance observer (O2b), a binomial second-order Q-filter ``Q = wq^2 / (s + wq)^2``::

    D^ = Q F_L - m (wq^2 s / (s + wq)^2) x2

Both filters are proper, so D^ needs no acceleration; each is the state-space filter
``xi1' = xi2, xi2' = -wq^2 xi1 - 2 wq xi2 + r`` of its input r (F_L or x2), integrated with
forward Euler over the sample. The second order makes D^' computable from the filter states
too. D^ follows D with the low-pass Q, so it passes low-frequency disturbance and rejects
high-frequency noise (the property Guo cites for [29, 30]).

Outer position loop (O3): PD plus acceleration feed-forward plus the observer compensation,
``F_d = m (xd'' + kd e' + kp e) + D^`` with ``e = xd - x1``.

Inner force loop (O4, O5): asks the valve for ``F_L' = F_d' + kf (F_d - F_L)`` through the
nominal single-rod flow mapping (core.actuator), so that F_L follows F_d at rate kf and the
outer loop sees a force source. F_d' (O6) uses the model acceleration
``(F_L - D^) / m`` in place of a measured one.

Controller state (``STATE_SIZE`` floats, updated by ``control``): ``[xi1, xi2]`` of the force
filter, then ``[xi1, xi2]`` of the velocity filter.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from edob_hydraulics.core import actuator, model
from edob_hydraulics.core.jit import jit
import numpy as np
import numpy.typing as npt

FORCE_FILTER = 0
VELOCITY_FILTER = 2
STATE_SIZE = 4

FIELDS = ('valve_command', 'tracking_error', 'desired_force', 'force_error',
          'disturbance_estimate')
UNITS = {'valve_command': 'V', 'tracking_error': 'm', 'desired_force': 'N', 'force_error': 'N',
         'disturbance_estimate': 'N'}
DISTURBANCE_ESTIMATE = 4
NOMINAL_MODEL = True


OBCCParams = model.params_type(
    'OBCCParams', 'Nominal model and gains of the OBCC.', [
        ('sample_time', float), ('flow_gain_floor', float), ('kp', float), ('kd', float),
        ('kf', float), ('filter_bandwidth', float), ('supply_pressure_measured', bool)],
    __name__)


def build_params(values: Mapping[str, Any]) -> Any:
    """Build OBCCParams from validated flat parameters."""
    return model.gather(values, OBCCParams, model.NOMINAL_PREFIXES + ('', 'obcc.'))


def initial_state(values: Mapping[str, Any],
                  initial_velocity: float = 0.0) -> npt.NDArray[np.float64]:
    """
    Return the filter state at rest for the initial estimate D^(0).

    The velocity filter starts in its steady state for ``initial_velocity``, the force filter
    in the steady state that gives ``D^ = obcc.initial_disturbance``.
    """
    bandwidth_squared = values['obcc.filter_bandwidth'] ** 2
    state = np.zeros(STATE_SIZE)
    state[FORCE_FILTER] = values['obcc.initial_disturbance'] / bandwidth_squared
    state[VELOCITY_FILTER] = initial_velocity / bandwidth_squared
    return state


def estimates(values: Mapping[str, Any]) -> dict[str, tuple[str, tuple[float, float] | None]]:
    """Return the lumped disturbance D^: it has no projection, so bounded means finite."""
    return {'d_lumped': ('disturbance_estimate', None)}


@jit
def _filter_rate(first: float, second: float, bandwidth: float, value: float) -> float:
    """Return xi2' of the binomial filter ``xi1' = xi2, xi2' = -w^2 xi1 - 2 w xi2 + r``."""
    return -bandwidth * bandwidth * first - 2.0 * bandwidth * second + value


@jit
def control(measurement: npt.NDArray[np.float64], estimates: npt.NDArray[np.float64],
            reference: npt.NDArray[np.float64], state: npt.NDArray[np.float64], p: Any,
            out: npt.NDArray[np.float64]) -> float:
    """
    Compute the valve command of one sample, advance the observer; write FIELDS.

    Parameters
    ----------
    measurement : ndarray
        ``[x1, x2, P1, P2]`` of this sample.
    estimates : ndarray
        Unused: OBCC's disturbance observer is part of the law.
    reference : ndarray
        ``[xd, xd', xd'', xd''']`` of this sample.
    state : ndarray
        Filter state (module docstring): that of this sample on entry, of the next on return.
    p : OBCCParams
        Nominal model and gains.
    out : ndarray
        Receives ``[u, x1 - xd, F_d, F_d - F_L, D^]``.

    Returns
    -------
    float
        The valve command u [V], saturated at ``p.max_command``.

    """
    position = measurement[0]
    velocity = measurement[1]
    piston_pressure = measurement[2]
    rod_pressure = measurement[3]
    w = p.filter_bandwidth
    w2 = w * w
    actuator_force = actuator.force(piston_pressure, rod_pressure, p)
    force_first = state[FORCE_FILTER]
    force_second = state[FORCE_FILTER + 1]
    velocity_first = state[VELOCITY_FILTER]
    velocity_second = state[VELOCITY_FILTER + 1]
    force_rate = _filter_rate(force_first, force_second, w, actuator_force)
    velocity_rate = _filter_rate(velocity_first, velocity_second, w, velocity)
    disturbance = w2 * force_first - p.mass * w2 * velocity_second                # O2b
    disturbance_rate = w2 * force_second - p.mass * w2 * velocity_rate
    error = reference[0] - position
    velocity_error = reference[1] - velocity
    desired_force = p.mass * (reference[2] + p.kd * velocity_error + p.kp * error) + disturbance
    model_acceleration = (actuator_force - disturbance) / p.mass
    desired_force_rate = (p.mass * (reference[3] + p.kd * (reference[2] - model_acceleration)
                                    + p.kp * velocity_error) + disturbance_rate)   # O6
    drift = actuator.force_drift(position, velocity, piston_pressure, rod_pressure, p)
    required_rate = -drift + desired_force_rate + p.kf * (desired_force - actuator_force)
    command = actuator.invert(required_rate, position, piston_pressure, rod_pressure,
                              model.supply_pressure_of(measurement, p), p)
    out[0] = command
    out[1] = -error
    out[2] = desired_force
    out[3] = desired_force - actuator_force
    out[DISTURBANCE_ESTIMATE] = disturbance
    t = p.sample_time
    if math.isfinite(force_rate) and math.isfinite(velocity_rate):
        state[FORCE_FILTER] = force_first + t * force_second
        state[FORCE_FILTER + 1] = force_second + t * force_rate
        state[VELOCITY_FILTER] = velocity_first + t * velocity_second
        state[VELOCITY_FILTER + 1] = velocity_second + t * velocity_rate
    return command
