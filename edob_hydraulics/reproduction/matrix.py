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
The paper's comparison matrix: its cases, its runs, the overlays, and summary.json.

The paper decides its claims on two plants: the simulation of Section 4 (Figs. 5-11) and the
test rig of Section 5 (Figs. 12-22). A case (Case) is a plant profile
(``params/profiles/NAME.yaml``: ``ideal``, ``rig``), a scenario (solenoid off/on x slow/fast
reference) and load overrides; the matrix runs CONTROLLERS in every case and
EXTRA_CONTROLLERS in the cases they name (ARC and OBCC on the rig, slow, solenoid on:
Fig. 22, with the gains tuned on the rig, and EDOBNC tuned so too: ``variants``). The
Section 4 cases keep the scenario names (``on_slow``); the rig's are prefixed ``rig_``.
The rig's fast reference runs twice: with the solenoid-on damping at 1.5 times the
solenoid-off one (``rig_on_fast_damping1.5x``), where the cylinder can give the force the
reference needs (``core.capacity``), and at the paper's twofold damping (``rig_on_fast``),
where it cannot: that case is reported, not decided. The slow cases run at least
LIMIT_CYCLE_DURATION, so that the limit-cycle claims judge settled estimates.

``reproduce`` runs the matrix through the studies' engine (``study.engine``: batches on a
supervised local pool of every core, or a Dask cluster), each run writing its directory in
its worker (``runs.simulate_and_write``), and on the same pool the robustness study and the
disturbance-bound studies (``sensitivity``), so that each worker compiles the loops once;
then it overlays the tracking errors per case
(Figs. 13, 18, 21) and as EXTRA_COMPARISONS say (Fig. 22), decides the claims (with the
disturbance bounds of each observer configuration, and again with the common bound:
BOUND_CHOICES)
(``verdict``) and writes ``summary.json`` and ``REPORT.md`` (``report``). The results are
those of a serial run: each run is the same simulation wherever it runs.
"""

import dataclasses
import functools
import json
import os

from edob_hydraulics import plotting
from edob_hydraulics.core import capacity, config, laws, margins, metrics, observer
from edob_hydraulics.core.rundata import RunData
from edob_hydraulics.errors import EdobError
from edob_hydraulics.reproduction import (claims as claim_list, report, robustness, runs,
                                          sensitivity, variants, verdict)
from edob_hydraulics.study import engine

SOLENOID_STATES = {'off': False, 'on': True}
SOLENOIDS = ('off', 'on')
TRAJECTORIES = ('slow', 'fast')
CONTROLLERS = ('edobnc', 'dobnc', 'nc', 'pi')
EXTRA_CONTROLLERS = {'rig_on_slow': ('arc', 'obcc', 'edobnc_tuned')}   # run labels (variants)
PROFILES = ('ideal', 'rig')    # plant profiles: Section 4's simulation, Section 5's rig
LIMIT_CYCLE_DURATION = 100.0   # [s] least simulated time of a slow case (10 periods)
FEASIBLE_DAMPING_FACTOR = 1.5  # solenoid-on damping / solenoid-off damping of claim 13
# The parameters a scenario sets; the others are common to every run of the matrix.
SCENARIO_PARAMETERS = ('load.solenoid_on', 'trajectory.kind')

# The disturbance bounds of eq. 15 a run of the observer gets: its configuration's own
# (observer.edob.*, observer.dob.*: Assumption 2 of each design model) or the common one
# (observer.disturbance_min/max). The headline is per configuration: Assumption 2 bounds
# each configuration's own d, and the common bound is only the widest of them (DOBNC's).
# The runs whose bounds differ run again with the other choice, figures off, under
# OTHER_BOUNDS_DIRECTORY, and the claims are decided on those too.
BOUND_CHOICES = ('per_configuration', 'common')
HEADLINE_BOUNDS = 'per_configuration'
OTHER_BOUNDS_DIRECTORY = 'common_bounds'

# The rig's sensor noise is one draw of a random sequence: every run of a case with noise
# runs again on the seeds after the params' ``sensors.noise_seed`` (figures off, under
# SEEDS_DIRECTORY), and each claim says on how many of NOISE_SEEDS it holds.
NOISE_SEEDS = 5
SEEDS_DIRECTORY = 'noise_seeds'

# The case whose loops' stability margins REPORT.md gives: Fig. 22's.
MARGINS_CASE = 'rig_on_slow'
# The runs that change one suspected cause of a verdict (claims.CAUSES), figures off.
CAUSES_DIRECTORY = 'causes'

SUMMARY_FILE = 'summary.json'
REPORT_FILE = 'REPORT.md'


class ScenarioError(EdobError, ValueError):
    """A scenario name, or the matrix it asks for, is invalid; the message names it."""


@dataclasses.dataclass(frozen=True)
class Scenario:
    """
    One scenario: the shock absorber's solenoid and the reference.

    Attributes
    ----------
    solenoid : str
        ``off`` or ``on`` (SOLENOID_STATES).
    trajectory : str
        A reference kind of the schema's ``trajectory.kind`` (``slow``, ``fast``, ...).

    """

    solenoid: str
    trajectory: str

    @property
    def name(self):
        """Return ``<solenoid>_<trajectory>``, e.g. ``on_slow``."""
        return f'{self.solenoid}_{self.trajectory}'

    @property
    def solenoid_on(self):
        """Return the value of ``load.solenoid_on``."""
        return SOLENOID_STATES[self.solenoid]

    @classmethod
    def parse(cls, name):
        """
        Return the scenario of a name such as ``on_slow``.

        Raises
        ------
        ScenarioError
            The name is not ``<off|on>_<trajectory kind>``.

        """
        kinds = config.load_schema()['trajectory.kind'].choices
        solenoid, _, kind = name.partition('_')
        if solenoid not in SOLENOID_STATES or kind not in kinds:
            known = ', '.join(cls(state, each).name for state in SOLENOID_STATES
                              for each in kinds)
            raise ScenarioError(f'unknown scenario {name!r} (known: {known})')
        return cls(solenoid, kind)

    @classmethod
    def of(cls, values):
        """Return the scenario that the flat parameters ``values`` describe."""
        return cls('on' if values['load.solenoid_on'] else 'off', values['trajectory.kind'])

    def apply(self, common):
        """
        Return ``common`` with this scenario's parameters set, checked together.

        Raises
        ------
        ParameterError
            The parameters are valid alone but not together (config.check_consistency).

        """
        values = dict(common)
        values['load.solenoid_on'] = self.solenoid_on
        values['trajectory.kind'] = self.trajectory
        config.check_consistency(values)
        return values


def scenarios():
    """Return the scenarios of the paper's matrix, in run order."""
    return [Scenario(solenoid, kind) for solenoid in SOLENOIDS for kind in TRAJECTORIES]


