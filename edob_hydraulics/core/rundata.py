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
RunData: the per-sample data of one run, simulated or recorded, in one type.

As python-control's ``TimeResponseData`` is for its simulations, RunData is what every
simulation returns (``simulation.simulate``) and what the bag evaluation builds from a
recording (``evaluation.align``); the metrics (``metrics.summary``), the figures
(``plotting``) and the CSV export take it, whichever it came from.

A signal has one name everywhere (``tracking_error``, ``piston_pressure``); its SI unit is
in a side table (``units``), never in the name. ``info`` (RunInfo) says what the run was.
"""

from __future__ import annotations

import dataclasses
import io
from typing import Any, Iterable, Mapping, TextIO

import numpy as np

# The signals a run can have besides a law's internals (whose units the law gives).
SIGNAL_UNITS = {
    'sample': '1',
    'stamp': 'ns',
    'rod_position': 'm',
    'rod_velocity': 'm/s',
    'piston_pressure': 'Pa',
    'rod_pressure': 'Pa',
    'supply_pressure': 'Pa',
    'driving_force': 'N',
    'true_position': 'm',
    'true_velocity': 'm/s',
    'true_piston_pressure': 'Pa',
    'true_rod_pressure': 'Pa',
    'true_load_force': 'N',
    'reference_position': 'm',
    'reference_velocity': 'm/s',
    'reference_acceleration': 'm/s^2',
    'reference_jerk': 'm/s^3',
    'tracking_error': 'm',
    'valve_command': 'V',
    'velocity_estimate': 'm/s',
    'damping_extend_estimate': 'N s^2/m^2',
    'damping_retract_estimate': 'N s^2/m^2',
    'disturbance_estimate': 'N',
    'load_force_estimate': 'N',
    'sliding_variable': 'm/s',
}
# Signals that are integer counters, written as integers.
INTEGER_SIGNALS = ('sample', 'stamp')


@dataclasses.dataclass(frozen=True)
class RunInfo:
    """
    What a run was: its controller, scenario and the settings its metrics need.

    Attributes
    ----------
    controller : str or None
        The controller's table name, None when a recording does not say.
    observer : str or None
        The observer configuration it ran with (``edob``, ``dob``, ``none``), None without
        the observer; ``unknown`` for a recording with the observer's estimates whose
        controller it does not name.
    label : str
        How figures and reports name the run.
    trajectory : str or None
        The reference kind (``slow``, ``fast``, ...), None when not known.
    solenoid_on : bool or None
        The shock absorber's solenoid, None when not known.
    sample_time : float
        [s].
    max_command : float
        Valve limit [V], for the saturation figures.
    period : float or None
        Reference period [s] for the per-cycle figures; None: not periodic.
    pressure_limits : tuple or None
        ``(Pt, Ps)`` [Pa] where known.
    estimates : tuple
        ``((metric name, signal, (low, high) or None), ...)``: the estimates of the run and
        the bounds they must stay within.
    source : str
        ``simulation``, or the bag a recording came from.

    """

    controller: str | None = None
    observer: str | None = None
    label: str = ''
    trajectory: str | None = None
    solenoid_on: bool | None = None
    sample_time: float | None = None
    max_command: float | None = None
    period: float | None = None
    pressure_limits: tuple[float, float] | None = None
    estimates: tuple = ()
    source: str = ''

    @property
    def scenario(self) -> str | None:
        """Return ``<trajectory> trajectory, solenoid <on|off>`` as far as it is known."""
        parts: list[str] = []
        if self.trajectory:
            parts.append(f'{self.trajectory} trajectory')
        if self.solenoid_on is not None:
            parts.append(f'solenoid {"on" if self.solenoid_on else "off"}')
        return ', '.join(parts) or None


@dataclasses.dataclass(frozen=True, eq=False)
class RunData:
    """
    Per-sample signals of one run on a common time axis.

    Attributes
    ----------
    time : numpy.ndarray
        Seconds since the first sample.
    signals : dict
        ``{name: array}``, each as long as ``time``; NaN where a recorded signal has no
        value for a sample.
    info : RunInfo
        What the run was.
    units : dict
        ``{name: SI unit}`` of every signal.
    parameters : dict or None
        The flat parameters of a simulation; None for a recording.

    """

    time: np.ndarray
    signals: dict[str, np.ndarray]
    info: RunInfo
    units: dict[str, str]
    parameters: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        """Check that every signal has a unit and the length of ``time``."""
        for name, values in self.signals.items():
            if name not in self.units:
                raise ValueError(f'signal {name!r} has no unit')
            if len(values) != len(self.time):
                raise ValueError(f'signal {name!r} has {len(values)} samples, time has '
                                 f'{len(self.time)}')

    def __getitem__(self, name: str) -> np.ndarray:
        """Return the signal ``name``."""
        return self.signals[name]

    def __contains__(self, name: object) -> bool:
        """Return whether the run has signal ``name``."""
        return name in self.signals

    def get(self, name: str, default: Any = None) -> Any:
        """Return the signal ``name``, or ``default`` when the run does not have it."""
        return self.signals.get(name, default)

    @property
    def names(self) -> tuple[str, ...]:
        """Return the signal names, in order."""
        return tuple(self.signals)

    @property
    def error(self) -> np.ndarray:
        """Return the tracking error x1 - xd [m] of the measured position."""
        return self.signals['tracking_error']

    def unit(self, name: str) -> str:
        """Return the SI unit of signal ``name``."""
        return self.units[name]


def units_of(names: Iterable[str], extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """
    Return ``{name: unit}`` of ``names`` from SIGNAL_UNITS and ``extra`` (a law's UNITS).

    Raises
    ------
    ValueError
        A name has no known unit.

    """
    table = dict(SIGNAL_UNITS)
    table.update(extra or {})
    missing = [name for name in names if name not in table]
    if missing:
        raise ValueError(f'no unit for {", ".join(missing)}')
    return {name: table[name] for name in names}


def write_csv(run: RunData, stream: TextIO) -> None:
    """
    Write the signals of ``run`` as CSV to a text stream: the header names the units.

    Counters (``sample``, ``stamp``) are written as integers, everything else with 17
    significant digits (a float64 read back is the same float64); NaN is written ``nan``.
    """
    names = list(run.names)
    whole = [name for name in names if name in INTEGER_SIGNALS]
    real = [name for name in names if name not in INTEGER_SIGNALS]
    stream.write(','.join(['time [s]'] + [f'{name} [{run.unit(name)}]'
                                          for name in whole + real]) + '\n')
    buffer = io.StringIO()
    np.savetxt(buffer, np.column_stack([run.time] + [run[name] for name in real]),
               fmt='%.17g', delimiter=',')
    lines = buffer.getvalue().splitlines()
    counters = [np.asarray(run[name], dtype=np.int64).tolist() for name in whole]
    for index, line in enumerate(lines):
        time, _, rest = line.partition(',')
        head = ''.join(f',{column[index]}' for column in counters)
        stream.write(f'{time}{head},{rest}\n' if rest else f'{time}{head}\n')
