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
A study's seeded search (``search:``): each controller tuned by optuna with the same budget.

Each controller of the study gets its own optuna study (in-memory storage), with the same
sampler (TPE or CMA-ES), seed and budget (``trials``), and no hand-picked start (no trial
is enqueued; CMA-ES starts at the centre of the ranges). The search runs by generations:
``generation`` trials are asked from each controller's study, their runs go to the engine
as one batch of work (any scheduler: ``execute.backend``), and once every run of the
generation has returned the results are told, per controller, in trial order. What a
sampler asks depends only on its seed and on what it was told, in that order, so the same
seed gives the same trials inline, on a local pool and on a Dask cluster.

The rows go to the results log (``runs.jsonl``) as a grid sweep's do, each with its
``trial`` (per controller, from 0) and ``generation``; ``runs.parquet`` has both as
columns. A run's id hashes its controller, duration, params file, overrides, parameters
and its trial number (two trials that ask the same point are two runs). A search that
stopped resumes: its optuna studies are rebuilt by asking again and telling the recorded
rows, generation by generation in trial order, and the runs not yet recorded run. A
recorded trial whose run the search no longer asks (another optuna version) is a
DirectoryError: the log is not this search's.

What is told:

- an ok run: its objective (minimised), and per constraint ``metric - bound`` as an optuna
  constraint (``Trial.set_constraint``, which optuna 5 has in place of the deprecated
  ``constraints_func``: the storage knows the infeasible trials, ``best_trial`` skips
  them, TPE ranks them after the feasible ones by their violation);
- a failed run (it raised, or a metric is not finite: ``execute.run_one``): a penalty,
  FAILED_VALUE, with every constraint and FAILED_CONSTRAINT at FAILED_VALUE, rather than
  optuna's failed state. Both samplers rank the told values, so the penalty is no
  made-up scale, only "worse than any run": a failed trial is ignored by TPE and not
  counted by CMA-ES, and a search whose gains go unstable in part of the range would keep
  sampling there; told as the worst, the samplers learn to avoid it;
- CMA-ES takes no constraints (optuna warns and ignores them): for it an infeasible trial
  is told INFEASIBLE_OFFSET plus its violation, after every feasible one and before a
  failed one. The constraints are set on its trials all the same.

The report's best row per controller is the best feasible trial (``study.best`` is the
search's objective under its constraints). optuna is an optional extra (``pip install
.[tuning]``), imported only when a search runs. Nothing here imports rclpy.
"""

from __future__ import annotations

import collections.abc
import contextlib
import os
from typing import Any, Callable, cast, Iterable, Iterator, Mapping, overload, TYPE_CHECKING
import warnings

from edob_hydraulics.study import execute, plan, table as columns
from edob_hydraulics.study.errors import DirectoryError, StudyError
import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from edob_hydraulics.study.spec import ControllerSpec, Search, Study
    from edob_hydraulics.study.table import Table

OPTUNA_HINT = 'the search needs optuna: pip install .[tuning]'
TRIAL_KEY = 'search.trial'      # the trial number, in a run's id (no parameter is named so)
FAILED_CONSTRAINT = 'run_failed'
# Far beyond any metric a run can produce (METRIC_BOUND): an infeasible trial ranks after
# every feasible one, a failed one after both.
INFEASIBLE_OFFSET = 10.0 * execute.METRIC_BOUND
FAILED_VALUE = 1000.0 * execute.METRIC_BOUND
TRIAL_COLUMN = 'trial'          # of runs.parquet
GENERATION_COLUMN = 'generation'


def import_optuna(study: Study) -> Any:
    """Return the optuna module; a StudyError (one line, the hint) where it is missing."""
    try:
        import optuna
    except ImportError:
        raise StudyError(f'{study.path}: search: {OPTUNA_HINT}') from None
    return optuna


def trial_run_id(study: Study, controller: str, overrides: Iterable[tuple[str, Any]],
                 parameters: Iterable[tuple[str, Any]], trial: int) -> str:
    """Return the id of a trial's run: ``plan.run_id`` with the trial number in it."""
    return plan.run_id(controller, study.duration, study.params_file_sha256,
                       tuple(overrides) + tuple(parameters) + ((TRIAL_KEY, trial),))


