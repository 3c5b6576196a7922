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
Recovering a recording whose recorder never closed it (killed, power cut): the reading side.

A bag is *unclosed* when it is a directory without metadata.yaml (rosbag2 and rosbags write
it last, when the bag closes), a bare ``.mcap`` file without the mcap footer, or a bare
``.db3`` with a hot rollback journal beside it. Such a bag is read as far as it is whole:

- **mcap**: a linear scan of the records from the start (header, schema, channel, chunk and
  message records, read by the ``mcap`` package's record readers; chunks are decompressed
  and checked with rosbags' own ``decompress``), as far as the last complete record. Every
  complete chunk is read; the incomplete tail (the record that was being written when the
  writer died, and anything after it) is dropped,
  and what it held is counted where the file still shows it (an uncompressed chunk cut
  short). A *complete* record that does not parse is damage, not a cut, and is refused: only
  a truncation is recovered. A bag without one complete message is refused;
- **sqlite3**: the database as it was last committed. With a hot journal beside it the
  database is copied (with the journal) to a temporary directory, where sqlite rolls the
  uncommitted transaction back, and the copy is read; the bag itself is never written to.

What metadata.yaml would have said and the storage file does not (the custom_data run
description, the bag version) comes from the recorder's sidecar
(:mod:`edob_hydraulics.bag.recording`), where there is one; topics and types come from the
storage file itself (mcap channel and schema records, the sqlite3 ``topics`` table).

What is the scan's own, and why (measured on a cut 480 000-message bag, 60 s of every
contract topic at 1 kHz, best of 5, on a loaded 2-core machine): the 9-byte record frame
(opcode, length), to know where the file was cut and whether a record is complete, which
mcap does not say; and the message heads inside chunks, unpacked in place. mcap's
``StreamReader`` (records up to the truncation point) scanned that bag at 196 000
messages/s, this scan at 1 080 000 (its own-opcode predecessor: 775 000): the reader parses
every message-index record and makes an object of every message, and the scan needs
neither. So the scan reads with mcap's record readers only the records it uses and skips
the others by their frames. Inside a chunk mcap's ``Message.read`` runs at 319 000
messages/s, unpacking the head in place at 3 160 000, so the heads are unpacked in place;
schema and channel records are mcap's. The incomplete tail is counted from its bytes
(:func:`_message_heads`): no reader reads a record cut short.

