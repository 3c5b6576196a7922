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
The control laws, the controller table (``table``) and the loop description (``loop``).

A law module provides (``table.law_module`` returns them as a ``Law``, with the defaults of
the optional ones filled in):

- ``FIELDS``: the names of the internals ``control`` writes, starting with ``valve_command``
  and ``tracking_error`` (x1 - xd); they are the controller-state message's fields;
- ``UNITS``: ``{field: SI unit}`` of every field;
- ``build_params(values)``: its parameter NamedTuple from validated flat parameters (raises
  ParameterError for a combination that is invalid);
- ``control(measurement, estimates, reference, state, p, out)``: compiled (core.jit); one
  sample: returns the valve command [V], writes FIELDS into ``out`` and advances ``state``;

and, where it differs from the default:

- ``SLIDING_VARIABLE``: the index in FIELDS of the sliding variable s that the observer's
  eq. 26 needs (default None: the law cannot run with the observer);
- ``NOMINAL_MODEL``: whether its parameters carry the nominal model (model.NOMINAL_MODEL),
  so that its node declares those parameters (default False);
- ``initial_state(values, initial_velocity)``: its state array (default: empty);
- ``WHILE_HELD``: what its state does while the valve is held and does not follow the law
  (e-stop, trip, bridge inactive; sequencing/bumpless.py): ``'restart'`` from
  ``initial_state`` every sample (default), or ``'freeze'`` at its value when the hold
  began (an integrator: anti-windup);
- ``estimates(values)``: ``{metric name: (field, (low, high) or None)}`` of the estimates it
  adapts itself, for the metrics' boundedness check (default: none; an observer's come from
  the observer).
"""

from edob_hydraulics.core.laws.table import (BUILTIN, Controller, controller, CONTROLLERS,
                                             HOLD_FREEZE, HOLD_RESTART, label, Law,
                                             law_module, names, node_entry, nodes,
                                             OBSERVER_CONFIGURATIONS, register, unregister)

__all__ = ['BUILTIN', 'Controller', 'controller', 'CONTROLLERS', 'HOLD_FREEZE', 'HOLD_RESTART',
           'label', 'Law', 'law_module', 'names', 'node_entry', 'nodes',
           'OBSERVER_CONFIGURATIONS', 'register', 'unregister']
