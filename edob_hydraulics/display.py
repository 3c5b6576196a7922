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
The edge a person sees: unit conversions, number formats and the Markdown tables.

Everything inside the package is SI (REP-103). Figures and reports convert here, once, and
label what they show (``[mm]``, ``[MPa]``). The run tables of ``edob-sim reproduce`` and of
``edob-evaluate`` are both written by ``run_table``.
"""

MM_PER_M = 1.0e3
MPA_PER_PA = 1.0e-6
KN_PER_N = 1.0e-3
PERCENT = 100.0
DAMPING_SCALE = 1.0e-6  # b1^, b2^ shown in 10^6 N s^2/m^2

MISSING = 'n/a'


def mm(value, digits=4, significant=False):
    """
    Return a length [m] in millimetres, ``n/a`` for None.

    ``digits`` decimals, or with ``significant`` that many significant digits (``1.7``).
    """
    if value is None:
        return MISSING
    return f'{value * MM_PER_M:.{digits}{"g" if significant else "f"}}'


def mpa(value, digits=2):
    """Return a pressure [Pa] in MPa, ``n/a`` for None."""
    return MISSING if value is None else f'{value * MPA_PER_PA:.{digits}f}'


def percent(fraction, digits=1):
    """Return a fraction in percent, ``n/a`` for None."""
    return MISSING if fraction is None else f'{fraction * PERCENT:.{digits}f}'


def number(value, digits=2):
    """Return a plain number with ``digits`` decimals, ``n/a`` for None."""
    return MISSING if value is None else f'{value:.{digits}f}'


def markdown_table(header, rows, align=None):
    """
    Return the lines of a Markdown table.

    Parameters
    ----------
    header : sequence of str
        Column titles, units included (``max abs e [mm]``).
    rows : iterable of sequence
        Cells, already formatted; ``|`` in a cell is replaced by ``/``.
    align : sequence of str, optional
        ``'l'`` or ``'r'`` per column; numbers right-aligned by default except the first.

    """
    align = align or ['l'] + ['r'] * (len(header) - 1)
    lines = ['| ' + ' | '.join(header) + ' |',
             '|' + '|'.join('---' if side == 'l' else '---:' for side in align) + '|']
    for row in rows:
        lines.append('| ' + ' | '.join(str(cell).replace('|', '/') for cell in row) + ' |')
    return lines


# The columns of a run table: (title, metrics key, formatter).
ERROR_COLUMNS = (
    ('max abs e [mm]', 'max_abs_error_m', mm),
    ('RMS e [mm]', 'rms_error_m', mm),
    ('last-cycle max abs e [mm]', 'last_cycle_max_abs_error_m', mm),
    ('last-cycle RMS e [mm]', 'last_cycle_rms_error_m', mm),
    ('valve saturated [%]', 'valve_saturated_fraction', percent),
)


def run_table(runs, leading=(), trailing=()):
    """
    Return the Markdown lines of a table of runs: one row per run, the error columns.

    Parameters
    ----------
    runs : iterable of dict
        Metrics dictionaries (``metrics.summary`` and what a caller adds).
    leading : sequence of (title, function)
        Columns before the error columns; ``function(run)`` returns the cell text.
    trailing : sequence of (title, function)
        Columns after them.

    """
    header = [title for title, _ in leading] + [title for title, _, _ in ERROR_COLUMNS] + \
        [title for title, _ in trailing]
    align = ['l'] * len(leading) + ['r'] * (len(ERROR_COLUMNS) + len(trailing))
    rows = []
    for run in runs:
        rows.append([function(run) for _, function in leading]
                    + [format_(run.get(key)) for _, key, format_ in ERROR_COLUMNS]
                    + [function(run) for _, function in trailing])
    return markdown_table(header, rows, align)
