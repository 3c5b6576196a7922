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
Extended disturbance observer (EDOB), eqs. 12-16 and 26.

Observer state ``[x2_hat, b1_hat, b2_hat, d_hat]``. One sample is two calls, so that the
data flow is the same offline and on ROS:

1. ``output(state, measurement, params, out)`` gives the estimates of sample k from the state
   reached at k and the measurement of k (the controller needs them for u_k);
2. ``update(state, measurement, sliding_variable, params)`` integrates the state from k to
   k+1 (forward Euler over the sample) once the controller's s_k is known: the corrector
   terms vb1, vb2 of eq. 26 need it.

EDOB, DOB (k11 = k12 = 0) and no observer (k11 = k12 = k13 = 0, the NC) differ only by gains.
"""

from __future__ import annotations

from typing import Any, Mapping, NamedTuple

from edob_hydraulics.core import actuator, load, model
from edob_hydraulics.core.jit import jit
import numpy as np
import numpy.typing as npt

VELOCITY_ESTIMATE = 0
DAMPING_EXTEND_ESTIMATE = 1
DAMPING_RETRACT_ESTIMATE = 2
DISTURBANCE_ESTIMATE = 3
STATE_SIZE = 4

ESTIMATE_FIELDS = ('velocity_estimate', 'damping_extend_estimate', 'damping_retract_estimate',
                   'disturbance_estimate', 'load_force_estimate')
ESTIMATE_SIZE = 5
LOAD_FORCE_ESTIMATE = 4

# Gains that each configuration zeroes (Section 4).
VARIANT_ZEROED_GAINS: dict[str | None, tuple[str, ...]] = {
    'edob': (),
    'dob': ('observer.k11', 'observer.k12'),
    'none': ('observer.k11', 'observer.k12', 'observer.k13'),
}
# dmin, dmax of eq. 15 per configuration: Assumption 2 bounds the d of each configuration's
# own design model (docs/MODEL_CHOICES.md). 'none' has d^ = 0 (k13 = 0) and needs none.
VARIANT_DISTURBANCE_BOUNDS: dict[str | None, tuple[str, str]] = {
    'edob': ('observer.edob.disturbance_min', 'observer.edob.disturbance_max'),
    'dob': ('observer.dob.disturbance_min', 'observer.dob.disturbance_max'),
}
COMMON_DISTURBANCE_BOUNDS = ('observer.disturbance_min', 'observer.disturbance_max')
BOUNDS_CHOICE = 'observer.bounds'      # per_configuration (the pairs above) or common
PER_CONFIGURATION = 'per_configuration'


class ObserverParams(NamedTuple):
    """Observer gains and the model quantities it needs."""

    sample_time: float
    mass: float
    piston_area: float
    annulus_area: float
    w1: float
    k11: float
    k12: float
    k13: float
    k2: float
    disturbance_min: float
    disturbance_max: float
    damping_min: float
    damping_max: float


def observer_params(values: Mapping[str, Any]) -> ObserverParams:
    """Build ObserverParams from validated flat parameters (Table 2 gains)."""
    return model.gather(values, ObserverParams, ('', 'cylinder.', 'observer.', 'lyapunov.'))


def with_configuration_bounds(values: Mapping[str, Any],
                              configuration: str | None) -> dict[str, Any]:
    """
    Return a copy of ``values`` whose dmin, dmax (eq. 15) are those of ``configuration``.

    The bounds ``observer_params`` reads (COMMON_DISTURBANCE_BOUNDS) are set from the
    configuration's own keys (VARIANT_DISTURBANCE_BOUNDS); a configuration without keys
    keeps them.

    Raises
    ------
    ValueError
        The configuration's dmin is not below its dmax.

    """
    configured = dict(values)
    names = VARIANT_DISTURBANCE_BOUNDS.get(configuration)
    if names is None:
        return configured
    low, high = (float(values[name]) for name in names)
    if not low < high:
        raise ValueError(f'{names[0]} ({low:g} N) must be below {names[1]} ({high:g} N)')
    configured[COMMON_DISTURBANCE_BOUNDS[0]] = low
    configured[COMMON_DISTURBANCE_BOUNDS[1]] = high
    return configured


def configured_bounds(values: Mapping[str, Any],
                      configuration: str | None) -> dict[str, float]:
    """
    Return ``{dmin key: value, dmax key: value}`` the observer of ``configuration`` runs with.

    With ``observer.bounds: per_configuration`` the configuration's own pair
    (``with_configuration_bounds``); {} with ``common`` (the common pair stays as it is
    set), for no configuration or one without bounds (no observer). What the offline loop,
    edob_container and the launch file set alike.
    """
    if (configuration not in VARIANT_DISTURBANCE_BOUNDS
            or values.get(BOUNDS_CHOICE) != PER_CONFIGURATION):
        return {}
    chosen = with_configuration_bounds(values, configuration)
    return {name: float(chosen[name]) for name in COMMON_DISTURBANCE_BOUNDS}


def initial_state(values: Mapping[str, Any],
                  initial_velocity: float = 0.0) -> npt.NDArray[np.float64]:
    """Return the observer state from the initial estimates (Table 2)."""
    state = np.zeros(STATE_SIZE)
    state[VELOCITY_ESTIMATE] = initial_velocity
    for index, name in ((DAMPING_EXTEND_ESTIMATE, 'observer.initial_b1'),
                        (DAMPING_RETRACT_ESTIMATE, 'observer.initial_b2')):
        state[index] = min(max(values[name], values['observer.damping_min']),
                           values['observer.damping_max'])
    state[DISTURBANCE_ESTIMATE] = min(max(values['observer.initial_d'],
                                          values['observer.disturbance_min']),
                                      values['observer.disturbance_max'])
    return state


@jit
def output(state: npt.NDArray[np.float64], measurement: npt.NDArray[np.float64], p: ObserverParams,
           out: npt.NDArray[np.float64]) -> None:
    """
    Write the estimates of this sample (ESTIMATE_FIELDS order) into ``out``.

    ``F_l^ = b1^ sg(x2) x2^2 - b2^ sg(-x2) x2^2 + d^`` (eq. 12), with the measured x2.
    """
    velocity = measurement[1]
    out[0] = state[VELOCITY_ESTIMATE]
    out[1] = state[DAMPING_EXTEND_ESTIMATE]
    out[2] = state[DAMPING_RETRACT_ESTIMATE]
    out[3] = state[DISTURBANCE_ESTIMATE]
    out[LOAD_FORCE_ESTIMATE] = load.quadratic_damping(
        velocity, state[DAMPING_EXTEND_ESTIMATE], state[DAMPING_RETRACT_ESTIMATE]
    ) + state[DISTURBANCE_ESTIMATE]


@jit
def reevaluate(estimates: npt.NDArray[np.float64], measurement: npt.NDArray[np.float64],
               out: npt.NDArray[np.float64]) -> None:
    """
    Write the estimates of an earlier sample, with F_l^ at this sample's velocity, into ``out``.

    What a realtime controller uses when the observer's estimates of this very sample are
    not in yet: b1^, b2^ and d^ as the observer last gave them, and eq. 12's load estimate
    evaluated with the measured velocity of this sample.
    """
    for i in range(ESTIMATE_SIZE):
        out[i] = estimates[i]
    out[LOAD_FORCE_ESTIMATE] = load.quadratic_damping(
        measurement[1], estimates[DAMPING_EXTEND_ESTIMATE], estimates[DAMPING_RETRACT_ESTIMATE]
    ) + estimates[DISTURBANCE_ESTIMATE]


# update()'s return value: which estimates its projection holds at a bound.
B1_AT_MIN, B1_AT_MAX, B2_AT_MIN, B2_AT_MAX, D_AT_MIN, D_AT_MAX = 1, 2, 4, 8, 16, 32
AT_BOUND = (('b1^', 'damping_min', B1_AT_MIN), ('b1^', 'damping_max', B1_AT_MAX),
            ('b2^', 'damping_min', B2_AT_MIN), ('b2^', 'damping_max', B2_AT_MAX),
            ('d^', 'disturbance_min', D_AT_MIN), ('d^', 'disturbance_max', D_AT_MAX))


@jit
def _project(value: float, low: float, high: float, low_flag: int,
             high_flag: int) -> tuple[float, int]:
    """Return ``value`` within [low, high] and the flag of the bound it was held at (or 0)."""
    if value <= low:
        return low, low_flag
    if value >= high:
        return high, high_flag
    return value, 0


@jit
def update(state: npt.NDArray[np.float64], measurement: npt.NDArray[np.float64],
           sliding_variable: float, p: ObserverParams) -> int:
    """
    Integrate the observer from this sample to the next (eqs. 12, 14, 15, 26).

    Returns the AT_BOUND flags (an int): which estimates the projection holds at a bound.
    d^ in [dmin, dmax] is eq. 15's; b1^, b2^ in [damping_min, damping_max] applies the same
    projection to the damping estimates, so that no input can drive them to negative or
    absurd values.
    """
    velocity = measurement[1]
    driving_force = actuator.force(measurement[2], measurement[3], p)      # A1 x3b
    velocity_error = velocity - state[VELOCITY_ESTIMATE]                     # x2~
    extend = velocity * velocity if velocity >= 0.0 else 0.0                 # sg(x2) x2^2
    retract = velocity * velocity if velocity < 0.0 else 0.0                 # sg(-x2) x2^2
    b1 = state[DAMPING_EXTEND_ESTIMATE]
    b2 = state[DAMPING_RETRACT_ESTIMATE]
    d = state[DISTURBANCE_ESTIMATE]
    inv_mass = 1.0 / p.mass
    velocity_rate = inv_mass * (driving_force - b1 * extend + b2 * retract - d
                                + p.w1 * velocity_error)                              # eq. 12
    corrector_b1 = -p.k11 / p.k2 * inv_mass * extend * sliding_variable               # eq. 26
    corrector_b2 = p.k12 / p.k2 * inv_mass * retract * sliding_variable
    b1_rate = -p.k11 * inv_mass * extend * velocity_error + corrector_b1              # eq. 14
    b2_rate = p.k12 * inv_mass * retract * velocity_error + corrector_b2
    d_rate = -p.k13 * inv_mass * velocity_error
    t = p.sample_time
    state[VELOCITY_ESTIMATE] += t * velocity_rate
    # Projection of eq. 15 in discrete time: an estimate stops at the bound it reaches.
    state[DAMPING_EXTEND_ESTIMATE], b1_flag = _project(
        b1 + t * b1_rate, p.damping_min, p.damping_max, B1_AT_MIN, B1_AT_MAX)
    state[DAMPING_RETRACT_ESTIMATE], b2_flag = _project(
        b2 + t * b2_rate, p.damping_min, p.damping_max, B2_AT_MIN, B2_AT_MAX)
    state[DISTURBANCE_ESTIMATE], d_flag = _project(
        d + t * d_rate, p.disturbance_min, p.disturbance_max, D_AT_MIN, D_AT_MAX)
    return b1_flag | b2_flag | d_flag
