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

"""A study file's structure (study/spec.py's STUDY_SCHEMA): the schema, its messages, order."""

import glob
import os
import subprocess
import sys

from edob_hydraulics import study
from edob_hydraulics.core import config
from edob_hydraulics.study import spec
import jsonschema
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STUDIES = sorted(glob.glob(os.path.join(ROOT, 'params', 'studies', '*.yaml')))
SEARCH = ('controllers: [arc]\nsearch: {seed: 1, trials: 4, generation: 2, '
          'objective: rms_error_m, parameters: {arc: {arc.k1: %s}}}\n')

# Every keyword STUDY_SCHEMA may use: those whose failure spec words, the ones that only
# apply others, and the annotations of its own (``const``: only in an ``if``).
WORDED = {'type', 'additionalProperties', 'required', 'enum', 'minimum', 'exclusiveMinimum',
          'maxLength', 'minItems', 'minProperties', 'minLength', 'finite'}
APPLYING = {'properties', 'items', 'allOf', 'if', 'then', 'const', 'oneOf'}
ANNOTATIONS = {'$schema', 'title', 'expected', 'unknown', 'messages'}


def write(tmp_path, text, name='study.yaml'):
    """Write a study file; return its path."""
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


def refusal(tmp_path, text):
    """Return the message of the StudyError of ``text``, without the file's name."""
    path = write(tmp_path, text)
    with pytest.raises(study.StudyError) as caught:
        study.load_study(path)
    message = str(caught.value)
    assert message.startswith(f'{path}: ') and '\n' not in message, message
    return message[len(path) + 2:]


def keywords(schema):
    """Yield ``(keyword, its node)`` of every schema node of ``schema``."""
    if isinstance(schema, list):
        for item in schema:
            yield from keywords(item)
    elif isinstance(schema, dict):
        for key, value in schema.items():
            yield key, schema
            if key == 'properties':
                for item in value.values():
                    yield from keywords(item)
            elif key not in ANNOTATIONS:
                yield from keywords(value)


def test_the_schema_is_a_draft_2020_12_schema():
    jsonschema.Draft202012Validator.check_schema(spec.STUDY_SCHEMA)


def test_every_keyword_of_the_schema_has_its_wording():
    used = {key for key, _ in keywords(spec.STUDY_SCHEMA)}
    assert used - WORDED - APPLYING - ANNOTATIONS == set()
    for key, node in keywords(spec.STUDY_SCHEMA):
        if key == 'oneOf':
            assert 'oneOf' in node['messages']
        if key == 'enum':
            assert node['unknown']


@pytest.mark.parametrize('path', STUDIES, ids=os.path.basename)
def test_the_example_studies_meet_the_schema_as_any_validator_reads_it(path):
    # An editor or another tool reads STUDY_SCHEMA without spec's keyword and types.
    validator = jsonschema.Draft202012Validator(spec.STUDY_SCHEMA)
    assert [error.message for error in validator.iter_errors(config._read_yaml(path))] == []


