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
What a scenario demands of the cylinder, and what the cylinder can give (a physics check).

A reference the plant cannot follow decides a comparison by the plant's capacity, not by the
controllers: the reproduction report flags such scenarios.
"""

from __future__ import annotations

from typing import Any, Mapping

from edob_hydraulics.core import trajectory


def capacity(values: Mapping[str, Any]) -> dict[str, Any] | None:
    """
    Return what a sinusoid scenario demands of the cylinder at its peak speed, and what it has.

    At the peak speed ``A w`` the acceleration is zero, so the driving force must equal the
    load: damping ``b v^2`` plus Coulomb friction plus the hysteresis force. The most the
    cylinder can push is ``Ps A1 - Pt A2`` (extending) and pull ``Ps A2 - Pt A1`` (retracting).
    Returns None for a non-sinusoid reference.
    """
    reference = trajectory.trajectory_from_parameters(values)
    if reference.period is None:
        return None
    solenoid = ('load.solenoid_on_values.' if values['load.solenoid_on']
                else 'load.solenoid_off_values.')
    speed = reference.amplitude * reference.angular_frequency
    extra = values['load.coulomb_friction'] + values[solenoid + 'hysteresis_force']
    supply = values['hydraulics.supply_pressure']
    tank = values['hydraulics.tank_pressure']
    piston = values['cylinder.piston_area']
    annulus = values['cylinder.annulus_area']
    result: dict[str, Any] = {'peak_speed_m_s': speed}
    for direction, damping, available in (
            ('extend', values[solenoid + 'damping_extend'], supply * piston - tank * annulus),
            ('retract', values[solenoid + 'damping_retract'], supply * annulus - tank * piston)):
        needed = damping * speed ** 2
        result[direction] = {'damping_force_n': needed, 'load_force_n': needed + extra,
                             'available_force_n': available,
                             'feasible': bool(needed + extra <= available)}
    return result
