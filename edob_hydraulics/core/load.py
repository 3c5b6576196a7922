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
Load of the test rig: shock absorber (quadratic damping, hysteresis) plus friction.

Design model, eq. 7: ``F_l = b1 sg(x2) x2^2 - b2 sg(-x2) x2^2 + d``. The simulated true load
adds what the design model lumps into ``d``:

- hysteresis, by default a rate-independent Bouc-Wen state ``z`` in [-1, 1] driven by rod
  travel, ``z' = (x2 - |x2| z) / delta`` and ``F_h = H z``. It gives the force-velocity loops
  of the paper's Fig. 5 without a lag between velocity and damping force. The Maxwell variant
  (the damper force follows the static curve through a first-order lag) is kept as an option
  to show the robustness limit: the paper's controller cancels ``b^ x2^2`` instantly while
  the real force lags, and from a lag of about 20 ms on the loop fails (docs/MODEL_CHOICES.md);
- Coulomb friction ``Fc tanh(x2 / v_band)``, smoothed so the fixed-step integrator stays well
  behaved (Section 4 uses 2500 sgn(x2) N).

The Bouc-Wen state may build up over a different travel in retraction (``delta`` times
``hysteresis_retract_factor`` for x2 < 0): an asymmetric hysteresis, as a shock absorber's
compression and rebound differ (Duym, Vehicle System Dynamics 33 (2000) 261-285). Section 4's
load is symmetric (factor 1): at both reversals the force turns over the same travel.
"""

from __future__ import annotations

import math

from edob_hydraulics.core.jit import jit

HYSTERESIS_NONE = 0
HYSTERESIS_BOUC_WEN = 1
HYSTERESIS_MAXWELL = 2
HYSTERESIS_MODELS = {'none': HYSTERESIS_NONE, 'bouc_wen': HYSTERESIS_BOUC_WEN,
                     'maxwell': HYSTERESIS_MAXWELL}


@jit
def quadratic_damping(velocity: float, damping_extend: float,
                      damping_retract: float) -> float:
    """Return ``b1 sg(x2) x2^2 - b2 sg(-x2) x2^2`` (eq. 7 with sg of eq. 4)."""
    if velocity >= 0.0:
        return damping_extend * velocity * velocity
    return -damping_retract * velocity * velocity


# From this argument on tanh is 1 to the last bit: the correctly rounded tanh is from about
# 19.06 (1 - tanh(19.1) = 5e-17 is below half the spacing of doubles under 1), and so is
# glibc's (from 22 without computing anything).
TANH_SATURATION = 20.0


@jit
def friction_force(velocity: float, coulomb_friction: float, velocity_band: float) -> float:
    """
    Return the smoothed Coulomb friction ``Fc tanh(x2 / v_band)``.

    Beyond ``TANH_SATURATION`` bands it is ``+-Fc`` exactly, which the RK4 stages reach
    there without the division and the library call (to the bit the same number).
    """
    if velocity >= TANH_SATURATION * velocity_band:
        return coulomb_friction
    if velocity <= -TANH_SATURATION * velocity_band:
        return -coulomb_friction
    return coulomb_friction * math.tanh(velocity / velocity_band)


@jit
def hysteresis_rate(model: int, hysteresis_state: float, velocity: float,
                    damping_extend: float, damping_retract: float, hysteresis_length: float,
                    maxwell_time_constant: float, retract_factor: float = 1.0) -> float:
    """
    Return the time derivative of the hysteresis state.

    Bouc-Wen: the state is ``z`` (dimensionless), over the travel ``hysteresis_length``
    extending and ``retract_factor`` times it retracting. Maxwell: the state is the lagged
    damper force [N].
    """
    if model == HYSTERESIS_BOUC_WEN:
        if velocity < 0.0:
            hysteresis_length = hysteresis_length * retract_factor   # 1: bit for bit the same
        return (velocity - abs(velocity) * hysteresis_state) / hysteresis_length
    if model == HYSTERESIS_MAXWELL:
        static = quadratic_damping(velocity, damping_extend, damping_retract)
        return (static - hysteresis_state) / maxwell_time_constant
    return 0.0


@jit
def load_force(model: int, hysteresis_state: float, velocity: float, damping_extend: float,
               damping_retract: float, hysteresis_force: float, coulomb_friction: float,
               velocity_band: float) -> float:
    """Return the true load force [N] on the rod (positive opposes extension)."""
    friction = friction_force(velocity, coulomb_friction, velocity_band)
    if model == HYSTERESIS_MAXWELL:
        return hysteresis_state + friction
    damping = quadratic_damping(velocity, damping_extend, damping_retract)
    if model == HYSTERESIS_BOUC_WEN:
        return damping + hysteresis_force * hysteresis_state + friction
    return damping + friction
