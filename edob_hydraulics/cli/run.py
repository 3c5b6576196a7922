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
edob-run: run scenarios through the ROS nodes as separate processes, record, evaluate.

One bag per controller (edob_hydraulics.node_runs), then edob-evaluate over all of them.
``--plant`` is a plant of the loop description (core/laws/loop.py): ``bench`` runs
hardware_bridge against a bench_emulator instead of plant_sim (realtime only).
``--profile NAME`` runs the plant profile ``params/profiles/NAME.yaml`` (as ``edob-sim run
--profile``): plant_sim takes it through the run's params file, bench_emulator as its own
``--profile``.

After each run two verdicts, each with its figure (``node_runs.judge``): *loop valid* (a
plant with a far end only: no target watchdog trip while armed, deadline misses within
``verdict.deadline_miss_bound``, the emulator itself late in at most 0.1 % of the samples;
plant_sim's loop is "not judged") and *recording complete* (samples missing from the bag,
messages the bounded publishing queue dropped). A loop that is not valid ends edob-run with
exit code 1 and one line on stderr naming it, after the evaluation is written.
Exit code 2 with one line on bad input.
"""

import json
import math
import os
import sys

from edob_hydraulics import node_runs, preflight
from edob_hydraulics.cli import evaluate, parsing
from edob_hydraulics.cli.parsing import EXIT_USAGE, OneLineParser
from edob_hydraulics.core import config, laws
from edob_hydraulics.core.laws import loop
from edob_hydraulics.core.trajectory import trajectory_from_parameters
from edob_hydraulics.errors import EdobError

PROG = 'edob-run'
DEFAULT_DURATION = 40.0      # [s] four cycles of the slow reference


def _parser():
    parser = OneLineParser(prog=PROG, description=__doc__.split('\n\n')[0])
    parser.add_argument('--controller', default='edobnc',
                        help='controller, a comma-separated list, or "all" '
                             f'({", ".join(laws.names())})')
    parser.add_argument('--trajectory', default='slow',
                        choices=config.load_schema()['trajectory.kind'].choices)
    parser.add_argument('--solenoid', default='on', choices=('on', 'off'))
    parser.add_argument('--duration', type=float, default=DEFAULT_DURATION,
                        help='simulated time [s] (default %(default)s)')
    forced = ', '.join(f'{entry.name}: {entry.clock_mode}' for entry in loop.PLANTS.values()
                       if entry.clock_mode)
    parser.add_argument('--clock-mode', choices=('lockstep', 'realtime'),
                        help=f'default: lockstep, or the one the plant runs in ({forced})')
    parser.add_argument('--plant', default=loop.DEFAULT_PLANT, choices=loop.plant_names(),
                        help=loop.summary())
    parser.add_argument('--storage', default='mcap', choices=('mcap', 'sqlite3'))
    parser.add_argument('--out', default='out/ros_run', help='output directory')
    parser.add_argument('--profile', metavar='NAME',
                        help='plant profile params/profiles/NAME.yaml, applied before --params '
                             'and --set, as edob-sim run --profile ('
                             + ', '.join(config.profile_names()) + ')')
    parser.add_argument('--params', action='append', default=[],
                        help='extra params file (ROS format) for every node (repeatable: '
                             'later files win)')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='override a parameter (repeatable)')
    parser.add_argument('--composed', action='store_true',
                        help='the nodes in one process and one executor (edob_container)')
    parser.add_argument('--loop', default=node_runs.TOPICS,
                        choices=(node_runs.TOPICS, node_runs.DIRECT),
                        help='topics: every message through ROS (default); direct: '
                             "edob_container's direct loop, one thread per sample (realtime "
                             'only; implies --composed)')
    parser.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID for the nodes')
    parser.add_argument('--no-evaluate', action='store_true', help='record only')
    return parser


def controllers_of(text):
    """Return the controllers a ``--controller`` value names."""
    names = list(laws.names()) if text == 'all' else [
        name.strip() for name in text.split(',') if name.strip()]
    unknown = [name for name in names if name not in laws.CONTROLLERS]
    if unknown or not names:
        raise node_runs.RunError(f'unknown controller {unknown[0] if unknown else text!r} '
                                 f'(known: {", ".join(laws.names())}, all)')
    return names


def _metrics(out, controller, controllers):
    """Return the metrics.json the evaluation wrote for ``controller``'s bag."""
    path = os.path.join(out, 'evaluation', f'{controller}_bag', 'metrics.json')
    if len(controllers) == 1:
        path = os.path.join(out, 'evaluation', 'metrics.json')
    with open(path, encoding='utf-8') as stream:
        return json.load(stream)


def _print_figures(out, controllers):
    for controller in controllers:
        metrics = _metrics(out, controller, controllers)
        print(f'{controller}: max |e| {metrics["max_abs_error_m"] * 1e3:.4f} mm, '
              f'RMS {metrics["rms_error_m"] * 1e3:.4f} mm, last cycle max '
              f'{metrics["last_cycle_max_abs_error_m"] * 1e3:.4f} mm / RMS '
              f'{metrics["last_cycle_rms_error_m"] * 1e3:.4f} mm, valve saturated '
              f'{metrics["valve_saturated_fraction"] * 100:.2f} % '
              f'({metrics.get("samples", "?")} samples, from the bag)')


