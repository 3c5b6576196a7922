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

"""Reference trajectories (core/trajectory.py): derivatives, the septic move, CSV tables."""

import os
import threading

from edob_hydraulics.core import config, trajectory
from edob_hydraulics.core.errors import TrajectoryError
from edob_hydraulics.core.trajectory import trajectory_from_parameters
import numpy as np
import pytest

STEP = 1.0e-4  # [s] central-difference step


@pytest.fixture(scope='module')
def values():
    """Return the default parameters."""
    return config.load_parameters()


def build(values, kind, **changes):
    """Return the trajectory ``kind`` of the defaults with ``changes``."""
    tuned = dict(values, **{'trajectory.kind': kind})
    tuned.update({f'trajectory.{name}': value for name, value in changes.items()})
    return trajectory.trajectory_from_parameters(tuned)


@pytest.mark.parametrize('kind', ['slow', 'fast', 'point_to_point', 'multisine'])
def test_analytic_derivatives_match_finite_differences(values, kind):
    reference = build(values, kind)
    # off the move's ends, where the 4th derivative jumps and a difference across it is O(STEP)
    times = np.linspace(0.0, 12.0, 241)[1:-1] + 0.0123
    here = reference.reference(times)
    ahead = reference.reference(times + STEP)
    behind = reference.reference(times - STEP)
    numeric = (ahead - behind) / (2.0 * STEP)
    for order in range(3):
        scale = max(np.max(np.abs(here[:, order + 1])), 1e-12)
        np.testing.assert_allclose(numeric[:, order], here[:, order + 1],
                                   atol=1e-5 * scale, err_msg=f'derivative {order + 1}')


@pytest.mark.parametrize('kind, frequency', [('slow', 'slow_angular_frequency'),
                                             ('fast', 'fast_angular_frequency')])
def test_sinusoids_are_the_papers(values, kind, frequency):
    reference = build(values, kind)
    omega = values[f'trajectory.{frequency}']
    assert reference.period == pytest.approx(2.0 * np.pi / omega)
    start = reference.reference(0.0)[0]
    # xd = 0.175 + 0.125 sin(w t + 1.5 pi): starts at rest at 0.05 m (Fig. 6)
    assert start[0] == pytest.approx(values['trajectory.offset'] - values['trajectory.amplitude'])
    assert start[1] == pytest.approx(0.0, abs=1e-12)


def test_point_to_point_is_at_rest_at_both_ends(values):
    reference = build(values, 'point_to_point')
    start = values['trajectory.move_start_time']
    duration = values['trajectory.move_duration']
    ends = reference.reference([0.0, start, start + duration, start + duration + 1.0])
    np.testing.assert_allclose(ends[:2, 0], values['trajectory.start_position'])
    np.testing.assert_allclose(ends[2:, 0], values['trajectory.goal_position'])
    np.testing.assert_array_equal(ends[:, 1:], 0.0)
    # continuous: just inside the move every derivative is still next to nothing
    near = reference.reference([start + 1e-6, start + duration - 1e-6])
    peak = np.max(np.abs(reference.reference(np.linspace(start, start + duration, 1001))),
                  axis=0)
    assert np.all(np.abs(near[:, 1:]) <= 1e-4 * peak[1:])
    assert reference.period is None


def test_point_to_point_jerk_bound(values):
    reference = build(values, 'point_to_point')
    times = np.linspace(0.0, 4.0, 40001)
    height = values['trajectory.goal_position'] - values['trajectory.start_position']
    bound = 52.5 * abs(height) / values['trajectory.move_duration'] ** 3
    jerk = np.abs(reference.reference(times)[:, 3])
    assert jerk.max() <= bound * (1.0 + 1e-9)
    assert jerk.max() > 0.99 * bound


def write(tmp_path, text, name='reference.csv'):
    """Write a CSV file; return its path."""
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


def test_csv_with_all_columns_is_interpolated(tmp_path):
    path = write(tmp_path, '# comment\ntime,position,velocity,acceleration,jerk\n'
                           '0,0.1,0,0,0\n1,0.2,0.1,0.2,0.3\n2,0.3,0.2,0.4,0.6\n')
    reference = trajectory.Trajectory('csv', table=trajectory.read_csv_table(path))
    values = reference.reference([0.5, 1.5, 3.0])
    np.testing.assert_allclose(values[0], [0.15, 0.05, 0.1, 0.15])
    np.testing.assert_allclose(values[1], [0.25, 0.15, 0.3, 0.45])
    np.testing.assert_allclose(values[2], [0.3, 0.0, 0.0, 0.0])  # held at rest after the end


def test_csv_derivatives_from_positions(tmp_path):
    times = np.linspace(0.0, 1.0, 1001)
    lines = ['time,position'] + [f'{float(t)!r},{float(t) ** 2!r}' for t in times]
    table = trajectory.read_csv_table(write(tmp_path, '\n'.join(lines) + '\n'))
    inner = slice(10, -10)
    np.testing.assert_allclose(table[inner, 2], 2.0 * times[inner], rtol=1e-6)
    np.testing.assert_allclose(table[inner, 3], 2.0, rtol=1e-6)


