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

"""The start-up checks of a node's command line, before rclpy.init (nodes/startup.py)."""

import functools
import os

from edob_hydraulics.core import config
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.nodes import startup
import pytest

PROGRAM = 'plant_sim'


@pytest.fixture(scope='module')
def schema():
    """Return the package schema."""
    return config.load_schema()


def write(tmp_path, text, name='params.yaml'):
    """Write a params file; return its path."""
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


def section(name, *lines):
    """Return a params-file section ``name`` with ``lines`` under ros__parameters."""
    return f'{name}:\n  ros__parameters:\n' + ''.join(f'    {line}\n' for line in lines)


def check(node_names, *ros_args, schema=None):
    """Run the parameter checks of ``node_names`` on ``--ros-args ros_args``."""
    arguments = startup.ros_arguments([PROGRAM, '--ros-args', *ros_args])
    startup.check_parameters(node_names, arguments, schema)
    return arguments


# -- the command line ------------------------------------------------------------------------

def test_ros_arguments_are_read_as_rcl_reads_them():
    arguments = startup.ros_arguments([
        PROGRAM, '--controller', 'pi', '--params-file', 'not_ros.yaml', '--ros-args',
        '--params-file', 'a.yaml', '-p', 'sample_time:=0.001', '--param',
        'plant_sim:run_duration:=1.0', '-r', '__node:=plant_b', '--remap',
        'rostopic://chatter:=other', '--log-level', 'warn', '--enable-rosout-logs', '--',
        '--params-file', 'user.yaml', '--ros-args', '--params-file', 'b.yaml', '-e', '/edob',
        '--log-file-name', '-p'])
    assert arguments.params_files == ('a.yaml', 'b.yaml')   # not read by rcl: absent here
    assert arguments.parameters == (startup.Rule(None, 'sample_time', '0.001'),
                                    startup.Rule('plant_sim', 'run_duration', '1.0'))
    assert arguments.remaps == (startup.Rule(None, '__node', 'plant_b'),
                                startup.Rule(None, 'rostopic://chatter', 'other'))


def test_no_ros_arguments():
    assert startup.ros_arguments([PROGRAM, '--params-file', 'x.yaml']) == startup.RosArguments()


def test_without_ros_arguments():
    assert startup.without_ros_arguments([
        PROGRAM, '--loop', 'direct', '--ros-args', '-p', 'a:=1', '--', '--recorder',
        '--ros-args', '--params-file', 'absent.yaml']) == [PROGRAM, '--loop', 'direct',
                                                           '--recorder']


@pytest.mark.parametrize('ros_args, culprit', [
    (['--params-file'], '--params-file'),
    (['-p'], '-p'),
    (['-p', 'sample_time'], "'-p sample_time'"),
    (['-p', ':=1.0'], "'-p :=1.0'"),
    (['-p', '/plant_sim:x:=1'], '/plant_sim:x'),
    (['-r', 'bad'], "'-r bad'"),
    (['-r', '__ns:=relative'], "'-r __ns:=relative'"),
    (['--no-such-ros-flag'], "unknown ROS arguments: ['--no-such-ros-flag']"),
])
def test_what_rcl_refuses_is_one_line(ros_args, culprit):
    with pytest.raises(startup.StartupError) as error:
        startup.ros_arguments([PROGRAM, '--ros-args', *ros_args])
    assert culprit in str(error.value)
    assert '\n' not in str(error.value) and '.c:' not in str(error.value)


def test_a_params_file_is_ours_to_refuse_not_rcls(tmp_path, schema):
    """The value after --params-file is the file, as for rcl; read here, never by rcl first."""
    with pytest.raises(ParameterError, match='^cannot read --: No such file'):
        check(['plant_sim'], '--params-file', '--', schema=schema)
    fifo = tmp_path / 'fifo.yaml'
    os.mkfifo(fifo)   # rcl would wait on it for ever
    with pytest.raises(ParameterError, match='not a regular file'):
        startup.check(['plant_sim'], [PROGRAM, '--ros-args', '--params-file', str(fifo)],
                      environ={}, schema=schema)


