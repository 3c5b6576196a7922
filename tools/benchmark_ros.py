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
Benchmark of the 1 kHz loop through ROS (a benchmark: it prints figures, asserts nothing).

Usage::

    .venv/bin/python tools/benchmark_ros.py [--lockstep-duration S] [--realtime-duration S]
        [--old-rev REV] [--only NAME ...]

Runs EDOBNC (slow trajectory, solenoid on) with edob-run and the recorder, in each
configuration below, one after the other in one run, and prints per configuration:
lockstep throughput (plant_sim's samples per second of wall time), or in realtime the
deadline misses, the state-to-command latency p50 / p99 / max, the timer overruns and the
sample rate the plant achieved (its realtime summary), and the CPU each process used
(/proc, over its life). Ratios are against the old path.

- ``old``: the code at ``--old-rev`` (the figures of docs/BENCHMARKS.md: the per-message
  structure of 2026-12-13, SingleThreadedExecutor, the measurement in two messages, message
  objects, every node on /clock), checked out into a temporary git worktree; left out without
  ``--old-rev``;
- ``separate-single``: today's topics and bytes, SingleThreadedExecutor, separate processes;
- ``separate``: the same with the EventsExecutor (the default);
- ``composed``: plant, observer, controller and recorder in one process (edob_container),
  EventsExecutor;
- ``separate-fifo``, ``composed-fifo``: the same with ``realtime_priority=20`` (SCHED_FIFO for
  the plant and the controller; needs root or CAP_SYS_NICE).

Check ``uptime`` first: on a busy machine the figures mean little.
"""

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'test'))   # the tests' domain leases
from domains import lease_or_given  # noqa: E402

BIN = os.path.dirname(sys.executable)
CLOCK_TICKS = os.sysconf('SC_CLK_TCK')
POLL = 0.2            # [s] between CPU samples
CONFIGURATIONS = {
    'old': {'old': True},
    'separate-single': {'set': ['executor=single_threaded']},
    'separate': {},
    'separate-fifo': {'set': ['realtime_priority=20']},
    'composed': {'composed': True},
    'composed-fifo': {'composed': True, 'set': ['realtime_priority=20']},
}
REALTIME_KEYS = ('samples', 'achieved_sample_rate_hz', 'sample_overruns', 'deadline_misses',
                 'deadline_miss_percent', 'latency_p50_ms', 'latency_p99_ms', 'latency_max_ms')


def _cpu_seconds(pid):
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as stream:
            fields = stream.read().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
    except (OSError, IndexError, ValueError):
        return None


def _children(pid):
    try:
        with open(f'/proc/{pid}/task/{pid}/children', encoding='ascii') as stream:
            return [int(child) for child in stream.read().split()]
    except OSError:
        return []


def _name(pid):
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as stream:
            words = stream.read().split(b'\0')
    except OSError:
        return None
    for word in words[:3]:
        base = os.path.basename(word.decode(errors='replace'))
        if base and not base.startswith('python'):
            return base
    return None


def run(name, configuration, mode, duration, scratch, domain, worktree, attempts=2):
    """Run a configuration with edob-run, once more if it fails; return its log and CPU use."""
    for attempt in range(attempts):
        try:
            return _run(name, configuration, mode, duration, scratch, domain, worktree)
        except RuntimeError as error:
            print(f'  ({error}{"; once more" if attempt + 1 < attempts else ""})', flush=True)
    raise SystemExit(f'{name} {mode}: edob-run failed {attempts} times')


def _run(name, configuration, mode, duration, scratch, domain, worktree):
    out = tempfile.mkdtemp(prefix=f'{name}-{mode}-', dir=scratch)
    os.rmdir(out)   # edob-run makes it
    command = [os.path.join(BIN, 'edob-run'), '--clock-mode', mode, '--duration',
               str(duration), '--out', out, '--no-evaluate']
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    if configuration.get('old'):
        command = [sys.executable, '-m', 'edob_hydraulics.cli.run'] + command[1:]
        env.update(PYTHONPATH=worktree,
                   EDOB_HYDRAULICS_PARAMS_DIR=os.path.join(worktree, 'params'))
    if configuration.get('composed'):
        command.append('--composed')
    for assignment in configuration.get('set', ()):
        command += ['--set', assignment]
    # The old code's directory as the working one: ``python -m`` looks there first.
    launcher = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True,
                                cwd=worktree if configuration.get('old') else scratch)
    cpu, first = {}, {}
    while launcher.poll() is None:
        for child in _children(launcher.pid):
            process = _name(child)
            seconds = _cpu_seconds(child)
            if process and seconds is not None:
                first.setdefault(process, time.monotonic())
                cpu[process] = (seconds, time.monotonic() - first[process])
        time.sleep(POLL)
    if launcher.returncode != 0:
        raise RuntimeError(f'{name} {mode}: edob-run failed: {launcher.stderr.read().strip()}')
    logs = os.path.join(out, 'edobnc', 'logs')
    text = ''
    for log in sorted(os.listdir(logs)):
        if log.startswith(('plant_sim', 'edob_container')):
            with open(os.path.join(logs, log), encoding='utf-8') as stream:
                text += stream.read()
    return text, cpu


def throughput(log):
    """Return plant_sim's samples per second of wall time, or None."""
    found = re.findall(r'([0-9.]+) samples/s of wall time', log)
    return float(found[-1]) if found else None


def realtime_figures(log):
    """Return plant_sim's realtime summary as a dict."""
    lines = [text for text in log.splitlines() if 'realtime summary' in text]
    return dict(re.findall(r'(\w+)=([^,\s]+)', lines[-1].split('realtime summary:')[1])) \
        if lines else {}


def _cpu_text(cpu):
    return ', '.join(f'{process} {100.0 * seconds / max(wall, 1e-9):.0f} %'
                     for process, (seconds, wall) in sorted(cpu.items()))


def main():
    """Run the configurations and print their figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--lockstep-duration', type=float, default=10.0)
    parser.add_argument('--realtime-duration', type=float, default=20.0)
    parser.add_argument('--old-rev', help="the baseline revision of the 'old' configuration "
                        '(given, or that configuration is left out)')
    parser.add_argument('--only', nargs='+', choices=sorted(CONFIGURATIONS))
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID (default: one leased as the tests lease theirs)')
    arguments = parser.parse_args()
    with lease_or_given(arguments.domain_id) as arguments.domain_id:
        _benchmark(arguments)


def _benchmark(arguments):
    names = arguments.only or [name for name in CONFIGURATIONS
                               if name != 'old' or arguments.old_rev]
    if 'old' in names and not arguments.old_rev:
        raise SystemExit("benchmark_ros: error: the 'old' configuration needs --old-rev REV")
    with open('/proc/loadavg', encoding='ascii') as stream:
        print(f'load average at the start: {stream.read().split()[0]}, {os.cpu_count()} cores')
    scratch = tempfile.mkdtemp(prefix='benchmark-ros-')
    worktree = os.path.join(scratch, 'old')
    try:
        if 'old' in names:
            subprocess.run(['git', '-C', ROOT, 'worktree', 'add', '--detach', worktree,
                            arguments.old_rev], check=True, capture_output=True)
        lockstep, realtime = {}, {}
        for name in names:
            configuration = CONFIGURATIONS[name]
            run(name, configuration, 'lockstep', 1.0, scratch, arguments.domain_id,
                worktree)   # warm-up: the numba cache of this code
            log, cpu = run(name, configuration, 'lockstep', arguments.lockstep_duration,
                           scratch, arguments.domain_id, worktree)
            lockstep[name] = throughput(log)
            print(f'lockstep {name:16s} {lockstep[name] or 0.0:8.1f} samples/s   CPU: '
                  f'{_cpu_text(cpu)}', flush=True)
        for name in names:
            log, cpu = run(name, CONFIGURATIONS[name], 'realtime', arguments.realtime_duration,
                           scratch, arguments.domain_id, worktree)
            realtime[name] = realtime_figures(log)
            figures = '  '.join(f'{key} {realtime[name].get(key, "n/a")}'
                                for key in REALTIME_KEYS)
            print(f'realtime {name:16s} {figures}   CPU: {_cpu_text(cpu)}', flush=True)
        if 'old' in names and lockstep.get('old'):
            for name in names:
                if name != 'old' and lockstep.get(name):
                    print(f'lockstep {name} / old: {lockstep[name] / lockstep["old"]:.2f}')
    finally:
        if os.path.isdir(worktree):
            subprocess.run(['git', '-C', ROOT, 'worktree', 'remove', '--force', worktree],
                           capture_output=True)
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == '__main__':
    main()
