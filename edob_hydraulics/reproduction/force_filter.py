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
The zero-phase low-pass through which the force claims see F_l^, F_l and F_d (Figs. 17, 20).

The paper's force figures show slow, smooth traces; the raw signals of a run carry what the
figures cannot show: the rig's pressure noise and 16-bit steps in F_d, and the 1 ms
corrections of the observer in F_l^. The force claims (11, 19) are decided on the signals
after FORCE_FILTER_CUTOFF and reported beside the raw ones.

The filter is a first-order discrete low-pass, pole ``a = exp(-2 pi fc T)`` (the exact
mapping of the continuous pole), run forward and then backward over the record: zero
phase, so a force jump at a velocity reversal stays where it is, and magnitude
``1 / (1 + (f / fc)^2)`` in total (second order, -6 dB at fc). Each pass starts from the
sample it starts at, so a record that begins or ends at a constant has no start transient.
numpy and the standard library only.
"""

import math

import numpy as np

FORCE_FILTER_CUTOFF = 10.0   # [Hz]: Figs. 17, 20 show forces of a 0.1 Hz reference
FORCE_FILTER_TEXT = (f'zero-phase low-pass at {FORCE_FILTER_CUTOFF:g} Hz (first order, '
                     'forward and backward: -6 dB at the cutoff)')


def _first_order_pass(values, pole):
    """Return ``y[k] = a y[k-1] + (1 - a) x[k]``, ``y[-1] = x[0]``, over ``values`` (a list)."""
    gain = 1.0 - pole
    state = values[0]
    result = []
    for value in values:
        state = pole * state + gain * value
        result.append(state)
    return result


def zero_phase_lowpass(signal, sample_time, cutoff=FORCE_FILTER_CUTOFF):
    """
    Return ``signal`` low-passed at ``cutoff`` [Hz] forward and backward (zero phase).

    Parameters
    ----------
    signal : array_like
        Samples, evenly spaced by ``sample_time``.
    sample_time : float
        Sample spacing [s], positive.
    cutoff : float
        Corner frequency of each first-order pass [Hz], positive.

    Returns
    -------
    numpy.ndarray
        The filtered samples (float), as many as given; an empty signal gives an empty one.

    Raises
    ------
    ValueError
        ``sample_time`` or ``cutoff`` is not positive and finite.

    """
    for name, value in (('sample_time', sample_time), ('cutoff', cutoff)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f'{name} must be positive and finite, not {value!r}')
    values = np.asarray(signal, dtype=float)
    if values.size == 0:
        return values.copy()
    pole = math.exp(-2.0 * math.pi * cutoff * sample_time)
    forward = _first_order_pass(values.tolist(), pole)
    backward = _first_order_pass(forward[::-1], pole)
    return np.array(backward[::-1])
