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
The errors of bag reading: each message is one line that names the bag and the problem.

A message never holds the bag's contents (no YAML snippet, no message bytes), only its path,
a topic or key name and what is wrong with it.
"""

from edob_hydraulics.errors import EdobError


class BagError(EdobError):
    """A bag cannot be read or does not hold the topic contract; one line naming why."""


class CustomDataError(BagError):
    """A ``custom_data`` entry of the package (``edob_hydraulics.*``) has a bad value."""
