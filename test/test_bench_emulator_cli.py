"""
bench_emulator's command line in process: what it refuses, in one line and status 2.

test_bench_emulator.py runs the same refusals as processes (and the emulator for real); here
``main`` is called directly, so that the fast loop covers the command-line module too.
"""

from edob_hydraulics.cli import bench_emulator
import pytest


@pytest.mark.parametrize('arguments, culprit', [
    (['--listen', 'nohost'], '--listen'),
    (['--bridge', '127.0.0.1:70000'], '--bridge'),
    (['--duration', 'nan'], '--duration'),
    (['--duration', '-1'], '--duration'),
    (['--set', 'emulator.watchdog_time=9.0'], 'emulator.watchdog_time'),
    (['--set', 'no_such=1'], 'no_such'),
    (['--params', '/nonexistent/params.yaml'], '/nonexistent/params.yaml')])
def test_a_refused_argument_is_one_line_and_status_2(capsys, arguments, culprit):
    code = bench_emulator.main(['--duration', '0.01', '--listen', '127.0.0.1:0', *arguments])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.out == ''
    assert captured.err.count('\n') == 1
    assert captured.err.startswith('bench_emulator: error: ') and culprit in captured.err


def test_help_names_the_protocol(capsys):
    assert bench_emulator.main(['--help']) == 0
    assert 'usage: bench_emulator' in capsys.readouterr().out


def test_an_address_is_host_and_port():
    assert bench_emulator.address('127.0.0.1:0') == ('127.0.0.1', 0)
    assert bench_emulator.address('localhost:47210') == ('localhost', 47210)
