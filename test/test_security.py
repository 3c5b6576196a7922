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
ROS 2 security (SROS2): asked for with Enforce, a node runs secured or not at all.

"Any node on the domain can drive the valve": without DDS-Security every participant of the
domain may publish the valve command. SROS2 closes that: with ``ROS_SECURITY_ENABLE=true``,
``ROS_SECURITY_STRATEGY=Enforce`` and a keystore, a node joins only with its enclave's
certificate and permissions.

The Jazzy wheels from PyPI cannot do it: their Fast DDS is built without the security
libraries (``-DSECURITY=OFF``), and rmw_fastrtps refuses to create a node that rcl gives a
security directory. So here the test is that a node asked for Enforce security never starts
unsecured: it ends with exit code 2 and one line saying security was requested and is
unavailable, with a real keystore (made with openssl in the layout ``ros2 security`` makes)
and with an empty one. Where the middleware does provide security (detected by creating a
node in an enclave), that test is skipped and the other one runs: secured nodes talk with
each other, not with a node outside the enclaves.

Each process runs in its own session on a leased ROS_DOMAIN_ID, localhost only; its
process group is killed at the end whatever happens.
"""

import os
import shutil
import signal
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.ros

TIMEOUT = 60.0     # [s] generous: only so that a node that does not exit cannot hang the suite
LISTEN = 8.0       # [s] how long the listeners of the secured case listen
ENCLAVES = ('/edob/plant_sim', '/edob/cascade_controller', '/edob/probe')
NODE = 'import sys; from edob_hydraulics.nodes.plant_sim import main; sys.exit(main())'
NO_SECURITY_LIBRARIES = "doesn't have the security libraries"
PROBE = textwrap.dedent("""
    import sys, rclpy
    rclpy.init(args=sys.argv)
    node = rclpy.create_node('probe')
    print('SECURE_NODE_CREATED', flush=True)
    node.destroy_node()
    rclpy.shutdown()
""")
TALKER = textwrap.dedent("""
    import sys, time, rclpy
    from std_msgs.msg import Float64MultiArray
    rclpy.init(args=sys.argv)
    node = rclpy.create_node('talker')
    publisher = node.create_publisher(Float64MultiArray, '/valve_controller/commands', 10)
    end = time.monotonic() + float(sys.argv[1])
    while time.monotonic() < end:
        publisher.publish(Float64MultiArray(data=[0.0]))
        time.sleep(0.1)
    node.destroy_node()
    rclpy.shutdown()
""")
LISTENER = textwrap.dedent("""
    import sys, time, rclpy
    from std_msgs.msg import Float64MultiArray
    rclpy.init(args=sys.argv)
    node = rclpy.create_node('listener')
    got = []
    node.create_subscription(Float64MultiArray, '/valve_controller/commands', got.append, 10)
    end = time.monotonic() + float(sys.argv[1])
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    print(f'RECEIVED {len(got)}', flush=True)
    node.destroy_node()
    rclpy.shutdown()
