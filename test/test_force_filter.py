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

"""The zero-phase low-pass of the force claims (reproduction.force_filter)."""

import math

from edob_hydraulics.reproduction import force_filter
import numpy as np
import pytest

T = 1.0e-3   # [s], the loop's sample time


def _sine(frequency, seconds=4.0):
    time = np.arange(int(round(seconds / T))) * T
    return time, np.sin(2.0 * math.pi * frequency * time)


def test_a_constant_passes_unchanged():
    """Unit gain at DC and no start transient: each pass starts from its first sample."""
    assert np.allclose(force_filter.zero_phase_lowpass(np.full(500, 3.0e4), T), 3.0e4)


@pytest.mark.parametrize('frequency', [1.0, 10.0, 40.0])
def test_the_gain_is_that_of_two_first_order_passes(frequency):
    """Away from the ends a sine comes out scaled by 1 / (1 + (f / fc)^2), in phase."""
    time, signal = _sine(frequency)
    filtered = force_filter.zero_phase_lowpass(signal, T)
    middle = slice(time.size // 4, 3 * time.size // 4)
    pole = math.exp(-2.0 * math.pi * force_filter.FORCE_FILTER_CUTOFF * T)
    # the exact discrete gain of one pass, squared (forward and backward)
    one_pass = (1.0 - pole) / abs(1.0 - pole * np.exp(-2j * math.pi * frequency * T))
    fitted = np.dot(filtered[middle], signal[middle]) / np.dot(signal[middle], signal[middle])
    assert fitted == pytest.approx(one_pass ** 2, rel=1e-3)
    continuous = 1.0 / (1.0 + (frequency / force_filter.FORCE_FILTER_CUTOFF) ** 2)
    assert fitted == pytest.approx(continuous, rel=0.05)
    # zero phase: nothing of the output is in quadrature with the input
    quadrature = np.cos(2.0 * math.pi * frequency * time)[middle]
    power = np.dot(signal[middle], signal[middle])
    assert abs(np.dot(filtered[middle], quadrature)) < 1e-3 * power


def test_a_step_is_not_moved():
    """A force jump (friction at a reversal) stays centred where it was: zero phase."""
    step = np.where(np.arange(2000) < 1000, -2500.0, 2500.0)
    filtered = force_filter.zero_phase_lowpass(step, T)
    assert filtered[999] == pytest.approx(-filtered[1000], rel=1e-6)
    assert abs(filtered[999] + filtered[1000]) < 1e-6 * 2500.0
    assert np.all(np.diff(filtered) >= -1e-9)   # first-order passes do not overshoot


def test_the_length_is_kept_and_empty_is_empty():
    assert force_filter.zero_phase_lowpass([1.0, 2.0, 3.0], T).shape == (3,)
    assert force_filter.zero_phase_lowpass([], T).size == 0


@pytest.mark.parametrize('sample_time, cutoff', [(0.0, 10.0), (T, -1.0), (T, math.nan)])
def test_invalid_settings_are_refused(sample_time, cutoff):
    with pytest.raises(ValueError, match='positive and finite'):
        force_filter.zero_phase_lowpass([1.0, 2.0], sample_time, cutoff)