@pytest.mark.parametrize('remaps, fqn', [
    ([], '/plant_sim'),
    (['__node:=plant_b'], '/plant_b'),
    (['__name:=plant_b'], '/plant_b'),
    (['__node:=first', '__node:=second'], '/first'),
    (['plant_sim:__node:=mine', '__node:=every'], '/mine'),
    (['other:__node:=theirs'], '/plant_sim'),
    (['__ns:=/rig'], '/rig/plant_sim'),
    (['__ns:=/rig/left/', '__node:=p'], '/rig/left/p'),
    (['plant_sim:__ns:=/mine', '__ns:=/every'], '/mine/plant_sim'),
])
def test_node_fqn_follows_the_remaps(remaps, fqn):
    arguments = startup.ros_arguments(
        [PROGRAM, '--ros-args'] + [item for rule in remaps for item in ('-r', rule)])
    assert startup.node_fqn('plant_sim', arguments) == fqn


# -- which sections apply ----------------------------------------------------------------------

@pytest.mark.parametrize('section_name, fqn, applies', [
    ('/**', '/plant_sim', True),
    ('/**', '/rig/left/plant_sim', True),
    ('/*', '/plant_sim', True),
    ('/*', '/rig/plant_sim', False),
    ('plant_sim', '/plant_sim', True),
    ('/plant_sim', '/plant_sim', True),
    ('plant_sim', '/rig/plant_sim', False),
    ('/**/plant_sim', '/plant_sim', True),
    ('/**/plant_sim', '/rig/left/plant_sim', True),
    ('/*/plant_sim', '/plant_sim', False),
    ('/*/plant_sim', '/rig/plant_sim', True),
    ('rig/plant_sim', '/rig/plant_sim', True),
    ('/rig/**', '/rig/left/plant_sim', True),
    ('/rig/**', '/plant_sim', False),
    ('plant_sim', '/plant_sim_b', False),
    ('plant.sim', '/plantXsim', False),
])
def test_sections_apply_as_in_rcl(section_name, fqn, applies):
    assert startup.section_applies(section_name, fqn) is applies


@pytest.mark.parametrize('section_name, every', [
    ('/**', True), ('/*', True), ('/rig/**', True), ('plant_sim', False),
    ('/**/cascade_controller', False), ('/rig/plant_sim', False)])
def test_sections_for_every_node(section_name, every):
    assert startup.for_every_node(section_name) is every


# -- unknown keys ----------------------------------------------------------------------------

def test_the_package_params_file_passes(schema):
    nodes = ('plant_sim', 'edob_observer', 'cascade_controller', 'bag_recorder')
    check(nodes, '--params-file', config.default_params_file(), schema=schema)


def test_unknown_key_in_the_nodes_section_is_refused(tmp_path, schema):
    path = write(tmp_path, section('cascade_controller', 'controller: {kk: 1.0}'))
    with pytest.raises(ParameterError) as error:
        check(['cascade_controller'], '--params-file', path, schema=schema)
    message = str(error.value)
    assert path in message and "'controller.kk'" in message
    assert "'cascade_controller'" in message and '/cascade_controller' in message
    assert '1.0' not in message  # the key, never the value (the file's contents)


def test_misspelt_key_gets_the_closest_name(tmp_path, schema):
    path = write(tmp_path, section('plant_sim', 'load:', '  coulomb_frction: 2500.0'))
    with pytest.raises(ParameterError, match="did you mean 'load.coulomb_friction'"):
        check(['plant_sim'], '--params-file', path, schema=schema)


def test_misspelt_shared_key_is_refused(tmp_path, schema):
    path = write(tmp_path, section('/**', 'sample_tme: 0.001'))
    with pytest.raises(ParameterError) as error:
        check(['plant_sim'], '--params-file', path, schema=schema)
    assert "'sample_tme'" in str(error.value) and "'/**'" in str(error.value)
    assert "did you mean 'sample_time'" in str(error.value)


def test_a_shared_key_of_another_package_node_is_fine(tmp_path, schema):
    """/** is shared by every node: a key of the observer in it does not stop the plant."""
    path = write(tmp_path, section('/**', 'observer:', '  k11: 1.0', 'bag:', '  output: x'))
    check(['plant_sim'], '--params-file', path, schema=schema)


def test_a_key_of_another_node_in_this_nodes_section_is_refused(tmp_path, schema):
    path = write(tmp_path, section('plant_sim', 'controller:', '  c3: 200.0'))
    with pytest.raises(ParameterError, match='controller.c3'):
        check(['plant_sim'], '--params-file', path, schema=schema)


