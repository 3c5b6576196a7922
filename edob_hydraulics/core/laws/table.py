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
The controller table: every controller of the package, in one place.

Everything else is derived from it: the controllers ``edob-sim`` and ``edob-run`` accept, the
closed loop ``simulation.simulate`` builds, the controller-state layouts of msg_adapters,
the controller node executables of setup.py and the launch file, the labels of figures and
reports, and the parameters each controller node declares.

An entry names the law module (see ``laws.__init__`` for what a law module provides), the
node executable that runs it, and the observer configuration it needs. The law's own
parameters live in the params-file section of that node (``params/edob_hydraulics.yaml``,
``params/schema.yaml``); several entries can share a law and a node (EDOBNC, DOBNC and NC
are the cascade law with the observer in three gain configurations).

Adding a controller means writing its law module, its parameters, and one ``register``
call (or a line in BUILTIN). This module imports nothing of the package, so setup.py can
read it before the package is installed.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Mapping

OBSERVER_CONFIGURATIONS = ('edob', 'dob', 'none')


@dataclasses.dataclass(frozen=True)
class Controller:
    """
    One controller of the table.

    Attributes
    ----------
    name : str
        What the command-line tools call it (``--controller edobnc``).
    label : str
        How figures and reports name it.
    law : str
        The dotted name of its law module.
    node : str
        The ROS executable and node name that runs the law; also the params-file section of
        the law's parameters.
    observer : str or None
        The configuration of the edob_observer node it runs with (one of
        OBSERVER_CONFIGURATIONS: the gains that are zeroed), or None for a law that needs no
        external estimates.

    """

    name: str
    label: str
    law: str
    node: str
    observer: str | None = None

    def __post_init__(self) -> None:
        """Refuse an entry that cannot work, naming the field."""
        if self.observer is not None and self.observer not in OBSERVER_CONFIGURATIONS:
            raise ValueError(f'controller {self.name}: observer {self.observer!r} is not one '
                             f'of {", ".join(OBSERVER_CONFIGURATIONS)}')


_LAWS = 'edob_hydraulics.core.laws.'

BUILTIN = (
    Controller('edobnc', 'EDOBNC', _LAWS + 'cascade', 'cascade_controller', 'edob'),
    Controller('dobnc', 'DOBNC', _LAWS + 'cascade', 'cascade_controller', 'dob'),
    Controller('nc', 'NC', _LAWS + 'cascade', 'cascade_controller', 'none'),
    Controller('pi', 'PI', _LAWS + 'pi', 'pi_controller'),
    Controller('arc', 'ARC', _LAWS + 'arc', 'arc_controller'),
    Controller('obcc', 'OBCC', _LAWS + 'obcc', 'obcc_controller'),
)

CONTROLLERS = {entry.name: entry for entry in BUILTIN}


def register(entry: Controller) -> Controller:
    """
    Add ``entry`` to the table; return it.

    Raises
    ------
    ValueError
        The name is taken, or the node already runs another law or observer need.

    """
    if entry.name in CONTROLLERS:
        raise ValueError(f'controller {entry.name!r} is registered already')
    for other in CONTROLLERS.values():
        if other.node == entry.node and (other.law != entry.law
                                         or (other.observer is None) != (entry.observer is None)):
            raise ValueError(f'node {entry.node} runs {other.law} already: one law per node')
    CONTROLLERS[entry.name] = entry
    return entry


def unregister(name: str) -> None:
    """Remove a registered controller (tests)."""
    CONTROLLERS.pop(name)


def controller(name: str) -> Controller:
    """
    Return the entry of controller ``name``.

    Raises
    ------
    ValueError
        No such controller; the message lists the known ones.

    """
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ValueError(f'unknown controller {name!r} (known: '
                         f'{", ".join(CONTROLLERS)})') from None


def names() -> tuple[str, ...]:
    """Return the controller names in table order."""
    return tuple(CONTROLLERS)


def nodes() -> tuple[str, ...]:
    """Return the controller node executables, each once, in table order."""
    return tuple(dict.fromkeys(entry.node for entry in CONTROLLERS.values()))