@dataclasses.dataclass(frozen=True)
class Case:
    """
    One case of the matrix: a plant profile, a scenario and load overrides.

    Attributes
    ----------
    plant : str
        A plant profile (PROFILES).
    scenario : Scenario
        The solenoid and the reference.
    damping_factor : float or None
        When set, the solenoid-on damping coefficients are this factor times the
        solenoid-off ones (the paper's solenoid doubles them: ``None``).

    """

    plant: str
    scenario: Scenario
    damping_factor: object = None

    @property
    def name(self):
        """Return e.g. ``on_slow`` (ideal), ``rig_on_slow``, ``rig_on_fast_damping1.5x``."""
        name = (self.scenario.name if self.plant == 'ideal'
                else f'{self.plant}_{self.scenario.name}')
        if self.damping_factor is not None:
            name += f'_damping{self.damping_factor:g}x'
        return name

    @property
    def section(self):
        """Return the paper's section of the plant: 4 (ideal) or 5 (the rig)."""
        return 4 if self.plant == 'ideal' else 5

    def duration(self, requested):
        """Return the simulated time of the case: a slow case at least LIMIT_CYCLE_DURATION."""
        if self.scenario.trajectory == 'slow':
            return max(requested, LIMIT_CYCLE_DURATION)
        return requested

    def apply(self, common):
        """
        Return ``common`` with the plant profile, the load overrides and the scenario set.

        The profile's values replace those of ``common`` (a --params or --set of the same
        name is overridden: the case fixes its plant).

        Raises
        ------
        ParameterError
            The parameters are not consistent (config.check_consistency).

        """
        values = dict(common)
        values.update(config.parse_params_file(config.profile_file(self.plant)))
        if self.damping_factor is not None:
            for name in ('damping_extend', 'damping_retract'):
                values[f'load.solenoid_on_values.{name}'] = (
                    self.damping_factor * values[f'load.solenoid_off_values.{name}'])
        return self.scenario.apply(values)


