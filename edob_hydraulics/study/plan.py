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
The plan of a study: every run, from grid x Monte Carlo x controllers.

For each controller (in the study's order), every point of the grid (the common grid, then
the controller's own, the last parameter fastest) runs every Monte Carlo sample. The samples
are drawn once, row by row, from ``numpy.random.default_rng(seed)``, so every controller and
grid point meets the same plants (common random numbers), the same seed gives the same plan
on any scheduler, and adding samples keeps the earlier ones. A normal draw outside its
bounds is drawn again.

A run's id is a hash of everything that defines it: the controller, the simulated duration,
the params file's content and every override (the base's, the controller's and the varied
ones). The same run always has the same id, in any study; a finished one is never computed
again (``execute``). ``plan_runs`` returns the runs; ``Plan`` is the same runs made when
asked for, for a study of 10^5 or 10^6 runs.
"""

from __future__ import annotations

import collections.abc
import dataclasses
import hashlib
import itertools
import json
import math
from typing import Any, Iterable, Iterator, Mapping, overload, Sequence, TYPE_CHECKING

from edob_hydraulics.core import config
from edob_hydraulics.study.errors import StudyError
import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from edob_hydraulics.study.spec import ControllerSpec, Distribution, MonteCarlo, Study

RUN_ID_LENGTH = 20   # hex digits of the SHA-256 kept: 80 bits
MAX_REDRAWS = 1000   # draws of one truncated normal value before the study is refused


@dataclasses.dataclass(frozen=True)
class Run:
    """
    One run of a study: what to simulate and what to collect.

    Attributes
    ----------
    run_id : str
        Hash of controller, duration, params file and overrides (``run_id``).
    index : int
        Position in the plan (the report's order).
    controller : str
        A name of the controller table.
    parameters : tuple
        ``((name, value), ...)``: the varied parameters of this run, in the study's order.
    sample : int or None
        The Monte Carlo sample, None without Monte Carlo.
    duration : float
        Simulated time [s].
    params_file : str or None
        ROS params file replacing the defaults.
    overrides : tuple
        ``((name, value), ...)`` common to the runs of this controller (base and its own set).
    metrics : tuple
        The metric names to collect.
    trial, generation : int or None
        A search's trial number (per controller) and its generation (``search``); None in
        a plan.

    """

    run_id: str
    index: int
    controller: str
    parameters: tuple[tuple[str, Any], ...]
    sample: int | None
    duration: float
    params_file: str | tuple[str, ...] | None
    overrides: tuple[tuple[str, Any], ...]
    metrics: tuple[str, ...]
    trial: int | None = None
    generation: int | None = None


def run_id(controller: str, duration: float, params_file_sha256: str | None,
           overrides: Iterable[tuple[str, Any]]) -> str:
    """Return the id of a run: a hash of its controller, duration, params file and overrides."""
    text = json.dumps({'controller': controller, 'duration_s': float(duration),
                       'params_file_sha256': params_file_sha256,
                       'set': sorted([name, value if not isinstance(value, tuple) else
                                      list(value)] for name, value in overrides)},
                      sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:RUN_ID_LENGTH]


def monte_carlo_samples(monte_carlo: MonteCarlo | None) -> list[tuple[tuple[str, float], ...]]:
    """Return the draws of a study's Monte Carlo: a list of ``((name, value), ...)`` rows."""
    if monte_carlo is None:
        return [()]
    names = [name for name, _ in monte_carlo.parameters]
    return [tuple(zip(names, map(float, row))) for row in draw_table(monte_carlo)]


def draw_table(monte_carlo: MonteCarlo) -> npt.NDArray[np.float64]:
    """
    Return the draws of a study's Monte Carlo as an array, one row per sample.

    The values of ``monte_carlo_samples``, in the same order: drawn row by row.
    """
    generator = np.random.default_rng(monte_carlo.seed)
    table = np.empty((monte_carlo.samples, len(monte_carlo.parameters)))
    for row in range(monte_carlo.samples):
        for column, (name, distribution) in enumerate(monte_carlo.parameters):
            table[row, column] = _draw(generator, name, distribution)
    return table


# ``distribution``: a Distribution, whose bounds, mean and std are set by its kind.
def _draw(generator: np.random.Generator, name: str, distribution: Any) -> float:
    kind = distribution.kind
    if kind == 'uniform':
        return float(generator.uniform(distribution.low, distribution.high))
    if kind == 'log_uniform':
        value = math.exp(generator.uniform(math.log(distribution.low),
                                           math.log(distribution.high)))
        return min(max(value, distribution.low), distribution.high)
    low = -math.inf if distribution.low is None else distribution.low
    high = math.inf if distribution.high is None else distribution.high
    for _ in range(MAX_REDRAWS):
        value = float(generator.normal(distribution.mean, distribution.std))
        if low <= value <= high:
            return value
    raise StudyError(f'vary.monte_carlo.parameters.{name}: {MAX_REDRAWS} draws fell outside '
                     f'[{low:g}, {high:g}]: widen the bounds or narrow std')


def _bounded(distribution: Distribution, schema_range: Sequence[float]) -> Distribution:
    """Return ``distribution`` with a normal's missing bounds set to the schema's range."""
    if distribution.kind != 'normal' or not schema_range:
        return distribution
    return dataclasses.replace(
        distribution,
        low=schema_range[0] if distribution.low is None else distribution.low,
        high=schema_range[1] if distribution.high is None else distribution.high)


def _bounded_monte_carlo(study: Study,
                         schema: Mapping[str, config.ParameterSpec]) -> MonteCarlo | None:
    monte_carlo = study.monte_carlo
    if monte_carlo is None:
        return None
    return dataclasses.replace(monte_carlo, parameters=tuple(
        (name, _bounded(distribution, schema[name].range))
        for name, distribution in monte_carlo.parameters))


def _json_value(value: Any) -> str:
    return json.dumps(list(value) if isinstance(value, tuple) else value, allow_nan=False)


class _Block:
    """The runs of one controller: its grid points times the Monte Carlo samples."""

    def __init__(self, study: Study, entry: ControllerSpec, start: int,
                 drawn_names: Sequence[str], samples: int) -> None:
        self.entry = entry
        self.start = start
        self.overrides = study.overrides + entry.overrides
        grid = study.grid + entry.grid
        self.names = tuple(name for name, _ in grid)
        self.values = tuple(values for _, values in grid)
        self.samples = samples
        self.size = math.prod(len(values) for values in self.values) * samples
        # The text run_id hashes, made from parts: the names sorted once, a value per run.
        fixed = dict(self.overrides)
        every = sorted(list(fixed) + list(self.names) + list(drawn_names))
        self.order = every
        self.fixed = {name: _json_value(value) for name, value in fixed.items()}
        head = json.dumps({'controller': entry.name, 'duration_s': float(study.duration),
                           'params_file_sha256': study.params_file_sha256},
                          sort_keys=True, allow_nan=False)
        self.head = head[:-1] + ', "set": ['
        self.quoted = {name: json.dumps(name) for name in every}
        # The same text as a template: the fixed values in it, a slot per varied value (the
        # grid's first, then the draws', picked in the sorted order of the names).
        varied = list(self.names) + list(drawn_names)
        parts: list[str] = []
        self._pick: list[int] = []
        for name in every:
            if name in self.fixed:
                parts.append(f'[{self.quoted[name]}, {self.fixed[name]}]'.replace('%', '%%'))
            else:
                # JSON escapes a NUL, so no text holds one: it marks the slot.
                parts.append(f'[{self.quoted[name]}, '.replace('%', '%%') + '\0]')
                self._pick.append(varied.index(name))
        self._template = (self.head.replace('%', '%%') + ', '.join(parts) + ']}').replace(
            '\0', '%s')

    def point(self, offset: int) -> tuple[tuple[Any, ...], int]:
        """Return ``(grid values, sample)`` of the run ``offset`` of the block."""
        point_index, sample = divmod(offset, self.samples)
        chosen: list[Any] = []
        for values in reversed(self.values):   # the last parameter fastest
            point_index, position = divmod(point_index, len(values))
            chosen.append(values[position])
        return tuple(reversed(chosen)), sample

    def run_id(self, parameters: Iterable[tuple[str, Any]]) -> str:
        """Return ``run_id`` of the run with the varied ``parameters`` (equal to it)."""
        varied = dict(parameters)
        items: list[str] = []
        for name in self.order:
            text = self.fixed[name] if name in self.fixed else _json_value(varied[name])
            items.append(f'[{self.quoted[name]}, {text}]')
        text = self.head + ', '.join(items) + ']}'
        return hashlib.sha256(text.encode()).hexdigest()[:RUN_ID_LENGTH]

    def ids(self, sample_texts: Sequence[tuple[str, ...]]) -> list[bytes]:
        """
        Return the run ids of the block, in order (bytes): ``run_id`` of each run, faster.

        ``sample_texts``: per Monte Carlo sample, the JSON text of each drawn value.
        """
        grid_texts = [[_json_value(value) for value in values] for values in self.values]
        pick = self._pick
        template = self._template
        ids: list[bytes] = []
        for point in itertools.product(*grid_texts):   # the last parameter fastest
            for texts in sample_texts:
                every = point + texts
                text = template % tuple(every[index] for index in pick)
                ids.append(hashlib.sha256(text.encode()).hexdigest()[:RUN_ID_LENGTH].encode())
        return ids


class Plan(collections.abc.Sequence):
    """
    The runs of a study, in the plan's order, made when asked for (a Sequence of Run).

    A plan of 10^5 or 10^6 runs holds its Monte Carlo draws as one array and each run's
    id (``id_table``, 20 bytes a run) once asked; a Run is made on access, so iterating over
    the plan holds one at a time. ``positions(run_ids)`` looks many ids up at once.
    """

    def __init__(self, study: Study,
                 schema: Mapping[str, config.ParameterSpec] | None = None) -> None:
        schema = schema or config.load_schema()
        self.study = study
        monte_carlo = _bounded_monte_carlo(study, schema)
        self._drawn = tuple(name for name, _ in monte_carlo.parameters) if monte_carlo else ()
        self._draws = draw_table(monte_carlo) if monte_carlo else np.empty((1, 0))
        samples = len(self._draws)
        self._blocks: list[_Block] = []
        start = 0
        for entry in study.controllers:
            block = _Block(study, entry, start, self._drawn, samples)
            self._blocks.append(block)
            start += block.size
        self._size = start
        self._ids: np.ndarray | None = None       # id_table
        # The ids sorted, for positions: both arrays, set together.
        self._order: Any = None
        self._sorted: Any = None

    def __len__(self) -> int:
        """Return the number of runs."""
        return self._size

    @overload
    def __getitem__(self, index: int) -> Run:
        ...

    @overload
    def __getitem__(self, index: slice) -> list[Run]:
        ...

    def __getitem__(self, index: int | slice) -> Run | list[Run]:
        """Return the Run at ``index`` (a list of them for a slice)."""
        if isinstance(index, slice):
            return [self._run(position) for position in range(*index.indices(self._size))]
        if index < 0:
            index += self._size
        if not 0 <= index < self._size:
            raise IndexError('plan index out of range')
        return self._run(index)

    def __iter__(self) -> Iterator[Run]:
        """Yield every Run, in order."""
        for index in range(self._size):
            yield self._run(index)

    def __eq__(self, other: object) -> bool:
        """Return whether ``other`` (a Plan or a sequence of Run) has the same runs."""
        if not isinstance(other, collections.abc.Sequence):
            return NotImplemented
        return len(self) == len(other) and all(a == b for a, b in zip(self, other))

    __hash__ = None   # type: ignore[assignment]   # unhashable, as a list

    def _block(self, index: int) -> _Block:
        """Return the block of the run ``index`` (0 <= index < len: the first starts at 0)."""
        return next(block for block in reversed(self._blocks) if index >= block.start)

    def controller_at(self, index: int) -> str:
        """Return the controller of the run ``index``."""
        return self._block(index).entry.name

    def _parameters(self, block: _Block, offset: int) -> tuple[tuple[tuple[str, Any], ...], int]:
        point, sample = block.point(offset)
        drawn = tuple(zip(self._drawn, map(float, self._draws[sample])))
        return tuple(zip(block.names, point)) + drawn, sample

    def _run(self, index: int) -> Run:
        block = self._block(index)
        parameters, sample = self._parameters(block, index - block.start)
        identifier = (self._ids[index].decode() if self._ids is not None
                      else block.run_id(parameters))
        study = self.study
        return Run(run_id=identifier, index=index, controller=block.entry.name,
                   parameters=parameters,
                   sample=sample if study.monte_carlo is not None else None,
                   duration=study.duration, params_file=study.params_file,
                   overrides=block.overrides, metrics=study.metrics)

    def id_table(self) -> np.ndarray:
        """
        Return the run ids of the plan as an array of RUN_ID_LENGTH bytes each (made once).

        20 bytes a run: 20 MB for 10^6 runs, where a list of str would take about 80.
        """
        if self._ids is None:
            # A drawn value is a float: its JSON text is its repr.
            columns = [[repr(value) for value in self._draws[:, column].tolist()]
                       for column in range(len(self._drawn))]
            sample_texts = list(zip(*columns)) if columns else [()] * len(self._draws)
            table = np.empty(self._size, dtype=f'S{RUN_ID_LENGTH}')
            for block in self._blocks:
                table[block.start:block.start + block.size] = block.ids(sample_texts)
            self._ids = table
        return self._ids

    def ids(self) -> list[str]:
        """Return the run ids of the plan, in order, as a list of str (made on each call)."""
        return [value.decode() for value in self.id_table()]

    def run_id_at(self, index: int) -> str:
        """Return the run id of the run ``index``."""
        return self.id_table()[index].decode()

    def positions(self, run_ids: Iterable[object]) -> npt.NDArray[np.int64]:
        """
        Return the positions of ``run_ids`` (a sequence of str) in the plan: -1 where none.

        One sorted search for them all: fast for the 10^5 rows of a results file.
        """
        if self._order is None:
            table = self.id_table()
            self._order = np.argsort(table, kind='stable')
            self._sorted = table[self._order]
        keys = np.array([identifier.encode() if isinstance(identifier, str)
                         and len(identifier) == RUN_ID_LENGTH and identifier.isascii()
                         else b'' for identifier in run_ids], dtype=f'S{RUN_ID_LENGTH}')
        if not self._size or not keys.size:
            return np.full(keys.size, -1, dtype=np.int64)
        found = np.minimum(np.searchsorted(self._sorted, keys), self._size - 1)
        hit = (self._sorted[found] == keys) & (keys != b'')
        return np.where(hit, self._order[found], -1).astype(np.int64)

    def index(self, run_id: object, *bounds: Any) -> int:
        """Return the position of the run ``run_id``; raise ValueError if not planned."""
        position = int(self.positions([run_id])[0])
        if position < 0:
            raise ValueError(f'{run_id!r} is not a run of the plan')
        return position

    def __contains__(self, run: object) -> bool:
        """Return whether ``run`` (a Run or a run id) is a run of the plan."""
        identifier = run.run_id if isinstance(run, Run) else run
        return bool(self.positions([identifier])[0] >= 0)


def plan_runs(study: Study, schema: Mapping[str, config.ParameterSpec] | None = None) -> list[Run]:
    """
    Return the runs of ``study``: a list of Run, in the plan's order.

    Deterministic: the same study (and seed) gives the same runs with the same ids. A
    large study runs over ``Plan``, which makes them when asked for.
    """
    return list(Plan(study, schema))
