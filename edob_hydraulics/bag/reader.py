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
Reading a rosbag2 bag of the topic contract: its metadata and each topic's decoded samples.

Reads bags as Jazzy's ``ros2 bag record`` writes them (mcap or sqlite3, metadata version 4
to 9) and the package's own recorder bags, with ``rosbags`` only (no rclpy). Indexed mcap
bags are read chunk by chunk (:mod:`edob_hydraulics.bag.mcap_chunks`), anything else
through rosbags' public ``Reader.messages``; messages are decoded by
:mod:`edob_hydraulics.bag.decode`. A bag its recorder never closed (no metadata.yaml: killed)
is read as far as it is whole by :mod:`edob_hydraulics.bag.recovery`, and says so in its
notes and ``recovery``.

A bad file is refused with a BagError of one line: the errors rosbags, its sqlite (apsw),
zstd and lz4 and PyYAML raise for a file they cannot read are caught around the calls that
read the file, and only there. A decoder bug is not one of them, so it surfaces as what it
is instead of passing for a corrupt bag.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sqlite3
import struct
import sys
from typing import Any, cast, Collection, Iterable, Iterator, Mapping, Sequence, TypeGuard

from edob_hydraulics.bag import contract as topic_contract
from edob_hydraulics.bag import mcap_chunks, recovery as unclosed_bags
from edob_hydraulics.bag.decode import Decoded, LAYOUT_REASONS, TopicDecoder
from edob_hydraulics.bag.errors import BagError
from edob_hydraulics.bag.recording import load_bag_yaml
import msg_adapters
import numpy as np
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.serde import SerdeError
from rosbags.typesys import get_typestore, Stores

if sys.version_info >= (3, 14):  # rosbags' own choice of zstd module
    from compression.zstd import ZstdError
else:
    from backports.zstd import ZstdError
try:  # rosbags reads sqlite3 bags with apsw
    from apsw import Error as ApswError
except ImportError:
    ApswError = sqlite3.Error   # type: ignore[misc, assignment]   # the other module's

METADATA_FILE = 'metadata.yaml'
METADATA_ROOT = 'rosbag2_bagfile_information'
STORAGE_SUFFIXES = ('.mcap', '.db3')
BATCH = 1 << 16             # messages decoded at a time (bounded memory)
MESSAGE_LIMIT = 200         # characters of a reader's error message kept in the one line

# What reading a damaged file raises, by who raises it: rosbags (ReaderError; struct.error,
# OverflowError and UnicodeDecodeError from its mcap record parser on bad lengths and
# strings; MemoryError when a damaged length asks it to read more than memory holds), apsw
# and sqlite3 (a corrupt database), OSError (unreadable, vanished), zstd (ZstdError; EOFError
# for a cut-off zstd file) and lz4 (RuntimeError on a corrupt frame).
READ_ERRORS = (ReaderError, ApswError, sqlite3.Error, OSError, EOFError, ZstdError,
               RuntimeError, struct.error, OverflowError, UnicodeDecodeError, MemoryError)
# Opening also parses the mcap header, where rosbags' McapReader calls ord() on the byte
# after the magic: a TypeError for a file that ends there.
OPEN_ERRORS = READ_ERRORS + (TypeError,)
# What reading a bag's storage finds: ``(decoders, diagnostics, notes)``.
_Found = tuple[dict[str, TopicDecoder], dict[str, Any] | None, list[str]]


@dataclasses.dataclass(eq=False)
class Topic:
    """
    The decoded samples of one topic, sorted by stamp, duplicate stamps removed.

    Attributes
    ----------
    name : str
        The topic name.
    stamp_ns, sample : numpy.ndarray
        Sample stamp [ns] and counter (-1 for JointState, which has none) of each sample.
    values : numpy.ndarray
        ``(samples, len(fields))`` values, SI units.
    fields : tuple
        The names of the columns of ``values``: the message's fields.
    messages : int
        Messages on the topic.
    rejected, first_rejection : dict
        ``{reason: count}`` of the dropped messages, and the detail of the first of each.
    duplicates : int
        Messages dropped because an earlier one had the same stamp.

    """

    name: str
    stamp_ns: np.ndarray
    sample: np.ndarray
    values: np.ndarray
    fields: tuple[str, ...]
    messages: int
    rejected: dict[str, int]
    first_rejection: dict[str, str]
    duplicates: int

    def column(self, field: str) -> np.ndarray:
        """Return the values of ``field``."""
        return self.values[:, self.fields.index(field)]


