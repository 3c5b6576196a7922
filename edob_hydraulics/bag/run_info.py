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
The bag's ``custom_data`` keys of the package (``edob_hydraulics.*``): their one owner.

A run recorded by ``edob-run`` (or written by :mod:`edob_hydraulics.bag.writer`) says in its
metadata what it was, so the evaluation can label it and knows the valve limit, the
reference period and the observer's bounds without a params file. The writing side is
:func:`to_custom_data` (from a RunInfo), the reading side :func:`from_custom_data`, which
checks every value and refuses a bad one with a CustomDataError naming the key (never the
value: it is the file's content).

The keys (values are strings, floats written with ``repr``):

- ``edob_hydraulics.controller``: the controller's table name (``edobnc``);
- ``edob_hydraulics.trajectory``: the reference kind (``slow``);
- ``edob_hydraulics.solenoid_on``: ``true`` or ``false``;
- ``edob_hydraulics.sample_time`` [s], ``edob_hydraulics.max_command`` [V]: positive;
- ``edob_hydraulics.trajectory_period`` [s]: the reference period, empty when the reference
  is not periodic;
- ``edob_hydraulics.disturbance_min``, ``edob_hydraulics.disturbance_max`` [N]: the bounds of
  the observer's d^ projection (eq. 15), both or neither.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from edob_hydraulics.bag.errors import CustomDataError
from edob_hydraulics.core import laws
from edob_hydraulics.core.rundata import RunInfo

PREFIX = 'edob_hydraulics.'
KEYS = ('controller', 'trajectory', 'solenoid_on', 'sample_time', 'max_command',
        'trajectory_period', 'disturbance_min', 'disturbance_max')
TRUE, FALSE = 'true', 'false'
# The metric name and signal of the observer's disturbance estimate in RunInfo.estimates.
DISTURBANCE = ('d', 'disturbance_estimate')


def key(name: str) -> str:
    """Return the custom_data key of ``name``: ``edob_hydraulics.<name>``."""
    return PREFIX + name


def source(*names: str) -> str:
    """Return how settings name a value taken from the custom_data keys ``names``."""
    return 'bag custom_data ' + '/'.join(key(name) for name in names)


def _observer_bounds(info: RunInfo) -> Any:
    """Return the bounds of the observer's d^ in ``info``, or None (no observer)."""
    entry = (laws.CONTROLLERS.get(info.controller) if info.controller is not None
             else None)
    if entry is None or entry.observer is None:
        return None
    for name, signal, bounds in info.estimates:
        if (name, signal) == DISTURBANCE:
            return bounds
    return None


def to_custom_data(info: RunInfo) -> dict[str, str]:
    """
    Return the custom_data entries ``{key: str}`` that record ``info``.

    Parameters
    ----------
    info : RunInfo
        What the run was (``simulation.run_info`` for a simulated or node run).

    Returns
    -------
    dict
        The keys the module docstring lists; a key whose value ``info`` does not know is left
        out, except ``trajectory_period``, which is empty for a reference without a period.
        The disturbance bounds are written for a controller that runs the observer.

    """
    custom: dict[str, str] = {}
    if info.controller:
        custom[key('controller')] = str(info.controller)
    if info.trajectory:
        custom[key('trajectory')] = str(info.trajectory)
    if info.solenoid_on is not None:
        custom[key('solenoid_on')] = TRUE if info.solenoid_on else FALSE
    for name in ('sample_time', 'max_command'):
        value = getattr(info, name)
        if value is not None:
            custom[key(name)] = repr(float(value))
    custom[key('trajectory_period')] = '' if info.period is None else repr(float(info.period))
    bounds = _observer_bounds(info)
    if bounds is not None:
        custom[key('disturbance_min')] = repr(float(bounds[0]))
        custom[key('disturbance_max')] = repr(float(bounds[1]))
    return custom


def _number(given: Mapping[str, str], name: str, sign: str | None = None) -> float:
    """Return the float of ``given[name]``; ``sign`` is None, 'positive' or 'not negative'."""
    try:
        value = float(given[name].strip())
    except ValueError:
        raise CustomDataError(f'custom_data {key(name)} is not a number') from None
    if not math.isfinite(value):
        raise CustomDataError(f'custom_data {key(name)} is not finite')
    if sign == 'positive' and not value > 0.0:
        raise CustomDataError(f'custom_data {key(name)} must be positive')
    if sign == 'not negative' and value < 0.0:
        raise CustomDataError(f'custom_data {key(name)} must not be negative')
    return value


def from_custom_data(custom: Mapping[Any, Any]) -> tuple[dict[str, Any], list[str]]:
    """
    Return what a bag's custom_data says about its run, checked.

    Parameters
    ----------
    custom : dict
        The bag's custom_data ``{key: str}`` (every key; others than the package's are
        ignored).

    Returns
    -------
    tuple
        ``(recorded, unknown)``. ``recorded`` holds only what the bag says:
        ``controller``, ``trajectory`` (str), ``solenoid_on`` (bool), ``sample_time``,
        ``max_command`` (float), ``period`` (float, or None: not periodic) and
        ``disturbance_bounds`` ((low, high)). An empty value counts as not said, except for
        ``trajectory_period``. ``unknown`` lists the package's keys this version does not
        know.

    Raises
    ------
    CustomDataError
        A value that is not a number, not finite, not positive where it must be, not
        ``true``/``false``, or only one of the disturbance bounds, or low above high.

    """
    own = {name[len(PREFIX):]: str(value) for name, value in custom.items()
           if str(name).startswith(PREFIX)}
    given = {name: text for name, text in own.items() if name in KEYS}

    def said(name: str) -> bool:
        return bool(given.get(name, '').strip())

    recorded: dict[str, Any] = {}
    for name in ('controller', 'trajectory'):
        if said(name):
            recorded[name] = given[name].strip()
    if said('solenoid_on'):
        text = given['solenoid_on'].strip().lower()
        if text not in (TRUE, FALSE):
            raise CustomDataError(f'custom_data {key("solenoid_on")} is not {TRUE} or {FALSE}')
        recorded['solenoid_on'] = text == TRUE
    for name in ('sample_time', 'max_command'):
        if said(name):
            recorded[name] = _number(given, name, 'positive')
    if 'trajectory_period' in given:
        period = _number(given, 'trajectory_period', 'not negative') if said(
            'trajectory_period') else 0.0
        recorded['period'] = period or None
    low, high = said('disturbance_min'), said('disturbance_max')
    if low != high:
        present, absent = ('disturbance_min', 'disturbance_max') if low else (
            'disturbance_max', 'disturbance_min')
        raise CustomDataError(f'custom_data has {key(present)} but no {key(absent)}')
    if low:
        bounds = (_number(given, 'disturbance_min'), _number(given, 'disturbance_max'))
        if bounds[0] > bounds[1]:
            raise CustomDataError(f'custom_data {key("disturbance_min")} is above '
                                  f'{key("disturbance_max")}')
        recorded['disturbance_bounds'] = bounds
    unknown = sorted(key(name) for name in own if name not in KEYS)
    return recorded, unknown
