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
Tuning with a study: each controller's best run, saved as a params overlay.

A tuning study (params/studies/rig_tuning.yaml) gives every controller a grid of its own
gains and one ``best`` criterion. ``tuned_gains`` picks each controller's best ok run under
it (``report.best_run``); ``overlay_text`` writes those gains as a ROS params file, each
under the section of the controller's node (``laws.controller(name).node``), with comments
that say where the values came from. A controller none of whose runs meets the criterion
keeps its defaults, and the file says so. A study with ``search`` (``study.search``) tunes the
same way: its best row is the best feasible trial, and its ranges stand for the grid (an
edge is a bound of the range).
"""

from __future__ import annotations

import dataclasses

import os
from typing import Any, Collection, Iterable, Mapping, Sequence, TYPE_CHECKING

from edob_hydraulics.core import laws
from edob_hydraulics.study import execute, report

if TYPE_CHECKING:
    from edob_hydraulics.study.spec import ControllerSpec, Study

TUNED_FILE = 'tuned.yaml'


@dataclasses.dataclass(frozen=True)
class TunedGains:
    """The outcome of tuning one controller: its best row, or None where none qualifies."""

    controller: str
    row: Mapping[str, Any] | None   # the study's row (dict), or None
    # ((parameter, (value, ...)), ...) searched; a search's (low, high)
    grid: tuple[tuple[str, tuple[Any, ...]], ...]

    @property
    def gains(self) -> dict[str, Any]:
        """Return ``{parameter: value}`` of the best run (empty: the defaults are kept)."""
        return dict(self.row['parameters']) if self.row is not None else {}

    def at_grid_edge(self) -> list[str]:
        """Return the parameters whose best value is the smallest or largest of the grid."""
        edge: list[str] = []
        for name, values in self.grid:
            if name in self.gains and self.gains[name] in (min(values), max(values)):
                edge.append(name)
        return edge


def tuned_gains(study: Study, rows: Iterable[Mapping[str, Any]],
                controllers: Collection[str] | None = None) -> list[TunedGains]:
    """
    Return a TunedGains per controller of ``study`` (or of ``controllers``), in study order.

    Parameters
    ----------
    study : Study
        A study with a ``best`` criterion.
    rows : iterable of dict
        Its rows (``run_study``'s ``rows.values()``, or ``read_rows`` of runs.jsonl).
    controllers : sequence of str, optional
        The controllers wanted (default: every controller of the study).

    """
    rows = list(rows)
    chosen = [entry for entry in study.controllers
              if controllers is None or entry.name in controllers]
    return [TunedGains(entry.name, report.best_run(study, rows, entry.name),
                       _searched(study, entry)) for entry in chosen]


def _searched(study: Study, entry: ControllerSpec) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    """Return the grid of ``entry``, or for a search its ``((name, (low, high)), ...)``."""
    if study.search is None:
        return entry.grid
    return tuple((name, (item.low, item.high)) for name, item in study.search.of(entry.name))


def _yaml_value(value: Any) -> str:
    return repr(float(value)) if isinstance(value, float) else str(value)


def _yaml_lines(tree: Mapping[str, Any], indent: str) -> list[str]:
    lines: list[str] = []
    for key, value in tree.items():
        if isinstance(value, dict):
            lines.append(f'{indent}{key}:')
            lines += _yaml_lines(value, indent + '  ')
        else:
            lines.append(f'{indent}{key}: {_yaml_value(value)}')
    return lines


def overlay_text(study: Study, tuned: Sequence[TunedGains], title: str,
                 writer: str = 'tools/tune_rig.py') -> str:
    """
    Return a params file (YAML text) with the gains of ``tuned`` (TunedGains).

    Parameters
    ----------
    study : Study
        The study the gains come from (named in the comments, with its criterion).
    tuned : sequence of TunedGains
        One entry per controller; each goes under its node's section.
    title : str
        The first comment line.
    writer : str
        What wrote it (the comment says to run it again rather than edit the file).

    """
    lines = [f'# {title}', '#',
             f'# Written by {writer} from the study {study.name} '
             f'({study.duration:g} s per run):',
             '# do not edit by hand, run the tool again.',
             f'# Criterion: {study.best.describe()}.']  # type: ignore[union-attr]   # has best
    for entry in tuned:
        label = laws.label(entry.controller)
        if study.search is None:
            searched = ', '.join(f'{name} x {len(values)}' for name, values in entry.grid)
        else:
            search = study.search
            searched = (', '.join(f'{name} in [{low:g}, {high:g}]'
                                  for name, (low, high) in entry.grid)
                        + f' ({search.trials} trials of {search.sampler}, seed {search.seed})')
        lines += ['#', f'# {label}: searched {searched}.']
        if entry.row is None:
            lines.append(f'# {label}: no run meets the criterion; its defaults are kept.')
            continue
        lines.append(f'# {label}: best run {entry.row["run_id"]} (SI units):')
        lines += [f'#   {name}: {value:.4g}' for name, value in entry.row['metrics'].items()
                  if value is not None]
        edge = entry.at_grid_edge()
        if edge:
            lines.append(f'# {label}: at the edge of its grid: {", ".join(edge)}.')
    sections: dict[str, dict[str, Any]] = {}
    for entry in tuned:
        if entry.gains:
            section = sections.setdefault(laws.controller(entry.controller).node, {})
            section.update(entry.gains)
    for node, gains in sections.items():
        lines += ['', f'{node}:', '  ros__parameters:']
        tree: dict[str, Any] = {}
        for name, value in gains.items():
            *groups, key = name.split('.')
            branch = tree
            for group in groups:
                branch = branch.setdefault(group, {})
            branch[key] = value
        lines += _yaml_lines(tree, '    ')
    return '\n'.join(lines) + '\n'


def write_tuned(study: Study, rows: Mapping[str, Mapping[str, Any]], out: str) -> str | None:
    """
    Write each controller's best gains as a params file, ``out``/tuned.yaml; return its path.

    Only for a study with a ``best`` criterion (None otherwise): the file edob-run,
    ``ros2 run ... --params-file`` and ``edob-sim run --params`` take, so that a study on a
    rig's twin (``--profile DIR/profile.yaml`` of edob-sim identify) hands its gains on.
    ``rows`` is ``run_study``'s ``{run_id: row}``; the file is named in the output's
    manifest (a resume rewrites it).
    """
    if study.best is None:
        return None
    tuned = tuned_gains(study, rows.values())
    execute.Output(study, out).add(TUNED_FILE)
    path = os.path.join(out, TUNED_FILE)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(overlay_text(study, tuned, f'Gains tuned by the study {study.name}',
                                  writer='edob-sim sweep'))
    return path
