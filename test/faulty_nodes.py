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
A loop node with a fault injected into one of its threads (test_node_thread_faults).

Run as a script: ``faulty_nodes.py NODE THREAD [--ros-args ...]``. NODE is one of the
executables of FAULTS, THREAD the thread that raises RuntimeError(FAULT in NODE THREAD):

- ``executor``: the executor's thread, in the function a callback calls for each sample
  (plant_sim's step, the observer's output, the controller's law, the recorder's drain),
  once the node has done it FAULT_AFTER times (the recorder: recorded FAULT_AFTER
  messages), so the run was going, and the test's probe discovered, before the fault;
- ``watchdog`` (a controller): every watchdog poll once the node has sent FAULT_AFTER
  commands, as a poll that keeps failing.

Everything else is the real node, run by the package's runner.
"""

import functools
import sys

from edob_hydraulics.nodes import bag_recorder, controller, edob_observer, plant_sim

FAULT = 'injected fault'
FAULT_AFTER = 20   # samples (drains) done before the thread raises


def _raise_after(node_class, method, done):
    """Make ``node_class.method`` raise once ``done(node)`` holds; count the calls."""
    real = getattr(node_class, method)

    @functools.wraps(real)
    def faulty(self, *args):
        self.fault_calls = getattr(self, 'fault_calls', 0) + 1
        if done(self):
            raise RuntimeError(f'{FAULT} in {self.get_name()} {method}')
        return real(self, *args)
    setattr(node_class, method, faulty)


def _calls(node):
    return node.fault_calls > FAULT_AFTER


def _commands(node):
    return node.commands_sent >= FAULT_AFTER


def _recorded(node):
    return sum(node.counts.values()) >= FAULT_AFTER


# (node, thread) -> (the node's main, class, method that raises, when it raises)
FAULTS = {
    ('plant_sim', 'executor'): (plant_sim.main, plant_sim.PlantSim, 'advance', _calls),
    ('edob_observer', 'executor'): (edob_observer.main, edob_observer.EdobObserver, 'output',
                                    _calls),
    ('cascade_controller', 'executor'): (controller.main_cascade_controller,
                                         controller.ControllerNode, 'compute', _commands),
    ('pi_controller', 'watchdog'): (controller.main_pi_controller, controller.ControllerNode,
                                    'poll_watchdog', _commands),
    ('bag_recorder', 'executor'): (bag_recorder.main, bag_recorder.BagRecorder, 'drain',
                                   _recorded),
}


def main():
    """Inject the fault named by the first two arguments, then run the node."""
    if len(sys.argv) < 3 or tuple(sys.argv[1:3]) not in FAULTS:
        print('usage: faulty_nodes.py NODE THREAD [--ros-args ...], one of '
              + ', '.join(' '.join(key) for key in FAULTS), file=sys.stderr)
        return 2
    key = (sys.argv.pop(1), sys.argv.pop(1))
    run, node_class, method, done = FAULTS[key]
    _raise_after(node_class, method, done)
    return run()


if __name__ == '__main__':
    raise SystemExit(main())
