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
Simulated cylinder with one controller: plant_sim, edob_observer and a controller node.

Usage (after ``colcon build`` and ``source install/setup.bash``)::

    ros2 launch edob_hydraulics edob_sim.launch.py
    ros2 launch edob_hydraulics edob_sim.launch.py controller:=pi
    ros2 launch edob_hydraulics edob_sim.launch.py record:=true bag:=bags/run1 storage:=mcap
    ros2 launch edob_hydraulics edob_sim.launch.py params_file:=my_gains.yaml
    ros2 launch edob_hydraulics edob_sim.launch.py plant:=bench emulator:=true autostart:=true
    ros2 launch edob_hydraulics edob_sim.launch.py plant:=bench emulator:=true loop:=direct

Launch arguments:

- ``controller``: a controller of the controller table (core/laws/table.py): edobnc (the
  default), dobnc, nc, pi, arc, obcc. Its node runs the law; edob_observer runs with the
  controllers that need it, in their gain configuration (DOBNC: k11 = k12 = 0; NC: all 0).
- ``params_file``: a params file loaded after the package defaults
  (share/edob_hydraulics/params/edob_hydraulics.yaml); its default is that same file, so
  nothing changes unless one is given.
- ``clock_mode``: lockstep (default; the plant waits for each command) or realtime (1 kHz
  wall clock).
- ``record``: true starts bag_recorder; ``bag`` is its bag.output ('' = bags/edob_<date>),
  ``storage`` its bag.storage (mcap or sqlite3).
- ``plant``: a plant of the loop description (core/laws/loop.py): sim (plant_sim, the
  default) or bench: hardware_bridge in its place, every node in realtime (a rig runs on
  the wall clock). ``emulator``: true also starts the plant's far end, bench_emulator (the
  rig's target, played on this machine); ``autostart``: true lets the bridge (a lifecycle
  node) configure and activate by itself (else ``ros2 lifecycle set /hardware_bridge
  configure``, then ``activate``: on a rig a person does it).
- ``composed``: true runs the nodes (the recorder too) in one process and one executor,
  edob_container (manual composition: the same nodes, names, parameters and topics).
- ``loop``: topics (default, every message through ROS) or direct: edob_container's direct
  loop (one thread per sample from measurement to valve command, the topics published off
  the critical path; realtime only, so it implies composed).

