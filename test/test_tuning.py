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
Tuning with a study (study/tuning.py, tools/tune_rig.py) and the tuned gains it saved.

The selection is checked on rows made up here; the saved result is checked against the
repository: params/tuned/*.yaml must be what the selection gives from the saved runs
(docs/tuning/rig/runs.jsonl), and those runs must be the runs the study file and the rig
profile plan today (their ids hash both), so a changed profile or study that was not tuned
again fails here.
"""

import os
import runpy

from edob_hydraulics import study
from edob_hydraulics.core import config
from edob_hydraulics.reproduction import variants
from edob_hydraulics.study import spec, tuning
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TOOL = runpy.run_path(os.path.join(ROOT, 'tools', 'tune_rig.py'))
BEST = spec.Best('last_cycle_rms_error_m', True,
                 (('valve_saturated_fraction', None, 0.01), ('valve_command_hf_rms_v', None, 0.5)))
GRIDS = {'edobnc': (('controller.k', (160.0, 320.0, 640.0)),),
         'arc': (('arc.k1', (100.0, 200.0)), ('arc.k3', (50.0, 200.0))),
         'obcc': (('obcc.kp', (4.5e4, 9.0e4)),)}


def made_up_study():
    """Return a study of EDOBNC, ARC and OBCC with GRIDS and the rig tuning's criterion."""
    return spec.Study(path='s.yaml', name='made_up', description='', duration=100.0,
                      params_file=None, params_file_sha256=None, overrides=(),
                      controllers=tuple(spec.ControllerSpec(name, grid=grid)
                                        for name, grid in GRIDS.items()),
                      grid=(), monte_carlo=None,
                      metrics=('last_cycle_rms_error_m', 'valve_saturated_fraction',
                               'valve_command_hf_rms_v'), best=BEST)


def row(index, controller, parameters, rms, saturated=0.0, chatter=0.1, status='ok'):
    """Return a results row."""
    return {'run_id': f'r{index}', 'index': index, 'controller': controller,
            'parameters': parameters, 'status': status, 'sample': None, 'reason': None,
            'metrics': {'last_cycle_rms_error_m': rms, 'valve_saturated_fraction': saturated,
                        'valve_command_hf_rms_v': chatter}}


ROWS = [row(0, 'edobnc', {'controller.k': 160.0}, 3.0e-5),
        row(1, 'edobnc', {'controller.k': 320.0}, 2.0e-5),
        row(2, 'edobnc', {'controller.k': 640.0}, 1.0e-5, chatter=0.6),    # chatters
        row(3, 'arc', {'arc.k1': 100.0, 'arc.k3': 50.0}, 1.0e-6, saturated=0.05),
        row(4, 'arc', {'arc.k1': 200.0, 'arc.k3': 200.0}, 2.0e-6, chatter=3.0),
        row(5, 'obcc', {'obcc.kp': 9.0e4}, 1.0e-7, status='failed'),
        row(6, 'obcc', {'obcc.kp': 4.5e4}, 4.0e-5)]


def test_each_controller_gets_its_best_admissible_run():
    tuned = {entry.controller: entry for entry in tuning.tuned_gains(made_up_study(), ROWS)}
    assert tuned['edobnc'].gains == {'controller.k': 320.0}   # 640 is better but chatters
    assert tuned['edobnc'].at_grid_edge() == []
    assert tuned['arc'].row is None and tuned['arc'].gains == {}   # none admissible
    assert tuned['obcc'].gains == {'obcc.kp': 4.5e4}                # the failed run is not
    assert tuned['obcc'].at_grid_edge() == ['obcc.kp']
    only = tuning.tuned_gains(made_up_study(), ROWS, controllers=('obcc',))
    assert [entry.controller for entry in only] == ['obcc']


def test_the_overlay_is_a_valid_params_file_with_the_gains(tmp_path):
    loaded = made_up_study()
    text = tuning.overlay_text(loaded, tuning.tuned_gains(loaded, ROWS), 'made up')
    path = tmp_path / 'tuned.yaml'
    path.write_text(text, encoding='utf-8')
    values = config.parse_params_file(str(path))
    assert values == {'controller.k': 320.0, 'obcc.kp': 4.5e4}
    assert 'ARC: no run meets the criterion; its defaults are kept.' in text
    assert 'OBCC: at the edge of its grid: obcc.kp.' in text
    assert loaded.best.describe() in text


def test_the_tool_refuses_a_bad_option_in_one_line(capsys):
    with pytest.raises(SystemExit) as ended:
        TOOL['main'](['--workers', '-1'])
    assert ended.value.code == 2
    error = capsys.readouterr().err
    assert error.count('\n') == 1 and '--workers' in error


# --- the saved result ------------------------------------------------------------------------

@pytest.fixture(scope='module')
def saved():
    """Return the rig tuning study, as planned today, and its saved rows."""
    loaded = study.load_study(os.path.join(ROOT, TOOL['STUDY_FILE']))
    rows, _ = study.read_rows(os.path.join(ROOT, TOOL['SAVED_DIR'], study.RESULTS_FILE))
    return loaded, study.plan_runs(loaded), rows


def test_the_saved_runs_are_the_runs_of_todays_study_and_profile(saved):
    loaded, runs, rows = saved
    assert sorted(run.run_id for run in runs) == sorted(row['run_id'] for row in rows)
    assert all(row['status'] == 'ok' for row in rows)
    assert {entry.name for entry in loaded.controllers} == {'edobnc', 'arc', 'obcc'}
    # The same effort: as many runs, over as many gains, for every controller.
    assert len({len(entry.grid) for entry in loaded.controllers}) == 1
    assert len({len(values) for entry in loaded.controllers for _, values in entry.grid}) == 1


@pytest.mark.parametrize('saved_file, controllers', [
    (TOOL['BASELINES_FILE'], TOOL['BASELINES']), (TOOL['EDOBNC_FILE'], ('edobnc',))])
def test_the_saved_gains_are_what_the_saved_runs_give(saved, saved_file, controllers):
    loaded, _, rows = saved
    tuned = tuning.tuned_gains(loaded, rows, controllers)
    expected = {}
    for entry in tuned:
        expected.update(entry.gains)
    assert config.parse_params_file(os.path.join(ROOT, saved_file)) == expected
    with open(os.path.join(ROOT, saved_file), encoding='utf-8') as stream:
        assert stream.read() == tuning.overlay_text(loaded, tuned, _title(saved_file))


def _title(saved_file):
    with open(os.path.join(ROOT, saved_file), encoding='utf-8') as stream:
        return stream.readline()[2:].rstrip('\n')


def test_reproduce_runs_the_tuned_gains_on_the_rig_only():
    values = config.load_parameters()
    tuned = config.parse_params_file(config.tuned_file('rig'))
    assert set(tuned) <= {name for name in values if name.split('.')[0] in ('arc', 'obcc')}
    for controller in ('arc', 'obcc'):
        on_rig = variants.values_for(values, 'rig', controller)
        assert {name: on_rig[name] for name in tuned} == tuned
        assert variants.values_for(values, 'ideal', controller) == values
    edobnc = variants.values_for(values, 'rig', 'edobnc')
    assert edobnc == values                                     # the paper's gains
    tuned_edobnc = variants.values_for(values, 'rig', 'edobnc_tuned')
    assert variants.controller_of('edobnc_tuned') == 'edobnc'
    assert {name: tuned_edobnc[name] for name in ('controller.k', 'controller.c1',
                                                  'controller.c3')} == \
        config.parse_params_file(config.tuned_file('rig_edobnc'))
