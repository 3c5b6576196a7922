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
hardware_bridge with a fault injected into one of its worker threads (test_bridge_threads).

Run as a script: ``faulty_bridge.py THREAD [--ros-args ...]``. THREAD names the worker that
raises: ``bridge_receive`` (the receive thread, in the function it calls for each sample,
once the bridge is active and has sent FAULT_AFTER commands: as the JointState's effort
once did) or ``bridge_finish`` (the thread that ends a run at ``bridge.run_duration``).
Everything else is the real node, run by the package's runner.
"""

import sys

from edob_hydraulics.nodes import hardware_bridge

FAULT = 'injected fault'
FAULT_AFTER = 20   # active commands sent before the receive thread raises
THREADS = ('bridge_receive', 'bridge_finish')


def inject(thread):
    """Make the worker ``thread`` raise RuntimeError(FAULT in THREAD)."""
    node_class = hardware_bridge.HardwareBridge
    if thread == 'bridge_receive':
        real = node_class.publish_sample

        def publish_sample(self, sample):
            if self.session.active and self.session.answered >= FAULT_AFTER:
                raise RuntimeError(f'{FAULT} in {thread}')
            return real(self, sample)
        node_class.publish_sample = publish_sample
    else:
        def end(self):
            raise RuntimeError(f'{FAULT} in {thread}')
        node_class._end = end


def main():
    """Inject the fault named by the first argument, then run hardware_bridge."""
    if len(sys.argv) < 2 or sys.argv[1] not in THREADS:
        print(f'usage: faulty_bridge.py {{{",".join(THREADS)}}} [--ros-args ...]',
              file=sys.stderr)
        return 2
    inject(sys.argv.pop(1))
    return hardware_bridge.main()


if __name__ == '__main__':
    raise SystemExit(main())