class Trials(collections.abc.Sequence):
    """
    The runs of a search, as a plan of ``trials`` x controllers, filled as trials are asked.

    Position ``c x trials + t`` is the trial ``t`` of the study's controller ``c``: the
    order of the report and of runs.parquet, whatever the scheduler. ``positions``,
    ``run_id_at`` and item access are what ``execute.ResultsFile`` and ``execute.Rows``
    use of a plan; an item not asked yet is an IndexError. ``studies`` holds the optuna
    study of each controller once the search ran.
    """

    def __init__(self, study: Study) -> None:
        self.study = study
        self.per_controller = cast('Search', study.search).trials   # a study with a search
        self._runs: list[plan.Run | None] = [None] * (self.per_controller
                                                      * len(study.controllers))
        self._ids: dict[str, int] = {}
        self.studies: dict[str, Any] = {}

    def position(self, controller_index: int, trial: int) -> int:
        """Return the position of the trial ``trial`` of the ``controller_index``-th one."""
        return controller_index * self.per_controller + trial

    def add(self, run: plan.Run) -> None:
        """Record the asked ``run`` at its position (``run.index``)."""
        self._runs[run.index] = run
        self._ids[run.run_id] = run.index

    def __len__(self) -> int:
        """Return the runs of the whole budget."""
        return len(self._runs)

    @overload
    def __getitem__(self, index: int) -> plan.Run:
        ...

    @overload
    def __getitem__(self, index: slice) -> list[plan.Run]:
        ...

    def __getitem__(self, index: int | slice) -> plan.Run | list[plan.Run]:
        """Return the Run at ``index`` (a list of the asked ones for a slice)."""
        if isinstance(index, slice):
            return [run for run in self._runs[index] if run is not None]
        run = self._runs[index]
        if run is None:
            raise IndexError(f'trial at {index} not asked yet')
        return run

    def __iter__(self) -> Iterator[plan.Run]:
        """Yield the asked runs, in order."""
        return (run for run in self._runs if run is not None)

    def asked(self) -> int:
        """Return the count of asked trials."""
        return len(self._ids)

    def positions(self, run_ids: Iterable[str]) -> npt.NDArray[np.int64]:
        """Return the positions of ``run_ids`` (-1 where not asked)."""
        return np.array([self._ids.get(identifier, -1) for identifier in run_ids],
                        dtype=np.int64)

    def run_id_at(self, index: int) -> str:
        """Return the run id at ``index``."""
        return self[index].run_id