Each recovery has a :attr:`summary` (JSON-ready: what was read, what was dropped) and a
:attr:`note` of one line; :func:`edob_hydraulics.bag.read_bag` puts both into the Recording,
so the evaluation says that the bag was recovered and how much of its end is missing.
"""

from __future__ import annotations

import collections
import contextlib
import io
import os
import shutil
import sqlite3
import struct
import tempfile
from typing import Any, BinaryIO, Callable, cast, Collection, IO, Iterable, Iterator, Mapping

from edob_hydraulics.bag import mcap_chunks
from edob_hydraulics.bag.errors import BagError
from edob_hydraulics.bag.recording import read_sidecar, SIDECAR
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import (Channel as McapChannel, Chunk, DataEnd, Footer, Header, Message,
                          Schema)

METADATA_FILE = 'metadata.yaml'
MCAP_SUFFIX, SQLITE_SUFFIX = '.mcap', '.db3'
JOURNAL_SUFFIX = '-journal'
MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, \
    0x05, 0x06
OP_DATA_END = 0x0F
RECORD_HEAD = struct.Struct('<BQ')          # opcode, content length
CHUNK_HEAD = struct.Struct('<QQQI')         # start, end, uncompressed size, crc
MESSAGE_HEAD = struct.Struct('<HIQQ')       # channel, sequence, log time, publish time
UINT32 = struct.Struct('<I')
UINT64 = struct.Struct('<Q')
NANOSECONDS = 1e9
# The top-level records the scan reads, by mcap's readers (a message's takes its length).
MCAP_RECORDS: dict[int, Callable[..., Any]] = {
    OP_HEADER: Header.read, OP_SCHEMA: Schema.read, OP_CHANNEL: McapChannel.read,
    OP_MESSAGE: Message.read, OP_CHUNK: Chunk.read, OP_DATA_END: DataEnd.read,
    OP_FOOTER: Footer.read}
# What a record that mcap cannot read raises: its own errors, short fields, bad strings.
MCAP_READ_ERRORS = (McapError, struct.error, UnicodeDecodeError, ValueError)


class _Damaged(Exception):
    """A complete mcap record that does not parse; the message says which (one line)."""


# A connection of a recovered bag: channel id, topic and message type.
Channel = collections.namedtuple('Channel', ('id', 'topic', 'msgtype'))


def unclosed(path: str | os.PathLike[str]) -> bool:
    """Return True when the bag at ``path`` was never closed (see the module docstring)."""
    path = os.fspath(path)
    if os.path.isdir(path):
        return not os.path.isfile(os.path.join(path, METADATA_FILE))
    if path.endswith(MCAP_SUFFIX) and os.path.isfile(path):
        try:
            with open(path, 'rb') as stream:
                size = stream.seek(0, os.SEEK_END)
                if size < len(MAGIC):
                    return True
                stream.seek(size - len(MAGIC))
                return stream.read(len(MAGIC)) != MAGIC
        except OSError:
            return False   # the reader says why it cannot read it
    if path.endswith(SQLITE_SUFFIX):
        return _hot_journal(path)
    return False


def _hot_journal(database: str) -> bool:
    journal = database + JOURNAL_SUFFIX
    return os.path.isfile(journal) and os.path.getsize(journal) > 0


def _storage_file(path: str, sidecar: Mapping[str, Any] | None) -> str:
    """Return the storage file of an unclosed bag at ``path`` (a directory or a file)."""
    if not os.path.isdir(path):
        return path
    if sidecar is not None:
        named = os.path.join(path, os.path.basename(sidecar['relative_file_paths'][0]))
        if os.path.isfile(named):
            return named
    found = sorted(name for name in os.listdir(path)
                   if name.endswith((MCAP_SUFFIX, SQLITE_SUFFIX))
                   and os.path.isfile(os.path.join(path, name)))
    if not found:
        raise BagError(f'{path}: not a rosbag2 bag (no {METADATA_FILE})')
    if len(found) > 1:
        raise BagError(f'{path}: incomplete bag, no {METADATA_FILE} and {len(found)} storage '
                       'files: which belong to the recording is not known')
    return os.path.join(path, found[0])


@contextlib.contextmanager
def open_unclosed(path: str | os.PathLike[str]) -> Iterator[McapRecovery | SqliteRecovery]:
    """
    Yield the recovery of an unclosed bag: :class:`McapRecovery` or :class:`SqliteRecovery`.

    Raises
    ------
    BagError
        Nothing to recover: not an mcap or sqlite3 file, cut off before its first complete
        chunk (or commit), damaged where it is complete, or a corrupt sidecar.

    """
    path = os.fspath(path)
    directory = path if os.path.isdir(path) else os.path.dirname(os.path.abspath(path))
    sidecar = read_sidecar(directory)
    storage_file = _storage_file(path, sidecar)
    if storage_file.endswith(MCAP_SUFFIX):
        yield McapRecovery(path, storage_file, sidecar)
        return
    with _committed_database(path, storage_file) as (database, journal_bytes):
        yield SqliteRecovery(path, storage_file, sidecar, database, journal_bytes)


class _Recovery:
    """What both recoveries have: the bag, its storage file and the sidecar's metadata."""

    storage: str | None = None

    def __init__(self, path: str, storage_file: str, sidecar: Mapping[str, Any] | None) -> None:
        self.path = path
        self.storage_file = storage_file
        self.sidecar = sidecar
        info = sidecar or {}
        self.custom = dict(info.get('custom_data', {}))
        version = info.get('version')
        self.version = version if isinstance(version, int) and not isinstance(
            version, bool) else None
        distro = info.get('ros_distro')
        self.ros_distro = distro if isinstance(distro, str) else None
        self.summary: dict[str, Any] = {
            'storage': self.storage, 'storage_file': os.path.basename(storage_file),
            'sidecar': sidecar is not None, 'flush_period_s': info.get('flush_period')}

    def _span(self) -> float:
        first, last = self.summary['first_receive_ns'], self.summary['last_receive_ns']
        return 0.0 if first is None else (last - first) / NANOSECONDS

    def _sidecar_text(self) -> str:
        return '' if self.sidecar is not None else f'; no {SIDECAR}, so no custom_data'


