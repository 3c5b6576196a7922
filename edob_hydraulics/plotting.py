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
The figures of a run and of several runs: the paper's Figs. 3, 5-11, 13, 15-22 analogues.

Every function takes RunData (or several), simulated or recorded alike, converts only for
the axes (mm, MPa, kN; display.py) and labels them, and writes a PNG. The figures are drawn
on matplotlib's Agg canvas directly, without pyplot: no display, no global figure state,
whatever backend is configured. A figure whose signals a run lacks is left out.
"""

import os

from edob_hydraulics import display
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
import numpy as np

WIDTH = 8.0
PANEL_HEIGHT = 2.6
TITLE_HEIGHT = 0.6
SINGLE_HEIGHT = 4.0
DPI = 110
LINE_WIDTH = 0.9
MARKER_SIZE = 3.0
LIMIT_LINE = {'color': 'grey', 'linestyle': '--', 'linewidth': 0.6}
GRID_LINE_WIDTH = 0.3

ERROR_AXIS = 'tracking error x1 - xd [mm]'


def _figure(panels, height=None):
    figure = Figure(figsize=(WIDTH, height or PANEL_HEIGHT * panels + TITLE_HEIGHT))
    FigureCanvasAgg(figure)
    axes = figure.subplots(panels, 1, sharex=True, squeeze=False)
    return figure, axes[:, 0]


def _finish(figure, axes, path, title, xlabel='time [s]'):
    axes[-1].set_xlabel(xlabel)
    for axis in axes:
        axis.grid(True, linewidth=GRID_LINE_WIDTH)
        if axis.get_legend_handles_labels()[0]:
            axis.legend(loc='upper right')
    if title:
        figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=DPI)
    return path


def _limits(axis, bounds, scale):
    for bound in bounds or ():
        axis.axhline(bound * scale, **LIMIT_LINE)


def tracking_error(run, path, title=None):
    """Plot the tracking error x1 - xd (Figs. 7, 9) [mm]; return ``path``."""
    figure, axes = _figure(1)
    axes[0].plot(run.time, run.error * display.MM_PER_M, linewidth=LINE_WIDTH)
    axes[0].set_ylabel(ERROR_AXIS)
    return _finish(figure, axes, path, title)


def tracking(run, path, title=None):
    """Plot the rod position beside the desired position (Fig. 6) [mm]; return ``path``."""
    figure, axes = _figure(1)
    axes[0].plot(run.time, run['reference_position'] * display.MM_PER_M, linewidth=LINE_WIDTH,
                 label='desired xd')
    axes[0].plot(run.time, run['rod_position'] * display.MM_PER_M, '--', linewidth=LINE_WIDTH,
                 label='rod position x1')
    axes[0].set_ylabel('position [mm]')
    return _finish(figure, axes, path, title)


def estimates(run, path, title=None):
    """
    Plot the observer estimates b1^, b2^ and d^ (Figs. 8, 10, 14, 19); return ``path``.

    The bounds of d^'s projection (eq. 15) are drawn dashed where the run's info has them.
    """
    bounds = {name: limits for name, _, limits in run.info.estimates}
    figure, axes = _figure(3)
    axes[0].plot(run.time, run['damping_extend_estimate'] * display.DAMPING_SCALE,
                 linewidth=LINE_WIDTH)
    axes[0].set_ylabel('b1^ [10^6 N s^2/m^2]')
    axes[1].plot(run.time, run['damping_retract_estimate'] * display.DAMPING_SCALE,
                 linewidth=LINE_WIDTH)
    axes[1].set_ylabel('b2^ [10^6 N s^2/m^2]')
    axes[2].plot(run.time, run['disturbance_estimate'] * display.KN_PER_N, linewidth=LINE_WIDTH)
    _limits(axes[2], bounds.get('d'), display.KN_PER_N)
    axes[2].set_ylabel('d^ [kN]')
    return _finish(figure, axes, path, title)


def valve_command(run, path, title=None):
    """Plot the valve command u (Figs. 11, 16) [V] with its limits; return ``path``."""
    figure, axes = _figure(1)
    axes[0].plot(run.time, run['valve_command'], linewidth=LINE_WIDTH)
    limit = run.info.max_command
    _limits(axes[0], (-limit, limit) if limit else None, 1.0)
    axes[0].set_ylabel('valve command u [V]')
    return _finish(figure, axes, path, title)


def pressures(run, path, title=None):
    """Plot the measured chamber pressures P1, P2 (Fig. 15) [MPa]; return ``path``."""
    figure, axes = _figure(1)
    axes[0].plot(run.time, run['piston_pressure'] * display.MPA_PER_PA, linewidth=LINE_WIDTH,
                 label='P1 (piston chamber)')
    axes[0].plot(run.time, run['rod_pressure'] * display.MPA_PER_PA, linewidth=LINE_WIDTH,
                 label='P2 (rod chamber)')
    _limits(axes[0], run.info.pressure_limits, display.MPA_PER_PA)
    axes[0].set_ylabel('chamber pressure [MPa]')
    return _finish(figure, axes, path, title)


def forces(run, path, title=None):
    """Plot the driving force beside the estimated and true load (Figs. 17, 20) [kN]."""
    figure, axes = _figure(2)
    axes[0].plot(run.time, run['driving_force'] * display.KN_PER_N, linewidth=LINE_WIDTH)
    axes[0].set_ylabel('driving force\nP1 A1 - P2 A2 [kN]')
    if 'true_load_force' in run:
        axes[1].plot(run.time, run['true_load_force'] * display.KN_PER_N, linewidth=LINE_WIDTH,
                     label='true load force F_l')
    if 'load_force_estimate' in run:
        axes[1].plot(run.time, run['load_force_estimate'] * display.KN_PER_N, '--',
                     linewidth=LINE_WIDTH, label='estimated load force F_l^')
    axes[1].set_ylabel('load force [kN]')
    return _finish(figure, axes, path, title)


def load_force_velocity(run, path, title=None):
    """Plot the load force against the rod velocity: the hysteresis loops (Figs. 3, 5)."""
    figure, axes = _figure(1, SINGLE_HEIGHT)
    velocity = run['rod_velocity'] * display.MM_PER_M
    if 'true_load_force' in run:
        axes[0].plot(velocity, run['true_load_force'] * display.KN_PER_N, linewidth=LINE_WIDTH,
                     label='true load force F_l')
    if 'load_force_estimate' in run:
        axes[0].plot(velocity, run['load_force_estimate'] * display.KN_PER_N, '--',
                     linewidth=LINE_WIDTH, label='estimated load force F_l^')
    axes[0].set_ylabel('load force [kN]')
    return _finish(figure, axes, path, title, xlabel='rod velocity x2 [mm/s]')


# (file name, function, signals the run must have)
RUN_FIGURES = (
    ('tracking_error.png', tracking_error, ('tracking_error',)),
    ('tracking.png', tracking, ('rod_position', 'reference_position')),
    ('estimates.png', estimates,
     ('damping_extend_estimate', 'damping_retract_estimate', 'disturbance_estimate')),
    ('valve_command.png', valve_command, ('valve_command',)),
    ('pressures.png', pressures, ('piston_pressure', 'rod_pressure')),
    ('forces.png', forces, ('driving_force',)),
    ('load_force_velocity.png', load_force_velocity, ('rod_velocity',)),
)


def _can_draw(run, name, needed):
    if not all(signal in run for signal in needed):
        return False
    if name == 'estimates.png':
        # The EDOB's or DOB's estimates (Figs. 8, 10, 14, 19); NC's stay at their start.
        return run.info.observer not in (None, 'none')
    if name == 'load_force_velocity.png':
        return 'true_load_force' in run or 'load_force_estimate' in run
    return True


def run_figures(run, directory, title=None):
    """
    Write the figures of one run into ``directory``; return their file names.

    Parameters
    ----------
    run : RunData
        A simulated or recorded run.
    directory : str
        Existing directory.
    title : str, optional
        Prefix of every figure's title (default: the run's label and scenario).

    """
    title = title or ', '.join(part for part in (run.info.label, run.info.scenario) if part)
    written = []
    for name, draw, needed in RUN_FIGURES:
        if _can_draw(run, name, needed):
            draw(run, os.path.join(directory, name), title)
            written.append(name)
    return written


def compare_errors(runs, path, title=None):
    """
    Overlay the tracking errors of several runs, each on its own time axis (Figs. 13, 18, 21).

    Parameters
    ----------
    runs : dict
        ``{label: RunData}``, drawn in the dict's order.
    path : str
        PNG file to write.
    title : str, optional
        Figure title.

    Returns
    -------
    str
        ``path``.

    """
    figure, axes = _figure(1, SINGLE_HEIGHT)
    for label, run in runs.items():
        axes[0].plot(run.time, run.error * display.MM_PER_M, linewidth=LINE_WIDTH, label=label)
    axes[0].set_ylabel(ERROR_AXIS)
    return _finish(figure, axes, path, title)


def compare_cycles(cycles, path, title=None):
    """
    Plot the RMS tracking error of each reference cycle, one line per run (Fig. 22).

    Parameters
    ----------
    cycles : dict
        ``{label: [RMS error of cycle 1, 2, ...] [m]}``.
    path : str
        PNG file to write.
    title : str, optional
        Figure title.

    Returns
    -------
    str
        ``path``.

    """
    figure, axes = _figure(1, SINGLE_HEIGHT)
    for label, rms in cycles.items():
        cycle = np.arange(1, len(rms) + 1)
        axes[0].plot(cycle, np.asarray(rms, dtype=float) * display.MM_PER_M, 'o-',
                     markersize=MARKER_SIZE, linewidth=LINE_WIDTH, label=label)
    axes[0].xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[0].set_ylabel('RMS tracking error [mm]')
    return _finish(figure, axes, path, title, xlabel='reference cycle')
