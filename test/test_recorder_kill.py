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
A recording survives its recorder being killed with SIGKILL, losing at most about the last second.

- The writer alone (``bag.recording.RecoverableWriter``, no ROS): a child process writes a
  synthetic run, flushing every second of its sample time, and SIGKILLs itself at a known
  sample; the bag is then recovered and evaluated. Its clock is the sample stamps, so what
  may be lost is known exactly.
- The loop through ROS: bag_recorder, edob_observer, cascade_controller and plant_sim in
  lockstep, each its own process and process group (``node_runs.NodeProcess``, with an
  overlay params file as ``node_runs.overlay`` writes it), on a leased ROS_DOMAIN_ID with
  localhost discovery. A probe node in the test process watches the measurement;
  when the plant is past a given sample the recorder is killed, the run goes on to its end,
  and ``edob-evaluate`` recovers the bag: a gap-free run from sample 0 that equals
  edob-sim. The bound on what is lost is the writer's, tested above with a clock that is the
  sample stamps; here the loss is measured against the probe's view at the kill and
  printed, not asserted (it is a wall-clock figure: the probe itself lags the plant, so it
  can even come out negative).

Every process started here is in its own process group and is ended as a group
(SIGKILL) whatever happens.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import bag_factory as bf
from edob_hydraulics import evaluation, node_runs
from edob_hydraulics.bag import BagError, recording, recovery, writer
from edob_hydraulics.core import config, simulation
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import Harness
from std_msgs.msg import Float64MultiArray
import yaml

SAMPLE_TIME = 0.001
FLUSH_PERIOD = config.load_parameters()['bag.flush_period']   # the params file's
FLUSH_SAMPLES = int(round(FLUSH_PERIOD / SAMPLE_TIME))
RUN_DURATION = 8.0                  # [s] of simulated time
KILL_AFTER_SAMPLE = 4000            # the recorder is killed once the plant is past this
EQUIVALENCE_TOLERANCE = 1e-9        # [m] a lockstep run equals edob-sim
WAIT = 300.0                        # [s] a generous deadline for each event
BIN = os.path.dirname(sys.executable)

# The child that writes a synthetic run and kills itself: its clock is the sample stamps.
WRITER_CHILD = ('import sys; sys.path.insert(0, sys.argv[1]); import bag_factory as bf; '
                'bf.recoverable_bag(sys.argv[2], bf.sinusoid_run(10, 1000, 0.001, [0.01] * 10), '
                'sys.argv[3], float(sys.argv[5]), kill_at=int(sys.argv[4]))')


class Group:
    """A process in its own process group, ended as a group (SIGKILL) by :meth:`end`."""

    def __init__(self, command, **kwargs):
        self.process = subprocess.Popen(command, start_new_session=True, **kwargs)

    def wait(self, timeout=WAIT):
        """Return the exit code once the process has ended."""
        return self.process.wait(timeout)

    def end(self):
        """SIGKILL whatever is left of the group; reap the process."""
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.process.wait()