def cases(chosen=None):
    """
    Return the cases of the matrix, in run order, for the scenarios ``chosen`` (default all).

    Section 4 (ideal): every scenario. Section 5 (rig): the slow scenarios, and the fast one
    with the solenoid on at FEASIBLE_DAMPING_FACTOR and at the paper's twofold damping.
    """
    chosen = scenarios() if chosen is None else list(chosen)
    result = [Case('ideal', scenario) for scenario in chosen]
    for scenario in chosen:
        if scenario.trajectory != 'fast':
            result.append(Case('rig', scenario))
        elif scenario.solenoid_on:
            result.append(Case('rig', scenario, FEASIBLE_DAMPING_FACTOR))
            result.append(Case('rig', scenario))
    return result


def scenario_controllers(scenario):
    """Return the controllers the matrix runs in the case named ``scenario``, in order."""
    return CONTROLLERS + tuple(name for name in EXTRA_CONTROLLERS.get(scenario, ())
                               if name not in CONTROLLERS)


def bounds_for(values, controller, choice=HEADLINE_BOUNDS):
    """
    Return ``values`` with the disturbance bounds of ``choice`` for the run label ``controller``.

    ``per_configuration``: those of its observer configuration
    (``observer.with_configuration_bounds``); ``common``: the common pair as ``values``
    hold it (``observer.bounds: common``). A run without the observer is otherwise unchanged.
    """
    if choice not in BOUND_CHOICES:
        raise ScenarioError(f'unknown bound choice {choice!r} (known: {", ".join(BOUND_CHOICES)})')
    configuration = laws.controller(variants.controller_of(controller)).observer
    if choice == 'common':   # simulate's configure would apply the configuration's pair
        return dict(values, **{observer.BOUNDS_CHOICE: 'common'})
    if configuration is None:
        return values
    return observer.with_configuration_bounds(values, configuration)


def disturbance_bounds(values):
    """Return ``(dmin, dmax)`` [N] that the observer of a run with ``values`` reads."""
    return tuple(float(values[name]) for name in observer.COMMON_DISTURBANCE_BOUNDS)


def _bound_choices(planned, other_claims, results):
    """Return summary.json's ``bound_choices``: the bounds of each choice and the claims."""
    other = [choice for choice in BOUND_CHOICES if choice != HEADLINE_BOUNDS][0]
    bounds = {HEADLINE_BOUNDS: {}, other: {}}
    rerun = []
    for item, alternative in planned:
        if laws.controller(variants.controller_of(item.controller)).observer is None:
            continue   # no d^, no bound
        label = variants.label(item.controller)
        bounds[HEADLINE_BOUNDS].setdefault(label, list(disturbance_bounds(item.values)))
        bounds[other].setdefault(label, list(disturbance_bounds(
            (alternative or item).values)))
        if alternative is not None:
            rerun.append(item.run_id)
    errors = {}
    for item, alternative in planned:
        if alternative is not None:
            summary = results[alternative.run_id][0]
            errors[item.run_id] = {name: summary.get(name) for name in (
                'rms_error_m', 'max_abs_error_m', 'last_cycle_rms_error_m',
                'last_cycle_max_abs_error_m')}
    return {'headline': HEADLINE_BOUNDS, 'other': other, 'bounds': bounds, 'rerun': rerun,
            'other_errors': errors, 'claims': {other: other_claims},
            'directory': OTHER_BOUNDS_DIRECTORY}


def seed_runs(item, seeds):
    """Return the runs of ``item`` on the noise seeds after its own, or none without noise."""
    if not item.values.get('sensors.noise'):
        return []
    first = int(item.values['sensors.noise_seed'])
    return [dataclasses.replace(item, run_id=f'{item.run_id}@seed{seed}',
                                values=dict(item.values, **{'sensors.noise_seed': seed}),
                                directory=os.path.join(os.path.dirname(item.directory),
                                                       SEEDS_DIRECTORY, f'seed{seed}',
                                                       item.run_id),
                                with_figures=False)
            for seed in range(first + 1, first + seeds)]


