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
Metrics that must be numbers: a run whose metric is NaN or infinite fails, named.

``edob-sim run`` checks every metric of its run (``core.metrics.summary``) before anything
is written (``simulate_checked``): a run that is not finite leaves no file. ``edob-sim
reproduce`` checks the CORE_METRICS of every run of the matrix after it (its metrics files
hold null for what is not finite: ``check_matrix``). Either raises NotFiniteError naming the
first such metric; the command's exit status is 1. Nothing here imports rclpy.
"""

import math
import os

from edob_hydraulics import plotting, preflight
from edob_hydraulics.core import config, metrics, simulation
from edob_hydraulics.errors import EdobError
from edob_hydraulics.reproduction import matrix, runs

# The metrics of every run of the matrix that must be numbers (null in a file means NaN).
# Not valve_command_hf_rms_v: the chatter figure is NaN for a run of under two samples
# (metrics.high_frequency_rms), whose other metrics are finite; it is no failed run.
CORE_METRICS = tuple(name for name in metrics.SCALAR_METRICS
                     if name != 'valve_command_hf_rms_v')


class NotFiniteError(EdobError):
    """A run's metrics are not all finite; the message names the first one."""


def not_finite(summary, prefix=''):
    """
    Return the dotted names of the numbers in ``summary`` that are NaN or infinite.

    Parameters
    ----------
    summary : dict or list
        Metrics, nested (``per_cycle.0.rms_error_m``); booleans, None and text are skipped.
    prefix : str
        Put before each name.

    Returns
    -------
    list of str
        In the order of ``summary``.

    """
    found = []
    items = (summary.items() if isinstance(summary, dict)
             else enumerate(summary) if isinstance(summary, (list, tuple)) else ())
    for key, value in items:
        name = f'{prefix}{key}'
        if isinstance(value, (dict, list, tuple)):
            found += not_finite(value, name + '.')
        elif isinstance(value, bool) or value is None or isinstance(value, str):
            continue
        elif isinstance(value, (int, float)) or hasattr(value, 'dtype'):
            if not math.isfinite(float(value)):
                found.append(name)
    return found


def check_summary(summary, what):
    """
    Refuse a run whose metrics are not all finite, or whose signals are not (``finite``).

    Parameters
    ----------
    summary : dict
        ``metrics.summary`` of the run.
    what : str
        The run, for the message (``on_slow edobnc``).

    Raises
    ------
    NotFiniteError
        Naming the first metric that is not finite, and its value.

    """
    bad = not_finite(summary)
    if bad:
        more = f' (and {len(bad) - 1} more)' if len(bad) > 1 else ''
        value = _value_at(summary, bad[0])
        raise NotFiniteError(f'{what}: metric {bad[0]} is not finite ({value}){more}')
    if summary.get('finite') is False:
        raise NotFiniteError(f'{what}: the tracking error, valve command or pressures are not '
                             'finite')


def _value_at(summary, name):
    value = summary
    for part in name.split('.'):
        value = value[int(part)] if isinstance(value, (list, tuple)) else value[part]
    return value


def check_matrix(summary, out):
    """
    Refuse a reproduction one of whose runs has a CORE_METRICS entry that is not a number.

    Parameters
    ----------
    summary : dict
        ``matrix.reproduce``'s summary: its ``runs`` hold each run's metrics (None for NaN).
    out : str
        The directory it was written into, for the message.

    Raises
    ------
    NotFiniteError
        Naming the first such run, its metric and its metrics file.

    """
    for name, run in summary['runs'].items():
        missing = [key for key in CORE_METRICS if run.get(key) is None]
        if missing:
            raise NotFiniteError(f'run {name}: metric {missing[0]} is not finite (null in '
                                 f'{os.path.join(out, name, runs.METRICS_FILE)})')


def simulate_checked(values, controller, duration, directory, params_file=None):
    """
    Simulate one run; write its metrics.json and figures only if its metrics are finite.

    ``directory`` is checked first (``preflight.check_out_directory``); one created for the
    run is removed again when the run fails (not finite, interrupted).

    Parameters
    ----------
    values : dict
        Validated parameters; their scenario (``matrix.Scenario.of``) names the run.
    controller : str
        A name of the controller table.
    duration : float
        Simulated time [s] (``preflight.check_duration``).
    directory : str
        ``--out``.
    params_file : str, optional
        What the metrics record as the params file.

    Returns
    -------
    tuple
        ``(metrics dict, path of metrics.json)``.

    Raises
    ------
    NotFiniteError
        A metric of the run is not finite; nothing was written.
    UsageError
        ``directory`` cannot be used.

    """
    scenario = matrix.Scenario.of(values).name
    created = preflight.check_out_directory(directory)
    try:
        run = simulation.simulate(values, controller, duration)
        # Checked before anything is written: a metric that is not finite never reaches a file.
        check_summary(metrics.summary(run), f'{scenario} {controller}')
    except BaseException:
        preflight.remove_if_created(directory, created)
        raise
    summary = runs.run_metrics(run, scenario, config.load_parameters(), params_file)
    summary['figures'] = plotting.run_figures(run, directory)
    return summary, runs.write_metrics(summary, directory)
