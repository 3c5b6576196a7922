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
The contract's Float64MultiArray messages as CDR bytes, without message objects.

Every sample crosses the loop as a few Float64MultiArrays. Converting a Python message
object to the middleware's C message and back costs about 10 us a message each way here,
more than the rest of a node's work: so the nodes publish bytes (rclpy's Publisher.publish
takes them) and subscribe raw. The bytes are exactly what rclpy would serialise
(test_wire checks them against ``rclpy.serialization``), so any other ROS 2 node, ``ros2
topic echo`` or rosbag2 sees ordinary messages.

- Encoding: a stamped layout's bytes are a fixed prefix (the layout: labels, sizes, the
  data length) and the doubles; the valve command's layout carries the sample, so it is
  written field by field.
- Decoding: a message whose length and prefix are those of its layout (what every package
  node sends) is sliced straight into its doubles; anything else is read field by field
  (either byte order) into a light message and decoded by msg_adapters.codec, so the
  reasons a message is dropped are the same either way. Bytes that are no Float64MultiArray
  at all are dropped as ``undecodable``.

- The codec: :class:`CdrWriter` and :class:`CdrCursor` write and read the fields, the one
  CDR encoder and decoder of the package. The bags use them too: ``edob_hydraulics.bag``'s
  writer builds its fast-path bytes from :func:`array_prefix`, :class:`ValveCommandWire`
  and :class:`JointStateWire`, its reader walks a template's layout with the cursor.