class McapRecovery(_Recovery):
    """
    An unclosed mcap file, scanned: its channels, complete chunks and incomplete tail.

    Attributes
    ----------
    connections : list of Channel
        The channels of the complete records, by id.
    summary : dict
        JSON-ready: ``storage``, ``storage_file``, ``sidecar``, ``flush_period_s``,
        ``complete`` (the data section is whole: the scan reached its data-end record or the
        footer), ``chunks`` and ``messages`` read,
        ``first_receive_ns`` and ``last_receive_ns`` (log times), ``dropped_bytes``, and
        ``dropped_messages`` and ``dropped_seconds`` of the incomplete tail (None where the
        file cannot show them).
    note : str
        One line saying what was recovered and dropped.

    """

    storage = 'mcap'

    def __init__(self, path: str, storage_file: str, sidecar: Mapping[str, Any] | None) -> None:
        super().__init__(path, storage_file, sidecar)
        self.decompress = _decompressor()
        self._schemas: dict[int, str] = {}
        self._channels: dict[int, tuple[int, str]] = {}
        try:
            with open(storage_file, 'rb') as stream:
                self._scan(stream)
        except OSError as error:
            raise BagError(f'{path}: cannot read {self.summary["storage_file"]}: '
                           f'{error.strerror}') from None
        except _Damaged as damage:
            raise BagError(f'{path}: truncated or corrupt bag: {self.summary["storage_file"]} '
                           f'is damaged before its end ({damage}), not only cut short') \
                from None
        self.connections = [Channel(cid, topic, self._schemas.get(schema, ''))
                            for cid, (schema, topic) in sorted(self._channels.items())]
        if not self.summary['messages']:
            raise BagError(
                f'{path}: incomplete bag: {self.summary["storage_file"]} has no complete chunk '
                f'to recover (no {METADATA_FILE}; the recorder was killed before it wrote one)')
        self.note = self._note()

    # -- the scan ------------------------------------------------------------------------

    def _records(self, stream: BinaryIO, end: int) -> Iterator[tuple[Any, int]]:
        """
        Yield ``(record, finish)`` of each complete top-level record before ``end``.

        The records are mcap's (``MCAP_RECORDS``); the others (indexes, summary) are not
        read, their record None; ``finish`` is the offset after the record. The first
        record cut short is where the file was cut, and ends the scan.

        Raises
        ------
        _Damaged
            A complete record that mcap cannot read, or that it would read beyond its length.

        """
        for opcode, offset, length, complete in _frames(stream, end, len(MAGIC)):
            if not complete:
                return
            finish = offset + RECORD_HEAD.size + length
            if opcode not in MCAP_RECORDS:
                yield None, finish
                continue
            stream.seek(offset + RECORD_HEAD.size)
            yield _read_record(stream, finish, opcode, length), finish

    def _scan(self, stream: BinaryIO) -> None:
        """Read the channels and count the messages; find where the complete records end."""
        size = stream.seek(0, os.SEEK_END)
        stream.seek(0)
        head = stream.read(len(MAGIC))
        name = self.summary['storage_file']
        if not head:
            raise BagError(f'{self.path}: incomplete bag: {name} is empty')
        if head != MAGIC[:len(head)]:
            raise BagError(f'{self.path}: incomplete bag: {name} is not an mcap file')
        if len(head) < len(MAGIC):
            raise BagError(f'{self.path}: incomplete bag: {name} is cut off in its magic')
        first = next(_frames(stream, size, len(MAGIC)), None)
        if first is None or not first[3]:
            raise BagError(f'{self.path}: incomplete bag: {name} is cut off before its first '
                           'record')
        if first[0] != OP_HEADER:
            raise BagError(f'{self.path}: incomplete bag: {name} is not an mcap file of '
                           'rosbag2 (no header record)')
        counts: dict[str, Any] = {'chunks': 0, 'messages': 0, 'first': None, 'last': None}
        position, complete = len(MAGIC), False
        for record, position in self._records(stream, size):
            if isinstance(record, (Footer, DataEnd)):
                complete = True
                break
            if isinstance(record, Chunk):
                self._scan_records(self._chunk_data(record), counts)
                counts['chunks'] += 1
            else:
                self._scan_record(record, counts)
        self._end = position
        tail_messages, tail_last = (0, None) if complete else \
            self._tail(stream, size, position)
        dropped: float | None = None
        if tail_last is not None and counts['last'] is not None:
            dropped = max(0.0, (tail_last - counts['last']) / NANOSECONDS)
        elif tail_messages == 0:
            dropped = 0.0
        self.summary.update({
            'complete': complete, 'chunks': counts['chunks'], 'messages': counts['messages'],
            'first_receive_ns': counts['first'], 'last_receive_ns': counts['last'],
            'dropped_bytes': 0 if complete else size - position,
            'dropped_messages': tail_messages, 'dropped_seconds': dropped})

    def _chunk_data(self, chunk: Chunk) -> bytes:
        """Return the decompressed records of a complete mcap chunk record, checked."""
        return self.decompress(chunk.data, chunk.compression, chunk.uncompressed_size,
                               chunk.uncompressed_crc)

    def _scan_records(self, data: bytes, counts: dict[str, Any]) -> None:
        """Count the messages of a chunk's records; define its schemas and channels."""
        position, end = 0, len(data)
        while position < end:
            try:
                opcode, length = RECORD_HEAD.unpack_from(data, position)
            except struct.error:
                raise _Damaged('a record in a chunk is cut short') from None
            start = position + RECORD_HEAD.size
            if start + length > end:
                raise _Damaged('records overrun their chunk')
            if opcode == OP_MESSAGE:
                # The fast path: the head in place, not a mcap Message (module docstring).
                try:
                    channel, _, log_time, _ = MESSAGE_HEAD.unpack_from(data, start)
                except struct.error:
                    raise _Damaged('a schema, channel or message record does not parse') \
                        from None
                self._count(channel, log_time, counts)
            elif opcode in (OP_SCHEMA, OP_CHANNEL):
                record = _read_record(io.BytesIO(data[start:start + length]), length, opcode,
                                      length)
                self._scan_record(record, counts)
            position = start + length

    def _scan_record(self, record: Any, counts: dict[str, Any]) -> None:
        """Define a schema or channel, count a message (mcap records); skip the others."""
        if isinstance(record, Message):
            self._count(record.channel_id, record.log_time, counts)
        elif isinstance(record, Schema):
            self._define(self._schemas, record.id, record.name, 'schema')
        elif isinstance(record, McapChannel):
            self._define(self._channels, record.id, (record.schema_id, record.topic),
                         'channel')

    def _count(self, channel: int, log_time: int, counts: dict[str, Any]) -> None:
        if channel not in self._channels:
            raise _Damaged(f'a message of channel {channel} before the channel')
        counts['messages'] += 1
        counts['first'] = log_time if counts['first'] is None else min(counts['first'],
                                                                       log_time)
        counts['last'] = log_time if counts['last'] is None else max(counts['last'], log_time)

    def _define(self, table: dict[int, Any], key: int, value: Any, what: str) -> None:
        if table.setdefault(key, value) != value:
            raise _Damaged(f'{what} {key} is defined twice, differently')

    def _tail(self, stream: BinaryIO, size: int,
              position: int) -> tuple[int | None, int | None]:
        """
        Return ``(messages, last log time)`` the incomplete tail still shows.

        The tail is the record cut short at ``position`` (and nothing after it). Counted are
        the message records whose head (channel, log time) is in the file: the record
        itself, or those of a chunk cut short where it is uncompressed. ``messages`` is None
        for a compressed chunk cut short: its messages cannot be counted.
        """
        stream.seek(position)
        data = stream.read(size - position)
        if not data or data[0] not in (OP_MESSAGE, OP_CHUNK):
            return 0, None             # nothing, or an index or summary record
        if data[0] == OP_MESSAGE:      # a message outside chunks
            return _message_heads(data, 0)
        at = RECORD_HEAD.size + CHUNK_HEAD.size
        if at + UINT32.size > len(data):
            return 0, None             # cut in the chunk's header: no message shows
        (length,) = UINT32.unpack_from(data, at)
        at += UINT32.size
        if length:
            return None, None          # compressed
        at += UINT64.size
        return _message_heads(data, at) if at <= len(data) else (0, None)

    # -- reading ---------------------------------------------------------------------------

    def batches(self, wanted: Iterable[int]) -> Iterator[dict[int, list[bytes]]]:
        """
        Yield ``{channel id: [raw, ...]}`` of the wanted channels, chunk by chunk.

        Only the complete records the scan found are read again; a chunk yields nothing when
        it holds no wanted message.
        """
        try:
            yield from self._batches(set(wanted))
        except _Damaged as damage:
            name = self.summary['storage_file']
            raise BagError(f'{self.path}: truncated or corrupt bag: {name} is damaged before '
                           f'its end ({damage})') from None

    def _batches(self, wanted: Collection[int]) -> Iterator[dict[int, list[bytes]]]:
        with open(self.storage_file, 'rb') as stream:
            loose: dict[int, list[bytes]] = {}
            for record, _ in self._records(stream, self._end):
                if isinstance(record, Chunk):
                    data = self._chunk_data(record)
                    lists: dict[int, list[bytes]] = {cid: [] for cid in wanted}
                    mcap_chunks.split_chunk(data, {cid: found.append
                                                   for cid, found in lists.items()})
                    found = {cid: raws for cid, raws in lists.items() if raws}
                    if found:
                        yield found
                elif isinstance(record, Message) and record.channel_id in wanted:
                    loose.setdefault(record.channel_id, []).append(record.data)
                    if len(loose[record.channel_id]) >= mcap_chunks.LOOSE_BATCH:
                        yield loose
                        loose = {}
            if loose:
                yield loose

    def _note(self) -> str:
        found = self.summary
        name = found['storage_file']
        read = (f'{found["chunks"]} complete chunks read, {found["messages"]} messages over '
                f'{self._span():.3f} s of receive time')
        if found['complete']:
            return (f'recovered: {name} holds all its data but the bag has no {METADATA_FILE}: '
                    f'{read}{self._sidecar_text()}')
        head = (f'recovered: the recorder did not close this bag (no {METADATA_FILE}, {name} '
                f'cut short with no summary): {read}')
        if not found['dropped_bytes']:
            return f'{head}; the file ends with a complete record{self._sidecar_text()}'
        if found['dropped_messages'] is None:
            held = 'what it held cannot be counted from the file'
        else:
            held = (f'it held {found["dropped_messages"]} more messages, '
                    f'{found["dropped_seconds"] or 0.0:.3f} s more, as far as the file shows')
        return (f'{head}; the incomplete tail after the last complete chunk, '
                f'{found["dropped_bytes"]} bytes, dropped ({held}){self._sidecar_text()}')


