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
Params files as a user gets them wrong: each node process ends with one line and exit code 2.

An unknown or misspelt key in a section that applies to the node (or in ``/**``) is refused,
naming the file and the key, never the file's contents; so are a missing, unreadable,
non-YAML or malformed file and what rcl refuses in rclpy.init. A file that also holds other
nodes' sections (other packages' too) and ROS's own parameters still starts the node.

Each node runs in its own process and session on the module's leased ROS_DOMAIN_ID, with
localhost-only discovery; its process group is killed at the end whatever happens. The
refusals come before or in rclpy.init, but a node that failed to refuse would start: so the
module is marked ``ros``.
"""

import os
import signal
import subprocess
import sys
import threading

from edob_hydraulics.core import config
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.ros_any_worker]   # refusals: nothing timed

TIMEOUT = 60.0   # [s] generous: only so that a node that does not exit cannot hang the suite
MAINS = {
    'plant_sim': 'from edob_hydraulics.nodes.plant_sim import main',
    'cascade_controller': 'from edob_hydraulics.nodes.controller import '
                          'main_cascade_controller as main',
    'bag_recorder': 'from edob_hydraulics.nodes.bag_recorder import main',
    'edob_container': 'from edob_hydraulics.nodes.container import main',
}
SECRET = 'S3CRET-VALUE-0815'


@pytest.fixture(autouse=True, scope='module')
def _domain(ros_domain):
    """Lease the module's domain; environment() gives it to every node."""
    DOMAIN.append(ros_domain)
    yield
    DOMAIN.clear()


DOMAIN = []   # the module's leased ROS_DOMAIN_ID while its tests run


def environment():
    """Return the nodes' environment: the leased domain, localhost only, no security asked."""
    env = {name: value for name, value in os.environ.items()
           if not name.startswith('ROS_SECURITY')}
    env['ROS_DOMAIN_ID'] = str(DOMAIN[0])
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


def command(executable, *arguments):
    """Return the command line that runs ``executable``'s main with ``arguments``."""
    return [sys.executable, '-c', f'import sys; {MAINS[executable]}; sys.exit(main())',
            *arguments]


def kill_group(process):
    """Kill the process group of ``process`` if any of it is left."""
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    process.wait(TIMEOUT)


def run_node(executable, *arguments):
    """Run a node until it exits; return ``(exit code, stdout, stderr)``."""
    process = subprocess.Popen(command(executable, *arguments), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=environment(),
                               start_new_session=True)
    try:
        stdout, stderr = process.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        kill_group(process)
        stdout, stderr = process.communicate()
        pytest.fail(f'{executable} still ran after {TIMEOUT:g} s (it should have refused its '
                    f'arguments); its stderr:\n{stderr[-2000:]}')
    finally:
        kill_group(process)
    return process.returncode, stdout, stderr


def assert_one_line(executable, code, stdout, stderr, *culprits):
    """Assert exit code 2 and one error line naming each of ``culprits``; return the line."""
    assert code == 2, stderr
    assert 'Traceback' not in stderr + stdout
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f'{executable}: error: '), lines[0]
    for culprit in culprits:
        assert culprit in lines[0]
    assert SECRET not in stderr + stdout
    return lines[0]


def write(tmp_path, text, name='params.yaml'):
    """Write a params file; return its path."""
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


def section(name, *lines):
    """Return a params-file section ``name`` with ``lines`` under ros__parameters."""
    return f'{name}:\n  ros__parameters:\n' + ''.join(f'    {line}\n' for line in lines)


def test_unknown_key_in_the_controllers_section_is_refused(tmp_path):
    path = write(tmp_path, section('cascade_controller', 'controller: {kk: 1.0}',
                                   f'# {SECRET}'))
    line = assert_one_line('cascade_controller',
                           *run_node('cascade_controller', '--ros-args', '--params-file', path),
                           path, "'controller.kk'")
    assert "'cascade_controller'" in line


def test_misspelt_shared_key_is_refused(tmp_path):
    path = write(tmp_path, section('/**', 'sample_tme: 0.001', f'# {SECRET}'))
    assert_one_line('plant_sim', *run_node('plant_sim', '--ros-args', '--params-file', path),
                    path, "'sample_tme'", "'/**'", "did you mean 'sample_time'")


def test_unknown_key_in_a_second_file_is_refused(tmp_path):
    """The package's own file first, as ros2 run and edob-run pass it, then the user's."""
    path = write(tmp_path, section('plant_sim', 'load:', '  coulomb_frction: 2500.0'))
    assert_one_line('plant_sim', *run_node(
        'plant_sim', '--ros-args', '--params-file', config.default_params_file(),
        '--params-file', path), path, "'load.coulomb_frction'",
        "did you mean 'load.coulomb_friction'")


def test_unknown_parameter_rule_is_refused():
    assert_one_line('plant_sim', *run_node('plant_sim', '--ros-args', '-p', 'plant_sim:kk:=1.0'),
                    "'kk'", '-p plant_sim:kk')


def test_the_recorders_unknown_key_is_refused(tmp_path):
    path = write(tmp_path, section('bag_recorder', 'bag:', '  outptu: x'))
    assert_one_line('bag_recorder',
                    *run_node('bag_recorder', '--ros-args', '--params-file', path),
                    path, "'bag.outptu'")


def test_the_composed_process_checks_every_node(tmp_path):
    path = write(tmp_path, section('bag_recorder', 'bag:', '  outptu: x'))
    assert_one_line('edob_container', *run_node(
        'edob_container', '--controller', 'pi', '--recorder', '--ros-args', '--params-file',
        path), path, "'bag.outptu'", '/bag_recorder')


def test_the_direct_loop_refuses_lockstep_and_an_unknown_loop_in_one_line():
    assert_one_line('edob_container', *run_node(
        'edob_container', '--controller', 'pi', '--loop', 'direct'),
        'clock_mode: lockstep', '--loop direct')
    assert_one_line('edob_container', *run_node(
        'edob_container', '--loop', 'fast'), "--loop: invalid choice: 'fast'")


BAD_FILES = {
    'not_yaml': (lambda tmp: write(tmp, f'/**:\n  ros__parameters:\n    a: [{SECRET}\n'),
                 'not valid YAML'),
    'not_a_mapping': (lambda tmp: write(tmp, f'- {SECRET}\n'), 'expected node sections'),
    'binary': (lambda tmp: binary(tmp), 'not valid YAML'),
    'missing': (lambda tmp: str(tmp / 'absent.yaml'), 'No such file or directory'),
    'directory': (lambda tmp: str(tmp), 'is a directory'),
    'device': (lambda tmp: os.devnull, 'not a regular file'),
    'no_ros_parameters': (lambda tmp: write(tmp, f'plant_sim:\n  parameters:\n    {SECRET}: 1\n'),
                          'must hold ros__parameters'),
}


def binary(tmp_path):
    """Write a file that is not text; return its path."""
    path = tmp_path / 'binary.yaml'
    path.write_bytes(b'\xff\xfe\x00\x81' * 64)
    return str(path)


@pytest.mark.parametrize('case', sorted(BAD_FILES))
def test_a_bad_file_is_one_line_and_exit_2(tmp_path, case):
    make, culprit = BAD_FILES[case]
    path = make(tmp_path)
    assert_one_line('plant_sim', *run_node('plant_sim', '--ros-args', '--params-file', path),
                    path, culprit)


def test_an_unreadable_file_is_one_line_and_exit_2(tmp_path):
    path = write(tmp_path, section('plant_sim', 'run_duration: 1.0'))
    os.chmod(path, 0)
    try:
        try:
            open(path, encoding='utf-8').close()
        except OSError:
            pass
        else:
            pytest.skip('this user reads a file of mode 000 (root); the directory case of '
                        'test_a_bad_file_is_one_line_and_exit_2 stands for it')
        assert_one_line('plant_sim', *run_node('plant_sim', '--ros-args', '--params-file',
                                               path), path, 'Permission denied')
    finally:
        os.chmod(path, 0o600)


@pytest.mark.parametrize('arguments, culprit', [
    (['-r', '__ns:=relative'], "'-r __ns:=relative'"),   # refused by rcl in rclpy.init
    (['--no-such-ros-flag'], '--no-such-ros-flag'),        # refused by rclpy
    (['-p', 'sample_time'], 'sample_time'),                # refused before rclpy.init
])
def test_what_rcl_refuses_is_one_line_and_exit_2(arguments, culprit):
    code, stdout, stderr = run_node('plant_sim', '--ros-args', *arguments)
    assert_one_line('plant_sim', code, stdout, stderr, culprit)
    assert '[ERROR]' not in stderr


def test_other_nodes_sections_and_ros_parameters_start_the_node(tmp_path):
    """A shared file: other packages' nodes, other package nodes, ROS's own parameters."""
    path = write(tmp_path, section('teleop_twist_joy', 'axis_linear: 1')
                 + section('cascade_controller', 'controller:', '  c3: 200.0')
                 + section('/**', 'use_sim_time: false', 'observer:', '  k11: 100.0')
                 + section('plant_sim', 'run_duration: 0.0',
                           'start_type_description_service: true'))
    process = subprocess.Popen(
        command('plant_sim', '--ros-args', '--params-file', config.default_params_file(),
                '--params-file', path),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=environment(),
        start_new_session=True)
    ready = threading.Event()
    lines = []

    def read():
        for line in process.stderr:
            lines.append(line)
            if 'ready (' in line:
                ready.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert ready.wait(TIMEOUT), ''.join(lines)
        os.killpg(process.pid, signal.SIGINT)
        assert process.wait(TIMEOUT) == 0, ''.join(lines)
    finally:
        kill_group(process)
        reader.join(TIMEOUT)
    assert not any('error' in line for line in lines), ''.join(lines)