@dataclasses.dataclass
class Recording:
    """
    What a bag holds, decoded.

    Attributes
    ----------
    path : str
        The bag.
    storage : str
        ``mcap`` or ``sqlite3``.
    metadata_version, ros_distro : object
        From metadata.yaml (None for a bare storage file).
    custom : dict
        The bag's custom_data ``{key: str}``.
    topics : dict
        ``{topic key: Topic}`` of every contract topic with a valid sample.
    contract : Contract
        The topic names the bag was read with.
    law : str or None
        The law (``cascade``, ``pi``, ...) whose layout the controller state has; None
        without a controller state or for a layout of no law of the controller table.
    diagnostics : dict or None
        ``{key: value}`` of the last realtime status on /diagnostics.
    notes : list
        What the reading noticed, one line each.
    recovery : dict or None
        None for a closed bag; for one its recorder never closed, what was recovered and
        what was dropped (``bag.recovery``'s summary, JSON-ready).

    """

    path: str
    storage: str
    metadata_version: object
    ros_distro: object
    custom: dict[str, str]
    topics: dict[str, Topic]
    contract: Any
    law: str | None
    diagnostics: dict[str, Any] | None
    notes: list[str]
    recovery: dict[str, Any] | None = None


def _one_line(error: BaseException) -> str:
    """Return the first line of a reader's message: later lines quote the file."""
    lines = str(error).strip().splitlines()
    text = ' '.join(lines[0].split()) if lines else ''
    return (text[:MESSAGE_LIMIT] or type(error).__name__).rstrip('.')


def _corrupt(path: str, error: BaseException) -> BagError:
    if isinstance(error, MemoryError):
        return BagError(f'{path}: truncated or corrupt bag: a record claims more bytes than '
                        'there is memory for')
    return BagError(f'{path}: truncated or corrupt bag: {_one_line(error)}')


def _check_path(path: str) -> None:
    """
    Raise BagError unless ``path`` looks like a bag rosbags can open, or one to recover.

    A directory without metadata.yaml but with a storage file is a bag its recorder never
    closed: :mod:`edob_hydraulics.bag.recovery` reads it (or says why it cannot).
    """
    if not os.path.exists(path):
        raise BagError(f'{path}: no such file or directory')
    if os.path.isdir(path):
        if not os.path.isfile(os.path.join(path, METADATA_FILE)):
            storage = [name for name in sorted(os.listdir(path))
                       if name.endswith(STORAGE_SUFFIXES)]
            if not storage:
                raise BagError(f'{path}: not a rosbag2 bag (no {METADATA_FILE})')
    elif not path.endswith(STORAGE_SUFFIXES):
        raise BagError(f'{path}: not a rosbag2 bag (a bag directory, or a '
                       f'{" or ".join(STORAGE_SUFFIXES)} file)')


def _bag_metadata(path: str) -> tuple[Any, Any]:
    """
    Return ``(version, storage)`` of a bag from metadata.yaml, checked.

    A bare storage file has no metadata: ``(None, storage of its suffix)``.
    """
    if not os.path.isdir(path):
        return None, 'mcap' if path.endswith('.mcap') else 'sqlite3'
    content = load_bag_yaml(path, METADATA_FILE)
    info = content.get(METADATA_ROOT) if isinstance(content, dict) else None
    if not isinstance(info, dict):
        raise BagError(f'{path}: corrupt bag: {METADATA_FILE} has no {METADATA_ROOT} mapping')
    custom = info.get('custom_data')
    if custom is not None and not isinstance(custom, dict):
        raise BagError(f'{path}: corrupt bag: custom_data in {METADATA_FILE} is not a mapping')
    problem = _metadata_problem(path, info)
    if problem:
        raise BagError(f'{path}: corrupt bag: {METADATA_FILE} {problem}')
    return info.get('version'), info.get('storage_identifier')


MAX_METADATA_VERSION = 9    # the newest rosbags reads (Jazzy writes 9)
METADATA_STORAGES = ('mcap', 'sqlite3')
COMPRESSION_MODES = ('', 'none', 'file', 'message')


