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
Real-time factor of the offline simulator: compiled (numba), a git revision's, plain Python.

Usage: ``.venv/bin/python tools/benchmark_sim.py [--duration S] [--repeats N] [--rounds R]
[--baseline REV] [--python-duration S] [--python-repeats N]``.

The compiled figure is the best of several runs of a slow, solenoid-on EDOBNC simulation
after a warm-up run (which compiles or loads the cached machine code). The baseline figure is
the same measurement of the core of git revision ``--baseline`` (default ``HEAD``, so the
committed code against the working tree; ``none`` skips it): ``git archive`` unpacks its
package and parameters into a temporary directory, removed afterwards, and a subprocess
imports them from there, with a numba cache of its own in that directory. The two are
measured in interleaved rounds (baseline, working tree, baseline, ...), best of all, so that
the load of a shared machine falls on both alike; the load average is printed beside them.
The pure-Python figure runs the identical functions in a subprocess with
``NUMBA_DISABLE_JIT=1``, over a shorter simulated time (the real-time factor scales it:
simulated time over wall time), best of a few runs as well.
Prints figures only; it is not a test.
"""

import argparse
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

from edob_hydraulics.core import config, simulation

CONTROLLER = 'edobnc'
SCENARIO = ('load.solenoid_on=true', 'trajectory.kind=slow')
WARM_UP_DURATION = 0.1  # [s] of simulated time, enough to compile every function
REPOSITORY = pathlib.Path(__file__).resolve().parent.parent


class Timer:
    """Best real-time factor of repeated runs of the simulator this process imported."""

    def __init__(self, duration):
        """Load the scenario and compile (or load) the machine code with a short run."""
        self.duration = duration
        self.values = config.load_parameters(overrides=list(SCENARIO))
        simulation.simulate(self.values, CONTROLLER, WARM_UP_DURATION)
        self.best = float('inf')

    def run(self, repeats):
        """Time ``repeats`` runs; return the best real-time factor so far."""
        for _ in range(repeats):
            start = time.perf_counter()
            simulation.simulate(self.values, CONTROLLER, self.duration)
            self.best = min(self.best, time.perf_counter() - start)
        return self.duration / self.best


def serve(duration):
    """Child of the baseline: one line ``repeats`` in, the best real-time factor out."""
    timer = Timer(duration)
    print('ready', flush=True)
    for line in sys.stdin:
        print(timer.run(int(line)), flush=True)
    return 0


def python_child(duration, repeats):
    """Child with NUMBA_DISABLE_JIT: print the best real-time factor (nothing to compile)."""
    values = config.load_parameters(overrides=list(SCENARIO))
    best = float('inf')
    for _ in range(repeats):
        start = time.perf_counter()
        simulation.simulate(values, CONTROLLER, duration)
        best = min(best, time.perf_counter() - start)
    print(duration / best)
    return 0


def unpack(revision, directory):
    """Unpack the package and parameters of git ``revision`` into ``directory``."""
    archive = subprocess.run(
        ['git', '-C', str(REPOSITORY), 'archive', '--format=tar', revision, 'edob_hydraulics',
         'params'], check=True, capture_output=True).stdout
    subprocess.run(['tar', '-x', '-C', str(directory)], input=archive, check=True)


def compare(args):
    """Return (working tree's, baseline's) best real-time factors, in interleaved rounds."""
    directory = pathlib.Path(tempfile.mkdtemp(prefix='benchmark_sim_'))
    child = None
    try:
        unpack(args.baseline, directory)
        environment = dict(os.environ, PYTHONPATH=str(directory),
                           EDOB_HYDRAULICS_PARAMS_DIR=str(directory / 'params'),
                           NUMBA_CACHE_DIR=str(directory / 'numba_cache'))
        environment.pop('NUMBA_DISABLE_JIT', None)
        child = subprocess.Popen(
            [sys.executable, os.path.abspath(__file__), '--serve',
             '--duration', str(args.duration)],
            env=environment, cwd=str(directory), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            text=True)
        if child.stdout.readline().strip() != 'ready':
            raise RuntimeError(f'the baseline {args.baseline} did not start')
        timer = Timer(args.duration)
        baseline = current = None
        for _ in range(args.rounds):
            child.stdin.write(f'{args.repeats}\n')
            child.stdin.flush()
            baseline = float(child.stdout.readline())
            current = timer.run(args.repeats)
        return current, baseline
    finally:
        if child is not None:
            child.stdin.close()
            child.wait(timeout=60)
        shutil.rmtree(directory, ignore_errors=True)


def main(argv=None):
    """Print the compiled, the baseline's and the pure-Python real-time factors and ratios."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--duration', type=float, default=20.0,
                        help='simulated time of the compiled runs [s]')
    parser.add_argument('--repeats', type=int, default=5,
                        help='compiled runs per round; the best of all counts')
    parser.add_argument('--rounds', type=int, default=3,
                        help='interleaved rounds of the baseline and the working tree')
    parser.add_argument('--baseline', default='HEAD',
                        help='git revision to compare with (none: no comparison)')
    parser.add_argument('--python-duration', type=float, default=1.0,
                        help='simulated time of the pure-Python runs [s]')
    parser.add_argument('--python-repeats', type=int, default=3,
                        help='pure-Python runs; the best counts')
    parser.add_argument('--child', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--serve', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        return python_child(args.duration, args.repeats)
    if args.serve:
        return serve(args.duration)
    if args.baseline.lower() == 'none':
        compiled, baseline = Timer(args.duration).run(args.repeats * args.rounds), None
    else:
        compiled, baseline = compare(args)
    environment = dict(os.environ, NUMBA_DISABLE_JIT='1')
    child = subprocess.run(
        [sys.executable, os.path.abspath(__file__), '--child',
         '--duration', str(args.python_duration), '--repeats', str(args.python_repeats)],
        env=environment, check=True, capture_output=True, text=True)
    python = float(child.stdout.strip().splitlines()[-1])
    print(f'scenario: {CONTROLLER}, slow trajectory, solenoid on, sample time '
          f'{config.load_parameters()["sample_time"] * 1e3:g} ms')
    runs = f'best of {args.repeats * args.rounds} runs of {args.duration:g} s'
    print(f'compiled (numba):      real-time factor {compiled:10.1f}  ({runs})')
    if baseline is not None:
        print(f'baseline {args.baseline} (numba): real-time factor {baseline:10.1f}  '
              f'({runs}, interleaved with the above)')
        print(f'speed-up over {args.baseline}: {compiled / baseline:.2f}x')
    print(f'pure Python (no JIT):  real-time factor {python:10.3f}  '
          f'(best of {args.python_repeats} runs of {args.python_duration:g} s, '
          'NUMBA_DISABLE_JIT=1)')
    print(f'speed-up of the compiled core: {compiled / python:.0f}x')
    load = ' '.join(f'{value:.2f}' for value in os.getloadavg())
    print(f'load average (1, 5, 15 min): {load} on {os.cpu_count()} CPUs')
    return 0


if __name__ == '__main__':
    sys.exit(main())
