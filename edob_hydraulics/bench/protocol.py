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
The bench protocol, version 1: UDP datagrams between the rig's realtime target and the bridge.

Two packets, little-endian, fixed size, each ending in a CRC-32 (IEEE 802.3, the one of zlib
and Ethernet) over every byte before it. docs/BENCH_PROTOCOL.md is the integrator's table;
this module is its reference implementation (the bridge and the bench emulator both use it).

Measurement (target to bridge, once per sample)::

    offset size type     field
     0     4   char[4]   magic 'EDBM'
     4     2   uint16    version (1)
     6     2   uint16    channel count n (4)
     8     4   uint32    sequence: +1 per sample, wraps at 2^32
    12     8   uint64    device time [ns], the target's monotonic clock at sampling
    20     4   uint32    status flags (STATUS_*)
    24     4   uint32    sequence of the last command packet applied (0 before any)
    28   4 n   int32[n]  raw A/D counts: position, P1, P2, Ps
    28+4n  4   uint32    CRC-32 of bytes 0 .. 27+4n

Command (bridge to target, once per sample, and while inactive)::

     0     4   char[4]   magic 'EDBC'
     4     2   uint16    version (1)
     6     2   uint16    flags: bit 0 enable (0: hold the valve at 0 V)
     8     4   uint32    sequence: +1 per packet, wraps at 2^32
    12     4   uint32    sequence of the measurement this command answers
    16     4   float32   valve voltage [V], within +-10 V
    20     4   uint32    CRC-32 of bytes 0 .. 19

A receiver drops, and counts by reason, every datagram that is not exactly one of these:
wrong size, magic, version or channel count, a bad CRC, a non-finite or out-of-range
voltage, and a sequence that is not newer than the last one taken (a replay or a reordered
packet). A sequence ahead by more than one counts the samples lost in between.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from typing import Sequence
import zlib

from edob_hydraulics.errors import EdobError

VERSION = 1
MEASUREMENT_MAGIC = b'EDBM'
COMMAND_MAGIC = b'EDBC'
CHANNELS = ('position', 'piston_pressure', 'rod_pressure', 'supply_pressure')
CHANNEL_COUNT = len(CHANNELS)
MAX_VOLTAGE = 10.0           # [V] the valve's input range; the packet refuses beyond
SEQUENCE_MODULUS = 1 << 32

# Status flags of a measurement packet (the target's safety controller and its inputs).
STATUS_VALVE_ENABLED = 1 << 0      # the valve follows the commands
STATUS_WATCHDOG_TRIPPED = 1 << 1   # no valid command for the watchdog time: valve at 0 V
STATUS_STROKE_LIMIT = 1 << 2       # the rod is beyond a stroke limit of the target
STATUS_PRESSURE_LIMIT = 1 << 3     # a pressure is beyond a limit of the target
STATUS_ESTOP = 1 << 4              # the rig's emergency stop is pressed
STATUS_SENSOR_FAULT = 1 << 5       # a transducer reads outside its range
STATUS_NAMES = {STATUS_VALVE_ENABLED: 'valve_enabled',
                STATUS_WATCHDOG_TRIPPED: 'watchdog_tripped',
                STATUS_STROKE_LIMIT: 'stroke_limit', STATUS_PRESSURE_LIMIT: 'pressure_limit',
                STATUS_ESTOP: 'estop', STATUS_SENSOR_FAULT: 'sensor_fault'}
FAULTS = (STATUS_WATCHDOG_TRIPPED | STATUS_STROKE_LIMIT | STATUS_PRESSURE_LIMIT | STATUS_ESTOP
          | STATUS_SENSOR_FAULT)
COMMAND_ENABLE = 1 << 0

_MEASUREMENT_HEAD = struct.Struct('<4sHHIQII')
_COUNTS = struct.Struct(f'<{CHANNEL_COUNT}i')
_CRC = struct.Struct('<I')
_COMMAND_BODY = struct.Struct('<4sHHIIf')
MEASUREMENT_SIZE = _MEASUREMENT_HEAD.size + _COUNTS.size + _CRC.size   # 48 bytes
COMMAND_SIZE = _COMMAND_BODY.size + _CRC.size                           # 24 bytes