def _noise_seeds(claims, planned, seeded, measured, results, definitions=None):
    """
    Decide the claims again on each other noise seed; mark each claim with its count.

    ``claims`` are ``verdict.evaluate_claims``'s results of ``definitions`` (default: the
    paper's) on the headline's runs ``measured``.

    A claim whose numbers are the same on every seed (its runs have no noise) is marked
    ``independent``; the others get ``held`` of ``decided`` seeds, the headline's included.
    Return summary.json's ``noise_seeds``.
    """
    per_seed = {}
    for item, runs_of_item in zip(planned, seeded):
        for run in runs_of_item:
            seed = int(run.values['sensors.noise_seed'])
            per_seed.setdefault(seed, dict(measured))[(item.case, item.controller)] = \
                results[run.run_id][0]
    decide = functools.partial(verdict.evaluate_claims, claims=definitions or verdict.CLAIMS)
    decided = {seed: decide(runs) for seed, runs in sorted(per_seed.items())}
    if not decided:
        return None   # one seed only: nothing to count
    for index, claim in enumerate(claims):
        others = [found[index] for found in decided.values()]
        verdicts = [claim['held']] + [other['held'] for other in others]
        claim['noise_seeds'] = {
            'independent': all(other['numbers'] == claim['numbers'] for other in others),
            'held': sum(held is True for held in verdicts),
            'decided': sum(held is not None for held in verdicts)}
    return {'seeds': sorted(per_seed), 'directory': SEEDS_DIRECTORY,
            'held': {str(seed): [claim['held'] for claim in found]
                     for seed, found in decided.items()}}


def cause_run(cause, item, base, out):
    """Return ``item`` run again with ``cause``'s change on ``base`` (its untuned values)."""
    values = dict(bounds_for(base, item.controller, cause.bounds or HEADLINE_BOUNDS),
                  **dict(cause.overrides))
    return dataclasses.replace(item, run_id=f'{item.run_id}@claim{cause.claim}', values=values,
                               directory=os.path.join(out, CAUSES_DIRECTORY,
                                                      f'claim{cause.claim}', item.run_id),
                               with_figures=False)


def _causes(claims, cause_runs, measured, results, definitions=None):
    """
    Decide each cause's claim again on its changed runs; give the claim its ``cause``.

    ``cause_runs``: ``[(Cause, item, changed item), ...]``; ``claims``: the headline's
    decisions of ``definitions`` (default: the paper's claims). A cause is ``shown`` when
    the changed runs flip the verdict.
    """
    definitions = definitions or verdict.CLAIMS
    changed = {}
    for cause, item, run in cause_runs:
        changed.setdefault(cause, dict(measured))[(item.case, item.controller)] = \
            results[run.run_id][0]
    for cause, runs_of_cause in changed.items():
        claim = claims[cause.claim - 1]
        again = verdict.evaluate_claim(definitions[cause.claim - 1], runs_of_cause)
        claim['cause'] = {
            'text': cause.text, 'change': cause.change,
            'runs': [f'{case} {variants.label(label)}' for case, label in cause.runs],
            'held': again['held'], 'margin': again['margin'],
            'shown': again['held'] is not None and again['held'] != claim['held']}


def loop_margins(planned, case=MARGINS_CASE):
    """
    Return summary.json's ``margins``: each run of ``case``'s loop margins, or None.

    ``core.margins.loop_margins`` without the empirical search (docs/MARGINS.md): the worst
    case over the stroke range the run visits, and whether a phase margin of at least
    ``margins.ADMITTED_PHASE_MARGIN_DEG`` admits the loop.
    """
    found = {}
    for item, _ in planned:
        if item.case == case:
            result = margins.loop_margins(item.values, variants.controller_of(item.controller),
                                          empirical=False).to_dict()
            found[item.controller] = {'label': variants.label(item.controller),
                                      'admitted': result['admitted'],
                                      'stable': all(point['stable']
                                                    for point in result['points']),
                                      'worst': result['worst']}
    if not found:
        return None
    return {'case': case, 'admitted_phase_margin_deg': margins.ADMITTED_PHASE_MARGIN_DEG,
            'runs': found}


