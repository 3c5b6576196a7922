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
The sample sequence of the observer node: estimate, wait for s_k, advance, estimate again.

The EDOB gives the estimates of sample k from its state at k and the measurement of k
(``observer.output``), and then advances its state to k+1 with the same measurement and the
controller's sliding variable s_k (``observer.update``, eq. 26). ObserverSequencer orders
these steps as measurements and sliding variables arrive:

- a measurement is judged by a SampleGate (gate.py): a repeat is answered with the estimates
  already sent, a restart (or a resync) starts the observer over from its initial state;
- lockstep: the state is advanced past sample k only with s of sample k, so the run is
  deterministic; realtime: with the newest s there is when the next measurement is due;
- s of a sample already advanced past, or older, is stale and counted.

``next_step`` returns one step at a time: ``('update', sample, measurement, s)`` or
``('output', sample, stamp_ns, measurement)``; the node runs the core call of each. No rclpy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from edob_hydraulics.sequencing import gate

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    Vector = npt.NDArray[np.float64]
    # next_step's ``('update', sample, measurement, s)`` or
    # ``('output', sample, stamp_ns, measurement)``.
    Step = tuple[str, int, Vector, float] | tuple[str, int, int, Vector]

UPDATE = 'update'
OUTPUT = 'output'
STALE_SLIDING_VARIABLE = 'stale_sliding_variable'
SLIDING_HORIZON = 64


class ObserverSequencer(gate.GatedSequence):
    """
    Orders the observer's output and update steps (module docstring).

    Attributes
    ----------
    current : tuple or None
        ``(sample, stamp_ns, measurement)`` of the last estimates handed out.
    advanced : bool
        Whether the state has been moved past ``current``.

    """

    def __init__(self, settings: gate.GateSettings) -> None:
        super().__init__(settings)
        self.current: tuple[int, int, Vector] | None = None
        self.advanced = True
        self._sliding: dict[int, float] = {}        # sample -> s
        self._latest_sliding = 0.0

    def start_over(self, sample: int) -> None:
        """Void the old run's sliding variables and the current sample."""
        self._sliding = {key: value for key, value in self._sliding.items() if key == sample}
        self._latest_sliding = 0.0
        self.forget_current()

    def on_sliding_variable(self, sample: int, value: float) -> bool:
        """Take s of a sample from the controller; return False when it is stale."""
        if self.current is not None and (sample < self.current[0] or (
                sample == self.current[0] and self.advanced)):
            self.counts[STALE_SLIDING_VARIABLE] += 1
            return False
        self._sliding[sample] = value
        self._latest_sliding = value
        while len(self._sliding) > SLIDING_HORIZON:
            del self._sliding[min(self._sliding)]
        return True

    def next_step(self) -> Step | None:
        """Return the next step to run (module docstring), or None while waiting."""
        if self.current is not None and not self.advanced:
            sample, _, measurement = self.current
            value = self._sliding.pop(sample, None)
            if value is None:
                if self.lockstep or not self._pending:
                    return None   # eq. 26 needs s of this sample: wait for the controller
                value = self._latest_sliding
            for key in [key for key in self._sliding if key < sample]:
                del self._sliding[key]
            self.advanced = True
            return UPDATE, sample, measurement, value
        if not self._pending:
            return None
        sample, (stamp_ns, measurement) = self._pending.popitem(last=False)
        self.current = (sample, stamp_ns, measurement)
        self.advanced = False
        return OUTPUT, sample, stamp_ns, measurement

    def forget_current(self) -> None:
        """Drop the current sample without advancing (its estimates were not finite)."""
        self.current = None
        self.advanced = True