@pytest.mark.parametrize('text, expected', [
    ('controllers: [arc]\nbase: [1]\n', 'base: expected a mapping, not a list'),
    ('controllers: [arc]\nbase: 0\n', 'base: expected a mapping, not a number'),
    ('controllers: [arc]\nmetrics: []\n',
     'metrics: expected a non-empty list of metric names, not an empty one'),
    ('controllers: [arc]\nbase: {durration: 1.0}\n',
     "base.durration: unknown key (did you mean 'duration'?) (known: duration, params_file, "
     'set)'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, parameters: {}}}\n',
     'vary.monte_carlo.samples: missing'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: -1, samples: 1, parameters: {}}}\n',
     'vary.monte_carlo.seed: -1 is below 0'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1.0, samples: 1, parameters: {}}}\n',
     'vary.monte_carlo.seed: expected an integer, not a number'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 1, parameters: '
     '{load.coulomb_friction: {distribution: normal, mean: 1.0, std: 0}}}}\n',
     'vary.monte_carlo.parameters.load.coulomb_friction.std: 0 must be above 0'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 1, parameters: '
     '{load.coulomb_friction: {distributio: normal, mean: 1.0, std: 1.0}}}}\n',
     'vary.monte_carlo.parameters.load.coulomb_friction.distributio: unknown key '
     "(did you mean 'distribution'?) (known: distribution, low, high, mean, std)"),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 1, parameters: '
     '{load.coulomb_friction: {distribution: uniform, low: 1.0, high: 2.0, std: 1.0}}}}\n',
     'vary.monte_carlo.parameters.load.coulomb_friction.std: unknown key (known: '
     'distribution, low, high)'),
    ('controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 1, parameters: '
     '{load.coulomb_friction: {distribution: [uniform], low: 1.0, high: 2.0}}}}\n',
     'vary.monte_carlo.parameters.load.coulomb_friction.distribution: unknown distribution '
     "(did you mean 'uniform'?) (known: uniform, log_uniform, normal)"),
    ('name: ' + 'n' * 81 + '\ncontrollers: [arc]\n',
     'name: a string of 81 characters, longer than the bound of 80'),
    ('controllers: [arc]\nbase: {duration: .inf}\n', 'base.duration: must be finite, got inf'),
    ('controllers: [arc]\nbase: {duration: -1' + '0' * 400 + '}\n',
     'base.duration: must be finite, got -inf'),
    ('controllers: [arc]\nbase: {params_file: ""}\n',
     'base.params_file: expected a file name, not an empty one'),
    ('controllers: [arc]\nbest: {}\n', 'best: expected exactly one of minimise or maximise'),
    ('controllers: [arc]\nbest: {minimise: rms_error_m, subject_to: {rms_error_m: {}}}\n',
     'best.subject_to.rms_error_m: expected min, max or both'),
    ('controllers: [1]\n', 'controllers[0]: expected a controller name, not a number'),
    (SEARCH % '{low: 1, high: 2.5, int: true}',
     'search.parameters.arc.arc.k1.high: expected an integer (int: true), not a number'),
    (SEARCH % '{low: 1, high: 2, log: 1}',
     'search.parameters.arc.arc.k1.log: expected true or false, not a number'),
    (SEARCH.replace('seed: 1', 'seed: 1, sampler: [tpe]') % '{low: 1.0, high: 2.0}',
     'search.sampler: unknown sampler (known: tpe, cmaes)'),
], ids=lambda value: value[:40] if isinstance(value, str) and '\n' in value else None)
def test_a_structural_error_is_worded_as_the_checks_word_it(tmp_path, text, expected):
    assert refusal(tmp_path, text) == expected


@pytest.mark.parametrize('first, second', [
    ('metrics: []\n', 'base: {duration: -1.0}\n'),
    ('vary: {grid: 5}\n', 'best: [1]\n'),
    ('name: 5\n', 'description: 6\n'),
])
def test_the_first_error_in_the_file_is_the_one_reported(tmp_path, first, second):
    ahead, behind = (refusal(tmp_path, 'controllers: [arc]\n' + one + other)
                     for one, other in ((first, second), (second, first)))
    assert ahead.startswith(first.split(':')[0])
    assert behind.startswith(second.split(':')[0])


def test_a_mapping_is_refused_before_its_values(tmp_path):
    # Its unknown key before the values it holds, wherever in it that key is.
    assert refusal(tmp_path, 'controllers: [arc]\nvary: {grid: 5, gird: 1}\n').startswith(
        "vary.gird: unknown key (did you mean 'grid'?)")
    assert refusal(tmp_path, 'controllers: [arc]\nvary: {monte_carlo: {seed: 1.5, samples: '
                             '1}}\n') == 'vary.monte_carlo.parameters: missing'


def test_a_long_key_is_named_by_its_length_unless_made_of_known_names(tmp_path):
    secret = 'c' * 90 + 'SECRET'
    message = refusal(tmp_path, f'controllers: {{{secret}: {{gain: 1}}}}\n')
    assert message == (f'<a key of {len(f"controllers.{secret}.gain")} characters>: unknown key '
                       '(known: set, grid)')
    message = refusal(tmp_path, f'controllers: [arc]\nvary: {{grid: {{{secret}: 5}}}}\n')
    assert 'SECRET' not in message and message.startswith('<a key of 106 characters>: ')
    # 82 characters, every name known: shown whole.
    name = 'load.solenoid_off_values.hysteresis_force'
    message = refusal(tmp_path, 'controllers: [arc]\nvary: {monte_carlo: {seed: 1, samples: 1, '
                                f'parameters: {{{name}: {{distribution: gauss}}}}}}}}\n')
    assert message.startswith(f'vary.monte_carlo.parameters.{name}.distribution: unknown '
                              'distribution')


def test_jsonschema_is_imported_when_a_study_is_first_read():
    # Every edob-sim command imports the study package; only a study needs jsonschema.
    code = ('import sys\nfrom edob_hydraulics.cli import sim\n'
            "assert 'jsonschema' not in sys.modules\n"
            'from edob_hydraulics.study import spec\nspec._validator()\n'
            "assert 'jsonschema' in sys.modules\n")
    subprocess.run([sys.executable, '-c', code], check=True, cwd=ROOT, timeout=120)
