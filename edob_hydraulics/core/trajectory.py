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
Reference trajectories with analytic derivatives up to jerk.

Every trajectory gives ``[xd, xd', xd'', xd''']`` at any time (the cascade controller needs
the jerk in a3', eq. 29):

- ``slow`` and ``fast``: the paper's sinusoids ``offset + amplitude sin(w t + phase)``
  (Figs. 6 and 21);
- ``point_to_point``: a 7th-order polynomial move, zero velocity, acceleration and jerk at both
  ends, so the jerk is continuous and bounded (max |xd'''| = 52.5 h / T^3 for a move of h in T);
- ``csv``: a table with header ``time,position[,velocity,acceleration,jerk]``; missing
  derivatives come from central differences of the next lower column, values in between
  from linear interpolation, and the ends are held at rest.

``blend_reference`` starts a reference over from the rod's measured state (position x0 and
velocity v0 at t0: a first activate, a release of the e-stop, a re-arm)::

    r(t) = xd(t) + w(tau) (g0 + g1 (t - t0)),   g0 = x0 - xd(t0),   g1 = v0 - xd'(t0)

with ``tau = (t - t0) / blend_time`` and ``w = 1 - septic(tau)``, the septic of the
point-to-point move. w and its first three derivatives are 1, 0, 0, 0 at tau = 0 and
0, 0, 0, 0 at tau = 1: the reference leaves x0 with the rod's velocity v0 (a rod held at
rest: at rest), and joins xd with all four columns continuous. A rod that kept on its
reference (a hold of a few samples) gives g0, g1 near 0: the blend hardly departs from xd.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import os
import stat
from typing import Any, cast, Mapping, Sequence

from edob_hydraulics.core.errors import TrajectoryError
import numpy as np
import numpy.typing as npt

REFERENCE_FIELDS = ('position', 'velocity', 'acceleration', 'jerk')
REFERENCE_SIZE = 4
CSV_COLUMNS = ('time',) + REFERENCE_FIELDS
# [m] a run whose first measured position is this near its reference starts on it, unblended.
START_TOLERANCE = 1.0e-4
CSV_LIMIT = 4 * 1024 * 1024   # [bytes] about 100 000 rows: far more than any reference needs


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """A reference trajectory; ``reference(times)`` gives an ``(n, 4)`` array."""

    kind: str
    offset: float = 0.0
    amplitude: float = 0.0
    angular_frequency: float = 0.0
    phase: float = 0.0
    start_position: float = 0.0
    goal_position: float = 0.0
    move_start_time: float = 0.0
    move_duration: float = 1.0
    table: np.ndarray | None = None   # csv: the (n, 5) table of read_csv_table
    frequencies: tuple[float, ...] = ()       # [Hz] multisine components
    speed: float = 0.0            # [m/s] multisine: each component's velocity amplitude
    fade: float = 0.0             # [s] multisine: raised-cosine fade-in from rest

    @property
    def period(self) -> float | None:
        """Return the period [s] of a sinusoid, or None for a non-periodic trajectory."""
        if self.kind in ('slow', 'fast') and self.angular_frequency > 0.0:
            return 2.0 * math.pi / self.angular_frequency
        return None

    def reference(self, times: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Return ``[xd, xd', xd'', xd''']`` for each time in ``times`` as an (n, 4) array."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        if self.kind in ('slow', 'fast'):
            return _sinusoid(times, self.offset, self.amplitude, self.angular_frequency,
                             self.phase)
        if self.kind == 'point_to_point':
            return _septic_move(times, self.start_position, self.goal_position,
                                self.move_start_time, self.move_duration)
        if self.kind == 'multisine':
            return multisine(times, self.offset, self.frequencies, self.speed, self.fade)
        return _interpolate_table(times, cast(np.ndarray, self.table))

    def reference_row(self, time: float) -> npt.NDArray[np.float64]:
        """
        Return ``[xd, xd', xd'', xd''']`` at one ``time`` [s] (``reference`` of one sample).

        The sinusoid in plain floats: the nodes take one row per sample, where numpy's
        arrays of one cost ten times the arithmetic.
        """
        if self.kind not in ('slow', 'fast'):
            return self.reference(time)[0]
        angle = self.angular_frequency * time + self.phase
        sine, cosine = math.sin(angle), math.cos(angle)
        amplitude, omega = self.amplitude, self.angular_frequency
        return np.array((self.offset + amplitude * sine, amplitude * omega * cosine,
                         -amplitude * omega ** 2 * sine, -amplitude * omega ** 3 * cosine))

    def position_range(self) -> tuple[float, float]:
        """Return ``(lowest, highest)`` position [m] the reference takes, at any time."""
        if self.kind in ('slow', 'fast'):
            return self.offset - abs(self.amplitude), self.offset + abs(self.amplitude)
        if self.kind == 'point_to_point':   # the septic move is monotonic
            return (min(self.start_position, self.goal_position),
                    max(self.start_position, self.goal_position))
        if self.kind == 'multisine':   # each component's swing about its start, faded
            low = high = 0.0
            for frequency, phase in zip(self.frequencies, schroeder_phases(self.frequencies)):
                amplitude = self.speed / (2.0 * math.pi * frequency)
                low -= amplitude * (1.0 + math.sin(phase))
                high += amplitude * (1.0 - math.sin(phase))
            return self.offset + low, self.offset + high
        table = cast(np.ndarray, self.table)
        return float(np.min(table[:, 1])), float(np.max(table[:, 1]))


def _sinusoid(times: npt.NDArray[np.float64], offset: float, amplitude: float, omega: float,
              phase: float) -> npt.NDArray[np.float64]:
    angle = omega * times + phase
    sine = np.sin(angle)
    cosine = np.cos(angle)
    out = np.empty((times.size, REFERENCE_SIZE))
    out[:, 0] = offset + amplitude * sine
    out[:, 1] = amplitude * omega * cosine
    out[:, 2] = -amplitude * omega ** 2 * sine
    out[:, 3] = -amplitude * omega ** 3 * cosine
    return out


def schroeder_phases(frequencies: Sequence[float] | npt.NDArray[Any]) -> list[float]:
    """Return the Schroeder phases of equal components: a low crest factor."""
    count = len(frequencies)
    return [-math.pi * k * (k + 1) / count for k in range(count)]


def multisine_frequencies(lowest: float, highest: float, count: int) -> tuple[float, ...]:
    """Return ``count`` frequencies [Hz] spread logarithmically over [lowest, highest]."""
    if count == 1:
        return (float(lowest),)
    return tuple(float(value) for value in np.geomspace(lowest, highest, count))


def multisine(times: npt.ArrayLike, centre: float, frequencies: Sequence[float], speed: float,
              fade: float = 0.0, end: float | None = None) -> npt.NDArray[np.float64]:
    """
    Return ``(n, 4)`` position, velocity, acceleration and jerk of an excitation multisine.

    A sum of sines with Schroeder phases, each component of the same velocity amplitude
    ``speed`` [m/s] (its position amplitude ``speed / (2 pi f)``), so that every speed band
    is visited with many reversals (what identifying the load needs): it starts at rest at
    ``centre`` [m], fading in over ``fade`` [s] by a raised cosine, and fades out towards
    ``end`` [s] when given (a finite CSV), so the derivatives stay continuous.
    """
    times = np.atleast_1d(np.asarray(times, dtype=float))
    terms = np.zeros((times.size, REFERENCE_SIZE))
    for frequency, phase in zip(frequencies, schroeder_phases(frequencies)):
        omega = 2.0 * math.pi * frequency
        amplitude = speed / omega
        argument = omega * times + phase
        terms[:, 0] += amplitude * (np.sin(argument) - math.sin(phase))
        terms[:, 1] += amplitude * omega * np.cos(argument)
        terms[:, 2] -= amplitude * omega ** 2 * np.sin(argument)
        terms[:, 3] -= amplitude * omega ** 3 * np.cos(argument)
    window = _fade_window(times, fade, end)
    result = np.zeros_like(terms)
    for order in range(REFERENCE_SIZE):   # the product rule on window(t) * terms(t)
        for inner in range(order + 1):
            result[:, order] += math.comb(order, inner) * window[:, order - inner] * \
                terms[:, inner]
    result[:, 0] += centre
    return result


def _fade_window(times: npt.NDArray[np.float64], fade: float,
                 end: float | None = None) -> npt.NDArray[np.float64]:
    """Return ``(n, 4)``: the raised-cosine fade window and its first three derivatives."""
    window = np.zeros((times.size, REFERENCE_SIZE))
    window[:, 0] = 1.0
    if fade <= 0.0:
        return window
    edges = [(np.maximum(times, 0.0), 1.0)]
    if end is not None:
        edges.append((end - times, -1.0))
    rate = math.pi / fade
    for edge, sign in edges:
        inside = edge < fade
        phase = rate * edge[inside]
        # The other edge is flat (1) wherever this one acts, so the derivatives add.
        window[inside, 0] *= 0.5 - 0.5 * np.cos(phase)
        window[inside, 1] = sign * 0.5 * rate * np.sin(phase)
        window[inside, 2] = 0.5 * rate ** 2 * np.cos(phase)
        window[inside, 3] = -sign * 0.5 * rate ** 3 * np.sin(phase)
    return window


def _septic_move(times: npt.NDArray[np.float64], start: float, goal: float, start_time: float,
                 duration: float) -> npt.NDArray[np.float64]:
    tau = np.clip((times - start_time) / duration, 0.0, 1.0)
    moving = (times > start_time) & (times < start_time + duration)
    height = goal - start
    shape = tau ** 4 * (35.0 - 84.0 * tau + 70.0 * tau ** 2 - 20.0 * tau ** 3)
    speed = tau ** 3 * (140.0 - 420.0 * tau + 420.0 * tau ** 2 - 140.0 * tau ** 3)
    accel = tau ** 2 * (420.0 - 1680.0 * tau + 2100.0 * tau ** 2 - 840.0 * tau ** 3)
    jerk = tau * (840.0 - 5040.0 * tau + 8400.0 * tau ** 2 - 4200.0 * tau ** 3)
    out = np.empty((times.size, REFERENCE_SIZE))
    out[:, 0] = start + height * shape
    out[:, 1] = np.where(moving, height * speed / duration, 0.0)
    out[:, 2] = np.where(moving, height * accel / duration ** 2, 0.0)
    out[:, 3] = np.where(moving, height * jerk / duration ** 3, 0.0)
    return out


def blend_weight(tau: float) -> tuple[float, float, float, float]:
    """
    Return ``(w, dw/dtau, d2w/dtau2, d3w/dtau3)`` of the blend weight at ``tau``.

    ``w = 1 - tau^4 (35 - 84 tau + 70 tau^2 - 20 tau^3)``: 1 at 0, 0 at 1, its first three
    derivatives 0 at both ends (held: 1 before 0, 0 after 1).
    """
    if tau <= 0.0:
        return 1.0, 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 0.0, 0.0, 0.0, 0.0
    shape = tau ** 4 * (35.0 - 84.0 * tau + 70.0 * tau ** 2 - 20.0 * tau ** 3)
    speed = tau ** 3 * (140.0 - 420.0 * tau + 420.0 * tau ** 2 - 140.0 * tau ** 3)
    accel = tau ** 2 * (420.0 - 1680.0 * tau + 2100.0 * tau ** 2 - 840.0 * tau ** 3)
    jerk = tau * (840.0 - 5040.0 * tau + 8400.0 * tau ** 2 - 4200.0 * tau ** 3)
    return 1.0 - shape, -speed, -accel, -jerk


def blend_gaps(reference: npt.NDArray[np.float64] | Sequence[float], position: float,
               velocity: float) -> tuple[float, float]:
    """Return ``(g0, g1)``: the rod's position and velocity less the reference row's."""
    return float(position) - float(reference[0]), float(velocity) - float(reference[1])


def blend_reference(reference: npt.ArrayLike, gaps: tuple[float, float], elapsed: float,
                    blend_time: float) -> npt.NDArray[np.float64]:
    """
    Return the reference row ``reference`` blended from the rod's state (module docstring).

    ``r = xd + w G`` with ``G = g0 + g1 (t - t0)``, and its derivatives by the product rule
    (``G' = g1``, ``G'' = 0``): ``r' = xd' + w' G + w g1``, ``r'' = xd'' + w'' G + 2 w' g1``,
    ``r''' = xd''' + w''' G + 3 w'' g1``; the time derivatives of w are
    ``d^n w / dtau^n / blend_time^n``.

    Parameters
    ----------
    reference : ndarray
        The trajectory's four columns (REFERENCE_FIELDS) at this time.
    gaps : tuple
        ``(g0, g1)`` of the start (``blend_gaps``) [m, m/s].
    elapsed : float
        [s] since the blend started.
    blend_time : float
        [s] the blend takes; 0 gives the trajectory at once.

    Raises
    ------
    TrajectoryError
        A negative or non-finite ``blend_time`` or ``elapsed``, non-finite gaps.

    """
    if not (math.isfinite(blend_time) and blend_time >= 0.0):
        raise TrajectoryError(f'trajectory.blend_time: {blend_time!r} s is not a finite '
                              'time >= 0')
    gap, velocity_gap = gaps
    if not (math.isfinite(elapsed) and elapsed >= 0.0 and math.isfinite(gap)
            and math.isfinite(velocity_gap)):
        raise TrajectoryError(f'a blend with gaps {gap!r} m, {velocity_gap!r} m/s, '
                              f'{elapsed!r} s ago: not finite gaps and a finite time >= 0')
    out = np.array(reference, dtype=float)
    if blend_time == 0.0 or elapsed >= blend_time:
        return out
    w0, w1, w2, w3 = blend_weight(elapsed / blend_time)
    w1, w2, w3 = w1 / blend_time, w2 / blend_time ** 2, w3 / blend_time ** 3
    offset = gap + velocity_gap * elapsed
    out[0] += w0 * offset
    out[1] += w1 * offset + w0 * velocity_gap
    out[2] += w2 * offset + 2.0 * w1 * velocity_gap
    out[3] += w3 * offset + 3.0 * w2 * velocity_gap
    return out


def _interpolate_table(times: npt.NDArray[np.float64],
                       table: np.ndarray) -> npt.NDArray[np.float64]:
    out = np.empty((times.size, REFERENCE_SIZE))
    inside = (times >= table[0, 0]) & (times <= table[-1, 0])
    for column in range(REFERENCE_SIZE):
        values = np.interp(times, table[:, 0], table[:, column + 1])
        if column > 0:
            values = np.where(inside, values, 0.0)  # at rest before and after the table
        out[:, column] = values
    return out


def _csv_text(path: str | os.PathLike[str]) -> str:
    """Return the text of a trajectory CSV: a regular file of at most CSV_LIMIT bytes."""
    try:
        # Non-blocking open: a FIFO would block the open itself until a writer comes.
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        with open(descriptor, 'rb') as stream:
            if not stat.S_ISREG(os.fstat(descriptor).st_mode):
                raise TrajectoryError(f'trajectory CSV {path}: not a regular file')
            raw = stream.read(CSV_LIMIT + 1)   # /proc files say they are empty: read a bound
    except OSError as error:
        raise TrajectoryError(f'trajectory CSV {path}: cannot read '
                              f'({error.strerror or "error"})') from None
    if len(raw) > CSV_LIMIT:
        raise TrajectoryError(f'trajectory CSV {path}: larger than {CSV_LIMIT} bytes')
    try:
        return raw.decode('utf-8')
    except UnicodeDecodeError:
        raise TrajectoryError(f'trajectory CSV {path}: not UTF-8 text') from None


def read_csv_table(path: str | os.PathLike[str]) -> npt.NDArray[np.float64]:
    """
    Read a trajectory CSV into an (n, 5) array ``[t, x, x', x'', x''']``.

    No error message quotes the file: a refusal may travel back through ``ros2 param set``
    to whoever named the file (a path to /etc/passwd must not return its first line).

    Raises
    ------
    TrajectoryError
        Not a regular file, larger than CSV_LIMIT, unreadable or not UTF-8, missing
        ``time``/``position`` columns, unknown columns, non-numeric or non-finite values,
        fewer than two rows, or times not strictly increasing.

    """
    reader = csv.reader(io.StringIO(_csv_text(path), newline=''))
    try:
        rows = list(reader)
    except csv.Error:   # a field beyond csv's limit, a NUL byte: no message of its quotes it
        raise TrajectoryError(f'trajectory CSV {path} line {reader.line_num}: not a CSV '
                              'row') from None
    rows = [row for row in rows if row and not row[0].lstrip().startswith('#')]
    if not rows:
        raise TrajectoryError(f'trajectory CSV {path}: empty')
    header = [name.strip() for name in rows[0]]
    unknown = [index for index, name in enumerate(header, start=1) if name not in CSV_COLUMNS]
    if unknown:
        raise TrajectoryError(f'trajectory CSV {path}: column {unknown[0]} of the header is '
                              f'not one of {", ".join(CSV_COLUMNS)}')
    for required in ('time', 'position'):
        if required not in header:
            raise TrajectoryError(f'trajectory CSV {path}: no {required!r} column')
    numbers: list[list[float]] = []
    for number, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise TrajectoryError(f'trajectory CSV {path} line {number}: expected '
                                  f'{len(header)} values, got {len(row)}')
        try:
            numbers.append([float(value) for value in row])
        except ValueError:
            raise TrajectoryError(f'trajectory CSV {path} line {number}: not a number') from None
    if len(numbers) < 2:
        raise TrajectoryError(f'trajectory CSV {path}: needs at least two rows')
    data = np.asarray(numbers)
    if not np.all(np.isfinite(data)):
        raise TrajectoryError(f'trajectory CSV {path}: non-finite value')
    time = data[:, header.index('time')]
    if np.any(np.diff(time) <= 0.0):
        raise TrajectoryError(f'trajectory CSV {path}: time must increase strictly')
    table = np.empty((time.size, REFERENCE_SIZE + 1))
    table[:, 0] = time
    previous: Any = None   # the position column first: every table has one
    for column, name in enumerate(REFERENCE_FIELDS, start=1):
        if name in header:
            table[:, column] = data[:, header.index(name)]
        else:
            table[:, column] = np.gradient(previous, time)
        previous = table[:, column]
    return table


ROUNDING = 1e-9   # [m] a reference exactly at a margin, given in decimal text, is taken
# The parameters that place each kind of reference (what a refusal names).
PLACED_BY = {'slow': 'trajectory.offset and trajectory.amplitude',
             'fast': 'trajectory.offset and trajectory.amplitude',
             'point_to_point': 'trajectory.start_position and trajectory.goal_position',
             'csv': 'trajectory.csv_file',
             'multisine': 'trajectory.offset and trajectory.multisine_speed'}


def trajectory_from_parameters(values: Mapping[str, Any]) -> Trajectory:
    """
    Build the Trajectory that the flat parameters describe.

    Where ``values`` hold the stroke (``cylinder.stroke``, ``trajectory.stroke_margin``),
    a reference that leaves [margin, stroke - margin] anywhere along it is refused: the rod
    would be driven into a soft limit or an end stop.

    Raises
    ------
    TrajectoryError
        An unknown kind, an unreadable CSV, or a reference beyond the stroke (naming the
        parameters that place it).

    """
    built = _build(values)
    if 'cylinder.stroke' in values and 'trajectory.stroke_margin' in values:
        stroke, margin = values['cylinder.stroke'], values['trajectory.stroke_margin']
        lowest, highest = built.position_range()
        if lowest < margin - ROUNDING or highest > stroke - margin + ROUNDING:
            raise TrajectoryError(
                f'{PLACED_BY[built.kind]}: the reference spans [{lowest:g}, {highest:g}] m, '
                f'beyond [{margin:g}, {stroke - margin:g}] m (cylinder.stroke {stroke:g} m '
                f'less trajectory.stroke_margin {margin:g} m at each end)')
    return built


def _build(values: Mapping[str, Any]) -> Trajectory:
    kind = values['trajectory.kind']
    common = {'offset': values['trajectory.offset'], 'amplitude': values['trajectory.amplitude'],
              'phase': values['trajectory.phase']}
    if kind == 'slow':
        return Trajectory(kind, angular_frequency=values['trajectory.slow_angular_frequency'],
                          **common)
    if kind == 'fast':
        return Trajectory(kind, angular_frequency=values['trajectory.fast_angular_frequency'],
                          **common)
    if kind == 'point_to_point':
        return Trajectory(kind, start_position=values['trajectory.start_position'],
                          goal_position=values['trajectory.goal_position'],
                          move_start_time=values['trajectory.move_start_time'],
                          move_duration=values['trajectory.move_duration'])
    if kind == 'multisine':
        lowest = values['trajectory.multisine_lowest_frequency']
        highest = values['trajectory.multisine_highest_frequency']
        if highest < lowest:
            raise TrajectoryError(f'trajectory.multisine_highest_frequency {highest:g} Hz is '
                                  'below trajectory.multisine_lowest_frequency '
                                  f'{lowest:g} Hz')
        return Trajectory(kind, offset=values['trajectory.offset'],
                          frequencies=multisine_frequencies(
                              lowest, highest, values['trajectory.multisine_components']),
                          speed=values['trajectory.multisine_speed'],
                          fade=values['trajectory.multisine_fade'])
    if kind == 'csv':
        if not values['trajectory.csv_file']:
            raise TrajectoryError('trajectory.kind is csv but trajectory.csv_file is empty')
        return Trajectory(kind, table=read_csv_table(values['trajectory.csv_file']))
    raise TrajectoryError(f'trajectory.kind: unknown trajectory {kind!r}')
