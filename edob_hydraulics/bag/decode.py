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
Vectorised decoding of the topic contract's messages from raw CDR, as rosbags stores them.

Decoding every message through ``rosbags``' ``deserialize_cdr`` and then through
:mod:`msg_adapters` costs several microseconds a message, too slow for a 10-minute 1 kHz bag
(measured: the template path is about 35 times faster). The messages of one topic differ
only in their values, though: every byte that describes the layout (labels, names, sequence
lengths) repeats from message to message. A *template* is one message that rosbags
deserialises and msg_adapters accepts; every other message of the same length whose layout
bytes equal the template's is decoded by slicing its value bytes out with numpy, many
messages at a time. Any message that fits no template, or whose values the vectorised
checks do not accept, goes the slow way, through rosbags and msg_adapters. So the fast path
never decides anything on its own: it only repeats, for byte-identical layouts, what the
reference decoders decided for the template. ``test_evaluation`` checks the two paths
against each other on every message type.

Only little-endian CDR (what every ROS 2 middleware writes on x86 and ARM) takes the fast
path; anything else is still decoded, slowly. A template's layout is walked with
:class:`msg_adapters.wire.CdrCursor`, the package's one CDR decoder of fields.
"""

from __future__ import annotations

import collections
import dataclasses
from typing import Any, cast, Iterable, Sequence

from edob_hydraulics.bag.contract import FLOAT64_MULTI_ARRAY, JOINT_STATE
from msg_adapters import (decode_joint_state, decode_stamped, decode_valve_command,
                          MessageError, NANOSECONDS, STAMP_FIELDS, StampedLayout, wire)
import numpy as np
import numpy.typing as npt
from rosbags.serde import SerdeError

JOINT_STATE_FIELDS = ('position', 'velocity', 'effort')

# Reasons that say the topic does not hold what the contract says (the bag is unusable);
# the other reasons of msg_adapters (non_finite, bad_stamp) and no_stamp drop one sample.
LAYOUT_REASONS = frozenset(('wrong_layout', 'wrong_length', 'wrong_joint', 'unknown_layout',
                            'undecodable', 'layout_changed'))
NO_STAMP = 'no_stamp'

CDR_HEADER_SIZE = wire.HEADER_SIZE
CDR_LITTLE_ENDIAN = 1
FLOAT64_SIZE = wire.FLOAT64_SIZE
STAMP_SIZE = 8          # builtin_interfaces/Time: int32 sec, uint32 nanosec
MAX_TEMPLATES = 16      # per topic; a topic with more distinct layouts decodes slowly
INT64_LIMIT = 2 ** 63
FAST_HEAD_LIMIT = 2.0 ** 62  # larger stamp fields take the slow path (int64 range checks)

# The valve command's sample label in the form msg_adapters writes it, ASCII digits only:
# ``sample=<1..18 digits>;stamp=<1..10 digits>.<9 digits>``. Anything else goes to
# msg_adapters' own parser.
_SAMPLE_PREFIX = np.frombuffer(b'sample=', dtype=np.uint8)
_STAMP_PREFIX = np.frombuffer(b';stamp=', dtype=np.uint8)
_SEMICOLON, _POINT, _ZERO, _NINE = b';.09'
_NANOSECOND_DIGITS = 9
_MAX_SAMPLE_DIGITS = 18
_MAX_SECOND_DIGITS = 10
_MAX_SECONDS = (INT64_LIMIT - NANOSECONDS) // NANOSECONDS


def _valve_samples(labels: np.ndarray) -> tuple[np.ndarray, Any, Any]:
    """
    Parse equal-length valve sample labels at once.

    Parameters
    ----------
    labels : numpy.ndarray
        ``(n, width)`` uint8, one label per row.

    Returns
    -------
    tuple of numpy.ndarray
        ``(ok, sample, stamp_ns)``: rows in the canonical form, and their values.

    """
    count, width = labels.shape
    rows = np.arange(count)[:, None]
    prefix, stamp_prefix = len(_SAMPLE_PREFIX), len(_STAMP_PREFIX)
    point = width - _NANOSECOND_DIGITS - 1
    if point <= prefix + stamp_prefix:
        return np.zeros(count, dtype=bool), None, None
    semicolon = np.argmax(labels == _SEMICOLON, axis=1)
    sample_digits = semicolon - prefix
    second_digits = point - semicolon - stamp_prefix
    ok = np.all(labels[:, :prefix] == _SAMPLE_PREFIX, axis=1)
    ok &= (sample_digits >= 1) & (sample_digits <= _MAX_SAMPLE_DIGITS)
    ok &= (second_digits >= 1) & (second_digits <= _MAX_SECOND_DIGITS)
    where = np.minimum(semicolon[:, None] + np.arange(stamp_prefix), width - 1)
    ok &= np.all(labels[rows, where] == _STAMP_PREFIX, axis=1)
    ok &= labels[:, point] == _POINT
    digit = (labels >= _ZERO) & (labels <= _NINE)
    column = np.arange(width)
    in_sample = (column >= prefix) & (column < semicolon[:, None])
    in_second = (column >= semicolon[:, None] + stamp_prefix) & (column < point)
    in_nanosecond = np.broadcast_to(column > point, labels.shape)
    ok &= np.all(digit | ~(in_sample | in_second | in_nanosecond), axis=1)
    value = labels.astype(np.int64) - _ZERO

    def number(mask: np.ndarray, last: np.ndarray | int) -> np.ndarray:
        power = np.clip(last - column, 0, _MAX_SAMPLE_DIGITS)
        return np.where(mask & ok[:, None], value * 10 ** power, 0).sum(axis=1)

    sample = number(in_sample, semicolon[:, None] - 1)
    seconds = number(in_second, point - 1)
    ok &= seconds <= _MAX_SECONDS
    stamp_ns = seconds * NANOSECONDS + number(in_nanosecond, width - 1)
    return ok, sample, stamp_ns


@dataclasses.dataclass
class Decoded:
    """
    Samples decoded from one topic, in message order.

    Attributes
    ----------
    order : numpy.ndarray
        Index of each decoded message among the topic's messages (int64).
    stamp_ns : numpy.ndarray
        Sample stamp [ns] (int64).
    sample : numpy.ndarray
        Sample counter k (int64); -1 where the message carries none (JointState).
    values : numpy.ndarray
        ``(n, len(fields))`` payload values in SI units.
    fields : tuple
        Names of the columns of ``values``.
    rejected : collections.Counter
        ``{reason: count}`` of the messages that were dropped.
    first_rejection : dict
        ``{reason: detail}`` of the first message dropped for each reason.
    messages : int
        Messages seen.

    """

    order: np.ndarray
    stamp_ns: np.ndarray
    sample: np.ndarray
    values: np.ndarray
    fields: tuple[str, ...]
    rejected: collections.Counter[str]
    first_rejection: dict[str, str]
    messages: int


class _NoTemplate(Exception):
    """A message's layout is not one the fast path can slice (it is decoded slowly)."""