# Why a datagram was dropped (the counters' keys).
WRONG_SIZE = 'wrong_size'
WRONG_MAGIC = 'wrong_magic'
WRONG_VERSION = 'wrong_version'
WRONG_CHANNELS = 'wrong_channels'
BAD_CRC = 'bad_crc'
BAD_VOLTAGE = 'bad_voltage'
REPLAYED = 'replayed'


class ProtocolError(EdobError, ValueError):
    """A datagram is not a packet of this protocol; ``reason`` is the key to count it by."""

    def __init__(self, reason: str, detail: str = '') -> None:
        super().__init__(f'{reason}: {detail}' if detail else reason)
        self.reason = reason


@dataclasses.dataclass(frozen=True)
class Measurement:
    """A decoded measurement packet (raw counts, not yet scaled)."""

    sequence: int
    device_time_ns: int
    status: int
    command_echo: int
    counts: tuple[int, ...]


@dataclasses.dataclass(frozen=True)
class Command:
    """A decoded command packet."""

    sequence: int
    measurement_echo: int
    voltage: float
    enable: bool


def _with_crc(body: bytes) -> bytes:
    return body + _CRC.pack(zlib.crc32(body))


def _check_crc(data: bytes) -> None:
    (crc,) = _CRC.unpack_from(data, len(data) - _CRC.size)
    if zlib.crc32(data[:-_CRC.size]) != crc:
        raise ProtocolError(BAD_CRC)


def encode_measurement(sequence: int, device_time_ns: int, status: int, command_echo: int,
                       counts: Sequence[int]) -> bytes:
    """Return the bytes of a measurement packet."""
    head = _MEASUREMENT_HEAD.pack(MEASUREMENT_MAGIC, VERSION, CHANNEL_COUNT,
                                  sequence % SEQUENCE_MODULUS, device_time_ns, status,
                                  command_echo % SEQUENCE_MODULUS)
    return _with_crc(head + _COUNTS.pack(*counts))


def decode_measurement(data: bytes | bytearray | memoryview) -> Measurement:
    """
    Return the Measurement of a datagram.

    Raises
    ------
    ProtocolError
        Wrong size, magic, version or channel count, or a bad CRC (the reason).

    """
    data = bytes(data)
    if len(data) != MEASUREMENT_SIZE:
        raise ProtocolError(WRONG_SIZE, f'{len(data)} bytes, {MEASUREMENT_SIZE} expected')
    magic, version, channels, sequence, device_time_ns, status, echo = \
        _MEASUREMENT_HEAD.unpack_from(data)
    _check_header(magic, version, MEASUREMENT_MAGIC)
    if channels != CHANNEL_COUNT:
        raise ProtocolError(WRONG_CHANNELS, f'{channels} channels, {CHANNEL_COUNT} expected')
    _check_crc(data)
    return Measurement(sequence, device_time_ns, status, echo,
                       _COUNTS.unpack_from(data, _MEASUREMENT_HEAD.size))


def encode_command(sequence: int, measurement_echo: int, voltage: float, enable: bool) -> bytes:
    """Return the bytes of a command packet; refuses a non-finite or out-of-range voltage."""
    _check_voltage(voltage)
    body = _COMMAND_BODY.pack(COMMAND_MAGIC, VERSION, COMMAND_ENABLE if enable else 0,
                              sequence % SEQUENCE_MODULUS, measurement_echo % SEQUENCE_MODULUS,
                              voltage)
    return _with_crc(body)


