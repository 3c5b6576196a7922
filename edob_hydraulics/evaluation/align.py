"""
Alignment of a recording by sample stamp: a RunData with the simulation's signal names.

A sample is aligned when its stamp is on every required topic (joint states, chamber
pressures, reference, and the valve command or the controller state that carries it).
Messages are paired by the sample stamp they carry, never by the time the bag received
them. The optional topics (estimates, sliding variable, true load force) and the controller
state's own fields join where they have the stamp and are NaN where they do not; a topic the
bag does not have gives no signal. The sample report counts everything else: stamps present
on some topics only, gaps in the sample counter, duplicates and rejected messages.
"""

from edob_hydraulics.bag import contract as topic_contract
from edob_hydraulics.bag.errors import BagError
from edob_hydraulics.core import observer
from edob_hydraulics.core.rundata import RunData, SIGNAL_UNITS, units_of
from edob_hydraulics.evaluation import settings as run_settings
import msg_adapters
import numpy as np

NS_PER_S = float(msg_adapters.NANOSECONDS)
UNKNOWN_UNIT = 'unknown'
# The signal order of a simulation (a recording has no true_* but the load force).
MEASURED = ('sample', 'stamp', 'rod_position', 'rod_velocity', 'piston_pressure',
            'rod_pressure', 'true_load_force')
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


def _sample_report(recording, required, common, sample_time):
    """Return the sample report of the aligned stamps ``common`` (see the module docstring)."""
    topics = recording.topics
    joint = topics['joint_states']
    pressures = topics['chamber_pressures']
    stamped = [topic for topic in required if topic is not joint]
    union = _sorted_unique(np.concatenate([topic.stamp_ns for topic in required]))
    rows, _ = _at(pressures, common)
    sample = pressures.sample[rows]
    inconsistent = 0
    for topic in stamped[1:]:
        rows, present = _at(pressures, topic.stamp_ns)
        inconsistent += int(np.count_nonzero(present & (pressures.sample[rows] != topic.sample)))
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
        that differs from its own topic's, fields of unknown unit).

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
    required = [topics[key] for key in topic_contract.REQUIRED_KEYS] + [valve]
    common = required[0].stamp_ns
    for topic in required[1:]:
        common = np.intersect1d(common, topic.stamp_ns, assume_unique=True)
    if common.size == 0:
        raise BagError(f'{recording.path}: no sample stamp is common to the required topics '
                       f'({", ".join(topic.name for topic in required)})')
    report, sample = _sample_report(recording, required, common, info.sample_time)
    found = {'sample': sample, 'stamp': common}
    joint = topics['joint_states']
    rows, _ = _at(joint, common)
    for field, name in zip(joint.fields, topic_contract.topic_signals('joint_states')):
        found[name] = joint.column(field)[rows]
    for key in ('chamber_pressures', 'reference'):
        topic = topics[key]
        rows, _ = _at(topic, common)
        for field, name in zip(topic.fields, topic_contract.topic_signals(key, topic.fields)):
            found[name] = topic.column(field)[rows]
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
