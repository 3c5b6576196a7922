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
The Fig. 22 comparison across plant profiles and nominal-model mismatches, with the sweep.

``run`` runs the study params/studies/fig22_robustness.yaml (EDOBNC with the paper's
gains, ARC and OBCC with the gains tuned on the rig; solenoid on, slow; every combination
of the rig's three mismatches) once per plant profile of PROFILES, with ``study.run_study``
(the code of ``edob-sim sweep``, resumable), each into ``<out>/<profile>/`` with the sweep's
own REPORT.md. It returns the table REPORT.md's robustness section shows; ``figure`` draws
it (one panel per profile, a group of bars per mismatch, one bar per controller).
"""

import dataclasses
import math
import os

from edob_hydraulics import display, plotting, study
from edob_hydraulics.core import config, laws, metrics
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

STUDY_NAME = 'fig22_robustness'
PROFILES = ('ideal', 'rig', 'rig_large_signal')
DIRECTORY = 'robustness'
FIGURE = 'robustness_fig22.png'
METRIC = 'last_cycle_rms_error_m'
PEAK_METRIC = 'last_cycle_max_abs_error_m'
SATURATION_METRIC = 'valve_saturated_fraction'
CHATTER_METRIC = 'valve_command_hf_rms_v'
# The limits of the rig tuning's criterion (params/studies/rig_tuning.yaml): a run past one
# saturates or chatters, and the table and the figure say so.
SATURATION_LIMIT = 0.01
CHATTER_LIMIT = 0.5   # [V]
# The mismatch parameters and how a combination is named in the table.
MISMATCH_NAMES = {'mismatch.bulk_modulus_factor': 'beta_e',
                  'mismatch.flow_gain_factor': 'kq',
                  'mismatch.leakage_coefficient': 'Ct'}
_NOMINAL = {'mismatch.bulk_modulus_factor': 1.0, 'mismatch.flow_gain_factor': 1.0,
            'mismatch.leakage_coefficient': 0.0}


def study_file():
    """Return the path of the robustness study (installed with the params)."""
    return os.path.join(config.params_dir(), 'studies', STUDY_NAME + '.yaml')


def mismatch_label(parameters):
    """Return e.g. ``none`` or ``beta_e 0.7, Ct 2.5e-13`` for a row's mismatch values."""
    parts = [f'{MISMATCH_NAMES[name]} {value:g}' for name, value in parameters.items()
             if name in MISMATCH_NAMES and value != _NOMINAL[name]]
    return ', '.join(parts) or 'none'


@dataclasses.dataclass(frozen=True)
class Cell:
    """One run of the table: a profile, a mismatch, a controller, and its figures [SI]."""

    profile: str
    mismatch: str
    controller: str
    metrics: dict
    status: str


def run(out, duration=None, workers=0, profiles=PROFILES, scheduler=None, running=None):
    """
    Run the robustness study once per profile; return its cells and the studies' reports.

    Parameters
    ----------
    out : str
        The reproduction's output directory; the studies go to ``<out>/robustness/<profile>``.
    duration : float, optional
        Simulated time per run [s] (default: the study file's).
    workers : int or None
        Local worker processes for the sweep (0: in this process; None: every core).
    profiles : sequence of str
        The plant profiles.
    scheduler : str, optional
        A Dask scheduler's address, instead of the local pool.
    running : optional
        A scheduler of the engine already started (``edob-sim reproduce`` shares one), used
        instead of ``workers`` and ``scheduler``.

    Returns
    -------
    dict
        ``{'cells': [Cell, ...], 'reports': {profile: path}, 'duration_s': float,
        'study_file': str}``.

    """
    base = study.load_study(study_file())
    if duration is not None:
        base = dataclasses.replace(base, duration=float(duration))
    cells, reports = [], {}
    for profile in profiles:
        loaded = study.with_profile(base, profile)
        directory = os.path.join(out, DIRECTORY, profile)
        os.makedirs(directory, exist_ok=True)
        _, runs, rows = study.run_study(loaded, directory, workers=None if scheduler else workers,
                                        scheduler=scheduler, progress=False, running=running)
        reports[profile] = study.write_report(loaded, runs, rows, directory)
        for planned in runs:
            row = rows[planned.run_id]
            cells.append(Cell(profile, mismatch_label(row['parameters']), row['controller'],
                              dict(row['metrics']), row['status']))
    return {'cells': cells, 'reports': reports, 'duration_s': base.duration,
            'study_file': base.path}


def to_json(result):
    """Return ``result`` of ``run`` as JSON-ready data (summary.json's ``robustness``)."""
    return {'duration_s': result['duration_s'], 'reports': result['reports'],
            'cells': [dataclasses.asdict(cell) for cell in result['cells']]}


def cells_of(data):
    """Return the Cells of ``to_json``'s ``cells`` (read back from summary.json)."""
    return [Cell(**item) for item in data]


def section_lines(data):
    """Return REPORT.md's robustness section from summary.json's ``robustness``."""
    cells = cells_of(data['cells'])
    profiles = _ordered(cell.profile for cell in cells)
    lines = ['', '## Robustness: Fig. 22 across plants and nominal-model mismatches', '',
             f'The sweep of `params/studies/{STUDY_NAME}.yaml`, {data["duration_s"]:g} s per run, '
             f'solenoid on, slow reference, once per plant profile ('
             + ', '.join(f'`{profile}`' for profile in profiles) + '; the profile first, the '
             "mismatch grid last): EDOBNC with the paper's gains, ARC and OBCC with the gains "
             "tuned on the rig (`params/tuned/rig.yaml`), for every combination of the rig's "
             'three mismatches between the true plant and the nominal model the controllers '
             'use: the bulk modulus (beta_e 0.7: 30 % softer), the flow gain (kq 0.9) and '
             'leakage across the piston (Ct 2.5e-13 m^3/(s Pa)). `rig` itself has all three. '
             'Each cell: last-cycle max / RMS error of the measured position [mm]; '
             f'`sat`: valve saturated above {SATURATION_LIMIT * display.PERCENT:g} % of the '
             f'time, `hf`: more than {CHATTER_LIMIT:g} V of valve command above '
             f"{metrics.CHATTER_FREQUENCY:g} Hz (chatter). The studies' own reports: "
             + ', '.join(f'`{DIRECTORY}/{profile}/REPORT.md`' for profile in profiles) + '.',
             '']
    lines += table_lines(cells)
    lines += [''] + ranking_lines(cells)
    lines += ['', f'Figure: `{data.get("figure", FIGURE)}`.']
    return lines


def _ordered(values):
    return list(dict.fromkeys(values))


def table_lines(cells):
    """
    Return the Markdown table: a row per profile and mismatch, a column per controller.

    Each cell: last-cycle max / RMS error [mm], with the saturation [%] and the valve
    command above CHATTER_FREQUENCY [V] where the run is past SATURATION_LIMIT or
    CHATTER_LIMIT; ``failed`` for a failed run.
    """
    controllers = _ordered(cell.controller for cell in cells)
    by_key = {(cell.profile, cell.mismatch, cell.controller): cell for cell in cells}
    header = ['plant', 'mismatch'] + [f'{laws.label(name)} [mm]' for name in controllers]
    rows = []
    for profile in _ordered(cell.profile for cell in cells):
        for mismatch in _ordered(cell.mismatch for cell in cells if cell.profile == profile):
            row = [profile, mismatch]
            for controller in controllers:
                row.append(_cell_text(by_key.get((profile, mismatch, controller))))
            rows.append(row)
    return display.markdown_table(header, rows)


def _cell_text(cell):
    if cell is None:
        return display.MISSING
    if cell.status != 'ok':
        return 'failed'
    values = cell.metrics
    text = f'{_mm(values.get(PEAK_METRIC))} / {_mm(values.get(METRIC))}'
    notes = []
    saturated = values.get(SATURATION_METRIC)
    if saturated is not None and saturated > SATURATION_LIMIT:
        notes.append(f'sat {display.percent(saturated)} %')
    chatter = values.get(CHATTER_METRIC)
    if chatter is not None and chatter > CHATTER_LIMIT:
        notes.append(f'hf {chatter:.1f} V')
    return text + (f' ({", ".join(notes)})' if notes else '')


def _mm(value):
    return display.MISSING if value is None else f'{value * display.MM_PER_M:.3g}'


def ranking_lines(cells):
    """
    Return per profile how often each controller has the least last-cycle RMS error.

    Only runs that neither saturate nor chatter (SATURATION_LIMIT, CHATTER_LIMIT) compete;
    a combination where every run does is counted apart.
    """
    lines = []
    for profile in _ordered(cell.profile for cell in cells):
        wins, none = {}, 0
        mine = [cell for cell in cells if cell.profile == profile and cell.status == 'ok']
        mismatches = _ordered(cell.mismatch for cell in mine)
        for mismatch in mismatches:
            group = [cell for cell in mine if cell.mismatch == mismatch and not _flagged(cell)
                     and cell.metrics.get(METRIC) is not None]
            if not group:
                none += 1
                continue
            best = min(group, key=lambda cell: cell.metrics[METRIC])
            wins[best.controller] = wins.get(best.controller, 0) + 1
        counted = [f'{laws.label(name)} {wins[name]}'
                   for name in sorted(wins, key=lambda name: -wins[name])]
        if none:
            counted.append(f'none (every run saturates or chatters) {none}')
        lines.append(f'- `{profile}`: the least last-cycle RMS error without saturation or '
                     f'chatter, of {len(mismatches)} mismatch combinations: '
                     + ', '.join(counted) + '.')
    return lines


def figure(cells, path, title=None):
    """
    Draw the last-cycle RMS error per mismatch and controller, one panel per profile.

    A log axis in mm; a hatched bar is a run past SATURATION_LIMIT or CHATTER_LIMIT.
    """
    profiles = _ordered(cell.profile for cell in cells)
    controllers = _ordered(cell.controller for cell in cells)
    mismatches = _ordered(cell.mismatch for cell in cells)
    by_key = {(cell.profile, cell.mismatch, cell.controller): cell for cell in cells}
    shown = Figure(figsize=(plotting.WIDTH * 1.4, plotting.PANEL_HEIGHT * len(profiles)
                            + plotting.TITLE_HEIGHT + 1.0))
    FigureCanvasAgg(shown)
    axes = shown.subplots(len(profiles), 1, sharex=True, squeeze=False)[:, 0]
    width = 0.8 / max(len(controllers), 1)
    positions = np.arange(len(mismatches))
    for axis, profile in zip(axes, profiles):
        for index, controller in enumerate(controllers):
            heights, hatches = [], []
            for mismatch in mismatches:
                cell = by_key.get((profile, mismatch, controller))
                value = None if cell is None or cell.status != 'ok' else cell.metrics.get(METRIC)
                heights.append(math.nan if value is None else value * display.MM_PER_M)
                hatches.append('//' if cell is not None and _flagged(cell) else '')
            bars = axis.bar(positions + (index - (len(controllers) - 1) / 2) * width, heights,
                            width, label=laws.label(controller))
            for bar, hatch in zip(bars, hatches):
                bar.set_hatch(hatch)
        axis.set_yscale('log')
        axis.set_ylabel(f'{profile}\nlast-cycle RMS [mm]')
        axis.grid(True, axis='y', linewidth=plotting.GRID_LINE_WIDTH)
    axes[0].legend(loc='lower center', bbox_to_anchor=(0.5, 1.0), ncol=len(controllers),
                   frameon=False)   # above the first panel, clear of the bars and the title
    axes[-1].set_xticks(positions)
    axes[-1].set_xticklabels(mismatches, rotation=20, ha='right')
    axes[-1].set_xlabel('nominal-model mismatch (true / nominal; hatched: saturates or '
                        'chatters)')
    if title:
        shown.suptitle(title)
    shown.tight_layout()
    shown.savefig(path, dpi=plotting.DPI)
    return path


def _flagged(cell):
    values = cell.metrics
    return ((values.get(SATURATION_METRIC) or 0.0) > SATURATION_LIMIT
            or (values.get(CHATTER_METRIC) or 0.0) > CHATTER_LIMIT)
