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
This module parses the arguments and dispatches, nothing else.

Once it listens it prints ``bench_emulator: listening on HOST:PORT`` (the bound port, also
for ``--listen HOST:0``) and, with ``--ready-file``, writes ``HOST:PORT`` into that file.
SIGINT or SIGTERM (or the end of ``--duration``) ends it with status 0 and one summary
line, which ends with whether the run is valid: not when the emulator itself was late in
more than 0.1 % of its armed samples (``emulator.OwnTiming``). ``--summary-file PATH``
gets the same figures as JSON (``RigEmulator.figures``, with ``profile`` and ``finished``):
written at the start (``finished`` false, not valid: a reader of a killed emulator's file
knows) and again at the end. Invalid arguments or parameters (an unknown profile too), a
--listen address that cannot be bound, a --summary-file that cannot be written: one line
``bench_emulator: error: <reason>`` on stderr and status 2. A plant that fails (no longer
finite), a transport that fails mid-run, or a summary file that cannot be written at the
end: one such line and status 1.
"""

import argparse
import contextlib
import json
import os
import signal
import socket
import sys
import tempfile

from edob_hydraulics.bench import emulator as rig
from edob_hydraulics.bench import target, transport
from edob_hydraulics.cli import parsing
from edob_hydraulics.cli.parsing import EXIT_USAGE, OneLineParser
from edob_hydraulics.core import config
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.nodes import scheduling

PROG = 'bench_emulator'
EXIT_FAILED = 1
DEFAULT_LISTEN = '127.0.0.1:47210'
DEFAULT_BRIDGE = '127.0.0.1:47211'
NOT_FINISHED = 'bench_emulator has not finished (still running, or killed before its end)'


class UsageError(Exception):
    """Arguments that are invalid; the message names them."""


class OutputError(Exception):
    """A file the run writes cannot be written at its end; the message names it."""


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


def _bridge_sender(bridge):
    """Return the bridge's address as its datagrams carry it (the host resolved)."""
    try:
        return socket.gethostbyname(bridge[0]), bridge[1]
    except OSError:
        raise UsageError(f'--bridge {bridge[0]}:{bridge[1]}: cannot resolve '
                         f'{bridge[0]!r}') from None


def _write_ready_file(path, text, option='--ready-file'):
    """
    Write ``text`` into ``path`` at once (a reader never sees half of it).

    Through a partial file of a name no one else has (``tempfile.mkstemp`` beside
    ``path``), removed again when ``path`` cannot take it (a directory, a read-only place):
    a refusal leaves nothing behind.
    """
    directory, name = os.path.split(os.path.abspath(path))
    try:
        descriptor, partial = tempfile.mkstemp(prefix=f'.{name}.', suffix='.partial',
                                               dir=directory)
    except OSError as error:
        raise UsageError(f'{option} {path}: {error.strerror}') from None
    try:
        with open(descriptor, 'w', encoding='utf-8') as stream:
            stream.write(text + '\n')
        os.replace(partial, path)
    except OSError as error:
        with contextlib.suppress(OSError):
            os.unlink(partial)
        raise UsageError(f'{option} {path}: {error.strerror}') from None


def summary_figures(emulator, profile, finished=True, failure=None):
    """
    Return the JSON figures of a run: ``RigEmulator.figures``, ``profile`` and ``finished``.

    Not finished (the file at the start), or ended by ``failure``, the run is not valid.
    """
    figures = emulator.figures()
    figures.update({'profile': profile, 'finished': finished and failure is None})
    if not finished:
        figures.update({'valid': False, 'why': NOT_FINISHED})
    elif failure is not None:
        figures.update({'valid': False, 'why': f'the emulator failed: {failure}'})
    return figures


def _write_summary(path, figures):
    """Write the figures into ``path`` as JSON, at once (``_write_ready_file``)."""
    _write_ready_file(path, json.dumps(figures, indent=1, sort_keys=True), '--summary-file')


def run(args):
    """Run the emulator as ``args`` say; return the exit status."""
    stopping = []

    def stop(*_):
        stopping.append(True)
        if loop is not None:
            loop.stop()

    loop = None
    for number in (signal.SIGINT, signal.SIGTERM):   # before the plant compiles
        signal.signal(number, stop)
    values = parameters(args)
    emulator = rig.RigEmulator.from_values(values, profile_valve=args.profile is not None)
    if args.summary_file:   # refused now, not after the run
        _write_summary(args.summary_file, summary_figures(emulator, args.profile, False))
    link = transport.UdpTransport(args.listen, args.bridge,
                                  accept_from=_bridge_sender(args.bridge))
    try:
        link.open()
    except transport.TransportError as error:
        raise UsageError(f'--listen: {error}') from None
    try:
        loop = target.TargetLoop(emulator, link, rig.sample_period_ns(emulator.settings),
                                 report=lambda line: print(f'{PROG}: {line}', flush=True))
        if stopping:
            loop.stop()
        _keep_deadlines(values['realtime_priority'])
        host, port = link.address
        if args.ready_file:
            _write_ready_file(args.ready_file, f'{host}:{port}')
        print(f'{PROG}: listening on {host}:{port}', flush=True)
        loop.run(args.duration)
    except (rig.EmulatorError, transport.TransportError) as error:
        if args.summary_file:
            with contextlib.suppress(UsageError):   # the error itself is what to report
                _write_summary(args.summary_file, summary_figures(
                    emulator, args.profile, failure=' '.join(str(error).split())))
        raise
    finally:
        link.close()
    valid, why = emulator.validity()
    print(f'{PROG}: stopped: {emulator.summary()}, overruns {loop.figures.overruns}; '
          f'{"valid" if valid else "NOT VALID"}: {why}', flush=True)
    if args.summary_file:
        try:
            _write_summary(args.summary_file, summary_figures(emulator, args.profile))
        except UsageError as error:
            raise OutputError(str(error)) from None
    return 0


def _keep_deadlines(priority):
    """
    Help the target keep its deadlines: a fine timer, and SCHED_FIFO when asked.

    ``priority``: ``realtime_priority`` (0: scheduling left alone), applied as the nodes on
    the command's path apply it (nodes.scheduling), with one line saying what was done.
    """
    target.fine_timer_slack()
    done = scheduling.apply(priority, [scheduling.CRITICAL])
    if done is not None:
        print(f'{PROG}: {done[0]}', flush=True)


def main(argv=None):
    """Run bench_emulator with ``argv`` (default: the command line); return the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:
        return exit_.code
    try:
        return run(args)
    except (ParameterError, UsageError) as error:
        print(f'{PROG}: error: {" ".join(str(error).split())}', file=sys.stderr)
        return EXIT_USAGE
    except (rig.EmulatorError, transport.TransportError, OutputError) as error:
        print(f'{PROG}: error: {" ".join(str(error).split())}', file=sys.stderr)
        return EXIT_FAILED


if __name__ == '__main__':
    sys.exit(main())