def decode_command(data: bytes | bytearray | memoryview) -> Command:
    """
    Return the Command of a datagram.

    Raises
    ------
    ProtocolError
        Wrong size, magic or version, a bad CRC, or a voltage that is not finite or
        beyond +-MAX_VOLTAGE.

    """
    data = bytes(data)
    if len(data) != COMMAND_SIZE:
        raise ProtocolError(WRONG_SIZE, f'{len(data)} bytes, {COMMAND_SIZE} expected')
    magic, version, flags, sequence, echo, voltage = _COMMAND_BODY.unpack_from(data)
    _check_header(magic, version, COMMAND_MAGIC)
    _check_crc(data)
    _check_voltage(voltage)
    return Command(sequence, echo, float(voltage), bool(flags & COMMAND_ENABLE))


def _check_header(magic: bytes, version: int, expected: bytes) -> None:
    if magic != expected:
        raise ProtocolError(WRONG_MAGIC)
    if version != VERSION:
        raise ProtocolError(WRONG_VERSION, f'version {version}, {VERSION} expected')


def _check_voltage(voltage: float) -> None:
    if not math.isfinite(voltage) or abs(voltage) > MAX_VOLTAGE:
        raise ProtocolError(BAD_VOLTAGE, f'beyond +-{MAX_VOLTAGE:g} V or not finite')


def status_names(status: int) -> list[str]:
    """Return the names of the flags set in ``status``."""
    return [name for flag, name in STATUS_NAMES.items() if status & flag]


def sequence_ahead(sequence: int, last: int) -> int:
    """Return how far ``sequence`` is ahead of ``last`` (serial arithmetic, RFC 1982)."""
    ahead = (sequence - last) % SEQUENCE_MODULUS
    return ahead if ahead < SEQUENCE_MODULUS // 2 else ahead - SEQUENCE_MODULUS


class SequenceTracker:
    """
    Takes the sequence numbers of one stream: newer ones, counting gaps; refuses the rest.

    Attributes
    ----------
    last : int or None
        The newest sequence taken.
    lost : int
        Packets skipped by the sequences taken (sequence gaps).
    gaps : int
        How many times the sequence jumped.

    """

    def __init__(self) -> None:
        self.last: int | None = None
        self.lost = 0
        self.gaps = 0

    def reset(self) -> None:
        """Forget the stream (a new session)."""
        self.last = None

    def take(self, sequence: int) -> int:
        """
        Return how many packets were lost before ``sequence`` and take it.

        Raises
        ------
        ProtocolError
            ``replayed``: not newer than the last one taken.

        """
        if self.last is None:
            self.last = sequence
            return 0
        ahead = sequence_ahead(sequence, self.last)
        if ahead <= 0:
            raise ProtocolError(REPLAYED, f'sequence {sequence} after {self.last}')
        self.last = sequence
        if ahead > 1:
            self.lost += ahead - 1
            self.gaps += 1
        return ahead - 1


@dataclasses.dataclass(frozen=True)
class ChannelScale:
    """
    One A/D (or D/A) channel: SI value = offset + scale * counts, counts in [low, high].

    Attributes
    ----------
    scale : float
        SI units per count.
    offset : float
        The SI value at 0 counts.
    low, high : int
        The converter's count range (16-bit unipolar: 0 .. 65535).

    """

    scale: float
    offset: float
    low: int
    high: int

    def to_si(self, counts: int) -> float:
        """Return the SI value of ``counts``."""
        return self.offset + self.scale * counts

    def to_counts(self, value: float) -> int:
        """Return the counts of an SI value, rounded and held within the converter's range."""
        counts = round((value - self.offset) / self.scale)
        return int(min(max(counts, self.low), self.high))

    def in_range(self, counts: int) -> bool:
        """Return whether ``counts`` lies within the converter's range."""
        return self.low <= counts <= self.high


def full_scale(low_value: float, high_value: float, bits: int,
               signed: bool = False) -> ChannelScale:
    """Return the ChannelScale of a converter of ``bits`` spanning [low_value, high_value]."""
    levels = (1 << bits) - 1
    low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, levels)
    scale = (high_value - low_value) / levels
    return ChannelScale(scale=scale, offset=low_value - scale * low, low=low, high=high)