def _is_integer(value: object) -> TypeGuard[int]:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_topic(entry: Any) -> bool:
    """Return whether ``entry`` of topics_with_message_count has what rosbags reads."""
    topic = entry.get('topic_metadata') if isinstance(entry, dict) else None
    return (isinstance(topic, dict) and _is_integer(entry.get('message_count'))
            and all(isinstance(topic.get(key), str)
                    for key in ('name', 'type', 'serialization_format'))
            and isinstance(topic.get('offered_qos_profiles', []), (str, list))
            and isinstance(topic.get('type_description_hash', ''), str))


def _metadata_problem(path: str, info: Mapping[str, Any]) -> str | None:
    """
    Return what is wrong with the ``rosbag2_bagfile_information`` of a bag, or None.

    Every field rosbags' Reader takes from it is checked here first: rosbags' own messages
    quote the values it refuses (a storage identifier, the files' names), and the file might
    be any file a user put there. So each problem is named by the field only.
    """
    version = info.get('version')
    if not (_is_integer(version) and 1 <= version <= MAX_METADATA_VERSION):
        return f'has no metadata version from 1 to {MAX_METADATA_VERSION}'
    if info.get('storage_identifier') not in METADATA_STORAGES:
        return f'names no storage this reader knows ({", ".join(METADATA_STORAGES)})'
    files = info.get('relative_file_paths')
    if not (isinstance(files, list) and files
            and all(isinstance(name, str) and name for name in files)):
        return 'has no list of storage files (relative_file_paths)'
    missing = sum(not os.path.isfile(os.path.join(path, os.path.basename(name)))
                  for name in files)
    if missing:
        return f'lists {len(files)} storage files, {missing} of them missing from the bag'
    topics = info.get('topics_with_message_count')
    if not (isinstance(topics, list) and all(_is_topic(entry) for entry in topics)):
        return 'has no valid list of topics (topics_with_message_count)'
    if any(entry['topic_metadata']['serialization_format'] != 'cdr' for entry in topics):
        return 'has a topic whose serialization format is not cdr'
    mode = info.get('compression_mode') or ''
    compression = info.get('compression_format') or ''
    if not (isinstance(mode, str) and isinstance(compression, str)
            and mode.lower() in COMPRESSION_MODES):
        return 'has no valid compression_mode and compression_format'
    if mode.lower() not in ('', 'none') and compression != 'zstd':
        return 'names a compression this reader does not read (zstd only)'
    duration, start = info.get('duration'), info.get('starting_time')
    if not (isinstance(duration, dict) and _is_integer(duration.get('nanoseconds'))
            and isinstance(start, dict) and _is_integer(start.get('nanoseconds_since_epoch'))
            and _is_integer(info.get('message_count'))):
        return 'has no valid duration, starting_time and message_count'
    return None


@contextlib.contextmanager
def _open_reader(path: str) -> Iterator[Any]:
    """Yield an open rosbags Reader; a file it cannot open is a BagError."""
    try:
        reader = Reader(path)
        reader.open()
    except OPEN_ERRORS as error:
        raise _corrupt(path, error) from None
    try:
        yield reader
    finally:
        with contextlib.suppress(*READ_ERRORS):
            reader.close()


def _guarded(path: str, iterator: Iterator[Any]) -> Iterator[Any]:
    """Yield from a reader's iterator; what it raises for a damaged file is a BagError."""
    while True:
        try:
            item = next(iterator)
        except StopIteration:
            return
        except READ_ERRORS as error:
            raise _corrupt(path, error) from None
        yield item


