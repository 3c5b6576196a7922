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

"""Stability margins (core/margins.py) and ``edob-sim margins`` (cli/sim.py, margins_report)."""

import json
import math
import os

from edob_hydraulics import margins_report
from edob_hydraulics.cli import sim
from edob_hydraulics.core import config, margins, plant, simulation
import numpy as np
import pytest

SAMPLE_TIME = 1.0e-3   # [s]
TWO_PI = 2.0 * math.pi


@pytest.fixture(scope='module')
def rig_values():
    """Return the rig profile's parameters."""
    return config.load_parameters(config.profile_file('rig'))


def hertz(omega):
    """Return an angular frequency [rad/s] in Hz."""
    return omega / TWO_PI


# -- The hydraulic natural frequency -------------------------------------------------------

def test_natural_frequency_of_the_rig_over_the_visited_stroke(rig_values):
    # The reviewer's "about 72 Hz" at 0.05 m with the rig's oil (beta_e 0.7 GPa): given to
    # two figures, so within 1 Hz. Over 0.05-0.30 m it falls all the way, to 42.3 Hz at
    # 0.30 m; the reviewer's 39 Hz is the least over the whole stroke (40.0 Hz at 0.44 m,
    # outside the visited range), within 3 %: docs/MARGINS.md.
    params = plant.plant_params(rig_values)
    visited = np.linspace(0.05, 0.30, 251)
    frequency = hertz(margins.hydraulic_natural_frequency(params, visited))
    assert frequency[0] == pytest.approx(72.0, abs=1.0)
    assert np.all(np.diff(frequency) < 0.0)
    assert frequency[-1] == pytest.approx(42.3, abs=0.1)
    position, least = margins.natural_frequency_minimum(params)
    assert hertz(least) == pytest.approx(39.0, rel=0.03)
    assert 0.30 < position < params.stroke


def test_natural_frequency_minimum_is_where_the_volumes_say(rig_values):
    params = plant.plant_params(rig_values)
    stroke = np.linspace(0.0, params.stroke, 70001)
    frequency = margins.hydraulic_natural_frequency(params, stroke)
    position, least = margins.natural_frequency_minimum(params)
    assert stroke[np.argmin(frequency)] == pytest.approx(position, abs=1.0e-4)
    assert least == pytest.approx(frequency.min(), rel=1.0e-9)
    assert np.all(frequency >= least * (1.0 - 1.0e-12))
    # omega_h^2 is proportional to the bulk modulus: the rig's oil is 0.7 of Table 1's.
    nominal = plant.plant_params(config.load_parameters())
    ratio = margins.hydraulic_natural_frequency(params, 0.2) / \
        margins.hydraulic_natural_frequency(nominal, 0.2)
    assert ratio == pytest.approx(math.sqrt(0.7), rel=1.0e-12)


# -- A loop whose margins are known --------------------------------------------------------

def integrator_loop(kt):
    """
    Return the ``run`` of ``L(z) = kt / (z (z - 1))``: an integrator behind one sample's delay.

    The plant ``y+ = y + kt u_held`` with ``u_held`` the previous sample's command, the
    controller ``c = -y``; the command gain and the added delay line act as in core.margins.
    """
    def run(injection, gain=1.0, added_delay=0, centre=0):
        size = len(injection)
        applied, returned = np.empty(size), np.empty(size)
        output, held = 0.0, 0.0
        line = [0.0] * added_delay
        for k in range(size):
            returned[k] = -output
            valve = gain * returned[k] + injection[k]
            applied[k] = valve
            if added_delay:
                slot = k % added_delay
                valve, line[slot] = line[slot], valve
            output += kt * held
            held = valve
        return applied, returned
    return run


