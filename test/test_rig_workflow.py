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
A rig's whole workflow, end to end on the emulator (docs/RIG_WORKFLOW.md).

Record an excitation on the bench (edob-run --plant bench: bench_emulator plays the rig),
fit its twin (edob-sim identify), tune on the twin (edob-sim sweep --profile
twin/profile.yaml, which writes tuned.yaml), run the tuned gains on the bench (edob-run
--params tuned.yaml) and evaluate that bag (edob-evaluate). Short durations: this checks the
chain and what each step hands the next, not the quality of a fit, nor the loop's timing
(a loaded machine may judge a bench run not valid, exit 1; its bag is still whole enough).
"""

import json
import os
import subprocess
import sys

from edob_hydraulics.core import config
import pytest
import yaml

pytestmark = pytest.mark.ros

BIN = os.path.dirname(sys.executable)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RIG_PARAMS = os.path.join(ROOT, 'params', 'rig.yaml')
TIMEOUT = 240.0          # [s] of any one step
RECORD_SECONDS = 9.0     # [s] of multisine on the bench
RUN_SECONDS = 3.0        # [s] of the tuned run
STUDY = {
    'name': 'twin_tuning',
    'description': 'EDOBNC k on the identified twin (the workflow test: two short runs).',
    'base': {'duration': 2.0, 'set': {'trajectory.kind': 'slow'}},
    'controllers': {'edobnc': {'grid': {'controller.k': [250.0, 400.0]}}},   # not Table 2's
    'metrics': ['last_cycle_rms_error_m', 'valve_saturated_fraction'],
    'best': {'minimise': 'last_cycle_rms_error_m',
             'subject_to': {'valve_saturated_fraction': {'max': 0.5}}},
}


def _run(command, allowed=(0,)):
    done = subprocess.run(command, capture_output=True, text=True, timeout=TIMEOUT,
                          start_new_session=True, check=False)
    assert done.returncode in allowed, (command, done.returncode, done.stdout[-3000:],
                                        done.stderr[-3000:])
    return done


def _bag(out):
    for directory, names, _ in os.walk(out):
        for name in names:
            if name.endswith('_bag'):
                return os.path.join(directory, name)
    raise AssertionError(f'no bag under {out}')


def test_record_identify_tune_run_evaluate(tmp_path, ros_domain):
    bench = [os.path.join(BIN, 'edob-run'), '--plant', 'bench', '--profile', 'rig',
             '--params', RIG_PARAMS, '--domain-id', str(ros_domain)]
    # 1-2. record an excitation on the (emulated) rig: the direct loop, whose bag is whole
    # on a loaded host (a topic loop's loses runs of samples there)
    _run(bench + ['--loop', 'direct', '--trajectory', 'multisine', '--duration',
                  str(RECORD_SECONDS),
                  '--out', str(tmp_path / 'record')], allowed=(0, 1))
    recorded = _bag(tmp_path / 'record')
    # 3. its twin
    _run([os.path.join(BIN, 'edob-sim'), 'identify', recorded, '--out', str(tmp_path / 'twin')])
    profile = tmp_path / 'twin' / 'profile.yaml'
    assert config.load_parameters([config.profile_file(str(profile))])
    # 4. tune on the twin
    study_file = tmp_path / 'twin_tuning.yaml'
    study_file.write_text(yaml.safe_dump(STUDY), encoding='utf-8')
    _run([os.path.join(BIN, 'edob-sim'), 'sweep', str(study_file), '--profile', str(profile),
          '--out', str(tmp_path / 'tune'), '--workers', '0', '--no-progress'])
    tuned_file = tmp_path / 'tune' / 'tuned.yaml'
    tuned = yaml.safe_load(tuned_file.read_text(encoding='utf-8'))
    (gain,) = [section['ros__parameters']['controller']['k'] for section in tuned.values()]
    assert gain in STUDY['controllers']['edobnc']['grid']['controller.k']
    # 5. the tuned gains on the rig
    _run(bench + ['--params', str(tuned_file), '--duration', str(RUN_SECONDS),
                  '--out', str(tmp_path / 'tuned_run')], allowed=(0, 1))
    ran = _bag(tmp_path / 'tuned_run')
    # the run's params file (what edob-run gave the nodes) holds the tuned gain
    run_params = yaml.safe_load(
        (tmp_path / 'tuned_run' / 'edobnc' / 'run_params.yaml').read_text(encoding='utf-8'))
    assert _values_of(run_params, 'k') == [gain]
    # 6. evaluate the tuned run's bag
    _run([os.path.join(BIN, 'edob-evaluate'), ran, '--out', str(tmp_path / 'evaluation')])
    metrics = json.loads((tmp_path / 'evaluation' / 'metrics.json').read_text())
    assert metrics['bag'] and metrics['controller_law']


def _values_of(tree, key):
    """Return every value of ``key`` in a nested params tree (its controller section's)."""
    found = []
    for name, value in tree.items():
        if isinstance(value, dict):
            found += _values_of(value, key)
        elif name == key:
            found.append(value)
    return found
