"""
Robustness and tuning studies: many runs over grids, Monte Carlo draws and controllers.

``spec`` reads and validates a study file, ``plan`` expands it into runs with stable
ids, ``execute`` (``run_study``) runs them on a local process pool or a Dask cluster and
records each as it ends (resuming where a study stopped), ``report`` writes REPORT.md and
the figures, ``tuning`` saves each controller's best gains as a params overlay.
``edob-sim sweep`` (``cli.sim``) is the command line over it. Nothing here imports rclpy.
"""

from edob_hydraulics.study.errors import DirectoryError, SchedulerError, StudyError
from edob_hydraulics.study.execute import (check_output, MANIFEST_FILE, Outcome, read_rows,
                                           RESULTS_FILE, ResultsFile, run_one, run_parameters,
                                           run_study, STUDY_FILE)
from edob_hydraulics.study.plan import plan_runs, Run, run_id
from edob_hydraulics.study.report import best_run, FIGURES_DIR, REPORT_FILE, write_report
from edob_hydraulics.study.spec import (Best, DEFAULT_METRICS, Distribution, load_study,
                                        METRICS, MonteCarlo, Study, with_profile)

__all__ = ['Best', 'best_run', 'check_output', 'DEFAULT_METRICS', 'DirectoryError',
           'Distribution', 'FIGURES_DIR', 'load_study', 'MANIFEST_FILE', 'METRICS', 'MonteCarlo',
           'Outcome', 'plan_runs', 'read_rows', 'REPORT_FILE', 'RESULTS_FILE', 'ResultsFile',
           'Run', 'run_id', 'run_one', 'run_parameters', 'run_study', 'SchedulerError',
           'STUDY_FILE', 'Study', 'StudyError', 'with_profile', 'write_report']