class _Bounded:
    """
    A binary file read no further than ``end``: a length beyond it reads short, not huge.

    Attributes
    ----------
    overrun : bool
        A read asked for bytes beyond ``end``.

    """

    def __init__(self, stream: BinaryIO, end: int) -> None:
        self.stream = stream
        self.end = end
        self.overrun = False

    def read(self, size: int | None = -1) -> bytes:
        """Read at most ``size`` bytes (all, for a negative size) before ``end``."""
        left = max(0, self.end - self.stream.tell())
        if size is None or size < 0:
            size = left
        if size > left:
            self.overrun = True
        return self.stream.read(min(size, left))


def _frames(stream: BinaryIO, end: int, position: int) -> Iterator[tuple[Any, int, Any, bool]]:
    """
    Yield ``(opcode, offset, length, complete)`` of the record frames from ``position``.

    The last one yielded is the first that is not complete before ``end`` (its opcode and
    length None when even its frame is cut short), if there is one.
    """
    while position < end:
        stream.seek(position)
        head = stream.read(RECORD_HEAD.size) if position + RECORD_HEAD.size <= end else b''
        if len(head) < RECORD_HEAD.size:
            yield None, position, None, False
            return
        opcode, length = RECORD_HEAD.unpack(head)
        complete = position + RECORD_HEAD.size + length <= end
        yield opcode, position, length, complete
        if not complete:
            return
        position += RECORD_HEAD.size + length


