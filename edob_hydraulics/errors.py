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
The base of the package's errors, and the one error of a bad command line.

Every error the package raises on bad input or an unusable environment is an EdobError, so a
command line catches one class and prints its one-line message. Each keeps the built-in
class it had (ValueError, OSError, RuntimeError) as a second base, for callers that catch
those. A message never holds a file's contents, only its name and what is wrong.
"""


class EdobError(Exception):
    """An error of edob_hydraulics; its message is one line that names the culprit."""


class UsageError(EdobError):
    """A command line whose arguments are invalid together; exit code 2."""
