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
The hydraulic model shared by the plant and the model-based controllers (eqs. 2-9).

Two parts:

- ``chamber_stiffness`` (h1, h2 of eq. 9) and the valve flow functions ``flow_function_*``
  (g1, g2 of eq. 9): the plant integrates them with its true parameters, the controllers
  invert them with their nominal ones. Each takes a parameter tuple with the field names of
  NOMINAL_MODEL, so one function serves both.
- NOMINAL_MODEL, the Table 1 fields that the cascade controller, ARC and OBCC carry in
  their parameter NamedTuples (``params_type``), and ``gather``, which fills any such
  NamedTuple from the flat parameters by the names its fields have there.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, NamedTuple, Sequence

from edob_hydraulics.core.jit import jit
import numpy as np
import numpy.typing as npt

# The fields of the nominal model (Table 1), named as their parameters end.
NOMINAL_MODEL = ('mass', 'piston_area', 'annulus_area', 'stroke', 'dead_volume_piston',
                 'dead_volume_rod', 'leakage_coefficient', 'supply_pressure', 'tank_pressure',
                 'bulk_modulus', 'flow_gain_piston', 'flow_gain_rod', 'max_command')
# Where the nominal model's parameters live.
NOMINAL_PREFIXES = ('cylinder.', 'hydraulics.', 'valve.')


@jit
def supply_pressure_of(measurement: npt.NDArray[np.float64], p: Any) -> float:
    """
    Return the Ps [Pa] the controller's model uses: measured or nominal.

    With ``p.supply_pressure_measured`` the measurement's Ps (``measurement[4]``) where it is
    finite and above the tank pressure (a dead transducer reads 0: the nominal value is
    safer than a model without flow), else ``p.supply_pressure``.
    """
    if p.supply_pressure_measured and measurement.shape[0] > 4:
        measured = measurement[4]
        if math.isfinite(measured) and measured > p.tank_pressure:
            return measured
    return p.supply_pressure


def params_type(name: str, doc: str, fields: Sequence[tuple[str, type]],
                module: str) -> Any:
    """
    Return a NamedTuple class of the nominal model's fields followed by ``fields``.

    ``module`` is the ``__name__`` of the module that binds the class to ``name``: numba's
    disk cache keys compiled code on the class by its module and name, so a class that
    cannot be found there would make every process compile its laws anew.
    """
    tuple_type = NamedTuple(  # type: ignore[misc]   # a class made at run time
        name, [(field, float) for field in NOMINAL_MODEL] + list(fields))
    tuple_type.__doc__ = doc
    tuple_type.__module__ = module
    return tuple_type


def gather(values: Mapping[str, Any], tuple_type: Any, prefixes: Sequence[str],
           given: Mapping[str, Any] | None = None) -> Any:
    """
    Return a ``tuple_type`` whose fields are taken from the flat parameters ``values``.

    Field ``f`` is ``given[f]`` where given, else ``values[prefix + f]`` for the one prefix
    of ``prefixes`` under which it exists (``''`` stands for a top-level parameter). So the
    parameter tuples of the core are built by name, not by a hand-written list each.

    Raises
    ------
    KeyError
        A field exists under no prefix, or under several (a mistake in the code, not in
        the parameters: every parameter has a default).

    """
    given = given or {}
    fields: dict[str, Any] = {}
    for field in tuple_type._fields:
        if field in given:
            fields[field] = given[field]
            continue
        found = [prefix + field for prefix in prefixes if prefix + field in values]
        if len(found) != 1:
            raise KeyError(f'{tuple_type.__name__}.{field}: found as {found or "nothing"} '
                           f'under {prefixes}')
        fields[field] = values[found[0]]
    return tuple_type(**fields)


@jit
def flow_function_piston(command: float, piston_pressure: float, supply_pressure: float,
                         tank_pressure: float) -> float:
    """Return g1 of eq. 9, with the square-root arguments clamped at 0."""
    if command >= 0.0:
        return math.sqrt(max(supply_pressure - piston_pressure, 0.0))
    return math.sqrt(max(piston_pressure - tank_pressure, 0.0))


@jit
def flow_function_rod(command: float, rod_pressure: float, supply_pressure: float,
                      tank_pressure: float) -> float:
    """Return g2 of eq. 9, with the square-root arguments clamped at 0."""
    if command >= 0.0:
        return math.sqrt(max(rod_pressure - tank_pressure, 0.0))
    return math.sqrt(max(supply_pressure - rod_pressure, 0.0))


@jit
def chamber_stiffness(position: float, p: Any) -> tuple[float, float]:
    """Return (h1, h2) of eq. 9, with the position kept within the stroke."""
    position = min(max(position, 0.0), p.stroke)
    return (p.bulk_modulus / (p.dead_volume_piston + p.piston_area * position),
            p.bulk_modulus / (p.dead_volume_rod - p.annulus_area * position))
