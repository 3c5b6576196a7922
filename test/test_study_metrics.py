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

"""The study's metrics path (metrics.scalar_summary) against metrics.summary and edob-sim run."""

import json
import math
import os

from edob_hydraulics import study
from edob_hydraulics.cli import sim
from edob_hydraulics.core import config, laws, metrics, simulation
from edob_hydraulics.study import spec
import pytest

DURATION = 0.6   # [s] simulated


SCENARIOS = {'ideal_slow': (None, {'load.solenoid_on': True, 'trajectory.kind': 'slow'}),
             # sensors, noise, valve dynamics, and a complete cycle before the last
             'rig_fast': ('rig', {'trajectory.kind': 'fast',
                                  'trajectory.fast_angular_frequency': 20.0})}


@pytest.mark.parametrize('controller, scenario', [(name, 'rig_fast') for name in laws.names()]
                         + [('edobnc', 'ideal_slow'), ('pi', 'ideal_slow')])
def test_scalar_metrics_equal_the_summary(controller, scenario):
    profile, overrides = SCENARIOS[scenario]
    files = [config.profile_file(profile)] if profile else None
    values = config.load_parameters(files, overrides)
    run = simulation.simulate(values, controller, DURATION)
    full = metrics.summary(run)
    assert set(metrics.SCALAR_METRICS) == set(spec.METRICS)
    fast = metrics.scalar_summary(run)
    for name in metrics.SCALAR_METRICS:
        assert fast[name] == full[name] or (math.isnan(fast[name]) and math.isnan(full[name])), \
            (controller, name, fast[name], full[name])
    assert fast['finite'] is full['finite']
    only = metrics.scalar_summary(run, ('rms_error_m', 'min_pressure_pa'))
    assert set(only) == {'rms_error_m', 'min_pressure_pa', 'finite'}


def test_an_unknown_scalar_metric_is_refused():
    values = config.load_parameters()
    run = simulation.simulate(values, 'pi', 0.01)
    with pytest.raises(KeyError, match='not a scalar metric: per_cycle'):
        metrics.scalar_summary(run, ('per_cycle',))


def test_a_study_row_equals_edob_sim_run(tmp_path, capsys):
    path = tmp_path / 'one.yaml'
    path.write_text(f'controllers: [edobnc]\nbase: {{duration: {DURATION}, set: '
                    '{load.solenoid_on: true, trajectory.kind: slow, controller.k: 320.0}}\n'
                    f'metrics: [{", ".join(spec.METRICS)}]\n', encoding='utf-8')
    loaded = study.load_study(str(path))
    row = study.run_one(study.plan_runs(loaded)[0])
    assert row['status'] == 'ok', row['reason']
    out = str(tmp_path / 'run')
    assert sim.main(['run', '--controller', 'edobnc', '--duration', str(DURATION), '--out', out,
                     '--scenario', 'on_slow', '--set', 'controller.k=320.0']) == 0
    capsys.readouterr()
    with open(os.path.join(out, 'metrics.json'), encoding='utf-8') as stream:
        expected = json.load(stream)
    for name in spec.METRICS:
        assert row['metrics'][name] == pytest.approx(expected[name], rel=1e-12, abs=0.0), name
