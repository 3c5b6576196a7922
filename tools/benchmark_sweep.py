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
Throughput of ``edob-sim sweep``: the batch engine against the per-run one, 1 and 2 workers.

Usage: ``.venv/bin/python tools/benchmark_sweep.py [--runs N] [--duration S]
[--controller NAME] [--baseline REV] [--repeat K] [--large N] [--fake N] [--kill] [--cpu]
[--overhead]``.

One study of N runs of one controller (solenoid on, slow reference, ``--duration``
simulated seconds each; a Monte Carlo over the bulk modulus, so that every run differs) is
run through ``study.run_study``, results file included:

- with the engine (batches sized by the measured cost): 1 and 2 local workers, and a
  2-worker Dask LocalCluster (one thread each);
- with the per-run scheduler of ``--baseline`` (default BASELINE, the last commit before the
  engine: its ``study/execute.py`` loaded beside this one, a ProcessPoolExecutor task and
  ``metrics.summary`` per run): 1 and 2 local workers.

The rate counts the rows from the first to the last, so the start of a pool (spawning,
importing, compiling the loop) is left out; it is printed beside. The reference is
``simulate()`` and the metrics of the study's path (``metrics.scalar_summary``) called in a
plain loop over the same parameters in this process, so the overhead is the engine's alone;
the old path's overhead is against the same loop with ``metrics.summary``. ``--repeat K``
runs everything K times and prints each figure's worst. The load average (``uptime``) is
printed first: the machine is shared.

``--large N`` (e.g. 100000) runs a study of N runs of 1 s on 2 local workers instead: wall
time, peak memory of the client and of a worker, the time a resume takes to read the
results file and to write its first new row (the last 1 % of rows removed), the report's
time, and runs.parquet. ``--fake N`` runs N items of 1 ms of busy work through the engine
on a 2-worker Dask LocalCluster, with a results file: the cluster section's measured
simulation. ``--kill`` runs the 2-worker study again, killing one worker halfway. ``--cpu``
gives CPU time per run (which a shared machine moves little, unlike wall time): the plain
loop, what a worker does per run, and the client's share. ``--overhead`` measures the
1-worker overhead alone (the plain loop, then the sweep, ``--repeat`` times, nothing in
between) with the worker's busy fraction. Prints figures only; it is not a test.
"""

import argparse
import importlib.util
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time

from edob_hydraulics import study
from edob_hydraulics.core import metrics, simulation
from edob_hydraulics.study import engine, execute

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BASELINE = 'ec0bc56'   # the per-run scheduler (ProcessPoolExecutor, metrics.summary)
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
FAKE_SECONDS = 1e-3   # [s] of busy work per fake item


def load_average():
    """Return ``uptime``'s line."""
    return subprocess.run(['uptime'], capture_output=True, text=True, check=False).stdout.strip()


def plain_loop(runs, summary):
    """Return the seconds per run of simulate() and ``summary`` in a loop (after a warm-up)."""
    values = [study.run_parameters(run) for run in runs]
    names = runs[0].metrics
    simulation.simulate(values[0], runs[0].controller, runs[0].duration)
    start = time.perf_counter()
    for run, parameters in zip(runs, values):
        summary(simulation.simulate(parameters, run.controller, run.duration), names)
    return (time.perf_counter() - start) / len(runs)


def cpu_figures(loaded):
    """
    Return CPU seconds per run (``time.process_time``, which a shared machine moves little).

    ``plain``: simulate() and scalar_summary in a loop; ``worker``: ``run_one`` in a loop,
    what a worker does per run (the parameters checked, the row made); ``client``: the
    sweep's own process per run during a study on 2 local workers (rows received and
    written); ``old worker``: the old path's per-run work (``metrics.summary``).
    """
    runs = study.plan_runs(loaded)
    values = [study.run_parameters(run) for run in runs]
    execute.run_one(runs[0])
    figures = {}
    start = time.process_time()
    for run, parameters in zip(runs, values):
        metrics.scalar_summary(simulation.simulate(parameters, run.controller, run.duration),
                               run.metrics)
    figures['plain'] = (time.process_time() - start) / len(runs)
    start = time.process_time()
    for run in runs:
        execute.run_one(run)
    figures['worker'] = (time.process_time() - start) / len(runs)
    start = time.process_time()
    for run in runs:
        row = metrics.summary(simulation.simulate(study.run_parameters(run), run.controller,
                                                  run.duration))
        execute.result_row(run, 'ok', metrics.json_ready({name: row[name]
                                                          for name in run.metrics}))
    figures['old worker'] = (time.process_time() - start) / len(runs)
    with tempfile.TemporaryDirectory() as scratch:
        stamps = []
        study.run_study(loaded, os.path.join(scratch, 'out'), workers=2, progress=False,
                        on_row=lambda row: stamps.append(time.process_time()))
        # The client's CPU from the first row to the last: the pool's start left out.
        figures['client'] = (stamps[-1] - stamps[0]) / max(1, len(stamps) - 1)
    return figures


