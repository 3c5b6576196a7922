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
The numerical tools of the identification: differentiator, recursions, least squares.

- ``SavitzkyGolay``: the zero-phase differentiator. A Savitzky-Golay filter fits a cubic to
  the ``2 M + 1`` samples centred on each sample by least squares and takes the fit's
  value and derivatives there. Chosen because it is zero-phase (a symmetric or
  antisymmetric FIR: no lag between a signal and its derivatives, which a backward
  difference has: half a sample in velocity, a full one in acceleration), exact for
  polynomials up to its degree (no amplitude bias on the slow motion of a multisine), and
  a linear filter whose kernel is known, so the same smoothing can be applied to both sides
  of an equation (``smooth``). For white noise its odd (velocity) and even (value,
  acceleration) kernels are orthogonal, so the noise of a velocity regressor is
  uncorrelated with that of the acceleration and pressures on the other side.
- ``bouc_wen_state``, ``first_order_lag``, ``valve_output``: the recursions of the load's
  hysteresis (Section 4's Bouc-Wen, or the Maxwell lag) and of the 2nd-order valve, each
  discretised exactly for an input held over a sample, compiled.
- ``least_squares``: linear least squares or instrumental variables, with the
  heteroscedasticity-and-autocorrelation-consistent (Newey-West) covariance: the residuals
  of a smoothed equation are correlated over the filter's window, so the textbook
  ``s^2 (X'X)^-1`` would understate the standard errors.
- ``golden``: a bounded golden-section search on a log scale, the nonlinear part of the
  separable fits (each nonlinear parameter enters through one regressor).
"""

import dataclasses
import math

from edob_hydraulics.core.jit import jit
import numpy as np

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


class SavitzkyGolay:
    """
    A cubic Savitzky-Golay filter of half-width ``half_width`` samples, sample time ``dt``.

    ``apply(signal, order)`` returns the fit's ``order``-th derivative at the samples
    ``half_width .. n - half_width - 1`` (the ``valid`` part: no edge is extrapolated).
    """

    def __init__(self, half_width, dt, degree=3):
        self.half_width = int(half_width)
        self.dt = float(dt)
        offsets = np.arange(-self.half_width, self.half_width + 1, dtype=float)
        vandermonde = offsets[:, None] ** np.arange(degree + 1)[None, :]
        pseudo = np.linalg.pinv(vandermonde)   # row j: the coefficient of offset^j
        self.kernels = [math.factorial(order) * pseudo[order] / self.dt ** order
                        for order in range(min(degree, 2) + 1)]

    def apply(self, signal, order=0):
        """Return the ``order``-th derivative (0: the smoothed value), valid part only."""
        kernel = self.kernels[order]
        return np.convolve(np.asarray(signal, dtype=float), kernel[::-1], mode='valid')

    def trim(self, signal):
        """Return the samples of ``signal`` that ``apply`` gives values for."""
        return np.asarray(signal)[self.half_width:len(signal) - self.half_width]

    def noise_gain(self, order):
        """Return the factor from white noise's std to that of the ``order``-th output."""
        return float(np.sqrt(np.sum(self.kernels[order] ** 2)))


@jit
def bouc_wen_state(velocity, dt, length, start):
    """
    Return the Bouc-Wen state z of each sample, ``z' = (v - |v| z) / delta`` (load.py).

    Exact for a velocity held over each sample: z relaxes towards sg(v) over a travel of
    ``length`` (delta).
    """
    state = np.empty(velocity.size)
    z = start
    for k in range(velocity.size):
        state[k] = z
        v = velocity[k]
        target = 1.0 if v >= 0.0 else -1.0
        z = target + (z - target) * math.exp(-abs(v) * dt / length)
    return state


@jit
def first_order_lag(signal, dt, time_constant):
    """Return the first-order lag of ``signal`` (the Maxwell damper force), from its start."""
    out = np.empty(signal.size)
    alpha = math.exp(-dt / time_constant)
    y = signal[0]
    for k in range(signal.size):
        out[k] = y
        y = alpha * y + (1.0 - alpha) * signal[k]
    return out


@jit
def valve_output(command, dt, omega, zeta, steps):
    """
    Return the spool of a 2nd-order valve (plant.py) at each sample, under held ``command``.

    RK4 with ``steps`` steps per sample, as the plant integrates it; ``omega`` 0 is a static
    valve (the spool is the command).
    """
    out = np.empty(command.size)
    if omega <= 0.0:
        for k in range(command.size):
            out[k] = command[k]
        return out
    x = command[0]
    w = 0.0
    h = dt / steps
    for k in range(command.size):
        out[k] = x
        u = command[k]
        for _ in range(steps):
            a1 = w
            b1 = omega * omega * (u - x) - 2.0 * zeta * omega * w
            a2 = w + 0.5 * h * b1
            b2 = omega * omega * (u - x - 0.5 * h * a1) - 2.0 * zeta * omega * (w + 0.5 * h * b1)
            a3 = w + 0.5 * h * b2
            b3 = omega * omega * (u - x - 0.5 * h * a2) - 2.0 * zeta * omega * (w + 0.5 * h * b2)
            a4 = w + h * b3
            b4 = omega * omega * (u - x - h * a3) - 2.0 * zeta * omega * (w + h * b3)
            x += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            w += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    return out


@dataclasses.dataclass
class Fit:
    """
    One linear fit ``y = X theta + e``.

    Attributes
    ----------
    theta, covariance, standard_error : numpy.ndarray
        The estimate, its (HAC) covariance and the square roots of its diagonal.
    residual_rms : float
        RMS of ``y - X theta``.
    samples : int
        Rows used.
    method : str
        ``least squares`` or ``instrumental variables``.

    """

    theta: np.ndarray
    covariance: np.ndarray
    standard_error: np.ndarray
    residual_rms: float
    samples: int
    method: str


def least_squares(regressors, target, instruments=None, hac_lag=0):
    """
    Return the Fit of ``target`` on ``regressors``, by IV when ``instruments`` are given.

    Parameters
    ----------
    regressors : numpy.ndarray
        ``(n, p)``.
    target : numpy.ndarray
        ``(n,)``.
    instruments : numpy.ndarray, optional
        ``(n, p)``, correlated with the regressors but not with their noise: the estimate
        ``(Z'X)^-1 Z'y`` then has no errors-in-variables bias.
    hac_lag : int
        Samples over which the residuals are correlated: the Newey-West covariance with a
        Bartlett window of that many lags (0: white residuals).

    """
    x = np.asarray(regressors, dtype=float)
    y = np.asarray(target, dtype=float)
    z = x if instruments is None else np.asarray(instruments, dtype=float)
    # Columns scaled to unit RMS, so the solve is well conditioned whatever the units.
    scale = np.sqrt(np.mean(x ** 2, axis=0))
    scale[scale == 0.0] = 1.0
    zscale = np.sqrt(np.mean(z ** 2, axis=0))
    zscale[zscale == 0.0] = 1.0
    xs, zs = x / scale, z / zscale
    cross = zs.T @ xs
    theta_s = np.linalg.solve(cross, zs.T @ y)
    residual = y - xs @ theta_s
    scores = zs * residual[:, None]
    meat = scores.T @ scores
    for lag in range(1, int(hac_lag) + 1):
        weight = 1.0 - lag / (hac_lag + 1.0)
        gamma = scores[lag:].T @ scores[:-lag]
        meat += weight * (gamma + gamma.T)
    inverse = np.linalg.inv(cross)
    covariance_s = inverse @ meat @ inverse.T
    theta = theta_s / scale
    covariance = covariance_s / np.outer(scale, scale)
    return Fit(theta=theta, covariance=covariance,
               standard_error=np.sqrt(np.maximum(np.diag(covariance), 0.0)),
               residual_rms=float(np.sqrt(np.mean(residual ** 2))), samples=int(y.size),
               method='least squares' if instruments is None else 'instrumental variables')


def golden(cost, low, high, tolerance=0.01, log=True):
    """
    Return ``(argument, cost)`` of the least ``cost`` within ``[low, high]``: golden section.

    On a log scale with ``log`` (the parameter's relative precision is ``tolerance``). A
    coarse grid of 9 points first picks the bracket, so a cost with a few local minima
    finds the best of them.
    """
    forward = np.log if log else (lambda value: value)
    backward = np.exp if log else (lambda value: value)
    a, b = forward(low), forward(high)
    grid = np.linspace(a, b, 9)
    costs = [cost(backward(point)) for point in grid]
    best = int(np.argmin(costs))
    a, b = grid[max(best - 1, 0)], grid[min(best + 1, grid.size - 1)]
    c, d = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    fc, fd = cost(backward(c)), cost(backward(d))
    while abs(b - a) > (tolerance if log else tolerance * abs(b)):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - GOLDEN * (b - a)
            fc = cost(backward(c))
        else:
            a, c, fc = c, d, fd
            d = a + GOLDEN * (b - a)
            fd = cost(backward(d))
    found = [(costs[best], backward(grid[best])), (fc, backward(c)), (fd, backward(d))]
    value, argument = min(found)
    return float(argument), float(value)
