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
The direct loop's router and outbox (sequencing/direct.py), without ROS.

Delivery in-process in subscription order (nested: a consumer's own send is delivered
before the next consumer of the first message), every message queued for its publish, the
publish only at ``flush``, the bounded queue dropping the oldest and counting, and the end
line a run reports.
"""

import re

from edob_hydraulics.sequencing import direct
import pytest


class Publishes:

    def __init__(self):
        self.published = []

    def __call__(self, publisher, message):
        self.published.append((publisher, message))


def test_a_message_reaches_the_topics_consumers_in_order_and_is_published_at_flush():
    published = Publishes()
    router = direct.DirectRouter(published)
    seen = []
    measurement, command = object(), object()
    router.publisher('/measurement', measurement)
    router.publisher('/command', command)
    router.subscribe('/measurement', lambda message: seen.append(('observer', message)))
    router.subscribe('/measurement', lambda message: (
        seen.append(('controller', message)), router.send(command, 'u0')))
    router.subscribe('/command', lambda message: seen.append(('plant', message)))
    router.send(measurement, 'x0')
    assert seen == [('observer', 'x0'), ('controller', 'x0'), ('plant', 'u0')]
    assert published.published == []                      # nothing yet: off the path
    assert router.flush() == 2
    assert published.published == [(measurement, 'x0'), (command, 'u0')]
    assert router.consumers(measurement) == 2 and router.consumers(command) == 1
    assert router.topics() == ['/command', '/measurement']


def test_a_publisher_no_one_consumes_is_only_published():
    published = Publishes()
    router = direct.DirectRouter(published)
    reference = router.publisher('/reference', object())
    router.send(reference, 'r')
    assert router.consumers(reference) == 0
    router.flush()
    assert published.published == [(reference, 'r')]


def test_the_outbox_drops_the_oldest_beyond_its_capacity_and_counts():
    published = Publishes()
    outbox = direct.Outbox(published, capacity=3)
    for number in range(5):
        outbox.put('topic', number)
    assert (outbox.queued, outbox.dropped, len(outbox)) == (5, 2, 3)
    outbox.flush()
    assert [message for _, message in published.published] == [2, 3, 4]
    assert outbox.published == 3 and len(outbox) == 0


def test_the_outbox_needs_room_for_one():
    with pytest.raises(ValueError, match='capacity'):
        direct.Outbox(Publishes(), capacity=0)


def test_a_consumer_that_raises_raises_in_the_sending_thread():
    router = direct.DirectRouter(Publishes())
    publisher = router.publisher('/x', object())

    def broken(message):
        raise RuntimeError('law failed')
    router.subscribe('/x', broken)
    with pytest.raises(RuntimeError, match='law failed'):
        router.send(publisher, 'x')   # the node's worker thread ends it: valve safe first


def test_the_summary_line_is_the_one_edob_run_reads():
    router = direct.DirectRouter(Publishes(), capacity=2)
    publisher = router.publisher('/x', object())
    for number in range(3):
        router.send(publisher, number)
    line = router.summary()
    found = re.search(r'direct loop: (\d+) messages queued for publishing, (\d+) dropped', line)
    assert found and found.groups() == ('3', '1')
