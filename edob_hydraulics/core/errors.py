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
The errors of the core, in one module: each names the parameter, file or value at fault.

Both are ValueErrors, so a caller that does not care which kind of input was bad can catch
ValueError. A message never holds the contents of a file, only its name and what is wrong.
"""

from edob_hydraulics.errors import EdobError


class ParameterError(EdobError, ValueError):
    """A parameter file, name or value is invalid; the message names the culprit."""


class TrajectoryError(EdobError, ValueError):
    """A trajectory cannot be built; the message names the culprit."""
