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
The load from the force balance: damping b1, b2, Coulomb friction, its band, hysteresis.

Eq. 1 (docs/MODEL.md section 1) with the true load of core/load.py::

    y = A1 P1 - A2 P2 - m x''  =  F_l
    F_l = b1 sg(v) v^2 - b2 sg(-v) v^2 + Fc tanh(v / v_band) + H z(delta)   (Bouc-Wen)
    F_l = M_tau[b1 sg(v) v^2 - b2 sg(-v) v^2] + Fc tanh(v / v_band)          (Maxwell)

with z the Bouc-Wen state of travel constant delta and M_tau the first-order lag of the
Maxwell damper (time constant tau). For fixed nonlinear parameters (v_band, and delta or
tau) F_l is linear in (b1, b2, Fc, H) and in a constant force offset F0 (transducer
offsets, a weight), so the fit is separable: linear least squares inside a bounded
golden-section search over the nonlinear ones (numerics.golden), whose cost is the linear
fit's residual.

Signals: x, v = x', x'' from the position by the cubic Savitzky-Golay differentiator
(numerics.SavitzkyGolay), P1, P2 smoothed by the same filter (both sides of the equation
filtered alike). m, A1 and A2 are the cylinder's (the params file's): known geometry, not
fitted (the acceleration as a regressor would bring its own errors in variables).

