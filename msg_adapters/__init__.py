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
Conversions between ROS messages and the core's arrays: the one place that knows a layout.

The topic contract is in docs/TOPICS.md; ``layouts`` says which field sits
where, ``codec`` encodes and decodes message objects, ``wire`` the same messages as CDR
bytes (what the nodes publish and read), ``errors`` holds MessageError. The nodes and the
offline tools share all of it.
"""

from msg_adapters import wire

from msg_adapters.codec import (decode_joint_state, decode_stamped, decode_valve_command,
                                encode_joint_state, encode_stamped, encode_valve_command)
from msg_adapters.errors import MessageError
from msg_adapters.layouts import (CHAMBER_PRESSURES, controller_state_layout,
                                  controller_state_layouts, ESTIMATES, law_name, law_of_labels,
                                  LOAD_FORCE, MEASUREMENT, NANOSECONDS, REFERENCE,
                                  sample_stamp_ns, SLIDING_VARIABLE, split_ns, STALE_SAMPLE,
                                  STAMP_FIELDS, stamp_to_ns, StampedLayout)

__all__ = ['CHAMBER_PRESSURES', 'controller_state_layout', 'controller_state_layouts',
           'decode_joint_state', 'decode_stamped', 'decode_valve_command', 'encode_joint_state',
           'encode_stamped', 'encode_valve_command', 'ESTIMATES', 'law_name', 'law_of_labels',
           'LOAD_FORCE', 'MEASUREMENT', 'MessageError', 'NANOSECONDS', 'REFERENCE',
           'sample_stamp_ns', 'SLIDING_VARIABLE', 'split_ns', 'STALE_SAMPLE', 'STAMP_FIELDS',
           'stamp_to_ns', 'StampedLayout', 'wire']