def read_bag(path: str | os.PathLike[str], contract: Any = None, typestore: Any = None,
             fast: bool = True) -> Recording:
    """
    Read and decode the contract's topics of one bag.

    Parameters
    ----------
    path : str or os.PathLike
        Bag directory (or a bare .mcap / .db3 file).
    contract : Contract, optional
        Topic, joint and valve names (anything with ``topics``, ``joint_name`` and
        ``valve_names``, such as evaluation's Options); the package's params file by default.
    typestore : rosbags.typesys.store.Typestore, optional
        Jazzy's by default.
    fast : bool
        False decodes every message through rosbags and msg_adapters, read with
        ``Reader.messages`` (slow; the reference for tests).

    Returns
    -------
    Recording
        The decoded bag.

    Raises
    ------
    BagError
        Not a bag, unreadable or corrupt, required topics missing, wrong message type or
        layout.

    """
    path = os.fspath(path)
    _check_path(path)
    contract = contract or topic_contract.default_contract()
    typestore = typestore or get_typestore(Stores.ROS2_JAZZY)
    if unclosed_bags.unclosed(path):
        version, storage, ros_distro, custom, found, recovered = _read_unclosed(
            path, contract, typestore, fast)
    else:
        version, storage = _bag_metadata(path)
        recovered = None
        with _open_reader(path) as reader:
            custom = _custom(reader)
            ros_distro = reader.ros_distro
            found = _read_storage(path, reader, storage, contract, typestore, fast)
    decoders, diagnostics, notes = found
    topics: dict[str, Topic] = {}
    empty: dict[str, str] = {}
    law = None
    for key, decoder in decoders.items():
        decoded = decoder.result()
        _check_rejections(path, contract.topics[key], decoded)
        if decoded.values.shape[0] == 0:
            empty[key] = _reasons_text(decoded.rejected)
            notes.append(f'{contract.topics[key]}: no valid sample ({empty[key]})')
            continue
        if key == 'valve_command':
            decoded, zeros = _without_watchdog_commands(decoded)
            if zeros:
                notes.append(f'{contract.topics[key]}: {zeros} watchdog zero commands '
                             f'(sample {msg_adapters.STALE_SAMPLE}: no state or estimates '
                             'in time) left out of the samples')
        topics[key] = _topic(contract.topics[key], decoded)
        if key == 'controller_state':
            layout = cast(msg_adapters.StampedLayout, decoder.layout)   # fixed by its labels
            law = msg_adapters.law_of_labels(layout.labels)
    _require(path, contract, topics, empty)
    return Recording(path=path, storage=storage, metadata_version=version,
                     ros_distro=ros_distro, custom=custom, topics=topics, contract=contract,
                     law=law, diagnostics=diagnostics, notes=notes, recovery=recovered)


def _custom(reader: Any) -> dict[str, str]:
    return {str(key): '' if value is None else str(value)
            for key, value in (reader.storage.metadata.custom or {}).items()}


def _read_storage(path: str, reader: Any, storage: str, contract: Any, typestore: Any,
                  fast: bool) -> _Found:
    """Return ``(decoders, diagnostics, notes)`` of an open rosbags reader."""
    connections = reader.connections
    selected, decoders, notes = _select(path, connections, contract, typestore, fast)
    chunks, note = mcap_chunks.chunk_reader(reader, selected, storage) if fast else (None, None)
    if note:
        notes.append(note)
    if chunks is None:
        chunks = _message_batches(reader, connections, selected)
    diagnostics = _read_messages(path, _guarded(path, chunks), selected, decoders, typestore,
                                 contract.topics)
    return decoders, diagnostics, notes


def _read_unclosed(path: str, contract: Any, typestore: Any,
                   fast: bool) -> tuple[Any, Any, Any, dict[str, str], _Found, Any]:
    """
    Read a bag its recorder never closed, as far as it is whole (``bag.recovery``).

    Returns ``(version, storage, ros_distro, custom, (decoders, diagnostics, notes),
    recovery summary)``; the recovery's note is the first of the notes.
    """
    with contextlib.ExitStack() as stack:
        try:  # the scan decompresses the complete chunks with rosbags
            # McapRecovery or SqliteRecovery, told apart by its storage below.
            recovered: Any = stack.enter_context(unclosed_bags.open_unclosed(path))
        except READ_ERRORS as error:
            raise _corrupt(path, error) from None
        if recovered.storage == 'sqlite3':
            reader = stack.enter_context(_open_reader(recovered.database))
            decoders, diagnostics, notes = _read_storage(path, reader, recovered.storage,
                                                         contract, typestore, fast)
        else:
            selected, decoders, notes = _select(path, recovered.connections, contract,
                                                typestore, fast)
            diagnostics = _read_messages(path, _guarded(path, recovered.batches(selected)),
                                         selected, decoders, typestore, contract.topics)
    notes.insert(0, recovered.note)
    return (recovered.version, recovered.storage, recovered.ros_distro, recovered.custom,
            (decoders, diagnostics, notes), recovered.summary)