def _read_record(stream: BinaryIO, finish: int, opcode: int, length: int) -> Any:
    """
    Return mcap's record of opcode ``opcode`` read from ``stream`` up to ``finish``.

    Raises
    ------
    _Damaged
        mcap cannot read it, or one of its lengths reaches beyond the record.

    """
    bounded = _Bounded(stream, finish)
    content = ReadDataStream(cast('IO[bytes]', bounded))   # it only reads
    try:
        record = (Message.read(content, length) if opcode == OP_MESSAGE
                  else MCAP_RECORDS[opcode](content))
    except MCAP_READ_ERRORS as error:
        raise _damage(opcode, None if bounded.overrun else error) from None
    if bounded.overrun:
        raise _damage(opcode)
    return record


def _damage(opcode: int, error: Exception | None = None) -> _Damaged:
    """Return the _Damaged of a complete record that mcap cannot read (``error``)."""
    if opcode != OP_CHUNK:
        return _Damaged('a schema, channel or message record does not parse')
    if error is None:
        return _Damaged('a chunk holds more than its record')
    return _Damaged('a chunk header does not parse')


def _message_heads(data: bytes, at: int) -> tuple[int, int | None]:
    """Return ``(messages, last log time)`` of the message records from ``at`` that show."""
    messages = 0
    last: int | None = None
    while at + RECORD_HEAD.size + MESSAGE_HEAD.size <= len(data):
        opcode, length = RECORD_HEAD.unpack_from(data, at)
        start = at + RECORD_HEAD.size
        if opcode == OP_MESSAGE and length >= MESSAGE_HEAD.size:
            _, _, log_time, _ = MESSAGE_HEAD.unpack_from(data, start)
            messages += 1
            last = log_time if last is None else max(last, log_time)
        at = start + length
    return messages, last


