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
Closed-loop simulation: plant, observer and controller, sample by sample.

The data flow of sample k is the one the ROS nodes follow in lockstep:

1. the plant's measurement y_k (``plant.measure``);
2. the observer's estimates of k from its state and y_k (``observer.output``);
3. the controller's u_k and internals from y_k, the estimates and the reference r_k
   (the law's ``control``);
4. the observer advanced to k+1 with y_k and the controller's s_k (``observer.update``);
5. the plant advanced to k+1 under u_k held (``plant.step``), or under u_{k-1} with the
   one-sample computation delay (``plant.hold_command``, as plant_sim does); the samples
   whose step clamped a pressure are recorded (``pressure_clamp_active``).

A run whose first measured position is farther from the reference's start than
``trajectory.START_TOLERANCE`` begins with the blend the controller node makes
(sequencing/bumpless.py, ``trajectory.blend_time``): the reference leaves the measured
position at rest and joins the trajectory. A run that starts on its reference is not
changed.

A controller without an observer (``Controller.observer`` None: PI, ARC, OBCC) skips steps 2
and 4; whatever it estimates is part of its own law state.

The loop is compiled (numba) and takes the law's compiled ``control`` as an argument, so any
law of the controller table runs in it, and it calls the very functions the nodes call.
Only the selected controller's parameters (and the observer's, where it runs one) are
built, so an invalid parameter of another law does not stop this run.
"""

from __future__ import annotations

from typing import Any, Mapping

from edob_hydraulics.core import actuator, laws, observer, plant, trajectory
from edob_hydraulics.core.jit import jit_inline, jit_uncached
from edob_hydraulics.core.rundata import RunData, RunInfo, units_of
import numpy as np
import numpy.typing as npt

MEASURED = plant.MEASUREMENT_FIELDS
TRUE = ('true_position', 'true_velocity', 'true_piston_pressure', 'true_rod_pressure',
        'true_load_force')
REFERENCE = tuple('reference_' + name for name in trajectory.REFERENCE_FIELDS)
# 1 for a sample whose plant step clamped a pressure at Pt or Ps (plant.step), else 0.
PRESSURE_CLAMP = 'pressure_clamp_active'
_MEASURED_SIZE = len(MEASURED)
_FIRST_ESTIMATE = _MEASURED_SIZE + len(TRUE)

# The estimates of the observer checked by the metrics: (metric name, signal).
OBSERVER_ESTIMATES = (('b1', 'damping_extend_estimate'), ('b2', 'damping_retract_estimate'),
                      ('d', 'disturbance_estimate'))


def configure(values: Mapping[str, Any], controller: str) -> dict[str, Any]:
    """
    Return a copy of ``values`` with the observer gains of ``controller``'s configuration.

    NC, DOBNC and EDOBNC differ only here: the gains observer.VARIANT_ZEROED_GAINS names are 0,
    and the configuration's dmin, dmax of eq. 15 (``observer.bounds``,
    observer.configured_bounds).
    """
    entry = laws.controller(controller)
    configured = dict(values)
    for name in observer.VARIANT_ZEROED_GAINS.get(entry.observer, ()):
        configured[name] = 0.0
    configured.update(observer.configured_bounds(values, entry.observer))
    return configured


@jit_inline
def _record(record: npt.NDArray[np.float64], k: int, measurement: npt.NDArray[np.float64],
            plant_state: npt.NDArray[np.float64], plant_p: plant.PlantParams,
            law_out: npt.NDArray[np.float64], reference: npt.NDArray[np.float64],
            law_column: int) -> None:
    """Write row ``k`` of ``record``: measured, true, (estimates are written apart), law, ref."""
    for i in range(_MEASURED_SIZE):
        record[k, i] = measurement[i]
    for i in range(4):
        record[k, _MEASURED_SIZE + i] = plant_state[i]
    record[k, _MEASURED_SIZE + 4] = plant.true_load_force(plant_state, plant_p)
    for i in range(law_out.size):
        record[k, law_column + i] = law_out[i]
    first_reference = law_column + law_out.size
    for i in range(reference.size):
        record[k, first_reference + i] = reference[i]


def _make_loops(control: Any) -> tuple[Any, Any]:
    """
    Return the compiled closed loops of a law: with the observer and without.

    The law's ``control`` is a constant of the closure, so each law gets loops of its own,
    compiled once per process (numba cannot cache a closure; the law's own functions and
    the plant's come from the disk cache). Passing ``control`` as an argument instead would
    key numba's cache on the function object, which no later process matches: every run
    would compile anew and add an entry to the cache.
    """

    @jit_uncached
    def with_observer(law_p: Any, law_state: npt.NDArray[np.float64],
                      observer_state: npt.NDArray[np.float64], observer_p: observer.ObserverParams,
                      sliding: int, plant_state: npt.NDArray[np.float64],
                      sensor_state: npt.NDArray[np.float64], plant_p: plant.PlantParams,
                      references: npt.NDArray[np.float64], record: npt.NDArray[np.float64],
                      clamped: npt.NDArray[np.float64]) -> None:
        measurement = np.empty(plant.MEASUREMENT_SIZE)
        held = np.zeros(1)
        estimates = np.empty(observer.ESTIMATE_SIZE)
        law_column = _FIRST_ESTIMATE + observer.ESTIMATE_SIZE
        law_out = np.empty(record.shape[1] - law_column - references.shape[1])
        for k in range(references.shape[0]):
            reference = references[k]
            plant.measure(plant_state, sensor_state, plant_p, measurement)
            observer.output(observer_state, measurement, observer_p, estimates)
            command = control(measurement, estimates, reference, law_state, law_p, law_out)
            observer.update(observer_state, measurement, law_out[sliding], observer_p)
            for i in range(observer.ESTIMATE_SIZE):
                record[k, _FIRST_ESTIMATE + i] = estimates[i]
            _record(record, k, measurement, plant_state, plant_p, law_out, reference,
                    law_column)
            clamped[k] = plant.step(plant_state, plant.hold_command(held, command, plant_p),
                                    plant_p) > 0

    @jit_uncached
    def alone(law_p: Any, law_state: npt.NDArray[np.float64], plant_state: npt.NDArray[np.float64],
              sensor_state: npt.NDArray[np.float64], plant_p: plant.PlantParams,
              references: npt.NDArray[np.float64], record: npt.NDArray[np.float64],
              clamped: npt.NDArray[np.float64]) -> None:
        measurement = np.empty(plant.MEASUREMENT_SIZE)
        held = np.zeros(1)
        no_estimates = np.full(observer.ESTIMATE_SIZE, np.nan)
        law_out = np.empty(record.shape[1] - _FIRST_ESTIMATE - references.shape[1])
        for k in range(references.shape[0]):
            reference = references[k]
            plant.measure(plant_state, sensor_state, plant_p, measurement)
            command = control(measurement, no_estimates, reference, law_state, law_p, law_out)
            _record(record, k, measurement, plant_state, plant_p, law_out, reference,
                    _FIRST_ESTIMATE)
            clamped[k] = plant.step(plant_state, plant.hold_command(held, command, plant_p),
                                    plant_p) > 0

    return with_observer, alone


_LOOPS: dict[str, tuple[Any, tuple[Any, Any]]] = {}


def _loops(law: laws.Law) -> tuple[Any, Any]:
    if law.name not in _LOOPS or _LOOPS[law.name][0] is not law.control:
        _LOOPS[law.name] = (law.control, _make_loops(law.control))
    return _LOOPS[law.name][1]


def run_info(values: Mapping[str, Any], controller: str, law: laws.Law | None = None,
             source: str = 'simulation') -> RunInfo:
    """Return the RunInfo of ``controller`` run with the flat parameters ``values``."""
    entry = laws.controller(controller)
    law = law or laws.law_module(entry)
    reference = trajectory.trajectory_from_parameters(values)
    estimates = [(name, field, bounds) for name, (field, bounds) in law.estimates(values).items()]
    if entry.observer is not None:
        damping = (values['observer.damping_min'], values['observer.damping_max'])
        bounds = {'d': (values['observer.disturbance_min'], values['observer.disturbance_max']),
                  'b1': damping, 'b2': damping}
        estimates = [(name, signal, bounds.get(name)) for name, signal in OBSERVER_ESTIMATES]
    return RunInfo(controller=controller, observer=entry.observer, label=entry.label,
                   trajectory=values['trajectory.kind'],
                   solenoid_on=values['load.solenoid_on'], sample_time=values['sample_time'],
                   max_command=values['valve.max_command'], period=reference.period,
                   pressure_limits=(values['hydraulics.tank_pressure'],
                                    values['hydraulics.supply_pressure']),
                   estimates=tuple(estimates), source=source)


def start_blend(references: npt.NDArray[np.float64], times: npt.NDArray[np.float64],
                plant_state: npt.NDArray[np.float64], sensor_state: npt.NDArray[np.float64],
                plant_p: plant.PlantParams, values: Mapping[str, Any]) -> npt.NDArray[np.float64]:
    """
    Return ``references`` with the controller's start blend, when the rod starts off them.

    The blend starts from the first measurement (taken on copies of the states; the noise
    generator is seeded again, so the run draws the same noise), as the node's BumplessStart
    does: the same function, sample by sample, from time 0.
    """
    first = np.empty(plant.MEASUREMENT_SIZE)
    plant.measure(plant_state.copy(), sensor_state.copy(), plant_p, first)
    plant.seed_noise(values['sensors.noise_seed'])
    blend_time = values['trajectory.blend_time']
    if abs(first[0] - references[0, 0]) <= trajectory.START_TOLERANCE:
        return references
    gaps = trajectory.blend_gaps(references[0], first[0], first[1])
    blended = references.copy()
    for k in range(times.size):
        if times[k] >= blend_time:
            break
        blended[k] = trajectory.blend_reference(references[k], gaps, times[k], blend_time)
    return blended


def simulate(values: Mapping[str, Any], controller: str, duration: float) -> RunData:
    """
    Run ``controller`` against the simulated plant for ``duration`` seconds.

    Parameters
    ----------
    values : dict
        Validated flat parameters (config.load_parameters).
    controller : str
        A name of the controller table (laws.CONTROLLERS).
    duration : float
        Simulated time [s]; ``round(duration / sample_time)`` samples.

    Returns
    -------
    RunData
        Measured and true signals, estimates (with an observer), the law's internals, the
        reference, the driving force, sample counter and stamps.

    Raises
    ------
    ValueError
        Unknown controller, or a duration shorter than one sample.
    ParameterError, TrajectoryError
        The selected law's (or the observer's) parameters are invalid together.

    """
    entry = laws.controller(controller)
    law = laws.law_module(entry)
    values = configure(values, controller)
    sample_time = values['sample_time']
    samples = int(round(duration / sample_time))
    if samples < 1:
        raise ValueError(f'duration {duration} s is shorter than one sample')
    times = np.arange(samples) * sample_time
    reference_trajectory = trajectory.trajectory_from_parameters(values)
    references = reference_trajectory.reference(times)
    plant_p = plant.plant_params(values)
    plant_state = plant.initial_state(plant_p, values['initial_position'])
    sensor_state = plant.initial_sensor_state(plant_state)
    plant.seed_noise(values['sensors.noise_seed'])
    references = start_blend(references, times, plant_state, sensor_state, plant_p, values)
    law_p = law.build_params(values)
    law_state = law.initial_state(values, plant_state[plant.ROD_VELOCITY])
    estimate_fields = observer.ESTIMATE_FIELDS if entry.observer is not None else ()
    columns = MEASURED + TRUE + estimate_fields + tuple(law.FIELDS) + REFERENCE
    record = np.empty((samples, len(columns)))
    clamped = np.empty(samples)
    run_with_observer, run_alone = _loops(law)
    if entry.observer is not None:
        observer_p = observer.observer_params(values)
        observer_state = observer.initial_state(values)
        run_with_observer(law_p, law_state, observer_state, observer_p, law.SLIDING_VARIABLE,
                          plant_state, sensor_state, plant_p, references, record, clamped)
    else:
        run_alone(law_p, law_state, plant_state, sensor_state, plant_p, references, record,
                  clamped)
    signals: dict[str, np.ndarray] = {
        'sample': np.arange(samples, dtype=np.int64),
        'stamp': np.arange(samples, dtype=np.int64) * int(round(sample_time * 1e9))}
    for index, name in enumerate(columns):
        signals[name] = record[:, index]
    # 1 where the pressure clamp acted in the step from this sample to the next.
    signals[PRESSURE_CLAMP] = clamped
    signals['driving_force'] = actuator.force(signals['piston_pressure'], signals['rod_pressure'],
                                              plant_p)
    return RunData(time=times, signals=signals, info=run_info(values, controller, law),
                   units=units_of(signals, dict(law.UNITS, **{PRESSURE_CLAMP: '1'})),
                   parameters=values)
