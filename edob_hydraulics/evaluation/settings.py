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
What a recording's RunInfo is made of, and where each value of it came from.

A bag may say what run it is (its custom_data, :mod:`edob_hydraulics.bag.run_info`); what it
does not say comes from the command-line flags and the params file. Flags win, then the
bag, then the params file, and every setting records its source, so metrics.json says
where each value came from.

The estimates a run is judged on: the observer's (d^ within the projection bounds of eq. 15,
b1^ and b2^ within the params file's damping bounds) when the bag has the observer's
estimates topic; else the law's own, by
``law.estimates`` of the params file, when the controller state has the layout of a law of
the controller table (ARC adapts b1^, b2^, ...; OBCC estimates a lumped disturbance).

The driving force A1 P1 - A2 P2: the rod's JointState effort where the bag has the joint
states (paired by sample stamp), else computed from the measured pressures with the
cylinder's areas of the params file (``actuator.force``); the ``driving_force`` setting
says which.
"""

import dataclasses
import os

from edob_hydraulics.bag import run_info as custom_keys
from edob_hydraulics.bag.contract import Contract, JOINT_STATES_KEY, MEASUREMENT_KEY, TOPIC_KEYS
from edob_hydraulics.bag.errors import CustomDataError
from edob_hydraulics.core import config, laws, simulation, trajectory
from edob_hydraulics.core.errors import ParameterError, TrajectoryError
from edob_hydraulics.core.rundata import RunInfo
from edob_hydraulics.errors import EdobError
import msg_adapters

NOT_RECORDED = 'not recorded in the bag'
# The driving_force setting's values: where the driving force of a recording comes from.
EFFORT = 'JointState effort'
COMPUTED_FORCE = 'A1 P1 - A2 P2'
# RunInfo.observer of a recording with the observer's estimates but no controller named:
# the observer ran, in a configuration (edob, dob, none) the bag does not say.
UNKNOWN_OBSERVER = 'unknown'


class EvaluationError(EdobError):
    """A bag cannot be evaluated with these settings; the message is one line."""


@dataclasses.dataclass(frozen=True)
class Options:
    """
    What the bag does not say: the contract's names, the params file and the flags.

    Attributes
    ----------
    topics : dict
        ``{topic key: topic name}`` (params ``topics.*``).
    joint_name : str
        The rod's joint in JointState.
    valve_names : tuple
        Valve names of the valve command.
    values : dict
        The flat parameters of the params file (the defaults, and the bounds of a law's own
        estimates).
    defaults : dict
        ``{setting: (value, source)}`` of the params file: sample_time, max_command,
        period, disturbance_bounds, damping_bounds, pressure_limits, cylinder_areas.
    max_command, period : float, optional
        Command-line overrides [V], [s]; ``period`` 0 means not periodic.
    label : str, optional
        Command-line label of the bag.

    """

    topics: dict
    joint_name: str
    valve_names: tuple
    values: dict
    defaults: dict
    max_command: float = None
    period: float = None
    label: str = None

    @property
    def contract(self):
        """Return the topic contract's names (bag.Contract)."""
        return Contract(self.topics, self.joint_name, self.valve_names)


