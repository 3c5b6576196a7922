"""
The outputs of an evaluation, written into an ``--out`` directory all or nothing.

One bag: ``metrics.json`` and the PNG figures (``samples.csv`` with csv). Several bags: the
same in ``<bag name>/`` for each, plus ``comparison.json``, ``REPORT.md`` and the overlaid
error plots.

Everything is written to a temporary directory beside ``--out`` and moved into place only
when complete, so a failure or an interrupt leaves no half-written report and no temporary
directory. With ``force`` a non-empty ``--out`` is written into: entries of the same name
are replaced, the reports (json, md) last.
"""

import dataclasses
import json
import os
import re
import shutil
import tempfile

from edob_hydraulics import plotting
from edob_hydraulics.bag.reader import read_bag, STORAGE_SUFFIXES
from edob_hydraulics.core import rundata
from edob_hydraulics.evaluation import report
from edob_hydraulics.evaluation.evaluate import comparison, evaluate

PARTIAL_PREFIX = '.edob-evaluate-partial-'
METRICS = 'metrics.json'
SAMPLES = 'samples.csv'
COMPARISON = 'comparison.json'
REPORT = 'REPORT.md'
COMPARISON_ERRORS = 'comparison_errors.png'
COMPARISON_CYCLES = 'comparison_cycles.png'
REPORTS = ('.json', '.md')
_SAFE_NAME = re.compile(r'[^A-Za-z0-9._-]+')


class OutputError(Exception):
    """The output directory cannot be used; the message is one line."""


class StagedOutput:
    """
    A temporary directory beside ``out`` that replaces it (or goes into it) when complete.

    Use as a context manager: leaving the block normally installs the outputs, an exception
    (KeyboardInterrupt included) removes them.

    Parameters
    ----------
    out : str
        The output directory; created, and it must be empty unless ``force``.
    force : bool
        Write into a non-empty ``out``.

    Raises
    ------
    OutputError
        ``out`` is a file, is not empty without ``force``, or its parent cannot be written.

    """

    def __init__(self, out, force=False):
        self.name = out
        self.out = os.path.abspath(out)
        if os.path.exists(self.out) and not os.path.isdir(self.out):
            raise OutputError(f'--out {out}: exists and is not a directory')
        if os.path.isdir(self.out) and os.listdir(self.out) and not force:
            raise OutputError(f'--out {out}: directory is not empty (use --force to write '
                              'into it)')
        self.staging = None

    def __enter__(self):
        """Create the staging directory; return self."""
        parent = os.path.dirname(self.out)
        try:
            os.makedirs(parent, exist_ok=True)
            self.staging = tempfile.mkdtemp(prefix=PARTIAL_PREFIX, dir=parent)
        except OSError as error:
            raise OutputError(f'--out {self.name}: {error.strerror}') from None
        return self

    def __exit__(self, kind, error, traceback):
        """Install the outputs, or remove them when the block raised."""
        if kind is None:
            try:
                self._install()
            except BaseException:
                shutil.rmtree(self.staging, ignore_errors=True)
                raise
        else:
            shutil.rmtree(self.staging, ignore_errors=True)
        return False

    def _install(self):
        if not os.path.exists(self.out):
            os.rename(self.staging, self.out)
            return
        if not os.listdir(self.out):
            os.rmdir(self.out)
            os.rename(self.staging, self.out)
            return
        entries = sorted(os.listdir(self.staging), key=lambda name: name.endswith(REPORTS))
        for name in entries:
            target = os.path.join(self.out, name)
            if os.path.isdir(target) and not os.path.islink(target):
                shutil.rmtree(target)
            os.replace(os.path.join(self.staging, name), target)
        os.rmdir(self.staging)


def directory_names(bags):
    """Return a distinct, file-name-safe directory name per bag."""
    names = []
    for bag in bags:
        base = os.path.basename(os.path.normpath(os.fspath(bag)))
        for suffix in STORAGE_SUFFIXES:
            if base.endswith(suffix):
                base = base[:-len(suffix)]
        base = _SAFE_NAME.sub('_', base).strip('.') or 'bag'
        name, count = base, 1
        while name in names:
            count += 1
            name = f'{base}-{count}'
        names.append(name)
    return names


