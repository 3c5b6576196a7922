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
launch_pytest 3.4.3 (Jazzy) on pytest 8.4 and newer: one attribute it reads is gone.

launch_pytest reads ``fixture._pytestfixturefunction``, which pytest 8.4 replaced with
FixtureFunctionDefinition objects (ros2/launch#947). The suite pins pytest 8.3.5, where
nothing is needed; this keeps it working on a newer pytest a user may have.
"""


def install_launch_pytest_shim():
    """Give pytest >= 8.4's fixture objects the attribute launch_pytest reads."""
    try:
        from _pytest.fixtures import FixtureFunctionDefinition
    except ImportError:   # pytest < 8.4: the attribute is still there
        return
    if not hasattr(FixtureFunctionDefinition, '_pytestfixturefunction'):
        FixtureFunctionDefinition._pytestfixturefunction = property(
            lambda self: self._fixture_function_marker)
