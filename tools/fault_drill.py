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
Fault drill of the realtime loop (prints a table, asserts nothing).

Usage::

    .venv/bin/python tools/fault_drill.py [--controller NAME] [--only FAULT ...] [--out DIR]

For each fault of ``edob_hydraulics.fault_drill.FAULTS`` (kill, freeze or restart each node;
kill the recorder) it starts a fresh realtime loop of separate processes, lets it run, injects
the fault, and prints how long until the line that ends it: the plant closing the valve
(``valve at its safe value 0 V``), the controller commanding zero, or the loop picking a
restarted node up; then, for a freeze or a restart, how long until the valve is driven
again. Times are wall-clock stamps of the nodes' own log lines, from one run. Check
``uptime`` first: on a busy machine the figures mean little.
"""

import argparse
import os
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'test'))   # the tests' domain leases

from domains import lease_or_given  # noqa: E402
from edob_hydraulics import fault_drill, node_runs  # noqa: E402


def _milliseconds(seconds):
    return '-' if seconds is None else f'{seconds * 1e3:.0f} ms'


def main(argv=None):
    """Run the drills and print the table; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    names = [fault.name for fault in fault_drill.FAULTS]
    parser.add_argument('--controller', default='edobnc')
    parser.add_argument('--only', nargs='+', choices=names, metavar='FAULT',
                        help='faults to run (default: all): ' + ', '.join(names))
    parser.add_argument('--out', help='keep the logs here (default: a temporary directory)')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID (default: one leased as the tests lease theirs)')
    arguments = parser.parse_args(argv)
    with open('/proc/loadavg', encoding='ascii') as stream:
        print(f'load average: {stream.read().split()[0]}')
    with lease_or_given(arguments.domain_id) as domain, \
            tempfile.TemporaryDirectory(prefix='fault_drill_') as scratch:
        env = node_runs.environment(domain)
        out = arguments.out or scratch
        print(f'{"fault":22} {"ended by":30} {"after":>9} {"driving again":>14}  note')
        for fault in fault_drill.FAULTS:
            if arguments.only and fault.name not in arguments.only:
                continue
            directory = os.path.join(out, fault.name.replace(' ', '_'))
            try:
                outcome = fault_drill.drill(fault, directory, env, arguments.controller)
            except node_runs.RunError as error:
                print(f'{fault.name:22} error: {error}')
                continue
            ended = f'{fault.watch}: {fault.line}'[:30]
            print(f'{fault.name:22} {ended:30} {_milliseconds(outcome.seconds):>9} '
                  f'{_milliseconds(outcome.resumed_seconds):>14}  {outcome.note}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
