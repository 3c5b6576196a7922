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
The suite's shared fixtures and rules: true markers, coordinated domains, the fast loop.

Markers (setup.cfg):

- ``ros``: the test starts ROS entities (in process or as node processes). It is also
  ``slow``. Its ROS_DOMAIN_ID comes from a coordinated lease (``ros_domain``,
  ``lease_domain``); any other test runs with an unusable ROS_DOMAIN_ID, so a ROS entity
  started by a test that is not marked fails at once instead of meeting another test's.
- ``colcon``: the test builds the package with colcon (the ros2 command line runs on the
  result); also ``slow``, and held to the same domain rules as ``ros``.
- ``slow``: left out of the fast loop, ``bash tools/run_tests -m "not slow"``.
- ``ros_any_worker``: a ``ros`` test that depends on no timing (a node refusing its
  arguments, a start and a stop): under xdist it may run beside the others.

The fast loop over the whole suite also measures coverage of the package, module by module,
against the floors of ``coverage_floors.json`` (and the count of tests against its counts),
so that speed is not bought by dropping tests: see fast_loop.py.
"""

import os

from domains import lease
import fast_loop
from launch_compat import install_launch_pytest_shim
import pytest
from ros_install import Installed, stop_ros2_daemons

install_launch_pytest_shim()

# Discovery never leaves this machine, for every test and every process a test starts.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
ROS_MARKERS = ('ros', 'colcon')
ROS_GROUP = 'ros'
UNLEASED_DOMAIN = 'unleased'   # not a number: rcl refuses to start on it
DOMAIN_FIXTURES = ('ros_domain', 'lease_domain')


def _starts_ros(item):
    return any(item.get_closest_marker(name) is not None for name in ROS_MARKERS)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Make every ROS test slow too, before ``-m`` selects; count what the fast loop drops."""
    for item in items:
        if _starts_ros(item):
            item.add_marker(pytest.mark.slow)
            # Under xdist --dist loadgroup: one worker runs them one at a time (a 2-core
            # machine), while the others run everything else; those that time nothing
            # (refusals, start and stop: ros_any_worker) go to any worker.
            if item.get_closest_marker('ros_any_worker') is None:
                item.add_marker(pytest.mark.xdist_group(ROS_GROUP))
    fast_loop.collected(config, items)


def pytest_configure(config):
    """Start the fast loop's coverage measurement when the fast loop runs the whole suite."""
    fast_loop.configure(config)


def pytest_sessionfinish(session, exitstatus):
    """Hold the fast loop's coverage and test counts against their floors."""
    fast_loop.finish(session)


def pytest_terminal_summary(terminalreporter):
    """Print the fast loop's coverage verdict."""
    fast_loop.summary(terminalreporter)


@pytest.fixture(autouse=True)
def _ros_only_where_marked(request, monkeypatch):
    """Refuse a domain lease to an unmarked test; give such a test an unusable domain."""
    if _starts_ros(request.node):
        return
    asked = [name for name in DOMAIN_FIXTURES if name in request.fixturenames]
    if asked:
        pytest.fail(f'{request.node.nodeid} uses {asked[0]} but is not marked ros',
                    pytrace=False)
    monkeypatch.setenv('ROS_DOMAIN_ID', UNLEASED_DOMAIN)


@pytest.fixture(scope='module')
def ros_domain():
    """Return a ROS_DOMAIN_ID leased for this module: no other test process holds it."""
    with lease() as domain:
        yield domain
    stop_ros2_daemons(domain)


@pytest.fixture
def lease_domain():
    """Return a function that leases one more ROS_DOMAIN_ID for this test, each call."""
    held = []

    def take():
        manager = lease()
        held.append((manager, manager.__enter__()))
        return held[-1][1]

    yield take
    for manager, domain in reversed(held):
        manager.__exit__(None, None, None)
        stop_ros2_daemons(domain)


@pytest.fixture
def coverage_paused():
    """Pause the fast loop's coverage measurement for a test that only reads the sources."""
    with fast_loop.paused():
        yield


@pytest.fixture(scope='session')
def installed(tmp_path_factory):
    """Build the package with colcon once per session; return its Installed space."""
    space = Installed(tmp_path_factory.mktemp('colcon'))
    process = space.build()
    assert process.returncode == 0, process.stdout + process.stderr
    return space
