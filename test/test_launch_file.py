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
launch/edob_sim.launch.py as launch reads it: its arguments and the nodes it starts.

The launch description is built and its OpaqueFunction evaluated for every controller of
the table with a LaunchContext, without starting any process: the nodes must be plant_sim,
the controller's node and, for a controller that needs it, edob_observer with the gains of
its configuration; and every executable must be one that setup.py installs. Running the
launch file for real is the launch test's job (test_launch.py). Skips where launch_ros is
not installed (a real Jazzy install has it).
"""

from importlib import metadata
import importlib.util
import os

from edob_hydraulics.core import laws, observer
import pytest
from ros_install import import_tool
import yaml

launch = import_tool('launch')
utilities = import_tool('launch.utilities')
actions = import_tool('launch_ros.actions')

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCH_FILE = os.path.join(ROOT, 'launch', 'edob_sim.launch.py')


@pytest.fixture(scope='module')
def module():
    """Return the launch file as a module."""
    spec = importlib.util.spec_from_file_location('edob_sim_launch', LAUNCH_FILE)
    loaded = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(loaded)
    return loaded


@pytest.fixture(scope='module')
def arguments(module):
    """Return ``{name: DeclareLaunchArgument}`` of the launch description."""
    description = module.generate_launch_description()
    return {argument.name: argument for argument in description.get_launch_arguments()}


def default(argument):
    """Return the text of a launch argument's default, None if it is not plain text."""
    if not all(hasattr(item, 'text') for item in argument.default_value):
        return None
    return ''.join(item.text for item in argument.default_value)


def installed_executables():
    """Return the console scripts of the installed package."""
    return {entry.name for entry in metadata.distribution('edob_hydraulics').entry_points
            if entry.group == 'console_scripts'}


def executable(context, action):
    """Return the executable name of a Node action."""
    return utilities.perform_substitutions(
        context, utilities.normalize_to_list_of_substitutions(action.node_executable))


def nodes_for(module, arguments, controller, **given):
    """Return the Node actions the launch file starts for ``controller`` (and ``given``)."""
    context = launch.LaunchContext()
    for name, argument in arguments.items():
        if default(argument) is not None:
            context.launch_configurations[name] = default(argument)
    context.launch_configurations['controller'] = controller
    context.launch_configurations.update(given)
    return [action for action in module.loop_nodes(context) if isinstance(action, actions.Node)], \
        context


def test_arguments_and_their_choices(arguments):
    assert {'controller', 'params_file', 'clock_mode', 'record', 'bag', 'storage',
            'composed'} <= set(arguments)
    assert arguments['controller'].choices == list(laws.names())
    assert set(arguments['clock_mode'].choices) == {'lockstep', 'realtime'}
    assert set(arguments['storage'].choices) == {'mcap', 'sqlite3'}
    for name, argument in arguments.items():
        if argument.choices:
            assert default(argument) in argument.choices, name


@pytest.mark.parametrize('controller', laws.names())
def test_starts_the_loop_of_each_controller(module, arguments, controller):
    entry = laws.controller(controller)
    actions, context = nodes_for(module, arguments, controller)
    executables = [executable(context, action) for action in actions]
    expected = {'plant_sim', entry.node} | ({'edob_observer'} if entry.observer else set())
    assert sorted(executables) == sorted(expected)
    assert set(executables) <= installed_executables()


@pytest.mark.parametrize('controller', ['edobnc', 'dobnc', 'nc'])
def test_observer_runs_in_the_configuration_of_the_controller(module, arguments, controller):
    actions, context = nodes_for(module, arguments, controller)
    observer_node = next(action for action in actions
                         if executable(context, action) == 'edob_observer')
    overrides = {}
    for item in observer_node._Node__parameters:   # launch_ros's normalised parameter list
        if isinstance(item, dict):
            for key, value in item.items():
                name = utilities.perform_substitutions(context, list(key))
                overrides[name] = value
    zeroed = observer.VARIANT_ZEROED_GAINS[laws.controller(controller).observer]
    assert {name for name, value in overrides.items() if value == 0.0} == set(zeroed)


