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
The one place that configures numba for the core.

``cache=True`` keeps compiled code on disk, so each node process starts in about a second
instead of recompiling. numba invalidates its cache file by file, but a function compiled
against a NamedTuple of another file keeps the old field layout when only that other file
changes. So the cache lives in a directory named by a hash of the whole core's source:
any change of the core starts a fresh cache, and two versions never share machine code.
``NUMBA_CACHE_DIR`` still wins when set. ``NUMBA_DISABLE_JIT=1`` runs the very same
functions as plain Python; the benchmark uses that for its pure-Python reference figure.

``jit`` is the decorator of the core; ``jit_inline`` the same for the small per-sample helpers
that numba inlines into their callers; ``jit_uncached`` for the closed loops.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import tempfile

import numba

_CORE = pathlib.Path(__file__).resolve().parent


def _cache_directory() -> pathlib.Path | None:
    digest = hashlib.sha1()
    for source in sorted(_CORE.rglob('*.py')):
        digest.update(str(source.relative_to(_CORE)).encode())
        digest.update(source.read_bytes())
    name = digest.hexdigest()[:16]
    roots = [os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache'),
             tempfile.gettempdir()]
    for root in roots:
        directory = pathlib.Path(root) / 'edob_hydraulics' / 'numba' / name
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue  # e.g. a read-only home: the next root
        if os.access(directory, os.W_OK):
            return directory
    return None


if not os.environ.get('NUMBA_CACHE_DIR'):
    _DIRECTORY = _cache_directory()
    if _DIRECTORY is not None:  # else numba's own default, beside the sources
        numba.config.CACHE_DIR = str(_DIRECTORY)

# error_model='numpy': a float division by zero gives inf or NaN as in C instead of raising
# ZeroDivisionError, so no division carries a test and a branch to the raise (about 8 % of
# a simulation). Every divisor of the core is a parameter the schema keeps strictly
# positive, or a gain kept above a floor >= 1, so valid parameters never meet the
# difference; the laws' non-finite guards hold whatever a division gives.
_OPTIONS = {'nogil': True, 'error_model': 'numpy'}
jit = numba.njit(cache=True, **_OPTIONS)
# The small per-sample functions that the RK4 stages and the closed loop call: inlined
# into their callers by numba (a call passes every field of the parameter tuple and every
# array's fields, and counts the arrays' references); still callable on their own.
jit_inline = numba.njit(cache=True, inline='always', **_OPTIONS)
# For functions that take another compiled function as an argument (the closed loop takes
# the law's ``control``): their cache index would name the argument's module, so one run with
# a law from elsewhere (a test's) would break every later process that loads the index.
# They are small and compile in well under a second once their callees are cached.
jit_uncached = numba.njit(cache=False, **_OPTIONS)
