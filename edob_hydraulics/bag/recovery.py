"""
Recovering a recording whose recorder never closed it (killed, power cut): the reading side.

A bag is *unclosed* when it is a directory without metadata.yaml (rosbag2 and rosbags write
it last, when the bag closes), a bare ``.mcap`` file without the mcap footer, or a bare
``.db3`` with a hot rollback journal beside it. Such a bag is read as far as it is whole:

- **mcap**: a linear scan of the records from the start (header, schema, channel, chunk and
  message records; chunks are decompressed and checked with rosbags' own ``decompress``),
  as far as the last complete record. Every complete chunk is read; the incomplete tail (the
  record that was being written when the writer died, and anything after it) is dropped,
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

Each recovery has a :attr:`summary` (JSON-ready: what was read, what was dropped) and a
:attr:`note` of one line; :func:`edob_hydraulics.bag.read_bag` puts both into the Recording,
so the evaluation says that the bag was recovered and how much of its end is missing.
"""

import collections
import contextlib
import os
import shutil
import sqlite3
import struct
import tempfile

from edob_hydraulics.bag import mcap_chunks
from edob_hydraulics.bag.errors import BagError
from edob_hydraulics.bag.recording import read_sidecar, SIDECAR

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
UINT16 = struct.Struct('<H')
UINT32 = struct.Struct('<I')
UINT64 = struct.Struct('<Q')
NANOSECONDS = 1e9


class _Damaged(Exception):
    """A complete mcap record that does not parse; the message says which (one line)."""


# A connection of a recovered bag: channel id, topic and message type.
Channel = collections.namedtuple('Channel', ('id', 'topic', 'msgtype'))


def unclosed(path):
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


def _hot_journal(database):
    journal = database + JOURNAL_SUFFIX
    return os.path.isfile(journal) and os.path.getsize(journal) > 0


