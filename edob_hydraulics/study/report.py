"""
The report of a study: REPORT.md and its figures.

REPORT.md holds what was run (base scenario, what was varied, how many runs were ok or
failed), a summary table per controller (median and range of each metric over its ok runs),
the best run under the study's constraint (``best``) overall and per controller, and the
failed runs with their reasons. Figures (``figures/``, matplotlib's Agg backend):

- ``<metric>_vs_<parameter>.png``: each metric against each varied parameter, one series per
  controller that varies it (the median per grid value drawn as a line);
- ``heatmap_<controller>_<metric>.png``: for a controller whose grid has two parameters, the
  median of the metric over the other dimensions (Monte Carlo samples) on that grid.

Metrics are shown in mm, % and MPa (``display``); the rows keep SI units. Each file is
named in the sweep's manifest before it is written (``execute.Output``): the report goes
only into a sweep's own output of the same study.
"""

import math
import os

from edob_hydraulics import display, plotting
from edob_hydraulics.core import config, laws
from edob_hydraulics.study import execute
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

REPORT_FILE = 'REPORT.md'
FIGURES_DIR = 'figures'
MAX_FAILED_SHOWN = 20
LOG_AXIS_RATIO = 100.0   # a positive parameter spanning this factor gets a log axis
FIGURE_SIZE = (plotting.WIDTH, plotting.SINGLE_HEIGHT)

# (suffix of a metric name, scale, unit shown)
_DISPLAY = (('_m', display.MM_PER_M, 'mm'), ('_fraction', display.PERCENT, '%'),
            ('_pa', display.MPA_PER_PA, 'MPa'), ('_v', 1.0, 'V'))


def metric_display(name):
    """Return ``(scale, unit)`` with which the metric ``name`` (SI) is shown."""
    for suffix, scale, unit in _DISPLAY:
        if name.endswith(suffix):
            return scale, unit
    return 1.0, '1'


def _label(name):
    scale, unit = metric_display(name)
    return f'{name} [{unit}]'


def _show(name, value):
    if value is None or not math.isfinite(value):
        return display.MISSING
    scale, _ = metric_display(name)
    return f'{value * scale:.4g}'


def _shown_files(files):
    """Return the params file(s) as text: relative to the working directory where below it."""
    shown = []
    for path in (files,) if isinstance(files, str) else files:
        path = os.path.normpath(os.path.abspath(path))
        below = os.path.relpath(path)
        shown.append(f'`{path if below.startswith(os.pardir) else below}`')
    return ', then '.join(shown)


def _parameter_label(name, schema):
    unit = schema[name].unit if name in schema else ''
    return f'{name} [{unit}]' if unit and unit != '1' else name


def _value(value):
    if isinstance(value, bool):
        return str(value).lower()
    return f'{value:.6g}' if isinstance(value, float) else str(value)


def _numeric(values):
    return all(isinstance(value, (int, float)) and not isinstance(value, bool)
               for value in values)


def _ok(rows, controller=None):
    return [row for row in rows if row['status'] == 'ok'
            and (controller is None or row['controller'] == controller)]


def best_run(study, rows, controller=None):
    """
    Return the best ok row under the study's ``best`` criterion, or None.

    A row whose metrics of the criterion are not those of an ok run (not finite, beyond
    what a run can produce: ``execute.metric_problems``) is none: ``rows`` may be as read
    from a results file.
    """
    if study.best is None:
        return None
    needed = (study.best.metric,) + tuple(name for name, _, _ in study.best.constraints)
    candidates = [row for row in _ok(rows, controller)
                  if not execute.metric_problems(row.get('metrics'), needed)
                  and study.best.admits(row['metrics'])]
    if not candidates:
        return None
    sign = 1.0 if study.best.minimise else -1.0
    return min(candidates, key=lambda row: (sign * row['metrics'][study.best.metric],
                                            row['index']))


def _summary_table(study, rows):
    header = ['controller', 'runs ok', 'failed'] + [
        f'{name} [{metric_display(name)[1]}] median (min .. max)' for name in study.metrics]
    table = []
    for entry in study.controllers:
        mine = [row for row in rows if row['controller'] == entry.name]
        ok = _ok(mine)
        cells = [laws.label(entry.name), str(len(ok)), str(len(mine) - len(ok))]
        for name in study.metrics:
            values = [row['metrics'][name] for row in ok if row['metrics'].get(name) is not None]
            cells.append(f'{_show(name, float(np.median(values)))} ({_show(name, min(values))} '
                         f'.. {_show(name, max(values))})' if values else display.MISSING)
        table.append(cells)
    return display.markdown_table(header, table)


