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
Actuator force ``F_L = A1 P1 - A2 P2`` and its single-rod flow mapping.

Differentiating F_L along the pressure equations (eqs. 2-3 with the nominal model) gives,
exactly for the design model::

    F_L' = f(x) + g(x, sg(u)) u
    f    = -(A1^2 h1 + A2^2 h2) x2 - Ct (P1 - P2) (A1 h1 + A2 h2)
    g(+) = A1 h1 kq1 sqrt(Ps - P1) + A2 h2 kq2 sqrt(P2 - Pt)      (u >= 0)
    g(-) = A1 h1 kq1 sqrt(P1 - Pt) + A2 h2 kq2 sqrt(Ps - P2)      (u < 0)

with h1, h2 of eq. 9. ``g > 0`` inside (Pt, Ps), so the force rate ``g u`` has the sign of
u, and a required rate is inverted without an algebraic loop by evaluating g with the sign
of the required rate (the single-rod inversion of Guo's Remark 3, in force coordinates:
``g = A1 f3``). Both baselines use these functions, so that the comparison isolates their
control laws (docs/baselines_research.md, section 4).

The parameter tuple ``p`` is any NamedTuple with the fields of model.NOMINAL_MODEL
(piston_area, annulus_area, stroke, dead volumes, leakage, pressures, bulk_modulus, flow
gains, max_command) and ``flow_gain_floor``.
"""

from __future__ import annotations

import math
from typing import Any

from edob_hydraulics.core import model
from edob_hydraulics.core.jit import jit
import numpy as np
import numpy.typing as npt


@jit
def force(piston_pressure: float | npt.NDArray[np.float64],
          rod_pressure: float | npt.NDArray[np.float64],
          p: Any) -> float | npt.NDArray[np.float64]:
    """
    Return the actuator (driving) force ``A1 P1 - A2 P2`` [N]: the one place it is computed.

    Scalars inside the compiled per-sample code, arrays in the analysis; ``p`` is any tuple
    with ``piston_area`` and ``annulus_area``.
    """
    return p.piston_area * piston_pressure - p.annulus_area * rod_pressure


@jit
def force_drift(position: float, velocity: float, piston_pressure: float,
                rod_pressure: float, p: Any) -> float:
    """Return ``f``, the valve-independent part of the force rate [N/s] (nominal model)."""
    h1, h2 = model.chamber_stiffness(position, p)
    a1 = p.piston_area
    a2 = p.annulus_area
    return (-(a1 * a1 * h1 + a2 * a2 * h2) * velocity
            - p.leakage_coefficient * (piston_pressure - rod_pressure) * (a1 * h1 + a2 * h2))


@jit
def force_gain(position: float, piston_pressure: float, rod_pressure: float,
               direction: float, supply_pressure: float, p: Any) -> float:
    """
    Return ``g(x, sg(direction))`` [N/(s V)], the force rate per volt of valve command.

    ``direction`` is the sign the command will have (that of the required force rate); it
    selects the square-root branch of each chamber. ``supply_pressure`` is the model's Ps
    (``model.supply_pressure_of``).
    """
    h1, h2 = model.chamber_stiffness(position, p)
    g1 = model.flow_function_piston(direction, piston_pressure, supply_pressure,
                                    p.tank_pressure)
    g2 = model.flow_function_rod(direction, rod_pressure, supply_pressure, p.tank_pressure)
    return (p.piston_area * h1 * p.flow_gain_piston * g1
            + p.annulus_area * h2 * p.flow_gain_rod * g2)


@jit
def invert(required_rate: float, position: float, piston_pressure: float,
           rod_pressure: float, supply_pressure: float, p: Any) -> float:
    """
    Return the valve command [V] that gives ``g u = required_rate`` [N/s], saturated.

    g is evaluated with the sign of ``required_rate``, with the model's Ps
    ``supply_pressure``, and kept above ``p.flow_gain_floor`` (near pressure saturation it
    tends to zero); a non-finite result gives 0 V.
    """
    gain = max(force_gain(position, piston_pressure, rod_pressure, required_rate,
                          supply_pressure, p), p.flow_gain_floor)
    command = min(max(required_rate / gain, -p.max_command), p.max_command)
    if not math.isfinite(command):
        return 0.0
    return command
