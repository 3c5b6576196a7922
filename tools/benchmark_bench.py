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
The bench at 1 kHz: separate topics, composed topics and the direct loop, side by side.

Usage::

    .venv/bin/python tools/benchmark_bench.py [--duration S] [--runs N] [--out FILE]

Each configuration runs ``edob-run --plant bench --profile rig --params params/rig.yaml``
(the shipped rig params: realtime priority on) against bench_emulator playing the same
``rig`` profile, with the recorder on and, once the bridge is armed, one more process
subscribed to every topic of the graph (as ``ros2 topic echo`` would be), ``--runs`` times
on the machine as it is and ``--runs`` times with one other busy process (a spinning
Python). Per configuration and condition it prints the median of the runs beside the worst:

- deadline misses (the target's view: an armed sample not answered before the next one),
  the round trip p50/p99/max and the age of the measurement each command answered
  (samples, p50/p99/max), from the emulator's summary file, with its own lateness;
- the watchdog trips while armed, and edob-run's two verdicts (loop valid, recording
  complete: samples missing from the bag, messages the publishing queue dropped);
- CPU per process (s of CPU per s of run);
- the last-cycle RMS tracking error, beside ``edob-sim run --profile rig`` of the same
  scenario (the same plant offline);
- whether SCHED_FIFO was granted.

Figures only, no assertion. Check ``uptime`` first: the load average at the start is
printed. Commit the output (``--out docs/benchmarks/bench_<date>.md``) so the figures of
docs/BENCH.md can be traced.
"""

import argparse
import datetime
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.dirname(sys.executable)
sys.path.insert(0, os.path.join(ROOT, 'test'))   # the tests' domain leases
from domains import lease_or_given  # noqa: E402

CONFIGURATIONS = (('separate topics', []), ('composed topics', ['--composed']),
                  ('direct', ['--loop', 'direct']))
CONDITIONS = (('quiet', False), ('one busy process', True))
VERDICT = re.compile(r': (loop valid|recording complete): (yes|NO|not judged): (.*)$')
GRANTED = re.compile(r'realtime_priority: SCHED_FIFO priority \d+ on')
REFUSED = re.compile(r'realtime_priority: SCHED_FIFO priority \d+ refused')
ECHO_ALL = r"""
import sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy
rclpy.init()
node = rclpy.create_node('echo_all')
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                 reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
subscribed, counts = {}, {}
def on(topic):
    def count(message):
        counts[topic] = counts.get(topic, 0) + 1
    return count
from rosidl_runtime_py.utilities import get_message
stop = time.monotonic() + float(sys.argv[1])
while time.monotonic() < stop:
    for topic, types in node.get_topic_names_and_types():
        if topic not in subscribed:
            subscribed[topic] = node.create_subscription(get_message(types[0]), topic,
                                                         on(topic), qos, raw=True)
    rclpy.spin_once(node, timeout_sec=0.5)
print('echo_all:', len(subscribed), 'topics,', sum(counts.values()), 'messages', flush=True)
"""


def _load():
    with open('/proc/loadavg', encoding='ascii') as stream:
        return stream.read().split()[0]


def _cpu_seconds(root):
    """Return ``{pid: (name, cpu s)}`` of process ``root`` and every descendant of it."""
    ticks = os.sysconf('SC_CLK_TCK')
    stats = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat', encoding='ascii', errors='replace') as stream:
                stat = stream.read()
        except OSError:
            continue
        fields = stat[stat.rindex(')') + 2:].split()
        stats[int(entry)] = (stat[stat.index('(') + 1:stat.rindex(')')], int(fields[1]),
                             (int(fields[11]) + int(fields[12])) / ticks)   # ppid, utime+stime
    found, frontier = {}, [root]
    while frontier:
        pid = frontier.pop()
        if pid in stats:
            found[pid] = (stats[pid][0], stats[pid][2])
        frontier += [child for child, (_, parent, _) in stats.items() if parent == pid]
    return found


def _armed(logs):
    """Return whether the bridge's log in ``logs`` says the run started."""
    for name in ('hardware_bridge.log', 'edob_container.log'):
        try:
            with open(os.path.join(logs, name), encoding='utf-8', errors='replace') as stream:
                if 'active: the run starts at sample 0' in stream.read():
                    return True
        except OSError:
            continue
    return False


def _spawn(command, **keywords):
    return subprocess.Popen(command, start_new_session=True, **keywords)