""")


def environment(domain, keystore=None, strategy='Enforce'):
    """Return a process environment: ``domain``, localhost only, security as given."""
    env = {name: value for name, value in os.environ.items()
           if not name.startswith('ROS_SECURITY')}
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if keystore is not None:
        env.update(ROS_SECURITY_ENABLE='true', ROS_SECURITY_STRATEGY=strategy,
                   ROS_SECURITY_KEYSTORE=str(keystore))
    return env


def start(code, arguments, env):
    """Start ``python -c code arguments`` in a session of its own."""
    return subprocess.Popen([sys.executable, '-c', code, *arguments], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)


def kill_group(process):
    """Kill the process group of ``process`` if any of it is left."""
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    process.wait(TIMEOUT)


def finish(process):
    """Wait for ``process``; return ``(exit code, stdout, stderr)``; kill its group after."""
    try:
        stdout, stderr = process.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        kill_group(process)
        stdout, stderr = process.communicate()
        pytest.fail(f'still running after {TIMEOUT:g} s; its stderr:\n{stderr[-2000:]}')
    finally:
        kill_group(process)
    return process.returncode, stdout, stderr


def run(code, arguments, env):
    """Run ``python -c code arguments`` to its end; return ``(code, stdout, stderr)``."""
    return finish(start(code, arguments, env))


# -- a keystore in the layout of ``ros2 security create_keystore`` / ``create_enclave`` --------

GOVERNANCE = """<?xml version="1.0" encoding="UTF-8"?>
<dds>
  <domain_access_rules>
    <domain_rule>
      <domains><id>{domain}</id></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"""
PERMISSIONS = """<?xml version="1.0" encoding="UTF-8"?>
<dds>
  <permissions>
    <grant name="{enclave}">
      <subject_name>CN={enclave}</subject_name>
      <validity><not_before>2020-01-01T00:00:00</not_before>
        <not_after>2100-01-01T00:00:00</not_after></validity>
      <allow_rule>
        <domains><id>{domain}</id></domains>
        <publish><topics><topic>*</topic></topics></publish>
        <subscribe><topics><topic>*</topic></topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"""


def openssl(*arguments):
    """Run openssl with ``arguments``; fail the test with its stderr if it fails."""
    process = subprocess.run(['openssl', *arguments], capture_output=True, text=True,
                             timeout=TIMEOUT, check=False)
    assert process.returncode == 0, process.stderr


def make_keystore(root, domain, enclaves):
    """
    Write an SROS2 keystore into ``root`` with openssl: one CA, the governance, enclaves.

    The layout of ``ros2 security create_keystore`` and ``create_enclave``: ``public/`` and
    ``private/`` (one EC P-256 CA as identity and permissions CA), ``enclaves/governance.*``
    and per enclave its certificate and key, the CA certificates, the governance and its
    permissions (publish and subscribe everything in ``domain``), signed by the CA.
    """
    public, private, enclaves_dir = (root / 'public', root / 'private', root / 'enclaves')
    for directory in (public, private, enclaves_dir):
        directory.mkdir(parents=True)
    ca_key, ca_cert = private / 'ca.key.pem', public / 'ca.cert.pem'
    openssl('ecparam', '-name', 'prime256v1', '-genkey', '-noout', '-out', str(ca_key))
    openssl('req', '-new', '-x509', '-sha256', '-days', '3650', '-key', str(ca_key), '-subj',
            '/CN=edob_hydraulics_test_ca', '-out', str(ca_cert))
    for name in ('identity_ca', 'permissions_ca'):
        shutil.copy(ca_cert, public / f'{name}.cert.pem')
        shutil.copy(ca_key, private / f'{name}.key.pem')

    def sign(source, target):
        openssl('smime', '-sign', '-text', '-in', str(source), '-out', str(target),
                '-signer', str(ca_cert), '-inkey', str(ca_key))

    governance = enclaves_dir / 'governance.xml'
    governance.write_text(GOVERNANCE.format(domain=domain), encoding='utf-8')
    sign(governance, enclaves_dir / 'governance.p7s')
    for enclave in enclaves:
        directory = enclaves_dir / enclave.strip('/')
        directory.mkdir(parents=True)
        key, request = directory / 'key.pem', directory / 'request.csr'
        openssl('ecparam', '-name', 'prime256v1', '-genkey', '-noout', '-out', str(key))
        openssl('req', '-new', '-sha256', '-key', str(key), '-subj',
                '/CN=' + enclave.replace('/', '\\/'), '-out', str(request))
        openssl('x509', '-req', '-sha256', '-days', '3650', '-in', str(request), '-CA',
                str(ca_cert), '-CAkey', str(ca_key), '-set_serial', str(abs(hash(enclave))),
                '-out', str(directory / 'cert.pem'))
        request.unlink()
        for name in ('identity_ca', 'permissions_ca'):
            shutil.copy(ca_cert, directory / f'{name}.cert.pem')
        shutil.copy(enclaves_dir / 'governance.p7s', directory / 'governance.p7s')
        permissions = directory / 'permissions.xml'
        permissions.write_text(PERMISSIONS.format(enclave=enclave, domain=domain),
                               encoding='utf-8')
        sign(permissions, directory / 'permissions.p7s')
    return root


@pytest.fixture(scope='module')
def keystore(tmp_path_factory, ros_domain):
    """Return a keystore with the ENCLAVES, made with openssl (skip without openssl)."""
    if shutil.which('openssl') is None:
        pytest.skip('openssl is not installed: no keystore can be made here')
    return make_keystore(tmp_path_factory.mktemp('sros2') / 'keystore', ros_domain, ENCLAVES)


@pytest.fixture(scope='module')
def security_support(keystore, ros_domain):
    """Return ``(supported, reason)``: whether this middleware creates a node in an enclave."""
    code, stdout, stderr = run(PROBE, ['--ros-args', '--enclave', '/edob/probe'],
                               environment(ros_domain, keystore))
    if code == 0 and 'SECURE_NODE_CREATED' in stdout:
        return True, 'the middleware created a node in an enclave'
    if NO_SECURITY_LIBRARIES in stderr:
        return False, ('the middleware has no DDS-Security: Fast DDS of these wheels is built '
                       'without the security libraries (-DSECURITY=OFF), so no node can start '
                       'in an enclave and secured communication cannot be tried here')
    pytest.fail(f'the security probe failed in an unexpected way (exit code {code}):\n'
                f'{stderr[-2000:]}')


def assert_refused(code, stdout, stderr, *culprits):
    """Assert exit code 2 and one line: security was requested and is unavailable."""
    assert code == 2, stderr
    assert 'Traceback' not in stderr + stdout
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    line = lines[0]
    assert line.startswith('plant_sim: error: ')
    assert 'security was requested' in line and 'unavailable' in line
    assert 'ROS_SECURITY_STRATEGY=Enforce' in line
    for culprit in culprits:
        assert culprit in line
    assert 'ready (' not in stderr and 'waiting for' not in stderr  # it never ran


def test_enforce_with_a_keystore_the_middleware_cannot_use(keystore, security_support,
                                                           ros_domain):
    supported, reason = security_support
    if supported:
        pytest.skip(f'{reason}: test_secured_nodes_talk_only_with_enclaves checks it instead')
    assert_refused(*run(NODE, ['--ros-args', '--enclave', '/edob/plant_sim'],
                        environment(ros_domain, keystore)), NO_SECURITY_LIBRARIES)


def test_enforce_with_the_default_enclave(keystore, security_support, ros_domain):
    """No --enclave: rcl takes the keystore's enclaves directory itself."""
    if security_support[0]:
        pytest.skip(f'{security_support[1]}: test_secured_nodes_talk_only_with_enclaves '
                    'checks it instead')
    assert_refused(*run(NODE, [], environment(ros_domain, keystore)))


