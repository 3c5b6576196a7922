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
Known-answer tests of the offline bag evaluation (edob_hydraulics.bag, edob_hydraulics.evaluation).

The bags are written with rosbags directly (edob_hydraulics.bag.writer), not with the
package's recorder, from synthetic runs whose figures are known exactly (test/bag_factory.py)
or from the offline simulation.
"""

import dataclasses
import math
import types

import bag_factory as bf
from edob_hydraulics import bag, evaluation
from edob_hydraulics.bag import decode, mcap_chunks, reader, recording, recovery, run_info, writer
from edob_hydraulics.core import config, metrics, simulation
from edob_hydraulics.core.rundata import RunData, RunInfo
import msg_adapters
import numpy as np
import pytest
from rosbags.rosbag2 import CompressionMode, Reader, storage_mcap

SAMPLE_TIME = 0.001
PER_CYCLE = 200                      # samples per reference cycle
PERIOD = PER_CYCLE * SAMPLE_TIME     # [s]
AMPLITUDES = (0.01, 0.004, 0.001)    # error amplitude of each cycle [m]
TOLERANCE = 1e-12
# The signals a simulation has that no recording can: the plant's true state.
# What only a simulation knows: the plant's true state and when its pressure clamp acted.
TRUE_STATE = {'true_position', 'true_velocity', 'true_piston_pressure', 'true_rod_pressure',
              'pressure_clamp_active'}
# The topics a bag of the current contract has, and one recorded before the measurement topic.
CURRENT_KEYS = set(bag.TOPIC_KEYS) - {'chamber_pressures'}
OLDER_KEYS = set(bag.TOPIC_KEYS) - {'measurement'}
BOTH_FORMS = ('/cylinder/measurement (or the older /cylinder/joint_states and '
              '/cylinder/chamber_pressures)')


def known_rms(amplitudes, per_cycle, extra=1):
    """Return the RMS of A_c sin(2 pi k / N) over whole cycles plus ``extra`` zero samples."""
    total = sum(a * a * per_cycle / 2.0 for a in amplitudes)
    return math.sqrt(total / (len(amplitudes) * per_cycle + extra))


@pytest.fixture
def run():
    return bf.sinusoid_run(len(AMPLITUDES), PER_CYCLE, SAMPLE_TIME, AMPLITUDES)


def options(**overrides):
    return evaluation.default_options(**overrides)


def evaluate(path, **overrides):
    return evaluation.evaluate_bag(path, options(**overrides))


def recorder_bag(path, run, storage='mcap', **kwargs):
    return writer.write_bag(str(path), writer.run_messages(run, **kwargs), storage=storage,
                            custom_data=bf.recorder_custom_data(period=PERIOD))


def replaced(messages, topic, make):
    """Return ``messages`` with the raw bytes of ``topic`` replaced by ``make(stamp)``."""
    return [(name, msgtype, stamp, make(stamp)) if name == topic else (name, msgtype, stamp, raw)
            for name, msgtype, stamp, raw in messages]


# The fast decoder against rosbags' deserializer and msg_adapters, every message type.

def _decode_both(kind, raws, batches=(7, 50), **kwargs):
    fast = decode.TopicDecoder(kind, writer.TYPESTORE, **kwargs)
    start = 0
    for size in batches:
        fast.add(raws[start:start + size])
        start += size
    fast.add(raws[start:])
    slow = decode.TopicDecoder(kind, writer.TYPESTORE, fast=False, **kwargs)
    slow.add(raws)
    return fast, slow


def _assert_same(fast, slow):
    a, b = fast.result(), slow.result()
    assert a.fields == b.fields
    np.testing.assert_array_equal(a.order, b.order)
    np.testing.assert_array_equal(a.stamp_ns, b.stamp_ns)
    np.testing.assert_array_equal(a.sample, b.sample)
    np.testing.assert_array_equal(a.values, b.values)
    assert a.rejected == b.rejected
    assert a.messages == b.messages
    return a


def _stamped_raws(labels, count, rng, bad=True):
    raws = []
    for k in range(count):
        values = rng.normal(size=len(labels) - 3) * 1e6
        raws.append(writer.serialize(writer.stamped_message(
            labels, k, 1_700_000_000_123_456_789 + k, values)))
    if bad:
        nan = writer.stamped_message(labels, count, count, [math.nan] * (len(labels) - 3))
        half = writer.array_message([(label, 1, 1) for label in labels],
                                    [1.5, 0.0, 0.0] + [0.0] * (len(labels) - 3))
        raws[3:3] = [writer.serialize(nan), writer.serialize(half)]
        big = writer.TYPESTORE.serialize_cdr(writer.stamped_message(labels, 9, 9, [1.0] * (
            len(labels) - 3)), writer.ARRAY, little_endian=False)
        raws.append(bytes(big))
    return raws


@pytest.mark.parametrize('layout', [msg_adapters.MEASUREMENT, msg_adapters.CHAMBER_PRESSURES,
                                    msg_adapters.REFERENCE, msg_adapters.ESTIMATES,
                                    msg_adapters.SLIDING_VARIABLE, msg_adapters.LOAD_FORCE],
                         ids=lambda layout: layout.name)
def test_fast_decoder_matches_rosbags_on_stamped_arrays(layout):
    raws = _stamped_raws(layout.labels, 120, np.random.default_rng(1))
    result = _assert_same(*_decode_both('stamped', raws, layout=layout))
    assert result.rejected == {'non_finite': 1, 'bad_stamp': 1}
    assert result.values.shape == (121, len(layout.fields))


@pytest.mark.parametrize('law', sorted(msg_adapters.controller_state_layouts()))
def test_fast_decoder_matches_rosbags_on_controller_states(law):
    labels = msg_adapters.controller_state_layout(law).labels
    raws = _stamped_raws(labels, 90, np.random.default_rng(2))
    fast, slow = _decode_both('controller_state', raws)
    _assert_same(fast, slow)
    assert fast.layout.labels == labels
    assert msg_adapters.law_of_labels(fast.layout.labels) == law


def test_fast_decoder_decodes_an_unregistered_controller_state_by_labels():
    labels = msg_adapters.STAMP_FIELDS + ('valve_command', 'tracking_error', 'adaptive_term')
    fast, slow = _decode_both('controller_state', _stamped_raws(labels, 40,
                                                                np.random.default_rng(3)))
    result = _assert_same(fast, slow)
    assert result.fields == labels[3:]
    assert msg_adapters.law_of_labels(fast.layout.labels) is None


def test_fast_decoder_matches_rosbags_on_valve_commands():
    raws = []
    # Sample and stamp digits change length, so several templates are needed.
    for k in list(range(0, 120)) + [9_999, 10_000, 123_456_789]:
        raws.append(writer.serialize(writer.valve_message(k, k * 1_000_000 + 7, [k / 13.0])))
    raws.insert(5, writer.serialize(writer.valve_message(5, 5, [math.inf])))
    raws.insert(9, writer.serialize(writer.array_message([('servo_valve', 1, 1)], [1.0])))
    raws.insert(11, writer.serialize(writer.array_message(
        [('servo_valve', 1, 1), ('sample=1;stamp=0.00000000x', 1, 1)], [1.0])))
    raws.insert(13, writer.serialize(writer.array_message(
        [('servo_valve', 1, 1), ('sample=-4;stamp=0.000000004', 1, 1)], [2.0])))
    result = _assert_same(*_decode_both('valve_command', raws, valve_names=('servo_valve',)))
    assert result.rejected == {'non_finite': 1, 'no_stamp': 1, 'bad_stamp': 1}
    assert -4 in result.sample


def test_fast_decoder_matches_rosbags_on_joint_states():
    raws = [writer.serialize(writer.joint_state_message(k * 1_000_000, 0.1 * k, -0.2 * k,
                                                        1e3 * k)) for k in range(150)]
    raws.insert(4, writer.serialize(writer.joint_state_message(17, 0.5, 0.25, 9.0,
                                                               frame_id='base')))
    raws.insert(8, writer.serialize(writer.joint_state_message(18, 0.5, math.nan, 9.0)))
    raws.insert(9, writer.serialize(writer.joint_state_message(19, 0.5, 0.1, 2.0,
                                                               names=('other', 'rod'))))
    # Bad stamps (msg_adapters' bad_stamp): negative seconds, nanoseconds of 1e9 or more.
    raws.insert(10, writer.serialize(writer.joint_state_message(0, 1.0, 2.0, 3.0,
                                                                stamp=(-1, 999_999_999))))
    raws.insert(30, writer.serialize(writer.joint_state_message(
        0, 1.0, 2.0, 3.0, stamp=(2, msg_adapters.NANOSECONDS + 5))))
    raws.append(bytes(writer.TYPESTORE.serialize_cdr(
        writer.joint_state_message(5, 1.0, 2.0, 3.0), writer.JOINT_STATE, little_endian=False)))
    result = _assert_same(*_decode_both('joint_state', raws, joint_name='rod'))
    assert result.rejected == {'non_finite': 1, 'bad_stamp': 2}
    assert result.fields == decode.JOINT_STATE_FIELDS


def test_fast_decoder_reports_wrong_layouts_like_msg_adapters():
    wrong = _stamped_raws(msg_adapters.ESTIMATES.labels, 5, np.random.default_rng(4),
                          bad=False)
    fast, slow = _decode_both('stamped', wrong, layout=msg_adapters.REFERENCE)
    _assert_same(fast, slow)
    assert fast.rejected == {'wrong_layout': 5}
    fast, slow = _decode_both('joint_state', [writer.serialize(writer.joint_state_message(
        1, 1.0, 2.0, 3.0, names=('left',)))], joint_name='rod')
    assert fast.rejected == slow.rejected == {'wrong_joint': 1}
    fast, slow = _decode_both('stamped', [b'\x00\x01\x00\x00\xff\xff'],
                              layout=msg_adapters.REFERENCE)
    assert fast.rejected == slow.rejected == {'undecodable': 1}


def test_damaged_messages_are_rejected_not_raised():
    # Random bytes in valid messages: every one is decoded or rejected with a reason.
    rng = np.random.default_rng(6)
    raws = [writer.serialize(writer.stamped_message(msg_adapters.REFERENCE.labels, k, k,
                                                    [0.1, 0.2, 0.3, 0.4])) for k in range(200)]
    damaged = []
    for raw in raws:
        data = bytearray(raw)
        for position in rng.integers(0, len(data), size=3):
            data[position] = int(rng.integers(0, 256))
        damaged.append(bytes(data))
    fast, slow = _decode_both('stamped', damaged, layout=msg_adapters.REFERENCE)
    result = _assert_same(fast, slow)
    assert result.values.shape[0] + sum(result.rejected.values()) == len(damaged)


@pytest.mark.parametrize('older', [False, True], ids=['measurement', 'older contract'])
def test_writer_fast_encoding_is_what_rosbags_serializes(run, older):
    slow = list(writer.run_messages(run, older=older))
    fast = list(writer.run_messages(run, fast=True, older=older))
    assert [message[:3] for message in slow] == [message[:3] for message in fast]
    assert all(a[3] == b[3] for a, b in zip(slow, fast))
    topics = bag.default_contract().topics
    assert {message[0] for message in slow} == {topics[key] for key in (
        OLDER_KEYS if older else CURRENT_KEYS)}


def test_writer_takes_the_supply_pressure_from_the_run_info_or_refuses():
    run = bf.sinusoid_run(1, PER_CYCLE, SAMPLE_TIME, (0.01,))
    signals = {name: run[name] for name in run.names if name != 'supply_pressure'}
    bare = RunData(time=run.time, signals=signals, info=run.info,
                   units={name: run.unit(name) for name in signals})
    with pytest.raises(ValueError, match='no supply_pressure signal'):
        list(writer.run_messages(bare))
    assert {message[0] for message in writer.run_messages(bare, older=True)} >= {
        '/cylinder/joint_states', '/cylinder/chamber_pressures'}
    limited = dataclasses.replace(bare, info=dataclasses.replace(run.info,
                                                                 pressure_limits=(1e5, 2e7)))
    decoder = decode.TopicDecoder('stamped', writer.TYPESTORE, layout=msg_adapters.MEASUREMENT)
    decoder.add([raw for topic, _, _, raw in writer.run_messages(limited)
                 if topic == '/cylinder/measurement'])
    np.testing.assert_array_equal(decoder.result().values[:, -1], np.full(PER_CYCLE + 1, 2e7))


# Reading the mcap chunks: the scanner, and rosbags' public reader when the internals change.

@pytest.mark.parametrize('compression', [None, CompressionMode.STORAGE,
                                         CompressionMode.MESSAGE, CompressionMode.FILE],
                         ids=['plain', 'zstd chunks', 'zstd messages', 'zstd file'])
@pytest.mark.slow
def test_whole_bag_decodes_the_same_fast_and_slow(tmp_path, compression):
    # Several mcap chunks; the fast path reads the chunks itself, the slow one uses
    # rosbags' Reader.messages and deserialize_cdr, then msg_adapters.
    # Every topic of the contract: the measurement and the older chamber pressures too.
    run = bf.sinusoid_run(8, 1000, SAMPLE_TIME, [0.01] * 8)
    messages = sorted(list(writer.run_messages(run, fast=True)) + list(writer.run_messages(
        run, fast=True, older=True, only=['chamber_pressures'])), key=lambda item: item[2])
    path = writer.write_bag(str(tmp_path / 'bag'), messages, compression=compression)
    fast = bag.read_bag(path)
    slow = bag.read_bag(path, fast=False)
    assert fast.topics.keys() == slow.topics.keys() == set(bag.TOPIC_KEYS)
    assert fast.notes == slow.notes == []
    for key in fast.topics:
        assert fast.topics[key].messages == slow.topics[key].messages == len(run['sample'])
        np.testing.assert_array_equal(fast.topics[key].values, slow.topics[key].values)
        np.testing.assert_array_equal(fast.topics[key].stamp_ns, slow.topics[key].stamp_ns)
        np.testing.assert_array_equal(fast.topics[key].sample, slow.topics[key].sample)


def test_mcap_chunks_hold_what_rosbags_reader_yields(tmp_path):
    run = bf.sinusoid_run(8, 1000, SAMPLE_TIME, [0.01] * 8)
    path = writer.write_bag(str(tmp_path / 'bag'), writer.run_messages(run, fast=True))
    with Reader(path) as opened:
        ids = {connection.id for connection in opened.connections}
        chunks, note = mcap_chunks.chunk_reader(opened, ids, 'mcap')
        assert note is None
        chunks = list(chunks)
        expected = {}
        for connection, _, raw in opened.messages():
            expected.setdefault(connection.id, []).append(bytes(raw))
    assert len(chunks) > 1
    found = {}
    for chunk in chunks:
        for cid, raws in chunk.items():
            found.setdefault(cid, []).extend(raws)
    assert found == expected


def _renamed_decompress(original):
    def decompress(raw, kind, length, checksum):  # same behaviour, other parameter names
        return original(raw, kind, length, checksum)
    return decompress


@pytest.mark.parametrize('change', ['no decompress', 'no read_exact', 'no McapReader',
                                    'decompress renamed parameters'])
@pytest.mark.slow
def test_changed_rosbags_internals_fall_back_to_the_public_reader(tmp_path, monkeypatch,
                                                                  change):
    run = bf.sinusoid_run(8, 1000, SAMPLE_TIME, [0.01] * 8)
    path = writer.write_bag(str(tmp_path / 'bag'), writer.run_messages(run, fast=True),
                            custom_data=bf.recorder_custom_data(period=1.0))
    scanned = evaluation.evaluate_bag(path)
    assert scanned.recording.notes == []
    if change == 'decompress renamed parameters':
        monkeypatch.setattr(storage_mcap, 'decompress',
                            _renamed_decompress(storage_mcap.decompress))
    else:
        # A rosbags without the name, as the scanner sees it; rosbags' own code keeps it.
        gone = change.split()[1]
        monkeypatch.setattr(mcap_chunks, 'storage_mcap', types.SimpleNamespace(
            **{name: value for name, value in vars(storage_mcap).items() if name != gone}))
    fallback = evaluation.evaluate_bag(path)
    note, = fallback.recording.notes
    assert note.startswith('mcap chunk scanner not used') and 'Reader.messages' in note
    for key in scanned.recording.topics:
        np.testing.assert_array_equal(scanned.recording.topics[key].values,
                                      fallback.recording.topics[key].values)
    assert fallback.metrics['notes'] == [note]
    for key in scanned.metrics:
        if key != 'notes':
            assert fallback.metrics[key] == scanned.metrics[key], key


def test_a_decoder_bug_is_not_reported_as_a_corrupt_bag(tmp_path, run, monkeypatch):
    path = recorder_bag(tmp_path / 'bag', run)

    def broken(self, raws):
        raise IndexError('a bug in the decoder')

    monkeypatch.setattr(decode.TopicDecoder, 'add', broken)
    for fast in (True, False):
        with pytest.raises(IndexError, match='a bug in the decoder'):
            bag.read_bag(path, fast=fast)


# Known answers.

@pytest.mark.parametrize('storage', sorted(writer.STORAGES))
def test_sinusoidal_error_gives_known_max_and_rms(tmp_path, run, storage):
    result = evaluate(recorder_bag(tmp_path / 'bag', run, storage=storage)).metrics
    assert result['storage'] == storage
    assert result['metadata_version'] == 9
    assert result['samples'] == len(AMPLITUDES) * PER_CYCLE + 1
    assert abs(result['max_abs_error_m'] - max(AMPLITUDES)) < TOLERANCE
    assert abs(result['rms_error_m'] - known_rms(AMPLITUDES, PER_CYCLE)) < TOLERANCE
    assert len(result['per_cycle']) == len(AMPLITUDES)
    for cycle, amplitude in zip(result['per_cycle'], AMPLITUDES):
        assert abs(cycle['max_abs_error_m'] - amplitude) < TOLERANCE
        assert abs(cycle['rms_error_m'] - amplitude / math.sqrt(2.0)) < TOLERANCE
    assert abs(result['last_cycle_max_abs_error_m'] - AMPLITUDES[-1]) < TOLERANCE
    assert abs(result['last_cycle_rms_error_m'] - AMPLITUDES[-1] / math.sqrt(2.0)) < TOLERANCE
    assert result['steady_state'] == 'last complete cycle'


def test_saturation_pressures_and_estimates(tmp_path, run):
    result = evaluate(recorder_bag(tmp_path / 'bag', run)).metrics
    expected = np.mean(np.abs(run['valve_command']) >= 10.0)
    assert result['valve_saturated_fraction'] == pytest.approx(expected, abs=TOLERANCE)
    assert result['min_pressure_pa'] == bf.PISTON_PRESSURE
    assert result['max_pressure_pa'] == bf.ROD_PRESSURE
    assert result['pressure_ranges_pa']['rod_pressure'] == [bf.ROD_PRESSURE] * 2
    last = len(run['sample']) - 1
    assert result['final_estimates'] == {'b1': 3.54e6 + last, 'b2': 2.45e6 - last,
                                         'd': pytest.approx(100.0)}
    assert result['estimates_bounded'] == {'b1': True, 'b2': True, 'd': True}
    assert result['skipped'].keys() == {'deadline_misses'}
    assert result['settings']['max_command']['source'].startswith('bag custom_data')
    assert result['settings']['estimates']['source'].startswith('observer estimates')


def test_estimate_outside_the_disturbance_bounds_is_reported(tmp_path, run):
    run['disturbance_estimate'][10] = 3.0e4
    assert not evaluate(recorder_bag(tmp_path / 'bag', run)).metrics[
        'estimates_bounded']['d']


@pytest.mark.parametrize('older', [False, True], ids=['measurement', 'older contract'])
def test_dropped_samples_are_counted_and_left_out(tmp_path, run, older):
    # A sample missing from the measurement (in older bags: from the JointState) is lost.
    dropped_reference = np.arange(100, 110)
    measured = 'joint_states' if older else 'measurement'
    path = recorder_bag(tmp_path / 'bag', run, older=older,
                        drop={'reference': dropped_reference, measured: [300]})
    result = evaluate(path).metrics
    report = result['sample_report']
    kept = np.ones(len(run['sample']), dtype=bool)
    kept[dropped_reference] = kept[300] = False
    error = bf.exact_error(run)[kept]
    assert result['samples'] == report['aligned_samples'] == kept.sum()
    assert report['missing_samples'] == 11
    assert report['largest_gap_samples'] == 10
    assert report['largest_gap_s'] == pytest.approx(10 * SAMPLE_TIME, abs=TOLERANCE)
    assert report['largest_stamp_interval_s'] == pytest.approx(11 * SAMPLE_TIME)
    assert report['stamps_not_on_every_required_topic'] == 11
    assert report['topics']['/reference']['sample_counter_gaps'] == 10
    assert report['topics']['/reference']['largest_sample_counter_gap'] == 10
    assert report['topics']['/reference']['stamps_missing'] == 10
    assert report['topics'][bag.default_contract().topics[measured]]['stamps_missing'] == 1
    assert abs(result['max_abs_error_m'] - np.max(np.abs(error))) < TOLERANCE
    assert abs(result['rms_error_m'] - np.sqrt(np.mean(error ** 2))) < TOLERANCE


def test_optional_topics_are_nan_where_a_sample_is_missing(tmp_path, run):
    path = recorder_bag(tmp_path / 'bag', run, drop={'estimates': [7, 8], 'load_force': [9]})
    aligned, _ = evaluation.align(bag.read_bag(path), options())
    assert aligned.time.size == len(run['sample'])
    assert np.isnan(aligned['disturbance_estimate'][[7, 8]]).all()
    assert np.isnan(aligned['true_load_force'][9])
    kept = np.ones(len(run['sample']), dtype=bool)
    kept[[7, 8]] = False
    np.testing.assert_array_equal(aligned['disturbance_estimate'][kept],
                                  run['disturbance_estimate'][kept])


def test_missing_last_samples_count_as_a_gap_at_the_end(tmp_path, run):
    last = len(run['sample']) - 1
    result = evaluate(recorder_bag(tmp_path / 'bag', run,
                                   drop={'valve_command': [last - 1, last]})).metrics
    assert result['sample_report']['missing_samples'] == 2
    assert result['sample_report']['largest_gap_samples'] == 2


def test_pairs_by_sample_stamp_not_by_receive_time(tmp_path, run):
    messages = list(writer.run_messages(run))
    # The bag received the reference late and out of order: the receive times are shuffled.
    rng = np.random.default_rng(5)
    shuffled = [(topic, msgtype, stamp + int(rng.integers(0, 10 ** 8)) if
                 topic == '/reference' else stamp, raw)
                for topic, msgtype, stamp, raw in messages]
    path = writer.write_bag(str(tmp_path / 'bag'), shuffled,
                            custom_data=bf.recorder_custom_data(period=PERIOD))
    result = evaluate(path).metrics
    assert abs(result['max_abs_error_m'] - max(AMPLITUDES)) < TOLERANCE
    assert abs(result['rms_error_m'] - known_rms(AMPLITUDES, PER_CYCLE)) < TOLERANCE


def test_extra_topics_topic_order_and_qos_do_not_matter(tmp_path, run):
    plain = evaluate(recorder_bag(tmp_path / 'plain', run)).metrics
    messages = list(writer.run_messages(run))
    extra = [('/chatter', writer.STRING, 0, writer.string_message('hello')),
             ('/clock', writer.CLOCK, 5, writer.clock_message(5))]
    qos = {'/cylinder/joint_states': [writer.qos_profile(reliable=False)],
           '/reference': [writer.qos_profile(transient_local=True, depth=1)]}
    path = writer.write_bag(str(tmp_path / 'extra'), extra + messages[::-1],
                            custom_data=bf.recorder_custom_data(period=PERIOD),
                            extra=[('/rosout_like', writer.STRING), ('/reference', writer.ARRAY)],
                            qos=qos)
    result = evaluate(path).metrics
    for key in ('samples', 'max_abs_error_m', 'rms_error_m', 'per_cycle',
                'valve_saturated_fraction', 'final_estimates'):
        assert result[key] == plain[key]


def test_ros2_bag_record_bag_uses_params_defaults_and_flags(tmp_path, run):
    path = writer.write_bag(str(tmp_path / 'bag'), writer.run_messages(run))
    result = evaluate(path).metrics
    assert result['label'] == 'cascade' and result['label_source'] == 'controller state layout'
    assert result['controller'] is None and result['controller_law'] == 'cascade'
    assert result['settings']['max_command']['source'] == 'default params valve.max_command'
    assert result['settings']['period']['source'] == 'default params trajectory.kind=slow'
    assert result['per_cycle'] == []                 # a 10 s period; the run is 0.6 s
    assert result['steady_state'].startswith('whole run')
    assert result['last_cycle_rms_error_m'] == result['rms_error_m']
    flagged = evaluate(path, period=PERIOD, max_command=20.0, label='run A').metrics
    assert flagged['label'] == 'run A'
    assert flagged['settings']['period'] == {'value': PERIOD, 'source': '--period'}
    assert flagged['valve_saturated_fraction'] == 0.0
    assert abs(flagged['last_cycle_rms_error_m'] - AMPLITUDES[-1] / math.sqrt(2.0)) \
        < TOLERANCE


def test_valve_command_from_the_controller_state_alone(tmp_path, run):
    keys = [key for key in bag.TOPIC_KEYS if key != 'valve_command']
    path = writer.write_bag(str(tmp_path / 'bag'), writer.run_messages(run, only=keys))
    result = evaluate(path).metrics
    assert result['valve_command_topic'] == '/controller/state'
    assert result['max_abs_valve_command_v'] == 10.0


def test_optional_topics_absent_are_skipped(tmp_path):
    run = bf.sinusoid_run(2, PER_CYCLE, SAMPLE_TIME, (0.01, 0.02), with_optional=False)
    path = writer.write_bag(str(tmp_path / 'bag'), writer.run_messages(run))
    evaluated = evaluate(path)
    result = evaluated.metrics
    assert result['final_estimates'] is None and result['estimates_bounded'] is None
    assert set(result['skipped']) == {'estimates', 'true_load_force', 'deadline_misses'}
    assert '/edob_observer/estimates' in result['skipped']['estimates']
    assert not {'disturbance_estimate', 'true_load_force', 'sliding_variable'} & set(
        evaluated.run.names)


def test_last_realtime_status_gives_the_deadline_misses(tmp_path, run):
    diagnostics = [(10 ** 9, {'samples': 100, 'deadline_misses': 1}),
                   (2 * 10 ** 9, {'samples': 600, 'deadline_misses': 4,
                                  'deadline_miss_percent': 0.5, 'latency_p50_ms': 0.1,
                                  'latency_p99_ms': 0.4, 'latency_max_ms': 1.25})]
    result = evaluate(recorder_bag(tmp_path / 'bag', run, diagnostics=diagnostics)).metrics
    realtime = result['realtime']
    assert realtime['recorded'] and realtime['deadline_misses'] == 4
    assert realtime['samples'] == 600 and realtime['latency_max_ms'] == 1.25


def test_bare_storage_files_are_read(tmp_path, run):
    for storage, suffix in (('mcap', '.mcap'), ('sqlite3', '.db3')):
        directory = recorder_bag(tmp_path / storage, run, storage=storage)
        bare = next((tmp_path / storage).glob('*' + suffix))
        found = evaluate(bare).metrics
        assert found['storage'] == storage and found['metadata_version'] is None
        # No metadata.yaml, so no custom_data: the layout labels the run.
        assert found['label'] == 'cascade'
        assert found['rms_error_m'] == evaluate(directory).metrics['rms_error_m']


def test_unknown_custom_data_keys_and_disagreeing_fields_are_noted(tmp_path, run):
    custom = dict(bf.recorder_custom_data(period=PERIOD), **{'edob_hydraulics.future': '1'})
    labels = msg_adapters.SLIDING_VARIABLE.labels
    messages = replaced(writer.run_messages(run), '/controller/sliding_variable',
                        lambda stamp: writer.serialize(writer.stamped_message(
                            labels, stamp // 10 ** 6, stamp, [1.0])))
    path = writer.write_bag(str(tmp_path / 'bag'), messages, custom_data=custom)
    evaluated = evaluate(path)
    assert evaluated.metrics['notes'] == [
        'custom_data keys this version does not know, ignored: edob_hydraulics.future',
        '/controller/state: fields sliding_variable differ from their own topics, whose '
        'values are used']
    assert np.all(evaluated.run['sliding_variable'] == 1.0)


# The measurement in one message, or (older bags) in the JointState and the pressures.

def _areas():
    values = config.load_parameters()
    return values['cylinder.piston_area'], values['cylinder.annulus_area']


def test_measurement_alone_gives_the_driving_force_from_the_pressures(tmp_path, run):
    keys = CURRENT_KEYS - {'joint_states'}
    alone = evaluate(recorder_bag(tmp_path / 'alone', run, only=keys))
    beside = evaluate(recorder_bag(tmp_path / 'beside', run))
    piston_area, annulus_area = _areas()
    computed = piston_area * bf.PISTON_PRESSURE - annulus_area * bf.ROD_PRESSURE
    assert computed != bf.DRIVING_FORCE
    np.testing.assert_allclose(alone.run['driving_force'], computed, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(beside.run['driving_force'], run['driving_force'])
    found = alone.metrics['settings']
    assert found['driving_force']['value'] == evaluation.settings.COMPUTED_FORCE
    assert found['driving_force']['source'] == (
        'computed from the pressures of /cylinder/measurement with the cylinder_areas '
        'setting (the bag has no /cylinder/joint_states sample)')
    assert found['cylinder_areas'] == {
        'value': [piston_area, annulus_area],
        'source': 'default params cylinder.piston_area/annulus_area'}
    assert beside.metrics['settings']['driving_force'] == {
        'value': evaluation.settings.EFFORT,
        'source': '/cylinder/joint_states effort, paired by sample stamp'}
    assert alone.metrics['measurement_topics'] == beside.metrics['measurement_topics'] == [
        '/cylinder/measurement']
    np.testing.assert_array_equal(alone.run['supply_pressure'], run['supply_pressure'])
    assert alone.metrics['pressure_ranges_pa']['supply_pressure'] == [bf.SUPPLY_PRESSURE] * 2
    assert alone.metrics['notes'] == beside.metrics['notes'] == []
    for key in metrics.summary(beside.run):
        assert alone.metrics[key] == beside.metrics[key], key


def test_measurement_alone_of_a_simulated_run_gives_its_driving_force(tmp_path):
    # The simulation computes A1 P1 - A2 P2 with actuator.force and the same areas.
    simulated = _simulated('edobnc', 0.05)
    keys = CURRENT_KEYS - {'joint_states'}
    path = writer.write_bag(str(tmp_path / 'bag'), writer.run_messages(simulated, only=keys),
                            custom_data=run_info.to_custom_data(simulated.info))
    aligned, _ = evaluation.align(bag.read_bag(path), options())
    np.testing.assert_array_equal(aligned['driving_force'], simulated['driving_force'])
    assert aligned.names == tuple(name for name in simulated.names if name not in TRUE_STATE)


def test_a_joint_state_missing_or_differing_beside_the_measurement_is_noted(tmp_path, run):
    messages = replaced(writer.run_messages(run, drop={'joint_states': [4, 5]}),
                        '/cylinder/joint_states',
                        lambda stamp: writer.serialize(writer.joint_state_message(
                            stamp, 9.0, 0.0, 1.0)))
    evaluated = evaluate(writer.write_bag(str(tmp_path / 'bag'), messages,
                                          custom_data=bf.recorder_custom_data(period=PERIOD)))
    assert evaluated.metrics['notes'] == [
        '/cylinder/joint_states: 2 aligned samples without a JointState, their driving_force '
        'is NaN',
        '/cylinder/joint_states: rod_position, rod_velocity differ from /cylinder/measurement, '
        'whose values are used']
    assert evaluated.metrics['samples'] == len(run['sample'])
    assert np.isnan(evaluated.run['driving_force'][[4, 5]]).all()
    np.testing.assert_array_equal(evaluated.run['rod_position'], run['rod_position'])


def _older_and_current(tmp_path, source):
    if source == 'synthetic':
        run = bf.sinusoid_run(len(AMPLITUDES), PER_CYCLE, SAMPLE_TIME, AMPLITUDES)
        current = recorder_bag(tmp_path / 'current', run)
        older = recorder_bag(tmp_path / 'older', run, older=True)
    else:
        run = _simulated('edobnc', 1.0)
        current = writer.write_run(str(tmp_path / 'current'), run)
        older = writer.write_run(str(tmp_path / 'older'), run, older=True)
    return run, evaluate(current), evaluate(older)


@pytest.mark.parametrize('source', ['synthetic', 'simulated'])
def test_older_contract_bag_gives_the_same_metrics(tmp_path, source):
    run, current, older = _older_and_current(tmp_path, source)
    assert bag.read_bag(older.metrics['bag']).topics.keys() <= OLDER_KEYS
    assert older.metrics['measurement_topics'] == ['/cylinder/joint_states',
                                                   '/cylinder/chamber_pressures']
    # Everything but the bag's name, its measurement topics and the supply pressure, which
    # an older bag does not have.
    different = {'bag', 'measurement_topics', 'pressure_ranges_pa', 'sample_report'}
    assert current.metrics.keys() == older.metrics.keys()
    for key in current.metrics.keys() - different:
        assert older.metrics[key] == current.metrics[key], key
    ranges = current.metrics['pressure_ranges_pa']
    assert older.metrics['pressure_ranges_pa'] == {
        name: ranges[name] for name in ('piston_pressure', 'rod_pressure')}
    assert 'supply_pressure' in ranges
    reports = current.metrics['sample_report'], older.metrics['sample_report']
    for key in reports[0].keys() - {'topics'}:
        assert reports[1][key] == reports[0][key], key
    assert older.run.names == tuple(name for name in current.run.names
                                    if name != 'supply_pressure')
    for name in older.run.names:
        np.testing.assert_array_equal(older.run[name], current.run[name], err_msg=name)


def test_a_bag_with_both_forms_uses_the_measurement(tmp_path, run):
    messages = list(writer.run_messages(run)) + list(writer.run_messages(
        run, older=True, only=['chamber_pressures'], drop={'chamber_pressures': [3]}))
    evaluated = evaluate(writer.write_bag(str(tmp_path / 'bag'), messages))
    assert evaluated.metrics['measurement_topics'] == ['/cylinder/measurement']
    assert evaluated.metrics['samples'] == len(run['sample'])
    assert evaluated.metrics['notes'] == [
        '/cylinder/chamber_pressures: not used, /cylinder/measurement carries the pressures']


@pytest.mark.parametrize('keys', [CURRENT_KEYS - {'measurement'},
                                  OLDER_KEYS - {'joint_states', 'chamber_pressures'}],
                         ids=['joint states only', 'neither'])
def test_a_bag_without_either_measurement_form_is_refused_naming_both(tmp_path, run, keys):
    path = recorder_bag(tmp_path / 'bag', run, older='chamber_pressures' in keys, only=keys)
    with pytest.raises(bag.BagError) as caught:
        bag.read_bag(path)
    assert str(caught.value) == f'{path}: missing required topics: {BOTH_FORMS}'


def test_a_measurement_without_a_valid_sample_is_refused_naming_both_forms(tmp_path, run):
    labels = msg_adapters.MEASUREMENT.labels
    messages = replaced(writer.run_messages(run), '/cylinder/measurement',
                        lambda stamp: writer.serialize(writer.stamped_message(
                            labels, stamp // 10 ** 6, stamp, [math.nan] * 5)))
    path = writer.write_bag(str(tmp_path / 'bag'), messages)
    with pytest.raises(bag.BagError) as caught:
        bag.read_bag(path)
    count = len(run['sample'])
    assert str(caught.value) == (
        f'{path}: required topics without a valid sample: /cylinder/measurement (no valid '
        f'sample: {count} non_finite) (or the older /cylinder/joint_states and '
        '/cylinder/chamber_pressures)')


# A simulated run, written as a bag, is evaluated as the simulation measures it.

def _simulated(controller, duration):
    return simulation.simulate(config.load_parameters(), controller, duration)


@pytest.mark.parametrize('controller', ['edobnc', 'arc'])
def test_aligned_signals_have_the_simulation_names(tmp_path, controller):
    simulated = _simulated(controller, 0.05)
    path = writer.write_run(str(tmp_path / 'bag'), simulated)
    aligned, report = evaluation.align(bag.read_bag(path), options())
    # Everything but the plant's true state, in the simulation's order.
    assert aligned.names == tuple(name for name in simulated.names if name not in TRUE_STATE)
    assert aligned.units == {name: simulated.unit(name) for name in aligned.names}
    for name in aligned.names:
        np.testing.assert_array_equal(aligned[name], simulated[name], err_msg=name)
    np.testing.assert_allclose(aligned.time, simulated.time, rtol=0, atol=1e-15)
    assert aligned.info.estimates == simulated.info.estimates
    assert report['notes'] == []


def _assert_same_metrics(found, expected, where='metrics'):
    if isinstance(expected, dict):
        assert found.keys() == expected.keys(), where
        for key in expected:
            _assert_same_metrics(found[key], expected[key], f'{where}.{key}')
    elif isinstance(expected, list):
        assert len(found) == len(expected), where
        for index, (a, b) in enumerate(zip(found, expected)):
            _assert_same_metrics(a, b, f'{where}[{index}]')
    elif isinstance(expected, float) and not isinstance(found, bool):
        # The bag's time axis is stamp / 1e9, the simulation's k * sample_time: one ulp.
        assert found == pytest.approx(expected, rel=1e-12, abs=1e-15), where
    else:
        assert found == expected, where


@pytest.mark.parametrize('controller', ['edobnc', 'arc'])
def test_simulated_run_as_a_bag_gives_the_simulation_metrics(tmp_path, controller):
    simulated = _simulated(controller, 10.0)     # one whole cycle of the slow reference
    assert 'supply_pressure' in simulated.names
    path = writer.write_run(str(tmp_path / 'bag'), simulated)
    evaluated = evaluate(path)
    result = evaluated.metrics
    np.testing.assert_array_equal(evaluated.run['supply_pressure'],
                                  simulated['supply_pressure'])
    expected = metrics.json_ready(metrics.summary(simulated))
    # The pressure clamp's time is the simulated plant's own (no bag carries it).
    assert expected.pop('pressure_clamp_fraction') is not None
    assert expected['per_cycle'] and expected.get('final_estimates')
    _assert_same_metrics({key: result[key] for key in expected}, expected)
    assert result['label'] == simulated.info.label
    assert result['scenario'] == simulated.info.scenario


# The custom_data keys.

def test_custom_data_round_trip():
    info = simulation.run_info(config.load_parameters(), 'edobnc')
    custom = run_info.to_custom_data(info)
    assert set(custom) == {run_info.key(name) for name in run_info.KEYS}
    recorded, unknown = run_info.from_custom_data(custom)
    assert unknown == []
    assert recorded == {'controller': 'edobnc', 'trajectory': info.trajectory,
                        'solenoid_on': info.solenoid_on, 'sample_time': info.sample_time,
                        'max_command': info.max_command, 'period': info.period,
                        'disturbance_bounds': {
                            name: bounds for name, _, bounds in info.estimates}['d']}
    pi_info = simulation.run_info(config.load_parameters(), 'pi')
    assert run_info.key('disturbance_min') not in run_info.to_custom_data(pi_info)
    none = run_info.to_custom_data(RunInfo())
    assert run_info.from_custom_data(none) == ({'period': None}, [])


@pytest.mark.parametrize('name, value, match', [
    ('max_command', 'ten', 'max_command is not a number'),
    ('sample_time', '-0.001', 'sample_time must be positive'),
    ('trajectory_period', 'nan', 'trajectory_period is not finite'),
    ('trajectory_period', '-3', 'trajectory_period must not be negative'),
    ('solenoid_on', 'perhaps', 'solenoid_on is not true or false'),
    ('disturbance_min', '3e4', 'disturbance_min is above'),
    ('disturbance_max', '', 'has edob_hydraulics.disturbance_min but no'),
])
def test_bad_custom_data_values_are_named(name, value, match):
    custom = bf.recorder_custom_data()
    custom[run_info.key(name)] = value
    with pytest.raises(bag.CustomDataError, match=match) as caught:
        run_info.from_custom_data(custom)
    if value:
        assert value not in str(caught.value).replace(run_info.key(name), '')


# Bad input.

@bf.needs_shared_fixtures
@pytest.mark.parametrize('name', ['talker-mcap', 'talker-sqlite3'])
def test_real_rosbag2_fixtures_are_read_and_refused_naming_the_topics(name):
    with pytest.raises(bag.BagError) as caught:
        bag.read_bag(bf.SHARED_FIXTURES / name)
    message = str(caught.value)
    assert 'missing required topics' in message and BOTH_FORMS in message
    for topic in ('/reference', '/valve_controller/commands'):
        assert topic in message


def test_wrong_message_type_is_refused(tmp_path, run):
    messages = [(topic, writer.STRING, stamp, writer.string_message('x')) if
                topic == '/cylinder/joint_states' else (topic, msgtype, stamp, raw)
                for topic, msgtype, stamp, raw in writer.run_messages(run)]
    path = writer.write_bag(str(tmp_path / 'bag'), messages)
    with pytest.raises(bag.BagError, match='/cylinder/joint_states has type '
                       'std_msgs/msg/String, expected sensor_msgs/msg/JointState'):
        bag.read_bag(path)


def test_wrong_layout_is_refused(tmp_path, run):
    labels = msg_adapters.ESTIMATES.labels
    messages = replaced(writer.run_messages(run), '/reference', lambda stamp: writer.serialize(
        writer.stamped_message(labels, 0, stamp, [0.0] * 5)))
    path = writer.write_bag(str(tmp_path / 'bag'), messages)
    with pytest.raises(bag.BagError, match='/reference: messages of the wrong layout'):
        bag.read_bag(path)


def test_no_common_stamp_is_refused(tmp_path, run):
    messages = replaced(writer.run_messages(run), '/reference', lambda stamp: writer.serialize(
        writer.stamped_message(msg_adapters.REFERENCE.labels, 0, stamp + 1, [0.0] * 4)))
    path = writer.write_bag(str(tmp_path / 'bag'), messages)
    with pytest.raises(bag.BagError, match='no sample stamp is common'):
        evaluate(path)


def test_truncated_and_incomplete_bags_are_refused(tmp_path, run):
    mcap = recorder_bag(tmp_path / 'mcap', run)
    storage = next((tmp_path / 'mcap').glob('*.mcap'))
    storage.write_bytes(storage.read_bytes()[:storage.stat().st_size // 2])
    with pytest.raises(bag.BagError, match='truncated or corrupt'):
        bag.read_bag(mcap)
    sqlite = recorder_bag(tmp_path / 'sqlite', run, storage='sqlite3')
    storage = next((tmp_path / 'sqlite').glob('*.db3'))
    storage.write_bytes(storage.read_bytes()[:storage.stat().st_size // 2])
    with pytest.raises(bag.BagError, match='truncated or corrupt'):
        bag.read_bag(sqlite)
    # A recorder killed before it wrote one complete chunk: nothing to recover.
    closed = recorder_bag(tmp_path / 'closed', run)
    first_end = bf.chunk_ends(closed)[0][0]
    killed = bf.unclosed(closed, tmp_path / 'killed', cut=first_end - 1)
    with pytest.raises(bag.BagError, match='incomplete bag: closed.mcap has no complete chunk'):
        bag.read_bag(killed)


@pytest.mark.slow
def test_corrupt_sqlite3_database_is_refused(tmp_path, run):
    path = recorder_bag(tmp_path / 'bag', run, storage='sqlite3')
    error = bf.corrupt_sqlite_pages(path)
    assert reader.ApswError is not reader.sqlite3.Error and isinstance(error, reader.ApswError)
    with pytest.raises(bag.BagError, match='truncated or corrupt bag'):
        bag.read_bag(path)


@pytest.mark.parametrize('content', ['rosbag2_bagfile_information: {version: 9, secret: [1,',
                                     '- secret\n- list\n',
                                     'rosbag2_bagfile_information:\n  custom_data: [secret]\n',
                                     'rosbag2_bagfile_information:\n  version: 9\n  '
                                     'storage_identifier: mcap\n  secret: 1\n'])
def test_corrupt_metadata_is_refused_without_quoting_it(tmp_path, run, content):
    path = recorder_bag(tmp_path / 'bag', run)
    (tmp_path / 'bag' / 'metadata.yaml').write_text(content)
    with pytest.raises(bag.BagError, match='corrupt bag') as caught:
        bag.read_bag(path)
    assert 'secret' not in str(caught.value) and '\n' not in str(caught.value)


def test_not_a_bag_is_refused(tmp_path):
    (tmp_path / 'notes.txt').write_text('hello')
    for path, match in ((tmp_path / 'notes.txt', 'not a rosbag2 bag'),
                        (tmp_path, 'not a rosbag2 bag'),
                        (tmp_path / 'absent', 'no such file')):
        with pytest.raises(bag.BagError, match=match):
            bag.read_bag(path)


def test_bad_custom_data_is_refused(tmp_path, run):
    custom = bf.recorder_custom_data()
    custom['edob_hydraulics.max_command'] = 'ten volts'
    path = writer.write_bag(str(tmp_path / 'bag'), writer.run_messages(run), custom_data=custom)
    with pytest.raises(bag.CustomDataError, match='max_command is not a number') as caught:
        evaluate(path)
    assert 'ten volts' not in str(caught.value)


def test_valve_commands_without_sample_stamp_cannot_be_paired(tmp_path, run):
    keys = [key for key in bag.TOPIC_KEYS if key != 'controller_state']
    messages = replaced(writer.run_messages(run, only=keys), '/valve_controller/commands',
                        lambda stamp: writer.serialize(writer.array_message(
                            [('servo_valve', 1, 1)], [1.0])))
    path = writer.write_bag(str(tmp_path / 'bag'), messages)
    with pytest.raises(bag.BagError, match='without a valid sample: '
                       r'/valve_controller/commands \(no valid sample: 601 no_stamp\)'):
        bag.read_bag(path)


# Recovery of a bag its recorder never closed (killed): read as far as it is whole.

def _long_run():
    """Eight cycles of 1000 samples: several mcap chunks, flushed or of rosbags' 1 MiB."""
    return bf.sinusoid_run(8, 1000, SAMPLE_TIME, [0.01] * 8)


