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
How packets travel between the bridge and the rig: a small interface and its UDP transport.

The bridge (and the bench emulator) see only a Transport: ``open``, ``send`` of one packet,
``receive`` of one packet with a timeout, ``close`` (and ``drain``, the packets queued now,
which every transport has through ``receive``). What a packet holds is the protocol's
business (protocol.py); a CAN transport (python-can, one frame per channel group) or an
EtherCAT one (pysoem, process data) would implement the same four calls and leave the node
untouched. UDP uses the standard library's socket: one datagram per packet, no connection,
and a peer that goes silent costs nothing but the watchdogs' time.
"""

from __future__ import annotations

import abc
import errno
import math
import select
import socket
import time
from typing import Any, Optional, Tuple

from edob_hydraulics.errors import EdobError

Address = Tuple[str, int]   # (host, port)
Received = Optional[Tuple[bytes, Any]]   # (packet, sender), or None


class TransportError(EdobError, OSError):
    """The transport cannot be opened or used; the message says why in one line."""


class Transport(abc.ABC):
    """One packet stream to a peer."""

    @abc.abstractmethod
    def open(self) -> None:  # noqa: A003 - the interface's word, as in socket and file objects
        """Open the stream; raise TransportError if it cannot be."""

    @abc.abstractmethod
    def send(self, packet: bytes) -> None:
        """Send one packet (bytes); a peer that is not there is no error."""

    @abc.abstractmethod
    def receive(self, timeout: float | None) -> Received:
        """Return ``(packet, sender)`` of the next packet, or None after ``timeout`` [s]."""

    @abc.abstractmethod
    def close(self) -> None:
        """Close the stream; closing twice is harmless."""

    def drain(self, limit: int) -> list[tuple[bytes, Any]]:
        """Return the ``(packet, sender)`` pairs queued now, oldest first, at most ``limit``."""
        queued: list[tuple[bytes, Any]] = []
        while len(queued) < limit:
            got = self.receive(0.0)
            if got is None:
                break
            queued.append(got)
        return queued

    def __enter__(self) -> Transport:
        """Open on entry."""
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        """Close on exit."""
        self.close()


class UdpTransport(Transport):
    """
    UDP datagrams from ``local`` to ``remote`` (``(host, port)`` each).

    ``accept_from``: only datagrams from this address are returned (others are counted in
    ``foreign``); None takes them from ``remote``'s host, any port.
    """

    MAX_DATAGRAM = 2048   # [bytes] larger than any packet: a longer one is read truncated

    def __init__(self, local: Address, remote: Address,
                 accept_from: Address | None = None) -> None:
        self.local = local
        self.remote = remote
        self.accept_from = accept_from
        self.foreign = 0
        self._socket: socket.socket | None = None
        self._remote_host: str | None = None

    def open(self) -> None:  # noqa: A003 - the interface's word, as in socket and file objects
        """Bind the local address."""
        # No SO_REUSEADDR: on Linux it lets a second process bind the same UDP port and take
        # the datagrams silently; UDP has no TIME_WAIT that would need it.
        sock = None
        try:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind(self.local)
        except (OSError, OverflowError) as error:
            if sock is not None:
                sock.close()
            raise TransportError(f'cannot bind UDP {self.local[0]}:{self.local[1]} '
                                 f'({getattr(error, "strerror", None) or error})') from None
        try:
            # Resolved once: a name lookup per datagram would cost the loop its deadline.
            self._remote_host = socket.gethostbyname(self.remote[0]) if self.remote[0] else ''
        except OSError as error:
            sock.close()
            raise TransportError(f'cannot resolve {self.remote[0]} '
                                 f'({getattr(error, "strerror", None) or error})') from None
        self._socket = sock

    @property
    def address(self) -> Address:
        """Return the bound ``(host, port)`` (the port the system chose for port 0)."""
        return self._socket.getsockname() if self._socket is not None else self.local

    def send(self, packet: bytes) -> None:
        """Send one datagram to ``remote``."""
        try:
            self._socket.sendto(packet, self.remote)  # type: ignore[union-attr]  # opened
        except OSError as error:
            # Nobody listening (ICMP port unreachable) is the peer's absence, not our fault.
            if error.errno not in (errno.ECONNREFUSED, errno.EHOSTUNREACH, errno.ENETUNREACH):
                raise TransportError(f'cannot send to {self.remote[0]}:{self.remote[1]} '
                                     f'({error.strerror})') from None

    def receive(self, timeout: float | None) -> Received:
        """Return ``(datagram, sender)`` or None after ``timeout``; foreign ones are skipped."""
        sock: socket.socket = self._socket  # type: ignore[assignment]  # opened first
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            # The timeout bounds the whole call, however many foreign datagrams come.
            remaining = None if deadline is None else max(deadline - time.monotonic(), 0.0)
            if sock.fileno() < 0 or not _readable(sock, remaining):
                return None                               # closed meanwhile, or timed out
            try:
                data, sender = sock.recvfrom(self.MAX_DATAGRAM, socket.MSG_DONTWAIT)
            except BlockingIOError:
                continue
            except OSError as error:
                if error.errno == errno.ECONNREFUSED:   # an earlier send found no peer
                    continue
                if sock.fileno() < 0:
                    return None                           # closed meanwhile
                raise TransportError(f'cannot receive ({error.strerror})') from None
            if self._accepted(sender):
                return data, sender
            self.foreign += 1

    def _accepted(self, sender: Any) -> bool:
        if self.accept_from is not None:
            return sender == self.accept_from
        return sender[0] == self._remote_host or self._remote_host in ('0.0.0.0', '')

    def close(self) -> None:
        """Close the socket."""
        if self._socket is not None:
            self._socket.close()
            self._socket = None


def _readable(sock: socket.socket, timeout: float | None) -> bool:
    """
    Return whether ``sock`` has a datagram within ``timeout`` [s] (None: wait for one).

    select() waits to the microsecond; a socket timeout (and poll) only to the millisecond,
    rounded up, which would make a 1 kHz loop late by up to a whole sample.
    """
    try:
        ready, _, _ = select.select([sock], [], [], timeout)
        return bool(ready)
    except ValueError:   # a descriptor beyond FD_SETSIZE: poll, to the millisecond
        poller = select.poll()
        poller.register(sock, select.POLLIN)
        return bool(poller.poll(None if timeout is None else math.ceil(timeout * 1e3)))