def _end(process):
    for number in (signal.SIGINT, signal.SIGKILL):
        try:
            os.killpg(process.pid, number)
        except ProcessLookupError:
            return
        try:
            process.wait(timeout=5.0)
            return
        except subprocess.TimeoutExpired:
            continue


def _percentiles(summary, key, scale=1.0, unit=''):
    """Return ``[p50, p99, max]`` of ``key`` in the emulator's summary, times ``scale``."""
    values = [summary.get(f'{key}_{name}{unit}') for name in ('p50', 'p99', 'max')]
    return [value * scale if isinstance(value, (int, float)) else None for value in values]


def run_once(extra, busy, duration, scratch, domain, index):
    """Run one configuration once; return its figures."""
    out = os.path.join(scratch, f'run{index}')
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    hog = _spawn([sys.executable, '-c', 'while True: pass']) if busy else None
    echo = None
    command = [os.path.join(BIN, 'edob-run'), '--plant', 'bench', '--profile', 'rig',
               '--params', os.path.join(ROOT, 'params', 'rig.yaml'), '--duration',
               str(duration), '--out', out, '--domain-id', str(domain), *extra]
    run = _spawn(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    cpu = {}
    started = time.monotonic()
    logs = os.path.join(out, 'edobnc', 'logs')
    try:
        while run.poll() is None:
            if echo is None and _armed(logs):
                # Only now: a subscriber more would count as one the bridge waits for.
                echo = _spawn([sys.executable, '-c', ECHO_ALL, str(duration + 30.0)],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for pid, (name, seconds) in _cpu_seconds(run.pid).items():
                cpu[pid] = (name, seconds)
            time.sleep(0.5)
        stdout, stderr = run.communicate()
    finally:
        _end(run)
        if echo is not None:
            _end(echo)
        if hog is not None:
            _end(hog)
    elapsed = time.monotonic() - started
    figures = {'code': run.returncode, 'stderr': stderr.strip().splitlines()[-1:]}
    for line in stdout.splitlines():
        found = VERDICT.search(line)
        if found:
            figures[found[1]] = f'{found[2]}: {found[3]}'
    try:
        with open(os.path.join(logs, 'bench_emulator.json'), encoding='utf-8') as stream:
            figures['target'] = json.load(stream)
    except (OSError, ValueError):
        figures['target'] = {}
    text = ''
    for name in os.listdir(logs) if os.path.isdir(logs) else ():
        with open(os.path.join(logs, name), encoding='utf-8', errors='replace') as stream:
            text += stream.read()
    figures['fifo'] = 'yes' if GRANTED.search(text) else 'refused' if REFUSED.search(text) \
        else 'not asked'
    try:
        with open(os.path.join(out, 'evaluation', 'metrics.json'), encoding='utf-8') as stream:
            figures['metrics'] = json.load(stream)
    except (OSError, ValueError):
        figures['metrics'] = {}
    busiest = {}
    for name, seconds in cpu.values():
        busiest[name] = busiest.get(name, 0.0) + seconds
    figures['cpu'] = {name: seconds / elapsed for name, seconds in busiest.items()
                      if seconds / elapsed >= 0.02}
    return figures


def offline_rms(duration, scratch):
    """Return the last-cycle RMS [m] of ``edob-sim run --profile rig`` of the scenario."""
    out = os.path.join(scratch, 'offline')
    subprocess.run([os.path.join(BIN, 'edob-sim'), 'run', '--controller', 'edobnc',
                    '--profile', 'rig', '--duration', str(duration), '--out', out],
                   capture_output=True, text=True, check=False)
    for root, _, files in os.walk(out):
        for name in files:
            if name.endswith('.json'):
                with open(os.path.join(root, name), encoding='utf-8') as stream:
                    try:
                        data = json.load(stream)
                    except ValueError:
                        continue
                found = _find(data, 'last_cycle_rms_error_m')
                if found is not None:
                    return found
    return None


def _find(data, key):
    if isinstance(data, dict):
        if key in data:
            return data[key]
        for value in data.values():
            found = _find(value, key)
            if found is not None:
                return found
    return None


def _number(value):
    return value if isinstance(value, (int, float)) else None


def _median_worst(values, worst=max):
    values = [value for value in values if value is not None]
    if not values:
        return '-'
    return f'{statistics.median(values):.3g} (worst {worst(values):.3g})'


def _row(name, condition, runs, offline):
    misses = []
    for run in runs:
        target = run['target']
        armed = _number(target.get('armed_samples'))
        missed = _number(target.get('deadline_misses'))
        misses.append(100.0 * missed / armed if armed else None)
    round_trip = [_percentiles(run['target'], 'round_trip', 1e3, '_s') for run in runs]
    age = [_percentiles(run['target'], 'answered_age') for run in runs]
    trips = [_number(run['target'].get('watchdog_trips_armed')) for run in runs]
    late = [100.0 * run['target']['own_late_fraction'] if _number(
        run['target'].get('own_late_fraction')) is not None else None for run in runs]
    rms = [_number(run['metrics'].get('last_cycle_rms_error_m')) for run in runs]
    ratio = [value / offline for value in rms if value is not None and offline]
    cpu = {}
    for run in runs:
        for process, share in run['cpu'].items():
            cpu.setdefault(process, []).append(share)
    return [name, condition, _median_worst(misses),
            ' / '.join(_median_worst([row[index] for row in round_trip]) for index in range(3)),
            ' / '.join(_median_worst([row[index] for row in age]) for index in range(3)),
            _median_worst(trips), _median_worst(late),
            '; '.join(f'{run.get("loop valid", "-")}' for run in runs),
            '; '.join(f'{run.get("recording complete", "-")}' for run in runs),
            ', '.join(f'{process} {statistics.median(shares):.2f}'
                      for process, shares in sorted(cpu.items(), key=lambda item: -max(item[1]))),
            _median_worst([value * 1e3 for value in rms]),
            _median_worst(ratio), ', '.join(sorted({run['fifo'] for run in runs}))]


HEADER = ['configuration', 'condition', 'misses %', 'round trip p50 / p99 / max [ms]',
          'answered age p50 / p99 / max [samples]', 'watchdog trips armed',
          'emulator late %', 'loop valid', 'recording complete', 'CPU s/s per process',
          'last-cycle RMS [mm]', 'RMS / offline', 'SCHED_FIFO']


def main(argv=None):
    """Run every configuration and condition; print the table; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--duration', type=float, default=20.0, help='run time [s]')
    parser.add_argument('--runs', type=int, default=3, help='runs per configuration')
    parser.add_argument('--only', choices=[name for name, _ in CONFIGURATIONS],
                        action='append', help='run only this configuration (repeatable)')
    parser.add_argument('--quiet-only', action='store_true', help='skip the busy condition')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID (default: one leased as the tests lease theirs)')
    parser.add_argument('--out', help='also write the table (markdown) to this file')
    arguments = parser.parse_args(argv)
    load = _load()
    lines = [f'# tools/benchmark_bench.py, {datetime.date.today().isoformat()}', '',
             f'load average at the start: {load}; {os.cpu_count()} cores; '
             f'{arguments.runs} runs of {arguments.duration:g} s each, median (worst); '
             'EDOBNC, paper scenario (slow, solenoid on), --profile rig, params/rig.yaml, '
             'recorder on, one more process subscribed to every topic', '']
    print('\n'.join(lines), flush=True)
    rows = []
    with lease_or_given(arguments.domain_id) as domain, \
            tempfile.TemporaryDirectory(prefix='edob_bench_') as scratch:
        offline = offline_rms(arguments.duration, scratch)
        index = 0
        for name, extra in CONFIGURATIONS:
            if arguments.only and name not in arguments.only:
                continue
            for condition, busy in CONDITIONS:
                if busy and arguments.quiet_only:
                    continue
                runs = []
                for _ in range(arguments.runs):
                    index += 1
                    runs.append(run_once(extra, busy, arguments.duration, scratch, domain,
                                         index))
                rows.append(_row(name, condition, runs, offline))
                print(' | '.join(rows[-1]), flush=True)
    offline_text = f'{offline * 1e3:.4f} mm' if offline else 'not found'
    table = ['| ' + ' | '.join(HEADER) + ' |', '|' + '---|' * len(HEADER)]
    table += ['| ' + ' | '.join(row) + ' |' for row in rows]
    table += ['', f'offline: edob-sim run --profile rig, last-cycle RMS {offline_text}']
    print('\n'.join(table))
    if arguments.out:
        with open(arguments.out, 'w', encoding='utf-8') as stream:
            stream.write('\n'.join(lines + table) + '\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