def _decompressor() -> Callable[[bytes, str, int, int], bytes]:
    """Return rosbags' ``decompress``, or a stand-in for uncompressed chunks when it changed."""
    try:
        mcap_chunks.check_module()
    except mcap_chunks.Mismatch:
        return _plain_chunk
    return mcap_chunks.storage_mcap.decompress


def _plain_chunk(data: bytes, compression: str, size: int, crc: int) -> bytes:
    """Return an uncompressed chunk's records (rosbags' ``decompress`` is not usable)."""
    del crc   # rosbags writes none; without its decompress only the size is checked
    if compression:
        raise _Damaged(f"a {compression} chunk, and rosbags' decompress is not usable")
    if len(data) != size:
        raise _Damaged('a chunk of another size than it says')
    return data


@contextlib.contextmanager
def _committed_database(path: str, database: str) -> Iterator[tuple[str, int]]:
    """Yield ``(database as last committed, hot journal bytes)``, rolled back in a copy."""
    name = os.path.basename(database)
    journal = database + JOURNAL_SUFFIX
    if not _hot_journal(database):
        yield database, 0
        return
    copy_directory = tempfile.mkdtemp(prefix='edob-recovery-')
    try:
        copy = os.path.join(copy_directory, name)
        try:
            shutil.copyfile(database, copy)
            shutil.copyfile(journal, copy + JOURNAL_SUFFIX)
        except OSError as error:
            raise BagError(f'{path}: cannot copy {name} to roll its journal back: '
                           f'{error.strerror}') from None
        journal_bytes = os.path.getsize(journal)
        try:
            connection = sqlite3.connect(copy)
            try:
                connection.execute('SELECT count(*) FROM sqlite_master').fetchone()
            finally:
                connection.close()
        except sqlite3.Error as error:
            raise BagError(f'{path}: truncated or corrupt bag: {name} cannot be rolled back '
                           f'({" ".join(str(error).split())})') from None
        yield copy, journal_bytes
    finally:
        shutil.rmtree(copy_directory, ignore_errors=True)


class SqliteRecovery(_Recovery):
    """
    An unclosed sqlite3 database, as last committed; rosbags reads :attr:`database`.

    Attributes
    ----------
    database : str
        The database to read: the bag's own, or a rolled-back copy.
    summary : dict
        JSON-ready: ``storage``, ``storage_file``, ``sidecar``, ``flush_period_s``,
        ``messages``, ``first_receive_ns``, ``last_receive_ns``, ``rolled_back_journal_bytes``.
    note : str
        One line saying what was recovered.

    """

    storage = 'sqlite3'

    def __init__(self, path: str, storage_file: str, sidecar: Mapping[str, Any] | None,
                 database: str, journal_bytes: int) -> None:
        super().__init__(path, storage_file, sidecar)
        self.database = database
        name = self.summary['storage_file']
        try:
            connection = sqlite3.connect(f'file:{database}?mode=ro', uri=True)
            try:
                count, first, last = connection.execute(
                    'SELECT count(*), min(timestamp), max(timestamp) FROM messages').fetchone()
            finally:
                connection.close()
        except sqlite3.Error as error:
            raise BagError(f'{path}: truncated or corrupt bag: {name}: '
                           f'{" ".join(str(error).split())}') from None
        if not count:
            raise BagError(f'{path}: incomplete bag: {name} holds no committed message (no '
                           f'{METADATA_FILE}; the recorder was killed before its first commit)')
        self.summary.update({'messages': count, 'first_receive_ns': first,
                             'last_receive_ns': last,
                             'rolled_back_journal_bytes': journal_bytes})
        rolled = (f'; its uncommitted rest rolled back (a journal of {journal_bytes} bytes, '
                  'in a copy)' if journal_bytes else '')
        self.note = (f'recovered: the recorder did not close this bag (no {METADATA_FILE}): '
                     f'{name} read as last committed, {count} messages over '
                     f'{self._span():.3f} s of receive time{rolled}{self._sidecar_text()}')
