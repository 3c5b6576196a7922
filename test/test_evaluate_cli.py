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
Tests of the ``edob-evaluate`` command: outputs, comparison, CSV, and refusal of bad input.

Bad input must give one line ``edob-evaluate: error: <reason>`` on stderr, exit status 2, no
traceback, and nothing written that could pass for a report.
"""

import csv
import json
import math
import os
import subprocess
import sys

import bag_factory as bf
from edob_hydraulics.bag import TOPIC_KEYS, writer
from edob_hydraulics.cli import evaluate as evaluate_cli
from edob_hydraulics.evaluation import output
import msg_adapters
import numpy as np
import pytest

SAMPLE_TIME = 0.001
PER_CYCLE = 100
PERIOD = PER_CYCLE * SAMPLE_TIME
TOLERANCE = 1e-12
BOTH_FORMS = ('/cylinder/measurement (or the older /cylinder/joint_states and '
              '/cylinder/chamber_pressures)')
BAG_FIGURES = {'tracking_error.png', 'tracking.png', 'valve_command.png', 'pressures.png',
               'estimates.png', 'forces.png', 'load_force_velocity.png'}


def write_run(path, amplitudes, storage='mcap', controller='edobnc', custom=True, **kwargs):
    run = bf.sinusoid_run(len(amplitudes), PER_CYCLE, SAMPLE_TIME, amplitudes)
    data = bf.recorder_custom_data(controller=controller, period=PERIOD) if custom else None
    writer.write_bag(str(path), writer.run_messages(run, **kwargs), storage=storage,
                     custom_data=data)
    return run


def refused(capsys, argv):
    """Run main with bad input; return the error line after checking the contract."""
    assert evaluate_cli.main([str(arg) for arg in argv]) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith('edob-evaluate: error: ')
    assert 'Traceback' not in captured.err and captured.out == ''
    return lines[0]


def assert_nothing_written(parent, out):
    assert not os.path.exists(out)
    assert not [name for name in os.listdir(parent)
                if name.startswith(evaluate_cli.PARTIAL_PREFIX)]


def test_one_bag_writes_metrics_and_figures(tmp_path, capsys):
    write_run(tmp_path / 'bag', (0.01, 0.002))
    out = tmp_path / 'out'
    assert evaluate_cli.main([str(tmp_path / 'bag'), '--out', str(out)]) == 0
    assert capsys.readouterr().out.startswith('EDOBNC: 201 samples')
    assert set(os.listdir(out)) == BAG_FIGURES | {'metrics.json', evaluate_cli.MANIFEST}
    metrics = json.loads((out / 'metrics.json').read_text())
    assert abs(metrics['max_abs_error_m'] - 0.01) < TOLERANCE
    assert abs(metrics['last_cycle_rms_error_m'] - 0.002 / math.sqrt(2.0)) < TOLERANCE
    assert set(metrics['figures']) == BAG_FIGURES


def test_csv_exports_the_aligned_series(tmp_path):
    run = write_run(tmp_path / 'bag', (0.01, 0.002), storage='sqlite3')
    out = tmp_path / 'out'
    assert evaluate_cli.main([str(tmp_path / 'bag'), '--out', str(out), '--csv']) == 0
    with open(out / 'samples.csv', encoding='utf-8') as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == len(run['sample'])
    error = np.array([float(row['tracking_error [m]']) for row in rows])
    np.testing.assert_allclose(error, bf.exact_error(run), rtol=0, atol=TOLERANCE)
    assert [int(row['stamp [ns]']) for row in rows] == run['stamp'].tolist()
    assert [int(row['sample [1]']) for row in rows] == run['sample'].tolist()
    assert float(rows[1]['time [s]']) == SAMPLE_TIME
    assert {'valve_command [V]', 'piston_pressure [Pa]', 'rod_pressure [Pa]',
            'load_force_estimate [N]', 'true_load_force [N]',
            'damping_extend_estimate [N s^2/m^2]', 'virtual_control [Pa]'} <= set(rows[0])


@pytest.mark.slow
def test_several_bags_are_compared(tmp_path, capsys):
    write_run(tmp_path / 'edob', (0.01, 0.001), controller='edobnc')
    write_run(tmp_path / 'pi', (0.02, 0.02), controller='pi', storage='sqlite3')
    write_run(tmp_path / 'plain', (0.005, 0.004), custom=False)
    out = tmp_path / 'out'
    argv = [str(tmp_path / name) for name in ('edob', 'pi', 'plain')] + ['--out', str(out)]
    assert evaluate_cli.main(argv) == 0
    assert len(capsys.readouterr().out.splitlines()) == 4
    assert {'edob', 'pi', 'plain', 'comparison.json', 'REPORT.md',
            'comparison_errors.png', 'comparison_cycles.png'} <= set(os.listdir(out))
    for name in ('edob', 'pi', 'plain'):
        assert (out / name / 'metrics.json').is_file()
    compared = json.loads((out / 'comparison.json').read_text())
    labels = [entry['label'] for entry in compared['bags']]
    assert labels == ['EDOBNC', 'PI', 'cascade']
    assert [entry['scenario'] for entry in compared['bags']] == [
        'slow trajectory, solenoid on', 'slow trajectory, solenoid on', None]
    assert compared['lowest']['last_cycle_rms_error_m'] == labels[0]
    assert abs(compared['bags'][1]['rms_error_m'] - 0.02 / math.sqrt(2.0)) < 1e-4
    report = (out / 'REPORT.md').read_text()
    table = [line for line in report.splitlines() if line.startswith('| ')]
    assert len(table) == 1 + 3
    assert table[0].startswith('| run | controller | scenario | max abs e [mm] |')
    assert '| PI | pi | slow trajectory, solenoid on |' in report
    assert '| cascade | cascade | n/a |' in report


@pytest.mark.slow
def test_labels_and_period_from_the_command_line(tmp_path):
    write_run(tmp_path / 'a', (0.01, 0.001), custom=False)
    write_run(tmp_path / 'b', (0.01, 0.001), custom=False)
    out = tmp_path / 'out'
    argv = [str(tmp_path / 'a'), str(tmp_path / 'b'), '--out', str(out), '--label', 'EDOBNC',
            '--label', 'DOBNC', '--period', str(PERIOD), '--max-command', '20']
    assert evaluate_cli.main(argv) == 0
    compared = json.loads((out / 'comparison.json').read_text())
    assert [entry['label'] for entry in compared['bags']] == ['EDOBNC', 'DOBNC']
    metrics = json.loads((out / 'a' / 'metrics.json').read_text())
    assert metrics['settings']['period']['source'] == '--period'
    assert metrics['label_source'] == '--label'
    assert len(metrics['per_cycle']) == 2 and metrics['valve_saturated_fraction'] == 0.0
    assert (out / 'comparison_cycles.png').is_file()


@pytest.mark.slow
def test_same_bag_name_twice_gets_two_directories(tmp_path):
    write_run(tmp_path / 'x' / 'run', (0.01,))
    write_run(tmp_path / 'y' / 'run', (0.02,))
    out = tmp_path / 'out'
    assert evaluate_cli.main([str(tmp_path / 'x' / 'run'), str(tmp_path / 'y' / 'run'),
                              '--out', str(out)]) == 0
    assert {'run', 'run-2'} <= set(os.listdir(out))


def tree(directory):
    """Return ``{relative path: bytes}`` of every file below ``directory``."""
    found = {}
    for parent, _, files in os.walk(directory):
        for name in files:
            path = os.path.join(parent, name)
            with open(path, 'rb') as stream:
                found[os.path.relpath(path, directory)] = stream.read()
    return found


def manifest(out):
    with open(os.path.join(out, evaluate_cli.MANIFEST), encoding='utf-8') as stream:
        return json.load(stream)


def test_force_writes_into_a_non_empty_directory(tmp_path, capsys):
    # This test asserted that --force wrote into a directory holding a user's keep.txt: it
    # no longer does. --force replaces only what edob-evaluate wrote (issue 18, item 1).
    write_run(tmp_path / 'bag', (0.01,))
    out = tmp_path / 'out'
    out.mkdir()
    (out / 'keep.txt').write_text('mine')
    line = refused(capsys, [tmp_path / 'bag', '--out', out])
    assert 'not empty' in line
    line = refused(capsys, [tmp_path / 'bag', '--out', out, '--force'])
    assert line.startswith(f'edob-evaluate: error: --out {out}: ')
    assert f'no {evaluate_cli.MANIFEST}' in line and 'did not write' in line
    assert 'mine' not in line
    assert tree(out) == {'keep.txt': b'mine'}
    assert not [name for name in os.listdir(tmp_path)
                if name.startswith(evaluate_cli.PARTIAL_PREFIX)]


def blank_figures(run, directory):
    """Write an empty file for each figure of a bag (plotting.run_figures, without drawing)."""
    for name in sorted(BAG_FIGURES):
        open(os.path.join(directory, name), 'wb').close()
    return sorted(BAG_FIGURES)


def test_force_replaces_only_its_own_output(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(output.plotting, 'run_figures', blank_figures)
    write_run(tmp_path / 'bag', (0.01,))
    out = tmp_path / 'out'
    assert evaluate_cli.main([str(tmp_path / 'bag'), '--out', str(out), '--csv']) == 0
    written = manifest(out)
    assert written['tool'] == 'edob-evaluate'
    assert set(written['files']) == BAG_FIGURES | {'metrics.json', 'samples.csv'}
    assert set(os.listdir(out)) == set(written['files']) | {evaluate_cli.MANIFEST}
    # Its own output is replaced: samples.csv, not written this time, goes too.
    assert evaluate_cli.main([str(tmp_path / 'bag'), '--out', str(out), '--force']) == 0
    assert set(manifest(out)['files']) == BAG_FIGURES | {'metrics.json'}
    assert set(os.listdir(out)) == BAG_FIGURES | {'metrics.json', evaluate_cli.MANIFEST}
    capsys.readouterr()
    # A file it did not write, beside its own, stops it: nothing is replaced.
    (out / 'notes.md').write_text('secret notes')
    before = tree(out)
    line = refused(capsys, [tmp_path / 'bag', '--out', out, '--force'])
    assert line == (f"edob-evaluate: error: --out {out}: holds 'notes.md', which edob-evaluate "
                    'did not write (--force replaces only its own output)')
    assert tree(out) == before
    (out / 'notes.md').unlink()
    os.symlink(tmp_path / 'bag', out / 'link')
    assert "holds 'link', which" in refused(capsys, [tmp_path / 'bag', '--out', out, '--force'])
    assert os.path.isdir(tmp_path / 'bag')


@pytest.mark.parametrize('content', [
    'not json secret', '{"tool": "other", "files": []}', '[1, 2]',
    '{"tool": "edob-evaluate", "files": ["../secret"]}',
    '{"tool": "edob-evaluate", "files": ["/etc/secret"]}',
    '{"tool": "edob-evaluate", "files": [7]}'])
def test_force_refuses_a_manifest_it_did_not_write(tmp_path, capsys, content):
    write_run(tmp_path / 'bag', (0.01,))
    out = tmp_path / 'out'
    out.mkdir()
    (out / evaluate_cli.MANIFEST).write_text(content)
    line = refused(capsys, [tmp_path / 'bag', '--out', out, '--force'])
    assert line == (f'edob-evaluate: error: --out {out}: {evaluate_cli.MANIFEST} is not '
                    'one edob-evaluate wrote (--force replaces only its own output)')
    assert tree(out) == {evaluate_cli.MANIFEST: content.encode()}


@pytest.mark.parametrize('where', ['the parent', 'a bag', 'inside a bag', 'a bag file'])
@pytest.mark.parametrize('force', [False, True], ids=['', 'force'])
def test_out_never_is_contains_or_lies_inside_an_input(tmp_path, capsys, where, force):
    # edob-evaluate P/b1 P/b2 --out P --force deleted both bags.
    parent = tmp_path / 'P'
    write_run(parent / 'b1', (0.01,))
    write_run(parent / 'b2', (0.02,), storage='sqlite3')
    storage = next((parent / 'b1').glob('*.mcap'))
    bags = [parent / 'b1', parent / 'b2']
    out, why = {'the parent': (parent, f'contains the input {parent / "b1"}'),
                'a bag': (parent / 'b2', f'is the input {parent / "b2"}'),
                'inside a bag': (parent / 'b1' / 'eval', f'lies inside the input {parent / "b1"}'),
                'a bag file': (parent, f'contains the input {storage}')}[where]
    if where == 'a bag file':
        bags = [storage]
    before = tree(tmp_path)
    argv = bags + ['--out', out] + (['--force'] if force else [])
    line = refused(capsys, argv)
    assert line == f'edob-evaluate: error: --out {out}: {why}'
    assert tree(tmp_path) == before
    assert not os.path.exists(parent / 'b1' / 'eval')


def test_out_through_a_symbolic_link_is_still_the_input(tmp_path, capsys):
    write_run(tmp_path / 'bag', (0.01,))
    os.symlink(tmp_path, tmp_path / 'here')
    before = tree(tmp_path / 'bag')
    line = refused(capsys, [tmp_path / 'bag', '--out', tmp_path / 'here' / 'bag', '--force'])
    assert 'is the input' in line
    assert tree(tmp_path / 'bag') == before


# Bad input: one line, status 2, nothing written.

@bf.needs_shared_fixtures
@pytest.mark.parametrize('name', ['talker-mcap', 'talker-sqlite3'])
def test_fixture_bag_without_our_topics(tmp_path, capsys, name):
    out = tmp_path / 'out'
    line = refused(capsys, [bf.SHARED_FIXTURES / name, '--out', out])
    assert 'missing required topics' in line and BOTH_FORMS in line
    for topic in ('/reference', '/valve_controller/commands'):
        assert topic in line
    assert_nothing_written(tmp_path, out)


@pytest.mark.parametrize('older', [False, True], ids=['measurement', 'older contract'])
def test_bag_with_neither_measurement_form(tmp_path, capsys, older):
    # Everything but the measurement: no measurement topic, no chamber pressures.
    keys = set(TOPIC_KEYS) - {'measurement', 'chamber_pressures'}
    write_run(tmp_path / 'bag', (0.01,), only=keys, older=older)
    out = tmp_path / 'out'
    line = refused(capsys, [tmp_path / 'bag', '--out', out])
    assert line == (f'edob-evaluate: error: {tmp_path / "bag"}: missing required topics: '
                    f'{BOTH_FORMS}')
    assert_nothing_written(tmp_path, out)


@pytest.mark.parametrize('older', [False, True], ids=['measurement', 'older contract'])
def test_either_measurement_form_is_evaluated(tmp_path, capsys, older):
    write_run(tmp_path / 'bag', (0.01, 0.002), older=older)
    out = tmp_path / 'out'
    assert evaluate_cli.main([str(tmp_path / 'bag'), '--out', str(out)]) == 0
    assert capsys.readouterr().out.startswith('EDOBNC: 201 samples')
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['measurement_topics'] == (
        ['/cylinder/joint_states', '/cylinder/chamber_pressures'] if older
        else ['/cylinder/measurement'])
    assert abs(metrics['last_cycle_rms_error_m'] - 0.002 / math.sqrt(2.0)) < TOLERANCE


def test_path_that_is_not_a_bag(tmp_path, capsys):
    (tmp_path / 'data.csv').write_text('1,2\n')
    (tmp_path / 'folder').mkdir()
    for path in (tmp_path / 'data.csv', tmp_path / 'folder', tmp_path / 'absent'):
        out = tmp_path / 'out'
        line = refused(capsys, [path, '--out', out])
        assert str(path) in line
        assert_nothing_written(tmp_path, out)


def _truncate(directory, pattern):
    storage = next(directory.glob(pattern))
    storage.write_bytes(storage.read_bytes()[:storage.stat().st_size * 2 // 3])


@pytest.mark.parametrize('damage', ['truncated mcap', 'truncated sqlite3',
                                    'no metadata, no complete chunk', 'corrupt metadata',
                                    'corrupt sqlite3'])
def test_truncated_or_corrupt_bag(tmp_path, capsys, damage):
    bag = tmp_path / 'bag'
    write_run(bag, (0.01,), storage='sqlite3' if 'sqlite3' in damage else 'mcap')
    if damage.startswith('no metadata'):   # a recorder killed before its first chunk
        (bag / 'metadata.yaml').unlink()
        storage = next(bag.glob('*.mcap'))
        storage.write_bytes(storage.read_bytes()[:bf.chunk_starts(bag)[0] + 100])
    elif damage == 'corrupt metadata':
        (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {secret: [1,\n')
    elif damage == 'corrupt sqlite3':
        bf.corrupt_sqlite_pages(bag)
    else:
        _truncate(bag, '*.db3' if 'sqlite3' in damage else '*.mcap')
    out = tmp_path / 'out'
    line = refused(capsys, [bag, '--out', out])
    expected = {'no metadata, no complete chunk': 'incomplete bag: bag.mcap has no complete chunk',
                'corrupt metadata': 'corrupt bag: metadata'}
    assert expected.get(damage, 'truncated or corrupt') in line
    assert 'secret' not in line
    assert_nothing_written(tmp_path, out)


def _killed(path, amplitudes, storage='mcap'):
    """Write a bag as a recorder killed mid-run leaves it: no metadata.yaml, cut short."""
    run = bf.sinusoid_run(len(amplitudes), 1000, SAMPLE_TIME, amplitudes)
    closed = bf.recoverable_bag(path.parent / f'{path.name}_closed', run, storage=storage)
    cut = (bf.chunk_starts(closed)[-1] + bf.chunk_ends(closed)[-1][0]) // 2   # in the last
    return run, bf.unclosed(closed, path, cut=cut)


@pytest.mark.slow
def test_a_bag_its_recorder_never_closed_is_recovered_and_says_so(tmp_path, capsys):
    run, killed = _killed(tmp_path / 'killed', (0.01, 0.004, 0.002, 0.001))
    out = tmp_path / 'out'
    assert evaluate_cli.main([str(killed), '--out', str(out)]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert line.startswith('EDOBNC: ') and '; RECOVERED, never closed: ' in line
    assert set(os.listdir(out)) == BAG_FIGURES | {'metrics.json', evaluate_cli.MANIFEST}
    metrics = json.loads((out / 'metrics.json').read_text())
    recovered = metrics['recovered']
    assert recovered['storage'] == 'mcap' and recovered['sidecar'] and recovered['chunks'] > 0
    assert recovered['dropped_bytes'] > 0 and recovered['dropped_messages'] > 0
    assert metrics['notes'][0].startswith('recovered: the recorder did not close this bag')
    assert f'{recovered["dropped_bytes"]} bytes, dropped' in metrics['notes'][0]
    assert 0 < metrics['samples'] < len(run['sample'])


@pytest.mark.slow
def test_a_recovered_bag_among_several_is_named_in_the_report(tmp_path, capsys):
    write_run(tmp_path / 'closed', (0.01, 0.001))
    _killed(tmp_path / 'killed', (0.01, 0.004, 0.002, 0.001))
    out = tmp_path / 'out'
    argv = [str(tmp_path / name) for name in ('closed', 'killed')] + ['--out', str(out)]
    assert evaluate_cli.main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert 'RECOVERED' not in lines[0] and 'RECOVERED' in lines[1]
    compared = json.loads((out / 'comparison.json').read_text())
    assert compared['bags'][0]['recovered'] is None
    assert compared['bags'][1]['recovered']['chunks'] > 0
    report = (out / 'REPORT.md').read_text()
    assert '## Recovered recordings' in report
    section = report.split('## Recovered recordings')[1]
    assert '- EDOBNC (killed): ' in section and 'messages over' in section
    assert '(closed)' not in section


def test_a_killed_sqlite3_recording_is_recovered(tmp_path, capsys):
    run = bf.sinusoid_run(3, 1000, SAMPLE_TIME, (0.01, 0.004, 0.002))
    closed = bf.recoverable_bag(tmp_path / 'closed', run, storage='sqlite3')
    killed = bf.unclosed(closed, tmp_path / 'killed')
    out = tmp_path / 'out'
    assert evaluate_cli.main([str(killed), '--out', str(out)]) == 0
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['recovered']['storage'] == 'sqlite3' and metrics['label'] == 'EDOBNC'
    assert metrics['samples'] == len(run['sample'])
    assert 'RECOVERED' in capsys.readouterr().out


def test_wrong_message_type_or_layout(tmp_path, capsys):
    run = bf.sinusoid_run(1, PER_CYCLE, SAMPLE_TIME, (0.01,))
    typed = [(topic, writer.STRING, stamp, writer.string_message('x')) if topic == '/reference'
             else (topic, msgtype, stamp, raw)
             for topic, msgtype, stamp, raw in writer.run_messages(run)]
    writer.write_bag(str(tmp_path / 'typed'), typed)
    labels = msg_adapters.LOAD_FORCE.labels
    shaped = [(topic, msgtype, stamp, writer.serialize(writer.stamped_message(labels, 0, stamp,
                                                                              [1.0])))
              if topic == '/cylinder/measurement' else (topic, msgtype, stamp, raw)
              for topic, msgtype, stamp, raw in writer.run_messages(run)]
    writer.write_bag(str(tmp_path / 'shaped'), shaped)
    out = tmp_path / 'out'
    line = refused(capsys, [tmp_path / 'typed', '--out', out])
    assert '/reference has type std_msgs/msg/String' in line
    line = refused(capsys, [tmp_path / 'shaped', '--out', out])
    assert '/cylinder/measurement: messages of the wrong layout' in line
    assert_nothing_written(tmp_path, out)


def test_bad_custom_data_is_one_line(tmp_path, capsys):
    custom = bf.recorder_custom_data()
    custom['edob_hydraulics.solenoid_on'] = 'secret'
    run = bf.sinusoid_run(1, PER_CYCLE, SAMPLE_TIME, (0.01,))
    writer.write_bag(str(tmp_path / 'bag'), writer.run_messages(run), custom_data=custom)
    out = tmp_path / 'out'
    line = refused(capsys, [tmp_path / 'bag', '--out', out])
    assert 'edob_hydraulics.solenoid_on is not true or false' in line and 'secret' not in line
    assert_nothing_written(tmp_path, out)


def test_one_bad_bag_among_several_writes_nothing(tmp_path, capsys):
    write_run(tmp_path / 'good', (0.01,))
    bad = tmp_path / 'bad'
    write_run(bad, (0.01,))
    _truncate(bad, '*.mcap')
    out = tmp_path / 'out'
    line = refused(capsys, [tmp_path / 'good', bad, '--out', out])
    assert str(bad) in line and 'truncated or corrupt' in line
    assert_nothing_written(tmp_path, out)


def test_bad_command_lines(tmp_path, capsys):
    write_run(tmp_path / 'bag', (0.01,))
    out = tmp_path / 'out'
    assert 'once per bag' in refused(capsys, [tmp_path / 'bag', '--out', out,
                                              '--label', 'a', '--label', 'b'])
    assert 'must be a positive number' in refused(capsys, [tmp_path / 'bag', '--out', out,
                                                           '--max-command', '-1'])
    assert '--out' in refused(capsys, [tmp_path / 'bag'])
    assert_nothing_written(tmp_path, out)


def test_installed_entry_point_has_no_traceback(tmp_path):
    (tmp_path / 'folder').mkdir()
    completed = subprocess.run(
        [sys.executable, '-m', 'edob_hydraulics.cli.evaluate', str(tmp_path / 'folder'),
         '--out', str(tmp_path / 'out')], capture_output=True, text=True, check=False)
    assert completed.returncode == 2
    assert completed.stderr.count('\n') == 1 and 'Traceback' not in completed.stderr
    assert completed.stderr.startswith('edob-evaluate: error: ')