def main_cpu(args):
    """Print the CPU figures per run and the overheads they give."""
    with tempfile.TemporaryDirectory() as scratch:
        path = os.path.join(scratch, 'benchmark.yaml')
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(STUDY.format(duration=args.duration, controller=args.controller,
                                      runs=args.runs))
        figures = cpu_figures(study.load_study(path))
    plain = figures['plain']
    for name, value in figures.items():
        share = value / plain * 100.0 - (0.0 if name == 'client' else 100.0)
        print(f'  CPU per run, {name + ":":12s} {value * 1e3:7.3f} ms ({share:+.1f} % of the '
              'plain loop)')
    print(f'  engine overhead in CPU, worker and client together: '
          f'{(figures["worker"] + figures["client"] - plain) / plain * 100:+.1f} %')


def old_execute(revision, path=None):
    """Return the ``study/execute.py`` of ``revision`` (or the file ``path``) as a module."""
    if path:
        with open(path, encoding='utf-8') as stream:
            source = stream.read()
    else:
        source = subprocess.run(['git', '-C', ROOT, 'show', f'{revision}:edob_hydraulics/study/'
                                 'execute.py'], capture_output=True, text=True,
                                check=True).stdout
    directory = tempfile.mkdtemp(prefix='edob-baseline-')
    path = os.path.join(directory, 'edob_baseline_execute.py')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(source)
    sys.path.insert(0, directory)   # the spawned workers import it by name
    spec = importlib.util.spec_from_file_location('edob_baseline_execute', path)
    module = importlib.util.module_from_spec(spec)
    sys.modules['edob_baseline_execute'] = module
    spec.loader.exec_module(module)
    return module


def sweep_rate(run_study, loaded, directory, **where):
    """Return ``(runs/s from the first row to the last, seconds from start to first row)``."""
    stamps = []
    os.makedirs(directory)
    start = time.perf_counter()
    outcome = run_study(loaded, directory, progress=False,
                        on_row=lambda row: stamps.append(time.perf_counter()), **where)[0]
    if outcome.failed:
        raise SystemExit(f'{outcome.failed} runs failed')
    return (len(stamps) - 1) / (stamps[-1] - stamps[0]), stamps[0] - start


def throughput(args, scratch, loaded, baseline):
    """Measure every configuration once; return ``{name: runs/s}`` and the plain loops."""
    runs = study.plan_runs(loaded)
    per_run = plain_loop(runs, metrics.scalar_summary)
    per_run_old = plain_loop(runs, lambda run, names: metrics.summary(run))
    figures = {'plain loop (scalar_summary)': 1.0 / per_run,
               'plain loop (summary)': 1.0 / per_run_old}
    starts = {}
    from distributed import LocalCluster
    configurations = [('batches, 1 local worker', study.run_study, {'workers': 1}),
                      ('batches, 2 local workers', study.run_study, {'workers': 2}),
                      ('per run (old), 1 local worker', baseline.run_study, {'workers': 1}),
                      ('per run (old), 2 local workers', baseline.run_study, {'workers': 2})]
    for name, run_study, where in configurations:
        directory = os.path.join(scratch, name.replace(' ', '_').replace(',', ''))
        figures[name], starts[name] = sweep_rate(run_study, loaded, directory, **where)
    for name, run_study in (('batches, 2-worker LocalCluster', study.run_study),
                            ('per run (old), 2-worker LocalCluster', baseline.run_study)):
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster:
            directory = os.path.join(scratch, name.replace(' ', '_').replace(',', ''))
            figures[name], starts[name] = sweep_rate(run_study, loaded, directory,
                                                     scheduler=cluster.scheduler_address)
    return figures, starts