def _plant_text(plant):
    """Return what a run's line says of a plant other than the default (its node, far end)."""
    if plant.name == loop.DEFAULT_PLANT:
        return ''
    return f', {plant.name} ({", ".join(filter(None, (plant.node, plant.far_end)))})'


def verdicts(results, recorded, bound):
    """
    Return ``{controller: (loop valid, recording complete)}`` and the line of a failed loop.

    ``results``: ``{controller: node_runs.RunResult}``; ``recorded``: ``{controller:
    samples in its bag}`` (empty: not evaluated); ``bound``: verdict.deadline_miss_bound.
    The line (None when every loop judged is valid) names each loop that is not, with its
    figure.
    """
    judged = {controller: node_runs.judge(result, recorded.get(controller), bound)
              for controller, result in results.items()}
    failed = [f'{controller}: {loop_valid.figure}' for controller, (loop_valid, _)
              in judged.items() if loop_valid.passed is False]
    line = f'{PROG}: loop not valid: {"; ".join(failed)}' if failed else None
    return judged, line


def _report_verdicts(judged, line):
    """Print each run's verdicts; the failed loop's line on stderr; return the exit code."""
    for controller, pair in judged.items():
        for verdict in pair:
            print(f'{PROG}: {controller}: {verdict.text()}')
    if line is None:
        return 0
    print(' '.join(line.split()), file=sys.stderr)
    return 1


def main(argv=None):
    """Run ``edob-run``; return the exit code (2 with one line on bad input, an EdobError)."""
    try:
        arguments = _parser().parse_args(argv)
    except SystemExit as exit_:
        return exit_.code
    try:
        return run_scenarios(arguments)
    except EdobError as error:
        parsing.print_error(PROG, error)
        return EXIT_USAGE


def run_scenarios(arguments):
    """Run each controller of parsed ``arguments``, evaluate the bags; return the exit code."""
    controllers = controllers_of(arguments.controller)
    plant = loop.plant(arguments.plant)
    if plant.clock_mode and arguments.clock_mode not in (None, plant.clock_mode):
        # A plant forces realtime only (loop.FORCED_CLOCK_MODES): a rig's wall clock.
        raise node_runs.RunError(f'--plant {plant.name} runs on the wall clock: '
                                 f'--clock-mode {arguments.clock_mode} is not possible '
                                 '(a rig cannot wait)')
    arguments.clock_mode = arguments.clock_mode or plant.clock_mode or 'lockstep'
    if arguments.loop == node_runs.DIRECT and arguments.clock_mode != 'realtime':
        raise node_runs.RunError('--loop direct runs in realtime only: add --clock-mode '
                                 'realtime (in lockstep the plant waits for each command)')
    if not (math.isfinite(arguments.duration) and arguments.duration > 0.0):
        raise node_runs.RunError(f'--duration must be a finite, positive number of '
                                 f'seconds, got {arguments.duration:g}')
    overrides = [f'trajectory.kind={arguments.trajectory}',
                 f'load.solenoid_on={arguments.solenoid == "on"}',
                 f'clock_mode={arguments.clock_mode}'] + arguments.set
    files = [config.profile_file(arguments.profile)] if arguments.profile else []
    values = config.load_parameters(files + arguments.params, overrides)
    trajectory_from_parameters(values)
    # The evaluation holds the bags' samples as a simulation holds its results.
    preflight.check_duration(arguments.duration, values, controllers)
    if os.path.isdir(arguments.out) and os.listdir(arguments.out):
        raise node_runs.RunError(f'--out {arguments.out} is not empty')
    preflight.check_out_directory(arguments.out)
    env = node_runs.environment(arguments.domain_id)
    results = {}
    for controller in controllers:
        print(f'{PROG}: {controller}: {arguments.duration:g} s of {arguments.trajectory}, '
              f'solenoid {arguments.solenoid}, {arguments.clock_mode}'
              + (', direct loop' if arguments.loop == node_runs.DIRECT else
                 ', composed' if arguments.composed else '')
              + _plant_text(plant)
              + (f', profile {arguments.profile}' if arguments.profile else ''), flush=True)
        results[controller] = node_runs.run_controller(
            values, controller, arguments.duration, arguments.clock_mode, arguments.storage,
            os.path.join(arguments.out, controller), env, arguments.params,
            arguments.composed, arguments.plant, arguments.profile, arguments.loop)
    bound = values['verdict.deadline_miss_bound']
    if arguments.no_evaluate:
        return _report_verdicts(*verdicts(results, {}, bound))
    evaluation = os.path.join(arguments.out, 'evaluation')
    labels = []
    for controller in controllers:
        labels += ['--label', controller]
    code = evaluate.main([result.bag for result in results.values()]
                         + ['--out', evaluation] + labels)
    if code != 0:
        _report_verdicts(*verdicts(results, {}, bound))
        return code
    _print_figures(arguments.out, controllers)
    report = os.path.join(evaluation, 'REPORT.md' if len(controllers) > 1 else 'metrics.json')
    print(f'{PROG}: bags in {arguments.out}/<controller>/, evaluation in {evaluation} '
          f'(see {report} and the PNG figures)')
    recorded = {controller: _metrics(arguments.out, controller, controllers).get('samples', 0)
                for controller in controllers}
    return _report_verdicts(*verdicts(results, recorded, bound))


if __name__ == '__main__':
    raise SystemExit(main())