def _best_lines(study, rows):
    if study.best is None:
        return []
    lines = ['', f'## Best run: {study.best.describe()}', '']
    header = ['of', 'run', 'controller', 'parameters'] + [_label(name) for name in study.metrics]
    table = []
    for scope in [None] + [entry.name for entry in study.controllers]:
        row = best_run(study, rows, scope)
        of = 'all' if scope is None else laws.label(scope)
        if row is None:
            table.append([of, display.MISSING, display.MISSING, 'no ok run meets the constraint']
                         + [display.MISSING] * len(study.metrics))
            continue
        parameters = ', '.join(f'{name} = {_value(value)}'
                               for name, value in row['parameters'].items()) or '(base)'
        table.append([of, f'`{row["run_id"]}`', laws.label(row['controller']), parameters]
                     + [_show(name, row['metrics'].get(name)) for name in study.metrics])
    return lines + display.markdown_table(header, table, align=['l'] * 4
                                          + ['r'] * len(study.metrics))


def _failed_lines(rows):
    failed = sorted((row for row in rows if row['status'] == 'failed'),
                    key=lambda row: row['index'])
    if not failed:
        return []
    lines = ['', f'## Failed runs ({len(failed)})', '']
    table = [[f'`{row["run_id"]}`', laws.label(row['controller']),
              ', '.join(f'{name} = {_value(value)}' for name, value in row['parameters'].items())
              or '(base)', row.get('reason') or '']
             for row in failed[:MAX_FAILED_SHOWN]]
    lines += display.markdown_table(['run', 'controller', 'parameters', 'reason'], table,
                                    align=['l'] * 4)
    if len(failed) > MAX_FAILED_SHOWN:
        lines.append(f'\n(and {len(failed) - MAX_FAILED_SHOWN} more: see runs.jsonl)')
    return lines


def _varied_lines(study, schema):
    lines = []
    for name, values in study.grid:
        lines.append(f'- grid, every controller: {_parameter_label(name, schema)} = '
                     + ', '.join(_value(value) for value in values))
    for entry in study.controllers:
        for name, values in entry.grid:
            lines.append(f'- grid, {laws.label(entry.name)} only: '
                         f'{_parameter_label(name, schema)} = '
                         + ', '.join(_value(value) for value in values))
    if study.monte_carlo is not None:
        lines.append(f'- Monte Carlo: {study.monte_carlo.samples} samples, seed '
                     f'{study.monte_carlo.seed}, the same draws for every controller and grid '
                     'point:')
        for name, distribution in study.monte_carlo.parameters:
            if distribution.kind == 'normal':
                shape = f'normal(mean {distribution.mean:g}, std {distribution.std:g})'
                if distribution.low is not None or distribution.high is not None:
                    shape += ' truncated to the range'
            else:
                shape = f'{distribution.kind}({distribution.low:g} .. {distribution.high:g})'
            lines.append(f'  - {_parameter_label(name, schema)}: {shape}')
    return lines or ['- nothing: one run per controller']


def _new_figure():
    figure = Figure(figsize=FIGURE_SIZE)
    FigureCanvasAgg(figure)
    return figure, figure.subplots()


def _log_axis(values):
    positive = [value for value in values if value > 0.0]
    return len(positive) == len(values) and max(positive) >= LOG_AXIS_RATIO * min(positive)


def _safe(name):
    return ''.join(character if character.isalnum() or character in '-_' else '_'
                   for character in name)


def _register(register, name):
    if register is not None:
        register(f'{FIGURES_DIR}/{name}')


def metric_figures(study, rows, directory, schema, register=None):
    """
    Write each metric against each varied parameter; return the file names.

    ``register`` (optional) is called with ``figures/<name>`` before each is written.
    """
    written = []
    for parameter in study.varied():
        for name in study.metrics:
            figure, axis = _new_figure()
            scale, _ = metric_display(name)
            every = []
            drawn = False
            for entry in study.controllers:
                if parameter not in study.varied(entry.name):
                    continue
                points = [(row['parameters'][parameter], row['metrics'][name] * scale)
                          for row in _ok(rows, entry.name)
                          if row['metrics'].get(name) is not None]
                if not points or not _numeric([x for x, _ in points]):
                    continue
                x, y = (np.array(values, dtype=float) for values in zip(*points))
                every += list(x)
                marker = axis.scatter(x, y, s=12, alpha=0.6, label=laws.label(entry.name))
                grid_values = np.unique(x)
                if len(grid_values) < len(x):  # repeated values: a grid, draw the medians
                    axis.plot(grid_values, [np.median(y[x == value]) for value in grid_values],
                              color=marker.get_facecolor()[0], linewidth=plotting.LINE_WIDTH)
                drawn = True
            if not drawn:
                continue
            if _log_axis(every):
                axis.set_xscale('log')
            axis.set_xlabel(_parameter_label(parameter, schema))
            axis.set_ylabel(_label(name))
            axis.grid(True, linewidth=plotting.GRID_LINE_WIDTH)
            axis.legend(loc='best')
            axis.set_title(f'{study.name}: {name} against {parameter}')
            figure.tight_layout()
            file_name = f'{_safe(name)}_vs_{_safe(parameter)}.png'
            _register(register, file_name)
            figure.savefig(os.path.join(directory, file_name), dpi=plotting.DPI)
            written.append(file_name)
    return written


