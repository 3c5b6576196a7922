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
Type hints: mypy over the annotated packages, as setup.cfg's [mypy] says.

The packages: bench, sequencing, core, bag and study.

mypy runs in the venv's interpreter, with its cache in the test's tmp_path: a fresh clone
needs nothing, and nothing is written into the repository. Without mypy the test skips.
It is slow (20 s of a core): the whole suite runs it, the fast loop leaves it out.
"""

import importlib.util
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHECKED = ('edob_hydraulics/bench', 'edob_hydraulics/sequencing', 'edob_hydraulics/core',
           'edob_hydraulics/bag', 'edob_hydraulics/study')


@pytest.mark.slow
def test_mypy(coverage_paused, tmp_path):
    if importlib.util.find_spec('mypy') is None:
        pytest.skip('mypy is not installed: pip install -r tools/requirements-dev.txt')
    process = subprocess.run(
        [sys.executable, '-m', 'mypy', '--config-file', os.path.join(ROOT, 'setup.cfg'),
         '--cache-dir', str(tmp_path / 'mypy_cache'), *CHECKED],
        cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert process.returncode == 0, (f'mypy exited {process.returncode}:\n'
                                     + process.stdout + process.stderr)
