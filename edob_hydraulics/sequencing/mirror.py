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
The direct loop's publishing process: its messages, serialized, down a pipe (``--loop direct``).

A ROS publish costs the sample thread the middleware's time and, worse, its locks: a
discovery thread of the middleware that holds a writer's lock while the host is busy stalls
the thread that drives the valve. So the direct loop does not publish. Per sample it
serializes its messages (CDR, a few microseconds each), frames them, and writes the frames
in one non-blocking write to a pipe; a process of its own (``nodes/direct_publisher.py``)
reads them and publishes each on its topic. The loop never waits for it: a write that does
not fit the pipe keeps what it could not write for the next sample, and beyond
``PENDING_LIMIT`` a sample's messages are dropped, and counted; a publishing process that has
ended breaks the pipe, and from then on every message is dropped and counted, and ``broken``
says so.

Frames: a header (kind, topic index, payload length), then the payload. A DECLARE frame
names a topic (JSON: topic, type, QoS) before its first DATA frame. No rclpy here: the
serializer and the publisher's description are the caller's.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import struct
import threading
from typing import Any, Callable

from edob_hydraulics.errors import EdobError

DECLARE = 1
DATA = 2
HEADER = struct.Struct('<BHI')          # kind, topic index, payload length
PIPE_SIZE = 1 << 20                     # [bytes] asked of the kernel (its default limit)
PENDING_LIMIT = 1 << 20                 # [bytes] held for a pipe that is full, at most
MAX_PAYLOAD = 1 << 24                   # [bytes] a frame longer than this is not one
F_SETPIPE_SZ = getattr(fcntl, 'F_SETPIPE_SZ', 1031)


class FrameError(EdobError, ValueError):
    """A frame that is not one (its kind or its length): the stream is not the loop's."""


def declare_frame(index: int, description: dict[str, Any]) -> bytes:
    """Return the DECLARE frame of topic ``index``: ``description`` is a JSON-able dict."""
    payload = json.dumps(description, sort_keys=True).encode()
    return HEADER.pack(DECLARE, index, len(payload)) + payload


def data_frame(index: int, payload: bytes) -> bytes:
    """Return the DATA frame of one serialized message of topic ``index``."""
    return HEADER.pack(DATA, index, len(payload)) + payload


class FrameReader:
    """Frames from a byte stream fed in pieces of any size (the publishing process's side)."""

    def __init__(self) -> None:
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[tuple[int, int, bytes]]:
        """Add ``data``; return the frames now complete, as (kind, index, payload)."""
        self._buffer += data
        frames: list[tuple[int, int, bytes]]
        frames, at = [], 0
        buffer = self._buffer
        while len(buffer) - at >= HEADER.size:
            kind, index, length = HEADER.unpack_from(buffer, at)
            if kind not in (DECLARE, DATA) or length > MAX_PAYLOAD:
                raise FrameError(f'frame of kind {kind} and length {length} at byte {at}')
            end = at + HEADER.size + length
            if end > len(buffer):
                break
            frames.append((kind, index, bytes(buffer[at + HEADER.size:end])))
            at = end
        del buffer[:at]
        return frames

    @property
    def pending(self) -> int:
        """Return the bytes of an incomplete frame held (0 at a clean end of stream)."""
        return len(self._buffer)


