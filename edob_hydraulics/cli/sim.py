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
edob-sim: offline closed-loop simulation, figures and the paper's comparison matrix.

``edob-sim run`` simulates one controller in one scenario and writes ``metrics.json`` and
the figures (``reproduction.runs``). ``edob-sim reproduce`` runs the paper's matrix and
writes ``summary.json`` and ``REPORT.md`` (``reproduction.matrix``). ``edob-sim sweep``
runs a study file (grid, Monte Carlo, controllers) on a local process pool or a Dask
cluster, resuming where it stopped, and writes ``runs.jsonl`` and ``REPORT.md``
(``study``). This module parses the arguments, turns them into parameters and dispatches;
nothing else. ``--profile NAME`` (each command) loads the plant profile
``params/profiles/NAME.yaml`` (ideal: Section 4; rig, rig_large_signal: Section 5) as the
first overlay of the defaults, before ``--params`` (or a study's params file) and ``--set``.

Invalid input (parameter file, unknown profile, --set, scenario, duration, trajectory CSV,
--out, a study file, an unreachable --scheduler) ends with one line
``edob-sim: error: <reason>`` on stderr and exit status 2, before anything is simulated:

- ``--duration`` must be finite and positive, at most ``parsing.MAX_DURATION`` (the bound
  of every command's ``--duration``, bench_emulator's too), at least one sample, and its
  result arrays (samples x signals x 8 bytes, for the runs held at once) must fit in
  ``preflight.MAX_RESULT_BYTES``;
- ``--out`` must be a directory that can be created and written into (not ``/dev/null``, not
  a regular file, not a read-only place); ``sweep``'s must also be new, empty or the output
  of a sweep of the same study (``study.check_output``: its manifest, nothing else there).

A run whose metrics (``core.metrics.summary``) are not all finite ends with one line naming
the first one and exit status 1 (``reproduction.finite``); ``edob-sim run`` then writes
nothing. Nothing here imports rclpy.
"""

import argparse
import os
import sys

from edob_hydraulics import display, margins_report, preflight, study
from edob_hydraulics.cli import parsing
from edob_hydraulics.cli.parsing import EXIT_USAGE, OneLineParser
from edob_hydraulics.core import config, laws
from edob_hydraulics.errors import EdobError, UsageError
from edob_hydraulics.reproduction import finite, matrix, variants
from edob_hydraulics.study import tuning

PROG = 'edob-sim'
EXIT_NOT_FINITE = 1
EXIT_STOPPED = 1        # a sweep's scheduler went away, or its workers die at start
EXIT_INTERRUPTED = 130
SCHEDULER_SCHEMES = ('tcp', 'tls')
DEFAULT_DURATION = 40.0  # [s], four cycles of the slow reference (Fig. 6)
MAX_NOISE_SEEDS = 100   # --noise-seeds: each seed re-runs every run of a case with noise


def _workers(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be 0 (in this process) or more, got {text!r}')
    return value


def _seeds(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text[:80]!r}') from None
    if not 1 <= value <= MAX_NOISE_SEEDS:
        raise argparse.ArgumentTypeError(f'must be 1 to {MAX_NOISE_SEEDS}, got {text!r}')
    return value


def _scheduler(text):
    scheme, separator, rest = text.partition('://')
    host, _, port = rest.rpartition(':')
    if (not separator or scheme not in SCHEDULER_SCHEMES or not host or not port.isdigit()
            or not 0 < int(port) < 65536):
        raise argparse.ArgumentTypeError(f'expected tcp://HOST:PORT, got {text[:80]!r}')
    return text


def _params_files(args):
    """Return the overlay files of ``args``: the --profile's, then --params (None: none)."""
    files = [config.profile_file(args.profile)] if args.profile else []
    files += [args.params] if args.params else []
    return files or None


def _params_label(args):
    """Return what the metrics record as the params file: 'profile NAME' and/or --params."""
    parts = ([f'profile {args.profile}'] if args.profile else []) + (
        [args.params] if args.params else [])
    return ' + '.join(parts) or None


def _parameters(args, extra=()):
    """Return validated parameters: defaults, --profile, --params, ``extra``, then --set."""
    return config.load_parameters(_params_files(args), list(extra) + list(args.set or ()))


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
    preflight.check_duration(args.duration, values, [args.controller])
    summary, path = finite.simulate_checked(values, args.controller, args.duration, args.out,
                                            _params_label(args))
    print(f'{PROG}: {summary["scenario"]["name"]} {args.controller}: max |e| '
          f'{display.mm(summary["max_abs_error_m"])} mm, RMS {display.mm(summary["rms_error_m"])} '
          f'mm, valve saturated {display.percent(summary["valve_saturated_fraction"])} %; wrote '
          f'{path}')
    return 0


def command_reproduce(args):
    """Run the paper's matrix (``edob-sim reproduce``); return the exit status."""
    chosen = [matrix.Scenario.parse(name) for name in args.scenario] if args.scenario else None
    common = _parameters(args)
    names = [scenario.name for scenario in chosen or matrix.scenarios()]
    preflight.check_duration(args.duration, common, preflight.heaviest(
        matrix.scenario_controllers(name) for name in names))
    preflight.check_out_directory(args.out)
    if args.scheduler and args.workers is not None:
        raise UsageError("--workers is for the local pool; with --scheduler the cluster's "
                         'workers run the matrix')
    summary = matrix.reproduce(common, args.duration, args.out, chosen,
                               params_file=_params_label(args),
                               with_figures=args.figures == 'all', workers=args.workers,
                               scheduler=args.scheduler,
                               with_robustness=not args.no_robustness,
                               noise_seeds=args.noise_seeds)
    finite.check_matrix(summary, args.out)
    held = sum(claim['held'] is True for claim in summary['claims'])
    evaluated = sum(claim['held'] is not None for claim in summary['claims'])
    print(f'{PROG}: {len(summary["runs"])} runs; {held} of {evaluated} evaluated claims held; '
          f'wrote {os.path.join(args.out, matrix.REPORT_FILE)}')
    return 0


def command_sweep(args):
    """
    Run a study file (``edob-sim sweep``); return the exit status.

    ``--out`` must be new, empty, or the output of a sweep of the same study (its manifest,
    ``study.check_output``), checked before anything is created or written. A scheduler
    that goes away during the study ends it with one line and status 1 (the same command
    resumes it).
    """
    if args.scheduler and args.workers is not None:
        raise UsageError("--workers is for the local pool; with --scheduler the cluster's "
                         'workers run the study')
    loaded = study.with_profile(study.load_study(args.study), args.profile)
    base = config.load_parameters(loaded.params_file, dict(loaded.overrides))
    preflight.check_duration(loaded.duration, base, preflight.heaviest(
        [entry.name] for entry in loaded.controllers))
    results = os.path.join(args.out, study.RESULTS_FILE)
    try:
        study.check_output(loaded, args.out)
        preflight.check_out_directory(args.out)
        try:
            outcome, runs_planned, rows = study.run_study(
                loaded, args.out, workers=args.workers, scheduler=args.scheduler,
                progress=False if args.no_progress else None)
        except KeyboardInterrupt:
            print(f'{PROG}: interrupted; {study.count_rows(results)} runs recorded in '
                  f'{results}; the same command resumes', file=sys.stderr)
            return EXIT_INTERRUPTED
        except (study.SchedulerLostError, study.WorkersDying) as error:
            print(f'{PROG}: error: {" ".join(str(error).split())}; '
                  f'{study.count_rows(results)} runs recorded in {results}; the same command '
                  'resumes', file=sys.stderr)
            return EXIT_STOPPED
        path = study.write_report(loaded, runs_planned, rows, args.out)
        tuned_path = tuning.write_tuned(loaded, rows, args.out)
    except study.DirectoryError as error:
        raise UsageError(f'--out {error}') from None
    if outcome.parquet is None:
        print(f'{PROG}: {study.PARQUET_HINT}', file=sys.stderr)
    print(f'{PROG}: study {loaded.name}: {outcome.planned} runs ({outcome.done_before} done '
          f'before, {outcome.computed} now): {outcome.ok} ok, {outcome.failed} failed; wrote '
          f'{path}' + (f' and {tuned_path}' if tuned_path else ''))
    return 0


def command_margins(args):
    """
    Estimate the stability margins of a controller (``edob-sim margins``); return the status.

    core.margins over the stroke range the reference visits: a table on stdout, and with
    ``--out`` margins.json and the Bode figure margins_bode.png (margins_report). Status 0
    whether or not the tuning is admitted: the verdict is printed and written.
    """
    result = margins_report.estimate(_parameters(args), args.controller,
                                     empirical=not args.no_empirical, directory=args.out)
    print(margins_report.table(result, _params_label(args)))
    if args.out:
        path = margins_report.write(result, args.out, _params_label(args))
        print(f'{PROG}: wrote {path} and {margins_report.MARGINS_FIGURE}')
    return 0


def build_parser():
    """Return the argument parser of edob-sim."""
    parser = OneLineParser(
        prog=PROG, description='Offline simulation of the EDOB cascade controller '
                               '(Guo et al., Mechatronics 27, 2015).')
    commands = parser.add_subparsers(dest='command', required=True)

    def profile(sub):
        sub.add_argument('--profile', metavar='NAME',
                         help='plant profile params/profiles/NAME.yaml, applied before --params '
                              'and --set (' + ', '.join(config.profile_names()) + ')')

    def common(sub):
        sub.add_argument('--out', required=True, help='output directory')
        sub.add_argument('--duration', type=parsing.duration(), default=DEFAULT_DURATION,
                         help=f'simulated time per run [s] (default {DEFAULT_DURATION:g}: '
                              'four slow cycles)')
        profile(sub)
        sub.add_argument('--params', metavar='FILE',
                         help='ROS params file whose values replace the defaults')
        sub.add_argument('--set', action='append', metavar='NAME=VALUE',
                         help='override one parameter (repeatable), e.g. '
                              '--set controller.c3=200.0')

    def engine_options(sub, what):
        sub.add_argument('--workers', type=_workers, metavar='N',
                         help='local worker processes (default: every core, '
                              f'{os.cpu_count()} here; 0: in this process)')
        sub.add_argument('--scheduler', type=_scheduler, metavar='tcp://HOST:PORT',
                         help=f'run {what} on this Dask distributed scheduler instead of the '
                              'local pool')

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
        + ''.join(f', and {", ".join(variants.label(name) for name in names)} '
                  f'in {where}' for where, names in matrix.EXTRA_CONTROLLERS.items())
        + ', each scenario on the ideal plant (Section 4) and on the rig (Section 5: the '
          'slow scenarios, and solenoid-on fast at 1.5x and 2x damping; profiles ideal and '
          'rig, which replace --profile). --params and --set apply to every run; each '
          'scenario then sets load.solenoid_on and trajectory.kind.')
    reproduce.add_argument('--scenario', action='append',
                           help='run only this scenario (repeatable; default: off/on x '
                                'slow/fast), on both plants')
    reproduce.add_argument('--figures', choices=('all', 'comparison'), default='all',
                           help="all: every run's figures and the overlays (default); "
                                'comparison: only the overlays per scenario (faster)')
    reproduce.add_argument('--noise-seeds', type=_seeds, default=matrix.NOISE_SEEDS,
                           metavar='N',
                           help='decide each claim on N noise seeds of the sensors (default '
                                f'{matrix.NOISE_SEEDS}; 1: only sensors.noise_seed)')
    reproduce.add_argument('--no-robustness', action='store_true',
                           help='leave out the robustness and disturbance-bound studies '
                                '(their REPORT.md sections; faster)')
    common(reproduce)
    engine_options(reproduce, 'the matrix')
    reproduce.set_defaults(handler=command_reproduce)
    sweep = commands.add_parser(
        'sweep', help='run a study: grid, Monte Carlo and controllers; write runs.jsonl and '
                      'REPORT.md',
        description='Run the study file STUDY (see params/studies/): every run of its grid x '
                    'Monte Carlo x controllers not yet in DIR/runs.jsonl, recorded as it '
                    'ends, so that the same command resumes an interrupted study. Then write '
                    'DIR/REPORT.md and DIR/figures/.')
    sweep.add_argument('study', metavar='STUDY.yaml', help='the study file')
    sweep.add_argument('--out', required=True, metavar='DIR',
                       help='output directory: new, empty, or one a sweep of the same study '
                            'wrote (resumed); anything else is refused')
    profile(sweep)
    engine_options(sweep, 'the study')
    sweep.add_argument('--no-progress', action='store_true',
                       help='no progress bar (there is none when stderr is not a terminal)')
    sweep.set_defaults(handler=command_sweep)
    margins_command = commands.add_parser(
        'margins', help='gain, phase and delay margins of a controller over the stroke',
        description='Estimate the loop transfer at the valve command (multisine injection '
                    'into the simulated, noise-free loop of the profile) at operating points '
                    'across the stroke range the reference visits; print gain, phase and delay '
                    'margins and the bandwidth against the hydraulic natural frequency, and '
                    'check them by the gain and delay that make the simulated loop unstable '
                    '(docs/MARGINS.md).')
    margins_command.add_argument('--controller', choices=laws.names(), required=True)
    margins_command.add_argument('--out', metavar='DIR',
                                 help=f'also write DIR/{margins_report.MARGINS_FILE} and '
                                      f'DIR/{margins_report.MARGINS_FIGURE}')
    profile(margins_command)
    margins_command.add_argument('--params', metavar='FILE',
                                 help='ROS params file whose values replace the defaults')
    margins_command.add_argument('--set', action='append', metavar='NAME=VALUE',
                                 help='override one parameter (repeatable)')
    margins_command.add_argument('--no-empirical', action='store_true',
                                 help='skip the empirical gain and delay search (faster)')
    margins_command.set_defaults(handler=command_margins)
    from edob_hydraulics.identification import cli as identification_cli
    identification_cli.add_parser(commands)   # edob-sim identify (identification/cli.py)
    return parser


def main(argv=None):
    """
    Run edob-sim with ``argv`` (default: the command line); return the exit status.

    Invalid input (an EdobError) gives one line ``edob-sim: error: ...`` on stderr and status
    2; metrics that are not finite (finite.NotFiniteError), a scheduler that went away or
    workers that die at start give one such line and status 1.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:
        return exit_.code
    try:
        return args.handler(args)
    except finite.NotFiniteError as error:
        parsing.print_error(PROG, error)
        return EXIT_NOT_FINITE
    except (study.SchedulerLostError, study.WorkersDying) as error:
        parsing.print_error(PROG, error)
        return EXIT_STOPPED
    except EdobError as error:
        parsing.print_error(PROG, error)
        return EXIT_USAGE
    except OSError as error:
        parsing.print_os_error(PROG, error)
        return EXIT_USAGE


if __name__ == '__main__':
    sys.exit(main())
