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

Every parameter name and value is checked against params/schema.yaml exactly as
``edob-sim --set`` checks it (``core.config``), and every error is a StudyError naming the
file and the key (``study.yaml: vary.grid.observer.k11: -3.0 is outside [0, 1e+14]``),
never quoting the file beyond the key. A normal distribution is truncated to ``low``/
``high`` (default: the parameter's range) by drawing again.
"""

import dataclasses
import hashlib
import math
import os

from edob_hydraulics.core import config, laws
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.core.laws import loop
from edob_hydraulics.study.errors import StudyError

DEFAULT_DURATION = 40.0  # [s] four cycles of the slow reference, as edob-sim run
MAX_RUNS = 1_000_000     # a plan larger than this is refused
_SHOWN_STRING = 80       # [characters] of a string value shown in a message

# The scalar metrics of core.metrics.summary a study can collect (SI units in the names;
# valve_saturated_fraction is the fraction of samples at the valve limit, 0..1;
# valve_command_hf_rms_v the valve command's RMS above metrics.CHATTER_FREQUENCY: chatter).
METRICS = ('max_abs_error_m', 'rms_error_m', 'last_cycle_max_abs_error_m',
           'last_cycle_rms_error_m', 'valve_saturated_fraction', 'max_abs_valve_command_v',
           'valve_command_hf_rms_v', 'min_pressure_pa', 'max_pressure_pa')
DEFAULT_METRICS = ('rms_error_m', 'max_abs_error_m', 'valve_saturated_fraction')

DISTRIBUTIONS = {'uniform': ('low', 'high'), 'log_uniform': ('low', 'high'),
                 'normal': ('mean', 'std')}
_NORMAL_BOUNDS = ('low', 'high')

_TOP_KEYS = ('name', 'description', 'base', 'controllers', 'vary', 'metrics', 'best',
             'search')
_BASE_KEYS = ('duration', 'params_file', 'set')
_CONTROLLER_KEYS = ('set', 'grid')
_VARY_KEYS = ('grid', 'monte_carlo')
_MONTE_CARLO_KEYS = ('seed', 'samples', 'parameters')
_BEST_KEYS = ('minimise', 'maximise', 'subject_to')
_CONSTRAINT_KEYS = ('min', 'max')
SAMPLERS = ('tpe', 'cmaes')
_SEARCH_KEYS = ('sampler', 'seed', 'trials', 'generation', 'objective', 'constraints',
                'parameters')
_SEARCH_REQUIRED = ('seed', 'trials', 'generation', 'objective', 'parameters')
_SEARCH_PARAMETER_KEYS = ('low', 'high', 'log', 'int')
_SEARCH_CONSTRAINT_KEYS = ('max',)
_SEARCHED_TYPES = ('double', 'integer')


@dataclasses.dataclass(frozen=True)
class Distribution:
    """A Monte Carlo distribution of one double parameter (bounds in its SI unit)."""

    kind: str
    low: float = None
    high: float = None
    mean: float = None
    std: float = None


@dataclasses.dataclass(frozen=True)
class MonteCarlo:
    """Monte Carlo draws: ``samples`` rows of ``parameters`` from a Generator seeded ``seed``."""

    seed: int
    samples: int
    parameters: tuple  # ((name, Distribution), ...), in the file's order


@dataclasses.dataclass(frozen=True)
class ControllerSpec:
    """One controller of a study, with the overrides and the grid of its own."""

    name: str
    overrides: tuple = ()  # ((name, value), ...)
    grid: tuple = ()       # ((name, (value, ...)), ...)


@dataclasses.dataclass(frozen=True)
class Best:
    """Which run is best: ``metric`` minimised (or maximised) subject to bounds on metrics."""

    metric: str
    minimise: bool
    constraints: tuple = ()  # ((metric, low or None, high or None), ...)

    def admits(self, values):
        """Return whether the metrics ``values`` meet every constraint."""
        for name, low, high in self.constraints:
            value = values.get(name)
            if value is None or (low is not None and value < low) or (
                    high is not None and value > high):
                return False
        return True

    def describe(self):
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
    constraints: tuple
    parameters: tuple

    def of(self, controller):
        """Return ``((name, SearchParameter), ...)`` searched for ``controller``."""
        return dict(self.parameters).get(controller, ())

    def feasible(self, values):
        """Return whether the metrics ``values`` meet every constraint (a missing one: not)."""
        return all(values.get(name) is not None and values[name] <= bound
                   for name, bound in self.constraints)

    def to_json(self):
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
    params_file: str
    params_file_sha256: str
    overrides: tuple
    controllers: tuple
    grid: tuple
    monte_carlo: MonteCarlo
    metrics: tuple
    best: Best
    search: Search = None

    def varied(self, controller=None):
        """Return the names of the varied parameters (of ``controller``, or of any)."""
        names = [name for name, _ in self.grid]
        for entry in self.controllers:
            if controller is None or entry.name == controller:
                names += [name for name, _ in entry.grid if name not in names]
        if self.monte_carlo is not None:
            names += [name for name, _ in self.monte_carlo.parameters]
        for entry in self.controllers if self.search is not None else ():
            if controller is None or entry.name == controller:
                names += [name for name, _ in self.search.of(entry.name) if name not in names]
        return names

    def to_json(self):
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


class _Checker:
    """Validation against the schema, every error naming the study file and the key."""

    def __init__(self, path):
        self.path = path
        self.schema = config.load_schema()
        self._loop_parameters = {}

    def fail(self, key, what):
        raise StudyError(f'{self.path}: {key}: {what}' if key else f'{self.path}: {what}')

    def mapping(self, key, value, known, required=()):
        """Return ``value`` if it is a mapping of ``known`` keys holding ``required``."""
        if not isinstance(value, dict):
            self.fail(key, f'expected a mapping, not {_kind(value)}')
        for name in value:
            if not isinstance(name, str) or name not in known:
                if not key:   # not a study file (yet): name none of its keys
                    self.fail('', 'not a study: a top-level key is not a study key'
                              + config.did_you_mean(name, known)
                              + f' (known: {", ".join(known)})')
                self.fail(_cut(f'{key}.{name}'), 'unknown key' + config.did_you_mean(name, known)
                          + f' (known: {", ".join(known)})')
        for name in required:
            if name not in value:
                self.fail(f'{key}.{name}' if key else name, 'missing')
        return value

    def number(self, key, value, low=None, high=None, above=None):
        """Return ``value`` as a finite float within the bounds given."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f'expected a number, not {_kind(value)}')
        value = float(value)
        if not math.isfinite(value):
            self.fail(key, f'must be finite, got {value!r}')
        if above is not None and value <= above:
            self.fail(key, f'{value:g} must be above {above:g}')
        if (low is not None and value < low) or (high is not None and value > high):
            self.fail(key, f'{value:g} is outside [{low:g}, {high:g}]')
        return value

    def integer(self, key, value, low):
        """Return ``value`` if it is an integer of at least ``low``."""
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f'expected an integer, not {_kind(value)}')
        if value < low:
            self.fail(key, f'{value} is below {low}')
        return value

    def parameter_name(self, key, name):
        """Return the schema entry of ``name``; the error names ``key`` and the closest name."""
        if not isinstance(name, str) or name not in self.schema:
            self.fail(_cut(key), 'unknown parameter' + config.did_you_mean(name, self.schema))
        return self.schema[name]

    def parameter(self, key, name, value):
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

    def overrides(self, key, value):
        """Return the ``((name, value), ...)`` of a mapping of parameter overrides."""
        if value is None:
            return ()
        if not isinstance(value, dict):
            self.fail(key, f'expected a mapping of parameter names to values, not '
                           f'{_kind(value)}')
        return tuple((name, self.parameter(f'{key}.{name}', name, item))
                     for name, item in value.items())

    def grid(self, key, value):
        """Return the ``((name, (value, ...)), ...)`` of a grid mapping."""
        if value is None:
            return ()
        if not isinstance(value, dict):
            self.fail(key, f'expected a mapping of parameter names to lists, not '
                           f'{_kind(value)}')
        grid = []
        for name, values in value.items():
            where = f'{key}.{name}'
            self.parameter_name(where, name)
            if not isinstance(values, list) or not values:
                self.fail(where, f'expected a non-empty list of values, not {_kind(values)}')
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

    def loop_parameters(self, controller):
        """Return the names of the parameters the nodes of ``controller``'s loop declare."""
        if controller not in self._loop_parameters:
            names = set()
            # The simulated loop, as a study runs it; the recorder changes no result.
            for node in loop.loop(laws.controller(controller)):
                names |= set(config.node_parameters(self.schema, node.node))
            self._loop_parameters[controller] = names
        return self._loop_parameters[controller]

    def affects(self, key, name, controllers):
        """Refuse a varied parameter that no node of one of ``controllers``' loops reads."""
        for controller in controllers:
            if name not in self.loop_parameters(controller):
                self.fail(key, f'has no effect on controller {controller} (a parameter of '
                               f'{self.schema[name].section}); vary it under '
                               f'controllers.<name>.grid of the controllers it applies to')


