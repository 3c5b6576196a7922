"""
Executing a study: each run, on a local process pool or a Dask cluster, recorded as it ends.

``run_one`` simulates one run and returns its row: the run's id, controller, varied
parameters and Monte Carlo sample, ``status`` (``ok`` or ``failed``), the collected metrics
(None where not finite) and, for a failed run, the reason (an exception, or a metric that is
not finite or beyond what a run can produce: ``metric_problems``). It never raises for a bad
run: the study goes on.

``run_study`` appends each row to ``runs.jsonl`` (JSON lines) as its run finishes, flushing
every line and calling fsync at least every FSYNC_PERIOD: a kill loses at most the line
being written, a power cut about the last second. On a new start in the same directory the
rows already there (ok or failed) are skipped, so an interrupted study resumes where it
stopped and a finished run is never computed again; a torn last line is dropped. A row read
back is checked as ``run_one`` checks a run: an ok row whose metric is not finite, or beyond
what a run can produce, counts as failed with the reason (the file is not rewritten).

The output directory is the sweep's own: ``.edob-sweep.json`` (``MANIFEST_FILE``) names
the tool, the study's content hash (``study_sha256``) and every file the sweep and its
report write there, each before it is written. A sweep writes only into a new or empty
directory, or into one whose manifest is its own, of the same study, holding nothing the
manifest does not name (``check_output``); anything else is a DirectoryError, and nothing
is written. The results file is only ever appended to, but for a torn last line of its own.

Schedulers:

- ``workers=N`` (default os.cpu_count()): a ProcessPoolExecutor of N spawned processes, each
  compiling the study's control loops once at start (``warm_up``). A worker that dies is
  replaced; a run in flight at two such deaths is recorded as failed;
- ``workers=0``: every run in this process, one after the other (for debugging);
- ``scheduler='tcp://HOST:PORT'``: a Dask distributed cluster (``distributed.Client``); its
  workers need this package installed at the same version.

The plan, and so every row, is the same on any scheduler: only the order of the lines
differs.
"""

import collections
import concurrent.futures
import dataclasses
import functools
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import signal
import stat
import sys
import time

from edob_hydraulics.core import config, metrics, simulation
from edob_hydraulics.study import plan
from edob_hydraulics.study.errors import DirectoryError, SchedulerError

RESULTS_FILE = 'runs.jsonl'
STUDY_FILE = 'study.json'
FINISHED = ('ok', 'failed')
FSYNC_PERIOD = 1.0        # [s] at most between two fsync calls of the results file
RUNS_PER_WORKER = 4       # runs submitted ahead per worker: keeps workers busy, stops fast
MAX_ATTEMPTS = 2          # worker deaths a run may be in flight at before it counts as failed
MAX_REASON = 300          # [characters] of a failure's reason
CONNECT_TIMEOUT = 10.0    # [s] to reach a Dask scheduler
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


def metric_range(name):
    """Return ``(low, high)``: the values a run can produce for the metric ``name``."""
    if name.endswith('_fraction'):
        return 0.0, 1.0
    if 'abs' in name or 'rms' in name:
        return 0.0, METRIC_BOUND
    return -METRIC_BOUND, METRIC_BOUND


def metric_problems(collected, names):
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


