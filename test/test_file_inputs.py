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
Files a user names, as a careless or hostile one names them: nothing is leaked or hung on.

Issue 18, items 4, 5, 6, 8 and 9:

- every entry point that takes a file (entry_points.py: the one list) refuses a file that
  is not what it expects with one line naming the file and the reason, exit code 2, no
  traceback, and quotes none of it: not in that line, not on stdout, not in any file it
  writes (logs, reports). The files carry a secret token on every line, as key and as
  value: not YAML; ``/etc/shadow`` (each line a key); a single value; a list; a mapping
  that is not one of the package's files; and one of them with an unknown key. Only a
  file that parsed as what the command reads (a ROS params file: node sections, each with
  ros__parameters; a study: study keys at the top) may have its unknown key named;
- every entry point refuses, in one line and exit code 2, a file above its size bound (by
  its size: the line names it and the bound), YAML with anchors or aliases (a 1.9 KB file
  of nested aliases once took GBs), and YAML nested too deeply (a RecursionError once);
- strings a study gives are bounded, and an over-long one is never echoed (item 5);
- a bag's metadata.yaml above its bound is refused unread (item 8);
- ``bench_emulator --duration`` has edob-sim's bound, and a refused ``--ready-file``
  leaves nothing behind (item 9).

The commands run as processes (entry_points.run), two at a time; those that start nodes
are marked ``ros`` and run on the module's leased domain. The tests over all entry points
are slow (about a second and a half per command); the unit tests below them are not.
"""

import concurrent.futures
import os
import resource

from edob_hydraulics import study
from edob_hydraulics.bag import errors as bag_errors
from edob_hydraulics.bag import reader as bag_reader
from edob_hydraulics.bag import recording
from edob_hydraulics.bench import emulator_run
from edob_hydraulics.cli import bench_emulator, sim
from edob_hydraulics.core import config
from edob_hydraulics.core.errors import ParameterError
from edob_hydraulics.errors import UsageError
import entry_points
from entry_points import CSV, entry_ids, ENTRY_POINTS, INPUTS, METADATA, PARAMS, STUDY
import pytest
import yaml

TOKEN = 'Zq7SECRETtoken'
UNKNOWN_KEY = f'{TOKEN}_key'   # the unknown key of a file that parsed: it may be named
MEMORY = 3 * 1024 ** 3   # [bytes] of address space a command gets: an alias bomb fails fast
PARALLEL = 2             # commands run at once (a 2-core machine)


def _shadow():
    """Return lines as /etc/shadow holds them, the token in each: YAML reads them as keys."""
    return ''.join(f'{TOKEN}{n}:$6${TOKEN}{n}$salt:20228:0:99999:7:::\n' for n in range(3))


# Files that are none of the package's files, whatever the entry point reads.
GENERIC = {
    'not_yaml': f'{TOKEN}_k1: {TOKEN}_v1: {TOKEN}_v2\n{TOKEN}_k2: [{TOKEN}_v3\n',
    'shadow': _shadow(),
    'single_value': f'{TOKEN}_v1 {TOKEN}_v2\n{TOKEN}_v3 {TOKEN}_v4\n',
    'list': f'- {TOKEN}_k1: {TOKEN}_v1\n- {TOKEN}_v2\n',
    'mapping': (f'{TOKEN}_k1:\n  {TOKEN}_k2: {TOKEN}_v1\n  ros__parameters: {TOKEN}_v2\n'
                f'{TOKEN}_k3:\n  ros__parameters: {{{TOKEN}_k4: {TOKEN}_v3}}\n'
                f'  {TOKEN}_k5: {TOKEN}_v4\n'),
}
# A file that parsed as what the entry point reads, with an unknown key (UNKNOWN_KEY first).
PARSED = {
    PARAMS: {'unknown_key': (f'/**:  # {TOKEN}_c1\n  ros__parameters:  # {TOKEN}_c2\n'
                             f'    {UNKNOWN_KEY}: {TOKEN}_v1  # {TOKEN}_c3\n'
                             f'    {TOKEN}_k2: {TOKEN}_v2  # {TOKEN}_c4\n')},
    STUDY: {'unknown_key': (f'controllers: [pi]  # {TOKEN}_c1\ndescription: {TOKEN}_v1\n'
                            f'vary:  # {TOKEN}_c2\n  grid:  # {TOKEN}_c3\n'
                            f'    {UNKNOWN_KEY}: [{TOKEN}_v2]  # {TOKEN}_c4\n')},
    METADATA: {
        'bad_fields': (f'rosbag2_bagfile_information:  # {TOKEN}_c1\n'
                       f'  version: 9  # {TOKEN}_c2\n  storage_identifier: {TOKEN}_v1\n'
                       f'  relative_file_paths: [{TOKEN}_v2.mcap]\n  {TOKEN}_k1: {TOKEN}_v3\n'),
        'missing_files': (f'rosbag2_bagfile_information:  # {TOKEN}_c1\n'
                          f'  version: 9  # {TOKEN}_c2\n  storage_identifier: mcap\n'
                          f'  relative_file_paths: [{TOKEN}_v1.mcap]  # {TOKEN}_c3\n')},
    CSV: {'header': f'{TOKEN}_a,{TOKEN}_b\n1.0,{TOKEN}_v1\n'},
}


def shapes(kind):
    """Return ``{shape: text}`` of the files every entry point of ``kind`` is given."""
    return {**GENERIC, **PARSED[kind]}


def _limited():
    """Bound the address space of a command (preexec): a hang on memory ends at once."""
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def give(entry, tmp_path, shape, content, domain):
    """Run ``entry`` on a file holding ``content``; return ``(path, work, Outcome)``."""
    work = str(tmp_path / shape)
    inputs = os.path.join(work, INPUTS)
    os.makedirs(inputs)
    path = os.path.join(inputs, f'{shape}.yaml' if entry.kind != CSV else f'{shape}.csv')
    with open(path, 'wb') as stream:
        stream.write(content.encode() if isinstance(content, str) else content)
    return path, work, entry_points.run(entry, path, work, domain)


def assert_refused(entry, path, work, outcome, *culprits):
    """Assert exit code 2 and one line naming the file and each of ``culprits``; return it."""
    assert outcome.code == 2, (outcome.code, outcome.stderr[-3000:])
    assert 'Traceback' not in outcome.stderr + outcome.stdout, outcome.stderr[-3000:]
    lines = outcome.lines()
    assert len(lines) == 1, outcome.stderr[-3000:]
    line = lines[0]
    assert line.startswith(f'{entry.program}: error: '), line
    for name in entry.names(path, work):
        assert name in line, (name, line)
    for culprit in culprits:
        assert culprit in line, (culprit, line)
    return line


def assert_quotes_nothing(entry, shape, path, work, outcome):
    """Assert a refusal that quotes none of the file: the line, stdout, every file written."""
    line = assert_refused(entry, path, work, outcome)
    if shape in PARSED.get(entry.kind, {}):
        line = line.replace(UNKNOWN_KEY, '')   # the unknown key of a file that parsed
    assert TOKEN not in line, line
    assert TOKEN not in outcome.stdout, outcome.stdout[-3000:]
    for name, content in outcome.files.items():
        assert TOKEN.encode() not in content, f'{name} quotes the file'


def each_shape(entry, tmp_path, cases, domain, check):
    """Run ``entry`` on every ``{shape: content}`` of ``cases``, PARALLEL at once; check each."""
    with concurrent.futures.ThreadPoolExecutor(PARALLEL) as pool:
        futures = {shape: pool.submit(give, entry, tmp_path, shape, content, domain)
                   for shape, content in cases.items()}
        for shape, future in futures.items():
            check(shape, *future.result())


TOOLS = [entry for entry in ENTRY_POINTS if not entry.starts_node]
NODES = [entry for entry in ENTRY_POINTS if entry.starts_node]


def test_every_command_is_listed():
    """Every console script is an entry point of the list (or takes no file at all)."""
    import importlib.metadata
    scripts = {point.name for point in importlib.metadata.distribution('edob_hydraulics')
               .entry_points if point.group == 'console_scripts'}
    assert scripts, 'the package is not installed (pip install -e .)'
    listed = {entry.program for entry in ENTRY_POINTS} | set(entry_points.TAKES_NO_FILE)
    assert scripts <= listed, f'not in entry_points.ENTRY_POINTS: {sorted(scripts - listed)}'


def _leak_check(entry):
    def check(shape, path, work, outcome):
        assert_quotes_nothing(entry, shape, path, work, outcome)
    return check


@pytest.mark.slow
@pytest.mark.parametrize('entry', TOOLS, ids=entry_ids(TOOLS))
def test_a_tool_quotes_nothing_of_a_file_it_refuses(tmp_path, entry):
    each_shape(entry, tmp_path, shapes(entry.kind), None, _leak_check(entry))


@pytest.mark.ros
@pytest.mark.ros_any_worker   # refusals before or in rclpy.init: nothing is timed
@pytest.mark.parametrize('entry', NODES, ids=entry_ids(NODES))
def test_a_node_quotes_nothing_of_a_file_it_refuses(tmp_path, entry, ros_domain):
    each_shape(entry, tmp_path, shapes(entry.kind), ros_domain, _leak_check(entry))


# -- sizes, aliases, depth: refused at once --------------------------------------------------

ALIAS_LEVELS = 40   # 2^40 leaves once expanded, from 1.9 KB


def alias_bomb(kind, levels=ALIAS_LEVELS):
    """
    Return YAML of ``kind`` whose nested aliases expand exponentially (the issue's file).

    Of ``levels`` levels: 2^levels leaves once expanded. The unit tests take fewer, so that
    a reader that does expand them fails their assertion instead of hanging the suite.
    """
    anchors = '  a0: &d0 [x]\n' + ''.join(f'  a{i}: &d{i} {{p: *d{i - 1}, q: *d{i - 1}}}\n'
                                          for i in range(1, levels))
    last = f'*d{levels - 1}'
    if kind == PARAMS:   # what rcl would read as parameters: flattened, it never ends
        return '/**:\n  ros__parameters:\n' + anchors.replace('  a', '    a')
    if kind == STUDY:    # a metric name that is a mapping: its repr never ends
        return f'best:\n{anchors}controllers: [pi]\nmetrics: [{last}]\n'
    return f'rosbag2_bagfile_information:\n{anchors}  custom_data: {{k: {last}}}\n'


def too_deep():
    """Return YAML nested 5000 levels deep (PyYAML's composer recurses): any kind's reader."""
    return '/**:\n  ros__parameters:\n    a: ' + '[' * 5000 + ']' * 5000 + '\n'


def size_cases(entry):
    """Return ``{case: (content, culprits)}`` of the size tests of ``entry``."""
    oversized = entry.limit + 1
    cases = {'oversized': (b' ' * (oversized - 1) + b'\n', [str(entry.limit)]
                           + ([str(oversized)] if entry.kind != CSV else []))}
    if entry.kind != CSV:
        cases['aliases'] = (alias_bomb(entry.kind), ['aliases'])
        cases['too_deep'] = (too_deep(), ['nested deeper'])
    return cases


def _size_check(entry, cases):
    def check(shape, path, work, outcome):
        assert_refused(entry, path, work, outcome, *cases[shape][1])
    return check


def each_size_case(entry, tmp_path, domain):
    """Run ``entry`` on each size case, its memory bounded; check each refusal."""
    cases = size_cases(entry)
    with concurrent.futures.ThreadPoolExecutor(PARALLEL) as pool:
        futures = {case: pool.submit(_give_limited, entry, tmp_path, case, content, domain)
                   for case, (content, _) in cases.items()}
        for case, future in futures.items():
            _size_check(entry, cases)(case, *future.result())


def _give_limited(entry, tmp_path, case, content, domain):
    work = str(tmp_path / case)
    inputs = os.path.join(work, INPUTS)
    os.makedirs(inputs)
    path = os.path.join(inputs, f'{case}.csv' if entry.kind == CSV else f'{case}.yaml')
    with open(path, 'wb') as stream:
        stream.write(content.encode() if isinstance(content, str) else content)
    return path, work, entry_points.run(entry, path, work, domain, timeout=60.0,
                                        preexec=_limited)


@pytest.mark.slow
@pytest.mark.parametrize('entry', TOOLS, ids=entry_ids(TOOLS))
def test_a_tool_refuses_a_file_too_large_aliased_or_too_deep(tmp_path, entry):
    each_size_case(entry, tmp_path, None)


@pytest.mark.ros
@pytest.mark.ros_any_worker   # refusals before or in rclpy.init: nothing is timed
@pytest.mark.parametrize('entry', NODES, ids=entry_ids(NODES))
def test_a_node_refuses_a_file_too_large_aliased_or_too_deep(tmp_path, entry, ros_domain):
    each_size_case(entry, tmp_path, ros_domain)


# -- the readers themselves, in process (the fast loop) ------------------------------------------

def write(tmp_path, text, name='file.yaml'):
    """Write ``text`` into ``tmp_path/name``; return its path."""
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return str(path)


@pytest.mark.parametrize('shape', sorted(GENERIC))
def test_a_params_file_that_is_none_names_no_key(tmp_path, shape):
    path = write(tmp_path, GENERIC[shape])
    with pytest.raises(ParameterError) as caught:
        config.read_params_file(path)
    message = str(caught.value)
    assert message.startswith(f'cannot read {path}') or message.startswith(path), message
    assert TOKEN not in message and '\n' not in message


def test_the_first_line_of_shadow_is_not_a_section(tmp_path):
    """The issue's case: ``root:*:20228:0:99999:7:::`` read as a key, and printed."""
    path = write(tmp_path, 'root:*:20228:0:99999:7:::\ndaemon:*:20228:0:99999:7:::\n')
    with pytest.raises(ParameterError) as caught:
        config.read_params_file(path)
    assert 'root:*' not in str(caught.value) and '20228' not in str(caught.value)
    assert 'top-level key 1' in str(caught.value)


def test_a_parsed_params_file_may_name_its_unknown_key_only(tmp_path):
    path = write(tmp_path, PARSED[PARAMS]['unknown_key'])
    with pytest.raises(ParameterError) as caught:
        config.load_parameters(path)
    message = str(caught.value)
    assert repr(UNKNOWN_KEY) in message
    assert TOKEN not in message.replace(UNKNOWN_KEY, '')


def test_a_params_file_value_is_not_quoted(tmp_path):
    path = write(tmp_path, f'/**:\n  ros__parameters:\n    trajectory:\n      kind: {TOKEN}\n'
                           f'    cylinder:\n      mass: {TOKEN}\n')
    with pytest.raises(ParameterError) as caught:
        config.load_parameters(path)
    assert 'trajectory.kind' in str(caught.value) and TOKEN not in str(caught.value)


@pytest.mark.parametrize('text, culprit', [
    ('/**:\n  ros__parameters:\n    a: &x 1\n    b: *x\n', 'line 3'),        # plain aliases
    ('/**:\n  ros__parameters:\n    a: &x 1\n', 'line 3'),                 # an anchor alone
    ('/**:\n  ros__parameters:\n    base: &b {m: 1.0}\n    <<: *b\n', 'line 3'),  # a merge
], ids=['alias', 'anchor', 'merge'])
def test_anchors_and_aliases_are_refused(tmp_path, text, culprit):
    path = write(tmp_path, text)
    with pytest.raises(ParameterError) as caught:
        config.read_params_file(path)
    assert 'aliases' in str(caught.value) and culprit in str(caught.value)


@pytest.mark.parametrize('kind', [PARAMS, STUDY])
def test_an_alias_bomb_is_refused_before_it_is_expanded(tmp_path, kind):
    """The issue's file (fewer levels): refused by the loader, before any walk expands it."""
    path = write(tmp_path, alias_bomb(kind, levels=16))
    with pytest.raises((ParameterError, study.StudyError), match='aliases'):
        config.read_params_file(path) if kind == PARAMS else study.load_study(path)


def test_an_alias_bomb_in_set_is_refused(capsys):
    """``--set`` values are YAML too (a list for a double was shown with its repr)."""
    anchors = '[&d0 [x], ' + ', '.join(f'&d{i} [*d{i - 1}, *d{i - 1}]' for i in range(1, 16))
    code = sim.main(['run', '--out', 'unused', '--set', f'controller.c3={anchors}]'])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'aliases' in err and 'controller.c3' in err


def test_nesting_too_deep_is_refused(tmp_path):
    path = write(tmp_path, too_deep())
    with pytest.raises(ParameterError, match='nested deeper'):
        config.read_params_file(path)


def test_a_params_file_above_the_bound_is_refused_unread(tmp_path):
    path = write(tmp_path, b' ' * (1024 * 1024) + b'\n')
    with pytest.raises(ParameterError) as caught:
        config.read_params_file(path)
    assert f'{1024 * 1024 + 1} bytes' in str(caught.value) and '1048576' in str(caught.value)


# -- item 5: strings a study gives are bounded, never echoed whole ----------------------------

@pytest.mark.parametrize('key, text, culprit', [
    ('name', 'n' * 100_000, 'name: a string of 100000 characters'),
    ('description', 'd' * 100_000, 'description: a string of 100000 characters'),
], ids=['name', 'description'])
def test_a_study_string_beyond_its_bound_is_refused_by_its_length(tmp_path, key, text,
                                                                  culprit):
    path = write(tmp_path, f'{key}: {text}\ncontrollers: [pi]\nbase: {{duration: 0.01}}\n')
    with pytest.raises(study.StudyError) as caught:
        study.load_study(path)
    message = str(caught.value)
    assert culprit in message and text[:20] not in message


def test_a_study_of_5_mb_is_refused_by_its_size(tmp_path):
    path = write(tmp_path, f'description: {"d" * 5_000_000}\ncontrollers: [pi]\n')
    with pytest.raises(study.StudyError, match='larger than the bound'):
        study.load_study(path)


@pytest.mark.parametrize('params_file, culprit', [
    ('p' * 5000 + '.yaml', 'a string of 5005 characters'),
    ('"with\\0nul.yaml"', 'NUL'),
], ids=['long', 'nul'])
def test_a_study_params_file_name_is_bounded(tmp_path, params_file, culprit):
    path = write(tmp_path, f'controllers: [pi]\nbase: {{params_file: {params_file}}}\n')
    with pytest.raises(study.StudyError) as caught:
        study.load_study(path)
    assert 'base.params_file' in str(caught.value) and culprit in str(caught.value)
    assert 'pppppppppp' not in str(caught.value)


@pytest.mark.parametrize('text', [
    'controllers: [{secret}]\n',                                   # an unknown controller
    'controllers: [pi]\nvary: {{grid: {{{secret}: [1.0]}}}}\n',      # an unknown parameter
    'controllers: [pi]\nmetrics: [{secret}]\n',                    # an unknown metric
], ids=['controller', 'parameter', 'metric'])
def test_an_over_long_key_of_a_study_is_named_by_its_length(tmp_path, text):
    secret = 'k' * 90 + TOKEN
    with pytest.raises(study.StudyError) as caught:
        study.load_study(write(tmp_path, text.format(secret=secret)))
    assert 'k' * 20 not in str(caught.value) and TOKEN not in str(caught.value)


def test_a_study_value_is_not_quoted(tmp_path):
    path = write(tmp_path, f'controllers: [pi]\nbase: {{set: {{trajectory.kind: {TOKEN}}}}}\n')
    with pytest.raises(study.StudyError) as caught:
        study.load_study(path)
    assert 'base.set.trajectory.kind' in str(caught.value) and TOKEN not in str(caught.value)


def test_a_parameter_string_beyond_its_bound_is_refused_by_its_length(tmp_path):
    path = write(tmp_path, '/**:\n  ros__parameters:\n    trajectory:\n      csv_file: '
                           + 'c' * 5000 + '\n')
    with pytest.raises(ParameterError) as caught:
        config.load_parameters(path)
    assert 'a string of 5000 characters' in str(caught.value)
    assert 'c' * 20 not in str(caught.value)


def test_a_long_set_argument_is_not_echoed_whole():
    with pytest.raises(ParameterError) as caught:
        config.load_parameters(overrides=['x' * 10_000 + '=1'])
    assert 'x' * 100 not in str(caught.value) and '10000 characters' in str(caught.value)


def test_a_proc_file_is_read_to_its_bound_only(monkeypatch):
    """/proc files say they are empty: the read itself is bounded."""
    monkeypatch.setattr(config, 'MAX_PARAMS_FILE_SIZE', 16)
    with pytest.raises(ParameterError, match='more than 16 bytes, larger than the bound'):
        config.read_params_file('/proc/self/environ')


def test_a_name_with_nul_is_refused():
    with pytest.raises(ParameterError, match='not a file name'):
        config.read_params_file('params\0.yaml')


@pytest.mark.parametrize('value, quote, shown', [
    (None, False, 'None'), (2.5, False, '2.5'), ('abc', True, "'abc'"),
    ('abc', False, 'a string of 3 characters'), ([1, 2], True, '[1, 2]'),
    ([1, 2], False, 'a list of 2 items'), (list(range(100)), True, 'a list of 100 items'),
    ({'a': 1}, True, 'a mapping of 1 keys'), (b'x', True, 'a value of type bytes'),
])
def test_a_value_is_described_without_quoting_a_file(value, quote, shown):
    assert config.described(value, quote) == shown


# -- item 8: a bag's metadata.yaml is bounded -------------------------------------------------

@pytest.mark.parametrize('content, culprit', [
    ('rosbag2_bagfile_information: &a {version: 9}\n', 'aliases'),
    (b'\xff\xfe' + TOKEN.encode(), 'not UTF-8 text'),
    ('[' * 100 + ']' * 100, 'nested deeper'),
], ids=['anchor', 'not_utf8', 'too_deep'])
def test_metadata_is_read_as_every_yaml_file(tmp_path, content, culprit):
    bag = tmp_path / 'bag'
    bag.mkdir()
    write(bag, content, 'metadata.yaml')
    with pytest.raises(bag_errors.BagError, match=culprit) as caught:
        bag_reader.read_bag(bag)
    assert 'corrupt bag: metadata.yaml' in str(caught.value)
    assert TOKEN not in str(caught.value)


def test_a_bag_file_that_cannot_be_read_is_named(tmp_path):
    with pytest.raises(bag_errors.BagError, match='cannot read absent.yaml: No such file'):
        recording.load_bag_yaml(str(tmp_path), 'absent.yaml')


@pytest.mark.parametrize('field, value', [
    ('storage_identifier', TOKEN),
    ('relative_file_paths', [f'{TOKEN}.mcap']),
    ('version', f'{TOKEN}'),
    ('compression_mode', 'file'),
    ('relative_file_paths', TOKEN),
    ('topics_with_message_count', [{'topic_metadata': {'name': TOKEN}, 'message_count': 1}]),
    ('topics_with_message_count', [{'topic_metadata': {
        'name': '/a', 'type': 'std_msgs/msg/String', 'serialization_format': TOKEN},
        'message_count': 1}]),
    ('compression_mode', 5),
    ('duration', TOKEN),
], ids=['storage_identifier', 'missing_file', 'version', 'compression', 'files_not_a_list',
        'topic', 'serialization', 'compression_mode', 'duration'])
def test_metadata_fields_rosbags_would_quote_are_refused_by_name(tmp_path, field, value):
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'bag.mcap').write_bytes(b'')
    info = {'version': 9, 'storage_identifier': 'mcap', 'relative_file_paths': ['bag.mcap'],
            'duration': {'nanoseconds': 0}, 'starting_time': {'nanoseconds_since_epoch': 0},
            'message_count': 0, 'topics_with_message_count': [],
            'compression_format': TOKEN, 'compression_mode': ''}
    info[field] = value
    (bag / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}))
    with pytest.raises(bag_errors.BagError, match='corrupt bag: metadata.yaml') as caught:
        bag_reader.read_bag(bag)
    assert TOKEN not in str(caught.value)