Errors in variables: the velocity regressors are computed from the noisy position, which
would bias a plain least squares. The estimate is instrumental variables: the instruments
are the same regressors computed from the velocity one window earlier (``lag`` samples,
more than the filter's width), whose noise is independent of the noise in the regressors
and in y (white position and pressure noise) while the motion they follow is the same.
The plain least squares is kept beside it (``ols``) as a check. The standard errors are
Newey-West (numerics.least_squares), the residuals being correlated over the window.
"""

import dataclasses
import math

from edob_hydraulics.identification import numerics
import numpy as np

BOUC_WEN = 'bouc_wen'
MAXWELL = 'maxwell'
MODELS = (BOUC_WEN, MAXWELL)
HALF_WIDTH = 0.020        # [s] half-width of the differentiator (41 samples at 1 kHz)
SOURCE = 'force balance (eq. 1), instrumental variables; nonlinear: golden section'
BAND_RANGE = (1.0e-4, 2.0e-2)           # [m/s] friction band searched
LENGTH_RANGE = (2.0e-4, 2.0e-2)         # [m] Bouc-Wen delta searched
TIME_CONSTANT_RANGE = (5.0e-4, 0.2)     # [s] Maxwell tau searched
NAMES = {BOUC_WEN: ('damping_extend', 'damping_retract', 'coulomb_friction',
                    'hysteresis_force', 'force_offset'),
         MAXWELL: ('damping_extend', 'damping_retract', 'coulomb_friction', 'force_offset')}
UNITS = {'damping_extend': 'N s^2/m^2', 'damping_retract': 'N s^2/m^2',
         'coulomb_friction': 'N', 'hysteresis_force': 'N', 'force_offset': 'N',
         'friction_velocity_band': 'm/s', 'hysteresis_length': 'm',
         'maxwell_time_constant': 's'}


@dataclasses.dataclass
class Signals:
    """The differentiated signals of one segment: v, y = A1 P1 - A2 P2 - m x'' and the lag."""

    velocity: np.ndarray
    force: np.ndarray
    instrument_velocity: np.ndarray
    dt: float
    smoother: object


def prepare(segment, geometry, half_width=HALF_WIDTH):
    """
    Return the Signals of ``segment`` for the load's fit.

    ``geometry`` has ``mass``, ``piston_area``, ``annulus_area`` (the params file's).
    The first ``lag`` samples (the instruments' history) are left out.
    """
    dt = segment.sample_time
    half = max(3, int(round(half_width / dt)))
    filter_ = numerics.SavitzkyGolay(half, dt)
    velocity = filter_.apply(segment.position, 1)
    acceleration = filter_.apply(segment.position, 2)
    driving = (geometry['piston_area'] * filter_.apply(segment.piston_pressure)
               - geometry['annulus_area'] * filter_.apply(segment.rod_pressure))
    force = driving - geometry['mass'] * acceleration
    lag = 2 * half + 1
    return Signals(velocity=velocity[lag:], force=force[lag:],
                   instrument_velocity=velocity[:-lag], dt=dt, smoother=filter_)


def _damping(velocity):
    positive = velocity >= 0.0
    square = velocity * velocity
    return np.where(positive, square, 0.0), -np.where(positive, 0.0, square)


def regressors(model, velocity, dt, band, shape):
    """
    Return the ``(n, p)`` regressors of ``model`` at ``velocity`` (NAMES[model] order).

    ``shape`` is delta [m] (Bouc-Wen) or tau [s] (Maxwell).
    """
    extend, retract = _damping(velocity)
    friction = np.tanh(velocity / band)
    ones = np.ones(velocity.size)
    if model == BOUC_WEN:
        z = numerics.bouc_wen_state(velocity, dt, shape, 0.0)
        return np.column_stack([extend, retract, friction, z, ones])
    return np.column_stack([numerics.first_order_lag(extend, dt, shape),
                            numerics.first_order_lag(retract, dt, shape), friction, ones])


@dataclasses.dataclass
class LoadFit:
    """
    The load's fit of one hysteresis model.

    Attributes
    ----------
    model : str
        BOUC_WEN or MAXWELL.
    values, standard_errors : dict
        ``{name: value}`` of the linear parameters (NAMES) and of the nonlinear ones
        (``friction_velocity_band`` and ``hysteresis_length`` or ``maxwell_time_constant``).
    ols : dict
        The plain least-squares values of the linear parameters, at the same nonlinear ones.
    residual_rms : float
        [N] of the force balance on the fitted data.
    fit : numerics.Fit
        The IV fit.

    """

    model: str
    values: dict
    standard_errors: dict
    ols: dict
    residual_rms: float
    fit: object
    samples: int

    def predict(self, velocity, dt):
        """Return F_l [N] of the fitted load along ``velocity`` (from rest, no offset)."""
        x = regressors(self.model, velocity, dt, self.values['friction_velocity_band'],
                       self._shape())
        theta = np.array([self.values[name] for name in NAMES[self.model]])
        theta[-1] = 0.0
        return x @ theta

    def _shape(self):
        return self.values['hysteresis_length' if self.model == BOUC_WEN
                           else 'maxwell_time_constant']


def smoothed_regressors(signals, model, band, shape, velocity=None):
    """
    Return the regressors along ``velocity`` (the signals' own by default), smoothed.

    The left side of the balance is the smoothed pressures and the filter's acceleration:
    a jump of the load (friction at a reversal) reaches it smeared over the filter's
    window. The regressors get the same smoothing, so both sides see the same jump (the
    friction band is not widened by the filter).
    """
    velocity = signals.velocity if velocity is None else velocity
    columns = regressors(model, velocity, signals.dt, band, shape)
    return np.column_stack([signals.smoother.apply(column) for column in columns.T])


def _stack(signals_list, model, band, shape, instruments):
    xs, zs, ys = [], [], []
    for signals in signals_list:
        xs.append(smoothed_regressors(signals, model, band, shape))
        if instruments:
            zs.append(smoothed_regressors(signals, model, band, shape,
                                          signals.instrument_velocity))
        ys.append(signals.smoother.trim(signals.force))
    return (np.concatenate(xs), np.concatenate(ys),
            np.concatenate(zs) if instruments else None)


def fit(signals_list, model, hac_lag):
    """
    Return the LoadFit of ``model`` to the Signals of one or more segments.

    The nonlinear parameters are found by golden section on the IV residual, band and shape
    in turn (two passes); their standard errors come from the curvature of the residual
    sum of squares (numerical second derivative in log space, scaled by the linear fit's
    variance per degree of freedom and the HAC inflation of the linear parameters).
    """
    shape_range = LENGTH_RANGE if model == BOUC_WEN else TIME_CONSTANT_RANGE

    def cost(band, shape):
        x, y, z = _stack(signals_list, model, band, shape, instruments=True)
        return numerics.least_squares(x, y, instruments=z).residual_rms

    band, shape = 1.0e-3, math.sqrt(shape_range[0] * shape_range[1])
    for _ in range(2):
        shape, _ = numerics.golden(lambda value: cost(band, value), *shape_range)
        band, best = numerics.golden(lambda value: cost(value, shape), *BAND_RANGE)
    x, y, z = _stack(signals_list, model, band, shape, instruments=True)
    main = numerics.least_squares(x, y, instruments=z, hac_lag=hac_lag)
    plain = numerics.least_squares(x, y)
    names = NAMES[model]
    values = dict(zip(names, main.theta.tolist()))
    errors = dict(zip(names, main.standard_error.tolist()))
    shape_name = 'hysteresis_length' if model == BOUC_WEN else 'maxwell_time_constant'
    white = numerics.least_squares(x, y, instruments=z)
    inflation = float(np.median(main.standard_error / np.maximum(white.standard_error,
                                                                 1e-300)))
    for name, value, other in (('friction_velocity_band', band, None),
                               (shape_name, shape, None)):
        values[name] = value
        errors[name] = _curvature_error(
            lambda v: cost(v, shape) if name == 'friction_velocity_band' else cost(band, v),
            value, main.residual_rms, main.samples, len(names)) * inflation
    return LoadFit(model=model, values=values, standard_errors=errors,
                   ols=dict(zip(names, plain.theta.tolist())),
                   residual_rms=main.residual_rms, fit=main, samples=main.samples)


def _curvature_error(cost, value, rms, samples, parameters, step=0.05):
    """
    Return the standard error of a nonlinear parameter from the curvature of the RSS.

    RSS(theta) = n rms(theta)^2; near the minimum RSS = RSS0 + (d theta)^2 / (2 var) sigma^2
    ... so var = 2 sigma^2 / RSS'' with sigma^2 = RSS0 / (n - p), in log space (relative).
    An RSS that does not curve upwards gives inf: the parameter is not identified.
    """
    n = samples
    rss = [n * cost(value * math.exp(k * step)) ** 2 for k in (-1, 0, 1)]
    curvature = (rss[0] - 2.0 * rss[1] + rss[2]) / step ** 2
    if not curvature > 0.0:
        return math.inf
    sigma2 = n * rms ** 2 / max(n - parameters - 2, 1)
    return value * math.sqrt(2.0 * sigma2 / curvature)


def validation_rms(load_fit, signals_list):
    """Return [N] the RMS of the force balance's residual on held-out Signals."""
    residuals = []
    for signals in signals_list:
        x = smoothed_regressors(signals, load_fit.model,
                                load_fit.values['friction_velocity_band'], load_fit._shape())
        theta = np.array([load_fit.values[name] for name in NAMES[load_fit.model]])
        residuals.append(signals.smoother.trim(signals.force) - x @ theta)
    residual = np.concatenate(residuals)
    return float(np.sqrt(np.mean(residual ** 2)))