def node_entry(node: str) -> Controller:
    """Return the first entry that ``node`` runs (they share law and observer need)."""
    for entry in CONTROLLERS.values():
        if entry.node == node:
            return entry
    raise ValueError(f'unknown controller node {node!r} (known: {", ".join(nodes())})')


def label(name: str) -> str:
    """Return the display label of a controller (the name itself when unknown)."""
    entry = CONTROLLERS.get(name)
    return entry.label if entry is not None else name


# What a law module provides (laws/__init__.py describes each), and the defaults of the
# optional ones.
REQUIRED_ATTRIBUTES = ('FIELDS', 'UNITS', 'build_params', 'control')
FIRST_FIELDS = ('valve_command', 'tracking_error')


def _no_state(values: Mapping[str, Any], initial_velocity: float = 0.0) -> Any:
    """Return an empty state: the law keeps none."""
    import numpy
    return numpy.zeros(0)


def _no_estimates(values: Mapping[str, Any]) -> dict[str, Any]:
    """Return no estimates of the law's own."""
    return {}


# WHILE_HELD: what the law state does while the valve does not follow the law
# (sequencing/bumpless.py): start over from initial_state each sample, or stay frozen.
HOLD_RESTART = 'restart'
HOLD_FREEZE = 'freeze'
OPTIONAL_ATTRIBUTES: dict[str, Any] = {'SLIDING_VARIABLE': None, 'NOMINAL_MODEL': False,
                                       'initial_state': _no_state, 'estimates': _no_estimates,
                                       'WHILE_HELD': HOLD_RESTART}


@dataclasses.dataclass(frozen=True)
class Law:
    """A law module's interface, with the defaults of what the module leaves out."""

    name: str
    module: object
    FIELDS: tuple[str, ...]
    UNITS: dict[str, str]
    SLIDING_VARIABLE: int | None
    NOMINAL_MODEL: bool
    build_params: Callable[[Mapping[str, Any]], Any]
    initial_state: Callable[..., Any]
    control: Any    # the compiled ``control`` (a numba dispatcher)
    estimates: Callable[[Mapping[str, Any]], dict[str, Any]]
    WHILE_HELD: str


_LOADED: dict[str, Law] = {}


def law_module(entry: Controller) -> Law:
    """
    Return the Law of ``entry``: its module imported on first use and checked.

    Raises
    ------
    ValueError
        The module lacks a required attribute, its FIELDS do not start with FIRST_FIELDS or
        have no unit, or the entry runs the observer with a law without sliding variable.

    """
    if entry.law not in _LOADED:
        import importlib
        module = importlib.import_module(entry.law)
        missing = [name for name in REQUIRED_ATTRIBUTES if not hasattr(module, name)]
        if missing:
            raise ValueError(f'law {entry.law} of {entry.name} has no {", ".join(missing)}')
        if tuple(module.FIELDS[:len(FIRST_FIELDS)]) != FIRST_FIELDS:
            raise ValueError(f'law {entry.law}: FIELDS must start with '
                             f'{", ".join(FIRST_FIELDS)}')
        without_unit = [name for name in module.FIELDS if name not in module.UNITS]
        if without_unit:
            raise ValueError(f'law {entry.law}: no unit for {", ".join(without_unit)}')
        interface = {name: getattr(module, name) for name in REQUIRED_ATTRIBUTES}
        interface.update({name: getattr(module, name, default)
                          for name, default in OPTIONAL_ATTRIBUTES.items()})
        interface['FIELDS'] = tuple(interface['FIELDS'])
        if interface['WHILE_HELD'] not in (HOLD_RESTART, HOLD_FREEZE):
            raise ValueError(f'law {entry.law}: WHILE_HELD must be {HOLD_RESTART!r} or '
                             f'{HOLD_FREEZE!r}, not {interface["WHILE_HELD"]!r}')
        _LOADED[entry.law] = Law(name=entry.law.rsplit('.', 1)[-1], module=module, **interface)
    law = _LOADED[entry.law]
    if entry.observer is not None and law.SLIDING_VARIABLE is None:
        raise ValueError(f'controller {entry.name} runs the observer, whose eq. 26 needs the '
                         f'sliding variable, but {entry.law} has none')
    return law
