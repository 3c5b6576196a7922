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
Executing a study: its runs in batches on the engine, each batch's rows recorded as it returns.

``run_one`` simulates one run and returns its row: the run's id, controller, varied
parameters and Monte Carlo sample, ``status`` (``ok`` or ``failed``), the collected metrics
(None where not finite) and, for a failed run, the reason (an exception, or a metric that is
not finite or beyond what a run can produce: ``metric_problems``). It never raises for a bad
run: the study goes on. Its metrics come from ``metrics.scalar_summary``: only those the
study collects, the same values as ``metrics.summary`` (and ``edob-sim run``) bit for bit.

``run_study`` hands the runs not yet recorded to the engine (``engine``: batches sized by
the measured cost per run, on a supervised local pool, in this process or on a Dask
cluster). Only this process writes ``runs.jsonl`` (JSON lines): the rows of each batch as it
returns, flushed, with an fsync at least every FSYNC_PERIOD; a row whose run id is already
recorded is never written again (a batch run twice after a worker died). A kill loses at
most the batch being written, a power cut about the last second. On a new start in the same
directory the rows already there (ok or failed) are skipped, so an interrupted study resumes
where it stopped and a finished run is never computed again; a torn last line is dropped. A
row read back is checked as ``run_one`` checks a run: an ok row whose metric is not finite,
or beyond what a run can produce, counts as failed with the reason (the file is not
rewritten).

Memory stays flat in the count of runs: the plan makes its runs when asked for
(``plan.Plan``), the results file is read line by line into an index of offsets, and the rows
``run_study`` returns (``Rows``) are read from the file when asked for. At the end a study
writes ``runs.parquet`` (``table``: one column per parameter and metric), where pyarrow is
installed.

The output directory is the sweep's own: ``.edob-sweep.json`` (``MANIFEST_FILE``) names
the tool, the study's content hash (``study_sha256``) and every file the sweep and its
report write there, each before it is written. A sweep writes only into a new or empty
directory, or into one whose manifest is its own, of the same study, holding nothing the
manifest does not name (``check_output``); anything else is a DirectoryError, and nothing
is written. The results file is only ever appended to, but for a torn last line of its own.

Schedulers (``engine``):

- ``workers=N`` (default os.cpu_count()): N spawned processes, each compiling the study's
  control loops once at start (``warm_up``). A worker that dies loses only its batch: it is
  replaced, and the batch's runs run again, each alone; a run in flight at two such deaths
  is recorded as failed;
- ``workers=0``: every run in this process, one after the other (for debugging);
- ``scheduler='tcp://HOST:PORT'``: a Dask distributed cluster (``distributed.Client``); its
  workers need this package installed at the same version. A scheduler that goes away ends
  the study with SchedulerLostError; the same call resumes it.

The plan, and so every row, is the same on any scheduler: only the order of the lines
differs.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import functools
import hashlib
import json
import math
import os
import stat
import sys
import time
from typing import Any, Callable, Collection, Iterable, Iterator, Mapping, Sequence, TYPE_CHECKING

from edob_hydraulics.core import config, metrics, simulation
from edob_hydraulics.study import engine, plan, table as columns
from edob_hydraulics.study.errors import DirectoryError
import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from edob_hydraulics.study.search import Trials
    from edob_hydraulics.study.spec import Study

RESULTS_FILE = 'runs.jsonl'
STUDY_FILE = 'study.json'
FINISHED = ('ok', 'failed')
FSYNC_PERIOD = 1.0        # [s] at most between two fsync calls of the results file
MAX_ATTEMPTS = engine.MAX_ATTEMPTS   # worker deaths a run may be in flight at, then failed
MAX_REASON = engine.MAX_REASON       # [characters] of a failure's reason
MANIFEST_FILE = '.edob-sweep.json'
TOOL = 'edob-sim sweep'
MANIFEST_FORMAT = 1
MAX_MANIFEST_BYTES = 4 * 1024 * 1024   # [bytes] ours name the report and its figures
TEMPORARY_SUFFIX = '.tmp'              # of a file written then renamed into place
_STUDY_PATHS = ('study_file', 'params_file')   # where the study came from: not its content
_SHOWN_NAME = 80          # [characters] of a file name shown in a message

