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
The valve and the hydraulics from the pressure equations (eqs. 2-3 with 5-6 and 9).

With V1 = V01 + A1 x and V2 = V02 - A2 x (eq. 9's h1 = be / V1, h2 = be / V2) and the
spool u_s that the valve makes of the command::

    V1 P1' = be [ -A1 v - Ct (P1 - P2) + kq1 u_s g1(P1, u_s) ]
    V2 P2' = be [  A2 v + Ct (P1 - P2) - kq2 u_s g2(P2, u_s) ]

Both are linear in theta = (be, be Ct, be kq1, be kq2), stacked into one least squares
(shared be and Ct). The spool is the valve model applied to the recorded command:
``u_s = V(dz(u_k-d - u0))``: a computation delay of d samples, the null bias u0, the
deadband (overlap) half-width u_db (no flow within it, then linear), and the 2nd-order valve
of plant.py with natural frequency w_n (damping ratio fixed at 0.7, the usual fit of a
servo valve, which the data of a closed loop hardly separate from w_n). These enter
nonlinearly: each is searched (the delay over 0..3 samples, the others by bounded golden
section) for the least residual of the linear fit (separable least squares).

Signals: P1', P2' and v by the cubic Savitzky-Golay differentiator, every regressor
smoothed by the same filter, so that the equations hold for the filtered signals as well
(up to their nonlinear terms). Two half-widths: 5 ms to find the valve's delay and
bandwidth (fast: a longer window smears them), then 20 ms for the null bias, the deadband
and the hydraulics, which a short window biases: it lets the pressures' noise and
quantisation into the regressors (errors in variables, which the instruments reduce but do
not remove). Measured on the rig profile with its noise, 20 s of multisine: 5 ms alone gave
be 1.3 % low, Ct 80 % high and a null bias of 6 mV that is not there; 20 ms gave 0.1 %,
1 % and 0.5 mV, but a 20 ms window alone no longer finds the one-sample delay. Both
together, on 60 s: be 1 % low, Ct 6 % high, kq within 0.5 %, the delay found, no null
bias reported. The standard errors (Newey-West, or the batch means of five blocks where
larger) are statistical only: those systematic errors are several of them. Samples within
3 % of Pt or Ps are left out (where plant_sim's clamp or a real relief valve acts, the
equations do not hold). The instruments are the regressors one
window earlier (numerics.least_squares), as for the load.

Identifiability, judged from the data and reported instead of a number: leakage Ct when its
estimate is within two standard errors of zero or below zero (with the valve centred or a
small pressure difference its flow is below the noise), the valve's bandwidth when the best
w_n is at the bound of the search (the valve is faster than the data resolve), the null
bias within two standard errors of zero, the deadband below one.
"""

import dataclasses
import math

from edob_hydraulics.identification import numerics
import numpy as np

HALF_WIDTH = 0.005            # [s] of the differentiator the valve's dynamics are found with
STATIC_HALF_WIDTH = 0.020     # [s] of the one for the hydraulics and the static valve
SOURCE = 'pressure equations (eqs. 2-3, 5-6, 9), instrumental variables; valve: golden section'
PRESSURE_MARGIN = 0.03        # fraction of Ps - Pt kept away from either limit
DELAYS = (0, 1, 2, 3)         # [samples] computation delay searched
FREQUENCY_RANGE = (2.0 * math.pi * 10.0, 2.0 * math.pi * 400.0)   # [rad/s] w_n searched
STATIC_ABOVE = 0.95           # a best w_n this close to the top (log) is a static valve
DAMPING_RATIO = 0.7
BIAS_RANGE = 0.5              # [V] null bias searched within +-
DEADBAND_RANGE = (1.0e-4, 1.0)    # [V] deadband half-width searched
VALVE_STEPS = 10              # RK4 steps per sample of the valve model
BLOCKS = 5                    # contiguous blocks of the batch-means standard errors
MIN_BLOCK_ROWS = 400          # rows a block needs, else no batch-means errors


@dataclasses.dataclass
class Prepared:
    """One segment's recorded signals and their smoothed derivatives for the equations."""

    position: np.ndarray
    velocity: np.ndarray
    piston_pressure: np.ndarray
    rod_pressure: np.ndarray
    supply_pressure: np.ndarray
    piston_rate: np.ndarray
    rod_rate: np.ndarray
    command: np.ndarray
    dt: float
    smoother: object
    keep: np.ndarray
    max_command: float


def prepare(segment, geometry, half_width=HALF_WIDTH):
    """
    Return the Prepared signals of ``segment`` (``geometry``: the params' cylinder).

    ``position``, pressures and ``command`` are as recorded (n samples); ``velocity`` and
    the pressure rates are the filter's (its valid part, n - 2 M), as is ``keep``;
    ``half_width`` [s] is the differentiator's.
    """
    dt = segment.sample_time
    half = max(3, int(round(half_width / dt)))
    filter_ = numerics.SavitzkyGolay(half, dt)
    p1 = filter_.apply(segment.piston_pressure)
    p2 = filter_.apply(segment.rod_pressure)
    ps = filter_.apply(segment.supply_pressure)
    pt = geometry['tank_pressure']
    margin = PRESSURE_MARGIN * (np.median(ps) - pt)
    keep = ((p1 > pt + margin) & (p1 < ps - margin) & (p2 > pt + margin) & (p2 < ps - margin))
    return Prepared(position=np.asarray(segment.position, dtype=float),
                    velocity=filter_.apply(segment.position, 1),
                    piston_pressure=np.asarray(segment.piston_pressure, dtype=float),
                    rod_pressure=np.asarray(segment.rod_pressure, dtype=float),
                    supply_pressure=np.asarray(segment.supply_pressure, dtype=float),
                    piston_rate=filter_.apply(segment.piston_pressure, 1),
                    rod_rate=filter_.apply(segment.rod_pressure, 1),
                    command=np.asarray(segment.command, dtype=float), dt=dt,
                    smoother=filter_, keep=keep, max_command=segment.max_command)


@dataclasses.dataclass(frozen=True)
class Valve:
    """The valve model: delay [samples], null bias and deadband [V], w_n [rad/s] (0: static)."""

    delay: int
    bias: float
    deadband: float
    omega: float

    def spool(self, command, dt, max_command):
        """Return the spool [V] of each sample for the recorded ``command``."""
        delayed = np.empty_like(command)
        delayed[:self.delay] = command[0]
        delayed[self.delay:] = command[:command.size - self.delay]
        shifted = np.clip(delayed, -max_command, max_command) - self.bias
        opening = np.sign(shifted) * np.maximum(np.abs(shifted) - self.deadband, 0.0)
        spool = numerics.valve_output(opening, dt, self.omega, DAMPING_RATIO, VALVE_STEPS)
        return np.clip(spool, -max_command, max_command)


def _equations(prepared, valve, geometry):
    """Return ``(X (2n, 4), y (2n,))`` of the stacked pressure equations, smoothed alike."""
    s = prepared.smoother
    spool = valve.spool(prepared.command, prepared.dt, prepared.max_command)
    p1, p2, ps = prepared.piston_pressure, prepared.rod_pressure, prepared.supply_pressure
    pt = geometry['tank_pressure']
    extend = spool >= 0.0
    g1 = np.sqrt(np.maximum(np.where(extend, ps - p1, p1 - pt), 0.0))
    g2 = np.sqrt(np.maximum(np.where(extend, p2 - pt, ps - p2), 0.0))
    a1, a2 = geometry['piston_area'], geometry['annulus_area']
    position = s.apply(prepared.position)
    v1 = geometry['dead_volume_piston'] + a1 * position
    v2 = geometry['dead_volume_rod'] - a2 * position
    velocity = prepared.velocity
    difference = s.apply(p1 - p2)
    zero = np.zeros(difference.size)
    first = np.column_stack([-a1 * velocity, -difference, s.apply(spool * g1), zero])
    second = np.column_stack([a2 * velocity, difference, zero, -s.apply(spool * g2)])
    y1 = v1 * prepared.piston_rate
    y2 = v2 * prepared.rod_rate
    keep = prepared.keep
    return (np.concatenate([first[keep], second[keep]]),
            np.concatenate([y1[keep], y2[keep]]))


def _stacked(prepared_list, valve, geometry, lag, blocks=0):
    """
    Return ``(X, y, Z)`` of every segment, the instruments ``lag`` rows earlier.

    With ``blocks`` > 0 also the block of each row: each segment's time cut into that many
    contiguous parts, for the batch-means standard errors.
    """
    xs, ys, zs, labels = [], [], [], []
    for prepared in prepared_list:
        x, y = _equations(prepared, valve, geometry)
        half = x.shape[0] // 2
        for part in (slice(0, half), slice(half, 2 * half)):
            xs.append(x[part][lag:])
            ys.append(y[part][lag:])
            zs.append(x[part][:-lag])
            if blocks:
                rows = xs[-1].shape[0]
                labels.append(np.arange(rows) * blocks // max(rows, 1))
    stacked = np.concatenate(xs), np.concatenate(ys), np.concatenate(zs)
    return (*stacked, np.concatenate(labels)) if blocks else stacked


def _hydraulics(theta, cov=None):
    """Return be, Ct, kq1, kq2 of theta, and their errors by first-order propagation."""
    be = theta[0]
    values, errors = {'bulk_modulus': be}, {}
    if cov is not None:
        errors['bulk_modulus'] = math.sqrt(cov[0, 0])
    for name, index in (('leakage_coefficient', 1), ('flow_gain_piston', 2),
                        ('flow_gain_rod', 3)):
        values[name] = theta[index] / be
        if cov is not None:
            gradient = np.zeros(4)
            gradient[0], gradient[index] = -theta[index] / be ** 2, 1.0 / be
            errors[name] = math.sqrt(max(gradient @ cov @ gradient, 0.0))
    return values, errors


def _batch_errors(prepared_list, valve, geometry, lag):
    """
    Return batch-means standard errors of the hydraulics.

    The data cut into BLOCKS contiguous blocks, each fitted on its own (the valve held);
    the standard error is the blocks' spread / sqrt(BLOCKS). Unlike the Newey-West one it
    also holds what drifts slower than its window (the valve model's and the
    differentiator's errors, which a closed loop makes slow and correlated).
    """
    x, y, z, label = _stacked(prepared_list, valve, geometry, lag, blocks=BLOCKS)
    found = {}
    for block in range(BLOCKS):
        rows = label == block
        if rows.sum() < MIN_BLOCK_ROWS:
            return {}
        theta = numerics.least_squares(x[rows], y[rows], instruments=z[rows]).theta
        for name, value in _hydraulics(theta)[0].items():
            found.setdefault(name, []).append(value)
    return {name: float(np.std(values, ddof=1) / math.sqrt(len(values)))
            for name, values in found.items()}


@dataclasses.dataclass
class HydraulicFit:
    """
    The valve's and the hydraulics' fit.

    Attributes
    ----------
    values, standard_errors : dict
        ``bulk_modulus`` [Pa], ``leakage_coefficient`` [m^3/(s Pa)], ``flow_gain_piston``,
        ``flow_gain_rod`` [m^3/(s V sqrt(Pa))], ``null_bias``, ``deadband`` [V],
        ``natural_frequency`` [rad/s], ``computation_delay_samples``.
    identified : dict
        ``{name: True, or the reason it is not identified}``.
    residual_rms : float
        [m^3 Pa / s] of the stacked pressure equations.
    residual_static : float
        The same with a static valve (no dynamics) at the best delay, bias and deadband.

    """

    values: dict
    standard_errors: dict
    identified: dict
    residual_rms: float
    residual_static: float
    valve: Valve


def fit(prepared_list, geometry, hac_lag, static_list=None):
    """
    Return the HydraulicFit of the Prepared segments (module docstring).

    ``prepared_list`` (HALF_WIDTH) finds the valve's delay and bandwidth; ``static_list``,
    the same segments prepared with STATIC_HALF_WIDTH, then the null bias, the deadband
    and the hydraulics (``prepared_list`` for all where it is None).
    """
    dynamic_cost = _cost_of(prepared_list, geometry)
    if static_list is None:
        static_list = prepared_list
    lag = 2 * static_list[0].smoother.half_width + 1
    static_cost = _cost_of(static_list, geometry)
    cost = static_cost

    valve = Valve(0, 0.0, 0.0, 0.0)
    # delay and w_n together (they trade off: a slower valve looks like a longer delay),
    # then the bias and the deadband; twice
    for _ in range(2):
        best = None
        for delay in DELAYS:
            trial = dataclasses.replace(valve, delay=delay)
            omega, found = numerics.golden(
                lambda w: dynamic_cost(dataclasses.replace(trial, omega=w)), *FREQUENCY_RANGE)
            static = math.log(omega / FREQUENCY_RANGE[0]) >= STATIC_ABOVE * math.log(
                FREQUENCY_RANGE[1] / FREQUENCY_RANGE[0])
            if static:
                omega, found = 0.0, dynamic_cost(dataclasses.replace(trial, omega=0.0))
            if best is None or found < best[0]:
                best = (found, dataclasses.replace(trial, omega=omega))
        valve = best[1]
        bias, _ = numerics.golden(lambda b: cost(dataclasses.replace(valve, bias=b)),
                                  -BIAS_RANGE, BIAS_RANGE, tolerance=1e-4, log=False)
        valve = dataclasses.replace(valve, bias=bias)
        deadband, found = numerics.golden(
            lambda d: cost(dataclasses.replace(valve, deadband=d)), *DEADBAND_RANGE)
        closed = cost(dataclasses.replace(valve, deadband=0.0))
        valve = dataclasses.replace(valve, deadband=deadband if found < closed else 0.0)
    x, y, z = _stacked(static_list, valve, geometry, lag)
    main = numerics.least_squares(x, y, instruments=z, hac_lag=hac_lag)
    white = numerics.least_squares(x, y, instruments=z)
    inflation = float(np.median(main.standard_error / np.maximum(white.standard_error,
                                                                 1e-300)))
    # ratios of theta: first-order error propagation with the covariance
    values, errors = _hydraulics(main.theta, main.covariance)
    batch = _batch_errors(static_list, valve, geometry, lag)
    for name in values:
        errors[name] = max(errors[name], batch.get(name, 0.0))
    identified = dict.fromkeys(values, True)
    # a leakage below two standard errors, or below zero (no physical leak flows uphill)
    if values['leakage_coefficient'] < 2.0 * errors['leakage_coefficient']:
        identified['leakage_coefficient'] = (
            'not identifiable from this recording: within two standard errors of zero or '
            'below it (its flow is below what the pressures resolve)')
    values['computation_delay_samples'] = valve.delay
    errors['computation_delay_samples'] = 0.0
    rms = main.residual_rms
    for name, field, scale in (('natural_frequency', 'omega', None), ('null_bias', 'bias', 1.0),
                               ('deadband', 'deadband', 1.0)):
        cost = dynamic_cost if name == 'natural_frequency' else static_cost
        value = getattr(valve, field)
        values[name] = value
        if name == 'natural_frequency' and value == 0.0:
            errors[name] = math.inf
            identified[name] = (f'not resolved: the valve is faster than the data show '
                                f'(above {FREQUENCY_RANGE[1] / (2 * math.pi):.0f} Hz searched)')
            continue
        errors[name] = _error(lambda v: cost(dataclasses.replace(valve, **{field: v})),
                              value, rms, main.samples, log=name == 'natural_frequency',
                              scale=scale) * inflation
        identified[name] = True
    if values['deadband'] == 0.0 or values['deadband'] < errors['deadband']:
        identified['deadband'] = 'none found: within its standard error of zero'
    if abs(values['null_bias']) < 2.0 * errors['null_bias']:
        identified['null_bias'] = ('none found: within two standard errors of zero (0 V '
                                   'holds the rod as far as this recording shows)')
    without_dynamics = static_cost(dataclasses.replace(valve, omega=0.0))
    return HydraulicFit(values=values, standard_errors=errors, identified=identified,
                        residual_rms=rms, residual_static=without_dynamics, valve=valve)


def _cost_of(prepared_list, geometry):
    """Return the residual RMS of the linear fit for a Valve, on ``prepared_list``."""
    lag = 2 * prepared_list[0].smoother.half_width + 1

    def cost(valve):
        x, y, z = _stacked(prepared_list, valve, geometry, lag)
        return numerics.least_squares(x, y, instruments=z).residual_rms
    return cost


def _error(cost, value, rms, samples, log, scale):
    """Return a nonlinear parameter's standard error from the RSS curvature (load_fit)."""
    n = samples
    if log:
        step = 0.05
        points = [value * math.exp(k * step) for k in (-1, 0, 1)]
    else:
        step = 0.01 * scale
        points = [value + k * step for k in (-1, 0, 1)]
    rss = [n * cost(point) ** 2 for point in points]
    curvature = (rss[0] - 2.0 * rss[1] + rss[2]) / step ** 2
    if not curvature > 0.0:
        return math.inf
    sigma2 = n * rms ** 2 / max(n - 8, 1)
    spread = math.sqrt(2.0 * sigma2 / curvature)
    return value * spread if log else spread