@dataclasses.dataclass
class _Plan:
    """Where the values of every message that matches a template sit."""

    template: bytes
    variable: list[tuple[int, int]]   # [(start, end)] byte ranges that differ between messages
    values: list[tuple[int, int]]     # [(offset, count)] float64 runs, concatenated into the row
    label: tuple[int, int] | None = None   # (start, end) of the valve command's sample label

    def __post_init__(self) -> None:
        edges = [0]
        for start, end in sorted(self.variable):
            edges.extend((start, end))
        edges.append(len(self.template))
        self.fixed = [(edges[i], edges[i + 1]) for i in range(0, len(edges), 2)
                      if edges[i + 1] > edges[i]]

    def matches(self, raws: Sequence[bytes]) -> np.ndarray:
        """Return a boolean mask of the messages ``raws`` whose layout bytes match."""
        mask = np.ones(len(raws), dtype=bool)
        for start, end in self.fixed:
            part = self.template[start:end]
            mask &= np.fromiter((raw.startswith(part, start) for raw in raws), dtype=bool,
                                count=len(raws))
        return mask

    def floats(self, rows: np.ndarray) -> np.ndarray:
        """Return the ``(n, m)`` float64 values of matching rows."""
        parts = [np.ascontiguousarray(rows[:, offset:offset + FLOAT64_SIZE * count])
                 .view('<f8') for offset, count in self.values]
        return np.concatenate(parts, axis=1) if len(parts) > 1 else parts[0].copy()


