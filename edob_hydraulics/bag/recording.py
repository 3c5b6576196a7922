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
Recording a bag that survives its recorder being killed: the writing side, and the sidecar.

rosbags' Writer keeps the open mcap chunk (up to 1 MiB of messages) in memory and writes the
mcap summary, the footer and metadata.yaml only when it closes; its sqlite3 storage commits
only then. A recorder killed with SIGKILL (or the machine's OOM killer) never closes, so
without more the whole recording is unreadable (mcap) or rolled back (sqlite3).

:class:`RecoverableWriter` wraps the Writer and bounds what is in flight:

- at least every ``flush_period`` (wall time) it ends what it has written so far: for mcap
  it closes the open chunk (the chunk record and its message indexes go to the file) and
  flushes the file's buffer; for sqlite3 it commits. What a SIGKILL loses is then what
  came in since the last flush: at most ``flush_period`` plus the caller's own delay;
- it writes, beside the bag's storage file, a small sidecar (:data:`SIDECAR`) with what
  metadata.yaml would have said and a recovery needs: storage, file, topics and types, and
  the custom_data run description (:mod:`edob_hydraulics.bag.run_info` owns its keys). It
  is written when the bag opens (again when a topic is added later), atomically, and removed
  when the bag is closed, so a complete bag is exactly what ``ros2 bag record`` writes.

The flush uses two things of rosbags' storage writers that rosbags does not promise to keep
(``McapWriter.close_chunk`` and its file ``bio``, ``Sqlite3Writer.conn``); :func:`flusher`
checks them when the bag opens and, when one is missing (a rosbags upgrade), says why in one
line, and the recording goes on as rosbags writes it (a SIGKILL then loses the open chunk, up
to 1 MiB, for mcap, and everything for sqlite3).

The reading side, which recovers such a bag, is :mod:`edob_hydraulics.bag.recovery`.
"""

from __future__ import annotations

import inspect
import os
import time
from typing import Any, Callable, Final, Mapping

from edob_hydraulics.bag.errors import BagError
from edob_hydraulics.core import config
from rosbags.rosbag2 import StoragePlugin, Writer
import yaml

BAG_VERSION: Final = 9          # the metadata version Jazzy's rosbag2 writes
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
SIDECAR = 'edob_recording.yaml'
SIDECAR_ROOT = 'edob_hydraulics_recording'
SIDECAR_FORMAT = 1
ROS_DISTRO = 'rosbags'          # what rosbags writes into metadata.yaml
SIDECAR_TOPIC_KEYS = ('name', 'type', 'serialization_format', 'type_description_hash')
MAX_YAML_SIZE = 1024 * 1024    # [bytes] of a bag's metadata.yaml or sidecar; real ones: kB


def load_bag_yaml(directory: str | os.PathLike[str], file_name: str) -> Any:
    """
    Return the YAML content of ``file_name`` in the bag ``directory`` (metadata, sidecar).

    Read as every YAML file of the package is (``config.read_yaml_file``): a regular file
    of at most MAX_YAML_SIZE bytes, refused by its size before a byte is read, without
    anchors or aliases.

    Raises
    ------
    BagError
        Unreadable, too large, not UTF-8 or not YAML: one line naming the file and where,
        never its content.

    """
    name = os.path.join(directory, file_name)
    try:
        return config.read_yaml_file(name, limit=MAX_YAML_SIZE)
    except config.YamlFileError as error:
        if error.limit is not None:
            raise BagError(f'{directory}: {file_name} is {error.reason}: refused unread '
                           '(real ones are a few kilobytes)') from None
        if not error.read:
            raise BagError(f'{directory}: cannot read {file_name}: {error.reason}') from None
        where = (f' (line {error.line}, column {error.column})' if error.line is not None
                 else '')
        if error.reason == config.NOT_UTF8:
            raise BagError(f'{directory}: corrupt bag: {file_name} is not UTF-8 text') \
                from None
        if error.reason == config.NOT_YAML:
            raise BagError(f'{directory}: corrupt bag: {file_name} is not valid YAML{where}') \
                from None
        raise BagError(f'{directory}: corrupt bag: {file_name}{where}: {error.reason}') \
            from None


def _takes_no_arguments(function: Callable[..., Any]) -> bool:
    try:
        return not inspect.signature(function).parameters
    except (TypeError, ValueError):
        return False


def flusher(storage: Any) -> tuple[Callable[[], bool] | None, str | None]:
    """
    Return ``(flush, None)`` for an open rosbags storage writer, or ``(None, why)``.

    ``flush()`` ends what has been written: for mcap it closes the open chunk when it holds a
    message and flushes the file's buffer to the operating system; for sqlite3 it commits.
    It returns True when it wrote something.
    """
    kind = type(storage).__name__
    if kind == 'McapWriter':
        close_chunk = getattr(storage, 'close_chunk', None)
        chunk = getattr(storage, 'chunk', None)
        bio = getattr(storage, 'bio', None)
        if not (callable(close_chunk) and _takes_no_arguments(close_chunk)):
            return None, 'McapWriter has no close_chunk()'
        if not isinstance(getattr(chunk, 'msgs', None), dict):
            return None, 'McapWriter.chunk has no msgs mapping'
        if not callable(getattr(bio, 'flush', None)):
            return None, 'McapWriter has no file to flush'

        def flush_mcap() -> bool:
            if not storage.chunk.msgs:
                return False
            storage.close_chunk()
            storage.bio.flush()
            return True
        return flush_mcap, None
    if kind == 'Sqlite3Writer':
        connection: Any = getattr(storage, 'conn', None)
        if not callable(getattr(connection, 'commit', None)):
            return None, 'Sqlite3Writer has no connection to commit'

        def flush_sqlite() -> bool:
            if not connection.in_transaction:
                return False
            connection.commit()
            return True
        return flush_sqlite, None
    return None, f'unknown storage writer {kind}'


class RecoverableWriter:
    """
    A rosbags Writer of a version-9 bag whose recording survives a SIGKILL of its writer.

    Parameters
    ----------
    path : str
        The bag directory to create.
    storage : str
        ``mcap`` or ``sqlite3``.
    custom_data : dict, optional
        ``{key: str}`` for metadata.yaml's custom_data (and the sidecar).
    flush_period : float
        [s] of ``clock`` between flushes at most (:meth:`tick`); 0 flushes at every tick.
    clock : callable
        Returns the time [s]; monotonic wall time by default.

    Attributes
    ----------
    flush_note : str or None
        None when the periodic flush works; else one line saying why it does not.
    flushes : int
        Flushes that wrote something.

    """

    def __init__(self, path: str | os.PathLike[str], storage: str,
                 custom_data: Mapping[str, Any] | None, flush_period: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.path = os.fspath(path)
        self.storage = storage
        self.custom_data = {str(key): str(value) for key, value in (custom_data or {}).items()}
        self.flush_period = float(flush_period)
        self.clock = clock
        # Any: its storage and connections are read below, rosbags' internals among them.
        self.writer: Any = Writer(self.path, version=BAG_VERSION,
                                  storage_plugin=STORAGES[storage])
        for key, value in self.custom_data.items():
            self.writer.set_custom_data(key, value)
        self.writer.open()
        self._flush, why = flusher(self.writer.storage)
        self.flush_note = None if why is None else (
            f'periodic flush not available ({why}); a SIGKILL loses '
            f'{"the open chunk (up to 1 MiB)" if storage == "mcap" else "the whole recording"}')
        self.storage_file = os.path.basename(os.fspath(self.writer.storage.path))
        self.flushes = 0
        self._started = False
        self._last_flush = self.clock()

    def add_connection(self, topic: str, msgtype: str, **kwargs: Any) -> Any:
        """Add a connection (rosbags' ``Writer.add_connection``); return it."""
        connection = self.writer.add_connection(topic, msgtype, **kwargs)
        if self._started:
            self._write_sidecar()
        return connection

    def start(self) -> None:
        """Write the sidecar and commit what is there (every connection added so far)."""
        self._started = True
        self._write_sidecar()
        self.flush()

    def write(self, connection: Any, timestamp: int, data: bytes | memoryview) -> None:
        """Write one message (rosbags' ``Writer.write``)."""
        self.writer.write(connection, timestamp, data)

    def tick(self) -> bool:
        """Flush when ``flush_period`` has passed since the last flush; return True if so."""
        if self.clock() - self._last_flush < self.flush_period:
            return False
        return self.flush()

    def flush(self) -> bool:
        """End what has been written (see :func:`flusher`); return True when it wrote."""
        self._last_flush = self.clock()
        if self._flush is None or not self._flush():
            return False
        self.flushes += 1
        return True

    def close(self) -> None:
        """Close the bag (metadata.yaml is written), then remove the sidecar."""
        self.writer.close()
        try:
            os.unlink(os.path.join(self.path, SIDECAR))
        except FileNotFoundError:
            pass

    def sidecar(self) -> dict[str, Any]:
        """Return the sidecar's content: what metadata.yaml will say, without the counts."""
        return {SIDECAR_ROOT: {
            'format': SIDECAR_FORMAT,
            'version': BAG_VERSION,
            'storage_identifier': self.storage,
            'relative_file_paths': [self.storage_file],
            'flush_period': self.flush_period if self._flush is not None else None,
            'topics': [{'name': connection.topic, 'type': connection.msgtype,
                        'serialization_format': connection.ext.serialization_format,
                        'type_description_hash': connection.digest}
                       for connection in self.writer.connections],
            'custom_data': dict(self.custom_data),
            'ros_distro': ROS_DISTRO,
        }}

    def _write_sidecar(self) -> None:
        name = os.path.join(self.path, SIDECAR)
        with open(name + '.tmp', 'w', encoding='utf-8') as stream:
            yaml.safe_dump(self.sidecar(), stream, sort_keys=False)
        os.replace(name + '.tmp', name)


def read_sidecar(directory: str | os.PathLike[str]) -> dict[str, Any] | None:
    """
    Return the sidecar of a bag directory, checked, or None when it has none.

    Returns
    -------
    dict or None
        ``storage_identifier``, ``relative_file_paths`` (list of str), ``topics`` (list of
        ``{name, type, ...}``), ``custom_data`` ``{str: str}``, ``version``, ``ros_distro``
        and ``flush_period`` (float or None).

    Raises
    ------
    BagError
        The sidecar is unreadable, not YAML, or not of the form :meth:`RecoverableWriter.sidecar`
        writes; the message names what is wrong, never the file's content.

    """
    if not os.path.isfile(os.path.join(directory, SIDECAR)):
        return None
    content = load_bag_yaml(directory, SIDECAR)
    info = content.get(SIDECAR_ROOT) if isinstance(content, dict) else None

    def refuse(what: str) -> BagError:
        return BagError(f'{directory}: corrupt bag: {SIDECAR} {what}')

    if not isinstance(info, dict):
        raise refuse(f'has no {SIDECAR_ROOT} mapping')
    if info.get('format') != SIDECAR_FORMAT:
        raise refuse(f'is not of format {SIDECAR_FORMAT}')
    if info.get('storage_identifier') not in STORAGES:
        raise refuse('names no known storage')
    paths = info.get('relative_file_paths')
    if not (isinstance(paths, list) and paths and all(isinstance(p, str) for p in paths)):
        raise refuse('has no list of storage files')
    topics = info.get('topics')
    if not (isinstance(topics, list) and all(
            isinstance(topic, dict) and all(isinstance(topic.get(key), str)
                                            for key in SIDECAR_TOPIC_KEYS)
            for topic in topics)):
        raise refuse('has no valid list of topics')
    custom = info.get('custom_data')
    if not isinstance(custom, dict):
        raise refuse('has no custom_data mapping')
    period = info.get('flush_period')
    if period is not None and (isinstance(period, bool) or not isinstance(period, (int, float))):
        raise refuse('has a flush_period that is not a number')
    return {'storage_identifier': info['storage_identifier'], 'relative_file_paths': paths,
            'topics': topics,
            'custom_data': {str(key): '' if value is None else str(value)
                            for key, value in custom.items()},
            'version': info.get('version'), 'ros_distro': info.get('ros_distro'),
            'flush_period': None if period is None else float(period)}
