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
The loop description (core/laws/loop.py) and everything that reads it.

The loops it gives for every controller of the table and every plant, then its consumers:
edob_container's factories, node_runs (the nodes of a run, the parameters it sets on the
plant), the launch file's nodes and ``plant`` choices, the study's loop parameters, and
the ``--plant`` choices of edob_container and edob-run. A plant registered from this test
appears in every consumer's choices and is gone again once unregistered; a bad entry is
refused with a message naming the field. No ROS entity is started.
"""

import ast
import functools
import importlib
import importlib.util
import os
import runpy

from edob_hydraulics import node_runs
from edob_hydraulics.cli import run
from edob_hydraulics.core import config, laws, observer, simulation
from edob_hydraulics.core.laws import loop
from edob_hydraulics.study import spec
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LOOP_FILE = os.path.join(ROOT, 'edob_hydraulics', 'core', 'laws', 'loop.py')
LAUNCH_FILE = os.path.join(ROOT, 'launch', 'edob_sim.launch.py')
CASES = [(controller, plant) for controller in laws.names() for plant in loop.plant_names()]


def node_class(path):
    """Return the class a ``package.module:Class`` path names."""
    module, _, name = path.partition(':')
    return getattr(importlib.import_module(module), name)


def plant_choices(parser):
    """Return the ``--plant`` choices of an argparse parser."""
    return tuple(next(action for action in parser._actions if action.dest == 'plant').choices)


@pytest.fixture
def twin():
    """Register a seventh plant (plant_sim's class under another node name)."""
    entry = loop.register(loop.Plant('twin', 'twin_plant',
                                     'edob_hydraulics.nodes.plant_sim:PlantSim'))
    yield entry
    loop.unregister('twin')


# -- the description -------------------------------------------------------------------------

@pytest.mark.parametrize('controller, plant', CASES)
def test_each_loop_has_its_observer_when_it_needs_one_and_the_plant_last(controller, plant):
    entry = laws.controller(controller)
    for recorder in (False, True):
        nodes = loop.loop(entry, plant, recorder)
        roles = [node.role for node in nodes]
        expected = (['recorder'] if recorder else []) + (
            ['observer'] if entry.observer is not None else []) + ['controller', 'plant']
        assert roles == expected
        assert nodes[-1] == loop.plant(plant).loop_node()
        controller_node = nodes[roles.index('controller')]
        assert controller_node.node == entry.node
        assert controller_node.arguments == (entry.node,)   # ControllerNode's node name
        if entry.observer is not None:
            assert nodes[roles.index('observer')].observer == entry.observer
        assert len({node.node for node in nodes}) == len(nodes)


def test_the_nodes_are_the_classes_the_description_names():
    schema = config.load_schema()
    seen = {}
    for controller, plant in CASES:
        for node in loop.loop(laws.controller(controller), plant, recorder=True):
            seen[node.node] = node
    for name, node in seen.items():
        made_by = node_class(node.node_class)
        module = importlib.import_module(made_by.__module__)
        assert getattr(module, 'NODE_NAME', None) in (name, None), name
        # The loop's clock reaches the nodes that declare it, and only those.
        assert node.clocked == ('clock_mode' in config.node_parameters(schema, name)), name


@pytest.mark.parametrize('plant', loop.plant_names())
def test_a_plants_run_parameters_are_its_own(plant):
    entry = loop.plant(plant)
    schema = config.load_schema()
    own = set(config.node_parameters(schema, entry.node))
    names = [entry.duration_parameter, entry.subscribers_parameter, *entry.port_parameters]
    names += [entry.autostart_parameter] if entry.autostart_parameter else []
    assert set(names) <= own
    assert entry.lifecycle == (entry.autostart_parameter is not None)
    if entry.clock_mode is not None:
        assert entry.clock_mode in schema['clock_mode'].choices


def test_it_imports_nothing_of_the_package():
    tree = ast.parse(open(LOOP_FILE, encoding='utf-8').read())
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                for alias in node.names}
    imported |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert imported == {'dataclasses'}
    read = runpy.run_path(LOOP_FILE)   # as setup.py reads table.py
    assert tuple(read['PLANTS']) == tuple(entry.name for entry in loop.BUILTIN)


def test_an_unknown_plant_is_refused_listing_the_known_ones():
    with pytest.raises(ValueError, match="unknown plant 'rig' \\(known: sim, bench\\)"):
        loop.plant('rig')
    with pytest.raises(ValueError, match='unknown plant'):
        loop.loop(laws.controller('pi'), 'rig')