def _kind(value):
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


def _cut(text):
    return text if len(text) <= _SHOWN_STRING else f'<a key of {len(text)} characters>'


def _check_text(check, key, text, limit):
    """Refuse a string of the file longer than ``limit`` characters, by its length only."""
    if len(text) > limit:
        check.fail(key, f'a string of {len(text)} characters, longer than the bound of {limit}')


def _distribution(check, key, name, value):
    spec = check.parameter_name(key, name)
    if spec.type != 'double':
        check.fail(key, f'cannot draw a parameter of type {spec.type}; vary it in vary.grid')
    if not isinstance(value, dict):
        check.fail(key, f'expected a mapping with distribution, not {_kind(value)}')
    kind = value.get('distribution')
    if kind not in DISTRIBUTIONS:
        check.mapping(key, value, ('distribution',) + _NORMAL_BOUNDS + ('mean', 'std'),
                      required=('distribution',))
        check.fail(f'{key}.distribution', 'unknown distribution'
                   + config.did_you_mean(kind, DISTRIBUTIONS)
                   + f' (known: {", ".join(DISTRIBUTIONS)})')
    needed = DISTRIBUTIONS[kind]
    known = ('distribution',) + needed + (_NORMAL_BOUNDS if kind == 'normal' else ())
    check.mapping(key, value, known, required=needed)
    low, high = spec.range or (-math.inf, math.inf)
    numbers = {field: check.parameter(f'{key}.{field}', name, value[field])
               for field in ('low', 'high', 'mean') if field in value}
    if kind == 'normal':
        std = check.number(f'{key}.std', value['std'], above=0.0)
        bottom, top = numbers.get('low', low), numbers.get('high', high)
        if not bottom < top:
            check.fail(f'{key}.high', f'{top:g} must be above low ({bottom:g})')
        if not bottom <= numbers['mean'] <= top:
            check.fail(f'{key}.mean', f'{numbers["mean"]:g} is outside [{bottom:g}, {top:g}]')
        return Distribution(kind, low=numbers.get('low'), high=numbers.get('high'),
                            mean=numbers['mean'], std=std)
    if not numbers['low'] < numbers['high']:
        check.fail(f'{key}.high', f'{numbers["high"]:g} must be above low '
                                  f'({numbers["low"]:g})')
    if kind == 'log_uniform' and numbers['low'] <= 0.0:
        check.fail(f'{key}.low', f'{numbers["low"]:g} must be above 0 for a log-uniform '
                                 'distribution')
    return Distribution(kind, low=numbers['low'], high=numbers['high'])


