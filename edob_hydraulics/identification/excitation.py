"""
An excitation reference that identifies well: a multisine within the stroke.

A hydraulics engineer commissioning a rig runs a reference that moves the rod through a
range of speeds in both directions, with many reversals, within the stroke and without
saturating the valve. This module writes such a reference as a trajectory CSV
(``trajectory.kind: csv``, columns time, position, velocity, acceleration, jerk), which the
controllers and edob-sim take as they are: a sum of sines with Schroeder phases (low crest
factor), frequencies spread logarithmically, each component's velocity amplitude the same,
so every speed band is visited. It starts and ends at rest at its centre (a raised-cosine
fade of ``fade`` seconds), so a run that starts at the centre needs no start blend.

Run ``python -m edob_hydraulics.identification.excitation OUT.csv [--duration S]`` to write
one.
"""

import argparse
import math
import sys

import numpy as np

DEFAULT_FREQUENCIES = (0.15, 0.31, 0.63, 1.1, 1.9, 3.1)   # [Hz], about log-spaced
DEFAULT_SPEED = 0.022       # [m/s] velocity amplitude of each component
DEFAULT_CENTRE = 0.3        # [m] within the 0.7 m stroke
DEFAULT_FADE = 1.0          # [s] raised-cosine fade in and out


def multisine(times, centre=DEFAULT_CENTRE, frequencies=DEFAULT_FREQUENCIES,
              speed=DEFAULT_SPEED, fade=DEFAULT_FADE):
    """
    Return ``(n, 4)`` position, velocity, acceleration, jerk of the multisine at ``times``.

    Parameters
    ----------
    times : numpy.ndarray
        [s], from 0.
    centre : float
        [m] the position it oscillates about.
    frequencies : sequence of float
        [Hz] the components.
    speed : float
        [m/s] each component's velocity amplitude (position amplitude speed / (2 pi f)).
    fade : float
        [s] the raised-cosine fade at the start and the end (0: none).

    """
    times = np.asarray(times, dtype=float)
    count = len(frequencies)
    # Schroeder phases: a low crest factor for equal amplitudes.
    phases = [-math.pi * k * (k + 1) / count for k in range(count)]
    derivatives = np.zeros((times.size, 4))
    for frequency, phase in zip(frequencies, phases):
        omega = 2.0 * math.pi * frequency
        amplitude = speed / omega
        argument = omega * times + phase
        derivatives[:, 0] += amplitude * (np.sin(argument) - math.sin(phase))
        derivatives[:, 1] += amplitude * omega * np.cos(argument)
        derivatives[:, 2] -= amplitude * omega ** 2 * np.sin(argument)
        derivatives[:, 3] -= amplitude * omega ** 3 * np.cos(argument)
    window = _fade_window(times, fade)
    # The product rule on the fade window w(t) and the sum s(t): (w s)' = w' s + w s', ...
    result = np.zeros_like(derivatives)
    for order in range(4):
        for inner in range(order + 1):
            result[:, order] += math.comb(order, inner) * window[:, order - inner] * \
                derivatives[:, inner]
    result[:, 0] += centre
    return result


def _fade_window(times, fade):
    """Return ``(n, 4)`` the fade window and its first three derivatives."""
    window = np.zeros((times.size, 4))
    window[:, 0] = 1.0
    if fade <= 0.0 or times.size == 0:
        return window
    end = times[-1]
    for edge, sign in ((times, 1.0), (end - times, -1.0)):
        inside = edge < fade
        phase = math.pi * edge[inside] / fade
        rate = math.pi / fade
        window[inside, 0] *= 0.5 - 0.5 * np.cos(phase)
        # the other edge is flat (1) wherever this one acts, so the derivatives add
        window[inside, 1] = sign * 0.5 * rate * np.sin(phase)
        window[inside, 2] = 0.5 * rate ** 2 * np.cos(phase)
        window[inside, 3] = -sign * 0.5 * rate ** 3 * np.sin(phase)
    return window


def write_csv(path, duration, sample_time=0.001, **kwargs):
    """Write the multisine (``multisine(**kwargs)``) as a trajectory CSV; return ``path``."""
    times = np.arange(int(round(duration / sample_time)) + 1) * sample_time
    table = multisine(times, **kwargs)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('# multisine excitation (edob_hydraulics.identification.excitation)\n')
        stream.write('time,position,velocity,acceleration,jerk\n')
        for time, row in zip(times, table):
            stream.write(f'{time:.6f},' + ','.join(repr(float(v)) for v in row) + '\n')
    return path


def main(argv=None):
    """Write an excitation CSV (the module docstring); return the exit status."""
    parser = argparse.ArgumentParser(prog='python -m edob_hydraulics.identification.excitation',
                                     description='Write a multisine excitation trajectory CSV.')
    parser.add_argument('out', help='the CSV to write')
    parser.add_argument('--duration', type=float, default=60.0, help='[s] (default 60)')
    parser.add_argument('--centre', type=float, default=DEFAULT_CENTRE, help='[m]')
    parser.add_argument('--speed', type=float, default=DEFAULT_SPEED,
                        help='[m/s] velocity amplitude of each component')
    args = parser.parse_args(argv)
    if not (math.isfinite(args.duration) and 0.0 < args.duration <= 3600.0):
        parser.error('--duration must be within (0, 3600] s')
    write_csv(args.out, args.duration, centre=args.centre, speed=args.speed)
    return 0


if __name__ == '__main__':
    sys.exit(main())