def test_the_params_file_it_loads_is_installed(module):
    assert os.path.isfile(os.path.join(ROOT, 'params', module.PARAMS_FILE))


def test_records_when_asked(module, arguments):
    actions, context = nodes_for(module, arguments, 'edobnc', record='true')
    assert 'bag_recorder' in [executable(context, action) for action in actions]


@pytest.mark.parametrize('record', ['false', 'true'])
def test_composed_runs_one_container(module, arguments, record):
    actions, context = nodes_for(module, arguments, 'dobnc', composed='true', record=record)
    assert [executable(context, action) for action in actions] == ['edob_container']
    words = [utilities.perform_substitutions(
        context, utilities.normalize_to_list_of_substitutions(argument))
        for argument in actions[0]._Node__arguments]   # launch_ros keeps them as given
    assert words[:2] == ['--controller', 'dobnc']
    assert ('--recorder' in words) == (record == 'true')


def _parameter_overrides(context, action):
    overrides = {}
    for item in action._Node__parameters:   # launch_ros's normalised parameter list
        if isinstance(item, dict):
            for key, value in item.items():
                if isinstance(value, (list, tuple)):   # substitutions, normalised
                    value = yaml.safe_load(utilities.perform_substitutions(context, list(value)))
                overrides[utilities.perform_substitutions(context, list(key))] = value
    return overrides


@pytest.mark.parametrize('autostart', ['false', 'true'])
def test_the_bench_puts_the_bridge_in_realtime_in_the_plants_place(
        module, arguments, autostart):
    actions, context = nodes_for(module, arguments, 'edobnc', plant='bench',
                                 autostart=autostart)
    executables = [executable(context, action) for action in actions]
    assert sorted(executables) == sorted({'hardware_bridge', 'cascade_controller',
                                          'edob_observer'})
    assert set(executables) <= installed_executables()
    for action in actions:
        overrides = _parameter_overrides(context, action)
        assert overrides['clock_mode'] == 'realtime'
        if executable(context, action) == 'hardware_bridge':
            assert overrides['bridge.autostart'] is (autostart == 'true')


def test_the_bench_emulator_starts_only_when_asked(module, arguments):
    context = launch.LaunchContext()
    for name, argument in arguments.items():
        if default(argument) is not None:
            context.launch_configurations[name] = default(argument)
    context.launch_configurations.update(plant='bench', emulator='true')
    started = [action for action in module.loop_nodes(context)
               if isinstance(action, launch.actions.ExecuteProcess)
               and not isinstance(action, actions.Node)]
    assert len(started) == 1
    assert utilities.perform_substitutions(context, started[0].name) == 'bench_emulator'
    _, context = nodes_for(module, arguments, 'edobnc', plant='sim', emulator='true')
    assert not [action for action in module.loop_nodes(context)
                if not isinstance(action, actions.Node)]


def test_composed_bench_runs_the_bridge_in_the_container(module, arguments):
    actions_, context = nodes_for(module, arguments, 'edobnc', composed='true', plant='bench')
    words = [utilities.perform_substitutions(
        context, utilities.normalize_to_list_of_substitutions(argument))
        for argument in actions_[0]._Node__arguments]
    assert words[:4] == ['--controller', 'edobnc', '--plant', 'bench']


@pytest.mark.parametrize('composed', ['false', 'true'])
def test_the_direct_loop_runs_the_container_in_direct_mode(module, arguments, composed):
    assert arguments['loop'].choices == ['topics', 'direct'] and default(arguments['loop']) == \
        'topics'
    actions_, context = nodes_for(module, arguments, 'edobnc', composed=composed,
                                  plant='bench', loop='direct')
    assert [executable(context, action) for action in actions_] == ['edob_container']
    words = [utilities.perform_substitutions(
        context, utilities.normalize_to_list_of_substitutions(argument))
        for argument in actions_[0]._Node__arguments]
    assert words[:6] == ['--controller', 'edobnc', '--plant', 'bench', '--loop', 'direct']
