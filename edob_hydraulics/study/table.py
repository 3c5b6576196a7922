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
A study's rows as columns: the report's aggregates and ``runs.parquet``.

``read_table`` reads the checked rows of a study (``execute.Rows``, streamed from the
results file) in one pass into a Table: one array per parameter and per metric, plus the run
id, the plan's index, controller, Monte Carlo sample, status and reason. 10^5 rows of a
few parameters and metrics are a few tens of MB, the rows as dicts about ten times that.

``write_parquet`` writes the Table as ``runs.parquet`` with pyarrow (an optional extra:
``pip install pyarrow``, or ``pip install edob_hydraulics[parquet]``): a column per parameter
(``parameter.<name>``), per metric (``metric.<name>``, SI units, null where not finite or
not recorded) and ``run_id``, ``index``, ``controller``, ``sample``, ``status``, ``reason``.
Read it with pandas (``pandas.read_parquet``) or polars (``polars.read_parquet``).
"""

from __future__ import annotations

import dataclasses
import json
import os
from typing import Any, Iterable, Mapping, TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from edob_hydraulics.study.spec import Study

PARQUET_FILE = 'runs.parquet'
PARAMETER_PREFIX = 'parameter.'
METRIC_PREFIX = 'metric.'
NO_SAMPLE = -1     # the sample column of a study without Monte Carlo
RUN_ID_BYTES = 20  # plan.RUN_ID_LENGTH: a run id is ASCII hex
PARQUET_HINT = ('runs.parquet was not written: it needs pyarrow (pip install pyarrow, or '
                'pip install edob_hydraulics[parquet]); runs.jsonl has every row')


@dataclasses.dataclass
class Table:
    """
    The columns of a study's rows, in the plan's order.

    Attributes
    ----------
    run_id, controller, status, reason : numpy.ndarray
        Of str (``reason`` None for an ok run; every controller and status one shared
        object).
    index, sample : numpy.ndarray
        int64; ``sample`` NO_SAMPLE without Monte Carlo.
    parameters : dict
        ``{name: array}``: float64 (NaN where a controller does not vary it) for numbers,
        else str (JSON for a list; None where not varied).
    metrics : dict
        ``{name: float64 array}``, NaN where not finite or not recorded.

    """

    run_id: np.ndarray
    index: np.ndarray
    controller: np.ndarray
    sample: np.ndarray
    status: np.ndarray
    reason: np.ndarray
    parameters: dict[str, np.ndarray]
    metrics: dict[str, npt.NDArray[np.float64]]

    def __len__(self) -> int:
        """Return the count of rows."""
        return len(self.run_id)

    def ok(self, controller: str | None = None) -> npt.NDArray[np.bool_]:
        """Return the mask of the ok rows (of ``controller``, or of any)."""
        mask = self.status == 'ok'
        if controller is not None:
            mask &= self.controller == controller
        return mask

    def numeric(self, name: str) -> bool:
        """Return whether the parameter ``name`` is a column of numbers."""
        return self.parameters[name].dtype.kind == 'f'


def _numeric(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def read_table(study: Study, rows: Iterable[Mapping[str, Any]],
               count: int | None = None) -> Table:
    """
    Return the Table of ``rows`` (checked rows of ``study``: ``Rows.values()``).

    One pass over ``rows``; ``count`` (how many there are, if known) lets the columns be
    filled in place, a few bytes a run, instead of grown as lists of Python objects. The
    table is sorted by the plan's index.
    """
    if count is None:
        rows = list(rows)
        count = len(rows)
    names = study.varied()
    run_ids = np.empty(count, dtype=f'S{RUN_ID_BYTES}')
    indices = np.empty(count, dtype=np.int64)
    samples = np.empty(count, dtype=np.int64)
    controllers = np.empty(count, dtype=object)
    statuses = np.empty(count, dtype=object)
    reasons = np.empty(count, dtype=object)
    numbers = {name: np.full(count, np.nan) for name in names}
    others: dict[str, np.ndarray] = {}   # parameters not numbers: their values as text
    collected = {name: np.full(count, np.nan) for name in study.metrics}
    shared: dict[str, str] = {}   # one str object per controller, status, text value
    filled = 0
    for position, row in enumerate(rows):
        run_ids[position] = row['run_id'].encode()
        indices[position] = row['index']
        samples[position] = NO_SAMPLE if row.get('sample') is None else row['sample']
        controllers[position] = shared.setdefault(row['controller'], row['controller'])
        statuses[position] = shared.setdefault(row['status'], row['status'])
        reasons[position] = row.get('reason')
        for name, value in (row.get('parameters') or {}).items():
            if name not in numbers:
                continue
            if _numeric(value) and name not in others:
                numbers[name][position] = value
            else:
                text = value if isinstance(value, str) else json.dumps(value)
                column = others.setdefault(name, _as_text(numbers[name], position))
                column[position] = shared.setdefault(text, text)
        recorded = row.get('metrics') or {}
        for name in study.metrics:
            value = recorded.get(name)
            if value is not None:
                collected[name][position] = value
        filled = position + 1
    order = np.argsort(indices[:filled], kind='stable')
    parameters = {name: (others[name] if name in others else values)[:filled][order]
                  for name, values in numbers.items()}
    return Table(run_id=np.char.decode(run_ids[:filled][order], 'ascii').astype(object),
                 index=indices[:filled][order], controller=controllers[:filled][order],
                 sample=samples[:filled][order], status=statuses[:filled][order],
                 reason=reasons[:filled][order], parameters=parameters,
                 metrics={name: values[:filled][order] for name, values in collected.items()})


def _as_text(numbers: npt.NDArray[np.float64], position: int) -> np.ndarray:
    """Return a column of text for a parameter whose first ``position`` values were numbers."""
    column = np.empty(numbers.size, dtype=object)
    for index in range(position):
        if not np.isnan(numbers[index]):
            column[index] = json.dumps(float(numbers[index]))
    return column


def have_pyarrow() -> bool:
    """Return whether pyarrow can be imported (runs.parquet can be written)."""
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def write_parquet(table: Table, path: str) -> bool:
    """
    Write ``table`` as a Parquet file at ``path`` (written beside, then renamed).

    Returns
    -------
    bool
        False, writing nothing, where pyarrow is not installed.

    """
    if not have_pyarrow():
        return False
    import pyarrow
    import pyarrow.parquet

    def strings(values: Iterable[object]) -> Any:
        return pyarrow.array([None if value is None else str(value) for value in values],
                             type=pyarrow.string())

    def floats(values: np.ndarray) -> Any:
        return pyarrow.array(values, type=pyarrow.float64(), from_pandas=True)  # NaN: null

    columns = {'run_id': strings(table.run_id),
               'index': pyarrow.array(table.index, type=pyarrow.int64()),
               'controller': strings(table.controller),
               'sample': pyarrow.array(np.where(table.sample == NO_SAMPLE, 0, table.sample),
                                       type=pyarrow.int64(),
                                       mask=table.sample == NO_SAMPLE),
               'status': strings(table.status), 'reason': strings(table.reason)}
    for name, values in table.parameters.items():
        columns[PARAMETER_PREFIX + name] = (floats(values) if values.dtype.kind == 'f'
                                            else strings(values))
    for name, values in table.metrics.items():
        columns[METRIC_PREFIX + name] = floats(values)
    temporary = path + '.tmp'
    pyarrow.parquet.write_table(pyarrow.table(columns), temporary)
    os.replace(temporary, path)
    return True
