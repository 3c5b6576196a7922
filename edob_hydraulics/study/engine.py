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
The engine of studies and of the paper's matrix: items run in batches, on any scheduler.

An item is anything with a ``run_id`` (a study's Run, a matrix run); a runner is a
module-level function ``runner(item) -> result`` (pickled by reference). The engine sends
each worker a batch of items per task and yields ``(item, result)`` as each batch returns,
in the client: only the client sees results, so only the client writes them, and a batch
is the unit of loss.

Batch sizing (``Batches``): the first task of each worker holds one item; from then on the
cost per item that the workers measure (seconds inside the batch, a start-up excluded)
sizes every batch so that it takes about TASK_SECONDS (between MIN_TASK_SECONDS and
MAX_TASK_SECONDS), and no more than a share of what is left (1/(TAIL_SHARES x workers) on
the pool, 1/(TASKS_PER_THREAD x threads) on Dask), so that the last batches shrink and
every worker finishes at about the same time.

Schedulers, each a context manager whose ``results(items)`` yields, batch by batch, the
list of ``(item, result)`` of each batch that returns:

- ``Inline``: every item in this process, in order (``workers=0``, for debugging);
- ``LocalPool``: N spawned processes, supervised here: each has a pipe of its own and at
  most one batch, so a worker that dies (a crash, the OOM killer, a kill) loses only its
  batch. The pool starts another process, and the lost batch's items run again, each alone
  (one of them may be what killed the worker); an item that was in flight at MAX_ATTEMPTS
  deaths is given up (``failed``). ``concurrent.futures.ProcessPoolExecutor`` is not used:
  a dead worker breaks it whole, every batch in flight with it;
- ``DaskCluster``: a ``distributed`` cluster through its scheduler's address, the same
  batches as tasks. A worker that dies mid-batch loses only that batch, which the
  scheduler runs again elsewhere; a batch the scheduler gives up on (``KilledWorker``) is
  split as above. A scheduler that goes away ends the results with SchedulerLostError.

A runner that raises for an item gives ``failed(item, reason)`` for that item alone; the
other items of its batch keep their results.
"""

from __future__ import annotations

import collections
import itertools
import logging
import math
import multiprocessing
import multiprocessing.connection
import os
import signal
import time
from typing import Any, Callable, cast, Iterable, Iterator, Protocol, Sequence
import uuid

from edob_hydraulics.errors import EdobError
from edob_hydraulics.study.errors import SchedulerError, SchedulerLostError

TASK_SECONDS = 0.5        # [s] the aim of one task (a batch)
MIN_TASK_SECONDS = 0.2    # [s] batches are sized within these, once the cost is measured
MAX_TASK_SECONDS = 1.0
MAX_BATCH = 100_000       # items in one batch at most
# A batch of the pool is at most 1/(TAIL_SHARES x workers) of what is left: the last
# batches shrink, and the workers finish together.
TAIL_SHARES = 2
MAX_ATTEMPTS = 2          # worker deaths an item may be in flight at before it is given up
START_FAILURES = 3        # fresh workers in a row that die before a result: the pool stops
STOP_SECONDS = 5.0        # [s] a worker is given to exit before it is terminated
CONNECT_TIMEOUT = 10.0    # [s] to reach a Dask scheduler
TASKS_PER_THREAD = 2      # Dask: batches queued per worker thread, so that none waits
THREADS_PERIOD = 2.0      # [s] Dask: how often the client asks for the cluster's threads
MAX_REASON = 300          # [characters] of a reason

Runner = Callable[[Any], Any]               # runner(item) -> result
Failed = Callable[[Any, 'Failure'], Any]    # failed(item, Failure) -> result
Initializer = Callable[..., object]         # initializer(*initargs), in each worker
Results = list[tuple[Any, Any]]             # [(item, result), ...] of a batch


def _short(text: object) -> str:
    text = ' '.join(str(text).split())
    return text if len(text) <= MAX_REASON else text[:MAX_REASON] + '...'


def reason_of(error: BaseException) -> str:
    """Return ``error`` as a one-line reason: ``TypeName: message``."""
    return _short(f'{type(error).__name__}: {error}')


class Failure:
    """A runner that raised for one item: the reason, and the exception where it pickles."""

    def __init__(self, reason: str, error: BaseException | None = None) -> None:
        self.reason = reason
        self.error = error

    def __repr__(self) -> str:
        """Return the reason."""
        return f'Failure({self.reason!r})'


def run_batch(runner: Runner, items: Iterable[Any]) -> tuple[list[Any], float]:
    """
    Run ``runner`` on each of ``items`` in this process; return ``(results, seconds)``.

    A runner that raises gives a Failure for that item. ``seconds`` is the time the batch
    took here (the cost the sizing measures).
    """
    start = time.perf_counter()
    results: list[Any] = []
    for item in items:
        try:
            results.append(runner(item))
        except Exception as error:  # noqa: B902 - one item's failure is its own
            results.append(Failure(reason_of(error), error))
    return results, time.perf_counter() - start


class Batches:
    """
    The size of the next batch, from the cost per item measured so far.

    Parameters
    ----------
    target : float
        [s] the aim of a task.
    low, high : float
        [s] the measured sizing keeps a batch's expected time within these.

    """

    def __init__(self, target: float = TASK_SECONDS, low: float = MIN_TASK_SECONDS,
                 high: float = MAX_TASK_SECONDS) -> None:
        self.target, self.low, self.high = target, low, high
        self.cost: float | None = None      # [s] per item, a running mean weighted by items
        self._items: float = 0
        self._seconds = 0.0

    def measured(self, count: int, seconds: float) -> None:
        """Note that ``count`` items took ``seconds`` in a worker."""
        if count <= 0 or not math.isfinite(seconds) or seconds < 0.0:
            return
        # The recent batches count most: halve the weight of the past at each batch.
        self._items = self._items / 2 + count
        self._seconds = self._seconds / 2 + seconds
        self.cost = max(self._seconds / self._items, 1e-9)

    def size(self, left: int | None = None, workers: int = 1) -> int:
        """
        Return the items of the next batch.

        ``left``: the items still to hand out (None: unknown); no batch is larger than
        their even share over ``workers``.
        """
        if self.cost is None:
            return 1
        aimed = self.target / self.cost
        aimed = min(max(aimed, self.low / self.cost), self.high / self.cost)
        size = max(1, min(MAX_BATCH, int(aimed)))
        if left is not None:
            size = min(size, max(1, math.ceil(left / max(1, workers))))
        return size


class _Feed:
    """The items to hand out: the planned ones in order, items to run again first, alone."""

    def __init__(self, items: Iterable[Any], total: int | None = None) -> None:
        self._items = iter(items)
        self.retries: collections.deque[Any] = collections.deque()
        self.left = total          # planned items not handed out yet (None: unknown)
        self.attempts: collections.Counter[str] = collections.Counter()
        self.unsent: collections.deque[list[Any]] = collections.deque()   # never sent

    def take(self, size: int) -> list[Any]:
        """Return the next batch (empty: none left): a retried item alone, else ``size``."""
        if self.unsent:
            return self.unsent.popleft()
        if self.retries:
            return [self.retries.popleft()]
        batch = list(itertools.islice(self._items, size))
        if self.left is not None:
            self.left = max(0, self.left - len(batch))
        return batch

    def lost(self, batch: Sequence[Any], failed: Failed) -> Results:
        """
        Note ``batch`` lost with a worker; return the ``(item, result)`` given up.

        Every item of it counts an attempt; one at MAX_ATTEMPTS is given up, the others
        run again, one per batch.
        """
        given_up: Results = []
        for item in batch:
            self.attempts[item.run_id] += 1
            if self.attempts[item.run_id] >= MAX_ATTEMPTS:
                given_up.append((item, failed(item, Failure(
                    'a worker process died while this run was in flight, '
                    f'{MAX_ATTEMPTS} times'))))
            else:
                self.retries.append(item)
        return given_up


def _results(batch: Sequence[Any], outcome: Sequence[Any], failed: Failed) -> Results:
    """Return ``(item, result)`` of a returned batch; a Failure goes through ``failed``."""
    return [(item, failed(item, result) if isinstance(result, Failure) else result)
            for item, result in zip(batch, outcome)]


class Inline:
    """Every item in this process, in order."""

    def __init__(self, runner: Runner | None, failed: Failed | None) -> None:
        self.runner, self.failed = runner, failed
        self.workers = 1

    def __enter__(self) -> Inline:
        """Return the scheduler."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Nothing to stop."""

    def results(self, items: Iterable[Any], total: int | None = None,
                runner: Runner | None = None, failed: Failed | None = None,
                batches: Batches | None = None) -> Iterator[Results]:
        """Yield ``[(item, result)]`` of each item, one by one (``runner``: another)."""
        # Given here or to the scheduler.
        runner = cast(Runner, runner or self.runner)
        failed = cast(Failed, failed or self.failed)
        for item in items:
            outcome, _ = run_batch(runner, [item])
            yield _results([item], outcome, failed)


def _worker_main(connection: multiprocessing.connection.Connection,
                 initializer: Initializer | None, initargs: Sequence[Any]) -> None:
    """Run batches from ``connection`` until told to stop (None) or the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the client's to handle
    if initializer is not None:
        initializer(*initargs)
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        number, runner, items = message
        results, seconds = run_batch(runner, items)
        try:
            connection.send((number, results, seconds))
        except Exception as error:  # noqa: B902 - e.g. a result that does not pickle
            reason = reason_of(error)
            connection.send((number, [Failure(reason)] * len(items), seconds))


class _Worker:
    """One supervised worker process and its pipe."""

    def __init__(self, context: multiprocessing.context.SpawnContext,
                 initializer: Initializer | None, initargs: Sequence[Any]) -> None:
        self.connection, theirs = context.Pipe(duplex=True)
        self.process = context.Process(target=_worker_main, daemon=True,
                                       args=(theirs, initializer, initargs))
        self.process.start()
        theirs.close()
        self.batch: tuple[int, list[Any]] | None = None      # (number, items) in flight
        self.returned = 0      # batches it returned

    def send(self, number: int, runner: Runner, items: list[Any]) -> bool:
        """Send a batch; return False if the worker is gone (nothing was sent)."""
        try:
            self.connection.send((number, runner, items))
        except (OSError, ValueError):
            return False
        self.batch = (number, items)
        return True

    def stop(self) -> None:
        try:
            self.connection.send(None)
        except (OSError, ValueError):
            pass

    def close(self, deadline: float) -> None:
        self.process.join(max(0.0, deadline - time.monotonic()))
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(1.0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.connection.close()


class WorkersDying(EdobError, RuntimeError):
    """Fresh worker processes die before they return anything: the pool stops."""


class LocalPool:
    """
    A supervised pool of ``workers`` spawned processes (see the module's docstring).

    ``initializer(*initargs)`` runs in each worker before its first batch (the study
    compiles its control loops there).
    """

    def __init__(self, workers: int, runner: Runner | None, failed: Failed | None,
                 initializer: Initializer | None = None, initargs: Iterable[Any] = (),
                 batches: Batches | None = None) -> None:
        self.workers = max(1, int(workers))
        self.runner, self.failed = runner, failed
        self.initializer, self.initargs = initializer, tuple(initargs)
        self.batches = batches or Batches()
        self.context = multiprocessing.get_context('spawn')
        self.pool: list[_Worker] = []
        self.deaths = 0         # workers that died (replaced)
        self._start_failures = 0
        self._sent = False

    def _spawn(self) -> _Worker:
        return _Worker(self.context, self.initializer, self.initargs)

    def __enter__(self) -> LocalPool:
        """Start the workers."""
        self.pool = [self._spawn() for _ in range(self.workers)]
        return self

    def __exit__(self, *exc: object) -> None:
        """Stop the workers: ask, then terminate what has not exited within STOP_SECONDS."""
        # Interrupted, or never given a batch (a study found finished): no need to wait.
        interrupted = (exc and exc[0] is not None) or not self._sent
        for worker in self.pool:
            if interrupted:
                worker.process.terminate()
            else:
                worker.stop()
        deadline = time.monotonic() + STOP_SECONDS
        for worker in self.pool:
            worker.close(deadline)
        self.pool = []

    def _replace(self, worker: _Worker) -> list[Any]:
        """Replace the dead ``worker``; return its lost batch's items."""
        self.deaths += 1
        if worker.returned == 0:
            self._start_failures += 1
        else:
            self._start_failures = 0
        lost = worker.batch[1] if worker.batch else []
        worker.close(time.monotonic())
        index = self.pool.index(worker)
        if self._start_failures >= START_FAILURES:
            self.pool.pop(index)
            raise WorkersDying(f'{START_FAILURES} worker processes in a row died before they '
                               f'returned a batch (exit code {worker.process.exitcode})')
        self.pool[index] = self._spawn()
        return lost

    def results(self, items: Iterable[Any], total: int | None = None,
                runner: Runner | None = None, failed: Failed | None = None,
                batches: Batches | None = None) -> Iterator[Results]:
        """
        Yield ``[(item, result), ...]`` per batch of ``items`` (``total``: how many).

        ``runner`` and ``failed`` replace the pool's for these items (the same workers
        run several kinds of items, one call after another), sized by ``batches`` (default:
        the pool's, or new ones for another runner).
        """
        sizing = batches or (self.batches if runner is None else Batches())
        # Given here or to the scheduler.
        runner = cast(Runner, runner or self.runner)
        failed = cast(Failed, failed or self.failed)
        feed = _Feed(items, total)
        number = itertools.count()
        self._sent = True
        while True:
            for worker in list(self.pool):
                if worker.batch is None:
                    batch = feed.take(sizing.size(feed.left, TAIL_SHARES * self.workers))
                    if batch and not worker.send(next(number), runner, batch):
                        feed.unsent.append(batch)   # it never ran: no attempt counted
                        self._replace(worker)
            busy = [worker for worker in self.pool if worker.batch is not None]
            if not busy:
                return
            waited: dict[Any, _Worker] = {}   # {its connection or process sentinel: worker}
            for worker in busy:
                waited[worker.connection] = worker
                waited[worker.process.sentinel] = worker
            ready = multiprocessing.connection.wait(list(waited))
            for worker in dict.fromkeys(waited[handle] for handle in ready):
                message: Any = None
                try:
                    if worker.connection.poll():
                        message = worker.connection.recv()
                except (EOFError, OSError):
                    message = None
                if message is not None:
                    _, outcome, seconds = message
                    batch = cast('tuple[int, list[Any]]', worker.batch)[1]   # it was busy
                    worker.batch = None
                    worker.returned += 1
                    self._start_failures = 0
                    sizing.measured(len(batch), seconds)
                    # The next batch goes out before these rows are written: no worker idles.
                    following = feed.take(sizing.size(feed.left, TAIL_SHARES * self.workers))
                    if following and not worker.send(next(number), runner, following):
                        feed.unsent.append(following)
                    yield _results(batch, outcome, failed)
                elif not worker.process.is_alive() or worker.process.exitcode is not None:
                    given_up = feed.lost(self._replace(worker), failed)
                    if given_up:
                        yield given_up


class _Quiet:
    """Silence the loggers ``prefix`` and below (each may have a level of its own)."""

    def __init__(self, prefix: str) -> None:
        names = [name for name in list(logging.root.manager.loggerDict)
                 if name == prefix or name.startswith(prefix + '.')]
        self._levels: dict[str, int] = {}
        for name in [prefix] + names:
            logger = logging.getLogger(name)
            self._levels.setdefault(name, logger.level)
            logger.setLevel(logging.CRITICAL + 1)

    def restore(self) -> None:
        """Give every logger its level back."""
        for name, level in self._levels.items():
            logging.getLogger(name).setLevel(level)


def _dask_connect(address: str) -> Any:
    try:
        from distributed import Client
    except ImportError:
        raise SchedulerError('--scheduler needs dask and distributed: '
                             'pip install .[cluster]') from None
    try:
        return Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as error:
        raise SchedulerError(f'--scheduler {address}: cannot connect: '
                             f'{_short(error)}') from None


def _scheduler_gone(client: Any) -> bool:
    """Return whether the client has lost its scheduler."""
    return client.status in ('closed', 'closing', 'connecting', 'failed')


class DaskCluster:
    """
    A Dask distributed cluster through its scheduler's address (see the module's docstring).

    ``initializer(*initargs)`` runs once on every worker there at the start
    (``Client.run``); a worker that joins later runs it with its first batch.
    """

    def __init__(self, address: str, runner: Runner | None, failed: Failed | None,
                 initializer: Initializer | None = None, initargs: Iterable[Any] = (),
                 batches: Batches | None = None) -> None:
        self.address = address
        self.runner, self.failed = runner, failed
        self.initializer, self.initargs = initializer, tuple(initargs)
        self.batches = batches or Batches()
        self.client: Any = None
        self._quiet: _Quiet | None = None
        self.workers = 1
        self._asked = -math.inf
        self.killed = 0          # batches the scheduler gave up on (KilledWorker)

    def __enter__(self) -> DaskCluster:
        """Connect and warm the workers up."""
        # distributed logs a lost scheduler (its reconnection, tracebacks) on stderr; the
        # study says it in one line (SchedulerLostError).
        try:
            import distributed  # noqa: F401 - configures its loggers, which _Quiet then silences
        except ImportError:
            raise SchedulerError('--scheduler needs dask and distributed: '
                                 'pip install .[cluster]') from None
        self._quiet = _Quiet('distributed')
        try:
            self.client = _dask_connect(self.address)
        except BaseException:
            self._quiet.restore()
            raise
        try:
            if self.initializer is not None:
                self.client.run(self.initializer, *self.initargs)
        except BaseException:
            self.client.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the connection (the cluster goes on)."""
        try:
            self.client.close(timeout=STOP_SECONDS)
        except Exception:  # noqa: B902 - a scheduler already gone: nothing to close
            pass
        finally:
            cast(_Quiet, self._quiet).restore()   # set by __enter__

    def _threads(self) -> int:
        """Return the worker threads of the cluster, asked at most once per THREADS_PERIOD."""
        now = time.monotonic()
        if now - self._asked >= THREADS_PERIOD:
            self._asked = now
            try:
                self.workers = max(1, sum(self.client.nthreads().values()))
            except Exception:  # noqa: B902 - asked of a scheduler that is going away
                pass
        return self.workers

    def results(self, items: Iterable[Any], total: int | None = None,
                runner: Runner | None = None, failed: Failed | None = None,
                batches: Batches | None = None) -> Iterator[Results]:
        """Yield ``[(item, result), ...]`` per batch of ``items``, as each returns (as above)."""
        from distributed import as_completed
        sizing = batches or (self.batches if runner is None else Batches())
        # Given here or to the scheduler.
        runner = cast(Runner, runner or self.runner)
        failed = cast(Failed, failed or self.failed)
        feed = _Feed(items, total)
        prefix = f'edob-batch-{uuid.uuid4().hex[:12]}'
        number = itertools.count()
        pending: dict[Any, tuple[Any, list[Any]]] = {}   # {key: (future, batch)}
        completed = as_completed(loop=self.client.loop)

        def submit() -> bool:
            # Up to TASKS_PER_THREAD batches per thread: the share of what is left is theirs.
            batch = feed.take(sizing.size(feed.left, TASKS_PER_THREAD * self._threads()))
            if not batch:
                return False
            future = self.client.submit(_dask_batch, runner, batch, self.initializer,
                                        self.initargs, key=f'{prefix}-{next(number)}',
                                        pure=False, retries=0)
            pending[future.key] = (future, batch)
            completed.add(future)
            return True

        try:
            while len(pending) < TASKS_PER_THREAD * self._threads() and submit():
                pass
            while pending:
                future = self._next(completed)
                _, batch = pending.pop(future.key)
                try:
                    outcome, seconds = future.result()
                except Exception as error:  # noqa: B902 - KilledWorker, a lost scheduler
                    future.release()
                    if _scheduler_gone(self.client):
                        raise SchedulerLostError(self._lost_message()) from None
                    if type(error).__name__ == 'KilledWorker':
                        self.killed += 1
                        given_up = feed.lost(batch, failed)
                        if given_up:
                            yield given_up
                    else:
                        reason = Failure(reason_of(error))
                        yield [(item, failed(item, reason)) for item in batch]
                else:
                    future.release()
                    sizing.measured(len(batch), seconds)
                    submit()
                    yield _results(batch, outcome, failed)
                while len(pending) < TASKS_PER_THREAD * self._threads() and submit():
                    pass
        finally:
            if pending and not _scheduler_gone(self.client):
                try:
                    self.client.cancel([future for future, _ in pending.values()])
                except Exception:  # noqa: B902 - the scheduler went away meanwhile
                    pass

    def _next(self, completed: Any) -> Any:
        """Return the next finished future; raise SchedulerLostError if the scheduler left."""
        while True:
            try:
                return next(completed)
            except StopIteration:
                raise SchedulerLostError(self._lost_message()) from None
            except Exception:  # noqa: B902 - the connection broke
                if _scheduler_gone(self.client):
                    raise SchedulerLostError(self._lost_message()) from None
                raise

    def _lost_message(self) -> str:
        return (f'--scheduler {self.address}: the scheduler went away; the rows of the '
                'batches that returned are kept, and the same command resumes the study')


class Scheduler(Protocol):
    """What ``scheduler`` returns: Inline, LocalPool or DaskCluster (for type checking)."""

    def __enter__(self) -> Scheduler:
        """Start the scheduler; return it."""

    def __exit__(self, *exc: object) -> None:
        """Stop the scheduler."""

    def results(self, items: Iterable[Any], total: int | None = None,
                runner: Runner | None = None, failed: Failed | None = None,
                batches: Batches | None = None) -> Iterator[Results]:
        """Yield ``[(item, result), ...]`` per batch of ``items``, as each returns."""


_DASK_STARTED: set[tuple[int, Initializer | None]] = set()


def _dask_batch(runner: Runner, items: Sequence[Any], initializer: Initializer | None,
                initargs: Sequence[Any]) -> tuple[list[Any], float]:
    """Run a batch on a Dask worker; run ``initializer`` first in a worker that has not."""
    key = (os.getpid(), initializer)
    if initializer is not None and key not in _DASK_STARTED:
        initializer(*initargs)
        _DASK_STARTED.add(key)
    return run_batch(runner, items)


def scheduler(workers: int | None = None, address: str | None = None,
              runner: Runner | None = None, failed: Failed | None = None,
              initializer: Initializer | None = None, initargs: Iterable[Any] = (),
              batches: Batches | None = None) -> Scheduler:
    """
    Return the scheduler that runs items: a Dask cluster, inline, or the local pool.

    ``address``: a Dask scheduler; else ``workers`` local processes (default
    os.cpu_count(); 0: inline).
    """
    if address:
        return DaskCluster(address, runner, failed, initializer, initargs, batches)
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers == 0:
        return Inline(runner, failed)
    return LocalPool(workers, runner, failed, initializer, initargs, batches)