def _monte_carlo(check, value):
    if value is None:
        return None
    key = 'vary.monte_carlo'
    check.mapping(key, value, _MONTE_CARLO_KEYS, required=_MONTE_CARLO_KEYS)
    seed = check.integer(f'{key}.seed', value['seed'], 0)
    samples = check.integer(f'{key}.samples', value['samples'], 1)
    parameters = value['parameters']
    if not isinstance(parameters, dict) or not parameters:
        check.fail(f'{key}.parameters', f'expected a non-empty mapping of parameter names to '
                                        f'distributions, not {_kind(parameters)}')
    drawn = tuple((name, _distribution(check, f'{key}.parameters.{name}', name, item))
                  for name, item in parameters.items())
    return MonteCarlo(seed=seed, samples=samples, parameters=drawn)


def _controllers(check, value):
    key = 'controllers'
    if isinstance(value, list):
        for index, name in enumerate(value):
            if not isinstance(name, str):
                check.fail(f'{key}[{index}]', f'expected a controller name, not {_kind(name)}')
            if name in value[:index]:
                check.fail(f'{key}[{index}]', 'repeats an earlier controller')
        value = dict.fromkeys(value)
    if not isinstance(value, dict) or not value:
        check.fail(key, 'expected a non-empty list of controller names or a mapping of them, '
                        f'not {_kind(value) if value else "an empty one"}')
    entries = []
    for name, body in value.items():
        where = f'{key}.{name}'
        if name not in laws.names():
            check.fail(_cut(where), 'unknown controller' + config.did_you_mean(name, laws.names())
                       + f' (known: {", ".join(laws.names())})')
        body = {} if body is None else check.mapping(where, body, _CONTROLLER_KEYS)
        grid = check.grid(f'{where}.grid', body.get('grid'))
        for parameter, _ in grid:
            check.affects(f'{where}.grid.{parameter}', parameter, [name])
        entries.append(ControllerSpec(name=name,
                                      overrides=check.overrides(f'{where}.set', body.get('set')),
                                      grid=grid))
    return tuple(entries)