class _Searcher:
    """The optuna study of one controller: asks trials as Runs, tells rows."""

    def __init__(self, optuna: Any, study: Study, position: int, entry: ControllerSpec,
                 trials: Trials) -> None:
        search = cast('Search', study.search)
        self.optuna = optuna
        self.study = study
        self.position = position
        self.entry = entry
        self.trials = trials
        self.overrides = study.overrides + entry.overrides
        self.space = search.of(entry.name)
        if search.sampler == 'cmaes':
            try:   # optuna's sampler needs it, and would say so only at its first trial
                import cmaes  # noqa: F401
            except ImportError:
                raise StudyError(f'{study.path}: search.sampler: cmaes needs the cmaes '
                                 'package: pip install cmaes') from None
            # popsize: a CMA-ES generation is the search's; no random start.
            sampler = optuna.samplers.CmaEsSampler(seed=search.seed, popsize=search.generation,
                                                   n_startup_trials=0)
        else:
            sampler = optuna.samplers.TPESampler(seed=search.seed)
        self.optuna_study = optuna.create_study(
            sampler=sampler, direction='minimize', study_name=f'{study.name}/{entry.name}')
        trials.studies[entry.name] = self.optuna_study

    def ask(self, generation: int) -> list[tuple[Any, plan.Run]]:
        """Return ``[(trial, Run)]``: a generation of trials asked."""
        asked: list[tuple[Any, plan.Run]] = []
        for _ in range(cast('Search', self.study.search).generation):
            trial = self.optuna_study.ask()
            chosen: list[tuple[str, Any]] = []
            for name, item in self.space:
                if item.integer:
                    value = trial.suggest_int(name, int(item.low), int(item.high), log=item.log)
                else:
                    value = trial.suggest_float(name, item.low, item.high, log=item.log)
                chosen.append((name, value))
            parameters = tuple(chosen)
            run = plan.Run(
                run_id=trial_run_id(self.study, self.entry.name, self.overrides, parameters,
                                    trial.number),
                index=self.trials.position(self.position, trial.number),
                controller=self.entry.name, parameters=parameters, sample=None,
                duration=self.study.duration, params_file=self.study.params_file,
                overrides=self.overrides, metrics=self.study.metrics, trial=trial.number,
                generation=generation)
            asked.append((trial, run))
        return asked

    def tell(self, trial: Any, row: Mapping[str, Any]) -> None:
        """Tell ``trial`` the checked ``row`` of its run (see the module's docstring)."""
        search = cast('Search', self.study.search)
        values = row['metrics']
        ok = row['status'] == 'ok' and values.get(search.objective) is not None
        violations: dict[str, float] = {}
        for name, bound in search.constraints:
            value = values.get(name)
            violations[name] = value - bound if ok and value is not None else FAILED_VALUE
        violations[FAILED_CONSTRAINT] = 0.0 if ok else FAILED_VALUE
        for name, violation in violations.items():
            trial.set_constraint(name, violation)
        trial.set_user_attr('run_id', row['run_id'])
        trial.set_user_attr('status', row['status'])
        excess = sum(max(0.0, violation) for violation in violations.values())
        if not ok:
            told = FAILED_VALUE
        elif search.sampler == 'cmaes' and excess > 0.0:
            told = INFEASIBLE_OFFSET + excess
        else:
            told = values[search.objective]
        with warnings.catch_warnings():
            warnings.filterwarnings('ignore', message='Constraints have been set, but '
                                    'CmaEsSampler', category=UserWarning)
            self.optuna_study.tell(trial, told)


def _warm_runs(study: Study) -> list[plan.Run]:
    """Return one run per controller at its base values: the workers compile its loop."""
    return [plan.Run(run_id=f'warm-{entry.name}', index=-1, controller=entry.name,
                     parameters=(), sample=None, duration=study.duration,
                     params_file=study.params_file, overrides=study.overrides + entry.overrides,
                     metrics=study.metrics) for entry in study.controllers]


def _recorded(path: str) -> tuple[dict[str, dict[str, Any]], dict[tuple[str, Any], str]]:
    """Return ``({run_id: row}, {(controller, trial): run_id})`` of the finished rows."""
    rows = execute.latest_rows(execute.read_rows(path)[0])
    by_trial: dict[tuple[str, Any], str] = {}
    for run_id, row in rows.items():
        if isinstance(row.get('trial'), int) and isinstance(row.get('controller'), str):
            by_trial[(row['controller'], row['trial'])] = run_id
    return rows, by_trial


def write_parquet(table: Table, trials: Trials, path: str) -> bool:
    """
    Write runs.parquet (``table.write_parquet``) with the ``trial`` and ``generation`` columns.

    Returns False, writing nothing, where pyarrow is not installed.
    """
    if not columns.write_parquet(table, path):
        return False
    import pyarrow
    import pyarrow.parquet
    runs = [trials[int(index)] for index in table.index]
    written = pyarrow.parquet.read_table(path)
    written = written.append_column(TRIAL_COLUMN, pyarrow.array(
        [run.trial for run in runs], type=pyarrow.int64()))
    written = written.append_column(GENERATION_COLUMN, pyarrow.array(
        [run.generation for run in runs], type=pyarrow.int64()))
    temporary = path + execute.TEMPORARY_SUFFIX
    pyarrow.parquet.write_table(written, temporary)
    os.replace(temporary, path)
    return True