# -- item 9: bench_emulator's --duration and --ready-file --------------------------------------

@pytest.mark.parametrize('text', ['1e300', 'inf', 'soon'])
def test_bench_emulator_duration_has_a_bound(capsys, text):
    code = bench_emulator.main(['--duration', text, '--listen', '127.0.0.1:0'])
    err = capsys.readouterr().err
    assert code == 2 and err.count('\n') == 1 and '--duration' in err
    assert err.startswith('bench_emulator: error: ')


def test_edob_sim_duration_has_the_same_bound(capsys):
    assert sim.main(['run', '--out', 'unused', '--duration', '1e300']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and '--duration' in err and '1e+15' in err


def test_a_refused_ready_file_leaves_nothing_behind(tmp_path):
    """``--ready-file DIR``: refused, and no ``DIR.partial`` (or any other file) is left."""
    directory = tmp_path / 'ready'
    directory.mkdir()
    with pytest.raises(UsageError, match='--ready-file'):
        emulator_run.write_at_once(str(directory), '127.0.0.1:47210')
    assert sorted(os.listdir(tmp_path)) == ['ready'] and not os.listdir(directory)


def test_a_ready_file_is_written_whole(tmp_path):
    path = tmp_path / 'ready'
    emulator_run.write_at_once(str(path), '127.0.0.1:47210')
    assert path.read_text() == '127.0.0.1:47210\n'
    assert sorted(os.listdir(tmp_path)) == ['ready']
