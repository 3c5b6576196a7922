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
Coordinated ROS domains of the tests: each lease is a ROS_DOMAIN_ID no other test holds.

A lease comes from ``domain_coordinator`` (ament_cmake_ros's, on PyPI as
ros-jazzy-domain-coordinator): it binds the port 32768 + ID for as long as the lease is held,
so two pytest processes (xdist workers, two suites on one machine) never get the same ID,
and every ID lies in 1-100, inside the range ROS advises on Linux. No test computes an ID
of its own.

Tests take one through conftest's fixtures (``ros_domain`` for a module, ``lease_domain``
for one more in a test); both refuse a test that is not marked ``ros``, so the marker tells
the truth. The tools that start nodes (tools/fault_drill.py, the benchmarks) lease theirs
here too, unless given one.
"""

import contextlib

import domain_coordinator


@contextlib.contextmanager
def lease():
    """
    Hold a coordinated ROS_DOMAIN_ID for the ``with`` block; yield it.

    The coordinator's own context manager is entered and left around the block, never told
    of the block's exceptions: it would take an OSError of the test for a taken port.
    """
    held = domain_coordinator.domain_id()
    domain = held.__enter__()
    try:
        yield domain
    finally:
        held.__exit__(None, None, None)


@contextlib.contextmanager
def lease_or_given(given=None):
    """Yield ``given`` where a ROS_DOMAIN_ID was given (a tool's --domain-id), else a lease."""
    if given is not None:
        yield given
        return
    with lease() as domain:
        yield domain