def test_csv_trajectory_from_parameters(values, tmp_path):
    path = write(tmp_path, 'time,position\n0,0.1\n1,0.2\n')
    reference = build(values, 'csv', csv_file=path)
    assert reference.reference(0.5)[0, 0] == pytest.approx(0.15)


@pytest.mark.parametrize('text, reason', [
    ('', 'empty'),
    ('# only a comment\n', 'empty'),
    ('time,position,speed\n0,0,0\n1,1,1\n', 'column 3 of the header is not one of'),
    ('time,velocity\n0,0\n1,1\n', "no 'position' column"),
    ('position\n0\n1\n', "no 'time' column"),
    ('time,position\n0,0.1\n1,abc\n', 'line 3: not a number'),
    ('time,position\n0,0.1\n1\n', 'line 3: expected 2 values, got 1'),
    ('time,position\n0,0.1\n', 'at least two rows'),
    ('time,position\n0,0.1\n0,0.2\n', 'time must increase strictly'),
    ('time,position\n0,0.1\n1,inf\n', 'non-finite'),
])
def test_bad_csv_names_the_problem(tmp_path, text, reason):
    path = write(tmp_path, text)
    with pytest.raises(trajectory.TrajectoryError) as error:
        trajectory.read_csv_table(path)
    assert reason in str(error.value)
    assert path in str(error.value)


def test_unreadable_csv(tmp_path):
    path = str(tmp_path / 'missing.csv')
    with pytest.raises(trajectory.TrajectoryError, match='missing.csv: cannot read'):
        trajectory.read_csv_table(path)
    binary = tmp_path / 'binary.csv'
    binary.write_bytes(b'\xff\xfe\x00\x81')
    with pytest.raises(trajectory.TrajectoryError, match='not UTF-8 text'):
        trajectory.read_csv_table(str(binary))


SECRET = 'hunter2-secret'


@pytest.mark.parametrize('text', [
    f'root:x:0:0:{SECRET}:/root:/bin/bash\ndaemon:x:1:1::/:/sbin/nologin\n',   # /etc/passwd
    f'HOME=/root\0TOKEN={SECRET}\0PATH=/usr/bin\0',                          # an environ
    f'time,position,{SECRET}\n0,0,0\n1,1,1\n',                               # a header
    f'{SECRET}\n0\n1\n',
    f'time,position\n0,0.1\n1,{SECRET}\n',                                   # a value
    f'time,position\n0,0.1\n1,0.2,{SECRET}\n',
])
def test_a_refusal_never_quotes_the_file(tmp_path, text):
    path = write(tmp_path, text)
    with pytest.raises(trajectory.TrajectoryError) as error:
        trajectory.read_csv_table(path)
    assert SECRET not in str(error.value)
    assert 'root' not in str(error.value).replace(str(tmp_path), '')


def test_proc_environ_is_refused_without_its_contents():
    path = '/proc/self/environ'
    if not os.path.exists(path):
        pytest.skip('no /proc/self/environ on this system')
    with open(path, 'rb') as stream:
        entries = [entry.decode('utf-8', 'replace') for entry in stream.read().split(b'\0')]
    with pytest.raises(trajectory.TrajectoryError) as error:
        trajectory.read_csv_table(path)
    message = str(error.value).replace(path, '')
    leaked = [entry for entry in entries if len(entry) > 3 and entry in message]
    assert leaked == []


def read_in_thread(path):
    """Return the error of read_csv_table(path), read in a thread that must not hang."""
    outcome = {}

    def read():
        try:
            trajectory.read_csv_table(path)
        except trajectory.TrajectoryError as error:
            outcome['error'] = str(error)
    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    thread.join(30.0)   # a guard against hanging for ever, not a time limit
    assert not thread.is_alive(), f'reading {path} did not return'
    return outcome.get('error')


def test_a_device_is_refused_at_once():
    assert 'not a regular file' in read_in_thread('/dev/zero')


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    path = str(tmp_path / 'pipe.csv')
    os.mkfifo(path)
    assert 'not a regular file' in read_in_thread(path)


def test_a_directory_is_refused(tmp_path):
    assert read_in_thread(str(tmp_path)) is not None


def test_a_field_beyond_the_csv_limit_is_refused(tmp_path):
    path = write(tmp_path, 'time,position\n0,' + '1' * 200_000 + '\n')
    with pytest.raises(trajectory.TrajectoryError, match='line 2: not a CSV row'):
        trajectory.read_csv_table(path)


