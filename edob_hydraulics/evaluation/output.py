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
The outputs of an evaluation, written into an ``--out`` directory all or nothing.

One bag: ``metrics.json`` and the PNG figures (``samples.csv`` with csv). Several bags: the
same in ``<bag name>/`` for each, plus ``comparison.json``, ``REPORT.md`` and the overlaid
error plots.

Everything is written to a temporary directory beside ``--out`` and moved into place only
when complete, so a failure or an interrupt leaves no half-written report and no temporary
directory.

``--out`` gets a manifest, ``.edob-evaluate.json``, naming the tool and every file it wrote.
``force`` replaces only such an output: ``--out`` must be empty, or hold that manifest and
nothing but the files it names (no symbolic link, nothing else); the files of the earlier
evaluation are removed, the new ones moved in (the reports, json and md, last) and the
manifest written anew. Whether or not ``force``, ``--out`` may not be, contain or lie inside
an input bag (symbolic links resolved). Every refusal is an OutputError naming ``--out`` and
why, quoting no file.
"""

import dataclasses
import json
import os
import re
import shutil
import stat
import tempfile

from edob_hydraulics import plotting
from edob_hydraulics.bag.reader import read_bag, STORAGE_SUFFIXES
from edob_hydraulics.core import rundata
from edob_hydraulics.errors import EdobError
from edob_hydraulics.evaluation import report
from edob_hydraulics.evaluation.evaluate import comparison, evaluate

PARTIAL_PREFIX = '.edob-evaluate-partial-'
TOOL = 'edob-evaluate'
MANIFEST = '.edob-evaluate.json'
MANIFEST_FORMAT = 1
MAX_MANIFEST_BYTES = 1024 * 1024   # ours name a few dozen files
METRICS = 'metrics.json'
SAMPLES = 'samples.csv'
COMPARISON = 'comparison.json'
REPORT = 'REPORT.md'
COMPARISON_ERRORS = 'comparison_errors.png'
COMPARISON_CYCLES = 'comparison_cycles.png'
REPORTS = ('.json', '.md')
_SAFE_NAME = re.compile(r'[^A-Za-z0-9._-]+')


class OutputError(EdobError):
    """The output directory cannot be used; the message is one line."""


def _shown(name):
    name = str(name)
    return repr(name if len(name) <= 80 else name[:80] + '...')


def _inside(path, directory):
    """Return whether ``path`` is ``directory`` or below it (both real, absolute)."""
    return os.path.commonpath([path, directory]) == directory


def check_inputs(out, inputs):
    """Refuse an ``out`` that is, contains or lies inside one of ``inputs`` (bag paths)."""
    real = os.path.realpath(out)
    for bag in inputs:
        bag_real = os.path.realpath(os.fspath(bag))
        if real == bag_real:
            why = 'is'
        elif _inside(real, bag_real):
            why = 'lies inside'
        elif _inside(bag_real, real):
            why = 'contains'
        else:
            continue
        raise OutputError(f'--out {out}: {why} the input {os.fspath(bag)}')


def _listed(entry):
    """Return whether ``entry`` of a manifest is a plain relative path below the directory."""
    return (isinstance(entry, str) and entry and not os.path.isabs(entry)
            and os.path.normpath(entry) == entry and entry.split(os.sep)[0] != os.pardir
            and entry != MANIFEST)


def read_manifest(out, name=None):
    """
    Return the files the manifest of ``out`` names; raise OutputError if it is not ours.

    ``name`` is how ``out`` is shown (default ``out``).
    """
    shown = out if name is None else name
    refusal = OutputError(f'--out {shown}: {MANIFEST} is not one {TOOL} wrote (--force '
                          'replaces only its own output)')
    path = os.path.join(out, MANIFEST)
    try:
        if not stat.S_ISREG(os.lstat(path).st_mode) or os.path.getsize(path) > \
                MAX_MANIFEST_BYTES:
            raise refusal
        with open(path, 'rb') as stream:
            content = json.loads(stream.read(MAX_MANIFEST_BYTES + 1))
    except (OSError, ValueError):
        raise refusal from None
    if not (isinstance(content, dict) and content.get('tool') == TOOL
            and isinstance(content.get('files'), list)
            and all(_listed(entry) for entry in content['files'])):
        raise refusal
    return set(content['files'])


def _stray(out, files):
    """Return the first entry below ``out`` that is not a file of ``files`` (None: none)."""
    parents = set()
    for entry in files:
        head = os.path.dirname(entry)
        while head:
            parents.add(head)
            head = os.path.dirname(head)
    for parent, directories, names in os.walk(out):
        for name in sorted(directories) + sorted(names):
            path = os.path.join(parent, name)
            relative = os.path.relpath(path, out)
            mode = os.lstat(path).st_mode
            if relative == MANIFEST:
                continue
            if stat.S_ISDIR(mode) and relative in parents:
                continue
            if stat.S_ISREG(mode) and relative in files:
                continue
            return relative
    return None


def write_manifest(directory, files):
    """Write the manifest of ``directory``: the tool and ``files`` (atomically)."""
    path = os.path.join(directory, MANIFEST)
    temporary = path + '.tmp'
    with open(temporary, 'w', encoding='utf-8') as stream:
        json.dump({'tool': TOOL, 'format': MANIFEST_FORMAT, 'files': sorted(files)}, stream,
                  indent=1)
        stream.write('\n')
    os.replace(temporary, path)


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
        Replace the output of an earlier evaluation in ``out`` (and nothing else).
    inputs : sequence of str
        The input bags: ``out`` may not be, contain or lie inside one.

    Raises
    ------
    OutputError
        ``out`` is a file, is or holds an input, is not empty without ``force``, holds
        something edob-evaluate did not write, or its parent cannot be written.

    """

    def __init__(self, out, force=False, inputs=()):
        self.name = out
        self.out = os.path.abspath(out)
        check_inputs(out, inputs)
        if os.path.lexists(self.out) and not os.path.isdir(self.out):
            raise OutputError(f'--out {out}: exists and is not a directory')
        self.earlier = set()
        if os.path.isdir(self.out) and os.listdir(self.out):
            if not force:
                raise OutputError(f'--out {out}: directory is not empty (use --force to '
                                  'replace what edob-evaluate wrote there)')
            if not os.path.lexists(os.path.join(self.out, MANIFEST)):
                raise OutputError(f'--out {out}: not empty and no {MANIFEST}: holds files '
                                  f'{TOOL} did not write (--force replaces only its own '
                                  'output)')
            self.earlier = read_manifest(self.out, out)
            self._check_stray()
        self.staging = None

    def _check_stray(self):
        stray = _stray(self.out, self.earlier)
        if stray is not None:
            raise OutputError(f'--out {self.name}: holds {_shown(stray)}, which {TOOL} did not '
                              'write (--force replaces only its own output)')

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

    def _staged_files(self):
        found = []
        for parent, _, names in os.walk(self.staging):
            found += [os.path.relpath(os.path.join(parent, name), self.staging)
                      for name in names]
        return found

    def _install(self):
        files = self._staged_files()
        if not os.path.isdir(self.out) or not os.listdir(self.out):
            write_manifest(self.staging, files)
            if os.path.isdir(self.out):
                os.rmdir(self.out)
            os.rename(self.staging, self.out)
            return
        # Checked again: the evaluation took a while, and only our own files are replaced.
        self.earlier = read_manifest(self.out, self.name)
        self._check_stray()
        # A kill from here on leaves a directory its manifest still describes.
        write_manifest(self.out, self.earlier | set(files))
        for entry in sorted(self.earlier, key=lambda name: -name.count(os.sep)):
            path = os.path.join(self.out, entry)
            if os.path.isfile(path) and not os.path.islink(path):
                os.remove(path)
            head = os.path.dirname(entry)
            while head:
                try:
                    os.rmdir(os.path.join(self.out, head))   # only an empty one
                except OSError:
                    break
                head = os.path.dirname(head)
        for entry in sorted(files, key=lambda name: name.endswith(REPORTS)):
            target = os.path.join(self.out, entry)
            os.makedirs(os.path.dirname(target), exist_ok=True)
            os.replace(os.path.join(self.staging, entry), target)
        write_manifest(self.out, files)
        shutil.rmtree(self.staging)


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
    with StagedOutput(out, force, bags) as staged:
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
