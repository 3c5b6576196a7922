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
What a command checks before it starts anything: the memory of its results, its --out.

``edob-sim`` (every command that simulates) and ``edob-run`` refuse a ``--duration`` shorter
than one sample or whose result arrays would not fit in MAX_RESULT_BYTES, and an ``--out``
that is not a directory they can create and write into, with a UsageError naming the option,
before anything is simulated or started. Nothing here imports rclpy.
"""

import math
import os
import tempfile

from edob_hydraulics.core import laws, observer, simulation
from edob_hydraulics.errors import UsageError

MAX_RESULT_BYTES = 2 * 1024 ** 3   # [bytes] of result arrays held at once: 2 GiB
_GIB = 1024 ** 3


def result_bytes(samples, controller):
    """
    Return the bytes of the arrays a simulation of ``samples`` samples of ``controller`` holds.

    The record (measured and true signals, estimates, the law's fields, the reference), the
    reference table, the time axis, sample counter, stamps and the driving force: 8 bytes
    each per sample.

    Parameters
    ----------
    samples : int
        Samples of the run.
    controller : str
        A name of the controller table.

    Returns
    -------
    int
        Bytes.

    """
    entry = laws.controller(controller)
    columns = (len(simulation.MEASURED) + len(simulation.TRUE) + 2 * len(simulation.REFERENCE)
               + len(laws.law_module(entry).FIELDS) + 4
               + (len(observer.ESTIMATE_FIELDS) if entry.observer is not None else 0))
    return samples * columns * 8


def heaviest(groups):
    """
    Return the group of controllers whose runs, held at once, take the most memory per sample.

    Parameters
    ----------
    groups : iterable of sequence of str
        The controllers of each scenario (of a matrix), or one controller each (of a study).

    Returns
    -------
    list of str
        The controllers for ``check_duration``.

    """
    return list(max(groups, key=lambda group: sum(result_bytes(1, name) for name in group)))


def check_duration(duration, values, controllers):
    """
    Refuse a duration shorter than a sample, or whose results would not fit in memory.

    Parameters
    ----------
    duration : float
        ``--duration`` [s].
    values : dict
        Validated parameters (their ``sample_time``).
    controllers : sequence of str
        The runs held in memory at once (a scenario of the matrix).

    Raises
    ------
    UsageError
        Naming ``--duration``, and the longest one that fits.

    """
    sample_time = values['sample_time']
    if duration < sample_time:
        raise UsageError(f'--duration {duration:g} s is shorter than one sample '
                         f'({sample_time:g} s)')
    samples = round(duration / sample_time)
    needed = sum(result_bytes(samples, controller) for controller in controllers)
    if needed > MAX_RESULT_BYTES:
        longest = duration * MAX_RESULT_BYTES / needed
        raise UsageError(f'--duration {duration:g} s is {samples:.3g} samples of {sample_time:g} '
                         f's: the results would need {needed / _GIB:.3g} GiB of memory, above '
                         f'the bound of {MAX_RESULT_BYTES / _GIB:g} GiB (--duration at most '
                         f'{math.floor(longest):g} s here)')


def check_out_directory(path):
    """
    Make sure ``--out`` is a directory that can be written into: create it if needed.

    Parameters
    ----------
    path : str
        ``--out``.

    Returns
    -------
    bool
        Whether it was created here (so that a failed run can remove it again:
        ``remove_if_created``).

    Raises
    ------
    UsageError
        Naming ``--out`` and why (not a directory, cannot be created or written into).

    """
    if os.path.exists(path) and not os.path.isdir(path):
        raise UsageError(f'--out {path}: exists and is not a directory')
    created = not os.path.exists(path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as error:
        raise UsageError(f'--out {path}: cannot create the directory: '
                         f'{error.strerror}') from None
    try:
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as error:
        remove_if_created(path, created)
        raise UsageError(f'--out {path}: cannot write into the directory: '
                         f'{error.strerror}') from None
    return created


def remove_if_created(path, created):
    """Remove the directory ``path`` again if ``check_out_directory`` ``created`` it (empty)."""
    if created:
        try:
            os.rmdir(path)
        except OSError:
            pass
