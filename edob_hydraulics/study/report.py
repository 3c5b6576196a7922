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
The report of a study: REPORT.md and its figures.

REPORT.md holds what was run (base scenario, what was varied, how many runs were ok or
failed), a summary table per controller (median and range of each metric over its ok runs),
the best run under the study's constraint (``best``) overall and per controller, and the
failed runs with their reasons. Figures (``figures/``, matplotlib's Agg backend):

- ``<metric>_vs_<parameter>.png``: each metric against each varied parameter, one series per
  controller that varies it: up to SCATTER_LIMIT ok runs of a controller as one point each
  (the median per grid value drawn as a line); beyond, where the points would be
  unreadable, the median and the 25-75 % and 5-95 % bands, per grid value or per bin of
  the parameter (QUANTILE_BINS bins of equal count);
- ``hist_<metric>.png``: in a study with a controller of more than SCATTER_LIMIT ok runs,
  the histogram of each metric, one per controller;
- ``heatmap_<controller>_<metric>.png``: for a controller whose grid has two parameters, the
  median of the metric over the other dimensions (Monte Carlo samples) on that grid.

Everything is computed over the study's columns (``table.read_table``: one pass over the
rows, streamed from the results file), so a study of 10^5 runs reports in seconds with
memory flat in its count of runs.

