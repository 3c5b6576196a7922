"""
Type hints: mypy over the annotated packages (bench and sequencing), setup.cfg's [mypy].

mypy runs in the venv's interpreter, with its cache in the test's tmp_path: a fresh clone
needs nothing, and nothing is written into the repository. Without mypy the test skips.
"""

import importlib.util
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHECKED = ('edob_hydraulics/bench', 'edob_hydraulics/sequencing')


def test_mypy(coverage_paused, tmp_path):
    if importlib.util.find_spec('mypy') is None:
        pytest.skip('mypy is not installed: pip install -r tools/requirements-dev.txt')
    process = subprocess.run(
        [sys.executable, '-m', 'mypy', '--config-file', os.path.join(ROOT, 'setup.cfg'),
         '--cache-dir', str(tmp_path / 'mypy_cache'), *CHECKED],
        cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert process.returncode == 0, (f'mypy exited {process.returncode}:\n'
                                     + process.stdout + process.stderr)