def test_enforce_with_an_empty_keystore(tmp_path, ros_domain):
    """An empty keystore has no enclave: refused whether the middleware has security or not."""
    (tmp_path / 'keystore').mkdir()
    assert_refused(*run(NODE, ['--ros-args', '--enclave', '/edob/plant_sim'],
                        environment(ros_domain, tmp_path / 'keystore')), 'does not exist')


def test_enforce_without_a_keystore(tmp_path, ros_domain):
    for keystore, culprit in ((tmp_path / 'absent', 'is not a directory'),
                              ('', 'ROS_SECURITY_KEYSTORE is not set')):
        assert_refused(*run(NODE, [], environment(ros_domain, keystore)), culprit)


def test_secured_nodes_talk_only_with_enclaves(keystore, security_support, ros_domain):
    """A secured listener hears a secured talker, and nothing from a talker without keys."""
    supported, reason = security_support
    if not supported:
        pytest.skip(reason)
    secured = environment(ros_domain, keystore)
    plain = environment(ros_domain)
    cases = (  # (talker env, talker enclave, listener env, listener enclave, heard)
        (secured, '/edob/cascade_controller', secured, '/edob/plant_sim', True),
        (plain, None, secured, '/edob/plant_sim', False),
        (secured, '/edob/cascade_controller', plain, None, False))
    for talker_env, talker_enclave, listener_env, listener_enclave, heard in cases:
        listener = start(LISTENER, [str(LISTEN)] + (
            ['--ros-args', '--enclave', listener_enclave] if listener_enclave else []),
            listener_env)
        talker = start(TALKER, [str(LISTEN)] + (
            ['--ros-args', '--enclave', talker_enclave] if talker_enclave else []), talker_env)
        try:
            code, stdout, stderr = finish(listener)
        finally:
            kill_group(talker)
        assert code == 0, stderr
        count = int(stdout.split('RECEIVED')[-1])
        assert (count > 0) is heard, (talker_enclave, listener_enclave, count)
