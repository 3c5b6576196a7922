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
``edob-evaluate``: offline evaluation of rosbag2 recordings of the cylinder (no rclpy).

Usage::

    edob-evaluate BAG [BAG ...] --out DIR [--label LABEL ...] [--csv]
                  [--params FILE] [--max-command V] [--period S] [--force]

One bag: ``DIR/metrics.json`` and the PNG figures (``DIR/samples.csv`` with ``--csv``).
Several bags: the same in ``DIR/<bag name>/`` for each, plus ``DIR/comparison.json``,
``DIR/REPORT.md`` and the overlaid error plots (:mod:`edob_hydraulics.evaluation.output`
writes them all or nothing), and ``DIR/.edob-evaluate.json``, the manifest of the files it
wrote. ``--force`` replaces only such an output (a directory holding anything else is
refused), and ``--out`` may never be, contain or lie inside a BAG. Bad input prints one line
``edob-evaluate: error: <reason>`` on stderr and exits with status 2.
"""

import argparse
import math
import os
import sys

from edob_hydraulics.cli import parsing
from edob_hydraulics.cli.parsing import OneLineParser
from edob_hydraulics.errors import EdobError, UsageError
from edob_hydraulics.evaluation import output, report, settings

PROG = 'edob-evaluate'
EXIT_OK = 0
EXIT_BAD_INPUT = parsing.EXIT_USAGE
EXIT_INTERRUPTED = 130
PARTIAL_PREFIX = output.PARTIAL_PREFIX
MANIFEST = output.MANIFEST


def _number(text, accept, wanted):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not (math.isfinite(value) and accept(value)):
        raise argparse.ArgumentTypeError(f'{text!r} must be {wanted}')
    return value


def _positive(text):
    return _number(text, lambda value: value > 0.0, 'a positive number')


def _non_negative(text):
    return _number(text, lambda value: value >= 0.0, '0 or a positive number')


def build_parser():
    """Return the command-line parser."""
    parser = OneLineParser(prog=PROG, description='Evaluate rosbag2 recordings of the '
                           'cylinder: tracking error, per-cycle figures, saturation, pressures, '
                           'estimates, missing samples, figures; and compare several runs.')
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='rosbag2 bag directory (mcap or sqlite3), or a bare .mcap/.db3')
    parser.add_argument('--out', required=True, metavar='DIR',
                        help='output directory (created; must be empty unless --force; '
                        'never a BAG, inside one or holding one)')
    parser.add_argument('--label', action='append', metavar='LABEL',
                        help='label of a bag, once per bag in order (default: the controller '
                        'the bag records, or its controller-state law)')
    parser.add_argument('--csv', action='store_true',
                        help='also write samples.csv: the aligned per-sample time series')
    parser.add_argument('--params', metavar='FILE',
                        help='params file whose values are the defaults for what a bag does '
                        "not record (default: the package's edob_hydraulics.yaml)")
    parser.add_argument('--max-command', type=_positive, metavar='V',
                        help='valve limit [V] for the saturation fraction (overrides the bag)')
    parser.add_argument('--period', type=_non_negative, metavar='S',
                        help='reference period [s] for the per-cycle figures, 0 for none '
                        '(overrides the bag)')
    parser.add_argument('--force', action='store_true',
                        help='replace the output of an earlier edob-evaluate in --out (a '
                        'directory holding anything it did not write is refused)')
    return parser


def run(args):
    """Evaluate the bags of parsed ``args``; return the lines to print."""
    if args.label and len(args.label) != len(args.bags):
        raise UsageError(f'--label given {len(args.label)} times for {len(args.bags)} bags '
                         f'(give it once per bag, or not at all)')
    options = settings.default_options(args.params, max_command=args.max_command,
                                       period=args.period)
    found = output.write_evaluations(args.bags, args.out, options, labels=args.label,
                                     csv=args.csv, force=args.force)
    lines = [report.summary_line(metrics) for metrics in found]
    return lines + [f'wrote {os.path.abspath(args.out)}']


def main(argv=None):
    """Run ``edob-evaluate``; return the exit status (2 on bad input, with one line)."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit_:
        return exit_.code
    try:
        lines = run(args)
    except EdobError as error:
        parsing.print_error(PROG, error)
        return EXIT_BAD_INPUT
    except OSError as error:
        parsing.print_os_error(PROG, error)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted; nothing written', file=sys.stderr)
        return EXIT_INTERRUPTED
    for line in lines:
        print(line)
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
