"""
Throughput of ``edob-sim sweep``: runs/s on 1 and 2 local workers and a 2-worker Dask cluster.

Usage: ``.venv/bin/python tools/benchmark_sweep.py [--runs N] [--duration S]
[--controller NAME]``.

One study of N runs of one controller (solenoid on, slow reference, ``--duration``
simulated seconds each; a Monte Carlo over the bulk modulus, so that every run differs) is
run three times through ``study.run_study``, results file included: with 1 local worker,
with 2, and on a 2-worker Dask LocalCluster (one thread each). The rate counts the rows
from the first to the last, so the start of the pool (spawning, importing, compiling the
loop) is left out; it is printed beside. The reference is ``simulate()`` called in a plain
loop over the same parameters in this process; the overhead per run is the 1-worker time
per run over that. The load average (``uptime``) is printed first: the machine is shared.
Prints figures only; it is not a test.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

from edob_hydraulics import study
from edob_hydraulics.core import simulation

STUDY = """
name: benchmark
base: {{duration: {duration}, set: {{load.solenoid_on: true, trajectory.kind: slow}}}}
controllers: [{controller}]
vary:
  monte_carlo:
    seed: 1
    samples: {runs}
    parameters:
      hydraulics.bulk_modulus: {{distribution: uniform, low: 8.0e8, high: 1.2e9}}
metrics: [rms_error_m, max_abs_error_m, valve_saturated_fraction]
"""


def plain_loop(runs):
    """Return the seconds per run of simulate() called in a loop (after a warm-up run)."""
    values = [study.run_parameters(run) for run in runs]
    simulation.simulate(values[0], runs[0].controller, runs[0].duration)
    start = time.perf_counter()
    for run, parameters in zip(runs, values):
        simulation.simulate(parameters, run.controller, run.duration)
    return (time.perf_counter() - start) / len(runs)


def sweep_rate(loaded, directory, **where):
    """Return ``(runs/s from the first row to the last, seconds from start to first row)``."""
    stamps = []
    start = time.perf_counter()
    outcome, _, _ = study.run_study(loaded, directory, progress=False,
                                    on_row=lambda row: stamps.append(time.perf_counter()),
                                    **where)
    if outcome.failed:
        raise SystemExit(f'{outcome.failed} runs failed')
    return (len(stamps) - 1) / (stamps[-1] - stamps[0]), stamps[0] - start


def main(argv=None):
    """Print the load average, the rates, the scaling ratio and the overhead per run."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--runs', type=int, default=80, help='runs per configuration')
    parser.add_argument('--duration', type=float, default=10.0,
                        help='simulated time per run [s]')
    parser.add_argument('--controller', default='edobnc')
    args = parser.parse_args(argv)
    uptime = subprocess.run(['uptime'], capture_output=True, text=True, check=False).stdout
    print(f'load at start: {uptime.strip()}  ({os.cpu_count()} cores)')
    from distributed import LocalCluster
    with tempfile.TemporaryDirectory() as scratch:
        path = os.path.join(scratch, 'benchmark.yaml')
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(STUDY.format(duration=args.duration, controller=args.controller,
                                      runs=args.runs))
        loaded = study.load_study(path)
        runs = study.plan_runs(loaded)
        per_run = plain_loop(runs)
        print(f'{args.runs} runs of {args.controller}, {args.duration:g} s simulated each')
        print(f'plain loop of simulate():      {1.0 / per_run:7.2f} runs/s '
              f'({per_run * 1e3:.1f} ms per run)')
        rates = {}
        for name, where in (('1 local worker', {'workers': 1}),
                            ('2 local workers', {'workers': 2})):
            directory = os.path.join(scratch, name.replace(' ', '_'))
            os.makedirs(directory)
            rates[name], startup = sweep_rate(loaded, directory, **where)
            print(f'sweep, {name + ":":22s} {rates[name]:7.2f} runs/s (start {startup:.1f} s)')
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster:
            directory = os.path.join(scratch, 'dask')
            os.makedirs(directory)
            rates['dask'], startup = sweep_rate(loaded, directory,
                                                scheduler=cluster.scheduler_address)
        print(f'sweep, 2-worker LocalCluster:  {rates["dask"]:7.2f} runs/s '
              f'(start {startup:.1f} s)')
    one = rates['1 local worker']
    print(f'scaling, 2 local workers / 1:  {rates["2 local workers"] / one:.2f}x '
          f'(LocalCluster / 1 worker: {rates["dask"] / one:.2f}x)')
    print(f'overhead per run, 1 worker against the plain loop: '
          f'{(1.0 / one - per_run) / per_run * 100:+.1f} % '
          f'({(1.0 / one - per_run) * 1e3:+.2f} ms)')
    uptime = subprocess.run(['uptime'], capture_output=True, text=True, check=False).stdout
    print(f'load at end: {uptime.strip()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
