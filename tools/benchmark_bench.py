"""
The bench at 1 kHz: the latency hardware_bridge adds and the loop's misses against the emulator.

Usage::

    .venv/bin/python tools/benchmark_bench.py [--duration S] [--controller NAME]

For each of two configurations, composed (edob_container with hardware_bridge) and separate
processes, it runs ``edob-run --plant bench`` (the bridge against a bench_emulator, realtime,
no evaluation) and prints, from the run's own stop lines:

- the latency the bridge adds, p50 and p99: a datagram in to its measurement published (and
  answered), and a valve command in to its packet sent (hardware_bridge);
- the end-to-end deadline misses at 1 kHz as the target sees them: an armed sample whose
  measurement was not answered before the next sample, and the round trip from measurement
  sent to its answer taken, p50 and p99 (bench_emulator).

One run each, figures only; it asserts nothing. Check ``uptime`` first (the load average is
printed): on a busy machine the figures mean little.
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile

BIN = os.path.dirname(sys.executable)
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                'test'))   # the tests' domain leases
from domains import lease_or_given  # noqa: E402

CONFIGURATIONS = (('composed', ['--composed'], 'edob_container'),
                  ('separate processes', [], 'hardware_bridge'))
BRIDGE = re.compile(r'measurement in to out p50 ([\d.]+) ms, p99 ([\d.]+) ms; '
                    r'command in to out p50 ([\d.]+) ms, p99 ([\d.]+) ms')
TARGET = re.compile(r'deadline misses (\d+) of (\d+) armed samples'
                    r'(?:, round trip p50 ([\d.]+) ms, p99 ([\d.]+) ms)?')


def _last_match(pattern, path):
    with open(path, encoding='utf-8', errors='replace') as stream:
        found = [pattern.search(line) for line in stream]
    found = [match for match in found if match]
    return found[-1] if found else None


def run(name, extra, container, duration, controller, scratch, domain):
    """Run one configuration; return its row of figures (strings)."""
    out = os.path.join(scratch, name.replace(' ', '_'))
    command = [os.path.join(BIN, 'edob-run'), '--plant', 'bench', '--controller', controller,
               '--duration', str(duration), '--no-evaluate', '--out', out,
               '--domain-id', str(domain), *extra]
    done = subprocess.run(command, capture_output=True, text=True, start_new_session=True)
    if done.returncode != 0:
        return [name, f'edob-run failed: {done.stderr.strip()[-200:]}']
    logs = os.path.join(out, controller, 'logs')
    bridge = _last_match(BRIDGE, os.path.join(logs, f'{container}.log'))
    target = _last_match(TARGET, os.path.join(logs, 'bench_emulator.log'))
    row = [name]
    row += [f'{bridge[1]} / {bridge[2]}', f'{bridge[3]} / {bridge[4]}'] if bridge else ['-', '-']
    if target:
        misses, armed = int(target[1]), int(target[2])
        row.append(f'{100.0 * misses / armed:.1f} % of {armed}' if armed else 'never armed')
        row.append(f'{target[3]} / {target[4]}' if target[3] else '-')
    else:
        row += ['-', '-']
    return row


def main(argv=None):
    """Run both configurations and print the table; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--duration', type=float, default=20.0, help='run time [s]')
    parser.add_argument('--controller', default='edobnc')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID (default: one leased as the tests lease theirs)')
    arguments = parser.parse_args(argv)
    with open('/proc/loadavg', encoding='ascii') as stream:
        print(f'load average at the start: {stream.read().split()[0]}')
    header = ['configuration', 'bridge: datagram to published p50 / p99 [ms]',
              'bridge: command to packet p50 / p99 [ms]', 'deadline misses (target)',
              'round trip p50 / p99 [ms]']
    rows = []
    with lease_or_given(arguments.domain_id) as domain, \
            tempfile.TemporaryDirectory(prefix='benchmark_bench_') as scratch:
        for name, extra, container in CONFIGURATIONS:
            rows.append(run(name, extra, container, arguments.duration, arguments.controller,
                            scratch, domain))
    print('| ' + ' | '.join(header) + ' |')
    print('|' + '---|' * len(header))
    for row in rows:
        print('| ' + ' | '.join(row) + ' |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