def ratios(figures):
    """Return the derived figures of one measurement."""
    one = figures['batches, 1 local worker']
    old = figures['per run (old), 1 local worker']
    plain = figures['plain loop (scalar_summary)']
    plain_old = figures['plain loop (summary)']
    return {
        'overhead, 1 worker against the plain loop [%]': (plain / one - 1.0) * 100.0,
        'overhead (old), 1 worker against its plain loop [%]': (plain_old / old - 1.0) * 100.0,
        '2 local workers / 1': figures['batches, 2 local workers'] / one,
        '2-worker LocalCluster / 1 local worker': figures['batches, 2-worker LocalCluster'] / one,
        '(old) 2 local workers / 1': figures['per run (old), 2 local workers'] / old,
        '(old) 2-worker LocalCluster / 1 local worker':
            figures['per run (old), 2-worker LocalCluster'] / old,
        'batches / per run, 1 local worker': one / old,
        'batches / per run, 2 local workers':
            figures['batches, 2 local workers'] / figures['per run (old), 2 local workers'],
    }


def _worst(name, values):
    if 'overhead' in name:
        return max(values)
    return min(values)


def main_throughput(args):
    """Print the rates and the ratios of ``args.repeat`` measurements, and their worst."""
    baseline = old_execute(args.baseline, args.baseline_file)
    measured = []
    for repeat in range(args.repeat):
        with tempfile.TemporaryDirectory() as scratch:
            path = os.path.join(scratch, 'benchmark.yaml')
            with open(path, 'w', encoding='utf-8') as stream:
                stream.write(STUDY.format(duration=args.duration, controller=args.controller,
                                          runs=args.runs))
            loaded = study.load_study(path)
            figures, starts = throughput(args, scratch, loaded, baseline)
        derived = ratios(figures)
        measured.append((figures, derived))
        print(f'--- measurement {repeat + 1} of {args.repeat} ({load_average()})')
        for name, value in figures.items():
            start = f'  (start {starts[name]:.1f} s)' if name in starts else ''
            print(f'  {name + ":":40s} {value:8.1f} runs/s{start}')
        for name, value in derived.items():
            print(f'  {name + ":":55s} {value:+7.1f}' if '%' in name
                  else f'  {name + ":":55s} {value:7.2f}x')
    if args.repeat > 1:
        print(f'--- worst of {args.repeat}')
        for name in measured[0][0]:
            print(f'  {name + ":":40s} {min(m[0][name] for m in measured):8.1f} runs/s')
        for name in measured[0][1]:
            value = _worst(name, [m[1][name] for m in measured])
            print(f'  {name + ":":55s} {value:+7.1f}' if '%' in name
                  else f'  {name + ":":55s} {value:7.2f}x')


def _peak_mib(who):
    return resource.getrusage(who).ru_maxrss / 1024.0