def run_name(scenario, controller):
    """Return the directory name of one run of the matrix, e.g. ``on_slow_edobnc``."""
    return f'{scenario}_{controller}'


@dataclasses.dataclass(frozen=True)
class Comparison:
    """
    An overlay of the tracking errors of some controllers of one scenario.

    Besides the ``compare_<scenario>.png`` of every scenario, an extra comparison reproduces
    one figure of the paper (``source``); REPORT.md gives it a section with the errors of
    ``controllers``, ``note`` and the claims whose source names ``source``.
    """

    figure: str
    scenario: str
    controllers: tuple
    source: str
    note: str = ''


EXTRA_COMPARISONS = (
    Comparison('compare_rig_on_slow_fig22.png', 'rig_on_slow',
               ('edobnc', 'arc', 'obcc', 'edobnc_tuned'), 'Fig. 22',
               "EDOBNC runs with the paper's gains (Table 2); the claims judge it so. ARC and "
               'OBCC are reconstructions of the cited designs (core/laws/arc.py, '
               'core/laws/obcc.py): their equations and gains could not be read from the '
               'original papers (docs/baselines_research.md, section 0), so this comparison '
               "measures our baselines, not the paper's. They run with the gains tuned on this "
               'rig (params/tuned/rig.yaml); EDOBNC tuned is EDOBNC with the gains the same '
               'procedure gives it (params/tuned/rig_edobnc.yaml). The procedure: '
               'tools/tune_rig.py, the sweep of params/studies/rig_tuning.yaml, three loop gains '
               'per controller at 1/16 to 4 times the default (343 runs each), the least '
               'last-cycle RMS error with at most 1 % saturation and at most 0.5 V of valve '
               'command above 50 Hz; its report: docs/tuning/rig/REPORT.md. A controller with '
               'no run meeting that keeps its defaults.'),
)


def comparisons(scenario):
    """Return the overlays of the scenario named ``scenario``: the plain one, then extras."""
    return [Comparison(f'compare_{scenario}.png', scenario, CONTROLLERS, '')] + [
        extra for extra in EXTRA_COMPARISONS if extra.scenario == scenario]


def _write_comparison(comparison, scenario, scenario_runs, out):
    missing = [name for name in comparison.controllers if name not in scenario_runs]
    if missing:
        raise ScenarioError(f'{comparison.figure} needs runs of {", ".join(missing)} in '
                            f'{scenario.name} (EXTRA_CONTROLLERS)')
    plotting.compare_errors(
        {variants.label(name): scenario_runs[name] for name in comparison.controllers},
        os.path.join(out, comparison.figure),
        f'Tracking errors, {scenario.plant} plant, {scenario.scenario.trajectory} trajectory, '
        f'solenoid {scenario.scenario.solenoid}'
        + (f' ({comparison.source})' if comparison.source else ''))


@dataclasses.dataclass(frozen=True)
class MatrixRun:
    """One run of the matrix, as the engine hands it to a worker (``run_id``: its name)."""

    run_id: str
    case: str
    controller: str          # the run label (``variants``)
    values: dict
    duration: float
    directory: str
    defaults: dict
    params_file: object
    with_figures: bool


def run_matrix_item(item):
    """
    Simulate one run of the matrix and write its directory; return what the client needs.

    ``(summary, errors)``: its metrics (``runs.simulate_and_write``) and a RunData of only
    its time and tracking error, for the overlays.
    """
    summary, run = runs.simulate_and_write(
        item.values, variants.controller_of(item.controller), item.duration, item.directory,
        item.case, item.defaults, item.params_file, item.with_figures)
    errors = RunData(time=run.time, signals={'tracking_error': run.error}, info=run.info,
                     units={'tracking_error': run.unit('tracking_error')})
    return summary, errors


def _failed_matrix_run(item, failure):
    """Return ``failure``: ``reproduce`` raises it (a run of the matrix never fails quietly)."""
    return failure


