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
The direct loop: the loop's nodes in one thread per sample, no topic hop (``--loop direct``).

As ros2_control's controller_manager runs read, update and write in one thread, the direct
loop runs a sample from measurement to valve command in the thread that received it (the
bridge's receive thread, or plant_sim's sample callback): the plant publishes the sample,
and DirectRouter hands the message to the observer and the controller at once, in the order
they subscribed; their estimates, sliding variable and command are handed on the same way,
so the command goes out before the thread returns to its socket. The nodes are the same
nodes, with their names, parameters (a ``ros2 param set`` takes effect at the next sample,
the snapshot swap), services and topics: only the delivery between them changes.

Every message still goes to its ROS topic, for the recorder, ``ros2 topic echo`` and the
rest, but off the critical path: ``send`` only queues it (Outbox, bounded), and the thread
that drives the loop flushes the queue once the sample's command is out. Should the queue
grow beyond its capacity, the oldest messages are dropped and counted, so the loop never
waits. With a ``publishing`` (edob_container's: ``nodes/direct_publisher.py``) the flush
does not publish either: it serializes the sample's messages and writes them in one
non-blocking write to a process of their own, which publishes them (``mirror.py``), so the
sample thread never calls the middleware, nor waits on its locks. ``summary`` is the line a
run reports at its end.

In direct mode a node subscribes in-process only: a message published from outside the
process on a loop topic (``ros2 topic pub`` of a valve command) does not reach the loop.
No rclpy here: publishers and callbacks are opaque objects.
"""

from __future__ import annotations

import collections
from typing import Any, Callable, Protocol

QUEUE_CAPACITY = 20_000   # messages, ~2.5 s of the loop's ~8 per sample at 1 kHz


class Publishing(Protocol):
    """What DirectRouter's ``publishing`` does (nodes.direct_publisher.PublishingProcess)."""

    dropped: int
    after_close: int
    broken: bool

    def publish(self, publisher: Any, message: Any) -> None:
        """Frame ``message`` of ``publisher`` into this sample's batch."""

    def end_batch(self) -> None:
        """Hand the sample's messages on."""

    def start(self, namespace: str = '/') -> None:
        """Start the publishing process."""

    def close(self) -> None:
        """Hand the last messages on and end the publishing process."""


class Outbox:
    """
    Messages waiting for their ROS publish: bounded, never blocking, dropping the oldest.

    Parameters
    ----------
    publish : callable
        ``publish(publisher, message)``: the ROS publish of one message.
    capacity : int
        Messages held at most; beyond, the oldest are dropped (``dropped``).

    """

    def __init__(self, publish: Callable[[Any, Any], object],
                 capacity: int = QUEUE_CAPACITY) -> None:
        if capacity < 1:
            raise ValueError('the outbox capacity must be at least 1')
        self.publish = publish
        self.capacity = capacity
        self.queued = 0
        self.dropped = 0
        self.published = 0
        self._messages: collections.deque[tuple[Any, Any]]
        self._messages = collections.deque()

    def put(self, publisher: Any, message: Any) -> None:
        """Queue ``message`` for ``publisher``; drop the oldest when full."""
        self.queued += 1
        if len(self._messages) >= self.capacity:
            self._messages.popleft()
            self.dropped += 1
        self._messages.append((publisher, message))

    def flush(self) -> int:
        """Publish every queued message, oldest first; return how many."""
        messages, count = self._messages, 0
        while messages:
            publisher, message = messages.popleft()
            self.publish(publisher, message)
            count += 1
        self.published += count
        return count

    def __len__(self) -> int:
        return len(self._messages)


class DirectRouter:
    """
    In-process delivery between the loop's nodes, with their ROS publishes deferred.

    Parameters
    ----------
    publish : callable
        ``publish(publisher, message)``: the ROS publish of one message (the Outbox's).
    capacity : int
        The Outbox's capacity.

    """

    def __init__(self, publish: Callable[[Any, Any], object], capacity: int = QUEUE_CAPACITY,
                 publishing: Publishing | None = None) -> None:
        self.publishing = publishing
        self.outbox = Outbox(publishing.publish if publishing else publish, capacity)
        self._consumers: collections.defaultdict[Any, list[Callable[[Any], object]]]
        self._topics: dict[int, str]
        self._consumers = collections.defaultdict(list)   # topic -> callbacks, in order
        self._topics = {}                                   # id(publisher) -> topic

    def publisher(self, topic: str, publisher: Any) -> Any:
        """Register ``publisher`` of ``topic``: what it sends is delivered in-process too."""
        self._topics[id(publisher)] = topic
        return publisher

    def subscribe(self, topic: str, callback: Callable[[Any], object]) -> None:
        """Deliver every message sent on ``topic`` to ``callback``, after earlier ones."""
        self._consumers[topic].append(callback)

    def consumers(self, publisher: Any) -> int:
        """Return how many in-process subscribers get what ``publisher`` sends."""
        return len(self._consumers.get(self._topics.get(id(publisher)), ()))

    def topics(self) -> list[str]:
        """Return the topics delivered in-process."""
        return sorted(self._consumers)

    def send(self, publisher: Any, message: Any) -> None:
        """Queue the ROS publish of ``message``, then hand it to the topic's consumers."""
        self.outbox.put(publisher, message)
        for callback in self._consumers.get(self._topics.get(id(publisher)), ()):
            callback(message)

    def flush(self) -> int:
        """Publish what the samples queued (the driving thread, once a command is out)."""
        count = self.outbox.flush()
        if self.publishing is not None:
            self.publishing.end_batch()
        return count

    def start(self, namespace: str = '/') -> None:
        """Start the publishing process, if there is one (before the first sample)."""
        if self.publishing is not None:
            self.publishing.start(namespace)

    def close(self) -> None:
        """Hand the last messages on and end the publishing process, if there is one."""
        if self.publishing is not None:
            self.publishing.close()

    @property
    def broken(self) -> bool:
        """Return True once the publishing process, if there is one, has gone."""
        return bool(self.publishing is not None and self.publishing.broken)

    @property
    def dropped(self) -> int:
        """Return the messages dropped: the queue's, and on the way to the publisher."""
        return self.outbox.dropped + (self.publishing.dropped if self.publishing else 0)

    def summary(self) -> str:
        """Return the line a run reports at its end (edob-run reads it)."""
        outbox = self.outbox
        text = (f'direct loop: {outbox.queued} messages queued for publishing, '
                f'{self.dropped} dropped (queue full, capacity {outbox.capacity}'
                + (', or the pipe to the publishing process full' if self.publishing else '')
                + f'), {len(outbox)} unpublished at the end')
        if self.publishing is not None and self.publishing.broken:
            text += '; the publishing process ended early'
        if self.publishing is not None and self.publishing.after_close:
            text += f'; {self.publishing.after_close} sent after the end, not published'
        return text
