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
The package builds with colcon as ament_python and its install space works.

The session's colcon build (conftest.py, ``installed``) is checked for what ``ros2 run`` and
``ros2 launch`` rely on: the executables under lib/<package> (every node of setup.py and of
the controller table, the container and the offline tools), the ament index entry, the
installed package.xml, params and launch file; that an installed executable starts from the
install space far enough to refuse a bad parameter with one line; and, where the ros2
command line is installed, that ``ros2 pkg`` and ``ros2 run`` find the package and its
offline tools, as the README says.
"""

import os
import runpy
import subprocess
import sys

import pytest
from ros_install import colcon, need_ros2, PACKAGE, ROOT

pytestmark = pytest.mark.colcon

INSTALLED_SHARE_FILES = ('package.xml', 'params/edob_hydraulics.yaml', 'params/schema.yaml',
                         'launch/edob_sim.launch.py')
TOOLS = ('edob-sim', 'edob-evaluate', 'edob-run')


def setup_nodes():
    """Return the node executables setup.py installs: console.py's NODES, the table's nodes."""
    console = runpy.run_path(os.path.join(ROOT, PACKAGE, 'console.py'))
    table = runpy.run_path(os.path.join(ROOT, PACKAGE, 'core', 'laws', 'table.py'))
    return sorted(set(console['NODES']) | set(table['nodes']()))


def test_colcon_sees_an_ament_python_package(tmp_path):
    process = colcon('list', '--base-paths', ROOT, cwd=str(tmp_path))
    assert process.returncode == 0, process.stderr
    lines = [line for line in process.stdout.splitlines() if line.split()[:1] == [PACKAGE]]
    assert len(lines) == 1, process.stdout
    assert '(ros.ament_python)' in lines[0]


@pytest.mark.parametrize('executable', setup_nodes() + list(TOOLS))
def test_executables_installed(installed, executable):
    path = installed.executable(executable)
    assert path.is_file(), path
    assert os.access(path, os.X_OK), f'{path} is not executable'


def test_ament_index_entry(installed):
    marker = installed.prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / \
        PACKAGE
    assert marker.is_file(), marker


@pytest.mark.parametrize('relative', INSTALLED_SHARE_FILES)
def test_share_files_installed(installed, relative):
    path = installed.prefix / 'share' / PACKAGE / relative
    assert path.is_file(), path
    with open(os.path.join(ROOT, relative), 'rb') as source:
        assert path.read_bytes() == source.read(), f'{relative} differs from the source'


def test_install_space_is_what_runs(installed, ros_domain):
    """The package and its params resolve to the install space, not the source tree."""
    process = subprocess.run(
        [sys.executable, '-c', 'import edob_hydraulics; from edob_hydraulics.core import config;'
         ' print(edob_hydraulics.__file__); print(config.params_dir())'],
        env=installed.env(ros_domain), cwd=str(installed.base), capture_output=True, text=True,
        check=False)
    assert process.returncode == 0, process.stderr
    module, params = process.stdout.splitlines()
    assert module.startswith(str(installed.site_packages)), module
    assert params == str(installed.prefix / 'share' / PACKAGE / 'params'), params


def test_installed_node_rejects_a_bad_parameter(installed, ros_domain):
    process = subprocess.run(
        [str(installed.executable('plant_sim')), '--ros-args', '-p', 'sample_time:=-1.0'],
        env=installed.env(ros_domain), cwd=str(installed.base), capture_output=True, text=True,
        timeout=120, check=False)
    output = process.stdout + process.stderr
    assert process.returncode == 2, output
    assert 'Traceback' not in output
    lines = process.stderr.strip().splitlines()
    assert len(lines) == 1, process.stderr
    assert lines[0].startswith('plant_sim: error: ') and 'sample_time' in lines[0]


def test_ros2_pkg_finds_the_package(installed, ros_domain):
    process = subprocess.run([need_ros2(), 'pkg', 'prefix', PACKAGE],
                             env=installed.env(ros_domain), capture_output=True, text=True,
                             timeout=120, check=False)
    assert process.returncode == 0, process.stderr
    assert process.stdout.strip() == str(installed.prefix)
    process = subprocess.run([need_ros2(), 'pkg', 'executables', PACKAGE],
                             env=installed.env(ros_domain), capture_output=True, text=True,
                             timeout=120, check=False)
    listed = {line.split()[1] for line in process.stdout.splitlines() if line.strip()}
    assert set(setup_nodes()) | set(TOOLS) <= listed


@pytest.mark.parametrize('tool', TOOLS)
def test_ros2_run_starts_the_offline_tools(installed, tool, ros_domain):
    """The README's ``ros2 run edob_hydraulics edob-evaluate ...`` after a colcon install."""
    process = subprocess.run([need_ros2(), 'run', PACKAGE, tool, '--help'],
                             env=installed.env(ros_domain), capture_output=True, text=True,
                             timeout=120, check=False)
    assert process.returncode == 0, process.stderr
    assert f'usage: {tool}' in process.stdout


def test_ros2_run_evaluates_a_bag(installed, tmp_path, ros_domain):
    """edob-evaluate through ros2 run reads a bag and writes its metrics."""
    from edob_hydraulics.bag import writer
    from edob_hydraulics.core import config, simulation
    run = simulation.simulate(config.load_parameters(), 'pi', 1.0)
    writer.write_run(tmp_path / 'bag', run)
    process = subprocess.run([need_ros2(), 'run', PACKAGE, 'edob-evaluate',
                              str(tmp_path / 'bag'), '--out', str(tmp_path / 'evaluation')],
                             env=installed.env(ros_domain), capture_output=True, text=True,
                             timeout=300, check=False)
    assert process.returncode == 0, process.stdout + process.stderr
    assert (tmp_path / 'evaluation' / 'metrics.json').is_file()
