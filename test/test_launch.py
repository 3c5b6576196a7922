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
The launch file for real: the loop comes up, runs, is tuned while it runs, and stops cleanly.

With launch_pytest, launch/edob_sim.launch.py of the session's colcon install starts
plant_sim, edob_observer, cascade_controller and bag_recorder (lockstep, recording). The
test waits for the measurement and the valve commands to flow, sets a gain with the real
``ros2 param set`` while the loop runs and reads it back with ``ros2 param get``, and once
launch has shut the nodes down (SIGINT to each, as Ctrl-C does) checks that every node
ended with exit code 0 and printed no traceback, and that the bag it recorded is
complete. A second test runs ``ros2 launch`` itself in a terminal's place: Ctrl-C (SIGINT
to launch and its nodes, one process group) ends launch and every node cleanly. Skips
where launch_pytest or the ros2 command line is missing (a Jazzy install has them).
"""

import os
import signal

import pytest
from ros_install import import_tool, need_ros2, Process, ros2_cli, traces
from std_msgs.msg import Float64MultiArray

launch_pytest = import_tool('launch_pytest')
launch = import_tool('launch')
actions = import_tool('launch.actions')
handlers = import_tool('launch.event_handlers')
sources = import_tool('launch.launch_description_sources')
testing_ros = import_tool('launch_testing_ros')
ROS2 = need_ros2()

pytestmark = pytest.mark.ros

NODES = ('plant_sim', 'edob_observer', 'cascade_controller', 'bag_recorder')
EXITS = {}     # process name -> exit code
OUTPUT = {}    # process name -> text


def _exited(event, context):
    EXITS[event.process_name] = event.returncode


def _wrote(event):
    OUTPUT[event.process_name] = OUTPUT.get(event.process_name, '') + event.text.decode(
        errors='replace')


@pytest.fixture(scope='module')
def environment(installed, ros_domain):
    """Run this module on the install space's environment, on its leased domain."""
    saved = dict(os.environ)
    wanted = installed.env(ros_domain)
    os.environ.clear()
    os.environ.update(wanted)
    yield os.environ
    os.environ.clear()
    os.environ.update(saved)


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """Return where the launched recorder writes its bag."""
    return tmp_path_factory.mktemp('launch') / 'bag'


@launch_pytest.fixture(scope='module')
def loop(environment, installed, bag):
    """Return the launch description: the package's launch file, recording, lockstep."""
    path = installed.prefix / 'share' / 'edob_hydraulics' / 'launch' / 'edob_sim.launch.py'
    return launch.LaunchDescription([
        actions.RegisterEventHandler(handlers.OnProcessExit(on_exit=_exited)),
        actions.RegisterEventHandler(handlers.OnProcessIO(on_stdout=_wrote, on_stderr=_wrote)),
        actions.IncludeLaunchDescription(
            sources.PythonLaunchDescriptionSource(str(path)),
            launch_arguments={'record': 'true', 'bag': str(bag)}.items()),
        launch_pytest.actions.ReadyToTest(),
    ])


def ros2_param(*arguments):
    """Run ``ros2 param`` without the daemon (again while it has not found the node)."""
    return ros2_cli('param', *arguments)


@pytest.mark.launch(fixture=loop)
def test_the_loop_runs_and_a_gain_is_set_while_it_runs():
    topics = [('/cylinder/measurement', Float64MultiArray),
              ('/valve_controller/commands', Float64MultiArray)]
    with testing_ros.WaitForTopics(topics, timeout=120.0) as waiting:
        assert waiting.received_messages('/valve_controller/commands')
    result = ros2_param('set', '--no-daemon', '--spin-time', '5', '/cascade_controller',
                        'controller.c3', '200.0')
    assert 'Set parameter successful' in result.stdout, result.stdout + result.stderr
    result = ros2_param('get', '--no-daemon', '--spin-time', '5', '/cascade_controller',
                        'controller.c3')
    assert 'Double value is: 200.0' in result.stdout, result.stdout + result.stderr
    refused = ros2_param('set', '--no-daemon', '--spin-time', '5', '/cascade_controller',
                         'controller.c3', '-1.0')
    assert 'Setting parameter failed' in refused.stdout + refused.stderr, refused.stderr
    commands = [('/valve_controller/commands', Float64MultiArray)]
    with testing_ros.WaitForTopics(commands, timeout=60.0) as waiting:   # the loop goes on
        assert waiting.received_messages('/valve_controller/commands')


@pytest.mark.launch(fixture=loop, shutdown=True)
def test_every_node_ends_cleanly(bag):
    started = {name.rsplit('-', 1)[0]: name for name in EXITS}
    assert set(NODES) <= set(started), EXITS
    for name, code in EXITS.items():
        assert code == 0, f'{name} exited with {code}: {OUTPUT.get(name, "")[-2000:]}'
        assert not traces(OUTPUT.get(name, '')), OUTPUT[name]
    assert 'parameters applied: controller.c3=200.0' in OUTPUT[started['cascade_controller']]
    assert (bag / 'metadata.yaml').is_file()


def test_ros2_launch_ends_cleanly_on_ctrl_c(installed, tmp_path, lease_domain):
    launch = Process([ROS2, 'launch', 'edob_hydraulics', 'edob_sim.launch.py',
                      'controller:=pi'], installed.env(lease_domain()), tmp_path / 'launch.log')
    try:
        assert launch.wait_for_output('[pi_controller]: ready (', timeout=120), launch.output()
        assert launch.wait_for_output('[plant_sim]: ready (', timeout=120), launch.output()
        # Ctrl-C in a terminal: SIGINT to the foreground process group, launch and its nodes.
        # (SIGINT to launch alone is sometimes not acted on at all: ros2/launch#495.)
        launch.signal(signal.SIGINT, group=True)
        code, took = launch.wait()
        output = launch.output()
        print(f'ros2 launch: exit {code} after {took:.2f} s')
        assert code == 0, output
        assert not traces(output), output
        for node in ('plant_sim', 'pi_controller'):
            assert any(f'[{node}-' in line and 'process has finished cleanly' in line
                       for line in output.splitlines()), output
        assert 'edob_observer' not in output   # pi runs without the observer
    finally:
        launch.kill()