def analytic_margins(kt):
    """
    Return the margins of ``kt / (z (z - 1))`` at ``z = exp(j theta)``, theta = w T.

    ``|L| = kt / (2 sin(theta / 2))``, ``arg L = -3 theta / 2 - pi / 2``: the phase crossover
    at theta = pi / 3 with GM = 1 / kt, the gain crossover at theta_c = 2 asin(kt / 2) with
    PM = pi / 2 - 3 asin(kt / 2); the closed loop ``kt / (z^2 - z + kt)``, unstable for
    ``gain kt > 1`` (its poles' modulus is sqrt(gain kt)).
    """
    crossover = 2.0 * math.asin(kt / 2.0)
    margin = math.pi / 2.0 - 3.0 * math.asin(kt / 2.0)
    theta = np.linspace(1.0e-4, math.pi, 2000001)
    z = np.exp(1j * theta)
    closed = np.abs(kt / (z * z - z + kt))
    bandwidth = theta[np.argmax(closed < margins.HALF_POWER)]
    return {'crossover_hz': crossover / (TWO_PI * SAMPLE_TIME),
            'phase_margin_deg': math.degrees(margin),
            'phase_crossover_hz': 1.0 / (6.0 * SAMPLE_TIME), 'gain_margin': 1.0 / kt,
            'delay_samples': margin / crossover,
            'bandwidth_hz': bandwidth / (TWO_PI * SAMPLE_TIME)}


@pytest.mark.parametrize('kt', [0.2, 0.6])
def test_estimated_margins_of_a_known_loop(kt):
    run = integrator_loop(kt)
    period = 500
    bins = margins.excited_bins(period, SAMPLE_TIME)
    injection = margins.multisine(period, bins, amplitude=1.0e-3,
                                  periods=1 + margins.AVERAGED_PERIODS)
    applied, returned = run(injection)
    frequencies = bins / (period * SAMPLE_TIME)
    response = margins.loop_transfer(applied, returned, period, bins)
    exact = kt / (np.exp(1j * TWO_PI * frequencies * SAMPLE_TIME)
                  * (np.exp(1j * TWO_PI * frequencies * SAMPLE_TIME) - 1.0))
    assert np.allclose(response, exact, rtol=1.0e-9)     # a linear loop: L itself
    found = margins.margins_of(frequencies, response)
    expected = analytic_margins(kt)
    # Tolerances of the interpolation between excited bins (about 10 % apart).
    assert found.phase_margin_deg == pytest.approx(expected['phase_margin_deg'], abs=0.5)
    assert found.crossover_frequency_hz == pytest.approx(expected['crossover_hz'], rel=0.01)
    assert found.gain_margin == pytest.approx(expected['gain_margin'], rel=0.01)
    assert found.phase_crossover_frequency_hz == pytest.approx(expected['phase_crossover_hz'],
                                                               rel=0.01)
    assert found.delay_margin_s / SAMPLE_TIME == pytest.approx(expected['delay_samples'],
                                                               rel=0.02)
    assert found.bandwidth_hz == pytest.approx(expected['bandwidth_hz'], rel=0.02)
    assert found.gain_margin_db == pytest.approx(20.0 * math.log10(1.0 / kt), abs=0.1)


def test_empirical_margins_of_a_known_loop():
    kt = 0.2
    run = integrator_loop(kt)
    expected = analytic_margins(kt)

    def unstable(gain, delay):
        return margins.unstable(run, gain, delay, settle=50, watch=2000, window=100)

    assert not unstable(1.0, 0)
    gain = margins.smallest_unstable_gain(lambda g: unstable(g, 0))
    assert gain == pytest.approx(expected['gain_margin'], rel=2.0 * margins.GAIN_TOLERANCE)
    assert gain > expected['gain_margin']   # the bracket's unstable end
    delay = margins.smallest_unstable_delay(lambda n: unstable(1.0, n))
    assert delay == math.ceil(expected['delay_samples'])   # 6.34 samples: 7 unstable


def test_growth_criterion():
    decaying = np.exp(-np.arange(1000) / 200.0) * np.sin(np.arange(1000))
    assert not margins.grows(decaying, 0, 100)
    assert margins.grows(decaying[::-1].copy(), 0, 100)
    assert margins.grows(np.array([0.0, 1.0, np.nan, 0.0]), 0, 1)


# -- The package's loop --------------------------------------------------------------------