def _raise(item, failure):
    if isinstance(failure.error, Exception):
        raise failure.error
    raise RuntimeError(f'run {item.run_id}: {failure.reason}')


def matrix_engine(workers=None, scheduler=None, runs=None):
    """
    Return the engine's scheduler for the matrix (a context manager, not started).

    ``workers`` local processes (default every core, no more than ``runs``; 0: in this
    process) or the Dask ``scheduler``.
    """
    if not scheduler and workers is None:
        workers = os.cpu_count() or 1
    if not scheduler and workers and runs:
        workers = max(1, min(workers, runs))
    return engine.scheduler(workers, scheduler, run_matrix_item, _failed_matrix_run)


def run_matrix(items, workers=None, scheduler=None, running=None):
    """
    Return ``{run_id: (summary, errors)}`` of the matrix's ``items`` (``run_matrix_item``).

    On the engine (``matrix_engine(workers, scheduler)``), or on ``running``, a scheduler
    already started. A run that raises raises here, with its own exception.
    """
    items = list(items)
    if running is None:
        with matrix_engine(workers, scheduler, len(items)) as started:
            return run_matrix(items, running=started)
    results = {}
    for batch in running.results(items, len(items), run_matrix_item, _failed_matrix_run):
        for item, result in batch:
            if isinstance(result, engine.Failure):
                _raise(item, result)
            results.setdefault(item.run_id, result)
    return results


