"""
Nonlinear model of the valve-controlled single-rod cylinder (eqs. 1-9) with its load.

State vector (``STATE_SIZE`` floats, SI units)::

    ROD_POSITION x1 [m], ROD_VELOCITY x2 [m/s], PISTON_PRESSURE P1 [Pa], ROD_PRESSURE P2 [Pa],
    HYSTERESIS (Bouc-Wen z [-] or Maxwell damper force [N]),
    SPOOL (effective valve input [V]) and SPOOL_RATE [V/s] of the optional 2nd-order valve.

The valve command is held over a sample (zero-order hold) and integrated with fixed-step RK4
in ``ceil(sample_time / integration_step)`` equal steps per sample, so that the step stays
below the friction band's and the valve's time scales whatever the sample time (a 1 ms RK4
step diverges). After each step the physical limits are applied:
pressures within [Pt, Ps] (every square-root argument is clamped at 0 as well), the rod within
its end stops (an inelastic stop), the spool within the valve's saturation.

The measurement (``measure``) gives what the rig's transducers give: position, velocity,
P1, P2 and the supply pressure Ps, optionally quantised (16-bit A/D), noisy, and with the
velocity from the backward difference of the position (Section 5).
"""

import math
from typing import NamedTuple

from edob_hydraulics.core import actuator, load, model
from edob_hydraulics.core.jit import jit
import numpy as np

ROD_POSITION = 0
ROD_VELOCITY = 1
PISTON_PRESSURE = 2
ROD_PRESSURE = 3
HYSTERESIS = 4
SPOOL = 5
SPOOL_RATE = 6
STATE_SIZE = 7

# Measurement vector: what the plant publishes and the controllers read (the rig's
# transducers: position, P1, P2 and Ps; the velocity by backward difference or ideal).
MEASUREMENT_FIELDS = ('rod_position', 'rod_velocity', 'piston_pressure', 'rod_pressure',
                      'supply_pressure')
MEASUREMENT_SIZE = 5
# Sensor memory: previous measured position, for the backward-difference velocity.
SENSOR_STATE_SIZE = 2


class PlantParams(NamedTuple):
    """True plant parameters (numba-friendly: floats, ints and bools only)."""

    sample_time: float
    integration_substeps: int
    mass: float
    piston_area: float
    annulus_area: float
    stroke: float
    dead_volume_piston: float
    dead_volume_rod: float
    leakage_coefficient: float
    supply_pressure: float
    tank_pressure: float
    bulk_modulus: float
    flow_gain_piston: float
    flow_gain_rod: float
    max_command: float
    hysteresis_model: int
    damping_extend: float
    damping_retract: float
    hysteresis_force: float
    hysteresis_length: float
    maxwell_time_constant: float
    coulomb_friction: float
    friction_velocity_band: float
    valve_dynamics: bool
    natural_frequency: float
    damping_ratio: float
    quantisation: bool
    adc_levels: float
    pressure_full_scale: float
    noise: bool
    position_noise_std: float
    pressure_noise_std: float
    velocity_from_difference: bool


def plant_params(values):
    """Build PlantParams from validated flat parameters (see config.load_parameters)."""
    solenoid = ('load.solenoid_on_values.' if values['load.solenoid_on']
                else 'load.solenoid_off_values.')
    return model.gather(values, PlantParams, (
        '', 'cylinder.', 'hydraulics.', 'valve.', 'load.', solenoid, 'valve_dynamics.',
        'sensors.'), given={
            'hysteresis_model': load.HYSTERESIS_MODELS[values['load.hysteresis_model']],
            'valve_dynamics': values['valve_dynamics.enabled'],
            'adc_levels': float(2 ** values['sensors.adc_bits'] - 1),
            'integration_substeps': substeps(values['sample_time'], values['integration_step'])})


def substeps(sample_time, largest_step):
    """Return the RK4 steps of one sample: the fewest that keep each at most ``largest_step``."""
    return max(1, math.ceil(sample_time / largest_step - 1e-9))


def rest_pressures(params):
    """
    Return (P1, P2) of the zero-load, zero-flow balance of a critically lapped valve.

    ``P2 = (Ps + Pt / a^2) / (a + 1 / a^2)`` and ``P1 = a P2`` with ``a = A2 / A1``
    (docs/MODEL.md section 1), so that ``P1 A1 = P2 A2``.
    """
    ratio = params.annulus_area / params.piston_area
    rod_pressure = ((params.supply_pressure + params.tank_pressure / ratio ** 2)
                    / (ratio + 1.0 / ratio ** 2))
    return ratio * rod_pressure, rod_pressure


def initial_state(params, position):
    """Return the plant state at rest at ``position`` with the rest pressures."""
    state = np.zeros(STATE_SIZE)
    state[ROD_POSITION] = position
    state[PISTON_PRESSURE], state[ROD_PRESSURE] = rest_pressures(params)
    return state


def initial_sensor_state(state):
    """Return the sensor memory for a plant starting at ``state``."""
    sensor = np.zeros(SENSOR_STATE_SIZE)
    sensor[0] = state[ROD_POSITION]
    return sensor


@jit
def true_load_force(state, p):
    """Return the true load force [N] of the state (ground truth, simulation only)."""
    return load.load_force(p.hysteresis_model, state[HYSTERESIS], state[ROD_VELOCITY],
                           p.damping_extend, p.damping_retract, p.hysteresis_force,
                           p.coulomb_friction, p.friction_velocity_band)


