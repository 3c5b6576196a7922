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
Code style of the package: ament_flake8 and ament_pep257, as in the ROS 2 templates.

They only read the sources, so the fast loop's coverage measurement pauses meanwhile (it
would triple their time for nothing).
"""

import os

from ament_flake8.main import main_with_errors
from ament_pep257.main import main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHECKED = ('edob_hydraulics', 'msg_adapters', 'test', 'tools', 'setup.py', 'launch')


def checked_paths():
    """Return the package's paths that exist (launch/ is optional)."""
    return [os.path.join(ROOT, name) for name in CHECKED
            if os.path.exists(os.path.join(ROOT, name))]


def test_flake8(coverage_paused):
    rc, errors = main_with_errors(argv=checked_paths())
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)


def test_pep257(coverage_paused):
    rc = main(argv=checked_paths())
    assert rc == 0, 'Found code style errors / warnings'