Metrics are shown in mm, % and MPa (``display``); the rows keep SI units. Each file is
named in the sweep's manifest before it is written (``execute.Output``): the report goes
only into a sweep's own output of the same study.
"""

from __future__ import annotations

import math
import os
from typing import Any, Callable, Iterable, Mapping, Sequence, TYPE_CHECKING

from edob_hydraulics import display, plotting
from edob_hydraulics.core import config, laws
from edob_hydraulics.study import execute, table as columns
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

if TYPE_CHECKING:
    from edob_hydraulics.study.plan import Run
    from edob_hydraulics.study.spec import Study
    from edob_hydraulics.study.table import Table
    from matplotlib.axes import Axes

REPORT_FILE = 'REPORT.md'
FIGURES_DIR = 'figures'
MAX_FAILED_SHOWN = 20
SCATTER_LIMIT = 2000     # ok runs of a controller drawn one point each; beyond: quantiles
QUANTILE_BINS = 30       # bins of a parameter with more values than this, for the quantiles
HISTOGRAM_BINS = 60
LOG_AXIS_RATIO = 100.0   # a positive parameter spanning this factor gets a log axis
FIGURE_SIZE = (plotting.WIDTH, plotting.SINGLE_HEIGHT)

# (suffix of a metric name, scale, unit shown)
_DISPLAY = (('_m', display.MM_PER_M, 'mm'), ('_fraction', display.PERCENT, '%'),
            ('_pa', display.MPA_PER_PA, 'MPa'), ('_v', 1.0, 'V'))


def metric_display(name: str) -> tuple[float, str]:
    """Return ``(scale, unit)`` with which the metric ``name`` (SI) is shown."""
    for suffix, scale, unit in _DISPLAY:
        if name.endswith(suffix):
            return scale, unit
    return 1.0, '1'


def _label(name: str) -> str:
    scale, unit = metric_display(name)
    return f'{name} [{unit}]'


def _show(name: str, value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return display.MISSING
    scale, _ = metric_display(name)
    return f'{value * scale:.4g}'


def _shown_files(files: str | Sequence[str]) -> str:
    """Return the params file(s) as text: relative to the working directory where below it."""
    shown: list[str] = []
    for path in (files,) if isinstance(files, str) else files:
        path = os.path.normpath(os.path.abspath(path))
        below = os.path.relpath(path)
        shown.append(f'`{path if below.startswith(os.pardir) else below}`')
    return ', then '.join(shown)


def _parameter_label(name: str, schema: Mapping[str, config.ParameterSpec]) -> str:
    unit = schema[name].unit if name in schema else ''
    return f'{name} [{unit}]' if unit and unit != '1' else name


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    return f'{value:.6g}' if isinstance(value, float) else str(value)


def _numeric(values: Iterable[Any]) -> bool:
    return all(isinstance(value, (int, float)) and not isinstance(value, bool)
               for value in values)


def _ok(rows: Iterable[Mapping[str, Any]],
        controller: str | None = None) -> list[Mapping[str, Any]]:
    return [row for row in rows if row['status'] == 'ok'
            and (controller is None or row['controller'] == controller)]


def best_run(study: Study, rows: Iterable[Mapping[str, Any]],
             controller: str | None = None) -> Mapping[str, Any] | None:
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
    return min(candidates, key=lambda row: (
        sign * row['metrics'][study.best.metric],  # type: ignore[union-attr]   # not None
        row['index']))


def best_position(study: Study, table: Table, controller: str | None = None) -> int | None:
    """
    Return the position in ``table`` of the best ok run under ``best`` (None: none).

    As ``best_run``: the least (or greatest) metric among the ok runs (of ``controller``)
    that meet the constraints, the first in the plan on a tie.
    """
    if study.best is None or not len(table):
        return None
    mask = table.ok(controller)
    needed = (study.best.metric,) + tuple(name for name, _, _ in study.best.constraints)
    for name in needed:
        low, high = execute.metric_range(name)
        values = table.metrics[name]
        with np.errstate(invalid='ignore'):
            mask &= np.isfinite(values) & (values >= low) & (values <= high)
    for name, least, most in study.best.constraints:
        values = table.metrics[name]
        with np.errstate(invalid='ignore'):
            if least is not None:
                mask &= values >= least
            if most is not None:
                mask &= values <= most
    candidates = np.flatnonzero(mask)
    if not candidates.size:
        return None
    sign = 1.0 if study.best.minimise else -1.0
    keys = sign * table.metrics[study.best.metric][candidates]
    chosen = candidates[np.lexsort((table.index[candidates], keys))[0]]
    return int(chosen)


def _summary_table(study: Study, table: Table) -> list[str]:
    header = ['controller', 'runs ok', 'failed'] + [
        f'{name} [{metric_display(name)[1]}] median (min .. max)' for name in study.metrics]
    rows: list[list[str]] = []
    for entry in study.controllers:
        mine = table.controller == entry.name
        ok = table.ok(entry.name)
        cells = [laws.label(entry.name), str(int(ok.sum())), str(int(mine.sum() - ok.sum()))]
        for name in study.metrics:
            values = table.metrics[name][ok]
            values = values[np.isfinite(values)]
            cells.append(f'{_show(name, float(np.median(values)))} '
                         f'({_show(name, float(values.min()))} .. '
                         f'{_show(name, float(values.max()))})' if values.size
                         else display.MISSING)
        rows.append(cells)
    return display.markdown_table(header, rows)


def _quantile_table(study: Study, table: Table) -> list[str]:
    """Return the 5/25/50/75/95 % quantiles per controller and metric (a large study)."""
    header = ['controller', 'metric', 'p5', 'p25', 'median', 'p75', 'p95']
    rows: list[list[str]] = []
    for entry in study.controllers:
        ok = table.ok(entry.name)
        for name in study.metrics:
            values = table.metrics[name][ok]
            values = values[np.isfinite(values)]
            if not values.size:
                continue
            quantiles = np.quantile(values, (0.05, 0.25, 0.5, 0.75, 0.95))
            rows.append([laws.label(entry.name), _label(name)]
                        + [_show(name, float(value)) for value in quantiles])
    if not rows:
        return []
    return ['', '## Quantiles per controller (ok runs)', ''] + display.markdown_table(
        header, rows, align=['l', 'l'] + ['r'] * 5)


def _best_lines(study: Study, table: Table, rows: Mapping[str, Mapping[str, Any]]) -> list[str]:
    if study.best is None:
        return []
    # A search's best is its best feasible trial, named by its number (study.search).
    heading = 'Best feasible trial' if study.search is not None else 'Best run'
    lines = ['', f'## {heading}: {study.best.describe()}', '']
    header = ['of', 'run', 'controller', 'parameters'] + [_label(name) for name in study.metrics]
    shown: list[list[str]] = []
    for scope in [None] + [entry.name for entry in study.controllers]:
        position = best_position(study, table, scope)
        of = 'all' if scope is None else laws.label(scope)
        if position is None:
            shown.append([of, display.MISSING, display.MISSING, 'no ok run meets the '
                          'constraint'] + [display.MISSING] * len(study.metrics))
            continue
        row = rows[table.run_id[position]]
        parameters = ', '.join(f'{name} = {_value(value)}'
                               for name, value in row['parameters'].items()) or '(base)'
        run = f'`{row["run_id"]}`'
        if row.get('trial') is not None:
            run = f'trial {row["trial"]} (generation {row["generation"]}) {run}'
        shown.append([of, run, laws.label(row['controller']), parameters]
                     + [_show(name, row['metrics'].get(name)) for name in study.metrics])
    return lines + display.markdown_table(header, shown, align=['l'] * 4
                                          + ['r'] * len(study.metrics))


def _failed_lines(table: Table, rows: Mapping[str, Mapping[str, Any]]) -> list[str]:
    failed = np.flatnonzero(table.status == 'failed')   # the table is in the plan's order
    if not failed.size:
        return []
    lines = ['', f'## Failed runs ({failed.size})', '']
    shown: list[list[str]] = []
    for position in failed[:MAX_FAILED_SHOWN]:
        row = rows[table.run_id[position]]
        shown.append([f'`{row["run_id"]}`', laws.label(row['controller']),
                      ', '.join(f'{name} = {_value(value)}'
                                for name, value in row['parameters'].items()) or '(base)',
                      row.get('reason') or ''])
    lines += display.markdown_table(['run', 'controller', 'parameters', 'reason'], shown,
                                    align=['l'] * 4)
    if failed.size > MAX_FAILED_SHOWN:
        lines.append(f'\n(and {failed.size - MAX_FAILED_SHOWN} more: see runs.jsonl)')
    return lines


def _varied_lines(study: Study, schema: Mapping[str, config.ParameterSpec]) -> list[str]:
    lines: list[str] = []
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


def _new_figure() -> tuple[Figure, Any]:
    figure = Figure(figsize=FIGURE_SIZE)
    FigureCanvasAgg(figure)
    return figure, figure.subplots()


def _log_axis(values: np.ndarray) -> bool:
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return bool(values.size) and bool(np.all(values > 0.0)) and (
        values.max() >= LOG_AXIS_RATIO * values.min())


def _safe(name: str) -> str:
    return ''.join(character if character.isalnum() or character in '-_' else '_'
                   for character in name)


def _register(register: Callable[[str], object] | None, name: str) -> None:
    if register is not None:
        register(f'{FIGURES_DIR}/{name}')


def _save(figure: Figure, directory: str, file_name: str,
          register: Callable[[str], object] | None) -> None:
    figure.tight_layout()
    _register(register, file_name)
    figure.savefig(os.path.join(directory, file_name), dpi=plotting.DPI)


def large(study: Study, table: Table) -> bool:
    """Return whether a controller of the study has more than SCATTER_LIMIT ok runs."""
    return any(int(table.ok(entry.name).sum()) > SCATTER_LIMIT for entry in study.controllers)


def _groups(x: np.ndarray, log: bool) -> tuple[np.ndarray, list[np.ndarray]]:
    """Return ``(centres, [indices per group])``: per value of a grid, else per bin."""
    values = np.unique(x)
    if values.size <= QUANTILE_BINS:
        return values, [np.flatnonzero(x == value) for value in values]
    order = np.argsort(x, kind='stable')
    parts = np.array_split(order, QUANTILE_BINS)   # bins of equal count
    centres = np.array([np.exp(np.median(np.log(x[part]))) if log else np.median(x[part])
                        for part in parts])
    return centres, parts


def _quantile_series(axis: Axes, x: np.ndarray, y: np.ndarray, label: str, log: bool) -> None:
    """Draw the median of ``y`` over ``x`` and its 25-75 % and 5-95 % bands."""
    centres, groups = _groups(x, log)
    levels = np.array([np.quantile(y[group], (0.05, 0.25, 0.5, 0.75, 0.95)) for group in groups])
    line, = axis.plot(centres, levels[:, 2], linewidth=plotting.LINE_WIDTH * 1.5,
                      label=f'{label} (median, 25-75 %, 5-95 %)')
    colour = line.get_color()
    axis.fill_between(centres, levels[:, 1], levels[:, 3], color=colour, alpha=0.3,
                      linewidth=0)
    axis.fill_between(centres, levels[:, 0], levels[:, 4], color=colour, alpha=0.12,
                      linewidth=0)


def metric_figures(study: Study, table: Table, directory: str,
                   schema: Mapping[str, config.ParameterSpec],
                   register: Callable[[str], object] | None = None) -> list[str]:
    """
    Write each metric against each varied parameter; return the file names.

    ``register`` (optional) is called with ``figures/<name>`` before each is written.
    """
    written: list[str] = []
    for parameter in study.varied():
        if parameter not in table.parameters or not table.numeric(parameter):
            continue
        every = table.parameters[parameter]
        log = _log_axis(every)
        for name in study.metrics:
            figure, axis = _new_figure()
            scale, _ = metric_display(name)
            drawn = False
            for entry in study.controllers:
                if parameter not in study.varied(entry.name):
                    continue
                mask = table.ok(entry.name) & np.isfinite(table.metrics[name]) & np.isfinite(
                    every)
                if not mask.any():
                    continue
                x, y = every[mask], table.metrics[name][mask] * scale
                if x.size > SCATTER_LIMIT:
                    _quantile_series(axis, x, y, laws.label(entry.name), log)
                else:
                    marker = axis.scatter(x, y, s=12, alpha=0.6, label=laws.label(entry.name))
                    grid_values = np.unique(x)
                    if len(grid_values) < len(x):  # repeated values: a grid, draw the medians
                        axis.plot(grid_values, [np.median(y[x == value])
                                                for value in grid_values],
                                  color=marker.get_facecolor()[0],
                                  linewidth=plotting.LINE_WIDTH)
                drawn = True
            if not drawn:
                continue
            if log:
                axis.set_xscale('log')
            axis.set_xlabel(_parameter_label(parameter, schema))
            axis.set_ylabel(_label(name))
            axis.grid(True, linewidth=plotting.GRID_LINE_WIDTH)
            axis.legend(loc='best')
            axis.set_title(f'{study.name}: {name} against {parameter}')
            file_name = f'{_safe(name)}_vs_{_safe(parameter)}.png'
            _save(figure, directory, file_name, register)
            written.append(file_name)
    return written


def histograms(study: Study, table: Table, directory: str,
               register: Callable[[str], object] | None = None) -> list[str]:
    """Write the histogram of each metric over the ok runs, one per controller (a large study)."""
    written: list[str] = []
    for name in study.metrics:
        scale, _ = metric_display(name)
        values = table.metrics[name]
        chosen = table.ok() & np.isfinite(values)
        if not chosen.any():
            continue
        edges = np.histogram_bin_edges(values[chosen] * scale, bins=HISTOGRAM_BINS)
        figure, axis = _new_figure()
        for entry in study.controllers:
            mine = values[chosen & (table.controller == entry.name)] * scale
            if mine.size:
                axis.hist(mine, bins=edges, histtype='step', linewidth=plotting.LINE_WIDTH * 1.5,
                          label=f'{laws.label(entry.name)} ({mine.size} runs)')
        axis.set_xlabel(_label(name))
        axis.set_ylabel('runs')
        axis.grid(True, linewidth=plotting.GRID_LINE_WIDTH)
        axis.legend(loc='best')
        axis.set_title(f'{study.name}: {name}, ok runs')
        file_name = f'hist_{_safe(name)}.png'
        _save(figure, directory, file_name, register)
        written.append(file_name)
    return written


def heatmaps(study: Study, table: Table, directory: str,
             schema: Mapping[str, config.ParameterSpec],
             register: Callable[[str], object] | None = None) -> list[str]:
    """Write a heatmap per metric for each controller with a two-parameter grid (as above)."""
    written: list[str] = []
    for entry in study.controllers:
        grid = study.grid + entry.grid
        if len(grid) != 2 or not all(_numeric(values) for _, values in grid):
            continue
        (first, first_values), (second, second_values) = grid
        ok = table.ok(entry.name)
        x, y = table.parameters[first], table.parameters[second]
        for name in study.metrics:
            scale, _ = metric_display(name)
            values = table.metrics[name]
            usable = ok & np.isfinite(values)
            cells = np.full((len(second_values), len(first_values)), np.nan)
            for row_index, y_value in enumerate(second_values):
                across = usable & (y == y_value)
                for column, x_value in enumerate(first_values):
                    chosen = values[across & (x == x_value)]
                    if chosen.size:
                        cells[row_index, column] = np.median(chosen * scale)
            figure, axis = _new_figure()
            image = axis.imshow(cells, origin='lower', aspect='auto', cmap='viridis')
            figure.colorbar(image, ax=axis, label=_label(name) + (
                ' (median)' if study.monte_carlo is not None else ''))
            if cells.size <= 400:
                for row_index in range(cells.shape[0]):
                    for column in range(cells.shape[1]):
                        text = display.MISSING if np.isnan(cells[row_index, column]) \
                            else f'{cells[row_index, column]:.3g}'
                        axis.text(column, row_index, text, ha='center', va='center',
                                  fontsize=7, color='white')
            axis.set_xticks(range(len(first_values)), [_value(v) for v in first_values])
            axis.set_yticks(range(len(second_values)), [_value(v) for v in second_values])
            axis.set_xlabel(_parameter_label(first, schema))
            axis.set_ylabel(_parameter_label(second, schema))
            axis.set_title(f'{laws.label(entry.name)}: {name}')
            file_name = f'heatmap_{_safe(entry.name)}_{_safe(name)}.png'
            _save(figure, directory, file_name, register)
            written.append(file_name)
    return written


def study_table(study: Study, rows: Mapping[str, Mapping[str, Any]]) -> Table:
    """Return the Table of ``rows`` ({run_id: row}; a ``Rows`` keeps the one it read)."""
    cached = getattr(rows, 'table', None)
    if callable(cached):
        return cached(study)
    return columns.read_table(study, rows.values())


def write_report(study: Study, runs: Sequence[Run], rows: Mapping[str, Mapping[str, Any]],
                 out: str) -> str:
    """
    Write REPORT.md and the figures of a study into ``out``; return the report's path.

    ``rows`` is ``{run_id: row}`` of the recorded runs of the plan ``runs`` (a dict, or the
    ``Rows`` of ``run_study``, read in one pass into the study's columns). ``out`` must be
    new, empty or a sweep's own output of ``study`` (else DirectoryError, nothing written);
    the manifest names each file before it is written.
    """
    output = execute.Output(study, out)
    schema = config.load_schema()
    table = study_table(study, rows)
    figures_dir = os.path.join(out, FIGURES_DIR)
    output.add(FIGURES_DIR)
    os.makedirs(figures_dir, exist_ok=True)
    big = large(study, table)
    figures = metric_figures(study, table, figures_dir, schema, output.add)
    if big:
        figures += histograms(study, table, figures_dir, output.add)
    figures += heatmaps(study, table, figures_dir, schema, output.add)
    ok = int(table.ok().sum())
    recorded = len(table)
    lines = [f'# Study {study.name}', '']
    if study.description:
        lines += [' '.join(study.description.split()), '']
    lines += [f'- study file: `{study.path}`',
              f'- runs: {len(runs)} planned, {ok} ok, {recorded - ok} failed'
              + (f', {len(runs) - recorded} not run yet' if len(runs) > recorded else ''),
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
    lines += ['', '## Summary per controller (ok runs)', ''] + _summary_table(study, table)
    if big:
        lines += _quantile_table(study, table)
    lines += _best_lines(study, table, rows)
    lines += _failed_lines(table, rows)
    if figures:
        lines += ['', '## Figures', ''] + [f'- [{name}]({FIGURES_DIR}/{name})'
                                           for name in figures]
    parquet = os.path.exists(os.path.join(out, columns.PARQUET_FILE))
    lines += ['', 'Every run, its parameters and metrics (SI units): `runs.jsonl`'
              + (f', and as columns `{columns.PARQUET_FILE}`' if parquet else '')
              + '; the study as read: `study.json`.', '']
    path = os.path.join(out, REPORT_FILE)
    output.add(REPORT_FILE)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines))
    return path