def _metrics(check, value):
    if value is None:
        return DEFAULT_METRICS
    if not isinstance(value, list) or not value:
        check.fail('metrics', f'expected a non-empty list of metric names, not {_kind(value)}')
    for index, name in enumerate(value):
        if name not in METRICS:
            check.fail(_cut(f'metrics[{index}]'), 'unknown metric'
                       + config.did_you_mean(name, METRICS) + f' (known: {", ".join(METRICS)})')
        if name in value[:index]:
            check.fail(f'metrics[{index}]', 'repeats an earlier metric')
    return tuple(value)


def _best(check, value, collected):
    if value is None:
        return None
    check.mapping('best', value, _BEST_KEYS)
    goals = [goal for goal in ('minimise', 'maximise') if goal in value]
    if len(goals) != 1:
        check.fail('best', 'expected exactly one of minimise or maximise')
    goal = goals[0]

    def metric(key, name):
        if name not in collected:
            known = METRICS if name not in METRICS else collected
            what = ('unknown metric' if name not in METRICS
                    else "not among the study's metrics")
            check.fail(_cut(key), what + config.did_you_mean(name, known)
                       + f' (collected: {", ".join(collected)})')
        return name

    chosen = metric(f'best.{goal}', value[goal])
    constraints = []
    bounds = value.get('subject_to') or {}
    if not isinstance(bounds, dict):
        check.fail('best.subject_to', f'expected a mapping of metric names, not {_kind(bounds)}')
    for name, body in bounds.items():
        where = f'best.subject_to.{name}'
        metric(where, name)
        body = check.mapping(where, body, _CONSTRAINT_KEYS)
        if not body:
            check.fail(where, 'expected min, max or both')
        low = check.number(f'{where}.min', body['min']) if 'min' in body else None
        high = check.number(f'{where}.max', body['max']) if 'max' in body else None
        if low is not None and high is not None and low > high:
            check.fail(f'{where}.max', f'{high:g} is below min ({low:g})')
        constraints.append((name, low, high))
    return Best(metric=chosen, minimise=goal == 'minimise', constraints=tuple(constraints))