def test_the_size_limit(tmp_path):
    rows = 'time,position\n0,0.1\n1,0.2\n'
    size = trajectory.CSV_LIMIT - len(rows)
    padding = ('#' * 99 + '\n') * (size // 100) + '#' * (size % 100 - 1) + '\n'
    at_limit = write(tmp_path, padding + rows)
    assert os.path.getsize(at_limit) == trajectory.CSV_LIMIT
    assert trajectory.read_csv_table(at_limit).shape == (2, 5)
    beyond = tmp_path / 'beyond.csv'
    beyond.write_text('#' + padding + rows)
    with pytest.raises(trajectory.TrajectoryError, match='larger than'):
        trajectory.read_csv_table(str(beyond))


def test_csv_kind_needs_a_file(values):
    with pytest.raises(trajectory.TrajectoryError, match='trajectory.csv_file is empty'):
        build(values, 'csv')


def test_unknown_kind(values):
    with pytest.raises(trajectory.TrajectoryError, match='zigzag'):
        build(values, 'zigzag')


@pytest.mark.parametrize('overrides, culprit', [
    ({'trajectory.offset': 5.0}, 'trajectory.offset and trajectory.amplitude'),
    ({'trajectory.amplitude': 0.2}, 'trajectory.offset and trajectory.amplitude'),
    ({'trajectory.kind': 'point_to_point', 'trajectory.goal_position': 0.695},
     'trajectory.start_position and trajectory.goal_position'),
    ({'trajectory.kind': 'point_to_point', 'trajectory.start_position': 0.0},
     'trajectory.start_position and trajectory.goal_position'),
])
def test_a_reference_beyond_the_stroke_is_refused_naming_what_places_it(overrides, culprit):
    values = config.load_parameters(overrides=[f'{key}={value}'
                                               for key, value in overrides.items()])
    with pytest.raises(TrajectoryError, match=culprit) as refused:
        trajectory_from_parameters(values)
    assert 'beyond [0.01, 0.69] m' in str(refused.value)


def test_a_csv_reference_beyond_the_stroke_is_refused(tmp_path):
    path = tmp_path / 'reference.csv'
    path.write_text('time,position\n0.0,0.05\n1.0,0.2\n2.0,0.75\n')
    values = config.load_parameters(overrides=['trajectory.kind=csv',
                                               f'trajectory.csv_file={path}'])
    with pytest.raises(TrajectoryError, match='trajectory.csv_file: the reference spans '
                                              r'\[0.05, 0.75\] m'):
        trajectory_from_parameters(values)


def test_a_reference_at_the_margins_is_taken():
    values = config.load_parameters(overrides=['trajectory.offset=0.35',
                                               'trajectory.amplitude=0.34'])
    assert trajectory_from_parameters(values).position_range() == pytest.approx((0.01, 0.69))


def test_without_the_stroke_the_reference_is_not_judged():
    values = config.load_parameters(overrides=['trajectory.offset=5.0'])
    del values['cylinder.stroke']
    assert trajectory_from_parameters(values).position_range() == (4.875, 5.125)


@pytest.mark.parametrize('kind', ['slow', 'fast', 'point_to_point', 'multisine'])
def test_one_row_is_the_reference_at_that_time(values, kind):
    values = dict(values, **{'trajectory.kind': kind})
    reference = trajectory.trajectory_from_parameters(values)
    times = np.linspace(0.0, 12.0, 97)
    rows = np.array([reference.reference_row(time) for time in times])
    np.testing.assert_allclose(rows, reference.reference(times), rtol=1e-12, atol=1e-15)


def test_the_multisine_starts_at_rest_on_its_centre_and_stays_within_its_range(values):
    reference = build(values, 'multisine')
    start = reference.reference(0.0)[0]
    assert start[0] == pytest.approx(values['trajectory.offset'], abs=1e-12)
    np.testing.assert_allclose(start[1:], 0.0, atol=1e-12)
    lowest, highest = reference.position_range()
    positions = reference.reference(np.linspace(0.0, 120.0, 120001))[:, 0]
    assert lowest <= positions.min() and positions.max() <= highest
    assert highest - lowest < 0.2            # within the stroke at the default offset
    speeds = reference.reference(np.linspace(10.0, 70.0, 60001))[:, 1]
    assert np.count_nonzero(np.diff(np.sign(speeds))) > 100   # many reversals
    assert len(reference.frequencies) == values['trajectory.multisine_components']
    assert reference.frequencies[0] == values['trajectory.multisine_lowest_frequency']
    assert reference.frequencies[-1] == pytest.approx(
        values['trajectory.multisine_highest_frequency'])


def test_a_multisine_beyond_the_stroke_or_with_frequencies_upside_down_is_refused(values):
    with pytest.raises(TrajectoryError, match='trajectory.multisine_speed'):
        build(values, 'multisine', multisine_speed=0.5)
    with pytest.raises(TrajectoryError, match='below trajectory.multisine_lowest'):
        build(values, 'multisine', multisine_lowest_frequency=2.0,
              multisine_highest_frequency=1.0)
