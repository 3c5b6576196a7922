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
