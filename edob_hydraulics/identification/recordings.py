"""
Recordings as the identification reads them: one Segment of aligned samples per bag.

A bag of the topic contract (plant_sim's or the bridge's, as edob-evaluate reads it:
``bag.read_bag``, aligned by sample stamp by ``evaluation.align``) gives the measurement
(x1, P1, P2, Ps), the valve command u and the reference, and its run info (controller,
solenoid, sample time, valve limit). The measured velocity is not used: the bridge's is a
backward difference (half a sample late, noisy); the identification differentiates the
position itself (numerics.SavitzkyGolay).

``check`` refuses what cannot be identified from, with one line naming what is missing:
a bag too short, no excitation (the rod or the valve hardly moves), a valve saturated
throughout, no velocity reversals.
"""

import dataclasses

from edob_hydraulics.bag import read_bag
from edob_hydraulics.bag.errors import BagError
from edob_hydraulics.evaluation.align import align
from edob_hydraulics.evaluation.settings import EvaluationError
from edob_hydraulics.identification.errors import RefusedRecording
import numpy as np

MIN_DURATION = 2.0            # [s] of aligned samples a bag must have
MIN_TRAVEL = 2.0e-3           # [m] peak-to-peak rod travel that counts as moving
MIN_COMMAND_SPAN = 0.05       # [V] peak-to-peak valve command that counts as exciting
SATURATION_MARGIN = 1.0e-6    # [V] a command this close to the limit is saturated
MIN_UNSATURATED = 0.2         # fraction of samples the valve must be off its limit
MIN_REVERSALS = 4             # velocity sign changes the load's fit needs
MOVING_SPEED = 2.0e-3         # [m/s] a speed above which a sign counts for reversals


@dataclasses.dataclass
class Segment:
    """
    The aligned samples of one recording (or a part of one), SI units.

    Attributes
    ----------
    path : str
        The bag.
    time, position, piston_pressure, rod_pressure, supply_pressure, command : numpy.ndarray
        [s], x1 [m], P1, P2, Ps [Pa], u [V] of each sample.
    reference : numpy.ndarray
        ``(n, 4)`` xd and its three derivatives.
    sample_time : float
        [s].
    controller : str or None
        The controller the bag names (custom_data), for the closed-loop replay.
    solenoid_on : bool or None
        The shock absorber's solenoid, as the bag says.
    max_command : float
        [V] the valve limit.
    recorded_velocity : numpy.ndarray
        The measurement's x2, only to tell how it was measured.
    true_load_force : numpy.ndarray or None
        plant_sim's true load force, where the bag has it (never used by a fit).

    """

    path: str
    time: np.ndarray
    position: np.ndarray
    piston_pressure: np.ndarray
    rod_pressure: np.ndarray
    supply_pressure: np.ndarray
    command: np.ndarray
    reference: np.ndarray
    sample_time: float
    controller: object
    solenoid_on: object
    max_command: float
    recorded_velocity: np.ndarray
    true_load_force: object = None

    def __len__(self):
        """Return the number of samples."""
        return int(self.time.size)

    def part(self, start, stop):
        """Return the samples ``start:stop`` as a Segment (time kept as recorded)."""
        cut = slice(start, stop)
        return dataclasses.replace(
            self, time=self.time[cut], position=self.position[cut],
            piston_pressure=self.piston_pressure[cut], rod_pressure=self.rod_pressure[cut],
            supply_pressure=self.supply_pressure[cut], command=self.command[cut],
            reference=self.reference[cut], recorded_velocity=self.recorded_velocity[cut],
            true_load_force=None if self.true_load_force is None
            else self.true_load_force[cut])


