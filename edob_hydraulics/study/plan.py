"""
The plan of a study: every run, from grid x Monte Carlo x controllers.

For each controller (in the study's order), every point of the grid (the common grid, then
the controller's own, the last parameter fastest) runs every Monte Carlo sample. The samples
are drawn once, row by row, from ``numpy.random.default_rng(seed)``, so every controller and
grid point meets the same plants (common random numbers), the same seed gives the same plan
on any scheduler, and adding samples keeps the earlier ones. A normal draw outside its
bounds is drawn again.

A run's id is a hash of everything that defines it: the controller, the simulated duration,
the params file's content and every override (the base's, the controller's and the varied
ones). The same run always has the same id, in any study; a finished one is never computed
again (``execute``). ``plan_runs`` returns the runs.
"""

import dataclasses
import hashlib
import itertools
import json
import math

from edob_hydraulics.core import config
from edob_hydraulics.study.errors import StudyError
import numpy as np

RUN_ID_LENGTH = 20   # hex digits of the SHA-256 kept: 80 bits
MAX_REDRAWS = 1000   # draws of one truncated normal value before the study is refused


@dataclasses.dataclass(frozen=True)
class Run:
    """
    One run of a study: what to simulate and what to collect.

    Attributes
    ----------
    run_id : str
        Hash of controller, duration, params file and overrides (``run_id``).
    index : int
        Position in the plan (the report's order).
    controller : str
        A name of the controller table.
    parameters : tuple
        ``((name, value), ...)``: the varied parameters of this run, in the study's order.
    sample : int or None
        The Monte Carlo sample, None without Monte Carlo.
    duration : float
        Simulated time [s].
    params_file : str or None
        ROS params file replacing the defaults.
    overrides : tuple
        ``((name, value), ...)`` common to the runs of this controller (base and its own set).
    metrics : tuple
        The metric names to collect.

    """

    run_id: str
    index: int
    controller: str
    parameters: tuple
    sample: object
    duration: float
    params_file: object
    overrides: tuple
    metrics: tuple


def run_id(controller, duration, params_file_sha256, overrides):
    """Return the id of a run: a hash of its controller, duration, params file and overrides."""
    text = json.dumps({'controller': controller, 'duration_s': float(duration),
                       'params_file_sha256': params_file_sha256,
                       'set': sorted([name, value if not isinstance(value, tuple) else
                                      list(value)] for name, value in overrides)},
                      sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:RUN_ID_LENGTH]


def monte_carlo_samples(monte_carlo):
    """Return the draws of a study's Monte Carlo: a list of ``((name, value), ...)`` rows."""
    if monte_carlo is None:
        return [()]
    generator = np.random.default_rng(monte_carlo.seed)
    return [tuple((name, _draw(generator, name, distribution))
                  for name, distribution in monte_carlo.parameters)
            for _ in range(monte_carlo.samples)]


def _draw(generator, name, distribution):
    kind = distribution.kind
    if kind == 'uniform':
        return float(generator.uniform(distribution.low, distribution.high))
    if kind == 'log_uniform':
        value = math.exp(generator.uniform(math.log(distribution.low),
                                           math.log(distribution.high)))
        return min(max(value, distribution.low), distribution.high)
    low = -math.inf if distribution.low is None else distribution.low
    high = math.inf if distribution.high is None else distribution.high
    for _ in range(MAX_REDRAWS):
        value = float(generator.normal(distribution.mean, distribution.std))
        if low <= value <= high:
            return value
    raise StudyError(f'vary.monte_carlo.parameters.{name}: {MAX_REDRAWS} draws fell outside '
                     f'[{low:g}, {high:g}]: widen the bounds or narrow std')


def _bounded(distribution, schema_range):
    """Return ``distribution`` with a normal's missing bounds set to the schema's range."""
    if distribution.kind != 'normal' or not schema_range:
        return distribution
    return dataclasses.replace(
        distribution,
        low=schema_range[0] if distribution.low is None else distribution.low,
        high=schema_range[1] if distribution.high is None else distribution.high)


def plan_runs(study, schema=None):
    """
    Return the runs of ``study``: a list of Run, in the plan's order.

    Deterministic: the same study (and seed) gives the same runs with the same ids.
    """
    schema = schema or config.load_schema()
    monte_carlo = study.monte_carlo
    if monte_carlo is not None:
        monte_carlo = dataclasses.replace(monte_carlo, parameters=tuple(
            (name, _bounded(distribution, schema[name].range))
            for name, distribution in monte_carlo.parameters))
    samples = monte_carlo_samples(monte_carlo)
    runs = []
    for entry in study.controllers:
        overrides = study.overrides + entry.overrides
        grid = study.grid + entry.grid
        names = [name for name, _ in grid]
        for point in itertools.product(*(values for _, values in grid)):
            for sample, drawn in enumerate(samples):
                parameters = tuple(zip(names, point)) + drawn
                runs.append(Run(
                    run_id=run_id(entry.name, study.duration, study.params_file_sha256,
                                  overrides + parameters),
                    index=len(runs), controller=entry.name, parameters=parameters,
                    sample=sample if study.monte_carlo is not None else None,
                    duration=study.duration, params_file=study.params_file,
                    overrides=overrides, metrics=study.metrics))
    return runs