def heatmaps(study, rows, directory, schema, register=None):
    """Write a heatmap per metric for each controller with a two-parameter grid (as above)."""
    written = []
    for entry in study.controllers:
        grid = study.grid + entry.grid
        if len(grid) != 2 or not all(_numeric(values) for _, values in grid):
            continue
        (first, first_values), (second, second_values) = grid
        ok = _ok(rows, entry.name)
        for name in study.metrics:
            scale, _ = metric_display(name)
            cells = np.full((len(second_values), len(first_values)), np.nan)
            for row_index, y_value in enumerate(second_values):
                for column, x_value in enumerate(first_values):
                    values = [row['metrics'][name] * scale for row in ok
                              if row['parameters'][first] == x_value
                              and row['parameters'][second] == y_value
                              and row['metrics'].get(name) is not None]
                    if values:
                        cells[row_index, column] = np.median(values)
            figure, axis = _new_figure()
            image = axis.imshow(cells, origin='lower', aspect='auto', cmap='viridis')
            figure.colorbar(image, ax=axis, label=_label(name) + (
                ' (median)' if study.monte_carlo is not None else ''))
            for row_index in range(cells.shape[0]):
                for column in range(cells.shape[1]):
                    text = display.MISSING if np.isnan(cells[row_index, column]) \
                        else f'{cells[row_index, column]:.3g}'
                    axis.text(column, row_index, text, ha='center', va='center', fontsize=7,
                              color='white')
            axis.set_xticks(range(len(first_values)), [_value(v) for v in first_values])
            axis.set_yticks(range(len(second_values)), [_value(v) for v in second_values])
            axis.set_xlabel(_parameter_label(first, schema))
            axis.set_ylabel(_parameter_label(second, schema))
            axis.set_title(f'{laws.label(entry.name)}: {name}')
            figure.tight_layout()
            file_name = f'heatmap_{_safe(entry.name)}_{_safe(name)}.png'
            _register(register, file_name)
            figure.savefig(os.path.join(directory, file_name), dpi=plotting.DPI)
            written.append(file_name)
    return written


def write_report(study, runs, rows, out):
    """
    Write REPORT.md and the figures of a study into ``out``; return the report's path.

    ``rows`` is ``{run_id: row}`` of the recorded runs of the plan ``runs``. ``out`` must
    be new, empty or a sweep's own output of ``study`` (else DirectoryError, nothing
    written); the manifest names each file before it is written.
    """
    output = execute.Output(study, out)
    schema = config.load_schema()
    ordered = sorted(rows.values(), key=lambda row: row['index'])
    figures_dir = os.path.join(out, FIGURES_DIR)
    output.add(FIGURES_DIR)
    os.makedirs(figures_dir, exist_ok=True)
    figures = metric_figures(study, ordered, figures_dir, schema, output.add) + heatmaps(
        study, ordered, figures_dir, schema, output.add)
    ok = len(_ok(ordered))
    lines = [f'# Study {study.name}', '']
    if study.description:
        lines += [' '.join(study.description.split()), '']
    lines += [f'- study file: `{study.path}`',
              f'- runs: {len(runs)} planned, {ok} ok, {len(ordered) - ok} failed'
              + (f', {len(runs) - len(ordered)} not run yet' if len(runs) > len(ordered)
                 else ''),
              f'- each run: {study.duration:g} s simulated'
              + (f', params file {_shown_files(study.params_file)}' if study.params_file
                 else '')
              + (', with ' + ', '.join(f'{name} = {_value(value)}'
                                       for name, value in study.overrides)
                 if study.overrides else '')]
    for entry in study.controllers:
        if entry.overrides:
            lines.append(f'- {laws.label(entry.name)} also: ' + ', '.join(
                f'{name} = {_value(value)}' for name, value in entry.overrides))
    lines += ['', '## Varied', ''] + _varied_lines(study, schema)
    lines += ['', '## Summary per controller (ok runs)', ''] + _summary_table(study, ordered)
    lines += _best_lines(study, ordered)
    lines += _failed_lines(ordered)
    if figures:
        lines += ['', '## Figures', ''] + [f'- [{name}]({FIGURES_DIR}/{name})'
                                           for name in figures]
    lines += ['', 'Every run, its parameters and metrics (SI units): `runs.jsonl`; the study '
                  'as read: `study.json`.', '']
    path = os.path.join(out, REPORT_FILE)
    output.add(REPORT_FILE)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines))
    return path
