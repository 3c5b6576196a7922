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


def test_the_critical_path_gets_sched_fifo_on_every_thread(monkeypatch):
    calls = []
    monkeypatch.setattr(scheduling, '_threads', lambda: [11, 12])
    monkeypatch.setattr(scheduling.os, 'sched_setscheduler',
                        lambda tid, policy, parameters: calls.append(
                            (tid, policy, parameters.sched_priority)))
    assert scheduling.apply(20, [scheduling.CRITICAL]) == (
        'SCHED_FIFO priority 20 on every thread', True)
    assert calls == [(11, scheduling.os.SCHED_FIFO, 20), (12, scheduling.os.SCHED_FIFO, 20)]


def test_the_others_only_get_a_lower_niceness(monkeypatch):
    calls = []
    monkeypatch.setattr(scheduling, '_threads', lambda: [7])
    monkeypatch.setattr(scheduling.os, 'setpriority',
                        lambda which, tid, value: calls.append((tid, value)))
    text, granted = scheduling.apply(20, [scheduling.BACKGROUND])
    assert granted and calls == [(7, scheduling.BACKGROUND_NICENESS)]
