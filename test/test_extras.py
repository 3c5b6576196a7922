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
