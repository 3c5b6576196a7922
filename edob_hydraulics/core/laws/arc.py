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
Adaptive robust control (ARC) of the single-rod cylinder, the first baseline of Fig. 22.

Yao, Bu, Reedy, Chiu, "Adaptive robust motion control of single-rod hydraulic actuators:
theory and experiments", IEEE/ASME Trans. Mechatronics 5(1) 2000 79-91 (Guo's ref. [20]).
Only that paper's abstract could be read (docs/baselines_research.md, section 0), so the
equations here are a RECONSTRUCTION in Yao's standard discontinuous-projection ARC backstepping
framework, adapted to Guo's plant (quadratic damper load instead of Yao's viscous load). The
labels A1-A13 are those of the research note, not Yao's equation numbers. What the abstract
confirms and this module keeps: the two chamber pressures are not combined into one load
pressure (the valve law inverts the single-rod flow mapping, core.actuator), parameters are
adapted with a discontinuous projection, and robust terms handle what is not adapted.

Model (A1), with known mass m and bulk modulus (the research note's "minimal set")::

    m x2' = F_L - psi(x2)^T theta - Delta,   theta = [b1, b2, Af, dn]
    psi   = [sg(x2) x2^2, -sg(-x2) x2^2, tanh(x2 / vs), 1]

b1, b2 are Guo's damper coefficients, Af a Coulomb level, dn a constant disturbance; Delta
(hysteresis, friction shape, everything else) is bounded by ``uncertainty_force``.

Step 1 (A6-A9): ``z1 = x1 - xd``, ``z2 = x2 - x2eq`` with ``x2eq = xd' - k1 z1``, and the
virtual control (the desired actuator force)::

    alpha2 = m x2eq' + psi^T theta^ - k2 z2 - h2 tanh(h2 z2 / kappa2)
    h2     = |theta_max - theta_min|^T |psi| + uncertainty_force

The last term is the smooth robust term of Yao's framework: it satisfies
``z2 (alpha2s2 + psi^T theta~ - Delta) <= 0.2785 kappa2`` and ``z2 alpha2s2 <= 0``.

Step 2 (A10-A13): ``z3 = F_L - alpha2``. Its derivative is split (A10) into the part that can
be computed, from the model with the estimates and the measured states,
``alpha2c' = da/dx1 x2 + da/dx2 x2h' + da/dt + da/dtheta^ theta^'`` with the model
acceleration ``x2h' = (F_L - psi^T theta^) / m``, and the part that cannot,
``da/dx2 (x2' - x2h') = da/dx2 (psi^T theta~ - Delta) / m``. The parametric share of the
latter enters the adaptation (its regressor is computable because m is known); the rest is
dominated by the step-2 robust term. theta^' is taken from the previous sample, which breaks
the algebraic loop theta^' -> alpha2c' -> u -> theta^' (research note, option a).

Which acceleration enters alpha2c' is a parameter (``arc.acceleration_source``). ``model`` is
the split above. On this plant at 1 ms sampling, it feeds the measured force back through
``da/dx2 / m`` (about 5e3 1/s at peak speed, over 5 per sample), and the loop chatters at the
valve limit (params file, tuning note). ``desired`` (the default) takes ``x2' = xd''`` instead,
like the desired compensation of Yao's DCARC and the cascade controller's default. The
incomputable part is then ``da/dx2 (x2' - xd'')``, and the step-2 robust term dominates it.
This replacement is a choice of this reproduction, not something read in Yao 2000.

The force rate asked of the valve is::

    F_L'd = -f + alpha2c' - z2 / w3 - k3 z3 - h3 tanh(h3 z3 / kappa3)
    h3    = |da/dx2| (|theta_max - theta_min|^T |psi| + uncertainty_force) / m
            + uncertainty_force_rate

and the valve command inverts the single-rod flow mapping with the sign of F_L'd (A13,
core.actuator.invert). ``-z2 / w3`` cancels the z2 z3 cross term of V = m z2^2 / 2 + w3 z3^2 / 2.

Adaptation (A4, A5): ``theta^' = Proj(-Gamma psi zc)`` with the composite error
``zc = z2 - w3 (da/dx2 / m) z3``, driven by the tracking errors z2, z3 (not by an observer's
velocity error as in Guo's EDOB). Proj is Yao's discontinuous projection; at the sample
time it is the clamp of the Euler step into [theta_min, theta_max], so the estimates never
leave their bounds.

Controller state (``STATE_SIZE`` floats, updated by ``control``): the four estimates, then
the four projected rates of the last sample.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from edob_hydraulics.core import actuator, model
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.core.jit import jit
import numpy as np
import numpy.typing as npt

ACCELERATION_MODEL = 0
ACCELERATION_DESIRED = 1
ACCELERATION_SOURCES = {'model': ACCELERATION_MODEL, 'desired': ACCELERATION_DESIRED}

PARAMETER_NAMES = ('b1', 'b2', 'friction', 'disturbance')
PARAMETER_COUNT = 4
STATE_SIZE = 2 * PARAMETER_COUNT

FIELDS = ('valve_command', 'tracking_error', 'velocity_error', 'virtual_control',
          'force_error', 'damping_extend_estimate', 'damping_retract_estimate',
          'friction_estimate', 'disturbance_estimate')
UNITS = {'valve_command': 'V', 'tracking_error': 'm', 'velocity_error': 'm/s',
         'virtual_control': 'N', 'force_error': 'N', 'damping_extend_estimate': 'N s^2/m^2',
         'damping_retract_estimate': 'N s^2/m^2', 'friction_estimate': 'N',
         'disturbance_estimate': 'N'}
FIRST_ESTIMATE = 5
NOMINAL_MODEL = True
# Metric names of the adapted parameters (those of the EDOB where they mean the same).
ESTIMATE_NAMES = ('b1', 'b2', 'friction', 'd')


ARCParams = model.params_type(
    'ARCParams', 'Nominal model, gains, adaptation gains and parameter bounds of the ARC.', [
        ('sample_time', float), ('flow_gain_floor', float), ('k1', float), ('k2', float),
        ('k3', float), ('step2_weight', float), ('kappa2', float), ('kappa3', float),
        ('uncertainty_force', float), ('uncertainty_force_rate', float),
        ('friction_velocity', float), ('acceleration_source', int), ('adaptation_gain', tuple),
        ('lower_bound', tuple), ('upper_bound', tuple), ('supply_pressure_measured', bool)],
    __name__)


def _vector(values: Mapping[str, Any], group: str) -> tuple[float, ...]:
    return tuple(float(values[f'arc.{group}.{name}']) for name in PARAMETER_NAMES)


def build_params(values: Mapping[str, Any]) -> Any:
    """
    Build ARCParams from validated flat parameters.

    Raises
    ------
    ParameterError
        A lower bound is not below its upper bound.

    """
    lower = _vector(values, 'lower_bound')
    upper = _vector(values, 'upper_bound')
    for name, low, high in zip(PARAMETER_NAMES, lower, upper):
        if not low < high:
            raise ParameterError(f'arc.lower_bound.{name} ({low:g}) must be below '
                                 f'arc.upper_bound.{name} ({high:g})')
    return model.gather(values, ARCParams, model.NOMINAL_PREFIXES + ('', 'arc.'), given={
        'acceleration_source': ACCELERATION_SOURCES[values['arc.acceleration_source']],
        'adaptation_gain': _vector(values, 'adaptation_gain'), 'lower_bound': lower,
        'upper_bound': upper})


def initial_state(values: Mapping[str, Any],
                  initial_velocity: float = 0.0) -> npt.NDArray[np.float64]:
    """
    Return the controller state: the initial estimates, clamped into their bounds, zero rates.

    The initial estimates are read-only parameters; the projection would clamp them at the
    first sample anyway, so clamping here keeps the recorded estimates inside the bounds.
    """
    params = build_params(values)
    state = np.zeros(STATE_SIZE)
    for index, name in enumerate(PARAMETER_NAMES):
        state[index] = min(max(values[f'arc.initial_estimate.{name}'],
                               params.lower_bound[index]), params.upper_bound[index])
    return state


def estimates(values: Mapping[str, Any]) -> dict[str, tuple[str, tuple[float, float] | None]]:
    """Return the adapted parameters, each with its projection bounds."""
    return {name: (field, (values[f'arc.lower_bound.{parameter}'],
                           values[f'arc.upper_bound.{parameter}']))
            for name, field, parameter in zip(ESTIMATE_NAMES, FIELDS[FIRST_ESTIMATE:],
                                              PARAMETER_NAMES)}


@jit
def _robust(bound: float, error: float, kappa: float) -> tuple[float, float, float]:
    """Return ``h tanh(h z / kappa)``, ``(1 - tanh^2) / kappa`` and ``tanh(h z / kappa)``."""
    ratio = math.tanh(bound * error / kappa)
    return bound * ratio, (1.0 - ratio * ratio) / kappa, ratio


@jit
def control(measurement: npt.NDArray[np.float64], estimates: npt.NDArray[np.float64],
            reference: npt.NDArray[np.float64], state: npt.NDArray[np.float64], p: Any,
            out: npt.NDArray[np.float64]) -> float:
    """
    Compute the valve command of one sample, advance the estimates; write FIELDS.

    Parameters
    ----------
    measurement : ndarray
        ``[x1, x2, P1, P2]`` of this sample.
    estimates : ndarray
        Unused: ARC adapts its own estimates.
    reference : ndarray
        ``[xd, xd', xd'', xd''']`` of this sample.
    state : ndarray
        Controller state (module docstring); the estimates of this sample on entry, those
        of the next sample on return.
    p : ARCParams
        Nominal model and gains.
    out : ndarray
        Receives ``[u, e, z2, alpha2, z3, b1^, b2^, Af^, dn^]`` (estimates of this sample).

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
    # Regressor psi(x2), its x2-derivative, and the same for |psi| (for the robust bound).
    psi = np.empty(PARAMETER_COUNT)
    psi_slope = np.empty(PARAMETER_COUNT)
    magnitude_slope = np.empty(PARAMETER_COUNT)
    if velocity >= 0.0:
        psi[0] = velocity * velocity
        psi_slope[0] = 2.0 * velocity
        psi[1] = 0.0
        psi_slope[1] = 0.0
    else:
        psi[0] = 0.0
        psi_slope[0] = 0.0
        psi[1] = -velocity * velocity
        psi_slope[1] = -2.0 * velocity
    smooth_sign = math.tanh(velocity / p.friction_velocity)
    psi[2] = smooth_sign
    psi_slope[2] = (1.0 - smooth_sign * smooth_sign) / p.friction_velocity
    psi[3] = 1.0
    psi_slope[3] = 0.0
    magnitude_slope[0] = psi_slope[0]
    magnitude_slope[1] = -psi_slope[1]
    magnitude_slope[2] = math.copysign(psi_slope[2], velocity)
    magnitude_slope[3] = 0.0
    modelled_force = 0.0
    modelled_force_slope = 0.0
    spread = p.uncertainty_force        # |theta_M|^T |psi| + delta1
    spread_slope = 0.0
    for i in range(PARAMETER_COUNT):
        modelled_force += psi[i] * state[i]
        modelled_force_slope += psi_slope[i] * state[i]
        width = p.upper_bound[i] - p.lower_bound[i]
        spread += width * abs(psi[i])
        spread_slope += width * magnitude_slope[i]
    # Step 1 (A6-A8). Partials of z2: 1 in x2, k1 in x1, -(xd'' + k1 xd') in t.
    error = position - xd
    z2 = velocity - vd + p.k1 * error
    z2_time = -(ad + p.k1 * vd)
    equivalent_rate = ad - p.k1 * (velocity - vd)                    # x2eq'
    robust2, robust2_slope, ratio2 = _robust(spread, z2, p.kappa2)
    alpha2 = p.mass * equivalent_rate + modelled_force - p.k2 * z2 - robust2  # A8
    # Partials of h2 tanh(h2 z2 / kappa2): h2 depends on x2 only.
    robust2_x2 = spread_slope * ratio2 + spread * robust2_slope * (spread_slope * z2 + spread)
    robust2_z2 = spread * spread * robust2_slope
    alpha2_x1 = -(p.k2 + robust2_z2) * p.k1
    alpha2_x2 = -p.mass * p.k1 + modelled_force_slope - p.k2 - robust2_x2
    alpha2_t = p.mass * (jd + p.k1 * ad) - (p.k2 + robust2_z2) * z2_time
    # Step 2 (A10-A12): the computable part of alpha2'.
    actuator_force = actuator.force(piston_pressure, rod_pressure, p)
    z3 = actuator_force - alpha2
    if p.acceleration_source == ACCELERATION_MODEL:
        acceleration = (actuator_force - modelled_force) / p.mass            # x2h'
    else:
        acceleration = ad
    alpha2_rate = alpha2_x1 * velocity + alpha2_x2 * acceleration + alpha2_t
    for i in range(PARAMETER_COUNT):
        alpha2_rate += psi[i] * state[PARAMETER_COUNT + i]           # da/dtheta^ theta^'
    bound3 = abs(alpha2_x2) * spread / p.mass + p.uncertainty_force_rate
    robust3, _, _ = _robust(bound3, z3, p.kappa3)
    drift = actuator.force_drift(position, velocity, piston_pressure, rod_pressure, p)
    required_rate = -drift + alpha2_rate - z2 / p.step2_weight - p.k3 * z3 - robust3      # A11
    command = actuator.invert(required_rate, position, piston_pressure, rod_pressure,
                              model.supply_pressure_of(measurement, p), p)
    out[0] = command
    out[1] = error
    out[2] = z2
    out[3] = alpha2
    out[4] = z3
    for i in range(PARAMETER_COUNT):
        out[FIRST_ESTIMATE + i] = state[i]
    # Adaptation (A4, A5) with the discrete projection: clamp the Euler step into the bounds.
    composite = z2 - p.step2_weight * alpha2_x2 / p.mass * z3
    if not math.isfinite(composite):
        composite = 0.0
    for i in range(PARAMETER_COUNT):
        previous = state[i]
        updated = previous - p.sample_time * p.adaptation_gain[i] * psi[i] * composite
        updated = min(max(updated, p.lower_bound[i]), p.upper_bound[i])
        state[i] = updated
        state[PARAMETER_COUNT + i] = (updated - previous) / p.sample_time
    return command