XCDR1 (plain CDR, what Fast DDS and Cyclone write for these types): a 4-byte encapsulation
header, then fields aligned to their size counted from the end of the header.
"""

import dataclasses
import math
import re
import struct

from edob_hydraulics.errors import EdobError
from msg_adapters import codec
from msg_adapters.errors import MessageError
from msg_adapters.layouts import NANOSECONDS, split_ns
import numpy as np

HEADER_SIZE = 4
LITTLE_ENDIAN_HEADER = b'\x00\x01\x00\x00'
FLOAT64_SIZE = 8
UINT32 = struct.Struct('<I')
BIG_UINT32 = struct.Struct('>I')
INT32 = struct.Struct('<i')
STAMP = struct.Struct('<iI')    # builtin_interfaces/Time: sec, nanosec
UNDECODABLE = 'undecodable'
TOO_LARGE = 'too_large'
# The largest valve command read: a few valves' names and a sample label fit many times.
VALVE_COMMAND_LIMIT = 4096
# A valve command without the sample label: it answers no sample of the loop.
NO_SAMPLE = 'no_sample'
# A valve command beyond the valve's +-max_command: the schema's limit, not a value to clamp.
OUT_OF_RANGE = 'out_of_range'
# A valve command labelled older than the command timeout or ahead of the present sample.
STALE_LABEL = 'stale_label'


class CdrError(EdobError, ValueError):
    """CDR bytes that end inside a field, or a length that runs beyond them."""


class CdrWriter:
    """
    Little-endian CDR written field by field, after the encapsulation header.

    The one encoder of the package's message layouts: :func:`array_bytes`, the templates of
    :class:`StampedWire`, :class:`ValveCommandWire` and :class:`JointStateWire`, and the bag
    writer (``edob_hydraulics.bag.writer``) all write through it.

    Attributes
    ----------
    buffer : bytearray
        The bytes so far, header included.

    """

    def __init__(self):
        self.buffer = bytearray(LITTLE_ENDIAN_HEADER)

    def align(self, size):
        """Pad with zeros to a multiple of ``size``, counted from the end of the header."""
        self.buffer += bytes((-(len(self.buffer) - HEADER_SIZE)) % size)

    def uint32(self, value):
        """Write an aligned uint32."""
        self.align(4)
        self.buffer += UINT32.pack(value)

    def int32(self, value):
        """Write an aligned int32."""
        self.align(4)
        self.buffer += INT32.pack(value)

    def string(self, text):
        """Write a string: its length with the NUL, the UTF-8 bytes, the NUL."""
        encoded = text.encode('utf-8') + b'\x00'
        self.uint32(len(encoded))
        self.buffer += encoded

    def float64_sequence(self, values):
        """
        Write a sequence of doubles; return the offset of its first double.

        Parameters
        ----------
        values : array_like
            The doubles.

        Returns
        -------
        int
            Where the doubles start in :attr:`buffer`.

        """
        values = np.ascontiguousarray(values, dtype='<f8')
        self.uint32(values.size)
        if values.size:
            self.align(FLOAT64_SIZE)
        start = len(self.buffer)
        self.buffer += values.tobytes()
        return start

    def getvalue(self):
        """Return the bytes written, as ``bytes``."""
        return bytes(self.buffer)


class CdrCursor:
    """
    Read CDR fields in order, in either byte order; alignment counts from the header.

    The one decoder of fields for :func:`parse_array` and the bag reader's templates
    (``edob_hydraulics.bag.decode``). Strings and sequences are returned as byte ranges, so
    a caller slices (or checks) only what it needs.

    Parameters
    ----------
    raw : bytes
        The message, encapsulation header included.
    order : str
        ``'<'`` little-endian (default) or ``'>'``; :func:`byte_order` reads it from the
        header.

    Raises
    ------
    CdrError
        From every method: the field ends beyond ``raw``.

    """

    def __init__(self, raw, order='<'):
        self.raw = raw
        self.pos = HEADER_SIZE
        self._uint32 = UINT32 if order == '<' else BIG_UINT32

    def align(self, size):
        """Skip the padding before a field of ``size`` bytes."""
        self.pos += (-(self.pos - HEADER_SIZE)) % size

    def uint32(self):
        """Return the next uint32."""
        self.align(4)
        end = self.pos + 4
        if end > len(self.raw):
            raise CdrError('ends inside a field')
        (value,) = self._uint32.unpack_from(self.raw, self.pos)
        self.pos = end
        return value

    def string(self, what='a string'):
        """
        Return ``(start, end)`` of a string's characters, the terminating NUL excluded.

        A string of length 0 (no NUL) is refused, saying ``what`` runs beyond the message;
        whether ``raw[end]`` is the NUL is the caller's check.
        """
        size = self.uint32()
        start = self.pos
        if size == 0 or start + size > len(self.raw):
            raise CdrError(f'{what} runs beyond the message')
        self.pos = start + size
        return start, self.pos - 1

    def float64_sequence(self):
        """Return ``(start, count)`` of a sequence of doubles."""
        count = self.uint32()
        if count:
            self.align(FLOAT64_SIZE)
        start = self.pos
        if start + FLOAT64_SIZE * count > len(self.raw):
            raise CdrError('the data run beyond the message')
        self.pos = start + FLOAT64_SIZE * count
        return start, count


def byte_order(raw):
    """Return the struct byte order (``'<'`` or ``'>'``) of CDR bytes' header."""
    return '<' if raw[1] & 1 else '>'


def array_bytes(dims, data):
    """
    Return the CDR bytes of a Float64MultiArray.

    Parameters
    ----------
    dims : sequence of (str, int, int)
        ``(label, size, stride)`` of each MultiArrayDimension.
    data : array_like
        The doubles.

    """
    writer = CdrWriter()
    writer.uint32(len(dims))
    for label, size, stride in dims:
        writer.string(label)
        writer.uint32(size)
        writer.uint32(stride)
    writer.uint32(0)   # data_offset
    writer.float64_sequence(data)
    return writer.getvalue()


def array_prefix(labels):
    """
    Return the bytes of a stamped-style Float64MultiArray before its doubles.

    One dimension per label, ``size`` = ``stride`` = 1, as many doubles as labels: the
    message is this prefix followed by the little-endian doubles (the nodes' and the bag
    writer's fast path).
    """
    template = array_bytes([(label, 1, 1) for label in labels], np.zeros(len(labels)))
    return template[:len(template) - FLOAT64_SIZE * len(labels)]