def main_large(args):
    """Run a study of ``args.large`` runs of 1 s on 2 workers; print its figures."""
    with tempfile.TemporaryDirectory() as scratch:
        path = os.path.join(scratch, 'large.yaml')
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(STUDY.format(duration=1.0, controller=args.controller,
                                      runs=args.large))
        loaded = study.load_study(path)
        out = os.path.join(scratch, 'out')
        start = time.perf_counter()
        outcome, _, rows = study.run_study(loaded, out, workers=2, progress=args.progress)
        wall = time.perf_counter() - start
        print(f'{args.large} runs of 1 s ({args.controller}), 2 local workers: {wall:.1f} s, '
              f'{outcome.computed / wall:.0f} runs/s including the start; {outcome.ok} ok, '
              f'{outcome.failed} failed')
        print(f'peak memory: client {_peak_mib(resource.RUSAGE_SELF):.0f} MiB, largest worker '
              f'{_peak_mib(resource.RUSAGE_CHILDREN):.0f} MiB')
        results = os.path.join(out, study.RESULTS_FILE)
        print(f'results file: {os.path.getsize(results) / 2 ** 20:.1f} MiB; runs.parquet: '
              + (f'{os.path.getsize(outcome.parquet) / 2 ** 20:.1f} MiB' if outcome.parquet
                 else 'not written (no pyarrow)'))
        start = time.perf_counter()
        report = study.write_report(loaded, study.Plan(loaded), rows, out)
        print(f'report: {time.perf_counter() - start:.1f} s '
              f'({len(os.listdir(os.path.join(out, study.FIGURES_DIR)))} figures), {report}')
        # Resume: remove the last 1 % of the rows, as a kill would leave the file.
        with open(results, 'rb') as stream:
            lines = stream.readlines()
        kept = len(lines) - max(1, len(lines) // 100)
        with open(results, 'wb') as stream:
            stream.writelines(lines[:kept])
        del lines
        start = time.perf_counter()
        execute.ResultsFile(results, names=loaded.metrics).close()
        study.Plan(loaded).ids()
        read = time.perf_counter() - start
        stamps = []
        start = time.perf_counter()
        outcome, _, _ = study.run_study(loaded, out, workers=2, progress=False,
                                        on_row=lambda row: stamps.append(time.perf_counter()))
        print(f'resume of {kept} rows: the file read and the plan made in {read:.1f} s, the '
              f"first new row after {stamps[0] - start:.1f} s (the pool's start included), "
              f'{outcome.computed} runs in {time.perf_counter() - start:.1f} s')


class FakeItem:
    """An item of the fake study: its id only."""

    __slots__ = ('run_id',)

    def __init__(self, run_id):
        self.run_id = run_id


def fake_work(item):
    """Busy-wait FAKE_SECONDS; return a small row."""
    end = time.perf_counter() + FAKE_SECONDS
    while time.perf_counter() < end:
        pass
    return {'run_id': item.run_id, 'status': 'ok', 'metrics': {'x': 1.0}}


def main_fake(args):
    """Run ``args.fake`` items of 1 ms on a 2-worker Dask LocalCluster; print the figures."""
    from distributed import LocalCluster
    with tempfile.TemporaryDirectory() as scratch, LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True,
            dashboard_address=None) as cluster:
        path = os.path.join(scratch, 'runs.jsonl')
        items = (FakeItem(f'{index:012d}') for index in range(args.fake))
        start = time.perf_counter()
        batches = 0
        sizes = []
        with execute.ResultsFile(path) as results, engine.DaskCluster(
                cluster.scheduler_address, fake_work, execute.failed_item) as running:
            for batch in running.results(items, args.fake):
                results.extend([row for _, row in batch])
                batches += 1
                sizes.append(len(batch))
        wall = time.perf_counter() - start
        ideal = args.fake * FAKE_SECONDS / 2
        print(f'{args.fake} items of {FAKE_SECONDS * 1e3:g} ms on a 2-worker LocalCluster: '
              f'{wall:.1f} s ({args.fake / wall:.0f} items/s; {ideal / wall * 100:.0f} % of '
              f'the ideal {ideal:.0f} s), {batches} batches (median '
              f'{sorted(sizes)[len(sizes) // 2]} items), results file '
              f'{os.path.getsize(path) / 2 ** 20:.0f} MiB, client peak '
              f'{_peak_mib(resource.RUSAGE_SELF):.0f} MiB')


def main_kill(args):
    """Run the study on 2 local workers, killing one halfway; print what it lost."""
    with tempfile.TemporaryDirectory() as scratch:
        path = os.path.join(scratch, 'kill.yaml')
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(STUDY.format(duration=args.duration, controller=args.controller,
                                      runs=args.runs))
        loaded = study.load_study(path)
        out = os.path.join(scratch, 'out')
        pools = []
        original = engine.LocalPool.__enter__

        def remember(pool):
            pools.append(pool)
            return original(pool)

        engine.LocalPool.__enter__ = remember
        seen = []

        def on_row(row):
            seen.append(time.perf_counter())
            if len(seen) == args.runs // 2:
                os.kill(pools[0].pool[0].process.pid, signal.SIGKILL)

        start = time.perf_counter()
        outcome, runs, _ = study.run_study(loaded, out, workers=2, progress=False,
                                           on_row=on_row)
        wall = time.perf_counter() - start
        engine.LocalPool.__enter__ = original
        written, _ = study.read_rows(os.path.join(out, study.RESULTS_FILE))
        ids = [row['run_id'] for row in written]
        print(f'killed-worker run: {args.runs} runs on 2 local workers, one worker SIGKILLed '
              f'at row {args.runs // 2}: {outcome.ok} ok, {outcome.failed} failed, '
              f'{len(ids)} rows for {len(set(ids))} runs (each once: {len(ids) == len(set(ids))}'
              f'), {pools[0].deaths} worker replaced, {wall:.1f} s in all')