def test_ros_parameters_are_known(tmp_path, schema):
    path = write(tmp_path, section('plant_sim', 'use_sim_time: false',
                                   'start_type_description_service: false',
                                   'qos_overrides:', '  /clock:', '    publisher:',
                                   '      depth: 5')
                 + section('/**', 'use_sim_time: false'))
    check(['plant_sim'], '--params-file', path, '-p', 'use_sim_time:=false', schema=schema)


def test_sections_of_other_nodes_are_left_alone(tmp_path, schema):
    path = write(tmp_path, section('cascade_controller', 'controller: {kk: 1.0}')
                 + section('teleop_twist_joy', 'axis_linear: 1', 'enable_button: 5')
                 + section('/other_ns/**', 'anything: 1')
                 + 'nav2:\n  planner_server:\n    ros__parameters:\n      expected: 1\n')
    check(['plant_sim'], '--params-file', path, schema=schema)


@pytest.mark.parametrize('section_name, remaps, refused', [
    ('/**/cascade_controller', [], True),
    ('/**/cascade_controller', ['-r', '__ns:=/rig'], True),
    ('/cascade_controller', [], True),
    ('/cascade_controller', ['-r', '__ns:=/rig'], False),
    ('rig/cascade_controller', ['-r', '__ns:=/rig'], True),
    ('rig/cascade_controller', [], False),
    ('/*/cascade_controller', ['-r', '__ns:=/rig'], True),
])
def test_wildcard_and_namespaced_sections_are_checked(tmp_path, schema, section_name, remaps,
                                                      refused):
    path = write(tmp_path, section(section_name, 'controller: {kk: 1.0}'))
    if refused:
        with pytest.raises(ParameterError, match='controller.kk'):
            check(['cascade_controller'], '--params-file', path, *remaps, schema=schema)
    else:
        check(['cascade_controller'], '--params-file', path, *remaps, schema=schema)


def test_wildcard_namespace_sections_are_shared(tmp_path, schema):
    path = write(tmp_path, section('/*', 'controller: {c3: 200.0}'))
    check(['plant_sim'], '--params-file', path, schema=schema)  # a package parameter
    path = write(tmp_path, section('/*', 'controller: {kk: 1.0}'), name='bad.yaml')
    with pytest.raises(ParameterError, match='not a parameter of any edob_hydraulics node'):
        check(['plant_sim'], '--params-file', path, schema=schema)


def test_the_remapped_name_decides(tmp_path, schema):
    path = write(tmp_path, section('plant_b', 'kk: 1.0'))
    check(['plant_sim'], '--params-file', path, schema=schema)
    with pytest.raises(ParameterError, match='node /plant_b has no such parameter'):
        check(['plant_sim'], '--params-file', path, '-r', '__node:=plant_b', schema=schema)
    path = write(tmp_path, section('plant_sim', 'kk: 1.0'), name='own.yaml')
    check(['plant_sim'], '--params-file', path, '-r', '__node:=plant_b', schema=schema)


def test_every_node_of_a_composed_process_is_checked(tmp_path, schema):
    path = write(tmp_path, section('bag_recorder', 'bag:', '  outptu: x'))
    nodes = ['plant_sim', 'edob_observer', 'cascade_controller']
    check(nodes, '--params-file', path, schema=schema)
    with pytest.raises(ParameterError, match="'bag.outptu'.*did you mean 'bag.output'"):
        check(nodes + ['bag_recorder'], '--params-file', path, schema=schema)


@pytest.mark.parametrize('rule, refused', [
    ('sample_time:=0.001', False), ('sample_tme:=0.001', True),
    ('run_duration:=1.0', False),       # a key of plant_sim, given to every node: fine
    ('plant_sim:run_duration:=1.0', False), ('plant_sim:runduration:=1.0', True),
    ('cascade_controller:kk:=1.0', False),  # another node's rule
    ('plant_sim:controller.c3:=200.0', True),
])
def test_parameter_rules_are_checked(schema, rule, refused):
    if refused:
        with pytest.raises(ParameterError) as error:
            check(['plant_sim'], '-p', rule, schema=schema)
        assert '-p ' in str(error.value)
    else:
        check(['plant_sim'], '-p', rule, schema=schema)