def reproduce(common, duration, out, chosen=None, defaults=None, params_file=None,
              with_figures=True, with_robustness=True, workers=None, scheduler=None,
              noise_seeds=NOISE_SEEDS):
    """
    Run the matrix; write the runs, the overlays, summary.json and REPORT.md into ``out``.

    Parameters
    ----------
    common : dict
        Validated flat parameters for every run; each scenario then sets
        SCENARIO_PARAMETERS.
    duration : float
        Simulated time per run [s]; a slow case runs at least LIMIT_CYCLE_DURATION.
    out : str
        Output directory (created if needed).
    chosen : list of Scenario, optional
        The scenarios to run (default: all of ``scenarios()``), each on the plants
        ``cases`` gives it.
    defaults : dict, optional
        The default parameters (loaded when not given).
    params_file : str, optional
        The params file ``common`` came from, recorded in each run's metrics.
    with_figures : bool
        Write every run's figures; the overlays are written either way.
    with_robustness : bool
        Also run the robustness study (``robustness.run``: Fig. 22 across the plant profiles
        and the mismatches, as long as a slow case) for REPORT.md's robustness section, and
        the disturbance-bound studies (``sensitivity.report_data``) for its section on
        Assumption 2.
    workers : int, optional
        Local worker processes of the engine (default: every core; 0: in this process).
    scheduler : str, optional
        A Dask scheduler's address, instead of the local pool.
    noise_seeds : int
        The noise seeds each claim is decided on (1: only the params' own).

    Returns
    -------
    dict
        The content of summary.json: ``runs`` (metrics per run name), ``capacity`` per
        case (``core.capacity``), ``claims`` (``verdict.evaluate_claims``), the overlay
        figures, ``cases`` with their ``plants`` and ``case_durations_s``, ``robustness``
        (``robustness.to_json`` and its figure, or None), ``disturbance_bounds``
        (``sensitivity.report_data``, or None), ``bound_choices`` (the claims decided again
        with the other choice of BOUND_CHOICES, ``_bound_choices``), ``noise_seeds``
        (``_noise_seeds``; each claim has its count), each claim's ``cause`` where
        claims.CAUSES names one (``_causes``), ``margins`` (``loop_margins``), and the
        settings.

    """
    chosen = scenarios() if chosen is None else list(chosen)
    defaults = config.load_parameters() if defaults is None else defaults
    os.makedirs(out, exist_ok=True)
    measured = {}        # (case, controller): metrics, for the claims
    named = {}           # run name: metrics, for summary.json
    capacities = {}
    durations = {}
    plants = {}
    figures = []
    extra_comparisons = []
    planned = []
    cause_runs = []
    other_choice = [choice for choice in BOUND_CHOICES if choice != HEADLINE_BOUNDS][0]
    for case in cases(chosen):
        values = case.apply(common)
        capacities[case.name] = capacity.capacity(values)
        durations[case.name] = case.duration(duration)
        plants[case.name] = case.plant
        for controller in scenario_controllers(case.name):   # a run label: variants
            name = run_name(case.name, controller)
            tuned = variants.values_for(values, case.plant, controller)
            item = MatrixRun(
                run_id=name, case=case.name, controller=controller,
                values=bounds_for(tuned, controller), duration=durations[case.name],
                directory=os.path.join(out, name), defaults=defaults, params_file=params_file,
                with_figures=with_figures)
            other_values = bounds_for(tuned, controller, other_choice)
            alternative = None
            if disturbance_bounds(other_values) != disturbance_bounds(item.values):
                alternative = dataclasses.replace(
                    item, run_id=f'{name}@{other_choice}', values=other_values,
                    directory=os.path.join(out, OTHER_BOUNDS_DIRECTORY, name),
                    with_figures=False)
            planned.append((item, alternative))
            cause_runs.extend((cause, item, cause_run(cause, item, values if cause.untuned
                                                      else tuned, out))
                              for cause in claim_list.CAUSES if (case.name, controller) in
                              cause.runs)
    seeded = [seed_runs(item, noise_seeds) for item, _ in planned]
    robust = bounds = None
    with matrix_engine(workers, scheduler) as running:   # one pool for all the runs
        results = run_matrix([item for pair in planned for item in pair if item is not None]
                             + [run for runs_of_item in seeded for run in runs_of_item]
                             + [run for _, _, run in cause_runs],
                             running=running)
        if with_robustness:
            result = robustness.run(out, duration=max(duration, LIMIT_CYCLE_DURATION),
                                    running=running)
            bounds = sensitivity.report_data(running=running)
    for case in cases(chosen):
        scenario_runs = {}
        for controller in scenario_controllers(case.name):
            name = run_name(case.name, controller)
            summary, run = results[name]
            summary['scenario']['plant'] = case.plant
            summary['scenario']['run'] = controller
            summary['scenario']['tuned_gains'] = variants.tuned_of(case.plant, controller)
            measured[(case.name, controller)] = summary
            named[name] = summary
            scenario_runs[controller] = run
        for comparison in comparisons(case.name):
            _write_comparison(comparison, case, scenario_runs, out)
            figures.append(comparison.figure)
            if comparison.source:
                extra_comparisons.append(dataclasses.asdict(comparison))
    if with_robustness:
        robust = dict(robustness.to_json(result), figure=robustness.FIGURE)
        robustness.figure(result['cells'], os.path.join(out, robustness.FIGURE),
                          'Fig. 22 controllers across plants and nominal-model mismatches '
                          '(solenoid on, slow)')
    other_measured = dict(measured)
    for item, alternative in planned:
        if alternative is not None:
            other_measured[(item.case, item.controller)] = results[alternative.run_id][0]
    choices = _bound_choices(planned, verdict.evaluate_claims(other_measured), results)
    claims = verdict.evaluate_claims(measured)
    seeds = _noise_seeds(claims, [item for item, _ in planned], seeded, measured, results)
    _causes(claims, cause_runs, measured, results)
    loop_figures = loop_margins(planned)
    names = [scenario.name for scenario in chosen]
    summary = metrics.json_ready({
        'duration_s': duration, 'sample_time_s': common['sample_time'],
        'case_durations_s': durations, 'plants': plants,
        'controllers': list(CONTROLLERS),
        'extra_controllers': {name: list(EXTRA_CONTROLLERS[name])
                              for name in plants if name in EXTRA_CONTROLLERS},
        'scenarios': names, 'cases': list(plants),
        'parameters_differing_from_defaults': runs.differing_parameters(
            {name: value for name, value in common.items()
             if name not in SCENARIO_PARAMETERS}, defaults),
        'runs': named, 'capacity': capacities, 'claims': claims, 'noise_seeds': seeds,
        'margins': loop_figures,
        'comparison_figures': figures, 'extra_comparisons': extra_comparisons,
        'robustness': robust, 'disturbance_bounds': bounds, 'bound_choices': choices})
    with open(os.path.join(out, SUMMARY_FILE), 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=2)
    report.write_report(os.path.join(out, REPORT_FILE), summary)
    return summary
