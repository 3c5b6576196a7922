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
The reproduction of the paper's results: its matrix of runs, its claims and the report.

``matrix`` holds the scenarios, the cases (a plant profile, ideal or rig, and a scenario),
the runs of the matrix, the overlays and summary.json;
``runs`` one run's metrics (``metrics.summary`` plus what the claims read) and files;
``claims`` the paper's claims as data; ``verdict`` decides a claim; ``report`` writes
REPORT.md. ``edob-sim`` (``cli.sim``) is the command line over it.
"""

from edob_hydraulics.reproduction.claims import (ALIKE_FACTOR, ANY, Claim, CLAIMS, Condition,
                                                 Quantity)
from edob_hydraulics.reproduction.matrix import (Case, cases, Comparison, CONTROLLERS,
                                                 EXTRA_COMPARISONS, EXTRA_CONTROLLERS,
                                                 REPORT_FILE, reproduce, Scenario,
                                                 scenario_controllers, ScenarioError,
                                                 scenarios, SUMMARY_FILE)
from edob_hydraulics.reproduction.report import report_lines, write_report
from edob_hydraulics.reproduction.runs import METRICS_FILE, run_metrics, simulate_and_write
from edob_hydraulics.reproduction.verdict import evaluate_claim, evaluate_claims, metric_value

__all__ = ['ALIKE_FACTOR', 'ANY', 'Case', 'cases', 'Claim', 'CLAIMS', 'Comparison',
           'Condition', 'CONTROLLERS',
           'evaluate_claim', 'evaluate_claims', 'EXTRA_COMPARISONS', 'EXTRA_CONTROLLERS',
           'metric_value', 'METRICS_FILE', 'Quantity', 'report_lines', 'REPORT_FILE',
           'reproduce', 'run_metrics', 'Scenario', 'scenario_controllers', 'ScenarioError',
           'scenarios', 'simulate_and_write', 'SUMMARY_FILE', 'write_report']