def _collected_metric(check, key, name, collected):
    """Return ``name`` if it is one of the metrics ``collected``; the error names ``key``."""
    if name not in collected:
        known = METRICS if name not in METRICS else collected
        what = 'unknown metric' if name not in METRICS else "not among the study's metrics"
        check.fail(_cut(key), what + config.did_you_mean(name, known)
                   + f' (collected: {", ".join(collected)})')
    return name


def _search_parameter(check, key, name, value, controller):
    spec = check.parameter_name(key, name)
    if spec.type not in _SEARCHED_TYPES:
        check.fail(key, f'a parameter of type {spec.type}: a search takes doubles and integers')
    check.affects(key, name, [controller])
    check.mapping(key, value, _SEARCH_PARAMETER_KEYS, required=('low', 'high'))
    flags = {}
    for flag in ('log', 'int'):
        flags[flag] = value.get(flag, False)
        if not isinstance(flags[flag], bool):
            check.fail(f'{key}.{flag}', f'expected true or false, not {_kind(flags[flag])}')
    if spec.type == 'integer' and not flags['int']:
        check.fail(f'{key}.int', 'missing: the parameter is an integer (int: true)')
    bounds = {}
    for end in ('low', 'high'):
        where = f'{key}.{end}'
        if flags['int'] and (isinstance(value[end], bool) or not isinstance(value[end], int)):
            check.fail(where, f'expected an integer (int: true), not {_kind(value[end])}')
        bounds[end] = check.number(where, value[end])
        check.parameter(where, name, value[end])   # within the schema's range
    if not bounds['low'] < bounds['high']:
        check.fail(f'{key}.high', f'{bounds["high"]:g} must be above low ({bounds["low"]:g})')
    if flags['log'] and bounds['low'] <= 0.0:
        check.fail(f'{key}.low', f'{bounds["low"]:g} must be above 0 for log: true')
    return SearchParameter(low=bounds['low'], high=bounds['high'], log=flags['log'],
                           integer=flags['int'])


def _search(check, value, controllers, collected):
    """Return the Search of the ``search`` section (None: there is none)."""
    if value is None:
        return None
    key = 'search'
    check.mapping(key, value, _SEARCH_KEYS, required=_SEARCH_REQUIRED)
    sampler = value.get('sampler', SAMPLERS[0])
    if sampler not in SAMPLERS:
        check.fail(f'{key}.sampler', 'unknown sampler' + config.did_you_mean(
            str(sampler), SAMPLERS) + f' (known: {", ".join(SAMPLERS)})')
    seed = check.integer(f'{key}.seed', value['seed'], 0)
    trials = check.integer(f'{key}.trials', value['trials'], 1)
    generation = check.integer(f'{key}.generation', value['generation'], 1)
    if trials % generation:
        check.fail(f'{key}.trials', f'{trials} is not a multiple of generation ({generation}): '
                                    'every generation has the same size')
    objective = _collected_metric(check, f'{key}.objective', value['objective'], collected)
    bounds = value.get('constraints') or {}
    if not isinstance(bounds, dict):
        check.fail(f'{key}.constraints', f'expected a mapping of metric names, not '
                                         f'{_kind(bounds)}')
    constraints = []
    for name, body in bounds.items():
        where = f'{key}.constraints.{name}'
        _collected_metric(check, where, name, collected)
        check.mapping(where, body, _SEARCH_CONSTRAINT_KEYS, required=_SEARCH_CONSTRAINT_KEYS)
        constraints.append((name, check.number(f'{where}.max', body['max'])))
    searched = value['parameters']
    where = f'{key}.parameters'
    if not isinstance(searched, dict):
        check.fail(where, f'expected a mapping of controller names, not {_kind(searched)}')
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
        if not isinstance(body, dict) or not body:
            check.fail(mine, 'expected a non-empty mapping of parameter names to ranges, not '
                             f'{_kind(body) if body else "an empty one"}')
        parameters.append((entry.name, tuple(
            (name, _search_parameter(check, f'{mine}.{name}', name, item, entry.name))
            for name, item in body.items())))
        if sampler == 'cmaes' and len(body) < 2:
            check.fail(mine, 'cmaes needs at least two parameters (use tpe for one)')
    if trials * len(controllers) > MAX_RUNS:
        check.fail(f'{key}.trials', f'the search has {trials * len(controllers)} runs, above '
                                    f'the bound of {MAX_RUNS}')
    return Search(sampler=sampler, seed=seed, trials=trials, generation=generation,
                  objective=objective, constraints=tuple(constraints),
                  parameters=tuple(parameters))


