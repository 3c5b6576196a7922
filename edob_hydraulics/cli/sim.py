"""
edob-sim: offline closed-loop simulation, figures and the paper's comparison matrix.

``edob-sim run`` simulates one controller in one scenario and writes ``metrics.json`` and
the figures (``reproduction.runs``). ``edob-sim reproduce`` runs the paper's matrix and
writes ``summary.json`` and ``REPORT.md`` (``reproduction.matrix``). This module parses the
arguments, turns them into parameters and dispatches; nothing else.

Invalid input (parameter file, --set, scenario, duration, trajectory CSV) ends with one line
``edob-sim: error: <reason>`` on stderr and exit status 2. Nothing here imports rclpy.
"""

import argparse
import math
import os
import sys

from edob_hydraulics import display
from edob_hydraulics.core import config, laws
from edob_hydraulics.core.errors import ParameterError, TrajectoryError
from edob_hydraulics.reproduction import matrix, runs

PROG = 'edob-sim'
EXIT_USAGE = 2
DEFAULT_DURATION = 40.0  # [s], four cycles of the slow reference (Fig. 6)


class UsageError(Exception):
    """Arguments that no parser caught are invalid together; the message names them."""


def _duration(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f'must be a positive number of seconds, got {text!r}')
    return value


def _check_duration(duration, values):
    if duration < values['sample_time']:
        raise UsageError(f'--duration {duration:g} s is shorter than one sample '
                         f'({values["sample_time"]:g} s)')


def _parameters(args, extra=()):
    """Return validated parameters: defaults, --params, ``extra`` overrides, then --set."""
    return config.load_parameters(args.params, list(extra) + list(args.set or ()))


def _scenario_overrides(args):
    """Return the overrides --scenario, --solenoid and --trajectory ask for."""
    solenoid, kind = args.solenoid, args.trajectory
    if args.scenario:
        implied = matrix.Scenario.parse(args.scenario)
        for given, wanted, option in ((solenoid, implied.solenoid, '--solenoid'),
                                      (kind, implied.trajectory, '--trajectory')):
            if given is not None and given != wanted:
                raise UsageError(f'{option} {given} contradicts --scenario {args.scenario}')
        solenoid, kind = implied.solenoid, implied.trajectory
    overrides = []
    if solenoid is not None:
        overrides.append(f'load.solenoid_on={str(matrix.SOLENOID_STATES[solenoid]).lower()}')
    if kind is not None:
        overrides.append(f'trajectory.kind={kind}')
    return overrides


def command_run(args):
    """Run one simulation (``edob-sim run``); return the exit status."""
    values = _parameters(args, _scenario_overrides(args))
    _check_duration(args.duration, values)
    scenario = matrix.Scenario.of(values).name
    summary, _ = runs.simulate_and_write(values, args.controller, args.duration, args.out,
                                         scenario, params_file=args.params)
    print(f'{PROG}: {scenario} {args.controller}: max |e| '
          f'{display.mm(summary["max_abs_error_m"])} mm, RMS {display.mm(summary["rms_error_m"])} '
          f'mm, valve saturated {display.percent(summary["valve_saturated_fraction"])} %; wrote '
          f'{os.path.join(args.out, runs.METRICS_FILE)}')
    return 0


def command_reproduce(args):
    """Run the paper's matrix (``edob-sim reproduce``); return the exit status."""
    chosen = [matrix.Scenario.parse(name) for name in args.scenario] if args.scenario else None
    common = _parameters(args)
    _check_duration(args.duration, common)
    summary = matrix.reproduce(common, args.duration, args.out, chosen,
                               params_file=args.params, with_figures=args.figures == 'all')
    held = sum(claim['held'] is True for claim in summary['claims'])
    evaluated = sum(claim['held'] is not None for claim in summary['claims'])
    print(f'{PROG}: {len(summary["runs"])} runs; {held} of {evaluated} evaluated claims held; '
          f'wrote {os.path.join(args.out, matrix.REPORT_FILE)}')
    return 0


def build_parser():
    """Return the argument parser of edob-sim."""
    parser = argparse.ArgumentParser(
        prog=PROG, description='Offline simulation of the EDOB cascade controller '
                               '(Guo et al., Mechatronics 27, 2015).')
    commands = parser.add_subparsers(dest='command', required=True)

    def common(sub):
        sub.add_argument('--out', required=True, help='output directory')
        sub.add_argument('--duration', type=_duration, default=DEFAULT_DURATION,
                         help=f'simulated time per run [s] (default {DEFAULT_DURATION:g}: '
                              'four slow cycles)')
        sub.add_argument('--params', metavar='FILE',
                         help='ROS params file whose values replace the defaults')
        sub.add_argument('--set', action='append', metavar='NAME=VALUE',
                         help='override one parameter (repeatable), e.g. '
                              '--set controller.c3=200.0')

    run = commands.add_parser('run', help='simulate one controller in one scenario')
    run.add_argument('--controller', choices=laws.names(), default='edobnc')
    run.add_argument('--trajectory', choices=config.load_schema()['trajectory.kind'].choices,
                     help='reference (default: trajectory.kind of the parameters)')
    run.add_argument('--solenoid', choices=tuple(matrix.SOLENOID_STATES),
                     help='shock absorber solenoid (default: load.solenoid_on of the parameters)')
    run.add_argument('--scenario', help='<off|on>_<trajectory>, instead of --solenoid and '
                                        '--trajectory, e.g. on_slow')
    common(run)
    run.set_defaults(handler=command_run)
    reproduce = commands.add_parser(
        'reproduce', help="run the paper's matrix; write summary.json and REPORT.md",
        description='Run solenoid off/on x slow/fast x '
        + ', '.join(laws.label(name) for name in matrix.CONTROLLERS)
        + ''.join(f', and {", ".join(laws.label(name) for name in names)} in {where}'
                  for where, names in matrix.EXTRA_CONTROLLERS.items())
        + '. --params and --set apply to every run; each scenario then sets '
          'load.solenoid_on and trajectory.kind.')
    reproduce.add_argument('--scenario', action='append',
                           help='run only this scenario (repeatable; default: off/on x slow/fast)')
    reproduce.add_argument('--figures', choices=('all', 'comparison'), default='all',
                           help="all: every run's figures and the overlays (default); "
                                'comparison: only the overlays per scenario (faster)')
    common(reproduce)
    reproduce.set_defaults(handler=command_reproduce)
    return parser


def main(argv=None):
    """
    Run edob-sim with ``argv`` (default: the command line); return the exit status.

    Invalid input gives one line ``edob-sim: error: ...`` on stderr and status 2.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:
        return exit_.code
    try:
        return args.handler(args)
    except (ParameterError, TrajectoryError, matrix.ScenarioError, UsageError) as error:
        message = ' '.join(str(error).split())
        print(f'{PROG}: error: {message}', file=sys.stderr)
        return EXIT_USAGE
    except OSError as error:
        print(f'{PROG}: error: {error.filename or ""}: {error.strerror}', file=sys.stderr)
        return EXIT_USAGE


if __name__ == '__main__':
    sys.exit(main())
