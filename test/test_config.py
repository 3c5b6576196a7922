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

"""Parameter files, the schema and --set parsing (core/config.py)."""

import os

from edob_hydraulics.core import config
import pytest


@pytest.fixture(scope='module')
def schema():
    """Return the package schema."""
    return config.load_schema()


@pytest.fixture(scope='module')
def defaults():
    """Return the validated defaults."""
    return config.load_parameters()


def write_params(tmp_path, text, name='params.yaml'):
    """Write a params file; return its path."""
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


def test_every_schema_entry_has_a_valid_default(schema, defaults):
    assert set(defaults) == set(schema)
    for name, spec in schema.items():
        assert config.check_value(spec, defaults[name]) == defaults[name]


def test_yaml_1_2_floats_are_doubles(defaults):
    assert isinstance(defaults['observer.k11'], float)
    assert defaults['observer.k11'] == pytest.approx(4.0e10)
    assert isinstance(defaults['hydraulics.bulk_modulus'], float)


def test_describe_names_unit_and_range(schema):
    text = schema['cylinder.mass'].describe()
    assert '[kg]' in text and 'range' in text


def test_params_file_overrides_defaults(tmp_path):
    path = write_params(tmp_path, section('/**', ['cylinder:', '  mass: 250.0'])
                        + section('edob_observer', ['observer:', '  k13: 1.0e6']))
    values = config.load_parameters(path)
    assert values['cylinder.mass'] == 250.0
    assert values['observer.k13'] == 1.0e6


def section(name, body):
    """Return a params-file section ``name`` holding ``body`` (indented YAML lines)."""
    return f'{name}:\n  ros__parameters:\n' + ''.join(f'    {line}\n' for line in body)


@pytest.mark.parametrize('text, culprits', [
    (section('/**', ['cylinder:', '  mas: 200.0']), ['unknown parameter', 'cylinder.mas']),
    (section('/**', ['cylinder:', '  mass: heavy']), ['cylinder.mass', 'expected a double']),
    (section('/**', ['cylinder:', '  mass: 200']), ['cylinder.mass', 'integer']),
    (section('/**', ['cylinder:', '  mass: -1.0']), ['cylinder.mass', 'outside']),
    (section('plant_sim', ['sensors.adc_bits: 16.0']), ['sensors.adc_bits', 'integer']),
    (section('plant_sim', ['load:', '  solenoid_on: 1']), ['load.solenoid_on', 'true or false']),
    (section('cascade_controller', ['controller:', '  acceleration_source: guessed']),
     ['controller.acceleration_source', 'not one of']),
    (section('plant_sim', ['cylinder:', '  mass: 200.0']),
     ['cylinder.mass', "belongs in section '/**'"]),
    (section('/**', ['observer:', '  k11: 1.0']), ['observer.k11', 'edob_observer']),
    (section('no_such_node', ['sample_time: 0.001']), ['unknown node section', 'no_such_node']),
    ('/**:\n  parameters:\n    sample_time: 0.001\n', ['ros__parameters']),
    ('/**: [unclosed', ['not valid YAML']),
])
def test_bad_params_file_names_the_culprit(tmp_path, text, culprits):
    path = write_params(tmp_path, text)
    with pytest.raises(config.ParameterError) as error:
        config.load_parameters(path)
    message = str(error.value)
    assert path in message
    for culprit in culprits:
        assert culprit in message


def test_missing_params_file_names_it(tmp_path):
    path = os.path.join(str(tmp_path), 'absent.yaml')
    with pytest.raises(config.ParameterError, match='absent.yaml'):
        config.load_parameters(path)


@pytest.mark.parametrize('overrides, culprits', [
    (['hydraulics.supply_pressure=5.0e6', 'hydraulics.tank_pressure=6.0e6'],
     ['hydraulics.tank_pressure', 'supply_pressure']),
    (['cylinder.dead_volume_rod=1.0e-3'], ['cylinder.dead_volume_rod', 'annulus_area * stroke']),
    (['cylinder.annulus_area=6.0e-3', 'cylinder.dead_volume_rod=0.01'],
     ['cylinder.annulus_area', 'piston_area']),
    (['initial_position=0.8'], ['initial_position', '[0, 0.7]']),
    (['observer.disturbance_min=0.0', 'observer.disturbance_max=0.0'],
     ['observer.disturbance_min', 'disturbance_max']),
])
def test_consistency_rules_name_the_culprits(overrides, culprits):
    with pytest.raises(config.ParameterError) as error:
        config.load_parameters(overrides=overrides)
    for culprit in culprits:
        assert culprit in str(error.value)


def test_consistency_checks_only_present_parameters():
    config.check_consistency({'hydraulics.tank_pressure': 1.0e5})


@pytest.mark.parametrize('text, name, value', [
    ('cylinder.mass=300', 'cylinder.mass', 300.0),
    ('cylinder.mass = 300.5', 'cylinder.mass', 300.5),
    ('observer.k11=4e10', 'observer.k11', 4.0e10),
    ('load.solenoid_on=false', 'load.solenoid_on', False),
    ('load.solenoid_on=True', 'load.solenoid_on', True),
    ('sensors.adc_bits=12', 'sensors.adc_bits', 12),
    ('trajectory.kind=fast', 'trajectory.kind', 'fast'),
    ('trajectory.csv_file=/tmp/a b.csv', 'trajectory.csv_file', '/tmp/a b.csv'),
])
def test_set_parsing(schema, text, name, value):
    parsed_name, parsed = config.parse_assignment(text, schema)
    assert parsed_name == name
    assert parsed == value
    assert type(parsed) is type(value)


@pytest.mark.parametrize('text, culprits', [
    ('cylinder.mass', ['expected name=value']),
    ('mass=200.0', ["'mass'", 'did you mean cylinder.mass']),
    ('no.such=1.0', ["'no.such'"]),
    ('cylinder.mass=heavy', ['cylinder.mass', 'expected a double']),
    ('cylinder.mass=0.0', ['cylinder.mass', 'outside']),
    ('sensors.adc_bits=2.5', ['sensors.adc_bits', 'integer']),
    ('load.solenoid_on=maybe', ['load.solenoid_on', 'true or false']),
    ('trajectory.kind=zigzag', ['trajectory.kind', 'not one of']),
    ('cylinder.mass=.nan', ['cylinder.mass', 'finite']),
])
def test_bad_set_names_the_culprit(schema, text, culprits):
    with pytest.raises(config.ParameterError) as error:
        config.parse_assignment(text, schema)
    for culprit in culprits:
        assert culprit in str(error.value)


def test_override_mapping_is_validated():
    values = config.load_parameters(overrides={'cylinder.mass': 300})
    assert values['cylinder.mass'] == 300.0
    with pytest.raises(config.ParameterError, match='unknown parameter'):
        config.load_parameters(overrides={'cylinder.mas': 300.0})


def test_node_parameters_are_those_it_uses(schema):
    names = config.node_parameters(schema, 'edob_observer')
    assert 'observer.k13' in names
    assert 'pi.kp' not in names
