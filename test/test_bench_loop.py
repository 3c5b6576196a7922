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
The bench end to end: bench_emulator, hardware_bridge, edob_observer and cascade_controller.

- The paper's scenario through the bridge against the emulator (``edob-run --plant bench``,
  composed): the bridge arms the target by itself, the bag evaluates with edob-evaluate like
  any other, and the run tracked (the valve was armed and driven).
- Separate processes, realtime: the controller is killed (SIGKILL) and the bridge's
  supervisor puts the valve at its safe value; then the bridge is killed and the emulator's
  own watchdog sends the valve to 0 V and latches its fault.

Every process runs in its own process group (``node_runs.NodeProcess``; edob-run ends its
own) on a leased ROS_DOMAIN_ID with localhost discovery, and is ended as
a group whatever happens. No assertion depends on how fast the machine runs the loop.
"""

import json
import os
import signal
import subprocess
import sys
import time

from edob_hydraulics import node_runs
from edob_hydraulics.core import config, simulation
import pytest
import yaml

BIN = os.path.dirname(sys.executable)
WAIT = 120.0          # [s] a generous deadline for each event, only so that nothing hangs
RUN_DURATION = 3.0    # [s] of the composed scenario run


def _group_run(command, timeout, domain):
    """Run ``command`` in its own process group; end the group whatever happens."""
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, start_new_session=True,
                               env=node_runs.environment(domain))
    try:
        out, err = process.communicate(timeout=timeout)
    finally:
        for number in (signal.SIGINT, signal.SIGKILL):
            try:
                os.killpg(process.pid, number)
            except ProcessLookupError:
                break
            time.sleep(0.5 if number == signal.SIGINT else 0.0)
        process.wait()
    return process.returncode, out, err


@pytest.mark.ros
def test_the_paper_scenario_runs_through_the_bridge_against_the_emulator(tmp_path, ros_domain):
    out = tmp_path / 'run'
    code, printed, errors = _group_run(
        [os.path.join(BIN, 'edob-run'), '--plant', 'bench', '--composed', '--duration',
         str(RUN_DURATION), '--out', str(out), '--domain-id', str(ros_domain)],
        WAIT * 3, ros_domain)
    assert 'Traceback' not in errors
    # The verdicts: a loop on this loaded 2-core machine may miss more than the bound; then
    # edob-run says so in one line and exits 1, after the evaluation.
    verdict = next(line for line in printed.splitlines() if ': loop valid: ' in line)
    assert any(': recording complete: ' in line for line in printed.splitlines())
    assert code == (1 if ': loop valid: NO: ' in verdict else 0), errors
    if code == 1:
        assert errors.strip().splitlines()[-1].startswith('edob-run: loop not valid: edobnc:')
    target = json.loads((out / 'edobnc' / 'logs' / 'bench_emulator.json').read_text())
    assert target['finished'] and target['armed_samples'] > 0
    metrics = json.loads((out / 'evaluation' / 'metrics.json').read_text())
    assert metrics['label'] == 'edobnc'
    assert 0 < metrics['samples'] <= int(round(RUN_DURATION / 0.001))
    assert metrics['max_abs_error_m'] < 0.05, 'the valve was armed and the rod tracked'
    logs = out / 'edobnc' / 'logs'
    emulator = (logs / 'bench_emulator.log').read_text()
    assert 'bench_emulator: valve armed at sample' in emulator
    summary = next(line for line in emulator.splitlines() if 'stopped:' in line)
    assert int(summary.split('commands ok')[0].split(',')[-1]) > 0
    bridge = (logs / 'edob_container.log').read_text()
    assert 'active: the run starts at sample 0' in bridge
    assert 'run_duration reached' in bridge and 'safe value (0 V, enable 0) sent' in bridge


def _loop(tmp_path, domain):
    """Start emulator, bridge (autostart), observer and controller; return the processes."""
    values = simulation.configure(config.load_parameters(
        overrides=['clock_mode=realtime']), 'edobnc')
    ports = node_runs.free_udp_ports(2)
    overlay = node_runs.overlay(values, 'edobnc', 0.0, str(tmp_path / 'bag'), 'mcap',
                                plant='bench', ports=ports)
    # No recorder here: the observer and the controller are the subscribers to wait for.
    overlay['hardware_bridge']['ros__parameters']['bridge.start_subscribers'] = 2
    run_params = tmp_path / 'run_params.yaml'
    run_params.write_text(yaml.safe_dump(overlay, sort_keys=True))
    logs = tmp_path / 'logs'
    logs.mkdir()
    env = node_runs.environment(domain)
    files = [config.default_params_file(), str(run_params)]
    started = [node_runs.NodeProcess(node_runs.EMULATOR, [], str(logs), env,
                                     node_runs.emulator_arguments(values, ports), ros=False)]
    started[0].wait_for_line(node_runs.EMULATOR_READY, WAIT)
    for name in ('edob_observer', 'cascade_controller', 'hardware_bridge'):
        started.append(node_runs.NodeProcess(name, files, str(logs), env))
    return started


def _wait_for(process, text, after=0):
    """Wait for a log line of ``process`` containing ``text`` past line ``after``."""
    deadline = time.monotonic() + WAIT
    while time.monotonic() < deadline:
        with open(process.log_path, encoding='utf-8', errors='replace') as stream:
            lines = stream.read().splitlines()
        found = [line for line in lines[after:] if text in line]
        if found:
            return found[0], len(lines)
        time.sleep(0.05)
    raise AssertionError(f'{process.name}: no {text!r} within {WAIT} s; see {process.log_path}')


def _lines(process):
    with open(process.log_path, encoding='utf-8', errors='replace') as stream:
        return len(stream.read().splitlines())


@pytest.mark.ros
def test_killed_controller_then_killed_bridge_end_with_the_valve_at_0_volts(
        tmp_path, ros_domain):
    started = _loop(tmp_path, ros_domain)
    emulator, observer, controller, bridge = started
    try:
        _wait_for(bridge, 'active: the run starts at sample 0')
        _wait_for(emulator, 'valve armed at sample')
        time.sleep(0.5)   # the loop runs a while
        os.killpg(controller.process.pid, signal.SIGKILL)
        killed_mark = _lines(bridge)
        # On a loaded machine a late command may have tripped the timeout already (it clears
        # with the next command): then the last trip line is before the kill.
        with open(bridge.log_path, encoding='utf-8') as stream:
            before = [text for text in stream.read().splitlines()[:killed_mark]
                      if 'trip command_timeout' in text]
        if before and 'trip command_timeout:' in before[-1]:
            line = before[-1]
        else:
            line, _ = _wait_for(bridge, 'trip command_timeout:', killed_mark)
        assert 'valve at its safe value 0 V' in line
        time.sleep(0.5)
        # No command can come any more: the trip stays, the valve stays at its safe value.
        with open(bridge.log_path, encoding='utf-8') as stream:
            after = stream.read().splitlines()[killed_mark:]
        assert not any('trip command_timeout cleared' in text for text in after)
        os.killpg(bridge.process.pid, signal.SIGKILL)
        assert bridge.process.wait(WAIT) == -signal.SIGKILL
        time.sleep(0.5)   # far beyond the target's watchdog time
    finally:
        codes = {process.name: process.stop() for process in reversed(started)}
    assert codes['bench_emulator'] == 0
    with open(emulator.log_path, encoding='utf-8') as stream:
        text = stream.read()
    summary = [line for line in text.splitlines() if 'stopped:' in line][-1]
    # With no bridge the target's own watchdog holds the valve at 0 V, its fault latched.
    assert 'at the end: valve disarmed at 0 V' in summary
    assert 'watchdog_tripped' in summary.split('at the end:')[1]
    assert 'watchdog trips 0' not in summary
