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
Multi-process lockstep runs: the ROS nodes as separate processes against the offline core.

Each run starts bag_recorder, edob_observer (cascade controllers), the controller and
plant_sim as separate processes with the installed params file (edob-run does that, plus a
per-run overlay file), or all of them in one process (edob_container), records a bag and
stops. The bag is then read with the offline
evaluation (rosbags) and compared sample by sample with ``edob-sim``'s core run of the same
scenario: the data flow of one sample is the same in both, so the numbers must be too.
"""

import os
import pathlib
import subprocess
import sys

from edob_hydraulics import evaluation
from edob_hydraulics.core import config, simulation
from edob_hydraulics.reproduction import claims
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

pytestmark = pytest.mark.ros
# [s] simulated: past the first cycle of the slow reference (10 s), the part the tests judge
EDOBNC_SECONDS = 12.0

EQUIVALENCE_TOLERANCE = 1e-9   # [m] issue 3: the same error trace within 1e-9 m
RUN_TIMEOUT = 900              # [s] a generous wall-time bound for one edob-run


def run_nodes(tmp_path, controller, duration, domain, composed=False):
    """Run ``controller`` through the nodes with edob-run; return the decoded bag."""
    out = tmp_path / controller
    environment = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                       ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    command = [os.path.join(os.path.dirname(sys.executable), 'edob-run'), '--controller',
               controller, '--duration', str(duration), '--out', str(out), '--no-evaluate']
    if composed:
        command.append('--composed')
    finished = subprocess.run(command, env=environment, capture_output=True, text=True,
                              timeout=RUN_TIMEOUT)
    assert finished.returncode == 0, finished.stderr
    bag = out / controller / f'{controller}_bag'
    recording = evaluation.read_bag(str(bag), evaluation.default_options())
    aligned, report = evaluation.align(recording)
    return recording, aligned, report


def offline(controller, duration):
    """Return the core's run of the same scenario (the defaults: slow, solenoid on)."""
    return simulation.simulate(config.load_parameters(), controller, duration)


@pytest.fixture(scope='module')
def edobnc_run(tmp_path_factory, ros_domain):
    """EDOBNC_SECONDS of EDOBNC, slow trajectory, solenoid on, through the nodes."""
    return run_nodes(tmp_path_factory.mktemp('edobnc'), 'edobnc', EDOBNC_SECONDS, ros_domain)


def test_every_sample_is_recorded(edobnc_run):
    """Every sample at 1 ms on every topic, none missing, none paired across samples."""
    _, aligned, report = edobnc_run
    samples = int(round(EDOBNC_SECONDS / 0.001))
    assert report['aligned_samples'] == samples
    assert report['missing_samples'] == 0
    assert report['stamps_with_another_sample_counter'] == 0
    np.testing.assert_array_equal(aligned['sample'], np.arange(samples))


def recorded_statuses(bag):
    """Return ``[(name, level, message, values)]`` of every status on a bag's /diagnostics."""
    found = []
    with AnyReader([pathlib.Path(bag)],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = [c for c in reader.connections if c.topic == '/diagnostics']
        for connection, _, raw in reader.messages(connections=connections):
            for status in reader.deserialize(raw, connection.msgtype).status:
                found.append((status.name, status.level, status.message,
                              {value.key: value.value for value in status.values}))
    return found


def test_a_healthy_run_reports_ok(edobnc_run):
    """Each node's last status is OK; no zero command, drop or stall was ever reported."""
    recording, _, _ = edobnc_run
    statuses = recorded_statuses(recording.path)
    last = {name: (level, message) for name, level, message, _ in statuses}
    for node in ('plant_sim', 'edob_observer', 'cascade_controller'):
        assert last[f'{node}: status'][0] == 0, last[f'{node}: status']
    for name, level, message, values in statuses:
        assert 'zero valve command' not in message, name
        assert 'dropped' not in message, name
        assert not [key for key in values if key.startswith('dropped ')], name
        assert values.get('zero_commands_sent', '0') == '0', name


def test_tracking_error_from_the_bag(edobnc_run):
    """The recorded run tracks as the paper's controller should (the 0.2 mm bound)."""
    recording, aligned, _ = edobnc_run
    error = aligned['tracking_error']
    assert np.all(np.isfinite(error))
    assert np.max(np.abs(error)) <= claims.MAX_ERROR_BOUND   # the claim's engineering bound
    assert np.all(np.abs(aligned['valve_command']) <= 10.0)
    assert recording.custom['edob_hydraulics.controller'] == 'edobnc'


def test_lockstep_equals_the_offline_simulator(edobnc_run):
    """Same error trace as edob-sim within 1e-9 m at every sample, and the same estimates."""
    _, aligned, _ = edobnc_run
    reference = offline('edobnc', EDOBNC_SECONDS)
    difference = np.abs(aligned['tracking_error'] - reference.error)
    assert np.max(difference) <= EQUIVALENCE_TOLERANCE
    np.testing.assert_allclose(aligned['valve_command'], reference['valve_command'], rtol=0.0,
                               atol=1e-9)
    assert 'disturbance_estimate' in aligned, 'the estimates were recorded'
    np.testing.assert_allclose(aligned['disturbance_estimate'], reference['disturbance_estimate'],
                               rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize('controller', ['nc', 'pi', 'arc', 'obcc'])
def test_other_controllers_equal_the_offline_simulator(tmp_path, controller, lease_domain):
    """Every controller's node gives the core's numbers (1 s runs)."""
    _, aligned, report = run_nodes(tmp_path, controller, 1.0, lease_domain())
    reference = offline(controller, 1.0)
    assert report['missing_samples'] == 0
    assert aligned['sample'].size == reference.error.size
    assert np.max(np.abs(aligned['tracking_error'] - reference.error)) <= EQUIVALENCE_TOLERANCE


@pytest.mark.parametrize('controller', ['edobnc', 'arc'])
def test_composed_nodes_equal_the_offline_simulator(tmp_path, controller, lease_domain):
    """The same nodes in one process (edob_container) give the core's numbers too."""
    _, aligned, report = run_nodes(tmp_path, controller, 3.0, lease_domain(), composed=True)
    reference = offline(controller, 3.0)
    assert report['missing_samples'] == 0
    assert aligned['sample'].size == reference.error.size
    assert np.max(np.abs(aligned['tracking_error'] - reference.error)) <= EQUIVALENCE_TOLERANCE
    np.testing.assert_allclose(aligned['valve_command'], reference['valve_command'], rtol=0.0,
                               atol=1e-9)
