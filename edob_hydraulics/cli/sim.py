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
  MAX_RESULT_BYTES;
- ``--out`` must be a directory that can be created and written into (not ``/dev/null``, not
  a regular file, not a read-only place); ``sweep``'s must also be new, empty or the output
  of a sweep of the same study (``study.check_output``: its manifest, nothing else there).

A run whose metrics (``core.metrics.summary``) are not all finite ends with one line naming
the first one and exit status 1; ``edob-sim run`` then writes nothing. Nothing here imports
rclpy.
"""

import argparse
import math
import os
import sys
import tempfile

from edob_hydraulics import display, plotting, study
from edob_hydraulics.cli import parsing
from edob_hydraulics.cli.parsing import EXIT_USAGE, OneLineParser
from edob_hydraulics.core import config, laws, margins, metrics, observer, simulation
from edob_hydraulics.core.errors import ParameterError, TrajectoryError
from edob_hydraulics.reproduction import matrix, runs, variants
from edob_hydraulics.study import tuning

PROG = 'edob-sim'
EXIT_NOT_FINITE = 1
EXIT_STOPPED = 1        # a sweep's scheduler went away, or its workers die at start
EXIT_INTERRUPTED = 130
SCHEDULER_SCHEMES = ('tcp', 'tls')
DEFAULT_DURATION = 40.0  # [s], four cycles of the slow reference (Fig. 6)
MAX_RESULT_BYTES = 2 * 1024 ** 3   # [bytes] of result arrays held at once: 2 GiB
_GIB = 1024 ** 3


class UsageError(Exception):
    """Arguments that no parser caught are invalid together; the message names them."""


class NotFiniteError(Exception):
    """A run's metrics are not all finite; the message names the first one."""


