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
rosbag2 bags of the topic contract, with rosbags only (no rclpy): read, decode, write.

- ``contract``: which topics a bag has, of which type, carrying which RunData signals;
- ``reader``: :func:`read_bag` to a :class:`Recording` of decoded :class:`Topic` samples;
- ``decode``: the vectorised template decoder, checked against rosbags and msg_adapters;
- ``mcap_chunks``: the mcap chunk scanner, with the fallback to rosbags' public reader;
- ``run_info``: the one owner of the bag's ``custom_data`` keys ``edob_hydraulics.*``;
- ``writer``: contract bags written with rosbags, from a RunData;
- ``recording``: the recorder's writer, whose recording survives a SIGKILL (periodic flush,
  the sidecar of what metadata.yaml would say);
- ``recovery``: reading a bag its recorder never closed, as far as it is whole;
- ``errors``: BagError and CustomDataError, each one line.
"""

from edob_hydraulics.bag.contract import Contract, default_contract, TOPIC_KEYS
from edob_hydraulics.bag.errors import BagError, CustomDataError
from edob_hydraulics.bag.reader import read_bag, Recording, STORAGE_SUFFIXES, Topic
from edob_hydraulics.bag.run_info import from_custom_data, to_custom_data

__all__ = ['BagError', 'Contract', 'CustomDataError', 'default_contract', 'from_custom_data',
           'read_bag', 'Recording', 'STORAGE_SUFFIXES', 'to_custom_data', 'Topic', 'TOPIC_KEYS']