def main_overhead(args):
    """
    Print the 1-worker overhead measured alone: plain loop, then the sweep, ``repeat`` times.

    No other configuration runs in between (no 2-worker pool, no LocalCluster before it), and
    the worker's own time in its batches is summed (``Batches.measured``): its busy fraction
    of the wall time between the first and the last batch says whether it ever waited.
    """
    measured = engine.Batches.measured
    batches = []

    def remember(sizing, count, seconds):
        batches.append((count, seconds, time.perf_counter()))
        return measured(sizing, count, seconds)

    engine.Batches.measured = remember
    overheads = []
    try:
        for repeat in range(args.repeat):
            with tempfile.TemporaryDirectory() as scratch:
                path = os.path.join(scratch, 'benchmark.yaml')
                with open(path, 'w', encoding='utf-8') as stream:
                    stream.write(STUDY.format(duration=args.duration,
                                              controller=args.controller, runs=args.runs))
                loaded = study.load_study(path)
                plain = 1.0 / plain_loop(study.plan_runs(loaded), metrics.scalar_summary)
                batches.clear()
                rate, _ = sweep_rate(study.run_study, loaded, os.path.join(scratch, 'out'),
                                     workers=1)
            busy = sum(seconds for _, seconds, _ in batches[1:])
            span = batches[-1][2] - batches[0][2]
            in_batches = sum(count for count, _, _ in batches[1:]) / busy
            overheads.append(100.0 * (plain / rate - 1.0))
            print(f'--- {repeat + 1} of {args.repeat} ({load_average()}): plain loop '
                  f'{plain:.1f} runs/s, 1 worker {rate:.1f} runs/s, overhead '
                  f'{overheads[-1]:+.1f} %; the worker busy {100.0 * busy / span:.1f} % of '
                  f'the time, {in_batches:.1f} runs/s inside its batches')
    finally:
        engine.Batches.measured = measured
    ordered = sorted(overheads)
    print(f'overhead of 1 worker, median of {len(ordered)}: '
          f'{ordered[len(ordered) // 2]:+.1f} %, worst {ordered[-1]:+.1f} %')


def main(argv=None):
    """Print the load average and the figures asked for."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--runs', type=int, default=2000, help='runs per configuration')
    parser.add_argument('--duration', type=float, default=2.0,
                        help='simulated time per run [s]')
    parser.add_argument('--controller', default='edobnc')
    parser.add_argument('--baseline', default=BASELINE, help='the per-run code to compare')
    parser.add_argument('--baseline-file', help="the baseline's execute.py, instead of git")
    parser.add_argument('--repeat', type=int, default=1, help='measurements (the worst shown)')
    parser.add_argument('--large', type=int, help='run one study of this many 1 s runs')
    parser.add_argument('--fake', type=int, help='items of 1 ms fake work on a LocalCluster')
    parser.add_argument('--kill', action='store_true', help='the killed-worker run')
    parser.add_argument('--cpu', action='store_true',
                        help='CPU time per run: the plain loop, a worker, the client')
    parser.add_argument('--progress', action='store_true', help='progress bar (--large)')
    parser.add_argument('--overhead', action='store_true',
                        help='the 1-worker overhead alone, against the plain loop')
    args = parser.parse_args(argv)
    print(f'load at start: {load_average()}  ({os.cpu_count()} cores)')
    if args.large:
        main_large(args)
    elif args.fake:
        main_fake(args)
    elif args.kill:
        main_kill(args)
    elif args.cpu:
        main_cpu(args)
    elif args.overhead:
        main_overhead(args)
    else:
        print(f'{args.runs} runs of {args.controller}, {args.duration:g} s simulated each; '
              f'baseline {args.baseline}')
        main_throughput(args)
    print(f'load at end: {load_average()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