def run_search(study: Study, out: str, workers: int | None = None, scheduler: str | None = None,
               progress: bool | None = None, runner: Callable[..., Any] | None = None,
               on_row: Callable[[dict[str, Any]], object] | None = None,
               batches: Any = None,
               running: Any = None) -> tuple[execute.Outcome, Trials, execute.Rows]:
    """
    Run the search of ``study`` into ``out``; return ``(Outcome, trials, rows)``.

    The parameters, the output and the errors are ``execute.run_study``'s (which calls
    this for a study with ``search``). ``trials`` is the Trials (a plan of the whole
    budget, the optuna studies in ``trials.studies``); ``rows`` the ``execute.Rows`` of
    the recorded trials.

    Raises
    ------
    StudyError
        optuna (or, for cmaes, the cmaes package) is not installed; nothing is written.
    DirectoryError
        ``out`` is not this search's (``execute.check_output``), or its log holds a trial
        the search no longer asks.

    """
    optuna = import_optuna(study)
    runner = runner or execute.run_one
    trials = Trials(study)
    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)   # no line per trial
    try:
        searchers = [_Searcher(optuna, study, position, entry, trials)
                     for position, entry in enumerate(study.controllers)]
        output = execute.Output(study, out)
        output.add(execute.STUDY_FILE, execute.RESULTS_FILE)
        execute.write_study_file(study, trials, out)
        path = os.path.join(out, execute.RESULTS_FILE)
        done_before = computed = 0
        with contextlib.ExitStack() as stack:
            results = stack.enter_context(execute.ResultsFile(path, drop_torn=True,
                                                              names=study.metrics))
            recorded, by_trial = _recorded(path)
            shared = running is not None
            given = ({'runner': runner, 'failed': execute.failed_item, 'batches': batches}
                     if shared else {})
            bar = execute._progress(len(trials), 0, progress)
            stack.callback(lambda: bar is not None and bar.close())
            search = cast('Search', study.search)
            for generation in range(search.trials // search.generation):
                asked = [item for searcher in searchers for item in
                         ((searcher, trial, run) for trial, run in searcher.ask(generation))]
                told: dict[str, Any] = {}   # the rows of this generation
                pending = []
                for _, _, run in asked:
                    known = by_trial.get((run.controller, run.trial))
                    if known is not None and known != run.run_id:
                        raise DirectoryError(
                            f'{out}: {execute.RESULTS_FILE}: trial {run.trial} of '
                            f'{run.controller} was recorded with other parameters than the '
                            'search asks now (another optuna version?); give a new or '
                            'empty directory')
                    trials.add(run)
                    if run.run_id in recorded:
                        told[run.run_id] = execute.checked_row(run, recorded[run.run_id])
                    else:
                        pending.append(run)
                done_before += len(asked) - len(pending)
                if bar is not None:
                    bar.update(len(asked) - len(pending))
                if pending:
                    if running is None:
                        running = stack.enter_context(execute.backend(
                            _warm_runs(study), workers, scheduler, runner, batches,
                            len(trials) - trials.asked() + len(pending)))
                    by_id = {run.run_id: run for run in pending}
                    for batch in running.results(iter(pending), len(pending), **given):
                        for row in results.extend([row for _, row in batch]):
                            if on_row is not None:
                                on_row(row)
                        for _, row in batch:
                            told.setdefault(row['run_id'],
                                            execute.checked_row(by_id[row['run_id']], row))
                        if bar is not None:
                            bar.update(len(batch))
                    computed += len(pending)
                # Told only now, in trial order: what is asked next is the same on any
                # scheduler, in any order the batches returned.
                for searcher, trial, run in asked:
                    searcher.tell(trial, told[run.run_id])
        with execute.ResultsFile(path, names=study.metrics, runs=trials) as results:
            rows = execute.Rows(path, trials, results)
    finally:
        optuna.logging.set_verbosity(verbosity)
    parquet = None
    if columns.have_pyarrow():
        parquet = os.path.join(out, columns.PARQUET_FILE)
        output.add(columns.PARQUET_FILE)
        write_parquet(rows.table(study), trials, parquet)
    statuses = rows.statuses()
    outcome = execute.Outcome(planned=len(trials), done_before=done_before, computed=computed,
                              ok=statuses['ok'], failed=statuses['failed'], parquet=parquet)
    return outcome, trials, rows
