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
The closed-loop replay, REPORT.md and the figures of an identification.

The replay runs edob-sim's closed loop (core.simulation.simulate) on the identified plant
with the recorded reference (written as a trajectory CSV, ``replay_reference.csv``) and the
controller the bag names (edobnc where it names none), from the recorded position at the
start of its window: the held-out part and REPLAY_LEAD before it, at most REPLAY_LIMIT; it
compares position and pressures with the recording over the held-out part (of the held-out
bag, or of the one bag). The figures are drawn on matplotlib's Agg canvas, as
edob_hydraulics.plotting draws its own.
"""

import os

from edob_hydraulics import plotting
from edob_hydraulics.core import simulation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

REPORT_FILE = 'REPORT.md'
REPLAY_CSV = 'replay_reference.csv'
REPLAY_LEAD = 2.0      # [s] replayed before the held-out part: the loop's start-up settles
REPLAY_LIMIT = 30.0    # [s] replayed at most (the reference CSV stays below its 4 MiB limit)
FIGURES = {'prediction': 'prediction.png', 'replay': 'replay.png', 'load': 'load_fit.png'}


def replay(segments, held_out, values, out, controller=None):
    """Return the replay's RMS against the recording (module docstring) and the run."""
    target = held_out[0]
    # the held-out part itself where it is one of the segments (a bag cut at its gaps)
    whole = next((s for s in segments if s is target),
                 next(s for s in segments if s.path == target.path))
    dt = whole.sample_time
    compared = len(whole) - len(target) if target is not whole else 0
    # The window replayed: the held-out part and a lead-in before it (the controller and
    # the observer start over at its first sample), at most REPLAY_LIMIT long.
    first = max(0, compared - int(round(REPLAY_LEAD / dt)),
                len(whole) - int(round(REPLAY_LIMIT / dt)))
    path = os.path.join(out, REPLAY_CSV)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('time,position,velocity,acceleration,jerk\n')
        for time, row in zip(whole.time[first:] - whole.time[first], whole.reference[first:]):
            stream.write(f'{time:.6f},' + ','.join(f'{float(v):.10g}' for v in row) + '\n')
    name = controller or whole.controller or 'edobnc'
    values = dict(values, **{'trajectory.kind': 'csv', 'trajectory.csv_file': path,
                             'initial_position': float(whole.position[first])})
    run = simulation.simulate(values, name, (len(whole) - first) * dt)
    start = max(compared - first, 0)     # the first compared sample, in the run
    found = {}
    for signal, recorded in (('rod_position', whole.position),
                             ('piston_pressure', whole.piston_pressure),
                             ('rod_pressure', whole.rod_pressure)):
        count = len(run[signal])
        error = run[signal][start:] - recorded[first + start:first + count]
        found[signal + ('_m' if signal == 'rod_position' else '_pa')] = float(
            np.sqrt(np.mean(error ** 2)))
    tracking = run['rod_position'][start:] - run['reference_position'][start:]
    recorded_tracking = whole.position[first + start:] - whole.reference[first + start:, 0]
    return {'controller': name, 'rms': found,
            'tracking_rms_m': {'replay': float(np.sqrt(np.mean(tracking ** 2))),
                               'recording': float(np.sqrt(np.mean(recorded_tracking ** 2)))},
            'from_s': float(whole.time[first + start]), 'run': run, 'segment': whole,
            'start': start, 'window_start_s': float(whole.time[first])}


def _figure(panels):
    figure = Figure(figsize=(plotting.WIDTH, plotting.PANEL_HEIGHT * panels
                             + plotting.TITLE_HEIGHT))
    FigureCanvasAgg(figure)
    return figure, figure.subplots(panels, 1, sharex=True, squeeze=False)[:, 0]


def _save(figure, axes, path, title):
    axes[-1].set_xlabel('time [s]')
    for axis in axes:
        axis.grid(True, linewidth=plotting.GRID_LINE_WIDTH)
        if axis.get_legend_handles_labels()[0]:
            axis.legend(loc='upper right')
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=plotting.DPI)
    return path


def prediction_figure(prediction, path):
    """Overlay the 50 ms-ahead predictions on the recording: x1, P1, P2."""
    traces = prediction['traces']
    segment = traces['segment']
    figure, axes = _figure(3)
    for axis, column, recorded, scale, label in (
            (axes[0], 0, segment.position, 1e3, 'x1 [mm]'),
            (axes[1], 2, segment.piston_pressure, 1e-6, 'P1 [MPa]'),
            (axes[2], 3, segment.rod_pressure, 1e-6, 'P2 [MPa]')):
        axis.plot(segment.time, recorded * scale, linewidth=plotting.LINE_WIDTH,
                  label='recorded')
        axis.plot(traces['time'], traces['state'][:, column] * scale, '.',
                  markersize=plotting.MARKER_SIZE, label='predicted 50 ms ahead')
        axis.set_ylabel(label)
    return _save(figure, axes, path, 'k-step-ahead prediction on held-out data')


def replay_figure(found, path):
    """Overlay the closed-loop replay on the recording: x1, P1, P2."""
    run, segment = found['run'], found['segment']
    figure, axes = _figure(3)
    count = len(run.time)
    first = int(round(found['window_start_s'] / segment.sample_time))
    for axis, signal, recorded, scale, label in (
            (axes[0], 'rod_position', segment.position, 1e3, 'x1 [mm]'),
            (axes[1], 'piston_pressure', segment.piston_pressure, 1e-6, 'P1 [MPa]'),
            (axes[2], 'rod_pressure', segment.rod_pressure, 1e-6, 'P2 [MPa]')):
        axis.plot(segment.time[first:first + count], recorded[first:first + count] * scale,
                  linewidth=plotting.LINE_WIDTH, label='recorded')
        axis.plot(run.time + found['window_start_s'], run[signal] * scale,
                  linewidth=plotting.LINE_WIDTH, label='replay, identified plant')
        axis.axvline(found['from_s'], **plotting.LIMIT_LINE)
    axes[0].set_ylabel('x1 [mm]')
    axes[1].set_ylabel('P1 [MPa]')
    axes[2].set_ylabel('P2 [MPa]')
    return _save(figure, axes, path, f'closed-loop replay ({found["controller"]}); '
                                     'held out right of the dashed line')