def _as_float(value):
    """Return ``value`` as a float: an integer too large for one (JSON allows it) is inf."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def _first_problem(problems):
    more = f' (and {len(problems) - 1} more)' if len(problems) > 1 else ''
    return problems[0] + more


@functools.lru_cache(maxsize=16)
def _base_values(params_file, overrides):
    return config.load_parameters(params_file, dict(overrides))


def run_parameters(run):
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


def result_row(run, status, collected=None, reason=None):
    """Return the row of ``run`` as written to the results file."""
    return {'run_id': run.run_id, 'index': run.index, 'controller': run.controller,
            'parameters': {name: list(value) if isinstance(value, tuple) else value
                           for name, value in run.parameters},
            'sample': run.sample, 'status': status, 'metrics': collected or {},
            'reason': reason}


def _short(text):
    text = ' '.join(text.split())
    return text if len(text) <= MAX_REASON else text[:MAX_REASON] + '...'


def _reason(error):
    return _short(f'{type(error).__name__}: {error}')


def run_one(run):
    """
    Simulate ``run`` and return its row (status ``ok`` or ``failed``, never an exception).

    A run fails when its parameters are invalid together, the simulation raises, a
    collected metric is not finite or beyond what a run can produce (``metric_problems``),
    or the tracking error, valve command or pressures are not finite.
    """
    try:
        values = run_parameters(run)
        summary = metrics.summary(simulation.simulate(values, run.controller, run.duration))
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


def warm_up(runs):
    """Compile the control loop of each run's controller in this process (a 1-sample run)."""
    for run in runs:
        try:
            values = run_parameters(run)
            simulation.simulate(values, run.controller, values['sample_time'])
        except Exception:  # noqa: B902 - the run itself will say what is wrong
            pass


def _pool_worker_start(runs):
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    warm_up(runs)


def _failed_future(run, error):
    return result_row(run, 'failed', reason=_reason(error))


def checked_row(run, row):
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


class ResultsFile:
    """
    The rows of a study, one JSON line per run, appended as runs finish.

    Opening it reads the rows already there. A last line without its newline is ended with
    one, so that the next row starts on a line of its own: the file is only appended to.
    With ``drop_torn`` (the file is the sweep's own, so that line is its own row torn by a
    kill during a write) that line is cut off instead.
    """

    def __init__(self, path, drop_torn=False):
        self.path = path
        self.rows, whole = read_rows(path)
        self._stream = open(path, 'ab')
        if self._stream.tell() > whole:
            if drop_torn:
                self._stream.truncate(whole)
                self._stream.seek(whole)
            else:
                self._stream.write(b'\n')
                self._stream.flush()
        self._synced = time.monotonic()

    def finished(self):
        """Return the ids of the runs recorded as ok or failed."""
        return {row['run_id'] for row in self.rows if row.get('status') in FINISHED}

    def append(self, row):
        """Write ``row`` as one line; flush it, fsync at least every FSYNC_PERIOD."""
        self._stream.write(json.dumps(row, allow_nan=False).encode() + b'\n')
        self._stream.flush()
        self.rows.append(row)
        if time.monotonic() - self._synced >= FSYNC_PERIOD:
            self.sync()

    def sync(self):
        """Make what was written durable."""
        os.fsync(self._stream.fileno())
        self._synced = time.monotonic()

    def close(self):
        """Sync and close the file."""
        if not self._stream.closed:
            self.sync()
            self._stream.close()

    def __enter__(self):
        """Return the file."""
        return self

    def __exit__(self, *exc):
        """Close the file."""
        self.close()


def read_rows(path):
    """
    Return ``(rows, whole)``: the rows of a results file and the bytes of its whole lines.

    A missing file has no rows. A last line without its newline (torn by a kill) and any
    line that is not a JSON object with a run_id are left out.
    """
    try:
        with open(path, 'rb') as stream:
            data = stream.read()
    except FileNotFoundError:
        return [], 0
    lines = data.split(b'\n')
    rows = []
    for line in lines[:-1]:
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and isinstance(row.get('run_id'), str):
            rows.append(row)
    return rows, len(data) - len(lines[-1])


def latest_rows(rows):
    """Return ``{run_id: row}``, the last finished row of each run."""
    return {row['run_id']: row for row in rows if row.get('status') in FINISHED}


class _Inline:
    """Every run in this process, in order."""

    def __init__(self, runner):
        self.runner = runner

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        pass

    def results(self, runs):
        for run in runs:
            yield self.runner(run)