# The values a run can produce, per metric (SI units). The schema bounds every input of a
# run: the rod stays within the stroke (at most 10 m) and the reference within a few metres,
# the valve command within max_command (at most 100 V), the pressures within [Pt, Ps] (Ps at
# most 1e8 Pa) plus the sensors' noise. METRIC_BOUND is four orders of magnitude above every
# one of these: it refuses no run the plant can produce, and it keeps every value, its
# display (mm, %, MPa) and the report's medians far from overflow (a row of -1e308 m was
# shown as -inf mm). Fractions of samples lie in [0, 1]; magnitudes (abs, RMS) are not
# negative.
METRIC_BOUND = 1.0e12


def metric_range(name: str) -> tuple[float, float]:
    """Return ``(low, high)``: the values a run can produce for the metric ``name``."""
    if name.endswith('_fraction'):
        return 0.0, 1.0
    if 'abs' in name or 'rms' in name:
        return 0.0, METRIC_BOUND
    return -METRIC_BOUND, METRIC_BOUND


def metric_problems(collected: object, names: Iterable[str]) -> list[str]:
    """
    Return why the metrics ``collected`` are not those of an ok run: one text per metric.

    Each of ``names`` must be in ``collected``, a finite number, within ``metric_range``.
    An empty list: they are.
    """
    problems = []
    for name in names:
        if not isinstance(collected, dict) or name not in collected:
            problems.append(f'metric {name} is missing')
            continue
        value = collected[name]
        if value is None:
            problems.append(f'metric {name} is not finite (None)')
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.append(f'metric {name} is not a number')
        elif not math.isfinite(_as_float(value)):
            problems.append(f'metric {name} is not finite ({_as_float(value)})')
        else:
            low, high = metric_range(name)
            if not low <= value <= high:
                problems.append(f'metric {name} is {value:g}, outside [{low:g}, {high:g}]')
    return problems