def _storage_file(path, sidecar):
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
def open_unclosed(path):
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

    storage = None

    def __init__(self, path, storage_file, sidecar):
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
        self.summary = {'storage': self.storage, 'storage_file': os.path.basename(storage_file),
                        'sidecar': sidecar is not None,
                        'flush_period_s': info.get('flush_period')}

    def _span(self):
        first, last = self.summary['first_receive_ns'], self.summary['last_receive_ns']
        return 0.0 if first is None else (last - first) / NANOSECONDS

    def _sidecar_text(self):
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

    def __init__(self, path, storage_file, sidecar):
        super().__init__(path, storage_file, sidecar)
        self.decompress = _decompressor()
        self._schemas, self._channels = {}, {}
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

    def _records(self, stream, size, start, end=None):
        """Yield ``(opcode, content offset, length)`` of each complete top-level record."""
        position = start
        end = size if end is None else end
        while position < end:
            if position + RECORD_HEAD.size > size:
                return
            stream.seek(position)
            opcode, length = RECORD_HEAD.unpack(stream.read(RECORD_HEAD.size))
            if position + RECORD_HEAD.size + length > size:
                return
            yield opcode, position + RECORD_HEAD.size, length
            position += RECORD_HEAD.size + length

    def _scan(self, stream):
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
        counts = {'chunks': 0, 'messages': 0, 'first': None, 'last': None}
        position, complete, first = len(MAGIC), False, True
        for opcode, offset, length in self._records(stream, size, len(MAGIC)):
            if first and opcode != OP_HEADER:
                raise BagError(f'{self.path}: incomplete bag: {name} is not an mcap file of '
                               'rosbag2 (no header record)')
            first = False
            position = offset + length
            if opcode in (OP_FOOTER, OP_DATA_END):
                complete = True
                break
            if opcode == OP_CHUNK:
                stream.seek(offset)
                self._scan_records(self._chunk_data(stream.read(length)), counts)
                counts['chunks'] += 1
            elif opcode in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE):
                stream.seek(offset)
                self._scan_record(opcode, stream.read(length), counts)
        if first:
            raise BagError(f'{self.path}: incomplete bag: {name} is cut off before its first '
                           'record')
        self._end = position
        tail_messages, tail_last = (0, None) if complete else \
            self._tail(stream, size, position)
        dropped = None
        if tail_last is not None and counts['last'] is not None:
            dropped = max(0.0, (tail_last - counts['last']) / NANOSECONDS)
        elif tail_messages == 0:
            dropped = 0.0
        self.summary.update({
            'complete': complete, 'chunks': counts['chunks'], 'messages': counts['messages'],
            'first_receive_ns': counts['first'], 'last_receive_ns': counts['last'],
            'dropped_bytes': 0 if complete else size - position,
            'dropped_messages': tail_messages, 'dropped_seconds': dropped})

    def _chunk_data(self, content):
        """Return the decompressed records of a complete chunk record, checked."""
        try:
            _, _, size, crc = CHUNK_HEAD.unpack_from(content, 0)
            (length,) = UINT32.unpack_from(content, CHUNK_HEAD.size)
            at = CHUNK_HEAD.size + UINT32.size
            compression = content[at:at + length].decode()
            at += length
            (records,) = UINT64.unpack_from(content, at)
            at += UINT64.size
        except (struct.error, UnicodeDecodeError):
            raise _Damaged('a chunk header does not parse') from None
        if at + records > len(content):
            raise _Damaged('a chunk holds more than its record')
        return self.decompress(content[at:at + records], compression, size, crc)

    def _scan_records(self, data, counts):
        position, end = 0, len(data)
        while position < end:
            try:
                opcode, length = RECORD_HEAD.unpack_from(data, position)
            except struct.error:
                raise _Damaged('a record in a chunk is cut short') from None
            start = position + RECORD_HEAD.size
            if start + length > end:
                raise _Damaged('records overrun their chunk')
            if opcode in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE):
                self._scan_record(opcode, data[start:start + length], counts)
            position = start + length

    def _scan_record(self, opcode, content, counts):
        try:
            if opcode == OP_MESSAGE:
                channel, _, log_time, _ = MESSAGE_HEAD.unpack_from(content, 0)
                if channel not in self._channels:
                    raise _Damaged(f'a message of channel {channel} before the channel')
                counts['messages'] += 1
                counts['first'] = log_time if counts['first'] is None else min(
                    counts['first'], log_time)
                counts['last'] = log_time if counts['last'] is None else max(
                    counts['last'], log_time)
            elif opcode == OP_SCHEMA:
                (key,) = UINT16.unpack_from(content, 0)
                name, _ = _string(content, UINT16.size)
                self._define(self._schemas, key, name, 'schema')
            else:
                key, schema = struct.unpack_from('<HH', content, 0)
                topic, _ = _string(content, 2 * UINT16.size)
                self._define(self._channels, key, (schema, topic), 'channel')
        except (struct.error, UnicodeDecodeError):
            raise _Damaged('a schema, channel or message record does not parse') from None

    def _define(self, table, key, value, what):
        if table.setdefault(key, value) != value:
            raise _Damaged(f'{what} {key} is defined twice, differently')

    def _tail(self, stream, size, position):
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

    def batches(self, wanted):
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

    def _batches(self, wanted):
        with open(self.storage_file, 'rb') as stream:
            size = stream.seek(0, os.SEEK_END)
            loose = {}
            for opcode, offset, length in self._records(stream, size, len(MAGIC), self._end):
                if opcode == OP_CHUNK:
                    stream.seek(offset)
                    data = self._chunk_data(stream.read(length))
                    lists = {cid: [] for cid in wanted}
                    mcap_chunks.split_chunk(data, {cid: found.append
                                                   for cid, found in lists.items()})
                    found = {cid: raws for cid, raws in lists.items() if raws}
                    if found:
                        yield found
                elif opcode == OP_MESSAGE:
                    stream.seek(offset)
                    content = stream.read(length)
                    (channel,) = UINT16.unpack_from(content, 0)
                    if channel in wanted:
                        loose.setdefault(channel, []).append(content[MESSAGE_HEAD.size:])
                        if len(loose[channel]) >= mcap_chunks.LOOSE_BATCH:
                            yield loose
                            loose = {}
            if loose:
                yield loose

    def _note(self):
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


def _message_heads(data, at):
    """Return ``(messages, last log time)`` of the message records from ``at`` that show."""
    messages, last = 0, None
    while at + RECORD_HEAD.size + MESSAGE_HEAD.size <= len(data):
        opcode, length = RECORD_HEAD.unpack_from(data, at)
        start = at + RECORD_HEAD.size
        if opcode == OP_MESSAGE and length >= MESSAGE_HEAD.size:
            _, _, log_time, _ = MESSAGE_HEAD.unpack_from(data, start)
            messages += 1
            last = log_time if last is None else max(last, log_time)
        at = start + length
    return messages, last


def _string(content, at):
    (length,) = UINT32.unpack_from(content, at)
    at += UINT32.size
    if at + length > len(content):
        raise struct.error('string beyond its record')
    return content[at:at + length].decode(), at + length


def _decompressor():
    """Return rosbags' ``decompress``, or a stand-in for uncompressed chunks when it changed."""
    try:
        mcap_chunks.check_module()
    except mcap_chunks.Mismatch:
        return _plain_chunk
    return mcap_chunks.storage_mcap.decompress


def _plain_chunk(data, compression, size, crc):
    """Return an uncompressed chunk's records (rosbags' ``decompress`` is not usable)."""
    del crc   # rosbags writes none; without its decompress only the size is checked
    if compression:
        raise _Damaged(f"a {compression} chunk, and rosbags' decompress is not usable")
    if len(data) != size:
        raise _Damaged('a chunk of another size than it says')
    return data


@contextlib.contextmanager
def _committed_database(path, database):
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

    def __init__(self, path, storage_file, sidecar, database, journal_bytes):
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
