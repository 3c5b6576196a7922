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
A study on a real Dask cluster (``dask scheduler``, ``dask worker`` processes), killed at.

A worker killed mid-study loses only its batch, which runs again elsewhere, and no row is
written twice; a scheduler that goes away ends the study (SchedulerLostError, the rows of
the batches that returned kept), and the same call on a new scheduler resumes it.
"""

import json
import os
import signal
import subprocess
import sys
import time

from edob_hydraulics import study
from edob_hydraulics.study import engine, execute
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
DASK = os.path.join(os.path.dirname(sys.executable), 'dask')
RUNS = 60
RUN_SECONDS = 0.02      # [s] of each fake run
START_TIMEOUT = 60.0    # [s] for the scheduler and the workers to start
STUDY = ('name: cluster\nbase: {duration: 0.1}\n'
         'controllers: {arc: {grid: {arc.k1: ['
         + ', '.join(f'{10.0 * k:.1f}' for k in range(1, RUNS + 1)) + ']}}}\n'
         'metrics: [rms_error_m]\n')

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not os.path.exists(DASK), reason='no dask command line')]


def slow_fake(run):
    """Return an ok row of ``run`` after RUN_SECONDS, without simulating (on a worker)."""
    time.sleep(RUN_SECONDS)
    return execute.result_row(run, 'ok', {name: 0.001 * (run.index + 1) for name in run.metrics})


def small_batches():
    """Return batches of about 0.1 s (five runs), so that a study has many."""
    return engine.Batches(target=0.1, low=0.05, high=0.2)


class Cluster:
    """A ``dask scheduler`` and ``dask worker`` processes on this machine (loopback)."""

    def __init__(self, directory, workers):
        self.file = os.path.join(directory, f'scheduler-{time.monotonic_ns()}.json')
        self.environment = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [HERE] + [path for path in (os.environ.get('PYTHONPATH'),) if path]))
        self.scheduler = self._start('scheduler', '--host', '127.0.0.1', '--port', '0',
                                     '--no-dashboard', '--scheduler-file', self.file)
        self.workers = []
        deadline = time.monotonic() + START_TIMEOUT
        while not os.path.exists(self.file):
            assert time.monotonic() < deadline, 'the scheduler did not start'
            time.sleep(0.1)
        time.sleep(0.2)
        with open(self.file, encoding='utf-8') as stream:
            self.address = json.load(stream)['address']
        for _ in range(workers):
            self.add_worker()
        self.wait_for(workers)

    def _start(self, *args):
        return subprocess.Popen([DASK, *args], env=self.environment, cwd=HERE,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def add_worker(self):
        """Start one worker of one thread, without a nanny (a kill ends it)."""
        self.workers.append(self._start('worker', '--scheduler-file', self.file, '--nthreads',
                                        '1', '--no-nanny', '--no-dashboard'))

    def wait_for(self, count):
        """Wait until ``count`` workers are connected."""
        from distributed import Client
        with Client(self.address, timeout=START_TIMEOUT, set_as_default=False) as client:
            client.wait_for_workers(count, timeout=START_TIMEOUT)

    def stop(self):
        """Kill every process of the cluster."""
        for process in self.workers + [self.scheduler]:
            if process.poll() is None:
                process.kill()
            process.wait()


@pytest.fixture
def clusters(tmp_path):
    """Yield a function starting a Cluster; stop every one at the end."""
    pytest.importorskip('distributed', reason='distributed is not installed')
    started = []

    def start(workers=2):
        started.append(Cluster(str(tmp_path), workers))
        return started[-1]

    yield start
    for cluster in started:
        cluster.stop()


def written_ids(out):
    """Return the run ids of every line of the results file, as written."""
    with open(os.path.join(out, execute.RESULTS_FILE), encoding='utf-8') as stream:
        return [json.loads(line)['run_id'] for line in stream]


def test_a_killed_worker_and_a_lost_scheduler(tmp_path, clusters, monkeypatch):
    monkeypatch.setattr(engine, 'CONNECT_TIMEOUT', 3.0)   # also how long it tries to reconnect
    cluster = clusters(3)
    path = tmp_path / 'study.yaml'
    path.write_text(STUDY, encoding='utf-8')
    loaded = study.load_study(str(path))
    seen = []

    def kill_at(process):
        def on_row(row):
            seen.append(row['run_id'])
            if len(seen) == 10:   # mid-study: other batches in flight or queued
                process.send_signal(signal.SIGKILL)
        return on_row

    # A worker killed mid-study: its batch runs again elsewhere, no row is written twice.
    out = str(tmp_path / 'worker')
    outcome, runs, _ = study.run_study(loaded, out, scheduler=cluster.address, progress=False,
                                       runner=slow_fake, on_row=kill_at(cluster.workers[0]),
                                       batches=small_batches())
    assert cluster.workers[0].wait() == -signal.SIGKILL
    assert (outcome.ok, outcome.failed) == (RUNS, 0)
    ids = written_ids(out)
    assert sorted(ids) == sorted(runs.ids())          # every run once, none twice
    # The scheduler killed mid-study: the study ends, the rows written so far are kept ...
    out = str(tmp_path / 'scheduler')
    seen.clear()
    with pytest.raises(study.SchedulerLostError, match='the scheduler went away'):
        study.run_study(loaded, out, scheduler=cluster.address, progress=False,
                        runner=slow_fake, on_row=kill_at(cluster.scheduler),
                        batches=small_batches())
    recorded = written_ids(out)
    assert 10 <= len(recorded) < RUNS and len(set(recorded)) == len(recorded)
    cluster.stop()
    # ... and the same call on a new scheduler resumes it.
    again = clusters(1)
    outcome, runs, _ = study.run_study(loaded, out, scheduler=again.address, progress=False,
                                       runner=slow_fake, batches=small_batches())
    assert outcome.done_before == len(recorded)
    assert outcome.computed == RUNS - len(recorded) and outcome.ok == RUNS
    assert sorted(written_ids(out)) == sorted(runs.ids())