def _as_float(value: float) -> float:
    """Return ``value`` as a float: an integer too large for one (JSON allows it) is inf."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def _first_problem(problems: Sequence[str]) -> str:
    more = f' (and {len(problems) - 1} more)' if len(problems) > 1 else ''
    return problems[0] + more


@functools.lru_cache(maxsize=16)
def _base_values(params_file: str | tuple[str, ...] | None,
                 overrides: tuple[tuple[str, Any], ...]) -> dict[str, Any]:
    return config.load_parameters(params_file, dict(overrides))


def run_parameters(run: plan.Run) -> dict[str, Any]:
    """
    Return the validated parameters of ``run``.

    The same as ``config.load_parameters(params_file, base and varied overrides)``; the base
    is parsed once per worker process.
    """
    schema = config.load_schema()
    values = dict(_base_values(run.params_file, run.overrides))
    for name, value in run.parameters:
        values[name] = config.check_value(schema[name], value, strict=False)
    config.check_consistency(values)
    return values


def result_row(run: plan.Run, status: str, collected: Mapping[str, Any] | None = None,
               reason: str | None = None) -> dict[str, Any]:
    """Return the row of ``run`` as written to the results file (a search's: its trial)."""
    row: dict[str, Any] = {
        'run_id': run.run_id, 'index': run.index, 'controller': run.controller,
        'parameters': {name: list(value) if isinstance(value, tuple) else value
                       for name, value in run.parameters},
        'sample': run.sample, 'status': status, 'metrics': collected or {},
        'reason': reason}
    if run.trial is not None:   # a plan's rows stay as they were
        row['trial'] = run.trial
        row['generation'] = run.generation
    return row


def _short(text: str) -> str:
    text = ' '.join(text.split())
    return text if len(text) <= MAX_REASON else text[:MAX_REASON] + '...'


def _reason(error: BaseException) -> str:
    return _short(f'{type(error).__name__}: {error}')


def run_one(run: plan.Run) -> dict[str, Any]:
    """
    Simulate ``run`` and return its row (status ``ok`` or ``failed``, never an exception).

    A run fails when its parameters are invalid together, the simulation raises, a
    collected metric is not finite or beyond what a run can produce (``metric_problems``),
    or the tracking error, valve command or pressures are not finite.
    """
    try:
        values = run_parameters(run)
        summary = metrics.scalar_summary(
            simulation.simulate(values, run.controller, run.duration), run.metrics)
    except Exception as error:  # noqa: B902 - any failure of one run is recorded, not raised
        return result_row(run, 'failed', reason=_reason(error))
    collected = {name: summary[name] for name in run.metrics}
    problems = metric_problems(collected, run.metrics)
    shown = metrics.json_ready(collected)
    if problems:
        return result_row(run, 'failed', shown, _first_problem(problems))
    if summary['finite'] is False:
        return result_row(run, 'failed', shown, 'the tracking error, valve command or '
                                                'pressures are not finite')
    return result_row(run, 'ok', shown)


def warm_up(runs: Iterable[plan.Run]) -> None:
    """Compile the control loop of each run's controller in this process (a 1-sample run)."""
    for run in runs:
        try:
            values = run_parameters(run)
            simulation.simulate(values, run.controller, values['sample_time'])
        except Exception:  # noqa: B902 - the run itself will say what is wrong
            pass


def failed_item(run: plan.Run, failure: engine.Failure) -> dict[str, Any]:
    """Return the failed row of ``run`` for an engine Failure (a raising runner, a death)."""
    return result_row(run, 'failed', reason=_short(failure.reason))


def checked_row(run: plan.Run, row: Mapping[str, Any]) -> dict[str, Any]:
    """
    Return the row of the planned ``run`` as ``row`` (as read back) records it, checked.

    The run's fields come from the plan; from ``row`` only its status, the metrics of the
    run (a value that is not a metric a run can produce kept as None) and a failed run's
    reason. An ok row whose metrics are not those of an ok run (``metric_problems``)
    counts as failed, with the reason.
    """
    recorded = row.get('metrics')
    recorded = recorded if isinstance(recorded, dict) else {}
    kept = {name: (None if metric_problems(recorded, (name,)) else float(recorded[name]))
            for name in run.metrics if name in recorded}
    if row.get('status') == 'ok':
        problems = metric_problems(recorded, run.metrics)
        if not problems:
            return result_row(run, 'ok', kept)
        return result_row(run, 'failed', kept, _first_problem(problems))
    reason = row.get('reason')
    return result_row(run, 'failed', kept,
                      _short(reason) if isinstance(reason, str) else 'no reason recorded')


@functools.lru_cache(maxsize=64)
def _ranges(names: tuple[str, ...]) -> tuple[tuple[str, float, float], ...]:
    return tuple((name,) + metric_range(name) for name in names)


def row_status(row: Mapping[str, Any], names: Sequence[str]) -> str | None:
    """
    Return the status a row read back has once checked (``checked_row``): ok or failed.

    ``names``: the metrics of the study. None for a row that is not finished.
    """
    status = row.get('status')
    if status not in FINISHED:
        return None
    if status == 'ok':
        recorded: Any = row.get('metrics')
        try:   # the common case, at once: every metric a float within its range
            if all(type(recorded[name]) is float and low <= recorded[name] <= high
                   for name, low, high in _ranges(tuple(names))):
                return status
        except (KeyError, TypeError):
            pass
        if metric_problems(recorded, names):
            return 'failed'
    return status


def _scan(path: str,
          names: Sequence[str] = ()) -> Iterator[tuple[str | None, str | None, int, int]]:
    """
    Yield ``(run_id, status, offset, length)`` of each whole line of a results file.

    ``status`` as ``row_status`` gives it (None: not finished); lines that are not a JSON
    object with a run_id are left out. The last item is ``(None, None, whole, 0)``: the
    bytes of the whole lines.
    """
    offset = 0
    try:
        stream = open(path, 'rb')
    except FileNotFoundError:
        yield None, None, 0, 0
        return
    with stream:
        for line in stream:
            if not line.endswith(b'\n'):
                break
            try:
                row = json.loads(line)
            except ValueError:
                row = None
            if isinstance(row, dict) and isinstance(row.get('run_id'), str):
                yield row['run_id'], row_status(row, names), offset, len(line)
            offset += len(line)
    yield None, None, offset, 0


STATUS_CODES = {'ok': 1, 'failed': 2}    # ResultsFile.statuses; 0: not recorded
STATUS_NAMES = {code: name for name, code in STATUS_CODES.items()}
_CHUNK = 65536   # lines looked up in the plan at once


class ResultsFile:
    """
    The rows of a study, one JSON line per run, appended as batches return.

    Opening it reads the file line by line into an index of the last finished row of each
    run (its status checked against the metrics ``names``: ``row_status``); the rows stay in
    the file. With the plan ``runs`` the index is three arrays over the plan's positions,
    ``offsets``, ``lengths`` and ``statuses`` (STATUS_CODES), about 13 bytes a run, and rows
    of runs not in the plan are left out; without it, ``index`` is ``{run_id: (offset,
    length, status)}``. A last line without its newline is ended with one, so that the next
    row starts on a line of its own: the file is only appended to. With ``drop_torn`` (the
    file is the sweep's own, so that line is its own row torn by a kill during a write) that
    line is cut off instead.
    """

    def __init__(self, path: str, drop_torn: bool = False, names: Iterable[str] = (),
                 runs: plan.Plan | Trials | None = None) -> None:
        self.path = path
        self.names = tuple(names)
        self.runs = runs
        self.index: dict[str, tuple[int, int, str]] = {}
        if runs is not None:
            self.offsets: npt.NDArray[np.int64] = np.full(len(runs), -1, dtype=np.int64)
            self.lengths: npt.NDArray[np.int64] = np.zeros(len(runs), dtype=np.int64)
            self.statuses: npt.NDArray[np.int8] = np.zeros(len(runs), dtype=np.int8)
        whole = 0
        chunk: list[tuple[str, str, int, int]] = []
        for run_id, status, offset, length in _scan(path, self.names):
            if run_id is None:
                whole = offset
            elif status is not None:
                chunk.append((run_id, status, offset, length))
                if len(chunk) >= _CHUNK:
                    self._record(chunk)
                    chunk = []
        self._record(chunk)
        self._stream = open(path, 'ab')
        if self._stream.tell() > whole:
            if drop_torn:
                self._stream.truncate(whole)
                self._stream.seek(whole)
            else:
                self._stream.write(b'\n')
                self._stream.flush()
        self._synced = time.monotonic()

    def _record(self, entries: Sequence[tuple[str, str, int, int]]) -> None:
        """Index ``[(run_id, status, offset, length), ...]`` of finished rows, in file order."""
        if not entries:
            return
        if self.runs is None:
            for run_id, status, offset, length in entries:
                self.index[run_id] = (offset, length, status)
            return
        positions = self.runs.positions([entry[0] for entry in entries])
        for position, (_, status, offset, length) in zip(positions.tolist(), entries):
            if position >= 0:   # the last row of a run wins
                self.offsets[position] = offset
                self.lengths[position] = length
                self.statuses[position] = STATUS_CODES[status]

    def finished(self) -> set[str]:
        """Return the ids of the runs recorded as ok or failed."""
        if self.runs is None:
            return set(self.index)
        return {self.runs.run_id_at(int(position))
                for position in np.flatnonzero(self.statuses)}

    def done(self) -> npt.NDArray[np.bool_]:
        """Return the mask of the plan's runs recorded as ok or failed (with ``runs``)."""
        return self.statuses > 0

    def _recorded(self, run_id: str) -> bool:
        if self.runs is None:
            return run_id in self.index
        position = self.runs.positions([run_id])[0]
        return position >= 0 and self.statuses[position] > 0

    def append(self, row: dict[str, Any]) -> None:
        """Write ``row`` as one line; flush it, fsync at least every FSYNC_PERIOD."""
        self.extend([row])

    def extend(self, rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
        """
        Write ``rows`` (one batch) in one write, skipping a run already recorded; flush.

        Return the rows written. fsync at least every FSYNC_PERIOD.
        """
        written: list[dict[str, Any]] = []
        chunks: list[bytes] = []
        entries: list[tuple[str, str, int, int]] = []
        offset = self._stream.tell()
        recorded: set[str] = set()
        for row in rows:
            finished = row.get('status') in FINISHED
            if finished and (row['run_id'] in recorded or self._recorded(row['run_id'])):
                continue   # a batch run again: the first row of a run is its row
            line = json.dumps(row, allow_nan=False).encode() + b'\n'
            status = row_status(row, self.names)
            if status is not None:
                entries.append((row['run_id'], status, offset, len(line)))
                recorded.add(row['run_id'])
            offset += len(line)
            chunks.append(line)
            written.append(row)
        if chunks:
            self._stream.write(b''.join(chunks))
            self._stream.flush()
            self._record(entries)
        if time.monotonic() - self._synced >= FSYNC_PERIOD:
            self.sync()
        return written

    def sync(self) -> None:
        """Make what was written durable."""
        os.fsync(self._stream.fileno())
        self._synced = time.monotonic()

    def close(self) -> None:
        """Sync and close the file."""
        if not self._stream.closed:
            self.sync()
            self._stream.close()

    def __enter__(self) -> ResultsFile:
        """Return the file."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the file."""
        self.close()


def read_rows(path: str) -> tuple[list[dict[str, Any]], int]:
    """
    Return ``(rows, whole)``: the rows of a results file and the bytes of its whole lines.

    A missing file has no rows. A last line without its newline (torn by a kill) and any
    line that is not a JSON object with a run_id are left out. Every row is in memory: for
    a large study, ``Rows`` (what ``run_study`` returns) reads them when asked for.
    """
    rows: list[dict[str, Any]] = []
    whole = 0
    try:
        stream = open(path, 'rb')
    except FileNotFoundError:
        return rows, whole
    with stream:
        for line in stream:
            if not line.endswith(b'\n'):
                break
            whole += len(line)
            try:
                row = json.loads(line)
            except ValueError:
                continue
            if isinstance(row, dict) and isinstance(row.get('run_id'), str):
                rows.append(row)
    return rows, whole


def count_rows(path: str) -> int:
    """Return the count of finished runs recorded in a results file (0: none or no file)."""
    return sum(1 for run_id, status, _, _ in _scan(path) if run_id is not None
               and status is not None and run_id)


def latest_rows(rows: Iterable[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Return ``{run_id: row}``, the last finished row of each run."""
    return {row['run_id']: row for row in rows if row.get('status') in FINISHED}


class Rows(collections.abc.Mapping):
    """
    ``{run_id: row}`` of the recorded runs of a plan, each checked (``checked_row``).

    Read from the results file when asked for: ``values()`` and ``items()`` stream the file
    once per pass, in the file's order; ``rows[run_id]`` reads one line. ``statuses()``
    counts ok and failed from the index, reading nothing. It holds the index of a
    ``ResultsFile`` opened with the plan (arrays over the plan's positions), no row.
    """

    def __init__(self, path: str, runs: plan.Plan | Trials, results: ResultsFile) -> None:
        self.path = path
        self.runs = runs
        recorded = np.flatnonzero(results.statuses > 0)
        order = np.argsort(results.offsets[recorded], kind='stable')
        self._positions = recorded[order]                  # in the file's order
        self._offsets = results.offsets[self._positions]
        self._lengths = results.lengths
        self._all_offsets = results.offsets
        self._statuses = results.statuses
        self._table: columns.Table | None = None

    def table(self, study: Study) -> columns.Table:
        """Return the rows as columns (``table.read_table``), read once and kept."""
        if self._table is None:
            self._table = columns.read_table(study, self.values(), len(self))
        return self._table

    def __len__(self) -> int:
        """Return the count of recorded runs of the plan."""
        return int(self._positions.size)

    def __iter__(self) -> Iterator[str]:
        """Yield the run ids, in the file's order."""
        return (self.runs.run_id_at(position) for position in self._positions.tolist())

    def _position(self, run_id: Any) -> int | None:
        position = int(self.runs.positions([run_id])[0])
        return position if position >= 0 and self._statuses[position] > 0 else None

    def __contains__(self, run_id: object) -> bool:
        """Return whether ``run_id`` is recorded."""
        return self._position(run_id) is not None

    def __getitem__(self, run_id: str) -> dict[str, Any]:
        """Return the checked row of ``run_id``."""
        position = self._position(run_id)
        if position is None:
            raise KeyError(run_id)
        with open(self.path, 'rb') as stream:
            stream.seek(int(self._all_offsets[position]))
            row = json.loads(stream.read(int(self._lengths[position])))
        return checked_row(self.runs[position], row)

    def statuses(self) -> collections.Counter[str]:
        """Return ``Counter({status: count})`` of the recorded runs."""
        counts = np.bincount(self._statuses, minlength=len(STATUS_CODES) + 1)
        return collections.Counter({name: int(counts[code])
                                    for code, name in STATUS_NAMES.items() if counts[code]})

    def _stream(self) -> Iterator[tuple[str, dict[str, Any]]]:
        if not len(self):
            return
        wanted = self._offsets.tolist()
        positions = self._positions.tolist()
        following = 0
        with open(self.path, 'rb') as stream:
            offset = 0
            for line in stream:
                if offset == wanted[following]:
                    position = positions[following]
                    run = self.runs[position]
                    yield run.run_id, checked_row(run, json.loads(line))
                    following += 1
                    if following == len(wanted):
                        return
                offset += len(line)

    def items(self) -> _Pass:  # type: ignore[override]   # a view streamed, not an ItemsView
        """Return a view whose every pass streams ``(run_id, row)`` from the file."""
        return _Pass(self, lambda: self._stream())

    def values(self) -> _Pass:  # type: ignore[override]   # a view streamed, not a ValuesView
        """Return a view whose every pass streams the rows from the file."""
        return _Pass(self, lambda: (row for _, row in self._stream()))


class _Pass:
    """An iterable of ``len(rows)`` items that streams the file again on every pass."""

    def __init__(self, rows: Rows, start: Callable[[], Iterator[Any]]) -> None:
        self._rows, self._start = rows, start

    def __len__(self) -> int:
        return len(self._rows)

    def __iter__(self) -> Iterator[Any]:
        return self._start()


@dataclasses.dataclass
class Outcome:
    """
    What ``run_study`` did: runs planned, found done, computed now, and ok and failed.

    ``parquet``: the path of runs.parquet, None where pyarrow is not installed
    (``table.PARQUET_HINT`` says how to get it).
    """

    planned: int
    done_before: int
    computed: int
    ok: int
    failed: int
    parquet: str | None = None


def _progress(total: int, initial: int, enabled: bool | None) -> Any:
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, unit='run', dynamic_ncols=True, smoothing=0.05,
                file=sys.stderr)


def study_sha256(study: Study) -> str:
    """Return the hash of the study's content: as loaded and normalised, not where from."""
    body = study.to_json()
    for key in _STUDY_PATHS:
        body.pop(key, None)
    text = json.dumps(body, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def _shown(name: str) -> str:
    return repr(name if len(name) <= _SHOWN_NAME else name[:_SHOWN_NAME] + '...')


def _listed(entry: object) -> bool:
    """Return whether ``entry`` of a manifest is a plain relative path below its directory."""
    return (isinstance(entry, str) and bool(entry) and not os.path.isabs(entry)
            and os.path.normpath(entry) == entry and os.pardir not in entry.split(os.sep)
            and entry != MANIFEST_FILE)


def _read_manifest(out: str) -> dict[str, Any]:
    """Return the manifest of ``out`` as a dict; raise DirectoryError if it is not ours."""
    refusal = DirectoryError(f'{out}: {MANIFEST_FILE} is not one {TOOL} wrote')
    path = os.path.join(out, MANIFEST_FILE)
    try:
        status = os.lstat(path)
        if not stat.S_ISREG(status.st_mode) or status.st_size > MAX_MANIFEST_BYTES:
            raise refusal
        with open(path, 'rb') as stream:
            content = json.loads(stream.read(MAX_MANIFEST_BYTES + 1))
    except (OSError, ValueError):
        raise refusal from None
    if not (isinstance(content, dict) and content.get('tool') == TOOL
            and isinstance(content.get('study_sha256'), str)
            and isinstance(content.get('files'), list)
            and all(_listed(entry) for entry in content['files'])):
        raise refusal
    return content


def _stray(out: str, files: Collection[str]) -> str | None:
    """
    Return the first entry below ``out`` that is not one of ``files`` (None: none).

    A file of ``files`` is a regular file; a directory one of ``files`` or holding one.
    """
    parents: set[str] = set()
    for entry in files:
        head = os.path.dirname(entry)
        while head:
            parents.add(head)
            head = os.path.dirname(head)
    ours = set(files) | {MANIFEST_FILE, MANIFEST_FILE + TEMPORARY_SUFFIX,
                         STUDY_FILE + TEMPORARY_SUFFIX,
                         columns.PARQUET_FILE + TEMPORARY_SUFFIX}
    for parent, directories, names in os.walk(out):
        for name in sorted(directories) + sorted(names):
            path = os.path.join(parent, name)
            relative = os.path.relpath(path, out)
            mode = os.lstat(path).st_mode
            if stat.S_ISDIR(mode) and (relative in parents or relative in files):
                continue
            if stat.S_ISREG(mode) and relative in ours:
                continue
            return relative   # a symbolic link, a special file, anything not named
    return None


def check_output(study: Study, out: str) -> set[str] | None:
    """
    Refuse ``out`` unless a sweep of ``study`` may write there; change nothing.

    ``out`` may be new, an empty directory, or a directory whose manifest is the sweep's
    own, of a study of the same content (``study_sha256``), holding nothing the manifest
    does not name.

    Returns
    -------
    set of str or None
        The files the manifest names; None for a new or empty directory.

    Raises
    ------
    DirectoryError
        Anything else; the message names ``out`` and why, quoting no file.

    """
    if not os.path.lexists(out):
        return None
    if not os.path.isdir(out):
        raise DirectoryError(f'{out}: exists and is not a directory')
    try:
        entries = os.listdir(out)
    except OSError as error:
        raise DirectoryError(f'{out}: cannot read the directory: {error.strerror}') from None
    if not entries:
        return None
    if MANIFEST_FILE not in entries:
        raise DirectoryError(f'{out}: not empty and holds no {MANIFEST_FILE}: not the output '
                             'of a sweep (give a new or empty directory)')
    manifest = _read_manifest(out)
    if manifest['study_sha256'] != study_sha256(study):
        raise DirectoryError(f'{out}: holds the output of another study (its content hash '
                             'differs; give a new or empty directory)')
    files = set(manifest['files'])
    stray = _stray(out, files)
    if stray is not None:
        raise DirectoryError(f'{out}: holds {_shown(stray)}, which {TOOL} did not write')
    return files


class Output:
    """
    The output directory of a sweep of ``study``, checked (``check_output``) and created.

    ``add`` names files in the manifest before they are written, so that a kill at any
    moment leaves a directory the manifest describes.
    """

    def __init__(self, study: Study, out: str) -> None:
        self.out = out
        self.digest = study_sha256(study)
        files = check_output(study, out)
        self.files: set[str] = set() if files is None else files
        try:
            os.makedirs(out, exist_ok=True)
        except OSError as error:
            raise DirectoryError(f'{out}: cannot create the directory: '
                                 f'{error.strerror}') from None
        self._written = files is not None

    def add(self, *names: str) -> None:
        """Name ``names`` (paths relative to the directory) in the manifest."""
        new = set(names) - self.files
        if not new and self._written:
            return
        self.files |= new
        path = os.path.join(self.out, MANIFEST_FILE)
        temporary = path + TEMPORARY_SUFFIX
        with open(temporary, 'w', encoding='utf-8') as stream:
            json.dump({'tool': TOOL, 'format': MANIFEST_FORMAT, 'study_sha256': self.digest,
                       'files': sorted(self.files)}, stream, indent=1)
            stream.write('\n')
        os.replace(temporary, path)
        self._written = True


def write_study_file(study: Study, runs: Sequence[plan.Run], out: str) -> None:
    """Write ``study.json``: the validated study and the number of runs of its plan."""
    body = dict(study.to_json(), planned_runs=len(runs))
    path = os.path.join(out, STUDY_FILE)
    temporary = path + TEMPORARY_SUFFIX
    with open(temporary, 'w', encoding='utf-8') as stream:
        json.dump(body, stream, indent=2, allow_nan=False)
        stream.write('\n')
    os.replace(temporary, path)


def backend(runs: Sequence[plan.Run], workers: int | None = None, scheduler: str | None = None,
            runner: Callable[[plan.Run], dict[str, Any]] = run_one,
            batches: engine.Batches | None = None,
            count: int | None = None) -> engine.Scheduler:
    """
    Return the engine's scheduler that runs ``runs`` (its ``results`` yields rows per batch).

    ``runs``: the runs, or (with ``count``, how many there are) one run per controller,
    with which the workers warm up.
    """
    warm = list({run.controller: run for run in runs}.values())
    count = len(runs) if count is None else count
    if not scheduler and workers is None:
        workers = os.cpu_count() or 1
    if not scheduler and workers:
        workers = max(1, min(workers, count))
    # The workers of run_one compile its control loops first; another runner warms itself.
    start: tuple[engine.Initializer | None, tuple[Any, ...]] = (
        (warm_up, (warm,)) if runner is run_one else (None, ()))
    return engine.scheduler(workers, scheduler, runner, failed_item, *start, batches)


def _pending(runs: plan.Plan, done: npt.NDArray[np.bool_]) -> Iterator[plan.Run]:
    """Yield the runs of ``runs`` not ``done`` (a mask over the plan)."""
    for position in np.flatnonzero(~done).tolist():
        yield runs[position]


def _first_runs(runs: plan.Plan, done: npt.NDArray[np.bool_] | None = None) -> list[plan.Run]:
    """Return the first run of each controller not ``done`` (to warm workers up with)."""
    first = []
    for block in runs._blocks:
        left = (np.arange(block.start, block.start + block.size) if done is None
                else block.start + np.flatnonzero(~done[block.start:block.start + block.size]))
        if left.size:
            first.append(runs[int(left[0])])
    return first


def run_study(study: Study, out: str, workers: int | None = None, scheduler: str | None = None,
              progress: bool | None = None,
              runner: Callable[[plan.Run], dict[str, Any]] | None = None,
              on_row: Callable[[dict[str, Any]], object] | None = None,
              batches: engine.Batches | None = None,
              running: engine.Scheduler | None = None
              ) -> tuple[Outcome, plan.Plan | Trials, Rows]:
    """
    Run the runs of ``study`` not yet in ``out``/runs.jsonl; return the Outcome and the plan.

    Parameters
    ----------
    study : Study
        From ``spec.load_study``.
    out : str
        The output directory: new, empty, or one a sweep of this study made
        (``check_output``); created if need be.
    workers : int, optional
        Local worker processes (default os.cpu_count(); 0: in this process).
    scheduler : str, optional
        A Dask scheduler's address; replaces the local pool.
    progress : bool, optional
        Show a progress bar (runs/s, ETA) on stderr; default: when stderr is a terminal.
    runner : callable, optional
        ``runner(run) -> row`` (default ``run_one``); a module-level function, for pickling.
    on_row : callable, optional
        Called with each row once it is written (the benchmark times them).
    batches : engine.Batches, optional
        The batch sizing (default: ``engine.Batches()``, about TASK_SECONDS a batch).
    running : optional
        A scheduler of the engine already started (``engine.scheduler``) and shared with
        other work: the runs go there (``workers`` and ``scheduler`` are not used), and it
        is left running. Its workers compile the loops with their first batch.

    A study with ``search`` runs its search instead (``search.run_search``: the same
    arguments; its plan is the search's ``Trials``).

    Returns
    -------
    tuple
        ``(Outcome, runs, rows)``: the counts, the plan (``plan.Plan``, a Sequence of Run),
        and ``Rows``, ``{run_id: row}`` of every run of the plan that is recorded
        (``checked_row``), read from the file when asked for.

    Raises
    ------
    DirectoryError
        ``out`` is not for this sweep (``check_output``); nothing is written.
    SchedulerError, SchedulerLostError
        The Dask scheduler cannot be reached, or went away during the study; the rows of
        the batches that returned are kept.

    """
    if study.search is not None:   # the runs are asked as the search goes: study.search
        from edob_hydraulics.study import search
        return search.run_search(study, out, workers, scheduler, progress, runner, on_row,
                                 batches, running)
    runner = runner or run_one
    runs = plan.Plan(study)
    output = Output(study, out)
    output.add(STUDY_FILE, RESULTS_FILE)
    write_study_file(study, runs, out)
    path = os.path.join(out, RESULTS_FILE)
    with contextlib.ExitStack() as stack:
        shared = running is not None
        if not shared and not scheduler and workers != 0 and len(runs):
            # The local pool starts (spawning, compiling the loops) while the file is read.
            running = stack.enter_context(backend(_first_runs(runs), workers, None, runner,
                                                  batches, len(runs)))
        results = stack.enter_context(ResultsFile(path, drop_torn=True, names=study.metrics,
                                                  runs=runs))
        done = results.done()
        done_before = int(done.sum())
        count = len(runs) - done_before
        bar = _progress(len(runs), done_before, progress)
        try:
            if count:
                if running is None:
                    running = stack.enter_context(backend(
                        _first_runs(runs, done), workers, scheduler, runner, batches, count))
                given: dict[str, Any] = ({'runner': runner, 'failed': failed_item,
                                          'batches': batches} if shared else {})
                for batch in running.results(_pending(runs, done), count, **given):
                    written = results.extend([row for _, row in batch])
                    if on_row is not None:
                        for row in written:
                            on_row(row)
                    if bar is not None:
                        bar.update(len(batch))
        finally:
            if bar is not None:
                bar.close()
        rows = Rows(path, runs, results)
    parquet = None
    if columns.have_pyarrow():
        parquet = os.path.join(out, columns.PARQUET_FILE)
        output.add(columns.PARQUET_FILE)
        columns.write_parquet(rows.table(study), parquet)
    statuses = rows.statuses()
    outcome = Outcome(planned=len(runs), done_before=done_before, computed=count,
                      ok=statuses['ok'], failed=statuses['failed'], parquet=parquet)
    return outcome, runs, rows
