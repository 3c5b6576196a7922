"""
The package builds with colcon as ament_python and its install space works.

Builds once per module into a temporary directory with the venv's colcon, then checks what
``ros2 run`` and ``ros2 launch`` rely on: the executables under lib/<package>, the ament index
entry, the installed package.xml, params and launch file; and that an installed executable
starts from the install space (its Python package and its params found there, as after
``source install/setup.bash``) far enough to refuse a bad parameter with one line.
"""

import ast
import os
import runpy
import subprocess
import sys

import pytest

pytestmark = pytest.mark.colcon

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = 'edob_hydraulics'
VENV_BIN = os.path.dirname(sys.executable)
INSTALLED_SHARE_FILES = ('package.xml', 'params/edob_hydraulics.yaml', 'params/schema.yaml',
                         'launch/edob_sim.launch.py')


def setup_nodes():
    """Return the node executables setup.py installs: its NODES and the table's nodes."""
    with open(os.path.join(ROOT, 'setup.py'), encoding='utf-8') as stream:
        tree = ast.parse(stream.read())
    for statement in tree.body:
        if isinstance(statement, ast.Assign) and \
                getattr(statement.targets[0], 'id', None) == 'NODES':
            fixed = ast.literal_eval(statement.value)
            break
    else:
        raise AssertionError('setup.py has no NODES')
    table = runpy.run_path(os.path.join(ROOT, PACKAGE, 'core', 'laws', 'table.py'))
    return sorted(set(fixed) | set(table['nodes']()))


def colcon_env():
    """Return the environment of the colcon calls: the venv's tools first on PATH."""
    env = dict(os.environ)
    env['PATH'] = VENV_BIN + os.pathsep + env.get('PATH', '')
    return env


def colcon(*arguments, cwd):
    """Run the venv's colcon; return the completed process."""
    return subprocess.run([os.path.join(VENV_BIN, 'colcon'), *arguments], cwd=cwd,
                          env=colcon_env(), capture_output=True, text=True, check=False)


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    """Build the package once into a temporary directory; return the install base."""
    base = tmp_path_factory.mktemp('colcon')
    process = colcon('--log-base', str(base / 'log'), 'build', '--base-paths', ROOT,
                     '--build-base', str(base / 'build'), '--install-base',
                     str(base / 'install'), cwd=str(base))
    assert process.returncode == 0, process.stdout + process.stderr
    return base / 'install'


def package_prefix(install):
    """Return the package's install prefix (isolated layout)."""
    return install / PACKAGE


def site_packages(install):
    """Return the install's site-packages directory."""
    lib = package_prefix(install) / 'lib'
    found = sorted(lib.glob('python3*/site-packages'))
    assert found, f'no site-packages under {lib}'
    return found[0]


def install_env(install):
    """
    Return the environment ``source install/setup.bash`` would give, for a fresh process.

    Own ROS_DOMAIN_ID and localhost-only discovery so parallel runs cannot meet.
    """
    env = {key: value for key, value in os.environ.items()
           if key not in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'EDOB_HYDRAULICS_PARAMS_DIR')}
    env['PATH'] = VENV_BIN + os.pathsep + env.get('PATH', '')
    env['PYTHONPATH'] = str(site_packages(install))
    env['AMENT_PREFIX_PATH'] = str(package_prefix(install))
    env['ROS_DOMAIN_ID'] = str(150 + os.getpid() % 50)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


def test_colcon_sees_an_ament_python_package(tmp_path):
    process = colcon('list', '--base-paths', ROOT, cwd=str(tmp_path))
    assert process.returncode == 0, process.stderr
    lines = [line for line in process.stdout.splitlines() if line.split()[:1] == [PACKAGE]]
    assert len(lines) == 1, process.stdout
    assert '(ros.ament_python)' in lines[0]


@pytest.mark.parametrize('executable', setup_nodes())
def test_node_executables_installed(install, executable):
    path = package_prefix(install) / 'lib' / PACKAGE / executable
    assert path.is_file(), path
    assert os.access(path, os.X_OK), f'{path} is not executable'


def test_ament_index_entry(install):
    marker = package_prefix(install) / 'share' / 'ament_index' / 'resource_index' / \
        'packages' / PACKAGE
    assert marker.is_file(), marker


@pytest.mark.parametrize('relative', INSTALLED_SHARE_FILES)
def test_share_files_installed(install, relative):
    installed = package_prefix(install) / 'share' / PACKAGE / relative
    assert installed.is_file(), installed
    with open(os.path.join(ROOT, relative), 'rb') as source:
        assert installed.read_bytes() == source.read(), f'{relative} differs from the source'


def test_install_space_is_what_runs(install):
    """The package and its params resolve to the install space, not the source tree."""
    process = subprocess.run(
        [sys.executable, '-c', 'import edob_hydraulics; from edob_hydraulics.core import config;'
         ' print(edob_hydraulics.__file__); print(config.params_dir())'],
        env=install_env(install), cwd=str(install), capture_output=True, text=True,
        check=False)
    assert process.returncode == 0, process.stderr
    module, params = process.stdout.splitlines()
    assert module.startswith(str(site_packages(install))), module
    assert params == str(package_prefix(install) / 'share' / PACKAGE / 'params'), params


def test_installed_node_rejects_a_bad_parameter(install):
    executable = package_prefix(install) / 'lib' / PACKAGE / 'plant_sim'
    process = subprocess.run(
        [str(executable), '--ros-args', '-p', 'sample_time:=-1.0'], env=install_env(install),
        cwd=str(install), capture_output=True, text=True, timeout=120, check=False)
    output = process.stdout + process.stderr
    assert process.returncode == 2, output
    assert 'Traceback' not in output
    lines = process.stderr.strip().splitlines()
    assert len(lines) == 1, process.stderr
    assert lines[0].startswith('plant_sim: error: ') and 'sample_time' in lines[0]