def _check_search(check, raw, search, overrides, controllers):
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


def _search_best(search):
    """Return the Best of a search: its objective, least, with metric <= bound."""
    return Best(metric=search.objective, minimise=True,
                constraints=tuple((name, None, bound) for name, bound in search.constraints))


def _read(path):
    try:
        return config._read_yaml(path)  # the params files' reader: size, kind, YAML 1.2 floats
    except ParameterError as error:
        raise StudyError(str(error)) from None


def _sha256(path):
    with open(path, 'rb') as stream:
        return hashlib.sha256(stream.read()).hexdigest()


def load_study(path):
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
                       f'({", ".join(_TOP_KEYS)})')
    if not isinstance(raw, dict):
        check.fail('', f'expected a mapping of study keys, not {_kind(raw)}')
    check.mapping('', raw, _TOP_KEYS, required=('controllers',))
    name = raw.get('name', os.path.splitext(os.path.basename(path))[0])
    description = raw.get('description', '')
    for key, text, limit in (('name', name, config.MAX_NAME_LENGTH),
                             ('description', description, config.MAX_STRING_LENGTH)):
        if not isinstance(text, str):
            check.fail(key, f'expected a string, not {_kind(text)}')
        if key in raw:
            _check_text(check, key, text, limit)
    base = check.mapping('base', raw.get('base') or {}, _BASE_KEYS)
    duration = check.number('base.duration', base.get('duration', DEFAULT_DURATION),
                            above=0.0)
    params_file = base.get('params_file')
    params_sha256 = None
    if params_file is not None:
        if not isinstance(params_file, str) or not params_file:
            check.fail('base.params_file', f'expected a file name, not {_kind(params_file)}')
        _check_text(check, 'base.params_file', params_file, config.MAX_STRING_LENGTH)
        if '\0' in params_file:
            check.fail('base.params_file', 'not a file name (a NUL character)')
        params_file = os.path.join(os.path.dirname(os.path.abspath(path)), params_file)
        try:
            config.parse_params_file(params_file, check.schema)
        except ParameterError as error:
            check.fail('base.params_file', str(error))
        params_sha256 = _sha256(params_file)
    overrides = check.overrides('base.set', base.get('set'))
    controllers = _controllers(check, raw['controllers'])
    vary = check.mapping('vary', raw.get('vary') or {}, _VARY_KEYS)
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
    study = Study(path=path, name=name, description=description, duration=duration,
                  params_file=params_file, params_file_sha256=params_sha256,
                  overrides=overrides, controllers=controllers, grid=grid,
                  monte_carlo=monte_carlo, metrics=collected,
                  best=(_search_best(search) if search is not None
                        else _best(check, raw.get('best'), collected)),
                  search=search)
    _check_base(check, study)
    return study


def with_profile(loaded, profile):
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
    # A tuple: the study's runs key a cache on it (study.execute).
    files = (path,) + ((loaded.params_file,) if loaded.params_file else ())
    return dataclasses.replace(loaded, params_file=files, params_file_sha256=digest.hexdigest())


def _check_overlaps(check, overrides, controllers, grid, monte_carlo):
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
        own = {}
        for section, pairs in (('set', entry.overrides), ('grid', entry.grid)):
            for name, _ in pairs:
                where = f'controllers.{entry.name}.{section}.{name}'
                if name in common or name in own:
                    check.fail(where, f'also in {common.get(name) or own[name]}')
                own[name] = f'controllers.{entry.name}.{section}'


def _check_base(check, study):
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