class _Pool:
    """A local pool of spawned worker processes."""

    def __init__(self, workers, runner, warm):
        self.workers, self.runner, self.warm = workers, runner, warm
        self.pool = None

    def _start(self):
        self.pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=self.workers, mp_context=multiprocessing.get_context('spawn'),
            initializer=_pool_worker_start, initargs=(self.warm,))

    def __enter__(self):
        self._start()
        return self

    def __exit__(self, *exc):
        self.pool.shutdown(wait=True, cancel_futures=True)

    def results(self, runs):
        queue = iter(runs)
        in_flight = {}
        attempts = collections.Counter()

        def submit(run):
            in_flight[self.pool.submit(self.runner, run)] = run

        for run in itertools.islice(queue, self.workers * RUNS_PER_WORKER):
            submit(run)
        while in_flight:
            done, _ = concurrent.futures.wait(in_flight,
                                              return_when=concurrent.futures.FIRST_COMPLETED)
            lost = []
            for future in done:
                run = in_flight.pop(future)
                try:
                    row = future.result()
                except concurrent.futures.process.BrokenProcessPool:
                    lost.append(run)
                    continue
                except Exception as error:  # noqa: B902 - e.g. a row that cannot be pickled
                    row = _failed_future(run, error)
                yield row
                following = next(queue, None)
                if following is not None:
                    submit(following)
            if lost:
                # Every run in flight is lost with the pool: start a new one, submit them again.
                lost += list(in_flight.values())
                in_flight.clear()
                self.pool.shutdown(wait=True, cancel_futures=True)
                self._start()
                for run in lost:
                    attempts[run.run_id] += 1
                    if attempts[run.run_id] >= MAX_ATTEMPTS:
                        yield result_row(run, 'failed', reason='a worker process died while '
                                         f'this run was in flight, {MAX_ATTEMPTS} times')
                    else:
                        submit(run)
                while len(in_flight) < self.workers * RUNS_PER_WORKER:
                    following = next(queue, None)
                    if following is None:
                        break
                    submit(following)


class _Dask:
    """A Dask distributed cluster, through its scheduler's address."""

    def __init__(self, address, runner, warm):
        self.address, self.runner, self.warm = address, runner, warm
        self.client = None

    def __enter__(self):
        try:
            from distributed import Client
        except ImportError:
            raise SchedulerError('--scheduler needs the distributed package '
                                 '(pip install distributed)') from None
        try:
            self.client = Client(self.address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as error:
            raise SchedulerError(f'--scheduler {self.address}: cannot connect: '
                                 f'{" ".join(str(error).split())[:MAX_REASON]}') from None
        try:
            self.client.run(warm_up, self.warm)
        except BaseException:
            self.client.close()
            raise
        return self

    def __exit__(self, *exc):
        self.client.close()

    def results(self, runs):
        from distributed import as_completed
        queue = iter(runs)
        threads = max(1, sum(self.client.nthreads().values()))
        pending = {}

        def submit(run):
            future = self.client.submit(self.runner, run, key=f'edob-study-run-{run.run_id}',
                                        pure=False)
            pending[future.key] = (future, run)
            return future

        completed = as_completed([submit(run) for run in
                                  itertools.islice(queue, threads * RUNS_PER_WORKER)],
                                 loop=self.client.loop)
        try:
            for future in completed:
                _, run = pending.pop(future.key)
                try:
                    row = future.result()
                except Exception as error:  # noqa: B902 - e.g. KilledWorker: recorded
                    row = _failed_future(run, error)
                future.release()
                yield row
                following = next(queue, None)
                if following is not None:
                    completed.add(submit(following))
        finally:
            if pending:
                self.client.cancel([future for future, _ in pending.values()])


@dataclasses.dataclass
class Outcome:
    """What ``run_study`` did: runs planned, found done, computed now, and ok and failed."""

    planned: int
    done_before: int
    computed: int
    ok: int
    failed: int


def _progress(total, initial, enabled):
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, unit='run', dynamic_ncols=True, smoothing=0.05,
                file=sys.stderr)


