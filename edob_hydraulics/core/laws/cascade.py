"""
Nonlinear cascade controller: sliding-mode position loop, backstepping pressure loop.

Eqs. 19-34 with Remarks 2 and 3. EDOBNC, DOBNC and NC are this one controller fed by the
observer in its three gain configurations (observer.VARIANT_ZEROED_GAINS).

The derivative of the virtual control a3 (eq. 29) needs the rod acceleration, which the paper
leaves open. By default (``acceleration_source: desired``) it is replaced by the desired
acceleration xd'' (the desired-compensation idea of Yao's ARC): then ``s' = k (x2 - xd')`` and
``d/dt (b^ x2^2) = 2 b^ x2 xd''``. The alternative (``observer``) takes the model acceleration
``(A1 x3b - F_l^) / m``; docs/MODEL.md measured it unstable with the solenoid on, and
docs/MODEL_CHOICES.md shows it. The rates of the estimates are left out of a3' (they are slow
next to the pressure loop).
"""

import math

from edob_hydraulics.core import model
from edob_hydraulics.core.jit import jit

ACCELERATION_DESIRED = 0
ACCELERATION_OBSERVER = 1
ACCELERATION_SOURCES = {'desired': ACCELERATION_DESIRED, 'observer': ACCELERATION_OBSERVER}

FIELDS = ('valve_command', 'tracking_error', 'sliding_variable', 'virtual_control',
          'pressure_error')
UNITS = {'valve_command': 'V', 'tracking_error': 'm', 'sliding_variable': 'm/s',
         'virtual_control': 'Pa', 'pressure_error': 'Pa'}
SLIDING_VARIABLE = 2
NOMINAL_MODEL = True


CascadeParams = model.params_type(
    'CascadeParams', 'Nominal model and gains of the cascade controller.', [
        ('k', float), ('c1', float), ('c2', float), ('c3', float), ('k31', float),
        ('k2', float), ('eps', float), ('acceleration_source', int), ('f3_floor', float)],
    __name__)


def build_params(values):
    """Build CascadeParams from validated flat parameters (Table 2 gains)."""
    source = ACCELERATION_SOURCES[values['controller.acceleration_source']]
    return model.gather(values, CascadeParams,
                        model.NOMINAL_PREFIXES + ('controller.', 'lyapunov.'),
                        given={'acceleration_source': source})


@jit
def control(measurement, estimates, reference, state, p, out):
    """
    Compute the valve command of one sample; write FIELDS into ``out``.

    Parameters
    ----------
    measurement : ndarray
        ``[x1, x2, P1, P2]`` of this sample.
    estimates : ndarray
        Observer output of this sample (observer.ESTIMATE_FIELDS).
    reference : ndarray
        ``[xd, xd', xd'', xd''']`` of this sample.
    state : ndarray
        Unused (empty): the law keeps no state of its own.
    p : CascadeParams
        Nominal model and gains.
    out : ndarray
        Receives FIELDS: ``[u, e, s, a3, z3]``.

    Returns
    -------
    float
        The valve command u [V], saturated at ``p.max_command``.

    """
    position = measurement[0]
    velocity = measurement[1]
    piston_pressure = measurement[2]
    rod_pressure = measurement[3]
    xd = reference[0]
    vd = reference[1]
    ad = reference[2]
    jd = reference[3]
    b1 = estimates[1]
    b2 = estimates[2]
    load_estimate = estimates[4]
    ratio = p.annulus_area / p.piston_area
    error = position - xd                                            # x1~
    velocity_error = velocity - vd
    s = velocity_error + p.k * error                                 # eq. 19
    switching = math.tanh(s / p.eps)                                 # Remark 2
    a3 = (load_estimate + p.mass * (ad - p.k * velocity_error - p.c1 * s
                                    - p.c2 * switching)) / p.piston_area    # eq. 21
    x3b = piston_pressure - ratio * rod_pressure
    z3 = x3b - a3
    if p.acceleration_source == ACCELERATION_OBSERVER:
        acceleration = (p.piston_area * x3b - load_estimate) / p.mass
    else:
        acceleration = ad
    s_rate = acceleration - ad + p.k * velocity_error
    damping_slope = b1 if velocity >= 0.0 else -b2
    load_rate = 2.0 * damping_slope * velocity * acceleration
    a3_rate = (load_rate + p.mass * (jd - p.k * (acceleration - ad) - p.c1 * s_rate
                                     - p.c2 * (1.0 - switching * switching) * s_rate / p.eps)
               ) / p.piston_area
    h1, h2 = model.chamber_stiffness(position, p)                    # eq. 9, nominal model
    f1 = h1 * p.piston_area + ratio * h2 * p.annulus_area           # eq. 11
    f2 = h1 + ratio * h2
    ub = (f1 * velocity + f2 * p.leakage_coefficient * (piston_pressure - rod_pressure) + a3_rate
          - p.c3 * z3 - p.k31 / p.k2 * p.piston_area / p.mass * s)   # eq. 34
    g1 = model.flow_function_piston(ub, piston_pressure, p.supply_pressure, p.tank_pressure)
    g2 = model.flow_function_rod(ub, rod_pressure, p.supply_pressure, p.tank_pressure)
    f3 = max(p.flow_gain_piston * h1 * g1 + ratio * p.flow_gain_rod * h2 * g2, p.f3_floor)
    command = min(max(ub / f3, -p.max_command), p.max_command)     # eq. 34, Remark 3
    if not math.isfinite(command):
        command = 0.0
    out[0] = command
    out[1] = error
    out[2] = s
    out[3] = a3
    out[4] = z3
    return command