def _cuts(ends, size):
    """Offsets to cut an mcap at: each chunk's end, just after, midway to the next, near EOF."""
    cuts = {8, 30, ends[0][0] - 1, size - 1}
    for (end, _), following in zip(ends, [end for end, _ in ends[1:]] + [size]):
        cuts.update({end, end + 1, end + 9, (end + following) // 2})
    return sorted(cut for cut in cuts if 0 < cut < size)


@pytest.mark.parametrize('compression', [None, CompressionMode.STORAGE],
                         ids=['plain chunks', 'zstd chunks'])
@pytest.mark.slow
def test_an_unclosed_mcap_is_recovered_up_to_its_last_complete_chunk(tmp_path, compression):
    run = _long_run()
    if compression is None:   # as the recorder writes it: flushed every second, sidecar
        closed = bf.recoverable_bag(tmp_path / 'closed', run)
    else:
        closed = writer.write_run(str(tmp_path / 'closed'), run, compression=compression)
    ends = bf.chunk_ends(closed)
    size = bf.storage_file(closed).stat().st_size
    assert len(ends) >= 4
    previous = 0
    for index, cut in enumerate(_cuts(ends, size)):
        complete = [messages for end, messages in ends if end <= cut]
        killed = bf.unclosed(closed, tmp_path / f'cut{index}', cut=cut)
        if not complete:
            with pytest.raises(bag.BagError, match='incomplete bag') as caught:
                evaluate(killed)
            assert '\n' not in str(caught.value)
            continue
        result = evaluate(killed)
        found = result.metrics['recovered']
        assert found['chunks'] == len(complete) and found['messages'] == sum(complete)
        if found['complete']:   # cut in the summary after the data-end record
            assert found['chunks'] == len(ends) and found['dropped_bytes'] == 0
        else:
            last_end = max(end for end, _ in ends if end <= cut)
            assert 0 <= found['dropped_bytes'] <= cut - last_end
        assert result.metrics['notes'][0].startswith(
            'recovered: closed.mcap holds all its data' if found['complete']
            else 'recovered: the recorder did not close this bag')
        if compression is None:
            assert found['sidecar'] and result.metrics['label'] == 'EDOBNC'
            cut_chunk = next((messages for end, messages in ends if end > cut), 0)
            assert 0 <= found['dropped_messages'] <= cut_chunk
        else:
            assert not found['sidecar'] and result.metrics['label'] == 'cascade'
        samples = result.metrics['samples']
        assert samples >= previous
        previous = samples
        np.testing.assert_array_equal(result.run['sample'], np.arange(samples))
        np.testing.assert_allclose(result.run.error, bf.exact_error(run)[:samples], rtol=0.0,
                                   atol=TOLERANCE)
    assert previous > 0.75 * len(run['sample'])


def test_what_the_tail_held_is_counted_where_the_file_shows_it(tmp_path):
    run = _long_run()
    closed = bf.recoverable_bag(tmp_path / 'closed', run)
    ends = bf.chunk_ends(closed)
    middle = (ends[1][0] + ends[2][0]) // 2        # halfway through the third chunk's bytes
    found = evaluate(bf.unclosed(closed, tmp_path / 'cut', cut=middle)).metrics['recovered']
    assert found['chunks'] == 2 and found['dropped_bytes'] > 0
    assert 0 < found['dropped_messages'] < ends[2][1] and 0 < found['dropped_seconds'] < 1.0
    text = evaluation.report.recovery_text(found)
    assert f'{found["dropped_messages"]} messages' in text and 'as far as the file shows' in text


def test_a_complete_mcap_without_metadata_is_read_whole(tmp_path, run):
    closed = recorder_bag(tmp_path / 'closed', run)
    whole = evaluate(bf.unclosed(closed, tmp_path / 'killed'), period=PERIOD).metrics
    expected = evaluate(closed).metrics
    assert whole['recovered']['complete'] and whole['recovered']['dropped_bytes'] == 0
    assert whole['notes'][0].startswith('recovered: closed.mcap holds all its data but the bag')
    assert f'no {recording.SIDECAR}, so no custom_data' in whole['notes'][0]
    for key in ('samples', 'max_abs_error_m', 'rms_error_m', 'per_cycle', 'sample_report'):
        assert whole[key] == expected[key], key


def test_a_bare_unclosed_mcap_file_is_recovered(tmp_path):
    run = _long_run()
    closed = bf.recoverable_bag(tmp_path / 'closed', run)
    end = bf.chunk_ends(closed)[2][0]
    killed = bf.unclosed(closed, tmp_path / 'killed', cut=end + 5)
    bare = bf.storage_file(killed)
    assert recovery.unclosed(bare) and not recovery.unclosed(bf.storage_file(closed))
    result = evaluate(bare)
    assert result.metrics['recovered']['chunks'] == 3
    assert result.metrics['label'] == 'EDOBNC', 'the sidecar beside it'
    assert result.metrics['samples'] == evaluate(killed).metrics['samples']


@pytest.mark.parametrize('damage, match', [
    ('record length', 'damaged before its end .records overrun their chunk'),
    ('message channel', 'damaged before its end .a message of channel 999'),
    ('chunk length', 'damaged before its end .a chunk holds more than its record'),
])
def test_a_complete_but_damaged_chunk_is_refused_not_recovered(tmp_path, run, damage, match):
    closed = recorder_bag(tmp_path / 'closed', run)
    data = bytearray(bf.storage_file(closed).read_bytes())
    start = bf.chunk_starts(closed)[0]
    assert data[start] == recovery.OP_CHUNK
    records = start + recovery.RECORD_HEAD.size + recovery.CHUNK_HEAD.size + 4 + 8
    if damage == 'record length':       # the chunk's first record claims 2^40 bytes
        data[records + 1:records + 9] = (1 << 40).to_bytes(8, 'little')
    elif damage == 'message channel':   # its first record a message of no channel
        data[records] = recovery.OP_MESSAGE
        data[records + 9:records + 11] = (999).to_bytes(2, 'little')
    else:                               # the records claim more than the chunk record holds
        data[records - 8:records] = (1 << 40).to_bytes(8, 'little')
    killed = tmp_path / 'killed'
    killed.mkdir()
    (killed / 'killed.mcap').write_bytes(bytes(data))
    with pytest.raises(bag.BagError, match='truncated or corrupt bag: killed.mcap is ' + match):
        bag.read_bag(killed)


def test_a_zstd_chunk_that_does_not_decompress_is_refused(tmp_path, run):
    closed = writer.write_run(str(tmp_path / 'closed'), run, compression=CompressionMode.STORAGE)
    end = bf.chunk_ends(closed)[0][0]
    data = bytearray(bf.storage_file(closed).read_bytes())
    data[end - 20:end - 10] = bytes(10)    # inside the compressed records
    killed = tmp_path / 'killed'
    killed.mkdir()
    (killed / 'killed.mcap').write_bytes(bytes(data))
    with pytest.raises(bag.BagError, match='truncated or corrupt bag') as caught:
        bag.read_bag(killed)
    assert '\n' not in str(caught.value)


@pytest.mark.parametrize('content, match', [
    (b'', 'killed.mcap is empty'),
    (recovery.MAGIC[:5], 'killed.mcap is cut off in its magic'),
    (recovery.MAGIC + b'\x01\x10', 'killed.mcap is cut off before its first record'),
    (b'secret, not an mcap', 'killed.mcap is not an mcap file'),
    (recovery.MAGIC + b'\x05' + bytes(8), 'killed.mcap is not an mcap file of rosbag2'),
])
def test_hopeless_unclosed_bags_are_refused_in_one_line(tmp_path, content, match):
    killed = tmp_path / 'killed'
    killed.mkdir()
    (killed / 'killed.mcap').write_bytes(content)
    with pytest.raises(bag.BagError, match='incomplete bag: ' + match) as caught:
        bag.read_bag(killed)
    assert 'secret' not in str(caught.value) and '\n' not in str(caught.value)


def test_several_storage_files_without_metadata_are_refused(tmp_path, run):
    closed = recorder_bag(tmp_path / 'closed', run)
    killed = bf.unclosed(closed, tmp_path / 'killed')
    (killed / 'other.mcap').write_bytes(bf.storage_file(closed).read_bytes())
    with pytest.raises(bag.BagError, match='no metadata.yaml and 2 storage files'):
        bag.read_bag(killed)


@pytest.mark.parametrize('content, match', [
    ('edob_hydraulics_recording: {format: 1, secret: [1,', 'is not valid YAML'),
    ('- secret\n', 'has no edob_hydraulics_recording mapping'),
    ('edob_hydraulics_recording: {format: 7}', 'is not of format 1'),
    ('edob_hydraulics_recording: {format: 1, storage_identifier: secret}',
     'names no known storage'),
])
def test_a_corrupt_sidecar_is_refused_without_quoting_it(tmp_path, content, match):
    closed = bf.recoverable_bag(tmp_path / 'closed', _long_run())
    killed = bf.unclosed(closed, tmp_path / 'killed', cut=bf.chunk_ends(closed)[1][0])
    (killed / recording.SIDECAR).write_text(content)
    with pytest.raises(bag.BagError, match=f'corrupt bag: {recording.SIDECAR} {match}') \
            as caught:
        bag.read_bag(killed)
    assert 'secret' not in str(caught.value)


def test_a_bad_custom_data_value_in_the_sidecar_is_refused_naming_the_key(tmp_path):
    run = _long_run()
    custom = run_info.to_custom_data(run.info)
    custom['edob_hydraulics.max_command'] = 'ten volts'
    closed = bf.recoverable_bag(tmp_path / 'closed', run, custom_data=custom)
    killed = bf.unclosed(closed, tmp_path / 'killed', cut=bf.chunk_ends(closed)[1][0])
    with pytest.raises(bag.CustomDataError, match='max_command is not a number') as caught:
        evaluate(killed)
    assert 'ten volts' not in str(caught.value)


@pytest.mark.slow
def test_recovery_without_rosbags_decompress_reads_plain_chunks_only(tmp_path, monkeypatch):
    run = _long_run()
    plain = bf.recoverable_bag(tmp_path / 'plain', run)
    cut = bf.chunk_ends(plain)[3][0]
    expected = evaluate(bf.unclosed(plain, tmp_path / 'plain_cut', cut=cut)).metrics
    zstd = writer.write_run(str(tmp_path / 'zstd'), run, compression=CompressionMode.STORAGE)
    monkeypatch.setattr(mcap_chunks, 'storage_mcap', types.SimpleNamespace(
        **{name: value for name, value in vars(storage_mcap).items() if name != 'decompress'}))
    found = evaluate(bf.unclosed(plain, tmp_path / 'plain_cut2', cut=cut)).metrics
    assert found['samples'] == expected['samples']
    assert found['rms_error_m'] == expected['rms_error_m']
    with pytest.raises(bag.BagError, match="a zstd chunk, and rosbags' decompress is not"):
        evaluate(bf.unclosed(zstd, tmp_path / 'zstd_cut', cut=bf.chunk_ends(zstd)[1][0]))


def test_a_counter_that_starts_over_evaluates_the_last_run_and_says_so(tmp_path, run):
    # A bridge that published while inactive, then was activated: the run starts at sample 0
    # again, later in time. Far off the reference before, so including it would show.
    before = 50
    step = int(round(SAMPLE_TIME * 1e9))
    signals = {}
    for name, values in run.signals.items():
        signals[name] = np.concatenate([values[:before], values])
    signals['stamp'] = np.concatenate([run['stamp'][:before], run['stamp'] + before * step])
    signals['rod_position'][:before] += 1.0
    restarted = dataclasses.replace(run, time=np.arange(signals['sample'].size) * SAMPLE_TIME,
                                    signals=signals)
    plain = evaluate(recorder_bag(tmp_path / 'plain', run))
    result = evaluate(recorder_bag(tmp_path / 'restarted', restarted))
    for key in ('samples', 'max_abs_error_m', 'rms_error_m', 'per_cycle'):
        assert result.metrics[key] == plain.metrics[key]
    assert any('starts over 1 time(s)' in note and f'{before} aligned samples' in note
               for note in result.metrics['notes'])
