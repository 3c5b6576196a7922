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
The stability margins of a controller as ``edob-sim margins`` shows them: table, JSON, Bode.

``estimate`` runs ``core.margins.loop_margins`` for the command (an input it refuses is a
UsageError), ``table`` is the plain-text table on stdout (Hz, deg, dB, ms labelled), and
``write`` puts MARGINS_FILE and the Bode diagram MARGINS_FIGURE (drawn as plotting.py
draws) into ``--out``. Nothing here imports rclpy.
"""

import json
import math
import os

from edob_hydraulics import plotting, preflight
from edob_hydraulics.core import laws, margins
from edob_hydraulics.errors import UsageError
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

MARGINS_FILE = 'margins.json'
MARGINS_FIGURE = 'margins_bode.png'


def estimate(values, controller, empirical=True, directory=None):
    """
    Return ``margins.loop_margins`` of ``controller``, ``directory`` checked first.

    Parameters
    ----------
    values : dict
        Validated parameters.
    controller : str
        A name of the controller table.
    empirical : bool
        Also search the gain and delay that make the simulated loop unstable.
    directory : str, optional
        ``--out``, checked (``preflight.check_out_directory``) before anything is estimated;
        removed again when it was created and the estimate fails.

    Returns
    -------
    margins.Margins
        The result of ``loop_margins``.

    Raises
    ------
    UsageError
        ``directory`` cannot be used, or loop_margins refuses the input (its message).

    """
    created = preflight.check_out_directory(directory) if directory else False
    try:
        return margins.loop_margins(values, controller, empirical=empirical)
    except ValueError as error:
        preflight.remove_if_created(directory, created)
        raise UsageError(str(error)) from None
    except BaseException:
        preflight.remove_if_created(directory, created)
        raise


def _number(value, digits=1):
    return 'n/a' if value is None or not math.isfinite(value) else f'{value:.{digits}f}'


def table(result, params_label):
    """
    Return the margins as a short plain-text table, units labelled (Hz, deg, dB, ms).

    Parameters
    ----------
    result : margins.Margins
        What ``estimate`` returned.
    params_label : str or None
        Where the parameters came from (None: the defaults).

    Returns
    -------
    str
        The lines of the table, and the verdict (admitted or not) last.

    """
    rows = [f'{laws.label(result.controller)} ({params_label or "defaults"}), loop broken at '
            f'the valve command, noise-free plant',
            'x [m]  f_h [Hz]  f_c [Hz]  PM [deg]  f_180 [Hz]  GM [dB]  DM [ms]  f_bw [Hz]  '
            'bw/f_h  stable  unstable at gain  at +delay [samples]']
    for p in result.points:
        m = p.margins
        rows.append(f'{p.position_m:5.3f}  {p.hydraulic_frequency_hz:8.1f}  '
                    f'{_number(m.crossover_frequency_hz):>8}  {_number(m.phase_margin_deg):>8}  '
                    f'{_number(m.phase_crossover_frequency_hz):>10}  '
                    f'{_number(m.gain_margin_db):>7}  {_number(m.delay_margin_s * 1e3, 2):>7}  '
                    f'{_number(m.bandwidth_hz):>9}  {_number(p.bandwidth_ratio, 2):>6}  '
                    f'{"yes" if p.stable else "NO":>6}  {_number(p.empirical_gain, 2):>16}  '
                    f'{p.empirical_delay_samples if p.empirical_delay_samples else "n/a":>19}')
    worst = result.worst['phase_margin_deg']
    rows.append(f'worst phase margin {_number(worst[0])} deg'
                + (f' at {worst[1]:.3f} m' if worst[1] is not None else '')
                + f'; {"admitted" if result.admitted else "NOT admitted"} (needs every point '
                  f'stable and PM >= {margins.ADMITTED_PHASE_MARGIN_DEG:g} deg)')
    return '\n'.join(rows)


def bode_figure(result, path):
    """
    Write the Bode diagram of L(jw) at every operating point, as plotting.py draws.

    Parameters
    ----------
    result : margins.Margins
        What ``estimate`` returned.
    path : str
        The PNG to write.

    Returns
    -------
    str
        ``path``.

    """
    figure = Figure(figsize=(plotting.WIDTH, 2 * plotting.PANEL_HEIGHT + plotting.TITLE_HEIGHT))
    FigureCanvasAgg(figure)
    gain_axis, phase_axis = figure.subplots(2, 1, sharex=True)
    for point, response in zip(result.points, result.responses):
        label = f'x = {point.position_m:.3f} m'
        lines = gain_axis.semilogx(result.frequencies_hz, 20.0 * np.log10(np.abs(response)),
                                   linewidth=plotting.LINE_WIDTH, label=label)
        phase = np.degrees(np.unwrap(np.angle(response)))
        phase -= 360.0 * np.round(phase[0] / 360.0)   # start within (-180, 180]
        phase_axis.semilogx(result.frequencies_hz, phase, linewidth=plotting.LINE_WIDTH,
                            color=lines[0].get_color())
        gain_axis.axvline(point.hydraulic_frequency_hz, color=lines[0].get_color(),
                          linestyle=':', linewidth=plotting.LINE_WIDTH)
    gain_axis.axhline(0.0, **plotting.LIMIT_LINE)
    for level in (-180.0, -540.0):
        phase_axis.axhline(level, **plotting.LIMIT_LINE)
    gain_axis.set_ylabel('|L| [dB]')
    phase_axis.set_ylabel('phase of L [deg]')
    phase_axis.set_xlabel('frequency [Hz] (dotted: hydraulic natural frequency)')
    for axis in (gain_axis, phase_axis):
        axis.grid(True, linewidth=plotting.GRID_LINE_WIDTH)
    gain_axis.legend(loc='lower left')
    figure.suptitle(f'{laws.label(result.controller)}: loop broken at the valve command')
    figure.tight_layout()
    figure.savefig(path, dpi=plotting.DPI)
    return path


def write(result, directory, params_label):
    """
    Write MARGINS_FILE (the result, and where its parameters came from) and MARGINS_FIGURE.

    Parameters
    ----------
    result : margins.Margins
        What ``estimate`` returned.
    directory : str
        ``--out``, checked by ``estimate``.
    params_label : str or None
        Recorded as ``params_file``.

    Returns
    -------
    str
        The path of MARGINS_FILE.

    """
    path = os.path.join(directory, MARGINS_FILE)
    summary = dict(result.to_dict(), params_file=params_label)
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=2)
        stream.write('\n')
    bode_figure(result, os.path.join(directory, MARGINS_FIGURE))
    return path