GOOD = {'name': 'other', 'node': 'other_plant', 'node_class': 'package.module:Class'}
BAD_PLANTS = [
    ({'name': ''}, 'name'),
    ({'name': 'a b'}, 'name'),
    ({'node': ''}, 'node'),
    ({'node_class': 'package.module.Class'}, 'node_class'),
    ({'node_class': 'package..module:Class'}, 'node_class'),
    ({'clock_mode': 'lockstep'}, 'clock_mode'),
    ({'duration_parameter': ''}, 'duration_parameter'),
    ({'subscribers_parameter': None}, 'subscribers_parameter'),
    ({'lifecycle': True}, 'autostart_parameter'),
    ({'autostart_parameter': 'autostart'}, 'autostart_parameter'),
    ({'far_end': 'far'}, 'port_parameters'),
    ({'far_end': 'far', 'port_parameters': ['a', 'b']}, 'port_parameters'),
    ({'port_parameters': ('a', 'b')}, 'port_parameters'),
    ({'far_end': 'far', 'port_parameters': ('a', '')}, 'port_parameters'),
    ({'far_end': ''}, 'far_end'),
]


@pytest.mark.parametrize('changes, field', BAD_PLANTS)
def test_a_bad_plant_is_refused_naming_the_field(changes, field):
    with pytest.raises(ValueError, match=f'^plant.*: {field} '):
        loop.Plant(**{**GOOD, **changes})


@pytest.mark.parametrize('changes, field', [
    ({'role': 'monitor'}, 'role'),
    ({'node': ''}, 'node'),
    ({'node_class': 'Controller'}, 'node_class'),
    ({'observer': 'edob'}, 'observer'),
    ({'role': 'observer'}, 'observer'),
])
def test_a_bad_loop_node_is_refused_naming_the_field(changes, field):
    good = {'role': 'controller', 'node': 'pi_controller', 'node_class': loop.CONTROLLER_CLASS}
    with pytest.raises(ValueError, match=f': {field} '):
        loop.LoopNode(**{**good, **changes})


def test_register_refuses_a_taken_name_or_another_nodes_name(twin):
    with pytest.raises(ValueError, match="plant 'twin' is registered already"):
        loop.register(twin)
    with pytest.raises(ValueError, match='edob_observer is another node of the loop'):
        loop.register(loop.Plant('observed', 'edob_observer', GOOD['node_class']))
    assert 'observed' not in loop.PLANTS


# -- the consumers ---------------------------------------------------------------------------

@pytest.mark.parametrize('controller, plant', CASES)
def test_the_container_makes_the_loops_nodes(controller, plant):
    from edob_hydraulics.nodes import container, runner
    entry = laws.controller(controller)
    for recorder in (False, True):
        *others, plant_node = loop.loop(entry, plant, recorder)
        # The plant first (its executor serves the process), the recorder last.
        expected = [plant_node] + [node for node in others if node.role != 'recorder'] + [
            node for node in others if node.role == 'recorder']
        made = container.factories(controller, recorder=recorder, bag='b', plant=plant)
        assert [runner.node_name_of(factory) for factory in made] == [
            node.node for node in expected]
        for factory, node in zip(made, expected):
            arguments, keywords = (), {}
            if isinstance(factory, functools.partial):
                factory, arguments, keywords = factory.func, factory.args, factory.keywords
            assert factory is node_class(node.node_class)
            assert arguments == node.arguments
            overrides = {item.name: item.value
                         for item in keywords.get('parameter_overrides', [])}
            if node.role == 'observer':
                zeroed = observer.VARIANT_ZEROED_GAINS[entry.observer]
                assert overrides == dict.fromkeys(zeroed, 0.0)
            elif node.role == 'recorder':
                assert overrides == {'bag.output': 'b'}
            else:
                assert not overrides


@pytest.mark.parametrize('controller, plant', CASES)
def test_node_runs_starts_the_loops_nodes(controller, plant):
    nodes = loop.loop(laws.controller(controller), plant, recorder=True)
    assert node_runs.node_names(controller, plant) == [node.node for node in nodes]
    assert node_runs.processes(controller, plant=plant) == [(node.node, []) for node in nodes]
    composed = node_runs.processes(controller, composed=True, plant=plant)
    assert composed == [('edob_container', ['--controller', controller, '--recorder',
                                            '--plant', plant])]
    direct = node_runs.processes(controller, plant=plant, loop_mode=node_runs.DIRECT)
    assert direct == [('bag_recorder', []),   # its own process: no lock shared with the loop
                      ('edob_container', ['--controller', controller, '--plant', plant,
                                          '--loop', 'direct'])]