@dataclasses.dataclass
class Dimension:
    """A MultiArrayDimension as read from bytes."""

    label: str
    size: int
    stride: int


@dataclasses.dataclass
class Layout:
    """A MultiArrayLayout as read from bytes."""

    dim: list
    data_offset: int


@dataclasses.dataclass
class ArrayMessage:
    """A Float64MultiArray as read from bytes: what msg_adapters.codec decodes."""

    layout: Layout
    data: np.ndarray


def parse_array(raw, limit):
    """
    Return the ArrayMessage of the CDR bytes of a Float64MultiArray, in either byte order.

    Raises
    ------
    MessageError
        ``too_large``: longer than ``limit`` bytes, refused before any of it is read (a
        message of millions of labels would hold a node for seconds); ``undecodable``: the
        bytes are no Float64MultiArray (too short, a length beyond the end, a label that is
        not UTF-8 or lacks its terminating NUL).

    """
    if len(raw) > limit:
        raise MessageError(TOO_LARGE, f'{len(raw)} bytes, at most {limit} expected')
    raw = bytes(raw)
    if len(raw) < HEADER_SIZE + 12:
        raise MessageError(UNDECODABLE, 'shorter than any Float64MultiArray')
    order = byte_order(raw)
    cursor = CdrCursor(raw, order)
    try:
        dims = []
        for _ in range(cursor.uint32()):
            start, end = cursor.string('a label')
            if raw[end] != 0:
                raise MessageError(UNDECODABLE, 'a label runs beyond the message')
            try:
                label = raw[start:end].decode('utf-8')
            except UnicodeDecodeError:
                raise MessageError(UNDECODABLE, 'a label is not UTF-8') from None
            dims.append(Dimension(label, cursor.uint32(), cursor.uint32()))
        data_offset = cursor.uint32()
        start, count = cursor.float64_sequence()
    except CdrError as error:
        raise MessageError(UNDECODABLE, str(error)) from None
    data = np.frombuffer(raw, dtype=order + 'f8', count=count, offset=start)
    return ArrayMessage(Layout(dims, data_offset), data)


class StampedWire:
    """
    Bytes of one stamped layout (msg_adapters.layouts.StampedLayout), both ways.

    ``encode`` and ``decode`` mean what codec.encode_stamped and codec.decode_stamped mean,
    for bytes.
    """

    def __init__(self, layout):
        self.layout = layout
        self.prefix = array_prefix(layout.labels)
        self.size = len(self.prefix) + FLOAT64_SIZE * layout.size
        self.limit = 4 * self.size + 1024   # other labels, other byte order: still small
        self._doubles = struct.Struct(f'<{layout.size}d')

    def encode(self, sample, stamp_ns, values):
        """
        Return the bytes of one sample of the layout.

        Raises
        ------
        MessageError
            ``values`` has the wrong length or a non-finite entry (never published).

        """
        # A list of floats and math.isfinite: a few us, where numpy's checks of a handful of
        # values cost ten times that (the direct loop encodes ~8 messages per sample).
        values = values.tolist() if isinstance(values, np.ndarray) else [
            float(value) for value in values]
        if len(values) != len(self.layout.fields):
            raise MessageError('wrong_length',
                               f'{self.layout.name} needs {len(self.layout.fields)} values')
        if not all(map(math.isfinite, values)):
            raise MessageError('non_finite', f'{self.layout.name} holds a non-finite value')
        sec, nanosec = split_ns(stamp_ns)
        return self.prefix + self._doubles.pack(sample, sec, nanosec, *values)

    def decode(self, raw):
        """Return ``(sample, stamp_ns, values)`` of a message's bytes, or raise MessageError."""
        if len(raw) == self.size and raw.startswith(self.prefix):
            data = self._doubles.unpack_from(raw, len(self.prefix))
            taken = _valid_stamped(data)
            if taken is not None:
                return taken
            # Something is wrong with it: codec says what, as for a message object.
            return codec.check_stamped_data(np.asarray(data), self.layout)
        return codec.decode_stamped(parse_array(raw, self.limit), self.layout)