The launch arguments reach the nodes as a parameter dictionary after the files. Each node
has an explicit name and namespace, so launch_ros writes that dictionary under the node's
own name rather than ``/**``: a node-specific section of the defaults (e.g. bag_recorder's
``bag.output``) would otherwise beat it.
"""

from edob_hydraulics.core import config, laws, observer
from edob_hydraulics.core.laws import loop
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackagePrefix, FindPackageShare

PACKAGE = 'edob_hydraulics'
PARAMS_FILE = 'edob_hydraulics.yaml'
DEFAULT_CONTROLLER = 'edobnc'
CLOCK_MODES = ('lockstep', 'realtime')
STORAGES = ('mcap', 'sqlite3')


def text(name):
    """Return launch argument ``name`` as a string parameter value (no YAML conversion)."""
    return ParameterValue(LaunchConfiguration(name), value_type=str)


def parameters(overrides):
    """Return a node's parameters: the package defaults, ``params_file``, then ``overrides``."""
    return [PathJoinSubstitution([FindPackageShare(PACKAGE), 'params', PARAMS_FILE]),
            LaunchConfiguration('params_file'), overrides]


def node(executable, overrides, **kwargs):
    """Return the Node action of one of the package's executables, named as it is."""
    return Node(package=PACKAGE, executable=executable, name=executable, namespace='',
                output='screen', emulate_tty=True, parameters=parameters(overrides), **kwargs)


def flag(context, name):
    """Return the true/false launch argument ``name`` as a bool."""
    return LaunchConfiguration(name).perform(context).lower() == 'true'


def loop_nodes(context):
    """Return the loop's nodes (loop.loop) or their container, its plant's far end if asked."""
    entry = laws.controller(LaunchConfiguration('controller').perform(context))
    plant = loop.plant(LaunchConfiguration('plant').perform(context))
    clock_mode = {'clock_mode': plant.clock_mode or text('clock_mode')}
    plant_parameters = dict(clock_mode)
    if plant.autostart_parameter is not None:
        plant_parameters[plant.autostart_parameter] = flag(context, 'autostart')
    record = flag(context, 'record')
    actions = []
    if plant.far_end is not None and flag(context, 'emulator'):
        actions.append(ExecuteProcess(
            cmd=[PathJoinSubstitution([FindPackagePrefix(PACKAGE), 'lib', PACKAGE,
                                       plant.far_end]),
                 '--params', PathJoinSubstitution([FindPackageShare(PACKAGE), 'params',
                                                   PARAMS_FILE])],
            name=plant.far_end, output='screen'))
    direct = LaunchConfiguration('loop', default='topics').perform(context) == 'direct'
    if flag(context, 'composed') or direct:
        arguments = ['--controller', entry.name, '--plant', plant.name]
        if direct:
            arguments += ['--loop', 'direct']
        if record:
            arguments += ['--recorder', '--bag', LaunchConfiguration('bag'), '--storage',
                          LaunchConfiguration('storage')]
        # No name: it would rename every node of the process.
        return actions + [Node(package=PACKAGE, executable='edob_container', output='screen',
                               emulate_tty=True, arguments=arguments,
                               parameters=parameters(plant_parameters))]
    # Reversed: the plant first, as this file has always started them (each node waits for
    # its peers by itself, so the order only orders the output).
    for each in reversed(loop.loop(entry, plant.name, record)):
        overrides = dict(clock_mode) if each.clocked else {}
        if each.role == 'plant':
            overrides = plant_parameters
        if each.observer is not None:
            overrides.update(dict.fromkeys(observer.VARIANT_ZEROED_GAINS[each.observer], 0.0))
            # the configuration's dmin, dmax (observer.bounds), from the shipped defaults
            overrides.update(observer.configured_bounds(config.load_parameters(),
                                                        each.observer))
        if each.role == 'recorder':
            overrides.update({'bag.output': text('bag'), 'bag.storage': text('storage')})
        actions.append(node(each.node, overrides))
    return actions


def generate_launch_description():
    """Return the launch description of the simulated closed loop."""
    return LaunchDescription([
        DeclareLaunchArgument(
            'controller', default_value=DEFAULT_CONTROLLER, choices=list(laws.names()),
            description='controller of the table; edob_observer runs with those that need it'),
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution([FindPackageShare(PACKAGE), 'params', PARAMS_FILE]),
            description='params file applied after the package defaults'),
        DeclareLaunchArgument(
            'clock_mode', default_value='lockstep', choices=list(CLOCK_MODES),
            description='lockstep (plant waits for each command, deterministic) or realtime'),
        DeclareLaunchArgument(
            'record', default_value='false', choices=['true', 'false'],
            description='true: start bag_recorder'),
        DeclareLaunchArgument(
            'bag', default_value='',
            description="bag_recorder's bag.output ('' = bags/edob_<date>_<time>)"),
        DeclareLaunchArgument(
            'storage', default_value='mcap', choices=list(STORAGES),
            description="bag_recorder's bag.storage"),
        DeclareLaunchArgument(
            'composed', default_value='false', choices=['true', 'false'],
            description='true: every node in one process and executor (edob_container)'),
        DeclareLaunchArgument(
            'loop', default_value='topics', choices=['topics', 'direct'],
            description='topics: every message through ROS; direct: one thread per sample in '
                        'edob_container (realtime only)'),
        DeclareLaunchArgument(
            'plant', default_value=loop.DEFAULT_PLANT, choices=list(loop.plant_names()),
            description=f"the plant (the others in plant_sim's place): {loop.summary()}"),
        DeclareLaunchArgument(
            'emulator', default_value='false', choices=['true', 'false'],
            description='plant:=bench: also start bench_emulator, the rig played here'),
        DeclareLaunchArgument(
            'autostart', default_value='false', choices=['true', 'false'],
            description='plant:=bench: the bridge configures and activates by itself'),
        OpaqueFunction(function=loop_nodes),
    ])
