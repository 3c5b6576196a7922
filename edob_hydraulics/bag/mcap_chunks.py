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
Reading the raw messages of an indexed mcap bag chunk by chunk, with a public fallback.

rosbags' own ``Reader.messages`` merges every chunk into receive-time order, one Python
object per message: a few microseconds a message, more than the whole budget of a 10-minute
1 kHz bag. The evaluation orders by sample stamp itself, so it only needs each topic's raw
messages, in file order. For an indexed mcap bag (what rosbag2 and rosbags write),
:func:`chunk_reader` reads the chunks that rosbags' index lists, decompresses and checks
them with rosbags' own ``decompress``, and scans their records; with file compression it
reads the files rosbags has decompressed. That is about 2.8 times faster than
``Reader.messages``, measured.

It reads rosbags' mcap reader internals (``storage_mcap``: the chunk index, ``decompress``,
``read_exact``), which rosbags does not promise to keep. So :func:`chunk_reader` checks up
front that every name and attribute it uses is there, with the signature it calls; when one
is not (a rosbags upgrade), it returns None and a note, and the caller reads through the
public ``Reader.messages``: slower, same result. A bag the scanner does not apply to
(sqlite3, an unindexed mcap, per-message compression) takes the public reader without a note.
``test_evaluation`` checks that the chunks hold exactly what ``Reader.messages`` yields, and
that the fallback gives the same evaluation.