def options_from_parameters(values, params_source='params', max_command=None, period=None,
                            label=None):
    """
    Return :class:`Options` from flat validated parameters (config.load_parameters).

    Parameters
    ----------
    values : dict
        Flat parameters.
    params_source : str
        How metrics.json names where the defaults came from.
    max_command, period : float, optional
        Command-line overrides [V], [s].
    label : str, optional
        Command-line label.

    Raises
    ------
    EvaluationError
        The parameters' trajectory cannot be built (its period is a default).

    """
    try:
        period_default = trajectory.trajectory_from_parameters(values).period
    except TrajectoryError as error:
        raise EvaluationError(f'parameters: {error}') from None
    kind = values['trajectory.kind']
    defaults = {
        'sample_time': (values['sample_time'], f'{params_source} sample_time'),
        'max_command': (values['valve.max_command'], f'{params_source} valve.max_command'),
        'period': (period_default, f'{params_source} trajectory.kind={kind}'),
        'disturbance_bounds': ((values['observer.disturbance_min'],
                                values['observer.disturbance_max']),
                               f'{params_source} observer.disturbance_min/max'),
        'damping_bounds': _damping_default(values, params_source),
        'pressure_limits': ((values['hydraulics.tank_pressure'],
                             values['hydraulics.supply_pressure']),
                            f'{params_source} hydraulics.tank_pressure/supply_pressure'),
        'cylinder_areas': ((values['cylinder.piston_area'], values['cylinder.annulus_area']),
                           f'{params_source} cylinder.piston_area/annulus_area'),
    }
    contract = Contract.from_parameters(values)
    return Options(topics={key: contract.topics[key] for key in TOPIC_KEYS},
                   joint_name=contract.joint_name, valve_names=contract.valve_names,
                   values=dict(values), defaults=defaults, max_command=max_command,
                   period=period, label=label)


def _damping_default(values, params_source):
    """Return the projection bounds of b1^ and b2^ of the params file, if it has them."""
    names = ('observer.damping_min', 'observer.damping_max')
    if not all(name in values for name in names):
        return None, f'no {names[0]}/max in {params_source}'
    return (values[names[0]], values[names[1]]), f'{params_source} observer.damping_min/max'


def default_options(params_file=None, **overrides):
    """Return the options of the params file (the package's defaults without one)."""
    try:
        values = config.load_parameters(params_file)
    except ParameterError as error:
        raise EvaluationError(str(error)) from None
    source = f'params file {params_file}' if params_file else 'default params'
    return options_from_parameters(values, params_source=source, **overrides)


def law_module(name):
    """Return the module of the law called ``name`` (``cascade``, ``arc``), or None."""
    for entry in laws.CONTROLLERS.values():
        if msg_adapters.law_name(entry.law) == name:
            return laws.law_module(entry)
    return None


def _recorded(recording):
    """Return what the bag's custom_data says, and the package's keys it does not know."""
    try:
        return custom_keys.from_custom_data(recording.custom)
    except CustomDataError as error:
        raise CustomDataError(f'{recording.path}: {error}') from None


def custom_notes(recording):
    """Return the notes on the bag's custom_data: keys of the package this version ignores."""
    _, unknown = _recorded(recording)
    return [f'custom_data keys this version does not know, ignored: {", ".join(unknown)}'] \
        if unknown else []


def _label(recording, options, recorded):
    if options.label:
        return options.label, '--label'
    if 'controller' in recorded:
        return laws.label(recorded['controller']), custom_keys.source('controller')
    if recording.law:
        return recording.law, 'controller state layout'
    return os.path.basename(os.path.normpath(recording.path)), 'bag name'


def _observer(recording, options, controller):
    """Return ``(RunInfo.observer, source)`` of a recording."""
    entry = laws.CONTROLLERS.get(controller)
    if entry is not None:
        return entry.observer, f'controller table entry of {controller}'
    if 'estimates' in recording.topics:
        return UNKNOWN_OBSERVER, (f'{options.topics["estimates"]} in the bag, no controller '
                                  'recorded')
    return None, f'no {options.topics["estimates"]} in the bag'


def _estimates(recording, options, bounds, damping=None):
    """Return ``(RunInfo.estimates, source)``: see the module docstring."""
    if 'estimates' in recording.topics:
        limits = {'d': bounds, 'b1': damping, 'b2': damping}
        return (tuple((name, signal, limits.get(name))
                      for name, signal in simulation.OBSERVER_ESTIMATES),
                f'observer estimates {options.topics["estimates"]}')
    law = law_module(recording.law)
    if law is None:
        return (), f'no {options.topics["estimates"]} in the bag'
    try:
        own = law.estimates(options.values)
    except ParameterError as error:
        raise EvaluationError(f'parameters: {error}') from None
    found = tuple((name, field, tuple(limits) if limits is not None else None)
                  for name, (field, limits) in own.items())
    if not found:
        return (), f'no {options.topics["estimates"]} in the bag, and the {recording.law} ' \
                   'law estimates nothing itself'
    return found, (f"the {recording.law} law's own estimates in the controller state, "
                   'bounds of the params file')