def _float64_multi_array_plan(raw: bytes, label_dim: int | None = None) -> _Plan:
    """Return the plan of a Float64MultiArray; ``label_dim`` marks a label as variable."""
    cursor = wire.CdrCursor(raw)
    label = None
    for index in range(cursor.uint32()):
        span = cursor.string()
        if index == label_dim:
            label = span
        cursor.uint32()
        cursor.uint32()
    cursor.uint32()  # data_offset
    start, count = cursor.float64_sequence()
    variable = [(start, start + FLOAT64_SIZE * count)]
    if label is not None:
        variable.append(label)
    return _Plan(bytes(raw), variable, [(start, count)], label)


def _joint_state_plan(raw: bytes, index: int) -> _Plan:
    """Return the plan of a JointState: the stamp and joint ``index``'s three values."""
    cursor = wire.CdrCursor(raw)
    cursor.uint32()
    cursor.uint32()
    cursor.string()  # frame_id
    for _ in range(cursor.uint32()):
        cursor.string()
    runs = []
    for _ in JOINT_STATE_FIELDS:
        start, count = cursor.float64_sequence()
        if index >= count:
            raise _NoTemplate('sequence shorter than the names')
        runs.append((start + FLOAT64_SIZE * index, 1))
    variable = [(CDR_HEADER_SIZE, CDR_HEADER_SIZE + STAMP_SIZE)]
    variable += [(offset, offset + FLOAT64_SIZE) for offset, _ in runs]
    return _Plan(bytes(raw), variable, runs)


def _take(items: Sequence[Any], indices: np.ndarray) -> Sequence[Any]:
    """Return ``[items[i] for i in indices]``, or ``items`` itself when that is all of them."""
    if len(indices) == len(items):
        return items
    return [items[i] for i in indices]


