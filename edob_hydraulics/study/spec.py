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
The study file: parse and validate it into a Study.

A study file (YAML) names the base scenario, the controllers, what to vary and what to
collect::

    name: gain_tuning                  # optional; default: the file's name
    description: ...                   # optional, copied into REPORT.md
    base:                              # the scenario every run starts from
      duration: 10.0                   # [s] simulated per run (default 40)
      params_file: my_rig.yaml         # optional ROS params file, relative to the study file
      set: {load.solenoid_on: true, trajectory.kind: slow}   # as edob-sim --set
    controllers:                       # a list of names, or a mapping name -> {set, grid}
      arc: {grid: {arc.k1: [100.0, 200.0]}}   # a grid of this controller only
      obcc: {set: {obcc.kf: 600.0}}
    vary:
      grid: {hydraulics.supply_pressure: [2.0e7, 2.5e7]}   # every controller; lists of values
      monte_carlo:
        seed: 1                        # numpy Generator seed: the same draws everywhere
        samples: 20                    # draws; every grid point of every controller runs each
        parameters:
          hydraulics.bulk_modulus: {distribution: uniform, low: 7.0e8, high: 1.3e9}
          cylinder.leakage_coefficient: {distribution: log_uniform, low: 1.0e-14, high: 1.0e-12}
          load.coulomb_friction: {distribution: normal, mean: 2500.0, std: 250.0}
    metrics: [rms_error_m, max_abs_error_m, valve_saturated_fraction]   # of METRICS
    best:                              # the best run under a constraint, for tuning
      minimise: rms_error_m            # or maximise:
      subject_to: {valve_saturated_fraction: {max: 0.01}}

A study may instead search (``search``: ``study.search``, with optuna): each controller gets
its own optuna study with the same sampler, seed and budget, none with a hand-picked start,
in place of ``vary`` and ``best``::

    search:
      sampler: tpe                     # or cmaes (default tpe)
      seed: 1                          # the sampler's seed: the same trials on any scheduler
      trials: 24                       # the budget of each controller
      generation: 4                    # trials asked, run as one batch, then told; divides trials
      objective: rms_error_m           # a collected metric, minimised
      constraints: {valve_command_hf_rms_v: {max: 0.5}}   # optional: metric <= max
      parameters:                      # per controller of the study: every one is searched
        arc: {arc.k1: {low: 50.0, high: 800.0, log: true}, arc.k2: {low: 1.0e4, high: 1.0e5}}
        obcc: {obcc.kf: {low: 100.0, high: 2000.0, int: true}}

