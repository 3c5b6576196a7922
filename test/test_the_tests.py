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
A test of the tests: the fast loop fails when the observer's or the control law's math is wrong.

Each case copies the working tree (without .git and the venv) to a temporary directory,
flips the sign of one term of the math, and runs the fast loop on the copy
(``pytest -m "not slow" -x``: the package imported from the copy, its own numba cache, the
coverage floors off so that only the tests can fail it). The run must fail on a test, not on
an error; and that first failing test, run alone on an unmodified copy, must pass, so the
failure is the defect's and not the copy's.

The defects:

- eq. 12 (the observer): the sign of the injection term w1 x2~ in x2^';
- the control law (MODEL.md's eq. 34, the paper's (29); the issue calls it eq. 27, the
  Lyapunov step it completes): the sign of the pressure-error term -c3 z3 in ub.
"""

import os
import re
import shutil
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LEFT_OUT = ('.git', '.venv', 'out', '__pycache__', '.pytest_cache')
RUN_TIMEOUT = 900   # [s] a generous bound, only so that nothing hangs
DEFECTS = {
    'eq. 12, w1 x2~': ('edob_hydraulics/core/observer.py',
                       '+ p.w1 * velocity_error)', '- p.w1 * velocity_error)'),
    'control law, -c3 z3': ('edob_hydraulics/core/laws/cascade.py',
                            '- p.c3 * z3', '+ p.c3 * z3'),
}
FIRST_FAILED = re.compile(r'^FAILED (\S+)', re.MULTILINE)


def copy_tree(target):
    """Copy the working tree to ``target``; return it."""
    shutil.copytree(ROOT, target, ignore=shutil.ignore_patterns(*LEFT_OUT), symlinks=True)
    return target


def fast_loop(tree, *arguments, cache=None):
    """
    Run pytest on ``tree`` with the package imported from it; return the process.

    ``cache``: a numba cache directory of its own (a changed core is compiled anew; the
    default cache of an unchanged copy is the suite's own, warm).
    """
    env = dict(os.environ, PYTHONPATH=str(tree), EDOB_COVERAGE_FLOORS='off',
               PYTHONDONTWRITEBYTECODE='1')
    if cache is not None:
        env['NUMBA_CACHE_DIR'] = str(cache)
    env.pop('EDOB_FAST_LOOP_DATA', None)
    return subprocess.run(
        [sys.executable, '-m', 'pytest', '-p', 'no:cacheprovider', '-q', '-n', '0', '-rf',
         *arguments], cwd=str(tree), env=env, capture_output=True, text=True,
        timeout=RUN_TIMEOUT, check=False)


@pytest.mark.parametrize('defect', sorted(DEFECTS))
def test_the_fast_loop_fails_on_a_sign_flipped_in_the_math(tmp_path, defect):
    path, right, wrong = DEFECTS[defect]
    broken = copy_tree(tmp_path / 'broken')
    source = broken / path
    text = source.read_text(encoding='utf-8')
    assert text.count(right) == 1, f'{path} no longer has {right!r}: update DEFECTS'
    source.write_text(text.replace(right, wrong), encoding='utf-8')
    imported = subprocess.run(
        [sys.executable, '-c', 'import edob_hydraulics; print(edob_hydraulics.__file__)'],
        env=dict(os.environ, PYTHONPATH=str(broken)), cwd=str(tmp_path), capture_output=True,
        text=True, check=True).stdout.strip()
    assert imported.startswith(str(broken)), imported   # the copy is what the tests run

    process = fast_loop(broken, 'test', '-m', 'not slow', '-x', cache=tmp_path / 'cache')
    output = process.stdout + process.stderr
    assert process.returncode == pytest.ExitCode.TESTS_FAILED, output[-3000:]
    failed = FIRST_FAILED.search(process.stdout)
    assert failed, output[-3000:]
    print(f'{defect}: the fast loop fails first at {failed.group(1)}')

    clean = copy_tree(tmp_path / 'clean')
    again = fast_loop(clean, failed.group(1))
    assert again.returncode == pytest.ExitCode.OK, (again.stdout + again.stderr)[-3000:]
