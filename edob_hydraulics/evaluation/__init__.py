"""
Offline evaluation of rosbag2 recordings: settings, alignment, metrics, report, outputs.

- ``settings``: the options (params file, flags) and where each setting of a run came from;
- ``align``: a recording as a RunData named as a simulation's, and the sample report;
- ``evaluate``: metrics.json of one recording, comparison.json of several;
- ``report``: REPORT.md and the line printed per bag;
- ``output``: the staged, all-or-nothing writing of an ``--out`` directory.

The bags are read by :mod:`edob_hydraulics.bag`; ``read_bag`` is re-exported for callers
that read and evaluate.
"""

from edob_hydraulics.bag.reader import read_bag
from edob_hydraulics.evaluation.align import align
from edob_hydraulics.evaluation.evaluate import comparison, evaluate, evaluate_bag, Evaluation
from edob_hydraulics.evaluation.output import (OutputError, StagedOutput, write_comparison,
                                               write_evaluations, write_run)
from edob_hydraulics.evaluation.report import report_markdown, summary_line
from edob_hydraulics.evaluation.settings import (default_options, EvaluationError, Options,
                                                 options_from_parameters, resolve_settings,
                                                 run_info)

__all__ = ['align', 'comparison', 'default_options', 'evaluate', 'evaluate_bag', 'Evaluation',
           'EvaluationError', 'Options', 'options_from_parameters', 'OutputError', 'read_bag',
           'report_markdown', 'resolve_settings', 'run_info', 'StagedOutput', 'summary_line',
           'write_comparison', 'write_evaluations', 'write_run']
