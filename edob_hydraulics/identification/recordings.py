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
MAX_FILLED = 5                # [samples] a gap filled in at most (a rig's bag loses a few)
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
    filled : int
        Samples missing from the bag (gaps of at most MAX_FILLED), filled in linearly.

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
    filled: int = 0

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
    dt = float(info.sample_time)
    grid = time
    if time.size >= 2:
        missing = np.rint(np.diff(time) / dt) - 1.0
        if np.any(np.abs(np.diff(time) - dt * (missing + 1.0)) > 0.01 * dt) or np.any(
                missing < 0.0):
            raise RefusedRecording(f'{path}: the sample times are not a multiple of the '
                                   f'sample time ({dt:g} s): the identification needs '
                                   'evenly spaced samples')
        if np.any(missing > MAX_FILLED):
            raise RefusedRecording(
                f'{path}: {int(np.count_nonzero(missing > MAX_FILLED))} gaps of more than '
                f'{MAX_FILLED} samples in the sample counter: the identification needs '
                'evenly spaced samples (read_parts cuts the bag at them)')
        grid = time[0] + dt * np.arange(int(round((time[-1] - time[0]) / dt)) + 1)

    def signal(name):
        # a few samples lost on the way to the bag: filled in linearly (held for the
        # command), counted in ``filled``
        values = np.asarray(run[name], dtype=float)
        if grid is time:
            return values
        if name == 'valve_command':
            return values[np.searchsorted(time, grid, side='right') - 1]
        return np.interp(grid, time, values)

    supply = (signal('supply_pressure') if 'supply_pressure' in run
              else np.full(grid.size, nominal_supply_pressure))
    supply = np.where(np.isfinite(supply), supply, nominal_supply_pressure)
    reference = np.column_stack([signal(name) for name in (
        'reference_position', 'reference_velocity', 'reference_acceleration',
        'reference_jerk')])
    return Segment(
        path=str(path), time=grid - grid[0] if grid.size else grid,
        position=signal('rod_position'), piston_pressure=signal('piston_pressure'),
        rod_pressure=signal('rod_pressure'), supply_pressure=supply,
        command=signal('valve_command'), reference=reference,
        sample_time=dt, controller=info.controller,
        solenoid_on=info.solenoid_on, max_command=float(info.max_command),
        recorded_velocity=signal('rod_velocity'),
        true_load_force=(signal('true_load_force') if 'true_load_force' in run else None),
        filled=int(grid.size - time.size))


def read_parts(path, nominal_supply_pressure, min_duration=MIN_DURATION):
    """
    Return the Segments of the bag ``path``, cut where more than MAX_FILLED samples are lost.

    A bag recorded from a loop over topics on a loaded host loses runs of samples; each
    stretch between such gaps that lasts at least ``min_duration`` is a Segment of its own
    (``path`` names its part); the shorter ones are left out.

    Raises
    ------
    RefusedRecording
        As ``read``, or no stretch between gaps lasts ``min_duration``.

    """
    try:
        recording = read_bag(path)
        run, _ = align(recording)
    except (BagError, EvaluationError) as error:
        raise RefusedRecording(' '.join(str(error).split())) from None
    time = np.asarray(run.time, dtype=float)
    dt = float(run.info.sample_time)
    if time.size < 2:
        return [read(path, nominal_supply_pressure)]
    cuts = np.flatnonzero(np.rint(np.diff(time) / dt) - 1.0 > MAX_FILLED) + 1
    if cuts.size == 0:
        return [read(path, nominal_supply_pressure)]
    whole = read_unfilled(path, nominal_supply_pressure, run)
    parts = []
    for number, (start, stop) in enumerate(zip(np.r_[0, cuts], np.r_[cuts, time.size])):
        if (stop - start) * dt >= min_duration:
            part = _filled(whole.part(start, stop), time[start:stop], dt)
            parts.append(dataclasses.replace(part, path=f'{path} (part {number + 1})'))
    if not parts:
        raise RefusedRecording(f'{path}: {cuts.size} gaps of more than {MAX_FILLED} samples '
                               f'leave no stretch of {min_duration:g} s between them')
    return parts


def read_unfilled(path, nominal_supply_pressure, run):
    """Return the aligned samples of ``run`` as one Segment, gaps left as they are."""
    info = run.info
    time = np.asarray(run.time, dtype=float)
    supply = (np.asarray(run['supply_pressure'], dtype=float) if 'supply_pressure' in run
              else np.full(time.size, nominal_supply_pressure))
    supply = np.where(np.isfinite(supply), supply, nominal_supply_pressure)
    reference = np.column_stack([np.asarray(run[name], dtype=float) for name in (
        'reference_position', 'reference_velocity', 'reference_acceleration',
        'reference_jerk')])
    return Segment(
        path=str(path), time=time, position=np.asarray(run['rod_position'], dtype=float),
        piston_pressure=np.asarray(run['piston_pressure'], dtype=float),
        rod_pressure=np.asarray(run['rod_pressure'], dtype=float), supply_pressure=supply,
        command=np.asarray(run['valve_command'], dtype=float), reference=reference,
        sample_time=float(info.sample_time), controller=info.controller,
        solenoid_on=info.solenoid_on, max_command=float(info.max_command),
        recorded_velocity=np.asarray(run['rod_velocity'], dtype=float),
        true_load_force=(np.asarray(run['true_load_force'], dtype=float)
                         if 'true_load_force' in run else None))


def _filled(segment, time, dt):
    """Return ``segment`` on an even grid: its few lost samples filled in (``read``)."""
    grid = time[0] + dt * np.arange(int(round((time[-1] - time[0]) / dt)) + 1)
    held = np.searchsorted(time, grid, side='right') - 1

    def fill(values):
        return values if values is None else np.interp(grid, time, values)
    return dataclasses.replace(
        segment, time=grid - grid[0], position=fill(segment.position),
        piston_pressure=fill(segment.piston_pressure), rod_pressure=fill(segment.rod_pressure),
        supply_pressure=fill(segment.supply_pressure), command=segment.command[held],
        reference=np.column_stack([fill(column) for column in segment.reference.T]),
        recorded_velocity=fill(segment.recorded_velocity),
        true_load_force=fill(segment.true_load_force), filled=int(grid.size - time.size))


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
