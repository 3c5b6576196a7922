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
Alignment of a recording by sample stamp: a RunData with the simulation's signal names.

A sample is aligned when its stamp is on every required topic: the measurement (the
measurement topic; in bags of version 0.1 the joint states and the chamber pressures), the
reference, and the valve command or the controller state that carries it. Messages are
paired by the sample stamp they carry, never by the time the bag received them. The
optional topics (estimates, sliding variable, true load force) and the controller state's
own fields join where they have the stamp and are NaN where they do not; a topic the bag
does not have gives no signal. Beside the measurement topic the rod's JointState is
optional too: its effort is the driving force where the bag has it (NaN at a sample it
lacks), else the driving force is computed from the pressures (settings ``driving_force``).
The sample report counts everything else: stamps present on some topics only, gaps in the
sample counter, duplicates and rejected messages.
"""

import collections

from edob_hydraulics.bag import contract as topic_contract
from edob_hydraulics.bag.errors import BagError
from edob_hydraulics.core import actuator, observer
from edob_hydraulics.core.rundata import RunData, SIGNAL_UNITS, units_of
from edob_hydraulics.evaluation import settings as run_settings
import msg_adapters
import numpy as np

NS_PER_S = float(msg_adapters.NANOSECONDS)
UNKNOWN_UNIT = 'unknown'
# The signal order of a simulation (a recording has no true_* but the load force).
MEASURED = ('sample', 'stamp', 'rod_position', 'rod_velocity', 'piston_pressure',
            'rod_pressure', 'supply_pressure', 'true_load_force')
JOINT = topic_contract.JOINT_STATES_KEY
# What actuator.force needs of the parameters: the two areas [m^2].
Areas = collections.namedtuple('Areas', ('piston_area', 'annulus_area'))
LAW_FIRST = topic_contract.DERIVED_STATE_FIELDS
LAST = ('sliding_variable',) + topic_contract.topic_signals('reference') + ('driving_force',)


def valve_topic(recording):
    """Return ``(Topic, field)`` the valve command is taken from."""
    topics = recording.topics
    if 'valve_command' in topics:
        return topics['valve_command'], topics['valve_command'].fields[0]
    return topics['controller_state'], topic_contract.VALVE_SIGNAL


def _at(topic, stamp_ns):
    """Return ``(rows, present)``: indices of ``stamp_ns`` in the topic and where present."""
    index = np.searchsorted(topic.stamp_ns, stamp_ns)
    index = np.minimum(index, max(topic.stamp_ns.size - 1, 0))
    present = topic.stamp_ns[index] == stamp_ns if topic.stamp_ns.size else \
        np.zeros(stamp_ns.size, dtype=bool)
    return index, present


def _sorted_unique(values):
    """Return the sorted distinct values (np.unique, without its hash table's cost)."""
    values = np.sort(values, kind='stable')
    keep = np.ones(values.size, dtype=bool)
    keep[1:] = values[1:] != values[:-1]
    return values[keep]


def _gap_figures(samples):
    """Return ``(missing, largest run)`` of a sorted unique sample counter."""
    if samples.size < 2:
        return 0, 0
    steps = np.diff(samples) - 1
    return int(steps[steps > 0].sum()), int(max(steps.max(), 0))


def measurement_topics(recording):
    """Return the Topics the measurement of a recording is taken from (its form's)."""
    form = topic_contract.measurement_form(recording.topics)
    return [recording.topics[key] for key in form]


def _sample_report(recording, required, common, sample_time):
    """Return the sample report of the aligned stamps ``common`` (see the module docstring)."""
    topics = recording.topics
    joint = topics.get(JOINT)
    stamped = [topic for topic in required if topic is not joint]
    counter = stamped[0]   # the measurement topic, or the older chamber pressures
    union = _sorted_unique(np.concatenate([topic.stamp_ns for topic in required]))
    rows, _ = _at(counter, common)
    sample = counter.sample[rows]
    inconsistent = 0
    for topic in stamped[1:]:
        rows, present = _at(counter, topic.stamp_ns)
        inconsistent += int(np.count_nonzero(present & (counter.sample[rows] != topic.sample)))
    counters = np.concatenate([topic.sample for topic in stamped])
    first, last = int(counters.min()), int(counters.max())
    padded = np.concatenate([[first - 1], np.sort(sample), [last + 1]])
    gaps = np.diff(padded) - 1
    report = {
        'aligned_samples': int(common.size),
        'first_sample': first,
        'last_sample': last,
        'expected_samples': last - first + 1,
        'missing_samples': int(last - first + 1 - common.size),
        'largest_gap_samples': int(gaps.max()),
        'largest_gap_s': int(gaps.max()) * sample_time,
        'largest_stamp_interval_s': float(np.diff(common).max() / NS_PER_S)
        if common.size > 1 else 0.0,
        'stamps_not_on_every_required_topic': int(union.size - common.size),
        'stamps_with_another_sample_counter': inconsistent,
        'topics': {},
    }
    for topic in topics.values():
        entry = {'messages': topic.messages, 'samples': int(topic.stamp_ns.size),
                 'rejected': dict(sorted(topic.rejected.items())),
                 'duplicate_stamps': topic.duplicates}
        if any(topic is other for other in required):
            entry['stamps_missing'] = int(union.size - topic.stamp_ns.size)
        if topic is not joint:
            missing, largest = _gap_figures(_sorted_unique(topic.sample))
            entry['sample_counter_gaps'] = missing
            entry['largest_sample_counter_gap'] = largest
        report['topics'][topic.name] = entry
    return report, sample


def _joined(topic, common):
    """Return ``{field: values at common}`` of an optional topic, NaN where it lacks a stamp."""
    rows, present = _at(topic, common)
    return {field: np.where(present, topic.column(field)[rows], np.nan)
            for field in topic.fields}


def _join_joint_states(recording, common, found, settings):
    """
    Add the driving force to ``found`` beside the measurement topic; return the notes.

    The JointState's effort where the bag has the joint states (NaN at a sample they lack),
    else ``actuator.force`` of the measured pressures and the ``cylinder_areas`` setting.
    The JointState's position and velocity are the measurement topic's; a difference is
    noted.
    """
    topics = recording.topics
    notes = []
    unused = [topics[key].name for key in topic_contract.OLDER_MEASUREMENT_KEYS
              if key in topics and key != JOINT]
    if unused:
        notes.append(f'{", ".join(unused)}: not used, '
                     f'{topics[topic_contract.MEASUREMENT_KEY].name} carries the pressures')
    if JOINT not in topics:
        areas = Areas(*(float(area) for area in settings['cylinder_areas']['value']))
        found[topic_contract.DRIVING_FORCE] = actuator.force(
            found['piston_pressure'], found['rod_pressure'], areas)
        return notes
    joint = topics[JOINT]
    values = _joined(joint, common)
    position, velocity, effort = (values[field] for field in joint.fields)
    found[topic_contract.DRIVING_FORCE] = effort
    lacking = int(np.count_nonzero(np.isnan(effort)))
    if lacking:
        notes.append(f'{joint.name}: {lacking} aligned samples without a JointState, their '
                     'driving_force is NaN')
    differ = [name for name, value in (('rod_position', position), ('rod_velocity', velocity))
              if not np.array_equal(np.where(np.isnan(value), found[name], value),
                                    found[name])]
    if differ:
        notes.append(f'{joint.name}: {", ".join(differ)} differ from '
                     f'{topics[topic_contract.MEASUREMENT_KEY].name}, whose values are used')
    return notes


def _from_last_restart(measurement, common):
    """
    Return the stamps of ``common`` from the last restart of the sample counter on, and a note.

    The counter goes back where a run started over in the recording: a plant restarted, or
    a hardware bridge activated after it had published while inactive. The run evaluated is
    the last one; the note (None where the counter never went back) says how much went
    before it.
    """
    counter = measurement.sample
    back = np.flatnonzero(counter[1:] < counter[:-1])
    if back.size == 0:
        return common, None
    start = measurement.stamp_ns[back[-1] + 1]
    kept = common[common >= start]
    if kept.size == 0:
        return common, None
    return kept, (f'{measurement.name}: the sample counter starts over {back.size} time(s); '
                  f'the last run is evaluated, {common.size - kept.size} aligned samples '
                  'before it are left out')


def align(recording, options=None, settings=None):
    """
    Return the RunData of a recording and its sample report.

    Parameters
    ----------
    recording : Recording
        A decoded bag (``bag.read_bag``).
    options : Options, optional
        Flags and params-file defaults (``settings.default_options()`` by default).
    settings : dict, optional
        The resolved settings (``settings.resolve_settings``), when the caller has them.

    Returns
    -------
    tuple
        ``(run, report)``. ``run`` is a RunData whose signals have the names of a
        simulation's (``sample`` and ``stamp`` included) and whose info comes from the bag,
        the flags and the params file; ``run.info.source`` is the bag. ``report`` is the
        sample report; its ``notes`` say what the alignment noticed (a controller-state field
        or a JointState value that differs from its own topic's, samples without a
        JointState, a topic of the older measurement form not used, fields of unknown unit).

    Raises
    ------
    BagError
        No sample stamp is common to the required topics.
    CustomDataError, EvaluationError
        A bad custom_data value, or a params file whose law estimates cannot be built.

    """
    if settings is None:
        settings = run_settings.resolve_settings(recording,
                                                 options or run_settings.default_options())
    notes = []
    info = run_settings.run_info(recording, settings)
    topics = recording.topics
    valve, valve_field = valve_topic(recording)
    form = topic_contract.measurement_form(topics)
    required = [topics[key] for key in form + topic_contract.REQUIRED_KEYS] + [valve]
    common = required[0].stamp_ns
    for topic in required[1:]:
        common = np.intersect1d(common, topic.stamp_ns, assume_unique=True)
    if common.size == 0:
        raise BagError(f'{recording.path}: no sample stamp is common to the required topics '
                       f'({", ".join(topic.name for topic in required)})')
    common, restart_note = _from_last_restart(required[0], common)
    if restart_note:
        notes.append(restart_note)
    report, sample = _sample_report(recording, required, common, info.sample_time)
    found = {'sample': sample, 'stamp': common}
    for key in form + topic_contract.REQUIRED_KEYS:
        topic = topics[key]
        rows, _ = _at(topic, common)
        for field, name in zip(topic.fields, topic_contract.topic_signals(key, topic.fields)):
            found[name] = topic.column(field)[rows]
    if JOINT not in form:
        notes += _join_joint_states(recording, common, found, settings)
    rows, _ = _at(valve, common)
    found['valve_command'] = valve.column(valve_field)[rows]
    found['tracking_error'] = found['rod_position'] - found['reference_position']
    for key in topic_contract.OPTIONAL_KEYS:
        if key in topics:
            values = _joined(topics[key], common)
            names = topic_contract.topic_signals(key, topics[key].fields)
            found.update(zip(names, (values[field] for field in topics[key].fields)))
    law = run_settings.law_module(recording.law)
    units = dict(law.UNITS) if law is not None else {}
    state_fields = ()
    if 'controller_state' in topics:
        state = topics['controller_state']
        state_fields = state.fields
        unknown = [field for field in state.fields if field not in units
                   and field not in SIGNAL_UNITS]
        if unknown:
            notes.append(f'{state.name}: fields of no law of the controller table '
                         f'({", ".join(unknown)}), unit {UNKNOWN_UNIT}')
            units.update(dict.fromkeys(unknown, UNKNOWN_UNIT))
        joined = _joined(state, common)
        differ = []
        for field in state.fields:
            if field in topic_contract.DERIVED_STATE_FIELDS:
                continue
            if field not in found:
                found[field] = joined[field]
            elif not np.array_equal(found[field], joined[field], equal_nan=True):
                differ.append(field)  # the dedicated topic is the contract's source
        if differ:
            notes.append(f'{state.name}: fields {", ".join(differ)} differ from their own '
                         'topics, whose values are used')
    # A law's own estimates (ARC's b1^) sit among its fields, the observer's before them.
    observer_fields = observer.ESTIMATE_FIELDS if 'estimates' in topics else ()
    order = MEASURED + observer_fields + LAW_FIRST + tuple(state_fields) + LAST
    names = list(dict.fromkeys(name for name in order if name in found))
    signals = {name: found[name] for name in names}
    time = (common - common[0]) / NS_PER_S
    report['notes'] = notes
    return RunData(time=time, signals=signals, info=info,
                   units=units_of(names, units)), report