Why not the ``mcap`` package (the format's own library, which the recovery uses): on a
480 000-message bag (60 s of every contract topic at 1 kHz, best of 3, a loaded 2-core
machine) its indexed reader (``make_reader(...).iter_messages(log_time_order=False)``)
yields 134 000 messages/s, this scanner 1 590 000 and rosbags' ``Reader.messages`` 363 000:
mcap makes an object of every message and reads its message indexes, so it would be slower
even than the public fallback. The scanner stays on rosbags' internals, behind the checks
above (``test_evaluation`` also pins the fallback to a changed rosbags).
"""

from __future__ import annotations

import importlib.metadata
import inspect
import struct
from typing import Any, Callable, Collection, Iterator, Mapping, Sequence

from edob_hydraulics.errors import EdobError
from rosbags.rosbag2 import ReaderError, storage_mcap

MCAP_MESSAGE_OPCODE = 0x05
MCAP_RECORD_HEAD = struct.Struct('<BQH')     # opcode, record length, channel id
MCAP_RECORD_HEAD_SIZE = 9                    # opcode and length
MCAP_MESSAGE_HEAD_SIZE = 22                  # channel, sequence, log time, publish time
MCAP_CHUNK_CRC_OFFSET = 9 + 24               # after opcode, length, start, end, size
MCAP_CHUNK_DATA_OFFSET = 9 + 40              # + crc, compression length, records length
UINT32 = struct.Struct('<I')
LOOSE_BATCH = 1 << 12                        # messages outside chunks yielded at a time

# What the scanner uses of rosbags' internals: module names and their parameters, the
# attributes of an open McapReader, and the fields of its chunk index entries.
MODULE_FUNCTIONS = {'decompress': ('data', 'compression', 'size', 'crc'),
                    'read_exact': ('bio', 'size')}
READER_ATTRIBUTES = ('chunks', 'bio', 'connections')
CHUNK_FIELDS = ('chunk_start_offset', 'compression', 'compressed_size', 'uncompressed_size',
                'channel_count')
MCAP_STORAGE = 'mcap'


class Mismatch(EdobError):
    """rosbags' internals are not what the scanner reads; the message says which."""


def check_module() -> type[Any]:
    """
    Return rosbags' McapReader class after checking the module functions the scanner uses.

    Raises
    ------
    Mismatch
        A name is missing, or a function has other parameters than the scanner passes.

    """
    reader_class = getattr(storage_mcap, 'McapReader', None)
    if not isinstance(reader_class, type):
        raise Mismatch('no storage_mcap.McapReader')
    for name, parameters in MODULE_FUNCTIONS.items():
        function = getattr(storage_mcap, name, None)
        if not callable(function):
            raise Mismatch(f'no storage_mcap.{name}')
        try:
            found = tuple(inspect.signature(function).parameters)
        except (TypeError, ValueError):
            raise Mismatch(f'storage_mcap.{name} has no signature') from None
        if found != parameters:
            raise Mismatch(f'storage_mcap.{name}({", ".join(found)}) instead of '
                           f'({", ".join(parameters)})')
    return reader_class


def _check_storage(storage: Any) -> None:
    missing = [name for name in READER_ATTRIBUTES if not hasattr(storage, name)]
    if missing:
        raise Mismatch(f'McapReader has no {", ".join(missing)}')
    if not isinstance(storage.chunks, list):
        raise Mismatch('McapReader.chunks is not a list')
    for chunk in storage.chunks[:1]:
        missing = [name for name in CHUNK_FIELDS if not hasattr(chunk, name)]
        if missing:
            raise Mismatch(f'mcap chunk index entries have no {", ".join(missing)}')


def _mcap_storages(reader: Any) -> list[tuple[Any, dict[int, int]]] | None:
    """
    Return ``[(mcap storage, {storage connection id: reader connection id})]``, or None.

    None: the scanner does not apply (per-message compression, an unindexed file).

    Raises
    ------
    Mismatch
        rosbags' internals are not what the scanner reads.

    """
    reader_class = check_module()
    storage = reader.storage
    if isinstance(storage, reader_class):
        _check_storage(storage)
        pairs = [(storage, {c.id: c.id for c in storage.connections})]
    else:
        storages = getattr(storage, 'storages', None)
        metadata: Any = getattr(storage, 'metadata', None)
        if not isinstance(storages, list) or not hasattr(metadata, 'compression_mode'):
            raise Mismatch('the bag directory reader has no storages or compression_mode')
        if metadata.compression_mode == 'message':
            return None
        pairs = []
        for item in storages:
            if not isinstance(item, reader_class):
                raise Mismatch(f'an mcap bag opened with {type(item).__name__}')
            _check_storage(item)
            mapping: dict[int, int] = {}
            for own in item.connections:
                for connection in reader.connections:
                    if (connection.topic == own.topic and connection.msgtype == own.msgtype
                            and connection.ext == own.ext):
                        mapping[own.id] = connection.id
                        break
            pairs.append((item, mapping))
    if not pairs or not all(item.chunks and item.bio for item, _ in pairs):
        return None
    return pairs


def chunk_reader(reader: Any, connection_ids: Collection[int],
                 storage: str) -> tuple[Iterator[dict[int, list[bytes]]] | None, str | None]:
    """
    Return the chunk scanner over an open bag, or None and why, when it cannot be used.

    Parameters
    ----------
    reader : rosbags.rosbag2.Reader
        An open reader.
    connection_ids : collection of int
        The reader connections wanted.
    storage : str
        The bag's storage identifier (``mcap``, ``sqlite3``).

    Returns
    -------
    tuple
        ``(chunks, note)``. ``chunks`` yields ``{connection id: [raw, ...]}`` per mcap chunk,
        or is None: read with ``Reader.messages``. ``note`` is None, or one line saying that
        rosbags' internals changed and the public reader is used.

    """
    if storage != MCAP_STORAGE:
        return None, None
    try:
        pairs = _mcap_storages(reader)
    except Mismatch as mismatch:
        try:
            version = importlib.metadata.version('rosbags')
        except importlib.metadata.PackageNotFoundError:
            version = 'unknown'
        return None, (f'mcap chunk scanner not used: the internals of rosbags {version} differ '
                      f"from what it reads ({mismatch}); read with rosbags' Reader.messages "
                      f'(slower, same result)')
    if pairs is None:
        return None, None
    return _chunk_messages(pairs, set(connection_ids)), None


def _chunk_messages(pairs: Sequence[tuple[Any, Mapping[int, int]]],
                    wanted: Collection[int]) -> Iterator[dict[int, list[bytes]]]:
    """
    Yield ``{reader connection id: [raw, ...]}`` of every chunk that holds a wanted one.

    Raises
    ------
    rosbags.rosbag2.ReaderError
        A chunk that does not decompress, fails its checksum, or whose records overrun it.

    """
    for storage, mapping in pairs:
        channels = {own: mapping[own] for own in mapping if mapping[own] in wanted}
        bio = storage.bio
        for chunk in storage.chunks:
            if not any(chunk.channel_count.get(own) for own in channels):
                continue
            bio.seek(chunk.chunk_start_offset + MCAP_CHUNK_CRC_OFFSET)
            (crc,) = UINT32.unpack(storage_mcap.read_exact(bio, UINT32.size))
            bio.seek(chunk.chunk_start_offset + MCAP_CHUNK_DATA_OFFSET + len(chunk.compression))
            data = storage_mcap.decompress(storage_mcap.read_exact(bio, chunk.compressed_size),
                                           chunk.compression, chunk.uncompressed_size, crc)
            lists: dict[int, list[bytes]] = {own: [] for own in channels}
            split_chunk(data, {own: found.append for own, found in lists.items()})
            yield {channels[own]: found for own, found in lists.items() if found}


def split_chunk(data: bytes, appenders: Mapping[int, Callable[[bytes], Any]]) -> None:
    """
    Pass the data of each message record in a decompressed chunk to its channel's appender.

    Parameters
    ----------
    data : bytes
        The chunk's records.
    appenders : dict
        ``{channel id: callable}``; messages of other channels are skipped.

    Raises
    ------
    rosbags.rosbag2.ReaderError
        A record is cut short, or the records overrun the chunk.

    """
    head = MCAP_RECORD_HEAD.unpack_from
    start_of_data = MCAP_RECORD_HEAD_SIZE + MCAP_MESSAGE_HEAD_SIZE
    position, end = 0, len(data)
    try:
        while position < end:
            opcode, length, channel = head(data, position)
            if opcode == MCAP_MESSAGE_OPCODE and channel in appenders:
                appenders[channel](data[position + start_of_data:
                                        position + MCAP_RECORD_HEAD_SIZE + length])
            position += MCAP_RECORD_HEAD_SIZE + length
    except struct.error:
        raise ReaderError('a chunk record is cut short') from None
    if position != end:
        raise ReaderError('chunk records overrun the chunk')