def _workers(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be 0 (in this process) or more, got {text!r}')
    return value


def _scheduler(text):
    scheme, separator, rest = text.partition('://')
    host, _, port = rest.rpartition(':')
    if (not separator or scheme not in SCHEDULER_SCHEMES or not host or not port.isdigit()
            or not 0 < int(port) < 65536):
        raise argparse.ArgumentTypeError(f'expected tcp://HOST:PORT, got {text[:80]!r}')
    return text


def result_bytes(samples, controller):
    """
    Return the bytes of the arrays a simulation of ``samples`` samples of ``controller`` holds.

    The record (measured and true signals, estimates, the law's fields, the reference), the
    reference table, the time axis, sample counter, stamps and the driving force: 8 bytes
    each per sample.
    """
    entry = laws.controller(controller)
    columns = (len(simulation.MEASURED) + len(simulation.TRUE) + 2 * len(simulation.REFERENCE)
               + len(laws.law_module(entry).FIELDS) + 4
               + (len(observer.ESTIMATE_FIELDS) if entry.observer is not None else 0))
    return samples * columns * 8


def check_duration(duration, values, controllers):
    """
    Refuse a duration shorter than a sample, or whose results would not fit in memory.

    ``controllers`` are the runs held in memory at once (a scenario of the matrix).
    """
    sample_time = values['sample_time']
    if duration < sample_time:
        raise UsageError(f'--duration {duration:g} s is shorter than one sample '
                         f'({sample_time:g} s)')
    samples = round(duration / sample_time)
    needed = sum(result_bytes(samples, controller) for controller in controllers)
    if needed > MAX_RESULT_BYTES:
        longest = duration * MAX_RESULT_BYTES / needed
        raise UsageError(f'--duration {duration:g} s is {samples:.3g} samples of {sample_time:g} '
                         f's: the results would need {needed / _GIB:.3g} GiB of memory, above '
                         f'the bound of {MAX_RESULT_BYTES / _GIB:g} GiB (--duration at most '
                         f'{math.floor(longest):g} s here)')


def check_out_directory(path):
    """
    Make sure ``--out`` is a directory that can be written into: create it if needed.

    Returns
    -------
    bool
        Whether it was created here (so that a failed run can remove it again).

    """
    if os.path.exists(path) and not os.path.isdir(path):
        raise UsageError(f'--out {path}: exists and is not a directory')
    created = not os.path.exists(path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as error:
        raise UsageError(f'--out {path}: cannot create the directory: '
                         f'{error.strerror}') from None
    try:
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as error:
        _remove_if_created(path, created)
        raise UsageError(f'--out {path}: cannot write into the directory: '
                         f'{error.strerror}') from None
    return created


def _remove_if_created(path, created):
    if created:
        try:
            os.rmdir(path)
        except OSError:
            pass


def not_finite(summary, prefix=''):
    """Return the dotted names of the numbers in ``summary`` that are NaN or infinite."""
    found = []
    items = (summary.items() if isinstance(summary, dict)
             else enumerate(summary) if isinstance(summary, (list, tuple)) else ())
    for key, value in items:
        name = f'{prefix}{key}'
        if isinstance(value, (dict, list, tuple)):
            found += not_finite(value, name + '.')
        elif isinstance(value, bool) or value is None or isinstance(value, str):
            continue
        elif isinstance(value, (int, float)) or hasattr(value, 'dtype'):
            if not math.isfinite(float(value)):
                found.append(name)
    return found


def _check_finite(summary, what):
    bad = not_finite(summary)
    if bad:
        more = f' (and {len(bad) - 1} more)' if len(bad) > 1 else ''
        value = _value_at(summary, bad[0])
        raise NotFiniteError(f'{what}: metric {bad[0]} is not finite ({value}){more}')
    if summary.get('finite') is False:
        raise NotFiniteError(f'{what}: the tracking error, valve command or pressures are not '
                             'finite')


def _value_at(summary, name):
    value = summary
    for part in name.split('.'):
        value = value[int(part)] if isinstance(value, (list, tuple)) else value[part]
    return value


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
    check_duration(args.duration, values, [args.controller])
    scenario = matrix.Scenario.of(values).name
    created = check_out_directory(args.out)
    try:
        run = simulation.simulate(values, args.controller, args.duration)
        # Checked before anything is written: a metric that is not finite never reaches a file.
        _check_finite(metrics.summary(run), f'{scenario} {args.controller}')
    except BaseException:
        _remove_if_created(args.out, created)
        raise
    summary = runs.run_metrics(run, scenario, config.load_parameters(), _params_label(args))
    summary['figures'] = plotting.run_figures(run, args.out)
    runs.write_metrics(summary, args.out)
    print(f'{PROG}: {scenario} {args.controller}: max |e| '
          f'{display.mm(summary["max_abs_error_m"])} mm, RMS {display.mm(summary["rms_error_m"])} '
          f'mm, valve saturated {display.percent(summary["valve_saturated_fraction"])} %; wrote '
          f'{os.path.join(args.out, runs.METRICS_FILE)}')
    return 0


def command_reproduce(args):
    """Run the paper's matrix (``edob-sim reproduce``); return the exit status."""
    chosen = [matrix.Scenario.parse(name) for name in args.scenario] if args.scenario else None
    common = _parameters(args)
    names = [scenario.name for scenario in chosen or matrix.scenarios()]
    largest = max(names, key=lambda name: sum(
        result_bytes(1, controller) for controller in matrix.scenario_controllers(name)))
    check_duration(args.duration, common, matrix.scenario_controllers(largest))
    check_out_directory(args.out)
    if args.scheduler and args.workers is not None:
        raise UsageError("--workers is for the local pool; with --scheduler the cluster's "
                         'workers run the matrix')
    try:
        summary = matrix.reproduce(common, args.duration, args.out, chosen,
                                   params_file=_params_label(args),
                                   with_figures=args.figures == 'all', workers=args.workers,
                                   scheduler=args.scheduler)
    except (study.SchedulerLostError, study.WorkersDying) as error:
        print(f'{PROG}: error: {" ".join(str(error).split())}', file=sys.stderr)
        return EXIT_STOPPED
    # The metrics files hold null for what is not finite; the status says so.
    for name, run in summary['runs'].items():
        core = {key: run.get(key) for key in _CORE_METRICS}
        missing = [key for key, value in core.items() if value is None]
        if missing:
            raise NotFiniteError(f'run {name}: metric {missing[0]} is not finite (null in '
                                 f'{os.path.join(args.out, name, runs.METRICS_FILE)})')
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
    check_duration(loaded.duration, base, [max(
        (entry.name for entry in loaded.controllers),
        key=lambda name: result_bytes(1, name))])
    results = os.path.join(args.out, study.RESULTS_FILE)
    try:
        study.check_output(loaded, args.out)
        check_out_directory(args.out)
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


MARGINS_FILE = 'margins.json'
MARGINS_FIGURE = 'margins_bode.png'


def command_margins(args):
    """
    Estimate the stability margins of a controller (``edob-sim margins``); return the status.

    core.margins over the stroke range the reference visits: a table on stdout, and with
    ``--out`` margins.json and the Bode figure margins_bode.png. Status 0 whether or not the
    tuning is admitted: the verdict is printed and written.
    """
    values = _parameters(args)
    created = check_out_directory(args.out) if args.out else False
    try:
        result = margins.loop_margins(values, args.controller, empirical=not args.no_empirical)
    except ValueError as error:
        _remove_if_created(args.out, created)
        raise UsageError(str(error)) from None
    except BaseException:
        _remove_if_created(args.out, created)
        raise
    print(_margins_table(result, _params_label(args)))
    if args.out:
        import json
        path = os.path.join(args.out, MARGINS_FILE)
        summary = dict(result.to_dict(), params_file=_params_label(args))
        with open(path, 'w', encoding='utf-8') as stream:
            json.dump(summary, stream, indent=2)
            stream.write('\n')
        _margins_bode(result, os.path.join(args.out, MARGINS_FIGURE))
        print(f'{PROG}: wrote {path} and {MARGINS_FIGURE}')
    return 0


def _number(value, digits=1):
    return 'n/a' if value is None or not math.isfinite(value) else f'{value:.{digits}f}'


def _margins_table(result, params_label):
    """Return the margins as a short plain-text table (Hz, deg, dB, ms labelled)."""
    rows = [f'{laws.label(result.controller)} ({params_label or "defaults"}), loop broken at '
            f'the valve command, noise-free plant',
            'x [m]  f_h [Hz]  f_c [Hz]  PM [deg]  f_180 [Hz]  GM [dB]  DM [ms]  f_bw [Hz]  '
            'bw/f_h  stable  unstable at gain  at +delay [samples]']
    for p in result.points:
        m = p.margins
        rows.append(f'{p.position_m:5.3f}  {p.hydraulic_frequency_hz:8.1f}  '
                    f'{_number(m.crossover_frequency_hz):>8}  {_number(m.phase_margin_deg):>8}  '
                    f'{_number(m.phase_crossover_frequency_hz):>10}  '
                    f'{_number(m.gain_margin_db):>7}  {_number(m.delay_margin_s * 1e3, 2):>7}  '
                    f'{_number(m.bandwidth_hz):>9}  {_number(p.bandwidth_ratio, 2):>6}  '
                    f'{"yes" if p.stable else "NO":>6}  {_number(p.empirical_gain, 2):>16}  '
                    f'{p.empirical_delay_samples if p.empirical_delay_samples else "n/a":>19}')
    worst = result.worst['phase_margin_deg']
    rows.append(f'worst phase margin {_number(worst[0])} deg'
                + (f' at {worst[1]:.3f} m' if worst[1] is not None else '')
                + f'; {"admitted" if result.admitted else "NOT admitted"} (needs every point '
                  f'stable and PM >= {margins.ADMITTED_PHASE_MARGIN_DEG:g} deg)')
    return '\n'.join(rows)


def _margins_bode(result, path):
    """Write the Bode diagram of L(jw) at every operating point, as plotting.py draws."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    import numpy as np
    figure = Figure(figsize=(plotting.WIDTH, 2 * plotting.PANEL_HEIGHT + plotting.TITLE_HEIGHT))
    FigureCanvasAgg(figure)
    gain_axis, phase_axis = figure.subplots(2, 1, sharex=True)
    for point, response in zip(result.points, result.responses):
        label = f'x = {point.position_m:.3f} m'
        lines = gain_axis.semilogx(result.frequencies_hz, 20.0 * np.log10(np.abs(response)),
                                   linewidth=plotting.LINE_WIDTH, label=label)
        phase = np.degrees(np.unwrap(np.angle(response)))
        phase -= 360.0 * np.round(phase[0] / 360.0)   # start within (-180, 180]
        phase_axis.semilogx(result.frequencies_hz, phase, linewidth=plotting.LINE_WIDTH,
                            color=lines[0].get_color())
        gain_axis.axvline(point.hydraulic_frequency_hz, color=lines[0].get_color(),
                          linestyle=':', linewidth=plotting.LINE_WIDTH)
    gain_axis.axhline(0.0, **plotting.LIMIT_LINE)
    for level in (-180.0, -540.0):
        phase_axis.axhline(level, **plotting.LIMIT_LINE)
    gain_axis.set_ylabel('|L| [dB]')
    phase_axis.set_ylabel('phase of L [deg]')
    phase_axis.set_xlabel('frequency [Hz] (dotted: hydraulic natural frequency)')
    for axis in (gain_axis, phase_axis):
        axis.grid(True, linewidth=plotting.GRID_LINE_WIDTH)
    gain_axis.legend(loc='lower left')
    figure.suptitle(f'{laws.label(result.controller)}: loop broken at the valve command')
    figure.tight_layout()
    figure.savefig(path, dpi=plotting.DPI)
    return path


# The metrics of every run that must be numbers (metrics.summary); null in a file means NaN.
_CORE_METRICS = ('max_abs_error_m', 'rms_error_m', 'last_cycle_max_abs_error_m',
                 'last_cycle_rms_error_m', 'valve_saturated_fraction', 'max_abs_valve_command_v',
                 'min_pressure_pa', 'max_pressure_pa')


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
                                 help=f'also write DIR/{MARGINS_FILE} and DIR/{MARGINS_FIGURE}')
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

    Invalid input gives one line ``edob-sim: error: ...`` on stderr and status 2; metrics
    that are not finite give one such line and status 1.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:
        return exit_.code
    try:
        return args.handler(args)
    except (ParameterError, TrajectoryError, matrix.ScenarioError, UsageError, study.StudyError,
            study.SchedulerError) as error:
        message = ' '.join(str(error).split())
        print(f'{PROG}: error: {message}', file=sys.stderr)
        return EXIT_USAGE
    except NotFiniteError as error:
        print(f'{PROG}: error: {" ".join(str(error).split())}', file=sys.stderr)
        return EXIT_NOT_FINITE
    except OSError as error:
        print(f'{PROG}: error: {error.filename or ""}: {error.strerror}', file=sys.stderr)
        return EXIT_USAGE


if __name__ == '__main__':
    sys.exit(main())