def _valid_stamped(data):
    """Return ``(sample, stamp_ns, values)`` of checked-good data, else None (a few us)."""
    if not all(map(math.isfinite, data)):
        return None
    sample, sec, nanosec = data[0], data[1], data[2]
    if not (sample >= 0.0 and sec >= 0.0 and 0.0 <= nanosec < NANOSECONDS
            and sample.is_integer() and sec.is_integer() and nanosec.is_integer()):
        return None
    return int(sample), int(sec) * NANOSECONDS + int(nanosec), np.array(data[3:])


class ValveCommandWire:
    """
    Bytes of the valve command, both ways (codec.encode/decode_valve_command's meaning).

    The layout is fixed but for the sample label's digits: the bytes before that label are
    a fixed prefix, those after it depend only on its length. A command in this form (every
    package node's) is read by slicing; anything else field by field.
    """

    _LABEL = re.compile(rb'sample=(-?\d+);stamp=(\d+)\.(\d{9})')

    def __init__(self, valve_names, max_command=None):
        self.valve_names = tuple(valve_names)
        self.max_command = max_command   # decode_sampled's bound [V]; None: none
        count = len(self.valve_names)
        self.limit = VALVE_COMMAND_LIMIT + 8 * count
        writer = CdrWriter()
        writer.uint32(2)
        writer.string(','.join(self.valve_names))
        writer.uint32(count)
        writer.uint32(count)
        self.prefix = writer.getvalue()   # aligned to 4: the label's length follows
        self._doubles = struct.Struct(f'<{count}d')
        self._suffixes = {}

    def _suffix(self, label_size):
        """Return the bytes between the label and the doubles, for a label of that size."""
        if label_size not in self._suffixes:
            self._suffixes[label_size] = self._make_suffix(label_size)
        return self._suffixes[label_size]

    def _make_suffix(self, label_size):
        writer = CdrWriter()
        writer.buffer += bytes(len(self.prefix) + 4 + label_size - len(writer.buffer))
        writer.uint32(1)
        writer.uint32(1)
        writer.uint32(0)                   # data_offset
        writer.uint32(len(self.valve_names))
        if self.valve_names:
            writer.align(FLOAT64_SIZE)
        return bytes(writer.buffer[len(self.prefix) + 4 + label_size:])

    def encode(self, commands, sample, stamp_ns):
        """Return the bytes of a valve command (codec.checked_commands' checks)."""
        return self.pack(codec.checked_commands(self.valve_names, commands), sample, stamp_ns)

    def pack(self, commands, sample, stamp_ns):
        """
        Return the bytes of a valve command of any values, unchecked.

        :meth:`encode` without codec's checks: what a bag writer writes, a non-finite or
        out-of-range command included (the reader's tests need such bags).
        """
        sec, nanosec = split_ns(stamp_ns)
        label = f'sample={int(sample)};stamp={sec}.{nanosec:09d}'.encode() + b'\x00'
        return (self.prefix + UINT32.pack(len(label)) + label + self._suffix(len(label))
                + self._doubles.pack(*commands))

    def decode(self, raw):
        """Return ``(sample, stamp_ns, commands)`` of a valve command's bytes."""
        start = len(self.prefix) + 4
        if len(raw) > start and raw.startswith(self.prefix):
            (size,) = UINT32.unpack_from(raw, len(self.prefix))
            suffix = self._suffix(size) if 0 < size <= 64 else None
            end = start + size
            if suffix is not None and len(raw) == end + len(suffix) + self._doubles.size \
                    and raw[end - 1] == 0 and raw.startswith(suffix, end):
                match = self._LABEL.fullmatch(raw, start, end - 1)
                commands = self._doubles.unpack_from(raw, end + len(suffix))
                if match is not None and all(map(math.isfinite, commands)):
                    return (int(match.group(1)),
                            int(match.group(2)) * NANOSECONDS + int(match.group(3)),
                            np.array(commands))
        return codec.decode_valve_command(parse_array(raw, self.limit), self.valve_names)

    def decode_sampled(self, raw):
        """
        Return ``(sample, stamp_ns, commands)`` of a valve command that names its sample.

        What a loop node takes: a plain command (no layout, or no sample label, as ``ros2
        topic pub`` sends it) answers no sample, and the loop cannot use it.

        Raises
        ------
        MessageError
            ``decode``'s reasons, NO_SAMPLE for a command without the sample label, or
            OUT_OF_RANGE for one beyond +-``max_command`` (a malformed command, dropped:
            clamping 1e308 to the limit would drive the valve fully open).

        """
        decoded = self.decode(raw)
        if decoded[0] is None:
            raise MessageError(NO_SAMPLE, 'valve command without the sample label '
                                          '(sample=K;stamp=S.N): it answers no sample')
        if self.max_command is not None:
            beyond = [value for value in decoded[2] if abs(value) > self.max_command]
            if beyond:
                raise MessageError(OUT_OF_RANGE, f'valve command {beyond[0]:.6g} V is beyond '
                                                 f'+-{self.max_command:g} V')
        return decoded