def test_the_files_are_checked_in_order(tmp_path, schema):
    good = write(tmp_path, section('plant_sim', 'run_duration: 1.0'), name='good.yaml')
    bad = write(tmp_path, section('plant_sim', 'run_duratoin: 1.0'), name='bad.yaml')
    with pytest.raises(ParameterError) as error:
        check(['plant_sim'], '--params-file', good, '--params-file', bad, schema=schema)
    assert bad in str(error.value) and good not in str(error.value)


# -- files that cannot be read -----------------------------------------------------------------

SECRET = 'S3CRET-TOKEN-4711'


@pytest.mark.parametrize('text, culprit', [
    (f'/**:\n  ros__parameters:\n    a: [{SECRET}\n', 'not valid YAML'),
    (f'{SECRET}: {SECRET}: x\n', 'not valid YAML'),
    (f'{SECRET}\n', 'expected node sections'),
    (f'- {SECRET}\n', 'expected node sections'),
    (f'plant_sim:\n  ros__parameters:\n    a: 1\n  {SECRET}: 1\n', 'only ros__parameters'),
    (f'plant_sim: {SECRET}\n', 'must hold ros__parameters'),
    (f'plant_sim:\n  ros__parameters: {SECRET}\n', 'mapping of parameter names'),
])
def test_a_malformed_file_is_one_line_without_its_contents(tmp_path, schema, text, culprit):
    path = write(tmp_path, text)
    with pytest.raises(ParameterError) as error:
        check(['plant_sim'], '--params-file', path, schema=schema)
    message = str(error.value)
    assert path in message and culprit in message
    assert SECRET not in message and '\n' not in message


def test_a_binary_file_is_not_yaml(tmp_path, schema):
    path = tmp_path / 'binary.yaml'
    path.write_bytes(b'\xff\xfe\x00\x81' * 64)
    with pytest.raises(ParameterError, match='not valid YAML'):
        check(['plant_sim'], '--params-file', str(path), schema=schema)


def test_an_empty_file_holds_no_parameters(tmp_path, schema):
    check(['plant_sim'], '--params-file', write(tmp_path, '# nothing\n'), schema=schema)


@pytest.mark.parametrize('name, culprit', [
    ('absent.yaml', 'No such file or directory'),
    ('.', 'is a directory'),
    (os.devnull, 'not a regular file'),
])
def test_a_file_that_cannot_be_read_is_refused(tmp_path, schema, name, culprit):
    path = os.path.join(str(tmp_path), name)
    with pytest.raises(ParameterError) as error:
        check(['plant_sim'], '--params-file', path, schema=schema)
    assert path in str(error.value) and culprit in str(error.value)


def test_an_unreadable_file_is_refused(tmp_path, schema):
    path = write(tmp_path, section('plant_sim', 'run_duration: 1.0'))
    os.chmod(path, 0)
    try:
        try:
            open(path, encoding='utf-8').close()
        except OSError:
            pass
        else:
            pytest.skip('this user reads a file of mode 000 (root): see the directory case')
        with pytest.raises(ParameterError, match='Permission denied'):
            check(['plant_sim'], '--params-file', path, schema=schema)
    finally:
        os.chmod(path, 0o600)


def test_a_file_refused_by_the_system_is_refused(tmp_path, schema, monkeypatch):
    """As for mode 000 without root: the system's refusal, in one line naming the file."""
    path = write(tmp_path, section('plant_sim', 'run_duration: 1.0'))
    real_open = open

    def refusing_open(name, *args, **kwargs):
        if str(name) == path:
            raise PermissionError(13, 'Permission denied', name)
        return real_open(name, *args, **kwargs)

    monkeypatch.setattr('builtins.open', refusing_open)
    with pytest.raises(ParameterError) as error:
        check(['plant_sim'], '--params-file', path, schema=schema)
    assert str(error.value) == f'cannot read {path}: Permission denied'


def test_a_file_too_large_is_refused(tmp_path, schema, monkeypatch):
    monkeypatch.setattr(config, 'MAX_PARAMS_FILE_SIZE', 16)
    path = write(tmp_path, section('plant_sim', 'run_duration: 1.0'))
    with pytest.raises(ParameterError, match='larger than'):
        check(['plant_sim'], '--params-file', path, schema=schema)


