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

"""realtime_priority: what is set, and one warning that says how to allow a refusal."""

from edob_hydraulics.nodes import scheduling
import pytest


def test_nothing_asked_changes_nothing(monkeypatch):
    monkeypatch.setattr(scheduling.os, 'sched_setscheduler', pytest.fail)
    assert scheduling.apply(0, [scheduling.CRITICAL]) is None


def test_a_refusal_says_how_to_allow_it(monkeypatch):
    def refuse(*arguments):
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(scheduling.os, 'sched_setscheduler', refuse)
    text, granted = scheduling.apply(20, [scheduling.CRITICAL])
    assert not granted
    assert 'refused (Operation not permitted)' in text
    assert 'rtprio' in text and '/etc/security/limits.conf' in text


def test_the_critical_path_gets_sched_fifo_the_middlewares_threads_one_below(monkeypatch):
    calls = []
    monkeypatch.setattr(scheduling, '_threads', lambda: [11, 12, 13])
    monkeypatch.setattr(scheduling.threading, 'get_native_id', lambda: 12)
    monkeypatch.setattr(scheduling.os, 'sched_setscheduler',
                        lambda tid, policy, parameters: calls.append(
                            (tid, policy, parameters.sched_priority)))
    assert scheduling.apply(20, [scheduling.CRITICAL]) == (
        'SCHED_FIFO priority 20 on the executor and the sample threads, 19 on every other '
        'thread', True)
    fifo = scheduling.os.SCHED_FIFO
    assert sorted(calls) == [(11, fifo, 19), (12, fifo, 20), (13, fifo, 19)]
    assert calls[-1] == (12, fifo, 20)       # the calling thread last: it starts the rest


def test_priority_one_keeps_every_thread_realtime(monkeypatch):
    calls = []
    monkeypatch.setattr(scheduling, '_threads', lambda: [11, 12])
    monkeypatch.setattr(scheduling.threading, 'get_native_id', lambda: 11)
    monkeypatch.setattr(scheduling.os, 'sched_setscheduler',
                        lambda tid, policy, parameters: calls.append(
                            (tid, parameters.sched_priority)))
    scheduling.apply(1, [scheduling.CRITICAL])
    assert sorted(calls) == [(11, 1), (12, 1)]


def test_the_others_only_get_a_lower_niceness(monkeypatch):
    calls = []
    monkeypatch.setattr(scheduling, '_threads', lambda: [7])
    monkeypatch.setattr(scheduling.os, 'setpriority',
                        lambda which, tid, value: calls.append((tid, value)))
    text, granted = scheduling.apply(20, [scheduling.BACKGROUND])
    assert granted and calls == [(7, scheduling.BACKGROUND_NICENESS)]