@jit
def derivatives(state, command, p, out):
    """Write the time derivative of ``state`` under the held valve ``command`` into ``out``."""
    velocity = state[ROD_VELOCITY]
    piston_pressure = state[PISTON_PRESSURE]
    rod_pressure = state[ROD_PRESSURE]
    if p.valve_dynamics:
        spool = min(max(state[SPOOL], -p.max_command), p.max_command)
        omega = p.natural_frequency
        out[SPOOL] = state[SPOOL_RATE]
        out[SPOOL_RATE] = (omega * omega * (command - state[SPOOL])
                           - 2.0 * p.damping_ratio * omega * state[SPOOL_RATE])
    else:
        spool = command
        out[SPOOL] = 0.0
        out[SPOOL_RATE] = 0.0
    h1, h2 = model.chamber_stiffness(state[ROD_POSITION], p)
    g1 = model.flow_function_piston(spool, piston_pressure, p.supply_pressure, p.tank_pressure)
    g2 = model.flow_function_rod(spool, rod_pressure, p.supply_pressure, p.tank_pressure)
    leakage_flow = p.leakage_coefficient * (piston_pressure - rod_pressure)
    out[ROD_POSITION] = velocity                                                  # eq. 8
    out[ROD_VELOCITY] = (actuator.force(piston_pressure, rod_pressure, p)
                         - true_load_force(state, p)) / p.mass                    # eq. 1
    out[PISTON_PRESSURE] = h1 * (-p.piston_area * velocity - leakage_flow
                                 + p.flow_gain_piston * spool * g1)               # eqs. 2, 6
    out[ROD_PRESSURE] = h2 * (p.annulus_area * velocity + leakage_flow
                              - p.flow_gain_rod * spool * g2)
    out[HYSTERESIS] = load.hysteresis_rate(
        p.hysteresis_model, state[HYSTERESIS], velocity, p.damping_extend, p.damping_retract,
        p.hysteresis_length, p.maxwell_time_constant)


@jit
def apply_limits(state, p):
    """Keep the state physical: pressures in [Pt, Ps], rod within its end stops."""
    state[PISTON_PRESSURE] = min(max(state[PISTON_PRESSURE], p.tank_pressure), p.supply_pressure)
    state[ROD_PRESSURE] = min(max(state[ROD_PRESSURE], p.tank_pressure), p.supply_pressure)
    if state[ROD_POSITION] <= 0.0:
        state[ROD_POSITION] = 0.0
        state[ROD_VELOCITY] = max(state[ROD_VELOCITY], 0.0)
    elif state[ROD_POSITION] >= p.stroke:
        state[ROD_POSITION] = p.stroke
        state[ROD_VELOCITY] = min(state[ROD_VELOCITY], 0.0)
    if p.hysteresis_model == load.HYSTERESIS_BOUC_WEN:
        state[HYSTERESIS] = min(max(state[HYSTERESIS], -1.0), 1.0)


@jit
def step(state, valve_command, p):
    """
    Advance ``state`` in place by one sample under the held ``valve_command`` [V].

    The command is saturated at the valve limit; RK4 with ``p.integration_substeps`` fixed steps.
    """
    command = min(max(valve_command, -p.max_command), p.max_command)
    h = p.sample_time / p.integration_substeps
    k1 = np.empty(STATE_SIZE)
    k2 = np.empty(STATE_SIZE)
    k3 = np.empty(STATE_SIZE)
    k4 = np.empty(STATE_SIZE)
    trial = np.empty(STATE_SIZE)
    for _ in range(p.integration_substeps):
        derivatives(state, command, p, k1)
        for i in range(STATE_SIZE):
            trial[i] = state[i] + 0.5 * h * k1[i]
        derivatives(trial, command, p, k2)
        for i in range(STATE_SIZE):
            trial[i] = state[i] + 0.5 * h * k2[i]
        derivatives(trial, command, p, k3)
        for i in range(STATE_SIZE):
            trial[i] = state[i] + h * k3[i]
        derivatives(trial, command, p, k4)
        for i in range(STATE_SIZE):
            state[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        apply_limits(state, p)


@jit
def seed_noise(seed):
    """Seed the measurement-noise generator (numba's own, per process)."""
    np.random.seed(seed)


@jit
def _quantise(value, low, high, levels):
    lsb = (high - low) / levels
    clipped = min(max(value, low), high)
    return low + round((clipped - low) / lsb) * lsb


@jit
def measure(state, sensor_state, p, out):
    """
    Write the measurement of ``state`` into ``out`` (MEASUREMENT_FIELDS order).

    ``sensor_state`` keeps the previous measured position for the backward difference.
    """
    position = state[ROD_POSITION]
    piston_pressure = state[PISTON_PRESSURE]
    rod_pressure = state[ROD_PRESSURE]
    if p.noise:
        position += p.position_noise_std * np.random.standard_normal()
        piston_pressure += p.pressure_noise_std * np.random.standard_normal()
        rod_pressure += p.pressure_noise_std * np.random.standard_normal()
    if p.quantisation:
        position = _quantise(position, 0.0, p.stroke, p.adc_levels)
        piston_pressure = _quantise(piston_pressure, 0.0, p.pressure_full_scale, p.adc_levels)
        rod_pressure = _quantise(rod_pressure, 0.0, p.pressure_full_scale, p.adc_levels)
    if p.velocity_from_difference:
        velocity = (position - sensor_state[0]) / p.sample_time
    else:
        velocity = state[ROD_VELOCITY]
    sensor_state[0] = position
    out[0] = position
    out[1] = velocity
    out[2] = piston_pressure
    out[3] = rod_pressure
    out[4] = p.supply_pressure