def test_nested_namespaces_are_sections(tmp_path):
    path = write(tmp_path, 'rig:\n  left:\n    plant_sim:\n      ros__parameters:\n'
                           '        load: {solenoid_on: true}\n' + section('/**', 'a: 1'))
    assert config.read_params_file(path) == {'rig/left/plant_sim': {'load.solenoid_on': True},
                                             '/**': {'a': 1}}


# -- security ------------------------------------------------------------------------------------

ENFORCE = {'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce'}


@pytest.mark.parametrize('environ, requested', [
    ({}, (False, False)),
    ({'ROS_SECURITY_ENABLE': 'true'}, (True, False)),
    ({'ROS_SECURITY_ENABLE': 'True', 'ROS_SECURITY_STRATEGY': 'Enforce'}, (False, False)),
    (ENFORCE, (True, True)),
    ({'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Permissive'}, (True, False)),
])
def test_security_is_requested_as_rcl_reads_it(environ, requested):
    assert startup.security_requested(environ) == requested


def test_enforce_without_a_keystore_is_refused(tmp_path):
    for keystore, culprit in ((None, 'ROS_SECURITY_KEYSTORE is not set'),
                              (str(tmp_path / 'none'), 'is not a directory')):
        environ = dict(ENFORCE, **({'ROS_SECURITY_KEYSTORE': keystore} if keystore else {}))
        with pytest.raises(startup.StartupError) as error:
            startup.check_security(environ)
        message = str(error.value)
        assert 'security was requested' in message and 'unavailable' in message
        assert culprit in message


def test_a_keystore_directory_is_left_to_rcl(tmp_path):
    startup.check_security(dict(ENFORCE, ROS_SECURITY_KEYSTORE=str(tmp_path)))
    startup.check_security({'ROS_SECURITY_ENABLE': 'true'})  # Permissive: rcl decides


def test_security_unavailable_line():
    line = startup.security_unavailable(dict(ENFORCE, ROS_SECURITY_KEYSTORE='/ks'), 'no DDS')
    assert line == ('ROS 2 security was requested (ROS_SECURITY_ENABLE=true, '
                    'ROS_SECURITY_STRATEGY=Enforce, ROS_SECURITY_KEYSTORE=/ks) but is '
                    'unavailable: no DDS; the node does not start without it')


def test_rcl_reason_is_one_line_without_source_locations():
    error = RuntimeError("error creating node: This Fast DDS version doesn't have the security "
                         'libraries\nPlease compile Fast DDS using the -DSECURITY=ON CMake '
                         'option, at /project/src/participant.cpp:364, at '
                         '/project/src/rcl/node.c:252')
    assert startup.rcl_reason(error) == (
        "error creating node: This Fast DDS version doesn't have the security libraries "
        'Please compile Fast DDS using the -DSECURITY=ON CMake option')


def test_check_runs_everything(tmp_path, schema):
    path = write(tmp_path, section('plant_sim', 'run_duration: 1.0'))
    arguments = startup.check(['plant_sim'], [PROGRAM, '--ros-args', '--params-file', path],
                              environ={}, schema=schema)
    assert arguments.params_files == (path,)
    with pytest.raises(startup.StartupError):
        startup.check(['plant_sim'], [PROGRAM], environ=ENFORCE, schema=schema)


# -- the node names of runner.main_for -------------------------------------------------------

def test_node_names_of_the_factories():
    from edob_hydraulics.nodes import container, runner
    from edob_hydraulics.nodes.bag_recorder import BagRecorder
    from edob_hydraulics.nodes.controller import ControllerNode
    from edob_hydraulics.nodes.plant_sim import PlantSim
    assert runner.node_name_of(PlantSim) == 'plant_sim'
    assert runner.node_name_of(functools.partial(ControllerNode, 'pi_controller')) == \
        'pi_controller'
    assert runner.node_name_of(functools.partial(BagRecorder, parameter_overrides=[])) == \
        'bag_recorder'
    assert [runner.node_name_of(factory) for factory in container.factories(
        'edobnc', recorder=True)] == ['plant_sim', 'edob_observer', 'cascade_controller',
                                      'bag_recorder']
    assert runner.node_name_of(lambda: None) is None