def encode_valve_command(valve_names, commands, sample, stamp_ns):
    """Return the bytes of codec.encode_valve_command's message (same checks)."""
    return ValveCommandWire(valve_names).encode(commands, sample, stamp_ns)


def decode_valve_command(raw, valve_names):
    """Return ``(sample, stamp_ns, commands)`` of a valve command's bytes (codec's rules)."""
    return ValveCommandWire(valve_names).decode(raw)


class JointStateWire:
    """
    Bytes of a sensor_msgs/JointState of fixed joint names, frame and lengths (encoding).

    Everything but the stamp and the doubles is fixed by the names and the frame, so the
    message is a template with the stamp and the three value runs patched in: what the bag
    writer's fast path writes for the rod's JointState, byte for byte what rosbags'
    ``serialize_cdr`` and rclpy write (test_one_codec).

    Parameters
    ----------
    names : sequence of str
        The joint names.
    frame_id : str
        The header's frame.

    """

    def __init__(self, names, frame_id=''):
        self.names = tuple(names)
        count = len(self.names)
        writer = CdrWriter()
        writer.int32(0)        # header.stamp.sec
        writer.uint32(0)       # header.stamp.nanosec
        writer.string(frame_id)
        writer.uint32(count)
        for name in self.names:
            writer.string(name)
        starts = [writer.float64_sequence(np.zeros(count)) for _ in range(3)]
        raw = writer.getvalue()
        ends = [HEADER_SIZE + STAMP.size] + [start + FLOAT64_SIZE * count for start in starts]
        # The fixed bytes after the stamp and after the first two runs; effort ends the
        # message. One Struct packs it all: one C call, where concatenating the pieces costs
        # twice the time of this fast path (the bag writer's millions of messages).
        between = tuple(raw[end:start] for end, start in zip(ends, starts))
        self._fixed = (raw[:HEADER_SIZE],) + between
        self._message = struct.Struct(
            f'<{HEADER_SIZE}s{STAMP.format[1:]}'
            + ''.join(f'{len(part)}s{count}d' for part in between))

    def pack(self, sec, nanosec, position, velocity, effort):
        """
        Return the bytes of one JointState, unchecked.

        Parameters
        ----------
        sec, nanosec : int
            The header stamp (int32, uint32).
        position, velocity, effort : sequence of float
            One value per joint name.

        """
        header, first, second, third = self._fixed
        return self._message.pack(header, sec, nanosec, first, *position, second, *velocity,
                                  third, *effort)
