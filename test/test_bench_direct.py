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
The direct loop on the bench, end to end: emulator, edob_container --loop direct, e-stop, reset.

bench_emulator and ``edob_container --plant bench --loop direct --recorder`` (the bridge's
receive thread runs each sample through the observer and the controller in-process) run the
paper's scenario. The test latches the e-stop through the bridge's service, holds it, resets
it, and reads the bag: while latched the valve is at the safe value and the rod stays where
it was; after the reset the rod follows the reference, which blends from where the rod stood
(bumpless): no jump, no wound-up command (the 1 mm overshoot bound itself is
test_bumpless's, offline, where no sample is late). The bag
is the topic contract (edob-evaluate reads it), and the process's last line counts what the
publishing queue dropped.
"""

import os
import re
import subprocess
import sys
import time

from edob_hydraulics import bag, node_runs
from edob_hydraulics.core import config, simulation
import numpy as np
import pytest
from ros_harness import Harness, wait_for
from std_srvs.srv import Trigger

pytestmark = pytest.mark.ros

BIN = os.path.dirname(sys.executable)
RUN_DURATION = 9.0    # [s] of the armed run
ESTOP_AT = 2.5        # [s] after arming
ESTOP_FOR = 3.0       # [s] held; the offline test (test_bumpless) holds 9 s
WAIT = 60.0           # [s] generous deadline of each wait for an event


def _log(process):
    with open(process.log_path, encoding='utf-8', errors='replace') as stream:
        return stream.read()


@pytest.fixture(scope='module')
def direct_run(tmp_path_factory, ros_domain):
    """Run the loop, latch and reset the e-stop; return (bag path, container log, times)."""
    directory = tmp_path_factory.mktemp('bench_direct')
    # SCHED_FIFO for the emulator and the loop's process, as params/rig.yaml asks on a rig:
    # on this 2-core machine the other tests' processes would otherwise starve them.
    values = simulation.configure(config.load_parameters(
        overrides=['clock_mode=realtime', 'realtime_priority=20']), 'edobnc')
    ports = node_runs.free_udp_ports(2)
    bag_path = str(directory / 'bag')
    overlay = node_runs.overlay(values, 'edobnc', RUN_DURATION, bag_path, 'mcap',
                                plant='bench', ports=ports)
    run_params = str(directory / 'run_params.yaml')
    node_runs.write_overlay(run_params, overlay)
    logs = directory / 'logs'
    logs.mkdir()
    env = node_runs.environment(ros_domain)
    started = []
    harness = None
    times = {}
    try:
        started.append(node_runs.NodeProcess(node_runs.EMULATOR, [], str(logs), env,
                                             node_runs.emulator_arguments(values, ports),
                                             ros=False))
        started[0].wait_for_line(node_runs.EMULATOR_READY, WAIT)
        started.append(node_runs.NodeProcess(
            'edob_container', [config.default_params_file(), run_params], str(logs), env,
            ['--controller', 'edobnc', '--recorder', '--plant', 'bench', '--loop', 'direct']))
        container = started[1]
        assert wait_for(lambda: 'active: the run starts at sample 0' in _log(container),
                        WAIT), _log(container)
        times['armed'] = time.monotonic()
        harness = Harness(ros_domain, {})
        harness.start()
        estop = harness.probe.create_client(Trigger, '/hardware_bridge/estop')
        reset = harness.probe.create_client(Trigger, '/hardware_bridge/reset')
        assert estop.wait_for_service(timeout_sec=WAIT) and reset.wait_for_service(
            timeout_sec=WAIT)
        time.sleep(max(0.0, times['armed'] + ESTOP_AT - time.monotonic()))
        assert harness.call(estop, Trigger.Request()).success
        time.sleep(ESTOP_FOR)
        assert harness.call(reset, Trigger.Request()).success
        assert wait_for(lambda: container.poll() is not None, RUN_DURATION + WAIT), \
            _log(container)
        assert container.poll() == 0, _log(container)
        yield bag_path, _log(container), _log(started[0])
    finally:
        if harness is not None:
            harness.close()
        for process in reversed(started):
            process.stop()


def test_the_direct_loop_armed_and_answered_the_target(direct_run):
    _, container, emulator = direct_run
    assert 'Traceback' not in container + emulator
    assert 'bench_emulator: valve armed at sample' in emulator
    summary = re.search(r'direct loop: (\d+) messages queued for publishing, (\d+) dropped',
                        container)
    assert summary, container[-2000:]
    assert int(summary[1]) > 0 and int(summary[2]) == 0
    assert 'e-stop latched' in container and 'e-stop released' in container


def test_its_bag_is_the_topic_contract(direct_run, tmp_path):
    bag_path, _, _ = direct_run
    done = subprocess.run([os.path.join(BIN, 'edob-evaluate'), bag_path, '--out',
                           str(tmp_path / 'evaluation')], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / 'evaluation' / 'metrics.json').is_file()


def _longest_run(mask):
    """Return the (start, stop) indices of the longest run of True in ``mask``."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0]))))
    starts, stops = edges[::2], edges[1::2]
    longest = int(np.argmax(stops - starts))
    return starts[longest], stops[longest]


def test_the_estop_holds_the_rod_and_the_reset_blends_from_it(direct_run):
    """
    Bumpless as the controller commands it: what does not depend on how late samples are.

    The reference stands at the rod while the valve is held and blends from there after the
    reset, with no jump and no wound-up command; how closely the rod then follows is the
    loop's timing on this machine (test_bumpless holds the 1 mm bound offline, with the same
    classes).
    """
    bag_path, _, _ = direct_run
    recording = bag.read_bag(bag_path)
    measurement = recording.topics['measurement']
    reference = recording.topics['reference']
    command = recording.topics['valve_command']
    stamps = np.intersect1d(np.intersect1d(measurement.stamp_ns, reference.stamp_ns),
                            command.stamp_ns)
    position = measurement.values[np.searchsorted(measurement.stamp_ns, stamps), 0]
    wanted = reference.values[np.searchsorted(reference.stamp_ns, stamps), 0]
    voltage = command.values[np.searchsorted(command.stamp_ns, stamps), 0]
    # While the valve is held, the reference stands at the measured rod (the anchor): the
    # e-stop is the longest such run (with the inactive start, should the target have held).
    held = np.abs(wanted - position) < 1e-9
    start, stop = _longest_run(held)
    assert stop - start > 0.5 * ESTOP_FOR * 1000, 'the reference stood at the rod while held'
    assert np.ptp(position[start:stop]) < 2e-3, 'the rod stayed where the e-stop found it'
    assert len(position) - stop > 1000
    assert abs(wanted[stop] - position[stop - 1]) < 0.5e-3, 'the blend starts at the rod'
    steps = np.abs(np.diff(wanted[stop - 1:stop + 2000]))
    assert steps.max() < 2e-4, f'a jump of {steps.max() * 1e3:.3f} mm in the blended reference'
    assert np.abs(voltage[stop:stop + 100]).max() < 5.0, 'no wound-up command at the reset'
    assert np.isfinite(command.values).all()
