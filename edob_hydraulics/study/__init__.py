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
Robustness and tuning studies: many runs over grids, Monte Carlo draws and controllers.

``spec`` reads and validates a study file, ``plan`` expands it into runs with stable
ids, ``engine`` runs items in batches on a supervised local pool or a Dask cluster (the
matrix of ``edob-sim reproduce`` too), ``execute`` (``run_study``) runs a study's runs
there and records each batch as it returns (resuming where a study stopped), ``table``
reads the rows into columns (runs.parquet, the report's aggregates), ``report`` writes
REPORT.md and the figures, ``search`` tunes each controller with a seeded optuna search
(a study's ``search:``), ``tuning`` saves each controller's best gains as a params
overlay.
``edob-sim sweep`` (``cli.sim``) is the command line over it. Nothing here imports rclpy.
"""

from edob_hydraulics.study.engine import WorkersDying
from edob_hydraulics.study.errors import (DirectoryError, SchedulerError, SchedulerLostError,
                                          StudyError)
from edob_hydraulics.study.execute import (check_output, count_rows, MANIFEST_FILE, Outcome,
                                           read_rows, RESULTS_FILE, ResultsFile, Rows, run_one,
                                           run_parameters, run_study, STUDY_FILE)
from edob_hydraulics.study.plan import Plan, plan_runs, Run, run_id
from edob_hydraulics.study.report import best_run, FIGURES_DIR, REPORT_FILE, write_report
from edob_hydraulics.study.search import OPTUNA_HINT, run_search, Trials
from edob_hydraulics.study.spec import (Best, DEFAULT_METRICS, Distribution, load_study,
                                        METRICS, MonteCarlo, SAMPLERS, Search,
                                        SearchParameter, Study, with_profile)
from edob_hydraulics.study.table import PARQUET_FILE, PARQUET_HINT, read_table, Table

__all__ = ['Best', 'best_run', 'check_output', 'count_rows', 'DEFAULT_METRICS',
           'DirectoryError', 'Distribution', 'FIGURES_DIR', 'load_study', 'MANIFEST_FILE',
           'METRICS', 'MonteCarlo', 'OPTUNA_HINT', 'Outcome', 'PARQUET_FILE', 'PARQUET_HINT',
           'Plan', 'plan_runs', 'read_rows', 'read_table', 'REPORT_FILE', 'RESULTS_FILE',
           'ResultsFile', 'Rows', 'Run', 'run_id', 'run_one', 'run_parameters', 'run_search',
           'run_study', 'SAMPLERS', 'SchedulerError', 'SchedulerLostError', 'Search',
           'SearchParameter', 'STUDY_FILE', 'Study', 'StudyError', 'Table', 'Trials',
           'with_profile', 'WorkersDying', 'write_report']
