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
bench_emulator: the rig's realtime target, emulated, behind the UDP bench protocol (no ROS).

Plays the plant of plant_sim's section (``bench.emulator``), or with ``--profile NAME`` that
of the plant profile ``params/profiles/NAME.yaml`` (as ``edob-sim run --profile``: the same
cylinder, load, valve dynamics, mismatch and computation delay; the converters and the
noise stay the emulator's own), at the sample time's wall clock (``bench.target``): it
listens for command packets on ``--listen`` and sends a measurement packet each sample to
``--bridge``, taking commands from that address only (others are counted as foreign and
dropped). docs/BENCH_PROTOCOL.md describes the packets and the emulated safety controller.
This module parses the arguments and dispatches to ``bench.emulator_run``, nothing else.

Once it listens it prints ``bench_emulator: listening on HOST:PORT`` (the bound port, also
for ``--listen HOST:0``) and, with ``--ready-file``, writes ``HOST:PORT`` into that file.
SIGINT or SIGTERM (or the end of ``--duration``) ends it with status 0 and one summary
line, which ends with whether the run is valid: not when the emulator itself was late in
more than 0.1 % of its armed samples (``emulator.OwnTiming``). ``--summary-file PATH``
gets the same figures as JSON (``emulator_run.summary_figures``: ``RigEmulator.figures``,
with ``profile`` and ``finished``): written at the start (``finished`` false, not valid: a
reader of a killed emulator's file knows) and again at the end. Invalid arguments or
parameters (an unknown profile too), a --listen address that cannot be bound, a
--summary-file that cannot be written: one line ``bench_emulator: error: <reason>`` on
stderr and status 2. A plant that fails (no longer finite), a transport that fails mid-run,
or a summary file that cannot be written at the end: one such line and status 1.
"""

import argparse
import sys

from edob_hydraulics.bench import emulator as rig
from edob_hydraulics.bench import emulator_run, transport
from edob_hydraulics.cli import parsing
from edob_hydraulics.cli.parsing import EXIT_USAGE, OneLineParser
from edob_hydraulics.core import config
from edob_hydraulics.errors import EdobError

PROG = 'bench_emulator'
EXIT_OK = 0
EXIT_FAILED = 1
DEFAULT_LISTEN = '127.0.0.1:47210'
DEFAULT_BRIDGE = '127.0.0.1:47211'
# A failed run, not a refused argument: exit code 1.
FAILURES = (rig.EmulatorError, transport.TransportError, emulator_run.OutputError)


def address(text):
    """Return ``(host, port)`` of ``HOST:PORT``."""
    host, separator, port = text.rpartition(':')
    if not separator or not host or not port.isdigit() or int(port) > 65535:
        raise argparse.ArgumentTypeError(f'expected HOST:PORT with a port 0..65535, '
                                         f'got {text!r}')
    return host, int(port)


def build_parser():
    """Return the argument parser of bench_emulator."""
    parser = OneLineParser(prog=PROG, description="Emulate the test rig's realtime target: "
                           'the plant of the parameters behind the UDP bench protocol '
                           '(docs/BENCH_PROTOCOL.md).')
    parser.add_argument('--params', metavar='FILE',
                        help='ROS params file whose values replace the defaults (the plant: '
                             'plant_sim section; the target: bench_emulator section)')
    parser.add_argument('--set', action='append', metavar='NAME=VALUE',
                        help='override one parameter (repeatable), e.g. '
                             '--set emulator.watchdog_time=0.02')
    parser.add_argument('--listen', type=address, default=DEFAULT_LISTEN, metavar='HOST:PORT',
                        help=f'where commands come in (default {DEFAULT_LISTEN}; port 0: any '
                             'free port, printed)')
    parser.add_argument('--bridge', type=address, default=DEFAULT_BRIDGE, metavar='HOST:PORT',
                        help='where measurements go, and the only sender taken '
                             f'(default {DEFAULT_BRIDGE})')
    parser.add_argument('--duration', type=parsing.duration(zero_allowed=True), default=0.0,
                        metavar='S', help='wall-clock seconds to run (default 0: until SIGINT '
                                          f'or SIGTERM; at most {parsing.MAX_DURATION:g})')
    parser.add_argument('--ready-file', metavar='PATH',
                        help='once listening, write HOST:PORT of the bound address here')
    parser.add_argument('--profile', metavar='NAME',
                        help='play the plant profile params/profiles/NAME.yaml, applied before '
                             '--params and --set, as edob-sim run --profile (' +
                             ', '.join(config.profile_names()) + '); its valve dynamics '
                             'replace emulator.valve_dynamics')
    parser.add_argument('--summary-file', metavar='PATH',
                        help='write the figures as JSON here: at the start (not finished) and '
                             'at the end (armed samples, deadline misses, own late samples, '
                             'watchdog trips while armed, round trip, valid and why)')
    return parser


def parameters(args):
    """Return the validated parameters of ``args``: defaults, --profile, --params, --set."""
    files = [config.profile_file(args.profile)] if args.profile else []
    files += [args.params] if args.params else []
    return config.load_parameters(files or None, args.set or ())


def _say(line):
    print(f'{PROG}: {line}', flush=True)


def main(argv=None):
    """
    Run bench_emulator with ``argv`` (default: the command line); return the exit status.

    A failed run (FAILURES) gives one line ``bench_emulator: error: ...`` on stderr and
    status 1; any other EdobError (an argument or parameter refused) one such line and 2.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:
        return exit_.code
    try:
        emulator_run.run(parameters(args), args.listen, args.bridge, args.duration,
                         profile=args.profile, ready_file=args.ready_file,
                         summary_file=args.summary_file, say=_say)
    except FAILURES as error:
        parsing.print_error(PROG, error)
        return EXIT_FAILED
    except EdobError as error:
        parsing.print_error(PROG, error)
        return EXIT_USAGE
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