class PipeWriter:
    """
    Non-blocking writes to a pipe's write end, the stream kept whole, drops counted.

    Parameters
    ----------
    fd : int
        The pipe's write end; made non-blocking, its size raised to ``PIPE_SIZE`` if allowed.
    pending_limit : int
        [bytes] held while the pipe is full; a write beyond it is dropped (``dropped``).

    """

    def __init__(self, fd: int, pending_limit: int = PENDING_LIMIT) -> None:
        self.fd: int | None
        self.fd = fd
        self.pending_limit = pending_limit
        self.pending = bytearray()
        self.dropped = 0          # messages dropped (pipe full, or the reader gone)
        self.after_close = 0      # messages sent once the pipe was closed (the run's end)
        self.broken = False       # the reader has gone: nothing is written any more
        os.set_blocking(fd, False)
        try:
            fcntl.fcntl(fd, F_SETPIPE_SZ, PIPE_SIZE)
        except OSError:
            pass                  # the kernel's limit is lower: its default size stays

    def write(self, data: bytes, count: int = 1) -> bool:
        """Write ``data`` (``count`` messages) or hold it; return False if it was dropped."""
        if self.fd is None:
            self.after_close += count
            return False
        if self.broken:
            self.dropped += count
            return False
        if self.pending:
            self._write_pending()
        if self.pending:
            if len(self.pending) + len(data) > self.pending_limit:
                self.dropped += count
                return False
            self.pending += data
            return True
        try:
            written = os.write(self.fd, data)
        except BlockingIOError:
            written = 0
        except BrokenPipeError:
            self.broken = True
            self.dropped += count
            return False
        if written < len(data):
            self.pending += data[written:]
        return True

    def _write_pending(self) -> None:
        try:
            written = os.write(self.fd, self.pending)  # type: ignore[arg-type]  # open: write
        except BlockingIOError:
            return
        except BrokenPipeError:
            self.broken = True
            return
        del self.pending[:written]

    def finish(self) -> None:
        """Write what is held, blocking now (the end of the run); then close the pipe."""
        if self.fd is None:
            return
        if self.pending and not self.broken:
            os.set_blocking(self.fd, True)
            try:
                os.write(self.fd, self.pending)
                self.pending.clear()
            except OSError as error:
                if error.errno != errno.EPIPE:
                    raise
                self.broken = True
        os.close(self.fd)
        self.fd = None


class MirroredPublishing:
    """
    The Outbox's ``publish`` for the direct loop: serialize, frame, and write per sample.

    ``publish`` only frames; ``end_batch`` writes the sample's frames at once. Until
    ``attach`` gives the pipe, messages are dropped and counted (``dropped``).

    Parameters
    ----------
    serialize : callable
        ``serialize(message) -> bytes`` (CDR).
    describe : callable
        ``describe(publisher) -> dict``: its topic, type and QoS, JSON-able.

    """

    def __init__(self, serialize: Callable[[Any], bytes],
                 describe: Callable[[Any], dict[str, Any]]) -> None:
        self.serialize = serialize
        self.describe = describe
        self.writer: PipeWriter | None
        self.writer = None
        self.messages = 0          # framed
        self._indices: dict[int, int]
        self._batch: list[bytes]
        self._batch_declared: list[int]
        self._indices = {}         # id(publisher) -> topic index, once declared
        self._next_index = 0
        self._batch = []
        self._batch_declared = []  # publishers declared in this batch
        self._batch_messages = 0
        self._unattached_drops = 0
        self._lock = threading.Lock()   # the sample thread, and the end of the run's

    def attach(self, writer: PipeWriter) -> None:
        """Write to ``writer`` (a PipeWriter) from now on."""
        self.writer = writer

    def publish(self, publisher: Any, message: Any) -> None:
        """Frame ``message`` of ``publisher`` into this sample's batch."""
        with self._lock:
            self._frame(publisher, message)

    def _frame(self, publisher: Any, message: Any) -> None:
        index = self._indices.get(id(publisher))
        if index is None:
            index = self._indices[id(publisher)] = self._next_index
            self._next_index += 1
            self._batch_declared.append(id(publisher))
            self._batch.append(declare_frame(index, self.describe(publisher)))
        self._batch.append(data_frame(index, self.serialize(message)))
        self._batch_messages += 1
        self.messages += 1

    def end_batch(self) -> None:
        """Write the sample's frames in one write (none held back, none blocking)."""
        with self._lock:
            self._end_batch()

    def _end_batch(self) -> None:
        if not self._batch:
            return
        data, count = b''.join(self._batch), self._batch_messages
        declared = self._batch_declared
        self._batch, self._batch_declared, self._batch_messages = [], [], 0
        if self.writer is None:
            self._unattached_drops += count
            written = False
        else:
            written = self.writer.write(data, count)
        if not written:
            for key in declared:      # their declaration was lost with them: declared again
                del self._indices[key]

    @property
    def dropped(self) -> int:
        """Return the messages dropped: pipe full, publishing process gone, or no pipe yet."""
        return self._unattached_drops + (self.writer.dropped if self.writer else 0)

    @property
    def broken(self) -> bool:
        """Return True once the publishing process has gone (its end of the pipe closed)."""
        return bool(self.writer and self.writer.broken)

    def finish(self) -> None:
        """Write what is left and close the pipe (the publishing process then ends)."""
        with self._lock:
            self._end_batch()
            if self.writer is not None:
                self.writer.finish()

    @property
    def after_close(self) -> int:
        """Return the messages sent once the pipe was closed (not published, not dropped)."""
        return self.writer.after_close if self.writer else 0