@pytest.mark.parametrize('plant', loop.plant_names())
def test_node_runs_sets_the_plants_run_parameters(plant):
    entry = loop.plant(plant)
    values = simulation.configure(config.load_parameters(), 'edobnc')
    ports = [40001, 40002][:len(entry.port_parameters)]
    overlay = node_runs.overlay(values, 'edobnc', 3.0, 'bag', 'mcap', plant, ports or None)
    own = overlay[entry.node]['ros__parameters']
    assert own[entry.duration_parameter] == 3.0
    assert own[entry.subscribers_parameter] == 3   # recorder, observer, controller
    if entry.autostart_parameter:
        assert own[entry.autostart_parameter] is True
    assert [own[name] for name in entry.port_parameters] == ports
    others = set(loop.PLANTS) - {plant}
    assert not {loop.plant(name).node for name in others} & set(overlay)


@pytest.mark.parametrize('controller', laws.names())
def test_the_study_checks_against_the_simulated_loop(tmp_path, controller):
    checker = spec._Checker(str(tmp_path / 'study.yaml'))
    schema = config.load_schema()
    expected = set()
    for node in loop.loop(laws.controller(controller)):
        expected |= set(config.node_parameters(schema, node.node))
    assert checker.loop_parameters(controller) == expected
    assert 'run_duration' in expected and 'bridge.run_duration' not in expected
    assert 'bag.output' not in expected


def test_the_launch_file_starts_the_loops_nodes():
    launch = pytest.importorskip('launch', reason='launch not installed (a Jazzy install has it)')
    actions = pytest.importorskip('launch_ros.actions',
                                  reason='launch_ros not installed (a Jazzy install has it)')
    from launch import utilities
    module = _launch_module()
    arguments = _launch_arguments(module)
    assert arguments['plant'].choices == list(loop.plant_names())
    assert ''.join(item.text for item in arguments['plant'].default_value) == loop.DEFAULT_PLANT
    for controller, plant in CASES:
        for record in ('false', 'true'):
            context = launch.LaunchContext()
            context.launch_configurations.update(
                controller=controller, plant=plant, record=record, composed='false',
                emulator='true', autostart='false', clock_mode='lockstep', bag='', storage='mcap')
            started = module.loop_nodes(context)
            nodes = [action for action in started if isinstance(action, actions.Node)]
            executables = [utilities.perform_substitutions(
                context, utilities.normalize_to_list_of_substitutions(action.node_executable))
                for action in nodes]
            expected = loop.loop(laws.controller(controller), plant, record == 'true')
            assert sorted(executables) == sorted(node.node for node in expected)
            far_end = [utilities.perform_substitutions(context, action.name)
                       for action in started if action not in nodes]
            assert far_end == ([loop.plant(plant).far_end] if loop.plant(plant).far_end else [])


def _launch_module():
    spec_ = importlib.util.spec_from_file_location('edob_sim_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec_)
    spec_.loader.exec_module(module)
    return module


def _launch_arguments(module):
    description = module.generate_launch_description()
    return {argument.name: argument for argument in description.get_launch_arguments()}


def test_a_registered_plant_is_in_every_consumers_choices(twin):
    from edob_hydraulics.nodes import container
    assert plant_choices(container._parser())[-1] == 'twin'
    assert plant_choices(run._parser())[-1] == 'twin'
    assert node_runs.node_names('pi', 'twin') == ['bag_recorder', 'pi_controller', 'twin_plant']
    assert loop.summary().endswith('; twin: twin_plant')
    if importlib.util.find_spec('launch_ros') is not None:
        assert _launch_arguments(_launch_module())['plant'].choices[-1] == 'twin'


def test_unregister_restores_the_choices(twin):
    from edob_hydraulics.nodes import container
    loop.unregister('twin')
    try:
        assert plant_choices(container._parser()) == loop.plant_names() == ('sim', 'bench')
        assert plant_choices(run._parser()) == ('sim', 'bench')
        with pytest.raises(ValueError, match='unknown plant'):
            node_runs.node_names('pi', 'twin')
        if importlib.util.find_spec('launch_ros') is not None:
            assert _launch_arguments(_launch_module())['plant'].choices == ['sim', 'bench']
    finally:
        loop.register(twin)   # for the fixture's unregister