def _select(path: str, connections: Iterable[Any], contract: Any, typestore: Any,
            fast: bool) -> tuple[dict[int, str], dict[str, TopicDecoder], list[str]]:
    """Return ``{connection id: topic key}`` to read, a decoder per present topic, notes."""
    by_topic: dict[str, list[Any]] = {}
    for connection in connections:
        by_topic.setdefault(connection.topic, []).append(connection)
    selected: dict[int, str] = {}
    decoders: dict[str, TopicDecoder] = {}
    notes: list[str] = []
    for key in topic_contract.TOPIC_KEYS:
        name = contract.topics[key]
        found = by_topic.get(name, [])
        if not found:
            continue
        expected = topic_contract.MSGTYPES[key]
        wrong = sorted({c.msgtype for c in found} - {expected})
        if wrong:
            raise BagError(f'{path}: topic {name} has type {wrong[0]}, expected {expected}')
        selected.update({connection.id: key for connection in found})
        decoders[key] = _decoder(key, contract, typestore, fast)
    _require(path, contract, decoders)
    diagnostics = by_topic.get(topic_contract.DIAGNOSTICS_TOPIC, [])
    if any(c.msgtype != topic_contract.DIAGNOSTICS_MSGTYPE for c in diagnostics):
        notes.append(f'{topic_contract.DIAGNOSTICS_TOPIC}: not '
                     f'{topic_contract.DIAGNOSTICS_MSGTYPE}, ignored')
    else:
        selected.update({connection.id: topic_contract.DIAGNOSTICS_TOPIC
                         for connection in diagnostics})
    return selected, decoders, notes


def _decoder(key: str, contract: Any, typestore: Any, fast: bool) -> TopicDecoder:
    if key == topic_contract.JOINT_STATES_KEY:
        return TopicDecoder('joint_state', typestore, joint_name=contract.joint_name, fast=fast)
    if key == 'valve_command':
        return TopicDecoder('valve_command', typestore, valve_names=contract.valve_names,
                            fast=fast)
    if key == 'controller_state':
        return TopicDecoder('controller_state', typestore, fast=fast)
    return TopicDecoder('stamped', typestore, layout=topic_contract.STAMPED_LAYOUTS[key],
                        fast=fast)


def _message_batches(reader: Any, connections: Iterable[Any],
                     selected: Collection[int]) -> Iterator[dict[int, list[bytes]]]:
    """Yield ``{connection id: [raw, ...]}`` of the selected connections, BATCH at a time."""
    wanted = [connection for connection in connections if connection.id in selected]
    batch: dict[int, list[bytes]] = {}
    count = 0
    for connection, _, raw in reader.messages(connections=wanted):
        batch.setdefault(connection.id, []).append(raw)
        count += 1
        if count >= BATCH:
            yield batch
            batch, count = {}, 0
    if batch:
        yield batch


def _read_messages(path: str, batches: Iterable[Mapping[int, Sequence[bytes]]],
                   selected: Mapping[int, str], decoders: dict[str, TopicDecoder], typestore: Any,
                   names: Mapping[str, str]) -> dict[str, Any] | None:
    """Feed every selected message to its decoder; return the last realtime status."""
    if not selected:
        return None
    buffers: dict[str, list[bytes]] = {key: [] for key in decoders}
    diagnostics: list[bytes] = []
    targets = {cid: diagnostics if key == topic_contract.DIAGNOSTICS_TOPIC else buffers[key]
               for cid, key in selected.items()}
    count = 0
    for found in batches:
        for cid, raws in found.items():
            targets[cid].extend(raws)
            count += len(raws)
        if count >= BATCH:
            _flush(path, names, buffers, decoders)
            count = 0
    _flush(path, names, buffers, decoders)
    return _last_realtime_status(diagnostics, typestore)


def _flush(path: str, names: Mapping[str, str], buffers: Mapping[str, list[bytes]],
           decoders: dict[str, TopicDecoder]) -> None:
    for key, raws in buffers.items():
        if raws:
            decoders[key].add(raws)
            raws.clear()
            _check_rejections(path, names[key], decoders[key])


