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
Writing contract bags with rosbags: a RunData as the topics of the topic contract.

The bags are what ``ros2 bag record`` writes (metadata version 9, mcap or sqlite3), so a
simulated run (``simulation.simulate``) or a synthetic one with known figures can be
evaluated exactly as a recording is. Each topic of the contract is written when the run has
every signal it carries (the names of :mod:`edob_hydraulics.bag.contract`): the measurement
topic (x1, x2, P1, P2, Ps; the supply pressure is the run's ``supply_pressure`` signal, or
the Ps of its RunInfo's pressure limits, constant, for a run without one) and the rod's
JointState beside it, the controller state in the layout of the law of
``run.info.controller``, the sliding variable for a controller that runs the observer. With
``older`` the measurement is written as bags of version 0.1 hold it: the JointState and the
chamber pressures, no measurement topic. The custom_data is that of
:func:`edob_hydraulics.bag.run_info.to_custom_data`.

Messages are the typestore's own classes serialised by ``typestore.serialize_cdr``; for big
bags (the benchmark) :func:`fast_raw` builds the same bytes with :mod:`msg_adapters.wire`'s
templates (the package's one CDR codec), which ``test_evaluation`` and ``test_one_codec``
check byte for byte against ``serialize_cdr`` (and rclpy's ``serialize_message``).
"""

from __future__ import annotations

import pathlib
import struct
from typing import (Any, Callable, cast, Collection, Final, Iterable, Iterator, Literal,
                    Mapping, Sequence, TYPE_CHECKING)

from edob_hydraulics.bag import contract as topic_contract
from edob_hydraulics.bag import run_info
from edob_hydraulics.core import laws
import msg_adapters
from msg_adapters import wire
import numpy as np
import numpy.typing as npt
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                QosReliability, QosTime)
from rosbags.rosbag2 import CompressionFormat, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

if TYPE_CHECKING:
    from edob_hydraulics.core.rundata import RunData

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = topic_contract.JOINT_STATE
ARRAY = topic_contract.FLOAT64_MULTI_ARRAY
DIAGNOSTICS = topic_contract.DIAGNOSTICS_MSGTYPE
STRING = 'std_msgs/msg/String'
CLOCK = 'rosgraph_msgs/msg/Clock'
BAG_VERSION: Final = 9   # what Jazzy's rosbag2 writes
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
CDR_LITTLE_ENDIAN_HEADER = wire.LITTLE_ENDIAN_HEADER
FLOAT64_SIZE = wire.FLOAT64_SIZE


# Messages built from the typestore's classes.

def _dimension(label: str, size: int = 1, stride: int = 1) -> Any:
    dimension = TYPESTORE.types['std_msgs/msg/MultiArrayDimension']
    return dimension(label=label, size=size, stride=stride)


def array_message(dims: Sequence[tuple[str, int, int]], data: npt.ArrayLike) -> Any:
    """Return a Float64MultiArray of ``dims`` ``[(label, size, stride)]`` and ``data``."""
    layout = TYPESTORE.types['std_msgs/msg/MultiArrayLayout'](
        dim=[_dimension(*dim) for dim in dims], data_offset=0)
    return TYPESTORE.types[ARRAY](layout=layout, data=np.asarray(data, dtype=np.float64))


def stamped_message(labels: Sequence[str], sample: int, stamp_ns: int,
                    values: Iterable[float]) -> Any:
    """Return a stamped Float64MultiArray as msg_adapters.encode_stamped builds it."""
    sec, nanosec = msg_adapters.split_ns(stamp_ns)
    return array_message([(label, 1, 1) for label in labels],
                         [float(sample), float(sec), float(nanosec)] + [float(v) for v in values])


def _valve_dims(valve_names: Sequence[str], sample: int,
                stamp_ns: int) -> list[tuple[str, int, int]]:
    sec, nanosec = msg_adapters.split_ns(stamp_ns)
    return [(','.join(valve_names), len(valve_names), len(valve_names)),
            (f'sample={int(sample)};stamp={sec}.{nanosec:09d}', 1, 1)]


def valve_message(sample: int, stamp_ns: int, commands: npt.ArrayLike,
                  valve_names: Sequence[str] = ('servo_valve',)) -> Any:
    """Return a valve command as msg_adapters.encode_valve_command builds it."""
    return array_message(_valve_dims(valve_names, sample, stamp_ns), commands)


def _time(stamp_ns: int) -> Any:
    sec, nanosec = msg_adapters.split_ns(stamp_ns)
    return TYPESTORE.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)


def joint_state_message(stamp_ns: int, position: npt.ArrayLike, velocity: npt.ArrayLike,
                        effort: npt.ArrayLike, names: Sequence[str] = ('rod',),
                        frame_id: str = '', stamp: tuple[int, int] | None = None) -> Any:
    """
    Return a JointState; scalar values are repeated for every name.

    ``stamp`` ``(sec, nanosec)`` sets the stamp as given, also one no sample has (tests).
    """
    time = _time(stamp_ns) if stamp is None else TYPESTORE.types['builtin_interfaces/msg/Time'](
        sec=stamp[0], nanosec=stamp[1])
    header = TYPESTORE.types['std_msgs/msg/Header'](stamp=time, frame_id=frame_id)

    def column(value: npt.ArrayLike) -> np.ndarray:
        return np.broadcast_to(np.asarray(value, dtype=np.float64), (len(names),)).copy()

    return TYPESTORE.types[JOINT_STATE](header=header, name=list(names),
                                        position=column(position), velocity=column(velocity),
                                        effort=column(effort))


def diagnostics_message(stamp_ns: int, values: Mapping[str, Any],
                        name: str = topic_contract.REALTIME_STATUS) -> Any:
    """Return a DiagnosticArray with one status ``name`` of ``values`` {key: value}."""
    types = TYPESTORE.types
    header = types['std_msgs/msg/Header'](stamp=_time(stamp_ns), frame_id='')
    status = types['diagnostic_msgs/msg/DiagnosticStatus'](
        level=0, name=name, message='', hardware_id='',
        values=[types['diagnostic_msgs/msg/KeyValue'](key=k, value=str(v))
                for k, v in values.items()])
    return types[DIAGNOSTICS](header=header, status=[status])


def serialize(message: Any) -> bytes:
    """Return the CDR bytes of a typestore message."""
    return bytes(TYPESTORE.serialize_cdr(message, message.__msgtype__))


def string_message(text: str) -> bytes:
    """Return the CDR bytes of a std_msgs/String."""
    return serialize(TYPESTORE.types[STRING](data=text))


def clock_message(stamp_ns: int) -> bytes:
    """Return the CDR bytes of a rosgraph_msgs/Clock."""
    return serialize(TYPESTORE.types[CLOCK](clock=_time(stamp_ns)))


# Fast raw messages from a template (the benchmark's millions of messages): the encoders of
# msg_adapters.wire, the package's one CDR codec, without its checks (a bag may hold values a
# node would refuse to publish).

_TEMPLATES: dict[Any, Any] = {}


def encode_array(dims: Sequence[tuple[str, int, int]], data: Sequence[float]) -> bytes:
    """Return the little-endian CDR of a Float64MultiArray (``msg_adapters.wire``'s)."""
    return wire.array_bytes(dims, data)


def _stamped_template(labels: tuple[str, ...]) -> tuple[bytes, Callable[..., bytes]]:
    if labels not in _TEMPLATES:
        _TEMPLATES[labels] = (wire.array_prefix(labels),
                              struct.Struct(f'<{len(labels)}d').pack)
    return _TEMPLATES[labels]


def _valve_wire(valve_names: tuple[str, ...]) -> Callable[..., bytes]:
    if ('valve', valve_names) not in _TEMPLATES:
        _TEMPLATES['valve', valve_names] = wire.ValveCommandWire(valve_names).pack
    return _TEMPLATES['valve', valve_names]


def _joint_wire(joint_name: str) -> Callable[..., bytes]:
    if ('joint', joint_name) not in _TEMPLATES:
        _TEMPLATES['joint', joint_name] = wire.JointStateWire((joint_name,)).pack
    return _TEMPLATES['joint', joint_name]


def fast_raw(kind: str, sample: int, stamp_ns: int, values: Sequence[float],
             labels: Sequence[str] | None = None, joint_name: str = 'rod',
             valve_names: Sequence[str] = ('servo_valve',)) -> bytes:
    """
    Return the CDR bytes of one message, patched into a serialised template.

    ``kind`` is ``'stamped'`` (with ``labels``), ``'valve'`` or ``'joint_state'``; the bytes
    are those of ``serialize_cdr`` (``test_one_codec``, ``test_evaluation``).
    """
    sec, nanosec = msg_adapters.split_ns(stamp_ns)
    if kind == 'joint_state':
        return _joint_wire(joint_name)(sec, nanosec, values[0:1], values[1:2], values[2:3])
    if kind == 'valve':
        return _valve_wire(tuple(valve_names))(values, sample, stamp_ns)
    prefix, pack = _stamped_template(tuple(cast('Sequence[str]', labels)))   # stamped: given
    return prefix + pack(sample, sec, nanosec, *values)


# A RunData as contract topics.

def state_layout(run: RunData) -> Any:
    """Return the controller-state layout of ``run.info.controller``'s law, or None."""
    entry = _entry(run)
    if entry is None:
        return None
    return msg_adapters.controller_state_layout(msg_adapters.law_name(entry.law))


def supply_pressure(run: RunData) -> np.ndarray | None:
    """
    Return the supply pressure Ps [Pa] of each sample of ``run``, for the measurement topic.

    The run's ``supply_pressure`` signal (a simulation has it), else the Ps of
    ``run.info.pressure_limits`` at every sample; None when the run knows neither.
    """
    if topic_contract.SUPPLY_PRESSURE in run:
        return np.asarray(run[topic_contract.SUPPLY_PRESSURE], dtype=np.float64)
    if run.info.pressure_limits is not None:
        return np.full(len(run.time), float(run.info.pressure_limits[1]))
    return None


def _entry(run: RunData) -> laws.Controller | None:
    """Return the controller table's entry of ``run.info.controller``, or None."""
    controller = run.info.controller
    return laws.CONTROLLERS.get(controller) if controller is not None else None


def _streams(run: RunData, older: bool = False) -> list[tuple[str, str, str, Any, np.ndarray]]:
    """Return ``[(key, msgtype, kind, labels, values (n, m))]`` of the topics ``run`` has."""
    entry = _entry(run)
    state = state_layout(run)
    wanted: list[tuple[str, str, str, Any, Any]] = [
        ('joint_states', JOINT_STATE, 'joint_state', None,
         topic_contract.topic_signals('joint_states')),
        ('valve_command', ARRAY, 'valve', None, (topic_contract.VALVE_SIGNAL,)),
        ('controller_state', ARRAY, 'stamped', state.labels if state else None,
         state.fields if state else None),
    ]
    # The measurement in one message, or (older) the pressures beside the JointState.
    unwritten = topic_contract.MEASUREMENT_KEY if older else 'chamber_pressures'
    for key, layout in topic_contract.STAMPED_LAYOUTS.items():
        if key == unwritten:
            continue
        if key == 'sliding_variable' and (entry is None or entry.observer is None):
            continue  # only a controller that runs the observer publishes it
        wanted.append((key, ARRAY, 'stamped', layout.labels, topic_contract.topic_signals(key)))
    columns: dict[str, np.ndarray] = {}   # signals the run may lack, from its info
    if not older:
        supply = supply_pressure(run)
        if supply is not None:
            columns[topic_contract.SUPPLY_PRESSURE] = supply
        elif all(name in run for name in topic_contract.topic_signals(
                topic_contract.MEASUREMENT_KEY) if name != topic_contract.SUPPLY_PRESSURE):
            raise ValueError('the run has no supply_pressure signal and its info no '
                             'pressure_limits, so the measurement topic cannot be written '
                             '(older=True writes the joint states and chamber pressures)')
    streams: list[tuple[str, str, str, Any, np.ndarray]] = []
    for key, msgtype, kind, labels, signals in wanted:
        if signals and all(name in run or name in columns for name in signals):
            values = np.column_stack([np.asarray(columns[name] if name in columns
                                                 else run[name], dtype=np.float64)
                                      for name in signals])
            streams.append((key, msgtype, kind, labels, values))
    order = {key: index for index, key in enumerate(topic_contract.TOPIC_KEYS)}
    return sorted(streams, key=lambda stream: order[stream[0]])


def run_messages(run: RunData, contract: topic_contract.Contract | None = None,
                 only: Collection[str] | None = None, fast: bool = False,
                 drop: Mapping[str, Any] | None = None,
                 diagnostics: Iterable[tuple[int, Mapping[str, Any]]] = (),
                 older: bool = False) -> Iterator[tuple[str, str, int, bytes]]:
    """
    Yield ``(topic, msgtype, stamp_ns, raw)`` of every sample of ``run``, sample-interleaved.

    Parameters
    ----------
    run : RunData
        A run with ``sample`` and ``stamp`` signals (a simulation has them). The measurement
        topic's supply pressure is :func:`supply_pressure`'s.
    contract : Contract, optional
        Topic, joint and valve names (one valve); the package's params file by default.
    only : collection of str, optional
        The topic keys to write (default: every topic the run has the signals of).
    fast : bool
        Build the bytes from templates (:func:`fast_raw`) instead of ``serialize_cdr``.
    drop : dict, optional
        ``{topic key: sample indices}`` left out of that topic.
    diagnostics : sequence, optional
        ``[(stamp_ns, {key: value})]`` realtime statuses on /diagnostics, after the samples.
    older : bool
        Write the contract of bags recorded before the measurement topic (package version
        0.1): the joint states and the chamber pressures, no measurement topic.

    Raises
    ------
    ValueError
        More than one valve, no sample or stamp signals, or (not ``older``) no supply
        pressure for the measurement topic.

    """
    contract = contract or topic_contract.default_contract()
    if len(contract.valve_names) != 1:
        raise ValueError('a RunData has one valve command; the contract names '
                         f'{len(contract.valve_names)} valves')
    if 'sample' not in run or 'stamp' not in run:
        raise ValueError('the run has no sample and stamp signals')
    drop = {key: set(np.atleast_1d(indices).tolist()) for key, indices in (drop or {}).items()}
    streams = [stream for stream in _streams(run, older) if only is None or stream[0] in only]
    samples = np.asarray(run['sample'], dtype=np.int64).tolist()
    stamps = np.asarray(run['stamp'], dtype=np.int64).tolist()
    rows = [values.tolist() for _, _, _, _, values in streams]
    for index, (sample, stamp_ns) in enumerate(zip(samples, stamps)):
        for (key, msgtype, kind, labels, _), values in zip(streams, rows):
            if index in drop.get(key, ()):
                continue
            row = values[index]
            if fast:
                raw = fast_raw(kind, sample, stamp_ns, row, labels, contract.joint_name,
                               contract.valve_names)
            elif kind == 'joint_state':
                raw = serialize(joint_state_message(  # type: ignore[misc]   # row: x, v, F
                    stamp_ns, *row, names=(contract.joint_name,)))
            elif kind == 'valve':
                raw = serialize(valve_message(sample, stamp_ns, row, contract.valve_names))
            else:
                raw = serialize(stamped_message(labels, sample, stamp_ns, row))
            yield contract.topics[key], msgtype, stamp_ns, raw
    for stamp_ns, values in diagnostics:
        yield (topic_contract.DIAGNOSTICS_TOPIC, DIAGNOSTICS, stamp_ns,
               serialize(diagnostics_message(stamp_ns, values)))


def write_bag(path: str | pathlib.Path, messages: Iterable[tuple[str, str, int, bytes]],
              storage: str = 'mcap', custom_data: Mapping[str, Any] | None = None,
              extra: Iterable[tuple[str, str]] = (), compression: Any = None,
              qos: Mapping[str, Any] | None = None) -> str | pathlib.Path:
    """
    Write ``messages`` ``(topic, msgtype, stamp_ns, raw)`` to a version-9 rosbag2 bag.

    Parameters
    ----------
    path : str
        The bag directory to create.
    messages : iterable
        ``(topic, msgtype, receive stamp [ns], raw CDR)``, in the order to write.
    storage : str
        ``mcap`` or ``sqlite3``.
    custom_data : dict, optional
        ``{key: value}`` (:func:`run_info.to_custom_data`).
    extra : sequence, optional
        ``(topic, msgtype)`` connections registered before the messages' topics, so the
        topic order differs from the contract's.
    compression : rosbags.rosbag2.CompressionMode, optional
        zstd compression by file, chunk (STORAGE) or message.
    qos : dict, optional
        ``{topic: [Qos]}`` offered QoS profiles stored in the metadata (:func:`qos_profile`).

    Returns
    -------
    str
        ``path``.

    """
    qos = qos or {}
    connections: dict[str, Any] = {}
    writer = Writer(path, version=BAG_VERSION, storage_plugin=STORAGES[storage])
    if compression is not None:
        writer.set_compression(compression, CompressionFormat.ZSTD)
    with writer:
        for key, value in (custom_data or {}).items():
            writer.set_custom_data(key, str(value))
        for topic, msgtype in extra:
            connections[topic] = writer.add_connection(topic, msgtype, typestore=TYPESTORE,
                                                       offered_qos_profiles=qos.get(topic, ()))
        for topic, msgtype, stamp_ns, raw in messages:
            if topic not in connections:
                connections[topic] = writer.add_connection(
                    topic, msgtype, typestore=TYPESTORE, offered_qos_profiles=qos.get(topic, ()))
            writer.write(connections[topic], stamp_ns, raw)
    return path


def write_run(path: str | pathlib.Path, run: RunData, storage: str = 'mcap',
              contract: topic_contract.Contract | None = None,
              custom_data: Mapping[str, Any] | Literal[True] | None = True, fast: bool = True,
              compression: Any = None,
              diagnostics: Iterable[tuple[int, Mapping[str, Any]]] = (),
              older: bool = False) -> str | pathlib.Path:
    """
    Write ``run`` (a RunData) as a contract bag, as the package's recorder would record it.

    ``custom_data`` True records ``run.info`` (:func:`run_info.to_custom_data`); a dict is
    written as given, None writes none (as ``ros2 bag record`` does). ``older`` writes the
    contract of version 0.1 (:func:`run_messages`). Returns ``path``.
    """
    if custom_data is True:
        custom_data = run_info.to_custom_data(run.info)
    return write_bag(path, run_messages(run, contract=contract, fast=fast,
                                        diagnostics=diagnostics, older=older),
                     storage=storage, custom_data=custom_data, compression=compression)


def qos_profile(reliable: bool = True, transient_local: bool = False, depth: int = 10) -> Any:
    """Return one offered QoS profile as rosbags stores it in the metadata."""
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               zero, zero, QosLiveliness.AUTOMATIC, zero, False)
