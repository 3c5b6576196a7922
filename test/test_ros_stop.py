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
Clean start and stop: every executable ends with exit code 0 and no traceback on a signal.

Each node runs from the session's colcon install space as a user runs it: directly, and
through ``ros2 run`` where the command line is installed, each in a session of its own.
Once it says it is ready, it gets SIGINT (to its process group, as a terminal's Ctrl-C
does, or to the node alone), SIGTERM, or two SIGINTs in a row. It must end by itself with
exit code 0 and print no traceback. plant_sim is stopped while it waits for subscribers
(it never gets any here). How long each took is printed (tools/benchmark_ros.py reports
it); no assertion depends on it. The nodes are ended as a group afterwards whatever
happened.
"""

import os
import signal
import sys
import time

import hanging_node
import pytest
from ros_install import need_ros2, Process, traces

pytestmark = pytest.mark.ros

READY = ': ready ('     # what the runner logs once the nodes spin
EXECUTABLES = ['plant_sim', 'edob_observer', 'cascade_controller', 'pi_controller',
               'bag_recorder', 'edob_container']
SIGNALS = {'sigint_group': (signal.SIGINT, True), 'sigint': (signal.SIGINT, False),
           'sigterm': (signal.SIGTERM, False), 'double_sigint': (signal.SIGINT, True)}


def start(installed, tmp_path, executable, through_ros2, domain):
    """Start ``executable`` from the install space; return the Process once it is ready."""
    arguments = []
    if executable == 'bag_recorder':
        arguments = ['--ros-args', '-p', f'bag.output:={tmp_path / "bag"}']
    command = [installed.executable(executable)] + arguments
    if through_ros2:
        command = [need_ros2(), 'run', 'edob_hydraulics', executable] + arguments
    process = Process(command, installed.env(domain), tmp_path / 'output.log',
                      cwd=tmp_path)
    assert process.wait_for_output(READY, timeout=120), process.output()
    return process


@pytest.mark.parametrize('how', sorted(SIGNALS))
@pytest.mark.parametrize('executable', EXECUTABLES)
def test_a_node_ends_cleanly_on_a_signal(installed, tmp_path, executable, how, ros_domain):
    process = start(installed, tmp_path, executable, False, ros_domain)
    try:
        number, group = SIGNALS[how]
        process.signal(number, group)
        if how == 'double_sigint':
            time.sleep(0.05)   # the second Ctrl-C arrives during the teardown
            process.signal(number, group)
        code, took = process.wait()
        output = process.output()
        print(f'{executable} {how}: exit {code} after {took:.2f} s')
        assert code == 0, output
        assert not traces(output), output
    finally:
        process.kill()
    if executable == 'bag_recorder':
        assert (tmp_path / 'bag' / 'metadata.yaml').is_file()


def test_a_teardown_that_hangs_ends_with_the_stacks_and_exit_code_1(tmp_path, ros_domain):
    """
    Past runner.TEARDOWN_TIMEOUT in destroy_node the process ends by itself, and says where.

    SIGTERM is ignored during the teardown (so that the nodes can close what they hold), so
    without the bound a hang there could only be ended by SIGKILL.
    """
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'hanging_node.py')
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), PYTHONUNBUFFERED='1',
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    process = Process([sys.executable, script], env, tmp_path / 'output.log', cwd=tmp_path)
    try:
        assert process.wait_for_output(READY, timeout=120), process.output()
        process.signal(signal.SIGINT)
        code, took = process.wait()
        output = process.output()
        print(f'hanging teardown: exit {code} after {took:.2f} s')
        assert code == 1, output
        assert f'[hanging_node] {hanging_node.LAST_WORDS}' in output   # said before the hang
        assert 'Timeout' in output and 'in destroy_node' in output, output   # faulthandler
    finally:
        process.kill()


@pytest.mark.parametrize('how', ['sigint_group', 'sigterm'])
def test_a_busy_lockstep_loop_ends_on_a_signal(installed, tmp_path, how, ros_domain):
    """
    A composed lockstep loop never idles (the defect: it ignored SIGTERM for minutes).

    edob_container runs pi_controller against plant_sim in lockstep until stopped, so its
    executor always has a callback to run when the signal comes.
    """
    command = [installed.executable('edob_container'), '--controller', 'pi', '--ros-args',
               '-p', 'run_duration:=0.0', '-p', 'start_subscribers:=1',
               '-p', 'start_delay:=0.0']
    process = Process(command, installed.env(ros_domain),
                      tmp_path / 'output.log', cwd=tmp_path)
    try:
        assert process.wait_for_output('sample 0 sent, the loop runs', timeout=120), \
            process.output()
        time.sleep(0.5)   # well into the loop
        number, group = SIGNALS[how]
        process.signal(number, group)
        code, took = process.wait()
        output = process.output()
        print(f'busy edob_container {how}: exit {code} after {took:.2f} s')
        assert code == 0, output
        assert not traces(output), output
    finally:
        process.kill()


@pytest.mark.parametrize('executable', ['plant_sim', 'cascade_controller', 'edob_container'])
def test_ros2_run_ends_cleanly_on_ctrl_c(installed, tmp_path, executable, ros_domain):
    """``ros2 run`` passes no signal on: a terminal's Ctrl-C reaches the node as a group."""
    process = start(installed, tmp_path, executable, True, ros_domain)
    try:
        process.signal(signal.SIGINT, group=True)
        code, took = process.wait()
        output = process.output()
        print(f'ros2 run {executable}: exit {code} after {took:.2f} s')
        assert code == 0, output
        assert not traces(output), output
    finally:
        process.kill()