def _check_rejections(path: str, name: str, decoded: Decoded | TopicDecoder) -> None:
    """Raise BagError when a topic holds messages of the wrong layout."""
    for reason in sorted(LAYOUT_REASONS & set(decoded.rejected)):
        raise BagError(f'{path}: topic {name}: messages of the wrong layout '
                       f'({decoded.first_rejection[reason]})')


def _reasons_text(rejected: Mapping[str, int]) -> str:
    return ', '.join(f'{count} {reason}' for reason, count in sorted(rejected.items())) \
        or 'no messages'


def _topic(name: str, decoded: Decoded) -> Topic:
    """Sort by stamp (stable: the first of duplicate stamps stays) and drop duplicates."""
    order = np.argsort(decoded.stamp_ns, kind='stable')
    stamp_ns = decoded.stamp_ns[order]
    keep = np.ones(stamp_ns.size, dtype=bool)
    keep[1:] = stamp_ns[1:] != stamp_ns[:-1]
    order = order[keep]
    return Topic(name=name, stamp_ns=decoded.stamp_ns[order], sample=decoded.sample[order],
                 values=decoded.values[order], fields=tuple(decoded.fields),
                 messages=decoded.messages, rejected=dict(decoded.rejected),
                 first_rejection=dict(decoded.first_rejection),
                 duplicates=int((~keep).sum()))


def _without_watchdog_commands(decoded: Decoded) -> tuple[Decoded, int]:
    """
    Return the decoded valve commands without the controller watchdog's zero commands.

    A realtime controller that could send no command for ``state_timeout_samples`` samples
    commands zero with sample ``msg_adapters.STALE_SAMPLE``: a safety action that belongs to
    no sample. In lockstep its stamp 0 is also sample 0's, so it must go before duplicate
    stamps are removed. Returns the filtered samples and how many such commands there were.
    """
    keep = decoded.sample != msg_adapters.STALE_SAMPLE
    zeros = int(np.count_nonzero(~keep))
    if zeros == 0:
        return decoded, 0
    return dataclasses.replace(decoded, order=decoded.order[keep],
                               stamp_ns=decoded.stamp_ns[keep], sample=decoded.sample[keep],
                               values=decoded.values[keep]), zeros


def _require(path: str, contract: Any, topics: Mapping[str, Any],
             empty: Mapping[str, str] | None = None) -> None:
    """
    Raise BagError naming every required topic without a usable sample.

    Required are a measurement in one of its forms (the measurement topic, or the older
    joint states and chamber pressures; the error names both), the reference and a valve
    command. ``topics`` holds the keys present (before reading) or decoded (after);
    ``empty`` maps the keys of topics recorded without a valid sample to the reasons.
    """
    empty = empty or {}

    def name(key: str) -> str:
        found = contract.topics[key]
        return f'{found} (no valid sample: {empty[key]})' if key in empty else found

    missing: list[str] = []
    if topic_contract.measurement_form(topics) is None:
        missing.append(topic_contract.measurement_requirement(name))
    missing += [name(key) for key in topic_contract.REQUIRED_KEYS if key not in topics]
    state = topics.get('controller_state')
    has_valve = 'valve_command' in topics or (
        state is not None and (not isinstance(state, Topic)
                               or topic_contract.VALVE_SIGNAL in state.fields))
    if not has_valve:
        missing.append(f'{name("valve_command")} or {name("controller_state")} '
                       f'({topic_contract.VALVE_SIGNAL})')
    if missing:
        what = 'required topics without a valid sample' if empty else 'missing required topics'
        raise BagError(f'{path}: {what}: {", ".join(missing)}')


def _last_realtime_status(raws: Iterable[bytes], typestore: Any) -> dict[str, Any] | None:
    """Return ``{key: value}`` of the last 'plant_sim: realtime' status, or None."""
    last = None
    for raw in raws:
        try:
            message = typestore.deserialize_cdr(raw, topic_contract.DIAGNOSTICS_MSGTYPE)
        except SerdeError:
            continue
        for status in message.status:
            if status.name == topic_contract.REALTIME_STATUS:
                last = {pair.key: pair.value for pair in status.values}
    if last is None:
        return None
    return {key: _number(value) for key, value in last.items()}


def _number(text: str) -> int | float | str:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text
