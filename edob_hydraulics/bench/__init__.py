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
The bench: the bridge's side of a real test rig, and an emulated rig to test it against.

- ``protocol``: the UDP bench protocol v1 (measurement and command packets, CRC-32,
  sequence tracking, A/D scaling), docs/BENCH_PROTOCOL.md;
- ``transport``: the Transport interface and its UDP implementation;
- ``emulator``: RigEmulator, the rig's realtime target (plant, converters, noise, safety
  controller) as a pure class;
- ``target``: the emulator's wall-clock loop behind a Transport.
"""

from edob_hydraulics.bench.emulator import (channel_scales, dac_scale, EmulatorError,
                                            EmulatorSettings, RigEmulator)
from edob_hydraulics.bench.protocol import (ChannelScale, Command, decode_command,
                                            decode_measurement, encode_command,
                                            encode_measurement, full_scale, Measurement,
                                            ProtocolError, SequenceTracker, status_names)
from edob_hydraulics.bench.target import TargetLoop
from edob_hydraulics.bench.transport import Transport, TransportError, UdpTransport

__all__ = ['channel_scales', 'ChannelScale', 'Command', 'dac_scale', 'decode_command',
           'decode_measurement', 'EmulatorError', 'EmulatorSettings', 'encode_command',
           'encode_measurement', 'full_scale', 'Measurement', 'ProtocolError', 'RigEmulator',
           'SequenceTracker', 'status_names', 'TargetLoop', 'Transport', 'TransportError',
           'UdpTransport']