def study_sha256(study):
    """Return the hash of the study's content: as loaded and normalised, not where from."""
    body = study.to_json()
    for key in _STUDY_PATHS:
        body.pop(key, None)
    text = json.dumps(body, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def _shown(name):
    return repr(name if len(name) <= _SHOWN_NAME else name[:_SHOWN_NAME] + '...')


def _listed(entry):
    """Return whether ``entry`` of a manifest is a plain relative path below its directory."""
    return (isinstance(entry, str) and bool(entry) and not os.path.isabs(entry)
            and os.path.normpath(entry) == entry and os.pardir not in entry.split(os.sep)
            and entry != MANIFEST_FILE)


def _read_manifest(out):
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


def _stray(out, files):
    """
    Return the first entry below ``out`` that is not one of ``files`` (None: none).

    A file of ``files`` is a regular file; a directory one of ``files`` or holding one.
    """
    parents = set()
    for entry in files:
        head = os.path.dirname(entry)
        while head:
            parents.add(head)
            head = os.path.dirname(head)
    ours = set(files) | {MANIFEST_FILE, MANIFEST_FILE + TEMPORARY_SUFFIX,
                         STUDY_FILE + TEMPORARY_SUFFIX}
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


def check_output(study, out):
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

    def __init__(self, study, out):
        self.out = out
        self.digest = study_sha256(study)
        files = check_output(study, out)
        self.files = set() if files is None else files
        try:
            os.makedirs(out, exist_ok=True)
        except OSError as error:
            raise DirectoryError(f'{out}: cannot create the directory: '
                                 f'{error.strerror}') from None
        self._written = files is not None

    def add(self, *names):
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


def write_study_file(study, runs, out):
    """Write ``study.json``: the validated study and the number of runs of its plan."""
    body = dict(study.to_json(), planned_runs=len(runs))
    path = os.path.join(out, STUDY_FILE)
    temporary = path + TEMPORARY_SUFFIX
    with open(temporary, 'w', encoding='utf-8') as stream:
        json.dump(body, stream, indent=2, allow_nan=False)
        stream.write('\n')
    os.replace(temporary, path)


def backend(runs, workers=None, scheduler=None, runner=run_one):
    """Return the context manager that runs ``runs`` (its ``results`` yields their rows)."""
    warm = list({run.controller: run for run in runs}.values())
    if scheduler:
        return _Dask(scheduler, runner, warm)
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers == 0:
        return _Inline(runner)
    return _Pool(max(1, min(workers, len(runs))), runner, warm)


def run_study(study, out, workers=None, scheduler=None, progress=None, runner=run_one,
              on_row=None):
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
    runner : callable
        ``runner(run) -> row`` (default ``run_one``); a module-level function, for pickling.
    on_row : callable, optional
        Called with each row once it is written (the benchmark times them).

    Returns
    -------
    tuple
        ``(Outcome, runs, rows)``: the counts, the plan, and ``{run_id: row}`` of every run
        of the plan that is recorded (``checked_row``).

    Raises
    ------
    DirectoryError
        ``out`` is not for this sweep (``check_output``); nothing is written.

    """
    runs = plan.plan_runs(study)
    output = Output(study, out)
    output.add(STUDY_FILE, RESULTS_FILE)
    write_study_file(study, runs, out)
    with ResultsFile(os.path.join(out, RESULTS_FILE), drop_torn=True) as results:
        finished = results.finished()
        pending = [run for run in runs if run.run_id not in finished]
        bar = _progress(len(runs), len(runs) - len(pending), progress)
        try:
            if pending:
                with backend(pending, workers, scheduler, runner) as running:
                    for row in running.results(pending):
                        results.append(row)
                        if on_row is not None:
                            on_row(row)
                        if bar is not None:
                            bar.update(1)
        finally:
            if bar is not None:
                bar.close()
        planned = {run.run_id: run for run in runs}
        rows = {run_id: checked_row(planned[run_id], row)
                for run_id, row in latest_rows(results.rows).items() if run_id in planned}
    statuses = collections.Counter(row['status'] for row in rows.values())
    outcome = Outcome(planned=len(runs), done_before=len(runs) - len(pending),
                      computed=len(pending), ok=statuses['ok'], failed=statuses['failed'])
    return outcome, runs, rows
