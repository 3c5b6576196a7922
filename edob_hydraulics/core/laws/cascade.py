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
Nonlinear cascade controller: sliding-mode position loop, backstepping pressure loop.

Eqs. 19-34 with Remarks 2 and 3. EDOBNC, DOBNC and NC are this one controller fed by the
observer in its three gain configurations (observer.VARIANT_ZEROED_GAINS).

Eq. 29 needs the derivative of the virtual control a3 of eq. 21, in full::

    A1 a3' = F_l^' + m (xd''' - k (x2' - xd'') - c1 s' - c2 (1 - tanh(s/eps)^2) s' / eps)
    F_l^'  = 2 b^ x2 x2' + b1^' sg(x2) x2^2 - b2^' sg(-x2) x2^2 + d^'

with ``b^ = b1^`` for x2 >= 0 and ``-b2^`` below, and ``s' = x2' - xd'' + k (x2 - xd')``
(eqs. 19, 20).

The rod acceleration x2' is not measured, and the paper leaves it open. By default
(``acceleration_source: desired``) it is replaced by the desired acceleration xd'' (the
desired-compensation idea of Yao's ARC): then ``s' = k (x2 - xd')`` and the first term of
F_l^' is ``2 b^ x2 xd''``. The alternative (``observer``) takes the model acceleration
``(A1 x3b - F_l^) / m``; docs/MODEL.md measured it unstable with the solenoid on, and
docs/MODEL_CHOICES.md shows it.

The rates of the estimates (``a3_rate_terms``): ``eq29`` keeps them, as eq. 29 does;
``slow_estimates`` leaves them out (it takes the estimates as slow next to the pressure
loop). The observer's rates of sample k are known only after its update
(eqs. 14, 15, 26), which needs the s_k that this law computes. So the law takes the backward
differences of the estimates it is given::

    b1^' = (b1^_k - b1^_k-1) / T,   b2^' = (b2^_k - b2^_k-1) / T,   d^' = (d^_k - d^_k-1) / T

For the forward-Euler observer with its projection (core.observer.update) these are, up to
rounding, the projected rates of its update from k-1 to k: the observer's rates (eqs. 14, 15,
26), one sample old. The law state keeps the previous estimates (STATE_* indices). At the
first sample, and after a restart from ``initial_state``, there are none, and the rates are
0. docs/MODEL_CHOICES.md measures both forms.

While the valve is held (sequencing/bumpless.py) the law restarts from ``initial_state``
every sample (``WHILE_HELD``, the default): the estimates of before the hold give no rate
over the hold, and the first sample after the release has the previous estimates of the
sample before it.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from edob_hydraulics.core import load, model
from edob_hydraulics.core.jit import jit
import numpy as np
import numpy.typing as npt

ACCELERATION_DESIRED = 0
ACCELERATION_OBSERVER = 1
ACCELERATION_SOURCES = {'desired': ACCELERATION_DESIRED, 'observer': ACCELERATION_OBSERVER}
A3_RATE_EQ29 = 0
A3_RATE_SLOW_ESTIMATES = 1
A3_RATE_TERMS = {'eq29': A3_RATE_EQ29, 'slow_estimates': A3_RATE_SLOW_ESTIMATES}

# The law state: whether it holds previous estimates (1.0) or not (0.0), then b1^, b2^ and d^
# of the previous sample.
STATE_HAS_PREVIOUS = 0
STATE_B1 = 1
STATE_B2 = 2
STATE_D = 3
STATE_SIZE = 4

FIELDS = ('valve_command', 'tracking_error', 'sliding_variable', 'virtual_control',
          'pressure_error')
UNITS = {'valve_command': 'V', 'tracking_error': 'm', 'sliding_variable': 'm/s',
         'virtual_control': 'Pa', 'pressure_error': 'Pa'}
SLIDING_VARIABLE = 2
NOMINAL_MODEL = True


CascadeParams = model.params_type(
    'CascadeParams', 'Nominal model and gains of the cascade controller.', [
        ('k', float), ('c1', float), ('c2', float), ('c3', float), ('k31', float),
        ('k2', float), ('eps', float), ('acceleration_source', int), ('f3_floor', float),
        ('a3_rate_terms', int), ('sample_time', float), ('supply_pressure_measured', bool)],
    __name__)


def build_params(values: Mapping[str, Any]) -> Any:
    """Build CascadeParams from validated flat parameters (Table 2 gains)."""
    source = ACCELERATION_SOURCES[values['controller.acceleration_source']]
    rate_terms = A3_RATE_TERMS[values['controller.a3_rate_terms']]
    return model.gather(values, CascadeParams,
                        model.NOMINAL_PREFIXES + ('controller.', 'lyapunov.'),
                        given={'acceleration_source': source, 'a3_rate_terms': rate_terms,
                               'sample_time': values['sample_time'],
                               'supply_pressure_measured': values['supply_pressure_measured']})


def initial_state(values: Mapping[str, Any],
                  initial_velocity: float = 0.0) -> npt.NDArray[np.float64]:
    """Return the law state at a start: no previous estimates, so eq. 29's rates are 0."""
    return np.zeros(STATE_SIZE)


@jit
def estimate_rate_terms(velocity: float, estimates: npt.NDArray[np.float64],
                        state: npt.NDArray[np.float64], sample_time: float) -> float:
    """
    Return the estimate rates of eq. 29's a3': ``b1^' sg(x2) x2^2 - b2^' sg(-x2) x2^2 + d^'``.

    Each rate is the backward difference of the estimate over one sample, from the previous
    estimates in ``state``: 0 when ``state`` holds none (first sample, restart). This
    sample's estimates are stored in ``state`` for the next. A ``state`` shorter than
    STATE_SIZE (a caller that passes none) gives 0 and is not written.
    """
    if state.shape[0] < STATE_SIZE:
        return 0.0
    b1 = estimates[1]
    b2 = estimates[2]
    d = estimates[3]
    terms = 0.0
    if state[STATE_HAS_PREVIOUS] > 0.0:
        terms = (load.quadratic_damping(velocity, b1 - state[STATE_B1], b2 - state[STATE_B2])
                 + d - state[STATE_D]) / sample_time
    state[STATE_HAS_PREVIOUS] = 1.0
    state[STATE_B1] = b1
    state[STATE_B2] = b2
    state[STATE_D] = d
    return terms


@jit
def control(measurement: npt.NDArray[np.float64], estimates: npt.NDArray[np.float64],
            reference: npt.NDArray[np.float64], state: npt.NDArray[np.float64], p: Any,
            out: npt.NDArray[np.float64]) -> float:
    """
    Compute the valve command of one sample; write FIELDS into ``out``.

    Parameters
    ----------
    measurement : ndarray
        ``[x1, x2, P1, P2]`` of this sample.
    estimates : ndarray
        Observer output of this sample (observer.ESTIMATE_FIELDS).
    reference : ndarray
        ``[xd, xd', xd'', xd''']`` of this sample.
    state : ndarray
        The law state (initial_state): the previous sample's estimates, for the estimate
        rates of eq. 29; advanced to this sample's.
    p : CascadeParams
        Nominal model and gains.
    out : ndarray
        Receives FIELDS: ``[u, e, s, a3, z3]``.

    Returns
    -------
    float
        The valve command u [V], saturated at ``p.max_command``.

    """
    position = measurement[0]
    velocity = measurement[1]
    piston_pressure = measurement[2]
    rod_pressure = measurement[3]
    xd = reference[0]
    vd = reference[1]
    ad = reference[2]
    jd = reference[3]
    b1 = estimates[1]
    b2 = estimates[2]
    load_estimate = estimates[4]
    ratio = p.annulus_area / p.piston_area
    error = position - xd                                            # x1~
    velocity_error = velocity - vd
    s = velocity_error + p.k * error                                 # eq. 19
    switching = math.tanh(s / p.eps)                                 # Remark 2
    a3 = (load_estimate + p.mass * (ad - p.k * velocity_error - p.c1 * s
                                    - p.c2 * switching)) / p.piston_area    # eq. 21
    x3b = piston_pressure - ratio * rod_pressure
    z3 = x3b - a3
    if p.acceleration_source == ACCELERATION_OBSERVER:
        acceleration = (p.piston_area * x3b - load_estimate) / p.mass
    else:
        acceleration = ad
    s_rate = acceleration - ad + p.k * velocity_error
    damping_slope = b1 if velocity >= 0.0 else -b2
    load_rate = 2.0 * damping_slope * velocity * acceleration
    rate_terms = estimate_rate_terms(velocity, estimates, state, p.sample_time)
    if p.a3_rate_terms == A3_RATE_EQ29:
        load_rate += rate_terms                                      # eq. 29, the estimates
    a3_rate = (load_rate + p.mass * (jd - p.k * (acceleration - ad) - p.c1 * s_rate
                                     - p.c2 * (1.0 - switching * switching) * s_rate / p.eps)
               ) / p.piston_area
    h1, h2 = model.chamber_stiffness(position, p)                    # eq. 9, nominal model
    f1 = h1 * p.piston_area + ratio * h2 * p.annulus_area           # eq. 11
    f2 = h1 + ratio * h2
    ub = (f1 * velocity + f2 * p.leakage_coefficient * (piston_pressure - rod_pressure) + a3_rate
          - p.c3 * z3 - p.k31 / p.k2 * p.piston_area / p.mass * s)   # eq. 34
    supply_pressure = model.supply_pressure_of(measurement, p)      # measured in Section 5
    g1 = model.flow_function_piston(ub, piston_pressure, supply_pressure, p.tank_pressure)
    g2 = model.flow_function_rod(ub, rod_pressure, supply_pressure, p.tank_pressure)
    f3 = max(p.flow_gain_piston * h1 * g1 + ratio * p.flow_gain_rod * h2 * g2, p.f3_floor)
    command = min(max(ub / f3, -p.max_command), p.max_command)     # eq. 34, Remark 3
    if not math.isfinite(command):
        command = 0.0
    out[0] = command
    out[1] = error
    out[2] = s
    out[3] = a3
    out[4] = z3
    return command
