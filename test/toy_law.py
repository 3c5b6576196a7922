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
A toy control law for the controller-table test: P control with velocity feed-forward.

It shows what a new law needs and nothing more: this module (FIELDS, UNITS, the parameter
builder and the compiled ``control``; it keeps no state and adapts nothing, so it leaves the
rest to the defaults) and its parameters under its node's section (``toy_controller``:
``toy.kp``, ``toy.kv``). ``u = kp (xd - x1) + kv xd'``.
"""

import math
from typing import NamedTuple

from edob_hydraulics.core.jit import jit

FIELDS = ('valve_command', 'tracking_error', 'feedforward')
UNITS = {'valve_command': 'V', 'tracking_error': 'm', 'feedforward': 'V'}
NODE = 'toy_controller'
SCHEMA = {
    'toy.kp': {'type': 'double', 'unit': 'V/m', 'range': [0.0, 1.0e6], 'read_only': False,
               'section': NODE, 'description': 'Proportional gain of the toy law'},
    'toy.kv': {'type': 'double', 'unit': 'V s/m', 'range': [0.0, 1.0e6], 'read_only': False,
               'section': NODE, 'description': 'Velocity feed-forward of the toy law'},
}
DEFAULTS = {NODE: {'ros__parameters': {'toy': {'kp': 500.0, 'kv': 12.0}}}}


class ToyParams(NamedTuple):
    """Gains of the toy law."""

    kp: float
    kv: float
    max_command: float


def build_params(values):
    """Return ToyParams from validated flat parameters."""
    return ToyParams(values['toy.kp'], values['toy.kv'], values['valve.max_command'])


@jit
def control(measurement, estimates, reference, state, p, out):
    """Return ``kp (xd - x1) + kv xd'``, saturated; write FIELDS."""
    feedforward = p.kv * reference[1]
    command = min(max(p.kp * (reference[0] - measurement[0]) + feedforward, -p.max_command),
                  p.max_command)
    if not math.isfinite(command):
        command = 0.0
    out[0] = command
    out[1] = measurement[0] - reference[0]
    out[2] = feedforward
    return command
