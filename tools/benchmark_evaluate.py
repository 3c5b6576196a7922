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
Benchmark of the offline bag evaluation: messages per second on a 10-minute 1 kHz bag.

Usage::

    .venv/bin/python tools/benchmark_evaluate.py [--minutes 10] [--storage mcap|sqlite3]
                                                 [--older]

Simulates EDOBNC on the paper's scenario (``simulation.simulate``) and writes the run as a
contract bag with the package's writer (measurement, joint states, reference, valve command,
estimates, controller state, sliding variable, true load force, 1 kHz; /diagnostics at
1 Hz; /clock, which the evaluation ignores) into a temporary directory; ``--older`` writes
the contract of version 0.1 instead (chamber pressures in place of the measurement). It
then times, over the same bag in the same run:

1. rosbags' reader alone (iterating the raw messages: the floor of any rosbags tool);
2. a plain rosbags loop that deserialises every message (``typestore.deserialize_cdr``);
3. ``bag.read_bag`` (read and decode) and ``evaluation.evaluate`` (align, metrics).

Prints figures; it is not a test (wall-clock times depend on the machine). The last line
checks the evaluated RMS error against ``metrics.summary`` of the simulation.
"""

import argparse
import os
import sys
import tempfile
import time

from edob_hydraulics import bag, evaluation
from edob_hydraulics.bag import contract, writer
from edob_hydraulics.core import config, metrics, simulation
from rosbags.rosbag2 import Reader

SECONDS_PER_MINUTE = 60.0
CONTROLLER = 'edobnc'
REPORT_PERIOD_SAMPLES = 1000


def write_benchmark_bag(path, minutes, storage, older=False):
    """Write the benchmark bag (``older``: the contract of version 0.1); return the run."""
    run = simulation.simulate(config.load_parameters(), CONTROLLER,
                              minutes * SECONDS_PER_MINUTE)
    stamps = run['stamp'][::REPORT_PERIOD_SAMPLES]
    diagnostics = [(int(stamp), {'samples': index * REPORT_PERIOD_SAMPLES,
                                 'deadline_misses': 0}) for index, stamp in enumerate(stamps)]
    last_topic = contract.default_contract().topics['load_force']

    def messages():
        for message in writer.run_messages(run, fast=True, diagnostics=diagnostics,
                                           older=older):
            yield message
            if message[0] == last_topic:
                yield '/clock', writer.CLOCK, message[2], writer.clock_message(message[2])

    writer.write_bag(path, messages(), storage=storage,
                     custom_data=bag.to_custom_data(run.info))
    return run


def _connections(reader):
    names = set(contract.default_contract().topics.values()) | {contract.DIAGNOSTICS_TOPIC}
    return [connection for connection in reader.connections if connection.topic in names]


def time_raw_read(path):
    """Return ``(messages, seconds)`` of iterating the evaluated topics' raw messages."""
    start = time.perf_counter()
    count = 0
    with Reader(path) as reader:
        for _ in reader.messages(connections=_connections(reader)):
            count += 1
    return count, time.perf_counter() - start


def time_deserialize(path):
    """Return ``(messages, seconds)`` of a plain rosbags deserialize loop."""
    typestore = writer.TYPESTORE
    start = time.perf_counter()
    count = 0
    with Reader(path) as reader:
        for connection, _, raw in reader.messages(connections=_connections(reader)):
            typestore.deserialize_cdr(raw, connection.msgtype)
            count += 1
    return count, time.perf_counter() - start


def time_evaluation(path):
    """Return ``(metrics, read seconds, total seconds)`` of read_bag + evaluate."""
    options = evaluation.default_options()
    start = time.perf_counter()
    recording = bag.read_bag(path, options.contract)
    read = time.perf_counter() - start
    result = evaluation.evaluate(recording, options)
    return result.metrics, read, time.perf_counter() - start


def main(argv=None):
    """Write the bag, time the three loops, print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--minutes', type=float, default=10.0, help='bag length [min]')
    parser.add_argument('--storage', choices=sorted(writer.STORAGES), default='mcap')
    parser.add_argument('--older', action='store_true',
                        help='write the contract of version 0.1 (joint states and chamber '
                        'pressures, no measurement topic)')
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='edob-benchmark-') as directory:
        path = os.path.join(directory, 'bag')
        start = time.perf_counter()
        run = write_benchmark_bag(path, args.minutes, args.storage, args.older)
        written = time.perf_counter() - start
        samples = len(run.time)
        size = sum(entry.stat().st_size for entry in os.scandir(path))
        form = 'older contract (0.1)' if args.older else 'measurement topic'
        print(f'bag: {args.minutes:g} min at {1.0 / run.info.sample_time:g} Hz, {samples} '
              f'samples of {run.info.label}, {form}, {args.storage}, {size / 1e6:.0f} MB, '
              f'simulated and written in {written:.1f} s')
        count, raw = time_raw_read(path)
        print(f'messages of the evaluated topics: {count} (plus {samples} /clock, not read)')
        print(f'rosbags reader alone (no decoding):  {count / raw:12,.0f} msg/s  '
              f'({raw:.1f} s)')
        _, plain = time_deserialize(path)
        print(f'rosbags deserialize_cdr loop:        {count / plain:12,.0f} msg/s  '
              f'({plain:.1f} s)')
        found, read, total = time_evaluation(path)
        print(f'edob-evaluate read + decode:         {count / read:12,.0f} msg/s  '
              f'({read:.1f} s)')
        print(f'edob-evaluate read + align + metrics:{count / total:12,.0f} msg/s  '
              f'({total:.1f} s; {plain / total:.1f}x the deserialize loop)')
        check = abs(found['rms_error_m'] - metrics.summary(run)['rms_error_m'])
        print(f'check: {found["samples"]} samples aligned, RMS error off the simulation\'s by '
              f'{check:.1e} m')
    return 0


if __name__ == '__main__':
    sys.exit(main())
