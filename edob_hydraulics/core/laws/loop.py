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
The loop description: the nodes of one closed loop, in one place, beside the controller table.

A loop is the plant (plant_sim, or hardware_bridge to a rig), edob_observer for a controller
that runs with it (table.Controller.observer), the controller's node and, when asked,
bag_recorder. Everything that starts a loop reads it: the launch file (its ``plant``
choices and its nodes), edob_container (``--plant``, its node factories), node_runs
(edob-run's ``--plant``, the processes of a run and the parameters the run sets on the
plant) and the studies (the parameters a loop's nodes declare).

A plant entry (Plant) names its node, the clock mode it forces, whether it is a lifecycle
node, the process it needs at the far end on this machine for a run, and the names of the
parameters a run sets on it. Adding a plant means writing its node and one ``register``
call (or a line in BUILTIN). This module imports nothing of the package, so setup.py or a
launch file can read it before the package is installed; the node classes are named, not
imported (edob_container imports them).

The observer's node carries the configuration it runs in, not the gains that configuration
zeroes: those are the observer's (``core.observer.VARIANT_ZEROED_GAINS``, which the offline
simulation reads too), and the launch file and edob_container set them from it.
"""

import dataclasses

ROLES = ('recorder', 'observer', 'controller', 'plant')
# What a plant can force: a rig runs on the wall clock; lockstep needs a plant that waits.
FORCED_CLOCK_MODES = ('realtime',)


def _check_text(owner: str, field: str, value: object) -> None:
    if not isinstance(value, str) or value.split() != [value]:
        raise ValueError(f'{owner}: {field} {value!r} is not a name')


def _check_class_path(owner: str, field: str, value: object) -> None:
    module, colon, name = value.partition(':') if isinstance(value, str) else ('', '', '')
    if not (colon and module and name.isidentifier()
            and all(part.isidentifier() for part in module.split('.'))):
        raise ValueError(f'{owner}: {field} {value!r} is not a "package.module:Class" path')


@dataclasses.dataclass(frozen=True)
class LoopNode:
    """
    One node of a loop.

    Attributes
    ----------
    role : str
        What it is in the loop (one of ROLES).
    node : str
        Its ROS executable and node name.
    node_class : str
        ``package.module:Class`` of the node (edob_container imports it).
    arguments : tuple
        The positional arguments of the class (ControllerNode: the node name).
    clocked : bool
        Whether it runs on the loop's clock (declares ``clock_mode``); the recorder does not.
    observer : str or None
        The observer's configuration (table.OBSERVER_CONFIGURATIONS), for the observer.

    """

    role: str
    node: str
    node_class: str
    arguments: tuple[str, ...] = ()
    clocked: bool = True
    observer: str | None = None

    def __post_init__(self) -> None:
        """Refuse an entry that cannot work, naming the field."""
        if self.role not in ROLES:
            raise ValueError(f'loop node {self.node}: role {self.role!r} is not one of '
                             f'{", ".join(ROLES)}')
        _check_text(f'loop node of role {self.role}', 'node', self.node)
        _check_class_path(f'loop node {self.node}', 'node_class', self.node_class)
        if (self.observer is not None) != (self.role == 'observer'):
            raise ValueError(f'loop node {self.node}: observer {self.observer!r}: the '
                             'observer, and only it, has a configuration')


@dataclasses.dataclass(frozen=True)
class Plant:
    """
    One plant a loop can run on.

    Attributes
    ----------
    name : str
        What the tools call it (``--plant bench``, ``plant:=bench``).
    node : str
        Its ROS executable and node name; a run starts it last, once its subscribers are up.
    node_class : str
        ``package.module:Class`` of the node (edob_container imports it).
    clock_mode : str or None
        The clock mode every node of its loop runs in whatever is configured (one of
        FORCED_CLOCK_MODES), or None: as configured.
    lifecycle : bool
        Whether the node is a lifecycle node (it needs ``autostart_parameter``: a run has no
        one to configure and activate it).
    far_end : str or None
        The executable of the plain process a run starts first on this machine, at the far
        end of the plant's link (bench_emulator: the rig's target played here), or None. It
        is run as bench_emulator is (node_runs): ``--listen`` the first port of
        ``port_parameters``, ``--bridge`` the second, ready once it prints
        ``<far_end>: listening on``.
    duration_parameter : str
        The parameter of the run's duration [s], after which the node stops and exits 0.
    subscribers_parameter : str
        The parameter of the count of the loop's other nodes it waits for before it starts.
    autostart_parameter : str or None
        The parameter (bool) that lets a lifecycle node configure and activate by itself.
    port_parameters : tuple of str
        With a far end: the parameters of the far end's UDP port and of the node's own, which
        a run sets to ports free on this machine.

    """

    name: str
    node: str
    node_class: str
    clock_mode: str | None = None
    lifecycle: bool = False
    far_end: str | None = None
    duration_parameter: str = 'run_duration'
    subscribers_parameter: str = 'start_subscribers'
    autostart_parameter: str | None = None
    port_parameters: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        """Refuse an entry that cannot work, naming the field."""
        _check_text('plant', 'name', self.name)
        owner = f'plant {self.name}'
        _check_text(owner, 'node', self.node)
        _check_class_path(owner, 'node_class', self.node_class)
        if self.clock_mode is not None and self.clock_mode not in FORCED_CLOCK_MODES:
            raise ValueError(f'{owner}: clock_mode {self.clock_mode!r} is not None (as '
                             f'configured) or one of {", ".join(FORCED_CLOCK_MODES)}')
        _check_text(owner, 'duration_parameter', self.duration_parameter)
        _check_text(owner, 'subscribers_parameter', self.subscribers_parameter)
        if self.lifecycle and self.autostart_parameter is None:
            raise ValueError(f'{owner}: autostart_parameter missing: a lifecycle node needs '
                             'one (a run has no one to configure and activate it)')
        if self.autostart_parameter is not None:
            if not self.lifecycle:
                raise ValueError(f'{owner}: autostart_parameter {self.autostart_parameter!r} '
                                 'but lifecycle is false: only a lifecycle node is started')
            _check_text(owner, 'autostart_parameter', self.autostart_parameter)
        if self.far_end is not None:
            _check_text(owner, 'far_end', self.far_end)
        if not isinstance(self.port_parameters, tuple) or (
                len(self.port_parameters) != (2 if self.far_end is not None else 0)):
            raise ValueError(f'{owner}: port_parameters {self.port_parameters!r}: a tuple of '
                             "the far end's port and the node's own with a far_end, else ()")
        for name in self.port_parameters:
            _check_text(owner, 'port_parameters', name)

    def loop_node(self) -> LoopNode:
        """Return the plant as a node of its loop."""
        return LoopNode('plant', self.node, self.node_class)


_NODES = 'edob_hydraulics.nodes.'

BUILTIN = (
    Plant('sim', 'plant_sim', _NODES + 'plant_sim:PlantSim'),
    Plant('bench', 'hardware_bridge', _NODES + 'hardware_bridge:HardwareBridge',
          clock_mode='realtime', lifecycle=True, far_end='bench_emulator',
          duration_parameter='bridge.run_duration',
          subscribers_parameter='bridge.start_subscribers',
          autostart_parameter='bridge.autostart',
          port_parameters=('bridge.target_port', 'bridge.local_port')),
)

PLANTS = {entry.name: entry for entry in BUILTIN}
DEFAULT_PLANT = 'sim'

RECORDER = LoopNode('recorder', 'bag_recorder', _NODES + 'bag_recorder:BagRecorder',
                    clocked=False)
OBSERVER_NODE = 'edob_observer'
OBSERVER_CLASS = _NODES + 'edob_observer:EdobObserver'
CONTROLLER_CLASS = _NODES + 'controller:ControllerNode'


def register(entry: Plant) -> Plant:
    """
    Add the plant ``entry``; return it.

    Raises
    ------
    ValueError
        The name is taken, or its node is another node of the loop.

    """
    if entry.name in PLANTS:
        raise ValueError(f'plant {entry.name!r} is registered already')
    if entry.node in (RECORDER.node, OBSERVER_NODE):
        raise ValueError(f'plant {entry.name}: node {entry.node} is another node of the loop')
    PLANTS[entry.name] = entry
    return entry


def unregister(name: str) -> None:
    """Remove a registered plant (tests)."""
    PLANTS.pop(name)


def plant(name: str) -> Plant:
    """
    Return the entry of plant ``name``.

    Raises
    ------
    ValueError
        No such plant; the message lists the known ones.

    """
    try:
        return PLANTS[name]
    except KeyError:
        raise ValueError(f'unknown plant {name!r} (known: {", ".join(PLANTS)})') from None


_plant = plant   # loop() takes a ``plant`` argument


def plant_names() -> tuple[str, ...]:
    """Return the plant names in registration order (BUILTIN's first)."""
    return tuple(PLANTS)


def summary() -> str:
    """Return one line of what each plant runs, for a ``--plant`` help."""
    return '; '.join(f'{entry.name}: {entry.node}'
                     + (f' ({entry.clock_mode})' if entry.clock_mode else '')
                     + (f' against {entry.far_end}' if entry.far_end else '')
                     for entry in PLANTS.values())


# ``controller`` is a table.Controller, named by a string: this module imports nothing.
def loop(controller: 'Controller',  # type: ignore[name-defined]  # noqa: F821
         plant: str = DEFAULT_PLANT, recorder: bool = False) -> tuple[LoopNode, ...]:
    """
    Return the nodes of one loop, in the order a run starts them.

    Parameters
    ----------
    controller : table.Controller
        The controller's entry: its node, and the observer configuration it runs with.
    plant : str
        A plant name (PLANTS).
    recorder : bool
        Whether bag_recorder is one of the nodes.

    Returns
    -------
    tuple of LoopNode
        The recorder (when asked), the observer (for a controller that runs with it), the
        controller's node, and the plant last: it waits for the others to subscribe.

    Raises
    ------
    ValueError
        No such plant.

    """
    entry = _plant(plant)
    nodes = [RECORDER] if recorder else []
    if controller.observer is not None:
        nodes.append(LoopNode('observer', OBSERVER_NODE, OBSERVER_CLASS,
                              observer=controller.observer))
    nodes.append(LoopNode('controller', controller.node, CONTROLLER_CLASS,
                          arguments=(controller.node,)))
    nodes.append(entry.loop_node())
    return tuple(nodes)
