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
The robustness section (reproduction/robustness.py): Fig. 22 across plants and mismatches.

The study file and its plan per profile; the table, the ranking and the figure on cells made
up here (a run that saturates or chatters is marked and never ranked first); and a short
sweep end to end on two profiles. The full-length result is edob-sim reproduce's
(test_sim_cli checks that REPORT.md has the section).
"""

import os

from edob_hydraulics import study
from edob_hydraulics.reproduction import robustness
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def cell(profile, mismatch, controller, rms, saturated=0.0, chatter=0.1, status='ok'):
    """Return a Cell with these figures [SI]."""
    return robustness.Cell(profile, mismatch, controller, {
        robustness.METRIC: rms, robustness.PEAK_METRIC: 4.0 * rms,
        robustness.SATURATION_METRIC: saturated, robustness.CHATTER_METRIC: chatter}, status)


CELLS = [cell('rig', 'none', 'edobnc', 4.0e-5), cell('rig', 'none', 'obcc', 1.0e-5, chatter=2.0),
         cell('rig', 'none', 'arc', 2.0e-5, saturated=0.05),
         cell('rig', 'beta_e 0.7', 'edobnc', 4.0e-5), cell('rig', 'beta_e 0.7', 'obcc', 1.0e-5),
         cell('rig', 'beta_e 0.7', 'arc', 0.0, status='failed'),
         cell('ideal', 'none', 'edobnc', 1.0e-5, chatter=0.9),
         cell('ideal', 'none', 'obcc', 1.0e-5, saturated=0.2),
         cell('ideal', 'none', 'arc', 1.0e-5, chatter=0.6)]


def test_the_study_plans_each_controller_at_each_mismatch_per_profile():
    loaded = study.load_study(robustness.study_file())
    assert os.path.samefile(robustness.study_file(),
                            os.path.join(ROOT, 'params', 'studies', 'fig22_robustness.yaml'))
    runs = study.plan_runs(loaded)
    assert len(runs) == 3 * 2 ** 3
    assert {name for name, _ in loaded.grid} == set(robustness.MISMATCH_NAMES)
    per_profile = [{run.run_id for run in study.plan_runs(study.with_profile(loaded, name))}
                   for name in robustness.PROFILES]
    assert all(len(ids) == len(runs) for ids in per_profile)
    assert not set.intersection(*per_profile)   # a profile never resumes another's runs


def test_the_limits_are_the_rig_tunings():
    tuning = study.load_study(os.path.join(ROOT, 'params', 'studies', 'rig_tuning.yaml'))
    limits = {name: high for name, _, high in tuning.best.constraints}
    assert limits == {robustness.SATURATION_METRIC: robustness.SATURATION_LIMIT,
                      robustness.CHATTER_METRIC: robustness.CHATTER_LIMIT}


@pytest.mark.parametrize('parameters, label', [
    ({'mismatch.bulk_modulus_factor': 1.0, 'mismatch.flow_gain_factor': 1.0,
      'mismatch.leakage_coefficient': 0.0}, 'none'),
    ({'mismatch.bulk_modulus_factor': 0.7, 'mismatch.flow_gain_factor': 1.0,
      'mismatch.leakage_coefficient': 2.5e-13}, 'beta_e 0.7, Ct 2.5e-13')])
def test_mismatch_labels(parameters, label):
    assert robustness.mismatch_label(parameters) == label


def test_the_table_marks_saturation_chatter_and_failures():
    text = '\n'.join(robustness.table_lines(CELLS))
    assert '| rig | none | 0.16 / 0.04 | 0.04 / 0.01 (hf 2.0 V) | 0.08 / 0.02 (sat 5.0 %) |' \
        in text
    assert '| rig | beta_e 0.7 | 0.16 / 0.04 | 0.04 / 0.01 | failed |' in text
    assert text.splitlines()[0] == '| plant | mismatch | EDOBNC [mm] | OBCC [mm] | ARC [mm] |'


def test_a_run_that_saturates_or_chatters_is_never_ranked_first():
    lines = robustness.ranking_lines(CELLS)
    assert lines[0].endswith('of 2 mismatch combinations: EDOBNC 1, OBCC 1.')   # rig
    assert lines[1].endswith('none (every run saturates or chatters) 1.')        # ideal


def test_the_figure_and_the_section(tmp_path):
    path = robustness.figure(CELLS, str(tmp_path / 'robustness.png'), 'made up')
    with open(path, 'rb') as stream:
        assert stream.read(8) == b'\x89PNG\r\n\x1a\n'
    data = {'duration_s': 100.0, 'cells': [vars(item) for item in CELLS], 'reports': {}}
    section = robustness.section_lines(data)
    assert section[1].startswith('## Robustness')
    assert '| rig | beta_e 0.7 | 0.16 / 0.04 | 0.04 / 0.01 | failed |' in section


@pytest.mark.slow
def test_a_short_sweep_on_two_profiles(tmp_path):
    result = robustness.run(str(tmp_path), duration=0.3, profiles=('ideal', 'rig'))
    cells = result['cells']
    assert len(cells) == 2 * 3 * 2 ** 3
    assert all(item.status == 'ok' for item in cells), [i for i in cells if i.status != 'ok']
    assert {item.profile for item in cells} == {'ideal', 'rig'}
    assert len({item.mismatch for item in cells}) == 8
    for profile in ('ideal', 'rig'):
        assert os.path.isfile(tmp_path / 'robustness' / profile / study.REPORT_FILE)
    # The rig's sensors are not the ideal plant's: the same run differs between profiles.
    by_key = {(item.profile, item.mismatch, item.controller): item.metrics for item in cells}
    assert by_key[('ideal', 'none', 'edobnc')] != by_key[('rig', 'none', 'edobnc')]
    again = robustness.run(str(tmp_path), duration=0.3, profiles=('ideal', 'rig'))
    assert again['cells'] == cells   # resumed from runs.jsonl, nothing computed again