def _driving_force(recording, options):
    """Return ``(driving_force setting, source)``: see the module docstring."""
    joint = options.topics[JOINT_STATES_KEY]
    if JOINT_STATES_KEY in recording.topics:
        return EFFORT, f'{joint} effort, paired by sample stamp'
    return COMPUTED_FORCE, (f'computed from the pressures of '
                            f'{options.topics[MEASUREMENT_KEY]} with the '
                            f'cylinder_areas setting (the bag has no {joint} sample)')


def resolve_settings(recording, options):
    """
    Return ``{name: {'value': ..., 'source': ...}}``: the settings of a recording.

    The settings are ``label``, ``controller``, ``observer``, ``trajectory``, ``solenoid_on``,
    ``sample_time``, ``max_command``, ``period`` (None: not periodic, no per-cycle figures),
    ``disturbance_bounds``, ``damping_bounds`` (of b1^ and b2^, the params file's; None
    without them), ``pressure_limits``, ``cylinder_areas`` ((A1, A2) [m^2]),
    ``driving_force`` (EFFORT or COMPUTED_FORCE) and ``estimates``. Flags win, then the
    bag's custom_data, then the params file.

    Raises
    ------
    CustomDataError
        The bag's custom_data has a bad value (the key is named, not the value).
    EvaluationError
        The params file's law estimates cannot be built.

    """
    recorded, _ = _recorded(recording)
    settings = {}
    settings['label'] = _label(recording, options, recorded)
    for name in ('controller', 'trajectory', 'solenoid_on'):
        settings[name] = (recorded[name], custom_keys.source(name)) if name in recorded \
            else (None, NOT_RECORDED)
    settings['observer'] = _observer(recording, options, recorded.get('controller'))
    for name in ('sample_time', 'max_command'):
        if name == 'max_command' and options.max_command is not None:
            settings[name] = (float(options.max_command), '--max-command')
        elif name in recorded:
            settings[name] = (recorded[name], custom_keys.source(name))
        else:
            settings[name] = options.defaults[name]
    if options.period is not None:
        settings['period'] = (float(options.period) or None, '--period')
    elif 'period' in recorded:
        settings['period'] = (recorded['period'], custom_keys.source('trajectory_period'))
    else:
        settings['period'] = options.defaults['period']
    if 'disturbance_bounds' in recorded:
        settings['disturbance_bounds'] = (recorded['disturbance_bounds'], custom_keys.source(
            'disturbance_min', 'disturbance_max'))
    else:
        settings['disturbance_bounds'] = options.defaults['disturbance_bounds']
    settings['pressure_limits'] = options.defaults['pressure_limits']
    settings['cylinder_areas'] = options.defaults['cylinder_areas']
    settings['driving_force'] = _driving_force(recording, options)
    settings['damping_bounds'] = options.defaults['damping_bounds']
    settings['estimates'] = _estimates(recording, options, settings['disturbance_bounds'][0],
                                       settings['damping_bounds'][0])
    return {name: {'value': value, 'source': source}
            for name, (value, source) in settings.items()}


def run_info(recording, settings):
    """Return the RunInfo of a recording from its resolved settings."""
    value = {name: entry['value'] for name, entry in settings.items()}
    return RunInfo(controller=value['controller'], observer=value['observer'],
                   label=value['label'],
                   trajectory=value['trajectory'], solenoid_on=value['solenoid_on'],
                   sample_time=value['sample_time'], max_command=value['max_command'],
                   period=value['period'], pressure_limits=tuple(value['pressure_limits']),
                   estimates=value['estimates'], source=os.path.abspath(recording.path))
