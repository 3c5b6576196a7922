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
``step`` returns how many of its RK4 steps the pressure clamp acted in (the clamp breaks the
conservation of the oil's mass while it acts: a count of it says how long a run relied on it).
``step`` keeps the state in scalars over the sample and allocates nothing, with the
arithmetic of RK4 on arrays operation for operation (``derivatives`` and ``apply_limits``,
for one evaluation, compute the very same numbers).

The measurement (``measure``) gives what the rig's transducers give: position, velocity,
P1, P2 and the supply pressure Ps, optionally quantised (16-bit A/D), noisy, and with the
velocity from the backward difference of the position (Section 5); with
``sensors.supply_pressure_transducer`` Ps is a transducer's reading as well (noise, A/D).

Options of the rig (Section 5, params/profiles/rig.yaml), each off by default so that the
ideal plant of Section 4 is unchanged to the bit:

- ``mismatch.*``: the true plant's bulk modulus, flow gains and leakage differ from the
  nominal model the controllers carry (``true_values``);
- ``valve.dac_quantisation``: the valve voltage through a two's-complement D/A (``dac_output``);
- ``computation_delay_samples``: the command of sample k acts over sample k+1 (``hold_command``).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, NamedTuple

from edob_hydraulics.core import actuator, load, model
from edob_hydraulics.core.jit import jit, jit_inline
import numpy as np
import numpy.typing as npt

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
    hysteresis_retract_factor: float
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
    supply_pressure_transducer: bool
    dac_quantisation: bool
    dac_lsb: float
    computation_delay_samples: int


def true_values(values: Mapping[str, Any]) -> dict[str, float]:
    """
    Return the plant's true hydraulic values: the nominal ones with the ``mismatch.*`` applied.

    The 'cylinder.', 'hydraulics.' and 'valve.' parameters are the nominal model (Table 1), the
    one the controllers and the observer carry. The true plant differs from it by
    ``mismatch.bulk_modulus_factor`` (beta_e), ``mismatch.flow_gain_factor`` (kq1 kx and
    kq2 kx), ``mismatch.leakage_coefficient`` (Ct added to the nominal one) and
    ``mismatch.supply_pressure_factor`` (Ps). With the defaults (1, 1, 0, 1) every value is
    the nominal one, unchanged to the bit.
    """
    bulk_factor = values['mismatch.bulk_modulus_factor']
    flow_factor = values['mismatch.flow_gain_factor']
    extra_leakage = values['mismatch.leakage_coefficient']
    true: dict[str, float] = {}
    if bulk_factor != 1.0:
        true['bulk_modulus'] = bulk_factor * values['hydraulics.bulk_modulus']
    if flow_factor != 1.0:
        true['flow_gain_piston'] = flow_factor * values['valve.flow_gain_piston']
        true['flow_gain_rod'] = flow_factor * values['valve.flow_gain_rod']
    if extra_leakage != 0.0:
        true['leakage_coefficient'] = values['cylinder.leakage_coefficient'] + extra_leakage
    supply_factor = values['mismatch.supply_pressure_factor']
    if supply_factor != 1.0:
        true['supply_pressure'] = supply_factor * values['hydraulics.supply_pressure']
    return true


def plant_params(values: Mapping[str, Any]) -> PlantParams:
    """Build PlantParams from validated flat parameters (see config.load_parameters)."""
    solenoid = ('load.solenoid_on_values.' if values['load.solenoid_on']
                else 'load.solenoid_off_values.')
    given: dict[str, Any] = {
        'hysteresis_model': load.HYSTERESIS_MODELS[values['load.hysteresis_model']],
        'valve_dynamics': values['valve_dynamics.enabled'],
        'adc_levels': float(2 ** values['sensors.adc_bits'] - 1),
        'integration_substeps': substeps(values['sample_time'], values['integration_step']),
        'dac_lsb': dac_lsb(values['valve.max_command'], values['valve.dac_bits'])}
    given.update(true_values(values))
    return model.gather(values, PlantParams, (
        '', 'cylinder.', 'hydraulics.', 'valve.', 'load.', solenoid, 'valve_dynamics.',
        'sensors.'), given=given)


def dac_lsb(max_command: float, bits: int) -> float:
    """
    Return [V] one count of a two's-complement D/A of ``bits`` over +-``max_command``.

    As the bench's D/A (docs/BENCH_PROTOCOL.md): ``-2^(bits-1)`` counts is ``-max_command``,
    0 counts exactly 0 V, so the LSB is ``max_command / 2^(bits-1)`` and the largest
    positive output one LSB below ``max_command``.
    """
    return max_command / 2.0 ** (bits - 1)


def substeps(sample_time: float, largest_step: float) -> int:
    """Return the RK4 steps of one sample: the fewest that keep each at most ``largest_step``."""
    return max(1, math.ceil(sample_time / largest_step - 1e-9))


def rest_pressures(params: PlantParams) -> tuple[float, float]:
    """
    Return (P1, P2) of the zero-load, zero-flow balance of a critically lapped valve.

    ``P2 = (Ps + Pt / a^2) / (a + 1 / a^2)`` and ``P1 = a P2`` with ``a = A2 / A1``
    (docs/MODEL.md section 1), so that ``P1 A1 = P2 A2``.
    """
    ratio = params.annulus_area / params.piston_area
    rod_pressure = ((params.supply_pressure + params.tank_pressure / ratio ** 2)
                    / (ratio + 1.0 / ratio ** 2))
    return ratio * rod_pressure, rod_pressure


def initial_state(params: PlantParams, position: float) -> npt.NDArray[np.float64]:
    """Return the plant state at rest at ``position`` with the rest pressures."""
    state = np.zeros(STATE_SIZE)
    state[ROD_POSITION] = position
    state[PISTON_PRESSURE], state[ROD_PRESSURE] = rest_pressures(params)
    return state


def initial_sensor_state(state: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Return the sensor memory for a plant starting at ``state``."""
    sensor = np.zeros(SENSOR_STATE_SIZE)
    sensor[0] = state[ROD_POSITION]
    return sensor


@jit
def true_load_force(state: npt.NDArray[np.float64], p: PlantParams) -> float:
    """Return the true load force [N] of the state (ground truth, simulation only)."""
    return load.load_force(p.hysteresis_model, state[HYSTERESIS], state[ROD_VELOCITY],
                           p.damping_extend, p.damping_retract, p.hysteresis_force,
                           p.coulomb_friction, p.friction_velocity_band)


@jit_inline
def _rates(x1: float, x2: float, p1: float, p2: float, z: float, spool_state: float,
           spool_rate: float, command: float,
           p: PlantParams) -> tuple[float, float, float, float, float, float, float]:
    """
    Return the time derivative of the state given as scalars, a 7-tuple in state order.

    The one place of eqs. 1, 2, 6, 8: ``derivatives`` and ``step`` both evaluate it, on
    scalars, so that the RK4 stages of ``step`` need no arrays (nor their reference counts).
    """
    if p.valve_dynamics:
        spool = min(max(spool_state, -p.max_command), p.max_command)
        omega = p.natural_frequency
        spool_acceleration = (omega * omega * (command - spool_state)
                              - 2.0 * p.damping_ratio * omega * spool_rate)
    else:
        spool = command
        spool_rate = 0.0
        spool_acceleration = 0.0
    h1, h2 = model.chamber_stiffness(x1, p)
    g1 = model.flow_function_piston(spool, p1, p.supply_pressure, p.tank_pressure)
    g2 = model.flow_function_rod(spool, p2, p.supply_pressure, p.tank_pressure)
    leakage_flow = p.leakage_coefficient * (p1 - p2)
    load_force = load.load_force(p.hysteresis_model, z, x2, p.damping_extend,
                                 p.damping_retract, p.hysteresis_force, p.coulomb_friction,
                                 p.friction_velocity_band)
    acceleration = (actuator.force(p1, p2, p) - load_force) / p.mass               # eq. 1
    piston_rate = h1 * (-p.piston_area * x2 - leakage_flow
                        + p.flow_gain_piston * spool * g1)                        # eqs. 2, 6
    rod_rate = h2 * (p.annulus_area * x2 + leakage_flow - p.flow_gain_rod * spool * g2)
    hysteresis = load.hysteresis_rate(p.hysteresis_model, z, x2, p.damping_extend,
                                      p.damping_retract, p.hysteresis_length,
                                      p.maxwell_time_constant, p.hysteresis_retract_factor)
    return (x2, acceleration, piston_rate, rod_rate, hysteresis,                  # eq. 8
            spool_rate, spool_acceleration)


@jit
def derivatives(state: npt.NDArray[np.float64], command: float, p: PlantParams,
                out: npt.NDArray[np.float64]) -> None:
    """Write the time derivative of ``state`` under the held valve ``command`` into ``out``."""
    rates = _rates(state[ROD_POSITION], state[ROD_VELOCITY], state[PISTON_PRESSURE],
                   state[ROD_PRESSURE], state[HYSTERESIS], state[SPOOL], state[SPOOL_RATE],
                   command, p)
    for i in range(STATE_SIZE):
        out[i] = rates[i]


@jit
def _limited(x1: float, x2: float, p1: float, p2: float, z: float,
             p: PlantParams) -> tuple[float, float, float, float, float]:
    """Return (x1, x2, P1, P2, z) within the physical limits (see ``apply_limits``)."""
    p1 = min(max(p1, p.tank_pressure), p.supply_pressure)
    p2 = min(max(p2, p.tank_pressure), p.supply_pressure)
    if x1 <= 0.0:
        x1 = 0.0
        x2 = max(x2, 0.0)
    elif x1 >= p.stroke:
        x1 = p.stroke
        x2 = min(x2, 0.0)
    if p.hysteresis_model == load.HYSTERESIS_BOUC_WEN:
        z = min(max(z, -1.0), 1.0)
    return x1, x2, p1, p2, z


@jit
def apply_limits(state: npt.NDArray[np.float64], p: PlantParams) -> None:
    """Keep the state physical: pressures in [Pt, Ps], rod within its end stops."""
    (state[ROD_POSITION], state[ROD_VELOCITY], state[PISTON_PRESSURE], state[ROD_PRESSURE],
     state[HYSTERESIS]) = _limited(state[ROD_POSITION], state[ROD_VELOCITY],
                                   state[PISTON_PRESSURE], state[ROD_PRESSURE],
                                   state[HYSTERESIS], p)


@jit
def dac_output(valve_command: float, p: PlantParams) -> float:
    """
    Return [V] what the valve receives for ``valve_command``: saturated, then D/A-quantised.

    With ``p.dac_quantisation`` the voltage is rounded to the nearest count of the
    two's-complement D/A (``dac_lsb``), counts within ``[-2^(bits-1), 2^(bits-1) - 1]``.
    """
    command = min(max(valve_command, -p.max_command), p.max_command)
    if p.dac_quantisation:
        counts = round(command / p.dac_lsb)
        top = p.max_command / p.dac_lsb
        command = min(max(counts, -top), top - 1.0) * p.dac_lsb
    return command


@jit
def hold_command(held: npt.NDArray[np.float64], valve_command: float, p: PlantParams) -> float:
    """
    Return the command the plant applies over this sample; remember ``valve_command``.

    ``held[0]`` is the command of the previous sample. With ``p.computation_delay_samples``
    1, the command of sample k acts over sample k+1's interval (the rig's one-sample
    computation delay) and ``held[0]`` takes ``valve_command``; with 0 it is returned as is.
    The offline loop and plant_sim call this before ``step``, so both delay alike.
    """
    if p.computation_delay_samples == 0:
        return valve_command
    applied = held[0]
    held[0] = valve_command
    return applied


@jit
def step(state: npt.NDArray[np.float64], valve_command: float, p: PlantParams) -> int:
    """
    Advance ``state`` in place by one sample under the held ``valve_command`` [V].

    The command is saturated at the valve limit (and D/A-quantised with
    ``p.dac_quantisation``, ``dac_output``); RK4 with ``p.integration_substeps`` fixed steps.
    The state lives in scalars over the sample (no arrays are allocated); the arithmetic is
    that of RK4 on arrays, operation for operation, so the result is the same to the bit.

    Returns
    -------
    int
        The RK4 steps of this sample after which the pressure clamp of ``apply_limits`` acted
        (P1 or P2 held at Pt or Ps): while it acts, the pressure equations do not conserve
        the oil's mass.

    """
    command = dac_output(valve_command, p)
    clamped = 0
    h = p.sample_time / p.integration_substeps
    half = 0.5 * h
    sixth = h / 6.0
    x1 = state[ROD_POSITION]
    x2 = state[ROD_VELOCITY]
    p1 = state[PISTON_PRESSURE]
    p2 = state[ROD_PRESSURE]
    z = state[HYSTERESIS]
    v = state[SPOOL]
    w = state[SPOOL_RATE]
    for _ in range(p.integration_substeps):
        k = _rates(x1, x2, p1, p2, z, v, w, command, p)
        a0, a1, a2, a3, a4, a5, a6 = k                      # a = k1 + 2 k2 + 2 k3 + k4
        k = _rates(x1 + half * k[0], x2 + half * k[1], p1 + half * k[2], p2 + half * k[3],
                   z + half * k[4], v + half * k[5], w + half * k[6], command, p)
        a0 += 2.0 * k[0]
        a1 += 2.0 * k[1]
        a2 += 2.0 * k[2]
        a3 += 2.0 * k[3]
        a4 += 2.0 * k[4]
        a5 += 2.0 * k[5]
        a6 += 2.0 * k[6]
        k = _rates(x1 + half * k[0], x2 + half * k[1], p1 + half * k[2], p2 + half * k[3],
                   z + half * k[4], v + half * k[5], w + half * k[6], command, p)
        a0 += 2.0 * k[0]
        a1 += 2.0 * k[1]
        a2 += 2.0 * k[2]
        a3 += 2.0 * k[3]
        a4 += 2.0 * k[4]
        a5 += 2.0 * k[5]
        a6 += 2.0 * k[6]
        k = _rates(x1 + h * k[0], x2 + h * k[1], p1 + h * k[2], p2 + h * k[3],
                   z + h * k[4], v + h * k[5], w + h * k[6], command, p)
        p1_free = p1 + sixth * (a2 + k[2])
        p2_free = p2 + sixth * (a3 + k[3])
        x1, x2, p1, p2, z = _limited(x1 + sixth * (a0 + k[0]), x2 + sixth * (a1 + k[1]),
                                     p1_free, p2_free, z + sixth * (a4 + k[4]), p)
        if p1 != p1_free or p2 != p2_free:
            clamped += 1
        v += sixth * (a5 + k[5])
        w += sixth * (a6 + k[6])
    state[ROD_POSITION] = x1
    state[ROD_VELOCITY] = x2
    state[PISTON_PRESSURE] = p1
    state[ROD_PRESSURE] = p2
    state[HYSTERESIS] = z
    state[SPOOL] = v
    state[SPOOL_RATE] = w
    return clamped


@jit
def seed_noise(seed: int) -> None:
    """Seed the measurement-noise generator (numba's own, per process)."""
    np.random.seed(seed)


@jit
def _quantise(value: float, low: float, high: float, levels: float) -> float:
    lsb = (high - low) / levels
    clipped = min(max(value, low), high)
    return low + round((clipped - low) / lsb) * lsb


@jit
def measure(state: npt.NDArray[np.float64], sensor_state: npt.NDArray[np.float64], p: PlantParams,
            out: npt.NDArray[np.float64]) -> None:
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
    supply_pressure = p.supply_pressure
    if p.supply_pressure_transducer:
        if p.noise:
            supply_pressure += p.pressure_noise_std * np.random.standard_normal()
        if p.quantisation:
            supply_pressure = _quantise(supply_pressure, 0.0, p.pressure_full_scale,
                                        p.adc_levels)
    out[4] = supply_pressure