def test_loop_is_the_simulators_loop(rig_values):
    # No injection, gain 1, no added delay: the very run of simulation.simulate, to the bit.
    hold = 0.2
    values = dict(margins.ideal_values(rig_values), **{
        'trajectory.kind': 'point_to_point', 'trajectory.start_position': hold,
        'trajectory.goal_position': hold, 'initial_position': hold})
    samples = 300
    run = margins.passing_loop(values, 'edobnc', hold, speed=0.0)
    applied, returned = run(np.zeros(samples))
    simulated = simulation.simulate(values, 'edobnc', samples * SAMPLE_TIME)
    assert np.array_equal(returned, simulated['valve_command'])
    assert np.array_equal(applied, returned)


def test_paper_gains_of_edobnc_on_the_rig(rig_values):
    point, frequencies, response = margins.point_margins(
        margins.ideal_values(rig_values), 'edobnc', 0.30)
    found = point.margins
    assert point.stable
    assert found.phase_margin_deg > margins.ADMITTED_PHASE_MARGIN_DEG
    assert found.gain_margin > 1.0
    # The loop's crossover lies below the hydraulic natural frequency, its phase crossover
    # above it (the valve, the delay and the oil column's resonance take the phase).
    assert found.crossover_frequency_hz < point.hydraulic_frequency_hz
    assert found.phase_crossover_frequency_hz > point.hydraulic_frequency_hz
    # The empirical margins agree with the estimated ones: the gain within 25 % (the
    # nonlinear plant, the growth criterion's finite span), the delay within a sample.
    assert point.empirical_gain > 1.0
    assert point.empirical_gain == pytest.approx(found.gain_margin, rel=0.25)
    samples = found.delay_margin_s / SAMPLE_TIME
    assert samples - 1.0 <= point.empirical_delay_samples <= samples + 1.0
    assert frequencies.shape == response.shape


def test_loop_margins_refuses_a_position_outside_the_stroke(rig_values):
    with pytest.raises(ValueError, match='not inside the stroke'):
        margins.loop_margins(rig_values, 'edobnc', positions=(0.9,), empirical=False)
    with pytest.raises(ValueError, match='unknown controller'):
        margins.loop_margins(rig_values, 'nope', positions=(0.2,), empirical=False)


def test_visited_positions_are_the_slow_references_range():
    positions = margins.visited_positions(config.load_parameters())
    assert positions[0] == pytest.approx(0.05)
    assert positions[-1] == pytest.approx(0.30)
    assert len(positions) == margins.OPERATING_POINTS


# -- edob-sim margins ----------------------------------------------------------------------

@pytest.mark.parametrize('argv, reason', [
    (['--controller', 'nope'], "invalid choice: 'nope'"),
    (['--controller', 'edobnc', '--profile', 'nope'], "unknown profile 'nope'"),
    (['--controller', 'edobnc', '--set', 'cylinder.nope=1.0'], 'unknown parameter'),
])
def test_cli_bad_argument_is_one_line_and_status_2(capsys, argv, reason):
    status = sim.main(['margins'] + argv)
    captured = capsys.readouterr()
    assert status == 2
    assert captured.out == ''
    lines = captured.err.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith('edob-sim: error: ')
    assert reason in lines[0]


def test_cli_writes_margins_and_figure(tmp_path, capsys):
    out = str(tmp_path / 'margins')
    status = sim.main(['margins', '--controller', 'edobnc', '--profile', 'rig',
                       '--no-empirical', '--out', out])
    captured = capsys.readouterr()
    assert status == 0
    assert 'PM [deg]' in captured.out and 'admitted' in captured.out
    assert sorted(os.listdir(out)) == [margins_report.MARGINS_FILE,
                                       margins_report.MARGINS_FIGURE]
    with open(os.path.join(out, margins_report.MARGINS_FILE), encoding='utf-8') as stream:
        written = json.load(stream)
    assert written['controller'] == 'edobnc'
    assert written['admitted'] is True
    assert written['computation_delay_samples'] == 1
    assert [row['position_m'] for row in written['points']] == pytest.approx(
        [0.05, 0.1125, 0.175, 0.2375, 0.30])
    assert all(row['empirical_gain'] is None for row in written['points'])
    assert written['worst']['phase_margin_deg']['value'] >= 30.0