def killed_writer(path, storage, kill_at, flush_period=FLUSH_PERIOD):
    """Write a synthetic run to ``path`` in a child that SIGKILLs itself at ``kill_at``."""
    child = Group([sys.executable, '-c', WRITER_CHILD, os.path.dirname(__file__), str(path),
                   storage, str(kill_at), str(flush_period)],
                  stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _, errors = child.process.communicate(timeout=WAIT)
    finally:
        child.end()
    assert child.process.returncode == -signal.SIGKILL, errors.decode()


# The writer alone.

@pytest.mark.parametrize('storage', sorted(recording.STORAGES))
@pytest.mark.parametrize('kill_at, flush_period', [
    (1500, 1.0), (5500, 1.0),
    pytest.param(9999, 1.0, marks=pytest.mark.slow),
    pytest.param(5500, 0.25, marks=pytest.mark.slow)])
def test_a_killed_writer_loses_at_most_the_flush_period(tmp_path, storage, kill_at,
                                                        flush_period):
    path = tmp_path / 'bag'
    killed_writer(path, storage, kill_at, flush_period)
    assert not (path / 'metadata.yaml').exists() and (path / recording.SIDECAR).is_file()
    result = evaluation.evaluate_bag(path)
    found = result.metrics
    assert found['recovered']['storage'] == storage
    assert found['recovered']['flush_period_s'] == flush_period
    assert found['notes'][0].startswith('recovered: the recorder did not close this bag')
    assert found['label'] == 'EDOBNC', 'the sidecar gave the custom_data'
    # Flushed at every whole flush period of sample time: at least every sample before the
    # last flush (mcap also has rosbags' own 1 MiB chunks after it; sqlite3 commits only then).
    period = int(round(flush_period / SAMPLE_TIME))
    last_flush = (kill_at - 1) // period * period   # the flush at a sample k ends k - 1
    assert last_flush <= found['samples'] <= kill_at
    if storage == 'sqlite3':
        assert found['samples'] == last_flush
    np.testing.assert_array_equal(result.run['sample'], np.arange(found['samples']))
    full = bf.sinusoid_run(10, 1000, SAMPLE_TIME, [0.01] * 10)
    np.testing.assert_allclose(result.run.error, bf.exact_error(full)[:found['samples']],
                               rtol=0.0, atol=1e-12)


def test_sqlite_killed_before_its_first_commit_is_refused_in_one_line(tmp_path):
    path = tmp_path / 'bag'
    killed_writer(path, 'sqlite3', 500)
    with pytest.raises(BagError, match='incomplete bag: bag.db3 holds no committed') as caught:
        evaluation.evaluate_bag(path)
    assert '\n' not in str(caught.value)


def test_a_closed_recording_is_a_plain_bag(tmp_path):
    path = tmp_path / 'bag'
    bag = recording.RecoverableWriter(path, 'mcap', {'a': 'b'}, flush_period=0.0)
    connection = bag.add_connection('/x', writer.STRING, typestore=writer.TYPESTORE)
    bag.start()
    for index in range(3):
        bag.write(connection, index, writer.string_message(str(index)))
        assert bag.tick()
    bag.close()
    assert sorted(os.listdir(path)) == ['bag.mcap', 'metadata.yaml']
    assert not recovery.unclosed(path) and bag.flushes == 3 and bag.flush_note is None


def test_a_rosbags_without_the_flush_says_so(tmp_path, monkeypatch):
    for kind in ('McapWriter', 'Sqlite3Writer', 'OtherWriter'):
        storage = type(kind, (), {})()
        flush, why = recording.flusher(storage)
        assert flush is None and why
    monkeypatch.setattr(recording, 'flusher', lambda storage: (None, 'no close_chunk()'))
    bag = recording.RecoverableWriter(tmp_path / 'bag', 'mcap', {}, FLUSH_PERIOD)
    assert 'periodic flush not available (no close_chunk())' in bag.flush_note
    bag.start()
    assert not bag.flush()
    bag.close()


# The loop through ROS, with the recorder killed in the middle of the run.

class Probe:
    """The plant's samples as a node in the test process sees them: (wall time, sample)."""

    def __init__(self, harness):
        self.seen = []
        self.lock = threading.Lock()
        harness.probe.create_subscription(
            Float64MultiArray, '/cylinder/measurement', self._received,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))

    def _received(self, message):
        with self.lock:
            self.seen.append((time.monotonic(), int(message.data[0])))

    def last_sample(self):
        """Return the latest sample seen, -1 before the first."""
        with self.lock:
            return self.seen[-1][1] if self.seen else -1

    def first_seen(self, sample):
        """Return the wall time the probe first saw ``sample`` or a later one."""
        with self.lock:
            return next(when for when, seen in self.seen if seen >= sample)


def _wait(condition, what, processes, logs):
    deadline = time.monotonic() + WAIT
    while not condition():
        dead = [process.name for process in processes if process.poll() is not None]
        assert not dead, f'{dead} ended before {what}; see {logs}'
        assert time.monotonic() < deadline, f'no {what} within {WAIT} s; see {logs}'
        time.sleep(0.01)