def write_json(path, content):
    """Write JSON-ready ``content`` to ``path`` (indented, no NaN)."""
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(content, stream, indent=2, allow_nan=False)
        stream.write('\n')


def write_run(result, directory, csv=False):
    """
    Write the figures, ``samples.csv`` (with ``csv``) and, last, metrics.json of one bag.

    ``result`` is an evaluate.Evaluation; its metrics get the list of ``figures``. Returns
    the names written.
    """
    os.makedirs(directory, exist_ok=True)
    written = plotting.run_figures(result.run, directory)
    result.metrics['figures'] = list(written)
    if csv:
        with open(os.path.join(directory, SAMPLES), 'w', encoding='utf-8') as stream:
            rundata.write_csv(result.run, stream)
        written.append(SAMPLES)
    write_json(os.path.join(directory, METRICS), result.metrics)
    return written + [METRICS]


def error_only(run):
    """Return a RunData of ``run``'s tracking error alone (what the comparison keeps)."""
    return rundata.RunData(time=run.time, signals={'tracking_error': run.error}, info=run.info,
                           units={'tracking_error': run.unit('tracking_error')})


def _legend_label(run, taken):
    """Return the run's label, with its scenario or primes where another run has it."""
    label = run.info.label
    if label in taken and run.info.scenario:
        label = f'{label} ({run.info.scenario})'
    while label in taken:
        label += "'"
    return label


def write_comparison(runs, bag_metrics, names, directory):
    """
    Write the overlays, comparison.json and REPORT.md of several bags; return the names.

    Parameters
    ----------
    runs : sequence of RunData
        Each bag's run (its tracking error is enough: :func:`error_only`).
    bag_metrics : sequence of dict
        Each bag's metrics.
    names : sequence of str
        Each bag's output directory.
    directory : str
        Where to write.

    """
    errors, cycles = {}, {}
    for run, found in zip(runs, bag_metrics):
        label = _legend_label(run, errors)
        errors[label] = run
        cycles[label] = [cycle['rms_error_m'] for cycle in found['per_cycle']]
    written = [plotting.compare_errors(errors, os.path.join(directory, COMPARISON_ERRORS),
                                       title='tracking error of each run')]
    if any(cycles.values()):
        written.append(plotting.compare_cycles(
            cycles, os.path.join(directory, COMPARISON_CYCLES),
            title='RMS tracking error per reference cycle'))
    table = comparison(bag_metrics, names)
    with open(os.path.join(directory, REPORT), 'w', encoding='utf-8') as stream:
        stream.write(report.report_markdown(table))
    write_json(os.path.join(directory, COMPARISON), table)
    return [os.path.basename(path) for path in written] + [REPORT, COMPARISON]


def write_evaluations(bags, out, options, labels=None, csv=False, force=False):
    """
    Evaluate ``bags`` one at a time and write their outputs into ``out``, all or nothing.

    Parameters
    ----------
    bags : sequence of str
        Bag paths.
    out : str
        The output directory.
    options : Options
        Flags and params-file defaults, the same for every bag but the label.
    labels : sequence of str, optional
        One label per bag.
    csv : bool
        Also write each bag's samples.csv.
    force : bool
        Write into a non-empty ``out``.

    Returns
    -------
    list of dict
        The metrics of each bag, in order.

    Raises
    ------
    OutputError, BagError, CustomDataError, EvaluationError, OSError
        Nothing is left in ``out`` or beside it.

    """
    several = len(bags) > 1
    names = directory_names(bags)
    runs, found = [], []
    with StagedOutput(out, force) as staged:
        for index, bag in enumerate(bags):
            bag_options = dataclasses.replace(options, label=labels[index]) if labels \
                else options
            result = evaluate(read_bag(bag, bag_options.contract), bag_options)
            write_run(result, os.path.join(staged.staging, names[index]) if several
                      else staged.staging, csv)
            runs.append(error_only(result.run))
            found.append(result.metrics)
            del result  # one bag's samples at a time
        if several:
            write_comparison(runs, found, names, staged.staging)
    return found
