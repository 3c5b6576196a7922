"""
edob-run: run scenarios through the ROS nodes as separate processes, record, evaluate.

One bag per controller (edob_hydraulics.node_runs), then edob-evaluate over all of them.
``--plant`` is a plant of the loop description (core/laws/loop.py): ``bench`` runs
hardware_bridge against a bench_emulator instead of plant_sim (realtime only).
Exit code 2 with one line on bad input.
"""

import argparse
import json
import math
import os
import sys

from edob_hydraulics import node_runs
from edob_hydraulics.cli import evaluate, sim
from edob_hydraulics.core import config, laws
from edob_hydraulics.core.errors import ParameterError, TrajectoryError
from edob_hydraulics.core.laws import loop
from edob_hydraulics.core.trajectory import trajectory_from_parameters

PROG = 'edob-run'
DEFAULT_DURATION = 40.0      # [s] four cycles of the slow reference


def _parser():
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0])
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
    parser.add_argument('--params', help='extra params file (ROS format) for every node')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='override a parameter (repeatable)')
    parser.add_argument('--composed', action='store_true',
                        help='the nodes in one process and one executor (edob_container)')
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


def _print_figures(out, controllers):
    for controller in controllers:
        path = os.path.join(out, 'evaluation', f'{controller}_bag', 'metrics.json')
        if len(controllers) == 1:
            path = os.path.join(out, 'evaluation', 'metrics.json')
        with open(path, encoding='utf-8') as stream:
            metrics = json.load(stream)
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


def main(argv=None):
    """Run ``edob-run``; return the exit code."""
    arguments = _parser().parse_args(argv)
    try:
        controllers = controllers_of(arguments.controller)
        plant = loop.plant(arguments.plant)
        if plant.clock_mode and arguments.clock_mode not in (None, plant.clock_mode):
            # A plant forces realtime only (loop.FORCED_CLOCK_MODES): a rig's wall clock.
            raise node_runs.RunError(f'--plant {plant.name} runs on the wall clock: '
                                     f'--clock-mode {arguments.clock_mode} is not possible '
                                     '(a rig cannot wait)')
        arguments.clock_mode = arguments.clock_mode or plant.clock_mode or 'lockstep'
        if not (math.isfinite(arguments.duration) and arguments.duration > 0.0):
            raise node_runs.RunError(f'--duration must be a finite, positive number of '
                                     f'seconds, got {arguments.duration:g}')
        overrides = [f'trajectory.kind={arguments.trajectory}',
                     f'load.solenoid_on={arguments.solenoid == "on"}',
                     f'clock_mode={arguments.clock_mode}'] + arguments.set
        values = config.load_parameters(arguments.params, overrides)
        trajectory_from_parameters(values)
        # The evaluation holds the bags' samples as a simulation holds its results.
        sim.check_duration(arguments.duration, values, controllers)
        if os.path.isdir(arguments.out) and os.listdir(arguments.out):
            raise node_runs.RunError(f'--out {arguments.out} is not empty')
        sim.check_out_directory(arguments.out)
        env = node_runs.environment(arguments.domain_id)
        bags = []
        for controller in controllers:
            print(f'{PROG}: {controller}: {arguments.duration:g} s of {arguments.trajectory}, '
                  f'solenoid {arguments.solenoid}, {arguments.clock_mode}'
                  + (', composed' if arguments.composed else '')
                  + _plant_text(plant), flush=True)
            bags.append(node_runs.run_controller(
                values, controller, arguments.duration, arguments.clock_mode, arguments.storage,
                os.path.join(arguments.out, controller), env, arguments.params,
                arguments.composed, arguments.plant))
    except (node_runs.RunError, ParameterError, TrajectoryError, sim.UsageError) as error:
        print(f'{PROG}: error: {" ".join(str(error).split())}', file=sys.stderr)
        return 2
    if arguments.no_evaluate:
        return 0
    evaluation = os.path.join(arguments.out, 'evaluation')
    labels = []
    for controller in controllers:
        labels += ['--label', controller]
    code = evaluate.main(bags + ['--out', evaluation] + labels)
    if code != 0:
        return code
    _print_figures(arguments.out, controllers)
    report = os.path.join(evaluation, 'REPORT.md' if len(controllers) > 1 else 'metrics.json')
    print(f'{PROG}: bags in {arguments.out}/<controller>/, evaluation in {evaluation} '
          f'(see {report} and the PNG figures)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
