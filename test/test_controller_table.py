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
The controller table (core/laws/table.py) and everything derived from it.

First, the installed entry points (setup.py), the launch file and the parameter schema agree
with the table. Then a seventh controller, the toy law of test/toy_law.py, is registered
from this test with nothing but its law module, its parameters (added to a copy of the
params directory) and one table entry: the offline simulation, the metrics, the figures,
the controller-state layout, the node's parameters and the ROS node itself take it up.
"""

import functools
from importlib import metadata
import importlib.util
import os
import shutil

from edob_hydraulics import plotting
from edob_hydraulics.core import config, laws, simulation
from edob_hydraulics.core.metrics import summary
import msg_adapters
import numpy as np
import pytest
from ros_harness import Harness
from ros_install import import_tool
import toy_law
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCH_FILE = os.path.join(ROOT, 'launch', 'edob_sim.launch.py')
OTHER_NODES = ('plant_sim', 'edob_observer', 'bag_recorder', 'hardware_bridge')
# Schema sections read by a plain process, not a node (no console script check here).
PROCESS_SECTIONS = ('bench_emulator',)


def console_scripts():
    """Return ``{name: entry point}`` of the installed package's console scripts."""
    distribution = metadata.distribution('edob_hydraulics')
    return {entry.name: entry for entry in distribution.entry_points
            if entry.group == 'console_scripts'}


def test_every_entry_has_a_law_with_the_interface():
    for entry in laws.CONTROLLERS.values():
        law = laws.law_module(entry)
        assert tuple(law.FIELDS[:2]) == ('valve_command', 'tracking_error')
        assert set(law.FIELDS) <= set(law.UNITS)
        if entry.observer is not None:
            assert law.SLIDING_VARIABLE is not None, entry.name


def test_entries_that_share_a_node_share_its_law():
    for node in laws.nodes():
        entries = [entry for entry in laws.CONTROLLERS.values() if entry.node == node]
        assert len({entry.law for entry in entries}) == 1, node
        assert len({entry.observer is None for entry in entries}) == 1, node


def test_setup_py_installs_a_node_per_table_node():
    scripts = console_scripts()
    for node in laws.nodes():
        assert scripts[node].value == f'edob_hydraulics.console:main_{node}'
        entry = scripts[node].load()   # console.run of the controller module's main_<node>
        assert entry.args == (node, f'edob_hydraulics.nodes.controller:main_{node}')
    controller_scripts = {name for name, entry in scripts.items()
                          if entry.value.startswith('edob_hydraulics.console:main_')}
    assert controller_scripts == set(laws.nodes())
    assert set(OTHER_NODES) <= set(scripts)


def test_launch_file_offers_every_controller_of_the_table():
    import_tool('launch_ros')
    spec = importlib.util.spec_from_file_location('edob_sim_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    arguments = {argument.name: argument for argument in description.get_launch_arguments()}
    assert arguments['controller'].choices == list(laws.names())
    assert arguments['controller'].default_value[0].text in laws.names()


def test_schema_sections_are_the_table_nodes_and_the_others():
    schema = config.load_schema()
    sections = {spec.section for spec in schema.values()} - {'shared'}
    assert sections <= set(laws.nodes()) | set(OTHER_NODES) | set(PROCESS_SECTIONS)
    for node in laws.nodes():
        own = [name for name, spec in schema.items() if spec.section == node]
        assert own, f'no parameters of {node} in the schema'
        assert set(own) <= set(config.node_parameters(schema, node))


def test_only_the_selected_law_is_validated():
    """An invalid ARC bound does not stop an EDOBNC run (it did when every law was built)."""
    values = config.load_parameters(overrides={'arc.lower_bound.b1': 2.0e7})
    run = simulation.simulate(values, 'edobnc', 0.05)
    assert np.all(np.isfinite(run.error))
    with pytest.raises(config.ParameterError, match='arc.lower_bound.b1'):
        simulation.simulate(values, 'arc', 0.05)


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """Register the toy law with its parameters in a copy of the params directory."""
    params = tmp_path / 'params'
    shutil.copytree(config.params_dir(), params)
    with open(params / config.SCHEMA_FILE_NAME, 'a', encoding='utf-8') as stream:
        stream.write('\n' + yaml.safe_dump(toy_law.SCHEMA, default_flow_style=None))
    with open(params / config.PARAMS_FILE_NAME, 'a', encoding='utf-8') as stream:
        stream.write('\n' + yaml.safe_dump(toy_law.DEFAULTS))
    monkeypatch.setenv(config.PARAMS_DIR_ENV, str(params))
    entry = laws.register(laws.Controller('toy', 'TOY', toy_law.__name__, toy_law.NODE))
    yield entry
    laws.unregister('toy')


def test_a_seventh_controller_runs_offline(toy, tmp_path):
    values = config.load_parameters()
    assert values['toy.kp'] == 500.0
    run = simulation.simulate(values, 'toy', 2.0)
    assert set(toy_law.FIELDS) <= set(run.names)
    assert run.unit('feedforward') == 'V'
    assert run.info.label == 'TOY'
    assert 'disturbance_estimate' not in run
    figures = summary(run)
    assert figures['finite'] and figures['controller'] == 'toy'
    assert figures['max_abs_error_m'] < 0.05          # it tracks, roughly
    written = plotting.run_figures(run, str(tmp_path))
    assert 'tracking_error.png' in written and 'estimates.png' not in written


def test_a_seventh_controller_gets_its_layout_and_parameters(toy):
    layout = msg_adapters.controller_state_layout('toy_law')
    assert layout.fields == toy_law.FIELDS
    assert msg_adapters.law_of_labels(layout.labels) == 'toy_law'
    declared = config.node_parameters(config.load_schema(), toy_law.NODE)
    assert {'toy.kp', 'toy.kv', 'trajectory.kind', 'valve.max_command'} <= set(declared)
    assert 'cylinder.mass' not in declared            # its law carries no nominal model
    assert 'controller.c1' not in declared


@pytest.mark.ros
def test_a_seventh_controller_is_a_node(toy, ros_domain):
    from edob_hydraulics.nodes.controller import ControllerNode
    harness = Harness(ros_domain, {
        toy_law.NODE: functools.partial(ControllerNode, toy_law.NODE)})
    try:
        node = harness.nodes[toy_law.NODE]
        assert node.law.module is toy_law
        assert node.get_parameter('toy.kp').value == 500.0
        assert not node.needs_estimates and node.pub_sliding is None
    finally:
        harness.close()
