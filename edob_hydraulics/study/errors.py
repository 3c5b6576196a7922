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
The errors of a study, in one module.

Each message names the study file and the key at fault (``study.yaml: vary.grid.arc.k1:
...``), never the file's contents beyond the key and a short value.
"""

from edob_hydraulics.errors import EdobError


class StudyError(EdobError, ValueError):
    """A study file, or the plan it asks for, is invalid; the message names the key."""


class DirectoryError(EdobError, ValueError):
    """The output directory is not a sweep's own, of this study; the message names it, why."""


class SchedulerError(EdobError, RuntimeError):
    """The Dask scheduler of ``--scheduler`` cannot be reached; the message names it."""


class SchedulerLostError(EdobError, RuntimeError):
    """The Dask scheduler went away during a study; the rows written so far are kept."""
