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

"""The optional features' dependencies: without them, one line that says how to install them."""

import builtins

from edob_hydraulics.study import engine
from edob_hydraulics.study.errors import SchedulerError
import pytest


def test_a_scheduler_without_dask_says_to_install_the_cluster_extra(monkeypatch):
    real_import = builtins.__import__

    def no_distributed(name, *arguments, **keywords):
        if name.split('.')[0] in ('distributed', 'dask'):
            raise ImportError(f'No module named {name!r}')
        return real_import(name, *arguments, **keywords)

    monkeypatch.setattr(builtins, '__import__', no_distributed)
    with pytest.raises(SchedulerError, match=r'pip install \.\[cluster\]') as raised:
        engine._dask_connect('tcp://127.0.0.1:1')
    assert '\n' not in str(raised.value)