The file's structure (its keys, their types, enums and bounds) is STUDY_SCHEMA, a JSON
Schema (Draft 2020-12) checked with jsonschema, its first error in the file's order; every
parameter name and value is then checked against params/schema.yaml exactly as
``edob-sim --set`` checks it (``core.config``). Every error is a StudyError naming the file
and the key (``study.yaml: vary.grid.observer.k11: -3.0 is outside [0, 1e+14]``), never
quoting the file beyond the key. A normal distribution is truncated to ``low``/``high``
(default: the parameter's range) by drawing again.
"""

import dataclasses
import functools
import hashlib
import math
import os
from typing import Any, cast, Iterator, Mapping, NoReturn, Sequence

from edob_hydraulics.core import config, laws
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.core.laws import loop
from edob_hydraulics.core.metrics import SCALAR_METRICS
from edob_hydraulics.study.errors import StudyError

DEFAULT_DURATION = 40.0  # [s] four cycles of the slow reference, as edob-sim run
MAX_RUNS = 1_000_000     # a plan larger than this is refused
_SHOWN_STRING = 80       # [characters] of a string value shown in a message

# The scalar metrics a study can collect: core.metrics' one list (its comment says what
# each is; SI units in the names).
METRICS = SCALAR_METRICS
DEFAULT_METRICS = ('rms_error_m', 'max_abs_error_m', 'valve_saturated_fraction')

DISTRIBUTIONS = {'uniform': ('low', 'high'), 'log_uniform': ('low', 'high'),
                 'normal': ('mean', 'std')}
_NORMAL_BOUNDS = ('low', 'high')
SAMPLERS = ('tpe', 'cmaes')
_SEARCHED_TYPES = ('double', 'integer')

Pairs = tuple[tuple[str, Any], ...]   # ((name, value), ...): overrides, in the file's order
Grid = tuple[tuple[str, tuple[Any, ...]], ...]   # ((name, (value, ...)), ...)


@dataclasses.dataclass(frozen=True)
class Distribution:
    """A Monte Carlo distribution of one double parameter (bounds in its SI unit)."""

    kind: str
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None


@dataclasses.dataclass(frozen=True)
class MonteCarlo:
    """Monte Carlo draws: ``samples`` rows of ``parameters`` from a Generator seeded ``seed``."""

    seed: int
    samples: int
    parameters: tuple[tuple[str, Distribution], ...]   # in the file's order


@dataclasses.dataclass(frozen=True)
class ControllerSpec:
    """One controller of a study, with the overrides and the grid of its own."""

    name: str
    overrides: Pairs = ()
    grid: Grid = ()


@dataclasses.dataclass(frozen=True)
class Best:
    """Which run is best: ``metric`` minimised (or maximised) subject to bounds on metrics."""

    metric: str
    minimise: bool
    constraints: tuple[tuple[str, float | None, float | None], ...] = ()   # (metric, low, high)

    def admits(self, values: Mapping[str, Any]) -> bool:
        """Return whether the metrics ``values`` meet every constraint."""
        for name, low, high in self.constraints:
            value = values.get(name)
            if value is None or (low is not None and value < low) or (
                    high is not None and value > high):
                return False
        return True

    def describe(self) -> str:
        """Return the criterion in words, e.g. ``lowest rms_error_m with ... <= 0.01``."""
        text = f'{"lowest" if self.minimise else "highest"} {self.metric}'
        bounds = []
        for name, low, high in self.constraints:
            if low is not None:
                bounds.append(f'{name} >= {low:g}')
            if high is not None:
                bounds.append(f'{name} <= {high:g}')
        return text + (' with ' + ' and '.join(bounds) if bounds else '')


@dataclasses.dataclass(frozen=True)
class SearchParameter:
    """The range a search samples one parameter from (in its SI unit)."""

    low: float
    high: float
    log: bool = False       # sampled uniformly in log(value)
    integer: bool = False   # integer values only (``int: true``)


@dataclasses.dataclass(frozen=True)
class Search:
    """
    A seeded search of each controller's parameters (``study.search`` runs it).

    Attributes
    ----------
    sampler : str
        One of SAMPLERS.
    seed, trials, generation : int
        The sampler's seed, the trials per controller, the trials asked per generation.
    objective : str
        The metric minimised.
    constraints : tuple
        ``((metric, bound), ...)``: a trial is feasible when every metric <= its bound.
    parameters : tuple
        ``((controller, ((name, SearchParameter), ...)), ...)``, in the study's order.

    """

    sampler: str
    seed: int
    trials: int
    generation: int
    objective: str
    constraints: tuple[tuple[str, float], ...]
    parameters: tuple[tuple[str, tuple[tuple[str, SearchParameter], ...]], ...]

    def of(self, controller: str) -> tuple[tuple[str, SearchParameter], ...]:
        """Return ``((name, SearchParameter), ...)`` searched for ``controller``."""
        return dict(self.parameters).get(controller, ())

    def feasible(self, values: Mapping[str, Any]) -> bool:
        """Return whether the metrics ``values`` meet every constraint (a missing one: not)."""
        return all(values.get(name) is not None and values[name] <= bound
                   for name, bound in self.constraints)

    def to_json(self) -> dict[str, Any]:
        """Return the search as a JSON-ready dictionary."""
        return {'sampler': self.sampler, 'seed': self.seed, 'trials': self.trials,
                'generation': self.generation, 'objective': self.objective,
                'constraints': {name: {'max': bound} for name, bound in self.constraints},
                'parameters': {controller: {name: dataclasses.asdict(item)
                                            for name, item in searched}
                               for controller, searched in self.parameters}}


@dataclasses.dataclass(frozen=True)
class Study:
    """A validated study (see the module's docstring for the file it comes from)."""

    path: str
    name: str
    description: str
    duration: float
    params_file: str | tuple[str, ...] | None   # with_profile: a tuple of files
    params_file_sha256: str | None
    overrides: Pairs
    controllers: tuple[ControllerSpec, ...]
    grid: Grid
    monte_carlo: MonteCarlo | None
    metrics: tuple[str, ...]
    best: Best | None
    search: Search | None = None

    def varied(self, controller: str | None = None) -> list[str]:
        """Return the names of the varied parameters (of ``controller``, or of any)."""
        names = [name for name, _ in self.grid]
        for entry in self.controllers:
            if controller is None or entry.name == controller:
                names += [name for name, _ in entry.grid if name not in names]
        if self.monte_carlo is not None:
            names += [name for name, _ in self.monte_carlo.parameters]
        for entry in self.controllers:
            if self.search is not None and controller in (None, entry.name):
                names += [name for name, _ in self.search.of(entry.name) if name not in names]
        return names

    def to_json(self) -> dict[str, Any]:
        """Return the study as a JSON-ready dictionary (written as study.json)."""
        body = {
            'name': self.name, 'description': self.description, 'study_file': self.path,
            'duration_s': self.duration, 'params_file': self.params_file,
            'params_file_sha256': self.params_file_sha256,
            'set': dict(self.overrides),
            'controllers': {entry.name: {'set': dict(entry.overrides),
                                         'grid': {name: list(values)
                                                  for name, values in entry.grid}}
                            for entry in self.controllers},
            'grid': {name: list(values) for name, values in self.grid},
            'monte_carlo': None if self.monte_carlo is None else {
                'seed': self.monte_carlo.seed, 'samples': self.monte_carlo.samples,
                'parameters': {name: {key: value for key, value
                                      in dataclasses.asdict(distribution).items()
                                      if value is not None}
                               for name, distribution in self.monte_carlo.parameters}},
            'metrics': list(self.metrics),
            'best': None if self.best is None else {
                'metric': self.best.metric, 'minimise': self.best.minimise,
                'constraints': [list(item) for item in self.best.constraints]},
        }
        if self.search is not None:   # absent otherwise: a grid study's content hash is kept
            body['search'] = self.search.to_json()
        return body


# --- the structure: a JSON Schema (Draft 2020-12) -------------------------------------------
#
# What a schema can say is said here: the keys of each mapping, which are required, the
# types, the enums, the numeric bounds, the sections of two forms. Three annotations of this
# file's own (JSON Schema ignores them) word the messages as the checks always have:
# ``expected`` (``expected EXPECTED, not a list``), ``unknown`` (``unknown sampler``) and
# ``messages`` (one per failing keyword); one keyword of its own, ``finite``, refuses inf and
# nan. What it cannot say, the Python below checks: parameter names and values against
# params/schema.yaml, controller names, the metrics collected, low below high, overlaps, the
# size of the plan.

def _number(**bounds: float) -> dict[str, Any]:
    return {'type': 'number', 'finite': True, **bounds}


def _integer(low: int) -> dict[str, Any]:
    return {'type': 'integer', 'minimum': low}


def _mapping(properties: dict[str, Any], required: Sequence[str] = (), nullable: bool = False,
             **more: Any) -> dict[str, Any]:
    """Return the schema of a mapping of the keys ``properties`` (null: as if absent)."""
    schema = {'type': ['object', 'null'] if nullable else 'object', **more,
              'properties': properties, 'additionalProperties': False}
    return dict(schema, required=list(required)) if required else schema


def _entries(expected: str, entry: dict[str, Any], nullable: bool = False,
             non_empty: bool = False) -> dict[str, Any]:
    """Return the schema of a mapping of names (checked in Python) to ``entry``."""
    schema = {'type': ['object', 'null'] if nullable else 'object', 'expected': expected,
              'additionalProperties': entry}
    return dict(schema, minProperties=1) if non_empty else schema


def _drawn_as(kind: str) -> dict[str, Any]:
    """Return the schema a distribution of ``kind`` meets (as ``if``/``then``)."""
    fields = DISTRIBUTIONS[kind] + (_NORMAL_BOUNDS if kind == 'normal' else ())
    return {'if': {'type': 'object', 'required': ['distribution'],
                   'properties': {'distribution': {'const': kind}}},
            'then': _mapping({'distribution': {}, **{field: _DRAWN[field] for field in fields}},
                             required=DISTRIBUTIONS[kind])}


# The fields of a distribution (low, high and mean: checked as values of the parameter drawn).
_DRAWN = {'low': {}, 'high': {}, 'mean': {}, 'std': _number(exclusiveMinimum=0.0)}
_OVERRIDES = {'type': ['object', 'null'], 'expected': 'a mapping of parameter names to values'}
_GRID = _entries('a mapping of parameter names to lists', nullable=True, entry={
    'type': 'array', 'minItems': 1, 'expected': 'a non-empty list of values'})
_MONTE_CARLO = _mapping({
    'seed': _integer(0),
    'samples': _integer(1),
    'parameters': _entries('a non-empty mapping of parameter names to distributions',
                           non_empty=True, entry={
                               'type': 'object', 'expected': 'a mapping with distribution',
                               'allOf': [_drawn_as(kind) for kind in DISTRIBUTIONS],
                               **_mapping({'distribution': {'enum': list(DISTRIBUTIONS),
                                                            'unknown': 'distribution'},
                                           **_DRAWN}, required=('distribution',))}),
}, required=('seed', 'samples', 'parameters'), nullable=True)
_BEST = _mapping({
    'minimise': {},   # a metric collected: Python
    'maximise': {},
    'subject_to': _entries('a mapping of metric names', nullable=True, entry=_mapping(
        {'min': _number(), 'max': _number()}, minProperties=1,
        messages={'minProperties': 'expected min, max or both'})),
}, nullable=True)
_BEST.update({'if': {'type': 'object'}, 'then': {
    'oneOf': [{'required': ['minimise']}, {'required': ['maximise']}],
    'messages': {'oneOf': 'expected exactly one of minimise or maximise'}}})
_INTEGER_BOUND = {'type': 'integer', 'expected': 'an integer (int: true)'}
_SEARCH = _mapping({
    'sampler': {'enum': list(SAMPLERS), 'unknown': 'sampler'},
    'seed': _integer(0),
    'trials': _integer(1),
    'generation': _integer(1),
    'objective': {},   # a metric collected: Python
    'constraints': _entries('a mapping of metric names', nullable=True,
                            entry=_mapping({'max': _number()}, required=('max',))),
    'parameters': _entries('a mapping of controller names', entry=_entries(
        'a non-empty mapping of parameter names to ranges', non_empty=True, entry={
            'type': 'object',
            'if': {'required': ['int'], 'properties': {'int': {'const': True}}},
            'then': {'properties': {'low': _INTEGER_BOUND, 'high': _INTEGER_BOUND}},
            **_mapping({'low': _number(), 'high': _number(), 'log': {'type': 'boolean'},
                        'int': {'type': 'boolean'}}, required=('low', 'high'))})),
}, required=('seed', 'trials', 'generation', 'objective', 'parameters'), nullable=True)
STUDY_SCHEMA = {
    '$schema': 'https://json-schema.org/draft/2020-12/schema',
    'title': 'edob_hydraulics study file',
    **_mapping({
        'name': {'type': 'string', 'maxLength': config.MAX_NAME_LENGTH},
        'description': {'type': 'string', 'maxLength': config.MAX_STRING_LENGTH},
        'base': _mapping({
            'duration': _number(exclusiveMinimum=0.0),
            'params_file': {'type': ['string', 'null'], 'minLength': 1,
                            'maxLength': config.MAX_STRING_LENGTH, 'expected': 'a file name'},
            'set': _OVERRIDES,
        }, nullable=True),
        'controllers': {
            'type': ['array', 'object'], 'minItems': 1, 'minProperties': 1,
            'expected': 'a non-empty list of controller names or a mapping of them',
            'items': {'type': 'string', 'expected': 'a controller name'},
            'additionalProperties': _mapping({'set': _OVERRIDES, 'grid': _GRID},
                                             nullable=True)},
        'vary': _mapping({'grid': _GRID, 'monte_carlo': _MONTE_CARLO}, nullable=True),
        'metrics': {'type': ['array', 'null'], 'minItems': 1,
                    'expected': 'a non-empty list of metric names',
                    'items': {'enum': list(METRICS), 'unknown': 'metric'}},
        'best': _BEST,
        'search': _SEARCH,
    }, required=('controllers',), expected='a mapping of study keys')}

_EXPECTED = {'object': 'a mapping', 'array': 'a list', 'string': 'a string',
             'number': 'a number', 'integer': 'an integer', 'boolean': 'true or false'}
_EMPTY = ('minItems', 'minProperties', 'minLength')   # failed by an empty value
_FIRST = {'type': 0, 'additionalProperties': 1, 'required': 2}   # then the rest, in order


def _finite(validator: Any, finite: bool, instance: Any, schema: Any) -> Iterator[Any]:
    """Yield the error of the keyword ``finite``: a number that is inf or nan."""
    from jsonschema.exceptions import ValidationError   # type: ignore[import-untyped]
    if finite and validator.is_type(instance, 'number') and not math.isfinite(
            _as_float(instance)):
        yield ValidationError('not finite')


@functools.lru_cache(maxsize=None)
def _validator() -> Any:
    """
    Return the jsonschema validator of STUDY_SCHEMA (imported when a study is first read).

    Draft 2020-12, with the keyword ``finite`` and an integer that is an int (1.0 is not,
    as a seed or a count must be).
    """
    import jsonschema   # type: ignore[import-untyped]
    base = jsonschema.Draft202012Validator
    checker = base.TYPE_CHECKER.redefine(
        'integer', lambda _, value: isinstance(value, int) and not isinstance(value, bool))
    return jsonschema.validators.extend(base, {'finite': _finite},
                                        type_checker=checker)(STUDY_SCHEMA)


def _as_float(value: Any) -> float:
    try:
        return float(value)
    except OverflowError:   # an integer beyond a double
        return math.inf if value > 0 else -math.inf


class _Checker:
    """Validation against the schemas, every error naming the study file and the key."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.schema = config.load_schema()
        self._loop_parameters: dict[str, set[str]] = {}

    def fail(self, key: str, what: str) -> NoReturn:
        raise StudyError(f'{self.path}: {key}: {what}' if key else f'{self.path}: {what}')

    def structure(self, raw: Any) -> None:
        """Refuse ``raw`` unless it has STUDY_SCHEMA's structure: its first error in the file."""
        errors = list(_validator().iter_errors(raw))
        if errors:
            order = _Order(raw)
            first = min(errors, key=lambda error: (order(error.absolute_path),
                                                   _FIRST.get(error.validator, len(_FIRST))))
            self.fail(*self._message(raw, first))

    def _message(self, raw: Any, error: Any) -> tuple[str, str]:
        """Return the key and the message of a jsonschema error, worded as the checks here."""
        key, names_known = '', True   # every name along the key one the checks know
        for node, step in _walk(raw, error.absolute_path):
            key += f'[{step}]' if isinstance(node, list) else f'.{step}' if key else str(step)
            names_known = names_known and (isinstance(node, list) or step in _KEYS
                                           or step in self.schema or step in laws.names())
        name, what = _worded(error)
        if name is not None:   # a key of the mapping at fault: missing (known) or unknown
            key = f'{key}.{name}' if key else str(name)
            names_known = names_known and error.validator == 'required'
        return key if names_known else _cut(key), what   # a long name not known: its length

    def parameter_name(self, key: str, name: Any) -> config.ParameterSpec:
        """Return the schema entry of ``name``; the error names ``key`` and the closest name."""
        if not isinstance(name, str) or name not in self.schema:
            self.fail(_cut(key), 'unknown parameter' + config.did_you_mean(name, self.schema))
        return self.schema[name]

    def parameter(self, key: str, name: str, value: Any) -> Any:
        """Return ``value`` checked as ``edob-sim --set name=value`` checks it."""
        spec = self.parameter_name(key, name)
        if isinstance(value, str) and len(value) > _SHOWN_STRING:
            self.fail(key, f'a string of {len(value)} characters (at most {_SHOWN_STRING})')
        if isinstance(value, (dict, list, tuple)) and spec.type != 'string_array':
            self.fail(key, f'expected one value, not {_kind(value)}')
        try:
            return config.check_value(spec, value, strict=False, quote=False)
        except ParameterError as error:
            message = str(error)
            if message.startswith(name + ': '):
                message = message[len(name) + 2:]
            self.fail(key, message)

    def overrides(self, key: str, value: Mapping[str, Any] | None) -> Pairs:
        """Return the ``((name, value), ...)`` of a mapping of parameter overrides."""
        return tuple((name, self.parameter(f'{key}.{name}', name, item))
                     for name, item in (value or {}).items())

    def grid(self, key: str, value: Mapping[str, list[Any]] | None) -> Grid:
        """Return the ``((name, (value, ...)), ...)`` of a grid mapping."""
        grid = []
        for name, values in (value or {}).items():
            where = f'{key}.{name}'
            self.parameter_name(where, name)
            checked = [self.parameter(f'{where}[{index}]', name, item)
                       for index, item in enumerate(values)]
            # One pass over a set: a checked value is a number, a bool, a string or a tuple
            # of strings, all hashable, and equal values hash alike (1 == 1.0, 0.0 == -0.0),
            # so the first repeat is the one the comparison with every earlier value finds.
            seen = set()
            for index, item in enumerate(checked):
                if item in seen:
                    self.fail(f'{where}[{index}]', 'repeats an earlier value')
                seen.add(item)
            grid.append((name, tuple(checked)))
        return tuple(grid)

    def loop_parameters(self, controller: str) -> set[str]:
        """Return the names of the parameters the nodes of ``controller``'s loop declare."""
        if controller not in self._loop_parameters:
            names: set[str] = set()
            # The simulated loop, as a study runs it; the recorder changes no result.
            for node in loop.loop(laws.controller(controller)):
                names |= set(config.node_parameters(self.schema, node.node))
            self._loop_parameters[controller] = names
        return self._loop_parameters[controller]

    def affects(self, key: str, name: str, controllers: Sequence[str]) -> None:
        """Refuse a varied parameter that no node of one of ``controllers``' loops reads."""
        for controller in controllers:
            if name not in self.loop_parameters(controller):
                self.fail(key, f'has no effect on controller {controller} (a parameter of '
                               f'{self.schema[name].section}); vary it under '
                               f'controllers.<name>.grid of the controllers it applies to')


def _worded(error: Any) -> tuple[Any, str]:
    """Return the key at fault in the mapping of ``error`` (None: none) and what is wrong."""
    schema, value, keyword = error.schema, error.instance, error.validator
    if keyword in schema.get('messages', {}):
        return None, schema['messages'][keyword]
    if keyword == 'type' or keyword in _EMPTY:
        kinds = [schema['type']] if isinstance(schema['type'], str) else schema['type']
        expected = schema.get('expected', _EXPECTED[kinds[0]])
        return None, f'expected {expected}, not ' + (
            'an empty one' if keyword in _EMPTY else _kind(value))
    if keyword == 'additionalProperties':
        known = list(schema['properties'])
        name = next(name for name in value if name not in schema['properties'])
        if not error.absolute_path:   # not a study file (yet): name none of its keys
            return None, ('not a study: a top-level key is not a study key'
                          + config.did_you_mean(name, known) + f' (known: {", ".join(known)})')
        return name, ('unknown key' + config.did_you_mean(name, known)
                      + f' (known: {", ".join(known)})')
    if keyword == 'required':
        return next(name for name in error.validator_value if name not in value), 'missing'
    if keyword == 'enum':
        return None, (f'unknown {schema["unknown"]}' + config.did_you_mean(value, schema['enum'])
                      + f' (known: {", ".join(schema["enum"])})')
    if keyword == 'minimum':
        return None, f'{value} is below {error.validator_value}'
    if keyword == 'exclusiveMinimum':
        return None, f'{value:g} must be above {error.validator_value:g}'
    if keyword == 'maxLength':
        return None, (f'a string of {len(value)} characters, longer than the bound of '
                      f'{error.validator_value}')
    if keyword == 'finite':
        return None, f'must be finite, got {_as_float(value)!r}'
    return None, f'invalid ({keyword})'   # a keyword STUDY_SCHEMA does not use


def _walk(raw: Any, path: Sequence[Any]) -> Iterator[tuple[Any, Any]]:
    """Yield ``(container, step)`` along ``path`` from the document ``raw``."""
    node = raw
    for step in path:
        yield node, step
        node = node[step]


class _Order:
    """The position of a path in the file: the index of each key and item along it."""

    def __init__(self, raw: Any) -> None:
        self.raw = raw
        self._indices: dict[int, dict[Any, int]] = {}   # id of a mapping: {key: index}

    def __call__(self, path: Sequence[Any]) -> tuple[int, ...]:
        positions = []
        for node, step in _walk(self.raw, path):
            if isinstance(node, dict):
                if id(node) not in self._indices:
                    self._indices[id(node)] = {name: index for index, name in enumerate(node)}
                step = self._indices[id(node)][step]
            positions.append(step)
        return tuple(positions)


def _keys(schema: Any) -> Iterator[str]:
    """Yield every key a mapping of ``schema`` names (at any depth)."""
    if isinstance(schema, dict):
        yield from schema.get('properties', {})
        for value in schema.values():
            yield from _keys(value)
    elif isinstance(schema, list):
        for value in schema:
            yield from _keys(value)


_KEYS = frozenset(_keys(STUDY_SCHEMA)) | frozenset(METRICS)   # the names a schema knows


def _kind(value: Any) -> str:
    if value is None:
        return 'null'
    if isinstance(value, bool):
        return 'a boolean'
    if isinstance(value, (int, float)):
        return 'a number'
    if isinstance(value, str):
        return 'a string'
    if isinstance(value, list):
        return 'a list'
    if isinstance(value, dict):
        return 'a mapping'
    return 'a value of another kind'


def _cut(text: str) -> str:
    return text if len(text) <= _SHOWN_STRING else f'<a key of {len(text)} characters>'


def _distribution(check: _Checker, key: str, name: str,
                  value: Mapping[str, Any]) -> Distribution:
    spec = check.parameter_name(key, name)
    if spec.type != 'double':
        check.fail(key, f'cannot draw a parameter of type {spec.type}; vary it in vary.grid')
    low, high = spec.range or (-math.inf, math.inf)
    numbers = {field: check.parameter(f'{key}.{field}', name, value[field])
               for field in ('low', 'high', 'mean') if field in value}
    if value['distribution'] == 'normal':
        bottom, top = numbers.get('low', low), numbers.get('high', high)
        if not bottom < top:
            check.fail(f'{key}.high', f'{top:g} must be above low ({bottom:g})')
        if not bottom <= numbers['mean'] <= top:
            check.fail(f'{key}.mean', f'{numbers["mean"]:g} is outside [{bottom:g}, {top:g}]')
        return Distribution('normal', low=numbers.get('low'), high=numbers.get('high'),
                            mean=numbers['mean'], std=float(value['std']))
    if not numbers['low'] < numbers['high']:
        check.fail(f'{key}.high', f'{numbers["high"]:g} must be above low '
                                  f'({numbers["low"]:g})')
    if value['distribution'] == 'log_uniform' and numbers['low'] <= 0.0:
        check.fail(f'{key}.low', f'{numbers["low"]:g} must be above 0 for a log-uniform '
                                 'distribution')
    return Distribution(value['distribution'], low=numbers['low'], high=numbers['high'])


def _monte_carlo(check: _Checker, value: Mapping[str, Any] | None) -> MonteCarlo | None:
    if value is None:
        return None
    drawn = tuple((name, _distribution(check, f'vary.monte_carlo.parameters.{name}', name, item))
                  for name, item in value['parameters'].items())
    return MonteCarlo(seed=value['seed'], samples=value['samples'], parameters=drawn)


def _controllers(check: _Checker,
                 value: list[str] | Mapping[Any, Any]) -> tuple[ControllerSpec, ...]:
    key = 'controllers'
    if isinstance(value, list):
        seen: set[str] = set()
        for index, name in enumerate(value):
            if name in seen:
                check.fail(f'{key}[{index}]', 'repeats an earlier controller')
            seen.add(name)
        value = dict.fromkeys(value)
    entries = []
    for name, body in value.items():
        where = f'{key}.{name}'
        if name not in laws.names():
            check.fail(_cut(where), 'unknown controller' + config.did_you_mean(name, laws.names())
                       + f' (known: {", ".join(laws.names())})')
        body = body or {}
        grid = check.grid(f'{where}.grid', body.get('grid'))
        for parameter, _ in grid:
            check.affects(f'{where}.grid.{parameter}', parameter, [name])
        entries.append(ControllerSpec(name=name,
                                      overrides=check.overrides(f'{where}.set', body.get('set')),
                                      grid=grid))
    return tuple(entries)


def _metrics(check: _Checker, value: list[str] | None) -> tuple[str, ...]:
    if value is None:
        return DEFAULT_METRICS
    seen: set[str] = set()
    for index, name in enumerate(value):
        if name in seen:
            check.fail(f'metrics[{index}]', 'repeats an earlier metric')
        seen.add(name)
    return tuple(value)


def _collected_metric(check: _Checker, key: str, name: Any, collected: Sequence[str]) -> str:
    """Return ``name`` if it is one of the metrics ``collected``; the error names ``key``."""
    if name not in collected:
        known = METRICS if name not in METRICS else collected
        what = 'unknown metric' if name not in METRICS else "not among the study's metrics"
        check.fail(_cut(key), what + config.did_you_mean(name, known)
                   + f' (collected: {", ".join(collected)})')
    return name


def _best(check: _Checker, value: Mapping[str, Any] | None,
          collected: Sequence[str]) -> Best | None:
    if value is None:
        return None
    goal = 'minimise' if 'minimise' in value else 'maximise'
    chosen = _collected_metric(check, f'best.{goal}', value[goal], collected)
    constraints = []
    for name, body in (value.get('subject_to') or {}).items():
        where = f'best.subject_to.{name}'
        _collected_metric(check, where, name, collected)
        low = float(body['min']) if 'min' in body else None
        high = float(body['max']) if 'max' in body else None
        if low is not None and high is not None and low > high:
            check.fail(f'{where}.max', f'{high:g} is below min ({low:g})')
        constraints.append((name, low, high))
    return Best(metric=chosen, minimise=goal == 'minimise', constraints=tuple(constraints))


def _search_parameter(check: _Checker, key: str, name: str, value: Mapping[str, Any],
                      controller: str) -> SearchParameter:
    spec = check.parameter_name(key, name)
    if spec.type not in _SEARCHED_TYPES:
        check.fail(key, f'a parameter of type {spec.type}: a search takes doubles and integers')
    check.affects(key, name, [controller])
    log, integer = value.get('log', False), value.get('int', False)
    if spec.type == 'integer' and not integer:
        check.fail(f'{key}.int', 'missing: the parameter is an integer (int: true)')
    for end in ('low', 'high'):
        check.parameter(f'{key}.{end}', name, value[end])   # within the schema's range
    low, high = float(value['low']), float(value['high'])
    if not low < high:
        check.fail(f'{key}.high', f'{high:g} must be above low ({low:g})')
    if log and low <= 0.0:
        check.fail(f'{key}.low', f'{low:g} must be above 0 for log: true')
    return SearchParameter(low=low, high=high, log=log, integer=integer)


def _search(check: _Checker, value: Mapping[str, Any] | None,
            controllers: Sequence[ControllerSpec], collected: Sequence[str]) -> Search | None:
    """Return the Search of the ``search`` section (None: there is none)."""
    if value is None:
        return None
    key = 'search'
    sampler = value.get('sampler', SAMPLERS[0])
    trials, generation = value['trials'], value['generation']
    if trials % generation:
        check.fail(f'{key}.trials', f'{trials} is not a multiple of generation ({generation}): '
                                    'every generation has the same size')
    objective = _collected_metric(check, f'{key}.objective', value['objective'], collected)
    constraints = []
    for name, body in (value.get('constraints') or {}).items():
        _collected_metric(check, f'{key}.constraints.{name}', name, collected)
        constraints.append((name, float(body['max'])))
    searched = value['parameters']
    where = f'{key}.parameters'
    names = [entry.name for entry in controllers]
    for name in searched:
        if name not in names:
            check.fail(_cut(f'{where}.{name}'), 'not a controller of the study'
                       + config.did_you_mean(str(name), names) + f' (controllers: '
                       f'{", ".join(names)})')
    parameters = []
    for entry in controllers:
        mine = f'{where}.{entry.name}'
        if entry.name not in searched:
            check.fail(mine, 'missing: every controller of the study is searched, with the '
                             'same budget')
        body = searched[entry.name]
        parameters.append((entry.name, tuple(
            (name, _search_parameter(check, f'{mine}.{name}', name, item, entry.name))
            for name, item in body.items())))
        if sampler == 'cmaes' and len(body) < 2:
            check.fail(mine, 'cmaes needs at least two parameters (use tpe for one)')
    if trials * len(controllers) > MAX_RUNS:
        check.fail(f'{key}.trials', f'the search has {trials * len(controllers)} runs, above '
                                    f'the bound of {MAX_RUNS}')
    return Search(sampler=sampler, seed=value['seed'], trials=trials, generation=generation,
                  objective=objective, constraints=tuple(constraints),
                  parameters=tuple(parameters))


def _check_search(check: _Checker, raw: Mapping[str, Any], search: Search, overrides: Pairs,
                  controllers: Sequence[ControllerSpec]) -> None:
    """Refuse what a search replaces (vary, grids, best) and a searched parameter also set."""
    for key in ('vary', 'best'):
        if raw.get(key) is not None:
            check.fail(key, 'not with search: the search chooses the points and its '
                            'objective and constraints the best trial')
    for entry in controllers:
        if entry.grid:
            check.fail(f'controllers.{entry.name}.grid', 'not with search: the search '
                                                         'chooses the points')
        fixed = {name: 'base.set' for name, _ in overrides}
        fixed.update((name, f'controllers.{entry.name}.set') for name, _ in entry.overrides)
        for name, _ in search.of(entry.name):
            if name in fixed:
                check.fail(f'search.parameters.{entry.name}.{name}', f'also in {fixed[name]}')


def _search_best(search: Search) -> Best:
    """Return the Best of a search: its objective, least, with metric <= bound."""
    return Best(metric=search.objective, minimise=True,
                constraints=tuple((name, None, bound) for name, bound in search.constraints))


def _read(path: str) -> Any:
    try:
        return config._read_yaml(path)  # the params files' reader: size, kind, YAML 1.2 floats
    except ParameterError as error:
        raise StudyError(str(error)) from None


def _sha256(path: str) -> str:
    with open(path, 'rb') as stream:
        return hashlib.sha256(stream.read()).hexdigest()


def _params_file(check: _Checker, path: str, name: str | None) -> tuple[str | None, str | None]:
    """Return the path and the SHA-256 of the study's params file (None, None: none)."""
    if name is None:
        return None, None
    if '\0' in name:
        check.fail('base.params_file', 'not a file name (a NUL character)')
    params_file = os.path.join(os.path.dirname(os.path.abspath(path)), name)
    try:
        config.parse_params_file(params_file, check.schema)
    except ParameterError as error:
        check.fail('base.params_file', str(error))
    return params_file, _sha256(params_file)


def load_study(path: str) -> Study:
    """
    Return the Study of the file ``path``.

    Raises
    ------
    StudyError
        The file is missing, a directory, not YAML, not a mapping, or a key is unknown,
        missing or holds an invalid value; the message names the file and the key.

    """
    raw = _read(path)
    check = _Checker(path)
    if raw is None:
        check.fail('', 'empty; expected a mapping of study keys '
                       f'({", ".join(STUDY_SCHEMA["properties"])})')
    check.structure(raw)   # below, every key and type is as STUDY_SCHEMA says
    base = raw.get('base') or {}
    params_file, params_sha256 = _params_file(check, path, base.get('params_file'))
    overrides = check.overrides('base.set', base.get('set'))
    controllers = _controllers(check, raw['controllers'])
    vary = raw.get('vary') or {}
    grid = check.grid('vary.grid', vary.get('grid'))
    for parameter, _ in grid:
        check.affects(f'vary.grid.{parameter}', parameter,
                      [entry.name for entry in controllers])
    monte_carlo = _monte_carlo(check, vary.get('monte_carlo'))
    for parameter, _ in monte_carlo.parameters if monte_carlo else ():
        check.affects(f'vary.monte_carlo.parameters.{parameter}', parameter,
                      [entry.name for entry in controllers])
    _check_overlaps(check, overrides, controllers, grid, monte_carlo)
    collected = _metrics(check, raw.get('metrics'))
    search = _search(check, raw.get('search'), controllers, collected)
    if search is not None:
        _check_search(check, raw, search, overrides, controllers)
    study = Study(path=path, name=raw.get('name', os.path.splitext(os.path.basename(path))[0]),
                  description=raw.get('description', ''),
                  duration=float(base.get('duration', DEFAULT_DURATION)),
                  params_file=params_file, params_file_sha256=params_sha256,
                  overrides=overrides, controllers=controllers, grid=grid,
                  monte_carlo=monte_carlo, metrics=collected,
                  best=(_search_best(search) if search is not None
                        else _best(check, raw.get('best'), collected)),
                  search=search)
    _check_base(check, study)
    return study


def with_profile(loaded: Study, profile: str | None) -> Study:
    """
    Return the study ``loaded`` with the plant profile ``profile`` as its first overlay.

    The profile's file (``params/profiles/NAME.yaml``) goes before the study's params file,
    and its content into the hash that names the runs, so that a study with a profile never
    resumes one without it. A falsy ``profile`` returns ``loaded`` as it is.
    """
    if not profile:
        return loaded
    path = config.profile_file(profile)
    with open(path, 'rb') as stream:
        digest = hashlib.sha256(stream.read())
    digest.update((loaded.params_file_sha256 or '').encode())
    # A tuple: the study's runs key a cache on it (study.execute). As loaded: one file, a str.
    files = (path,) + ((cast(str, loaded.params_file),) if loaded.params_file else ())
    return dataclasses.replace(loaded, params_file=files, params_file_sha256=digest.hexdigest())


def _check_overlaps(check: _Checker, overrides: Pairs, controllers: Sequence[ControllerSpec],
                    grid: Grid, monte_carlo: MonteCarlo | None) -> None:
    """Refuse a parameter that is set or varied in two places: which would win is unclear."""
    drawn = [name for name, _ in monte_carlo.parameters] if monte_carlo else []
    common = {name: 'base.set' for name, _ in overrides}
    for name, _ in grid:
        if name in common:
            check.fail(f'vary.grid.{name}', f'also in {common[name]}')
        common[name] = 'vary.grid'
    for name in drawn:
        if name in common:
            check.fail(f'vary.monte_carlo.parameters.{name}', f'also in {common[name]}')
        common[name] = 'vary.monte_carlo'
    for entry in controllers:
        own: dict[str, str] = {}
        for section, pairs in (('set', entry.overrides), ('grid', entry.grid)):
            for name, _ in pairs:
                where = f'controllers.{entry.name}.{section}.{name}'
                if name in common or name in own:
                    check.fail(where, f'also in {common.get(name) or own[name]}')
                own[name] = f'controllers.{entry.name}.{section}'


def _check_base(check: _Checker, study: Study) -> None:
    """Refuse base overrides that are invalid together, and too large a plan."""
    for entry in study.controllers:
        try:
            values = config.load_parameters(study.params_file,
                                            dict(study.overrides + entry.overrides))
        except ParameterError as error:
            check.fail(f'controllers.{entry.name}.set' if entry.overrides else 'base.set',
                       str(error))
        if study.duration < values['sample_time']:
            check.fail('base.duration', f'{study.duration:g} s is shorter than one sample '
                                        f'({values["sample_time"]:g} s)')
    runs = 0
    samples = study.monte_carlo.samples if study.monte_carlo else 1
    for entry in study.controllers:
        runs += math.prod(len(values) for _, values in study.grid + entry.grid) * samples
    if runs > MAX_RUNS:
        check.fail('vary', f'the plan has {runs} runs, above the bound of {MAX_RUNS}')