def read(path, nominal_supply_pressure):
    """
    Return the Segment of the bag ``path``.

    Raises
    ------
    RefusedRecording
        Not a bag, missing topics, no common samples (the reader's one line), or a sample
        time that varies.

    """
    try:
        recording = read_bag(path)
        run, _ = align(recording)
    except (BagError, EvaluationError) as error:
        raise RefusedRecording(' '.join(str(error).split())) from None
    info = run.info
    time = np.asarray(run.time, dtype=float)
    if time.size >= 2:
        steps = np.diff(time)
        if np.any(np.abs(steps - info.sample_time) > 0.01 * info.sample_time):
            gaps = int(np.count_nonzero(np.abs(steps - info.sample_time)
                                        > 0.01 * info.sample_time))
            raise RefusedRecording(f'{path}: {gaps} gaps in the sample counter: the '
                                   'identification needs evenly spaced samples')
    supply = (np.asarray(run['supply_pressure'], dtype=float) if 'supply_pressure' in run
              else np.full(time.size, nominal_supply_pressure))
    supply = np.where(np.isfinite(supply), supply, nominal_supply_pressure)
    reference = np.column_stack([run[name] for name in (
        'reference_position', 'reference_velocity', 'reference_acceleration',
        'reference_jerk')])
    return Segment(
        path=str(path), time=time - time[0] if time.size else time,
        position=np.asarray(run['rod_position'], dtype=float),
        piston_pressure=np.asarray(run['piston_pressure'], dtype=float),
        rod_pressure=np.asarray(run['rod_pressure'], dtype=float), supply_pressure=supply,
        command=np.asarray(run['valve_command'], dtype=float), reference=reference,
        sample_time=float(info.sample_time), controller=info.controller,
        solenoid_on=info.solenoid_on, max_command=float(info.max_command),
        recorded_velocity=np.asarray(run['rod_velocity'], dtype=float),
        true_load_force=(np.asarray(run['true_load_force'], dtype=float)
                         if 'true_load_force' in run else None))


def check(segment, min_duration=MIN_DURATION):
    """
    Refuse a Segment that cannot be identified from; return it otherwise.

    Raises
    ------
    RefusedRecording
        One line naming what is missing: duration, travel, valve excitation, an unsaturated
        valve, velocity reversals, or finite values.

    """
    path = segment.path
    duration = len(segment) * segment.sample_time
    if duration < min_duration:
        raise RefusedRecording(f'{path}: too short: {duration:.3g} s of aligned samples, the '
                               f'identification needs at least {min_duration:g} s')
    for name in ('position', 'piston_pressure', 'rod_pressure', 'command'):
        if not np.all(np.isfinite(getattr(segment, name))):
            raise RefusedRecording(f'{path}: {name.replace("_", " ")} has non-finite samples')
    command = segment.command
    if np.ptp(command) < MIN_COMMAND_SPAN:
        raise RefusedRecording(f'{path}: no excitation: the valve command spans only '
                               f'{np.ptp(command):.3g} V (at least {MIN_COMMAND_SPAN:g} V)')
    travel = np.ptp(segment.position)
    if travel < MIN_TRAVEL:
        raise RefusedRecording(f'{path}: no excitation: the rod travels only '
                               f'{travel * 1e3:.3g} mm (at least {MIN_TRAVEL * 1e3:g} mm)')
    free = np.abs(command) < segment.max_command - SATURATION_MARGIN
    if np.mean(free) < MIN_UNSATURATED:
        raise RefusedRecording(f'{path}: the valve is saturated at +-{segment.max_command:g} V '
                               f'in {100.0 * (1.0 - np.mean(free)):.3g} % of the samples: '
                               'its flow is not observable')
    velocity = np.diff(segment.position)
    smooth = np.convolve(velocity, np.ones(51) / 51.0, mode='valid')
    moving = smooth[np.abs(smooth) > MOVING_SPEED * segment.sample_time]
    reversals = int(np.count_nonzero(np.diff(np.sign(moving)) != 0))
    if reversals < MIN_REVERSALS:
        raise RefusedRecording(f'{path}: no excitation of the load: {reversals} velocity '
                               f'reversals (at least {MIN_REVERSALS}); run an excitation '
                               '(identification.excitation)')
    return segment