@pytest.mark.ros
@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_sigkill_of_the_recorder_mid_run_leaves_a_recoverable_bag_of_the_run(
        tmp_path, storage, lease_domain):
    domain = lease_domain()
    values = simulation.configure(config.load_parameters(), 'edobnc')
    bag = tmp_path / 'edobnc_bag'
    overlay = node_runs.overlay(values, 'edobnc', RUN_DURATION, str(bag), storage)
    # The probe subscribes to the measurement too: the plant waits for it as well.
    overlay['plant_sim']['ros__parameters']['start_subscribers'] += 1
    run_params = tmp_path / 'run_params.yaml'
    run_params.write_text(yaml.safe_dump(overlay, sort_keys=True))
    logs = tmp_path / 'logs'
    logs.mkdir()
    harness = Harness(domain, {})
    started = []
    try:
        probe = Probe(harness)
        harness.start()
        environment = node_runs.environment(domain)
        for name in node_runs.node_names('edobnc'):
            started.append(node_runs.NodeProcess(
                name, [config.default_params_file(), str(run_params)], str(logs), environment))
        recorder, plant = started[0], started[-1]
        assert recorder.name == 'bag_recorder' and plant.name == 'plant_sim'
        _wait(lambda: probe.last_sample() >= KILL_AFTER_SAMPLE, f'sample {KILL_AFTER_SAMPLE}',
              started, logs)
        killed_at = time.monotonic()
        os.killpg(recorder.process.pid, signal.SIGKILL)
        at_kill = probe.last_sample()
        assert recorder.process.wait(WAIT) == -signal.SIGKILL
        others = [process for process in started if process is not recorder]
        _wait(lambda: plant.poll() is not None, 'end of the run', others[:-1], logs)
        assert plant.poll() == 0, (logs / 'plant_sim.log').read_text()
    finally:
        for process in reversed(started):
            process.stop()
        harness.close()
    total = int(round(RUN_DURATION / SAMPLE_TIME))
    assert at_kill < total - 1, 'the recorder was killed before the end of the run'
    assert not (bag / 'metadata.yaml').exists() and (bag / recording.SIDECAR).is_file()

    out = tmp_path / 'evaluation'
    evaluate = Group([os.path.join(BIN, 'edob-evaluate'), str(bag), '--out', str(out)],
                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        printed, errors = evaluate.process.communicate(timeout=WAIT)
    finally:
        evaluate.end()
    assert evaluate.process.returncode == 0, errors
    assert 'RECOVERED, never closed' in printed and 'Traceback' not in errors
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['notes'][0].startswith('recovered: the recorder did not close this bag')
    assert metrics['recovered']['storage'] == storage and metrics['recovered']['sidecar']
    assert metrics['label'] == 'EDOBNC' and metrics['scenario']

    samples = metrics['samples']
    lost = at_kill + 1 - samples
    lost_seconds = killed_at - probe.first_seen(min(samples, probe.last_sample()))
    print(f'{storage}: recorder killed at plant sample {at_kill}; {samples} samples '
          f'recovered; lost {lost} samples, {lost_seconds:.3f} s of the run before the kill; '
          f'recovery: {metrics["recovered"]}')
    # Recorded before the kill, so fewer than the whole run (the probe's view lags the
    # plant, so at_kill is no upper bound).
    assert 0 < samples < total
    # What was recovered is the run itself: the lockstep numbers of edob-sim, gap-free.
    recovered = evaluation.read_bag(str(bag))
    aligned, _ = evaluation.align(recovered)
    np.testing.assert_array_equal(aligned['sample'], np.arange(samples))
    reference = simulation.simulate(config.load_parameters(), 'edobnc', RUN_DURATION)
    difference = np.abs(aligned['tracking_error'] - reference.error[:samples])
    assert np.max(difference) <= EQUIVALENCE_TOLERANCE
