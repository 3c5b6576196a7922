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
The copyright check ament packages run (ament_copyright, not on PyPI): every source file.

Each Python file of the package, the message adapters, the tests, the tools and the launch
file, and each C file of the bench target, opens (after a shebang) with a copyright notice
and the Apache-2.0 notice that package.xml and LICENSE name.
"""

import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TREES = ('edob_hydraulics', 'msg_adapters', 'test', 'tools', 'launch',
         os.path.join('docs', 'bench_target'))
NOTICE = 'Copyright 2026 edob_hydraulics maintainers'
LICENSE = 'Licensed under the Apache License, Version 2.0'
HEAD_LINES = 20


def sources():
    found = [os.path.join(ROOT, 'setup.py')]
    for tree in TREES:
        for directory, _, names in os.walk(os.path.join(ROOT, tree)):
            found += [os.path.join(directory, name) for name in names
                      if name.endswith(('.py', '.c', '.h'))]
    return sorted(found)


def test_the_check_finds_the_sources():
    names = {os.path.relpath(path, ROOT) for path in sources()}
    assert {'setup.py', os.path.join('edob_hydraulics', 'core', 'plant.py'),
            os.path.join('docs', 'bench_target', 'edob_bench.c')} <= names


@pytest.mark.parametrize('path', sources(), ids=lambda path: os.path.relpath(path, ROOT))
def test_every_source_carries_the_copyright_and_license_notice(path):
    with open(path, encoding='utf-8') as stream:
        head = ''.join(stream.readline() for _ in range(HEAD_LINES))
    assert NOTICE in head and LICENSE in head, f'{os.path.relpath(path, ROOT)}: no notice'
