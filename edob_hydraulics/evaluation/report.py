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
The human side of an evaluation: REPORT.md of several runs and the one line per run.

A recording its recorder never closed (``recovered`` in metrics.json) says so in both: its
line, and a section of REPORT.md after the table.

The table is ``display.run_table``'s, the same writer as ``edob-sim reproduce``'s; values
are SI in the comparison and converted only here (mm, MPa, percent), labelled in the header.
"""

from edob_hydraulics import display


def _text(value):
    return display.MISSING if value is None else str(value)


LEADING = (
    ('run', lambda entry: entry['label']),
    ('controller', lambda entry: entry['controller'] or entry['controller_law']
     or display.MISSING),
    ('scenario', lambda entry: entry['scenario'] or display.MISSING),
)
TRAILING = (
    ('samples', lambda entry: _text(entry['samples'])),
    ('P min [MPa]', lambda entry: display.mpa(entry['min_pressure_pa'])),
    ('P max [MPa]', lambda entry: display.mpa(entry['max_pressure_pa'])),
    ('missing samples', lambda entry: _text(entry['missing_samples'])),
    ('deadline misses', lambda entry: _text(entry['deadline_misses'])),
)


def report_markdown(compared):
    """Return REPORT.md of comparison.json's content: one table row per bag."""
    lines = ['# Evaluation of recorded runs', '']
    lines += display.run_table(compared['bags'], LEADING, TRAILING)
    lines += ['', 'Tracking error e = x1 - xd, paired by sample stamp. "Last cycle" is the '
              'last complete reference cycle (the whole run without a period). Per-bag '
              'details, and where each setting came from, are in each metrics.json; the '
              'figures are comparison_errors.png and comparison_cycles.png.', '']
    for key, label in compared['lowest'].items():
        lines.append(f'- lowest {key}: {label}')
    recovered = [entry for entry in compared['bags'] if entry.get('recovered')]
    if recovered:
        lines += ['', '## Recovered recordings', '',
                  'Their recorder never closed them (killed): each was read as far as it is '
                  'whole, and its end is missing. Details are in its metrics.json '
                  '(`recovered`, `notes`).', '']
        lines += [f'- {entry["label"]} ({entry["directory"]}): {recovery_text(entry["recovered"])}'
                  for entry in recovered]
    return '\n'.join(lines) + '\n'


def recovery_text(recovered):
    """Return what a recovery read and dropped, in a few words (``recovered`` of metrics)."""
    first, last = recovered.get('first_receive_ns'), recovered.get('last_receive_ns')
    span = 0.0 if first is None else (last - first) / 1e9
    text = f'{recovered["messages"]} messages over {span:.3f} s recovered'
    if recovered.get('complete'):
        return text + ' (all the data of the storage file; metadata.yaml was missing)'
    if recovered.get('storage') == 'sqlite3':
        return text + ' (sqlite3, as last committed)'
    if recovered['dropped_messages'] is None:
        return text + (f', an incomplete tail of {recovered["dropped_bytes"]} bytes dropped '
                       '(its messages cannot be counted)')
    return text + (f', an incomplete tail of {recovered["dropped_bytes"]} bytes dropped '
                   f'({recovered["dropped_messages"]} messages, '
                   f'{recovered["dropped_seconds"]:.3f} s, as far as the file shows)')


def _mm(value):
    return display.MISSING if value is None else f'{display.mm(value)} mm'


def summary_line(metrics):
    """Return the one line ``edob-evaluate`` prints for a bag."""
    line = (f'{metrics["label"]}: {metrics["samples"]} samples, max |e| '
            f'{_mm(metrics["max_abs_error_m"])}, RMS e {_mm(metrics["rms_error_m"])}, last '
            f'cycle RMS e {_mm(metrics["last_cycle_rms_error_m"])}, missing '
            f'{metrics["sample_report"]["missing_samples"]}')
    if metrics.get('recovered'):
        line += f'; RECOVERED, never closed: {recovery_text(metrics["recovered"])}'
    return line