def load_figure(result, held_out, path):
    """Plot the measured load force against velocity beside each model's, held-out data."""
    from edob_hydraulics.identification import identify, load_fit
    del identify
    figure = Figure(figsize=(plotting.WIDTH, plotting.SINGLE_HEIGHT))
    FigureCanvasAgg(figure)
    axis = figure.subplots()
    geometry = result.summary.get('_geometry')
    signals = load_fit.prepare(held_out[0], geometry)
    y = signals.smoother.trim(signals.force)
    v = signals.smoother.trim(signals.velocity)
    axis.plot(v * 1e3, y * 1e-3, ',', color='grey', label='measured (force balance)')
    for model, fitted in result.loads.items():
        x = load_fit.smoothed_regressors(signals, model,
                                         fitted.values['friction_velocity_band'],
                                         fitted._shape())
        theta = np.array([fitted.values[name] for name in load_fit.NAMES[model]])
        axis.plot(v * 1e3, (x @ theta) * 1e-3, ',', label=f'{model} fit')
    axis.set_xlabel('velocity [mm/s]')
    axis.set_ylabel('load force [kN]')
    axis.grid(True, linewidth=plotting.GRID_LINE_WIDTH)
    axis.legend(loc='upper left', markerscale=20)
    figure.suptitle('load force against velocity, held-out data')
    figure.tight_layout()
    figure.savefig(path, dpi=plotting.DPI)
    return path


def _value(entry):
    if entry.get('identified') is False:
        return f'not identified: {entry["why"]}'
    error = entry['standard_error']
    shown = 'not resolved' if error is None or not np.isfinite(error) else f'{error:.3g}'
    return f'{entry["value"]:.5g} +- {shown} {entry["unit"]}'


def write(result, held_out, out):
    """Write the figures and REPORT.md; return ``{name: path}``."""
    files = {}
    chosen = result.validation[result.chosen]['prediction']
    files['prediction'] = prediction_figure(chosen, os.path.join(out, FIGURES['prediction']))
    if 'replay' in result.validation:
        files['replay'] = replay_figure(result.validation['replay'],
                                        os.path.join(out, FIGURES['replay']))
    if '_geometry' in result.summary:
        files['load'] = load_figure(result, held_out, os.path.join(out, FIGURES['load']))
        del result.summary['_geometry']
    summary = result.summary
    lines = ['# Plant identification', '',
             'Bags: ' + ', '.join(f'`{path}`' for path in summary['bags']) + '.',
             f'Solenoid on: {summary["solenoid_on"]}. Profile: `profile.yaml` '
             '(`edob-sim run --profile ' + os.path.join(out, 'profile.yaml') + '`).', '',
             '## Valve', '', '| parameter | value |', '|---|---|']
    lines += [f'| {name} | {_value(entry)} |' for name, entry in summary['valve'].items()]
    lines += ['', '## Hydraulics (eqs. 2-3, 5-6, 9)', '', '| parameter | value |', '|---|---|']
    lines += [f'| {name} | {_value(entry)} |' for name, entry in summary['hydraulics'].items()]
    lines += ['', '## Load (eq. 1)', '',
              f'Chosen hysteresis model: **{result.chosen}** '
              f'({summary["validation"]["chosen_by"]}).', '',
              '| model | held-out force RMS [N] | 50 ms prediction RMS x1 [mm] | P1 [MPa] | '
              'P2 [MPa] |', '|---|---:|---:|---:|---:|']
    for model, entry in summary['load'].items():
        rms = entry['prediction_rms']
        lines.append(f'| {model} | {entry["validation"]["force_balance_rms_n"]:.4g} | '
                     f'{rms["position_m"] * 1e3:.4g} | {rms["piston_pressure_pa"] * 1e-6:.4g} | '
                     f'{rms["rod_pressure_pa"] * 1e-6:.4g} |')
    for model, entry in summary['load'].items():
        lines += ['', f'### {model}', '', '| parameter | value | without instruments |',
                  '|---|---|---|']
        for name, found in entry['values'].items():
            plain = entry['least_squares_without_instruments'].get(name)
            lines.append(f'| {name} | {_value(found)} | '
                         + (f'{plain:.5g}' if plain is not None else '') + ' |')
    if 'replay' in summary['validation']:
        found = summary['validation']['replay']
        lines += ['', '## Closed-loop replay', '',
                  f'{found["controller"]} with the recorded reference on the identified plant, '
                  f'compared from {found["from_s"]:.3g} s: RMS x1 '
                  f'{found["rms"]["rod_position_m"] * 1e3:.4g} mm, P1 '
                  f'{found["rms"]["piston_pressure_pa"] * 1e-6:.4g} MPa, P2 '
                  f'{found["rms"]["rod_pressure_pa"] * 1e-6:.4g} MPa; tracking error RMS '
                  f'{found["tracking_rms_m"]["replay"] * 1e3:.4g} mm replayed, '
                  f'{found["tracking_rms_m"]["recording"] * 1e3:.4g} mm recorded.']
    lines += ['', '## Figures', '']
    lines += [f'- `{os.path.basename(path)}`' for path in files.values()]
    path = os.path.join(out, REPORT_FILE)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines) + '\n')
    files['report'] = path
    return files