class TopicDecoder:
    """
    Decode the raw messages of one topic in batches; see the module docstring.

    Parameters
    ----------
    kind : str
        ``'joint_state'``, ``'stamped'``, ``'controller_state'`` or ``'valve_command'``.
    typestore : rosbags.typesys.store.Typestore
        Deserialises templates and the messages that fit no template.
    layout : msg_adapters.StampedLayout, optional
        The layout of a ``'stamped'`` topic.
    joint_name : str, optional
        The joint of a ``'joint_state'`` topic.
    valve_names : sequence of str, optional
        The valves of a ``'valve_command'`` topic.
    fast : bool
        False decodes every message through rosbags and msg_adapters (the reference).

    """

    def __init__(self, kind: str, typestore: Any, layout: StampedLayout | None = None,
                 joint_name: str | None = None, valve_names: Sequence[str] | None = None,
                 fast: bool = True) -> None:
        self.kind = kind
        self.typestore = typestore
        self.layout = layout
        self.joint_name = joint_name
        self.valve_names = tuple(valve_names or ())
        self.fast = fast
        self.msgtype = JOINT_STATE if kind == 'joint_state' else FLOAT64_MULTI_ARRAY
        self.plans: list[_Plan] = []
        self.rejected: collections.Counter[str] = collections.Counter()
        self.first_rejection: dict[str, str] = {}
        self.messages = 0
        self._chunks: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    @property
    def fields(self) -> tuple[str, ...]:
        """Return the names of the value columns."""
        if self.kind == 'joint_state':
            return JOINT_STATE_FIELDS
        if self.kind == 'valve_command':
            return self.valve_names
        return self.layout.fields if self.layout is not None else ()

    # The reference path: rosbags, then msg_adapters.

    def _reject(self, reason: str, detail: str) -> None:
        self.rejected[reason] += 1
        self.first_rejection.setdefault(reason, detail)

    def _slow(self, raw: bytes) -> tuple[int, int, Any] | None:
        """Return ``(stamp_ns, sample, values)`` of one message, or None (rejected)."""
        result = self._slow_decode(raw)
        if result is not None and not (-INT64_LIMIT <= result[0] < INT64_LIMIT
                                       and -INT64_LIMIT <= result[1] < INT64_LIMIT):
            self._reject('bad_stamp', 'sample or stamp beyond int64')
            return None
        return result

    def _slow_decode(self, raw: bytes) -> tuple[int, int, Any] | None:
        try:
            message = self.typestore.deserialize_cdr(raw, self.msgtype)
        except SerdeError as error:
            self._reject('undecodable', f'not a valid {self.msgtype}: {error}')
            return None
        try:
            if self.kind == 'joint_state':
                stamp_ns, *values = decode_joint_state(message, self.joint_name)
                return stamp_ns, -1, values
            if self.kind == 'valve_command':
                sample, stamp_ns, values = decode_valve_command(message, self.valve_names)
                if sample is None:
                    self._reject(NO_STAMP, 'valve command without the sample dimension')
                    return None
                return stamp_ns, sample, values
            if self.kind == 'controller_state':
                self._check_controller_labels([dim.label for dim in message.layout.dim])
            sample, stamp_ns, values = decode_stamped(message, self.layout)
            return stamp_ns, sample, values
        except MessageError as error:
            self._reject(error.reason, str(error))
            return None

    def _check_controller_labels(self, labels: Iterable[str]) -> None:
        """Fix the controller-state layout from its labels; it must not change in a bag."""
        labels = tuple(labels)
        if labels[:len(STAMP_FIELDS)] != STAMP_FIELDS:
            raise MessageError('wrong_layout', 'controller state labels ' + ','.join(labels))
        if self.layout is None:
            self.layout = StampedLayout('controller_state', labels[len(STAMP_FIELDS):])
        elif labels != self.layout.labels:
            raise MessageError('layout_changed', 'controller state labels changed to '
                               + ','.join(labels))

    # The fast path.

    def _plan(self, raw: bytes) -> _Plan | None:
        """Return the plan of template ``raw`` (already accepted by the slow path), or None."""
        if raw[1] != CDR_LITTLE_ENDIAN:
            return None
        try:
            if self.kind == 'joint_state':
                message = self.typestore.deserialize_cdr(raw, self.msgtype)
                return _joint_state_plan(raw, list(message.name).index(self.joint_name))
            if self.kind == 'valve_command':
                return _float64_multi_array_plan(raw, label_dim=1)
            return _float64_multi_array_plan(raw)
        except (_NoTemplate, wire.CdrError):
            return None

    def _apply(self, plan: _Plan, raws: Sequence[bytes], order: np.ndarray) -> np.ndarray:
        """Decode messages that match ``plan``; return the orders left to the slow path."""
        if not raws:
            return order
        rows = np.frombuffer(b''.join(raws), dtype=np.uint8).reshape(len(raws), -1)
        values = plan.floats(rows)
        if self.kind == 'joint_state':
            stamps = np.ascontiguousarray(rows[:, CDR_HEADER_SIZE:CDR_HEADER_SIZE + STAMP_SIZE])
            sec = stamps[:, :4].copy().view('<i4')[:, 0].astype(np.int64)
            nanosec = stamps[:, 4:].copy().view('<u4')[:, 0].astype(np.int64)
            # msg_adapters' rules; the slow path rejects the others with their reason.
            good = np.all(np.isfinite(values), axis=1) & (sec >= 0) & (nanosec < NANOSECONDS)
            self._keep(order[good], sec[good] * NANOSECONDS + nanosec[good],
                       np.full(int(good.sum()), -1, dtype=np.int64), values[good])
            return order[~good]
        if self.kind == 'valve_command':
            start, end = cast('tuple[int, int]', plan.label)   # a valve command's plan
            good, sample, stamp_ns = _valve_samples(np.ascontiguousarray(rows[:, start:end]))
            good &= np.all(np.isfinite(values), axis=1)
            if good.any():
                self._keep(order[good], stamp_ns[good], sample[good], values[good])
            return order[~good]
        head = values[:, :len(STAMP_FIELDS)]
        good = np.all(np.isfinite(values), axis=1)
        good &= np.all(head == np.round(head), axis=1)
        good &= (head[:, 0] >= 0) & (head[:, 1] >= 0) & (head[:, 2] >= 0)
        good &= (head[:, 2] < NANOSECONDS) & np.all(head < FAST_HEAD_LIMIT, axis=1)
        head = head[good].astype(np.int64)
        self._keep(order[good], head[:, 1] * NANOSECONDS + head[:, 2], head[:, 0],
                   values[good][:, len(STAMP_FIELDS):])
        return order[~good]

    def _keep(self, order: Sequence[int] | np.ndarray, stamp_ns: Sequence[int] | np.ndarray,
              sample: Sequence[int] | np.ndarray, values: npt.ArrayLike) -> None:
        if len(order):
            self._chunks.append((np.asarray(order, dtype=np.int64),
                                 np.asarray(stamp_ns, dtype=np.int64),
                                 np.asarray(sample, dtype=np.int64),
                                 np.asarray(values, dtype=float).reshape(len(order), -1)))

    def _decode_slowly(self, raws: Sequence[bytes], orders: Iterable[int]) -> None:
        kept: list[tuple[Any, ...]] = []
        for raw, index in zip(raws, orders):
            result = self._slow(raw)
            if result is not None:
                kept.append((index,) + result)
        if kept:
            order, stamp_ns, sample, values = zip(*kept)
            self._keep(order, stamp_ns, sample, np.asarray(values, dtype=float))

    def add(self, raws: list[Any]) -> None:
        """Decode a batch of raw messages (bytes-like)."""
        base = self.messages
        self.messages += len(raws)
        if not raws:
            return
        if not self.fast:
            self._decode_slowly(raws, range(base, base + len(raws)))
            return
        if type(raws[0]) is not bytes:
            raws = [bytes(raw) for raw in raws]
        lengths = np.fromiter(map(len, raws), dtype=np.int64, count=len(raws))
        for length in sorted(set(lengths.tolist())):
            indices = np.flatnonzero(lengths == length)
            self._add_same_length([raws[i] for i in indices] if indices.size < len(raws)
                                  else raws, indices, base)

    def _add_same_length(self, group: Sequence[Any], indices: np.ndarray, base: int) -> None:
        """Decode messages ``group`` of one length; ``indices`` are their batch indices."""
        left = np.ones(len(group), dtype=bool)
        slow: list[int] = []

        def match(plan: _Plan) -> None:
            candidates = np.flatnonzero(left)
            chosen = candidates[plan.matches(_take(group, candidates))]
            left[chosen] = False
            slow.extend(self._apply(plan, _take(group, chosen), base + indices[chosen]) - base)

        for known in [plan for plan in self.plans if len(plan.template) == len(group[0])]:
            if not left.any():
                break
            match(known)
        while left.any():
            first = int(np.flatnonzero(left)[0])
            left[first] = False
            raw = group[first]
            result = self._slow(raw)
            if result is not None:
                self._keep([base + indices[first]], [result[0]], [result[1]],
                           np.asarray([result[2]], dtype=float))
            if len(self.plans) >= MAX_TEMPLATES:
                slow.extend(indices[left])
                left[:] = False
                break
            plan = self._plan(raw) if result is not None else None
            if plan is not None:
                self.plans.append(plan)
                match(plan)
        if slow:
            slow = sorted(int(index) for index in slow)
            self._decode_slowly([group[int(np.searchsorted(indices, i))] for i in slow],
                                [base + i for i in slow])

    def result(self) -> Decoded:
        """Return the :class:`Decoded` samples of every batch added so far, in message order."""
        width = len(self.fields)
        if self._chunks:
            order, stamp_ns, sample, values = (np.concatenate(parts) for parts in
                                               zip(*self._chunks))
            self._chunks = [(order, stamp_ns, sample, values)]
            arrange = np.argsort(order, kind='stable')
            order, stamp_ns, sample, values = (order[arrange], stamp_ns[arrange],
                                               sample[arrange], values[arrange])
        else:
            order = stamp_ns = sample = np.zeros(0, dtype=np.int64)
            values = np.zeros((0, width))
        return Decoded(order, stamp_ns, sample, values.reshape(len(order), width), self.fields,
                       collections.Counter(self.rejected), dict(self.first_rejection),
                       self.messages)
