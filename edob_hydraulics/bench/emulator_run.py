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
bench_emulator's run: the emulated target as a process, its ready file and summary file.

``run`` plays the plant of validated parameters (``emulator.RigEmulator``) at the sample
time's wall clock (``target.TargetLoop``) behind a UDP transport until SIGINT, SIGTERM or
the end of its duration, and says what it does in lines it hands to ``say`` (the command
line prefixes its name). The ready file gets ``HOST:PORT`` of the bound address once it
listens; the summary file gets the figures as JSON (``summary_figures``) at the start (not
finished) and again at the end. Each is written at once (``write_at_once``): a reader never
sees half of one.

An argument the run cannot use (a --bridge that does not resolve, a --listen that cannot be
bound, a --ready-file or --summary-file that cannot be written before the run) is a
UsageError naming its option; a plant or transport that fails mid-run raises its
EmulatorError or TransportError (after the summary file says so), and a summary file that
cannot be written at the end an OutputError. No ROS.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import tempfile
from typing import Any, Callable, Mapping

from edob_hydraulics.bench import emulator as rig
from edob_hydraulics.bench import target, transport
from edob_hydraulics.errors import EdobError, UsageError
from edob_hydraulics.nodes import scheduling

NOT_FINISHED = 'bench_emulator has not finished (still running, or killed before its end)'

Say = Callable[[str], object]   # takes one line of what the run does


class OutputError(EdobError):
    """A file the run writes cannot be written at its end; the message names it."""


def bridge_sender(bridge: transport.Address) -> transport.Address:
    """
    Return the bridge's address as its datagrams carry it (the host resolved).

    Parameters
    ----------
    bridge : tuple of (str, int)
        ``--bridge``: host (a name or an address) and port.

    Returns
    -------
    tuple of (str, int)
        The host's IPv4 address and the port.

    Raises
    ------
    UsageError
        The host does not resolve.

    """
    try:
        return socket.gethostbyname(bridge[0]), bridge[1]
    except OSError:
        raise UsageError(f'--bridge {bridge[0]}:{bridge[1]}: cannot resolve '
                         f'{bridge[0]!r}') from None


def write_at_once(path: str, text: str, option: str = '--ready-file') -> None:
    """
    Write ``text`` and a newline into ``path`` at once (a reader never sees half of it).

    Through a partial file of a name no one else has (``tempfile.mkstemp`` beside
    ``path``), removed again when ``path`` cannot take it (a directory, a read-only place):
    a refusal leaves nothing behind.

    Parameters
    ----------
    path : str
        The file to write.
    text : str
        Its content, without the final newline.
    option : str
        The option that named ``path``, for the message.

    Raises
    ------
    UsageError
        Naming ``option``, ``path`` and why it cannot be written.

    """
    directory, name = os.path.split(os.path.abspath(path))
    try:
        descriptor, partial = tempfile.mkstemp(prefix=f'.{name}.', suffix='.partial',
                                               dir=directory)
    except OSError as error:
        raise UsageError(f'{option} {path}: {error.strerror}') from None
    try:
        with open(descriptor, 'w', encoding='utf-8') as stream:
            stream.write(text + '\n')
        os.replace(partial, path)
    except OSError as error:
        with contextlib.suppress(OSError):
            os.unlink(partial)
        raise UsageError(f'{option} {path}: {error.strerror}') from None


def summary_figures(emulator: rig.RigEmulator, profile: str | None, finished: bool = True,
                    failure: str | None = None) -> dict[str, Any]:
    """
    Return the JSON figures of a run: ``RigEmulator.figures``, ``profile`` and ``finished``.

    Not finished (the file at the start), or ended by ``failure``, the run is not valid.

    Parameters
    ----------
    emulator : RigEmulator
        The emulator of the run.
    profile : str or None
        The plant profile it plays (None: plant_sim's section).
    finished : bool
        Whether the run has ended.
    failure : str, optional
        What ended it, when it failed.

    Returns
    -------
    dict
        Plain JSON values.

    """
    figures = emulator.figures()
    figures.update({'profile': profile, 'finished': finished and failure is None})
    if not finished:
        figures.update({'valid': False, 'why': NOT_FINISHED})
    elif failure is not None:
        figures.update({'valid': False, 'why': f'the emulator failed: {failure}'})
    return figures


def write_summary(path: str, figures: Mapping[str, Any]) -> None:
    """Write the figures into ``path`` as JSON, at once (``write_at_once``)."""
    write_at_once(path, json.dumps(figures, indent=1, sort_keys=True), '--summary-file')


def keep_deadlines(priority: int, say: Say) -> None:
    """
    Help the target keep its deadlines: a fine timer, and SCHED_FIFO when asked.

    ``priority``: ``realtime_priority`` (0: scheduling left alone), applied as the nodes on
    the command's path apply it (nodes.scheduling), with one line to ``say`` what was done.
    """
    target.fine_timer_slack()
    done = scheduling.apply(priority, [scheduling.CRITICAL])
    if done is not None:
        say(done[0])


def run(values: Mapping[str, Any], listen: transport.Address, bridge: transport.Address,
        duration: float = 0.0, profile: str | None = None, ready_file: str | None = None,
        summary_file: str | None = None, say: Say = print) -> None:
    """
    Run the emulator until SIGINT, SIGTERM or the end of ``duration``.

    Parameters
    ----------
    values : Mapping
        Validated parameters (their plant_sim and bench_emulator sections).
    listen : tuple of (str, int)
        Where commands come in (port 0: any free port; the bound one is said).
    bridge : tuple of (str, int)
        Where measurements go, and the only sender taken.
    duration : float
        Wall-clock seconds to run; 0: until stopped.
    profile : str, optional
        The plant profile ``values`` hold; its valve dynamics are played.
    ready_file : str, optional
        Gets ``HOST:PORT`` of the bound address once listening.
    summary_file : str, optional
        Gets the figures as JSON at the start (not finished) and at the end.
    say : callable
        Takes each line of what the run does (listening, armed, tripped, stopped).

    Raises
    ------
    UsageError
        An argument the run cannot use, before it starts.
    EmulatorError, TransportError
        The plant or the transport failed mid-run.
    OutputError
        The summary file cannot be written at the end.

    """
    stopping: list[bool] = []
    loops: list[target.TargetLoop] = []

    def stop(*_: object) -> None:
        stopping.append(True)
        for started in loops:
            started.stop()

    for number in (signal.SIGINT, signal.SIGTERM):   # before the plant compiles
        signal.signal(number, stop)
    emulator = rig.RigEmulator.from_values(values, profile_valve=profile is not None)
    if summary_file:   # refused now, not after the run
        write_summary(summary_file, summary_figures(emulator, profile, False))
    link = transport.UdpTransport(listen, bridge, accept_from=bridge_sender(bridge))
    try:
        link.open()
    except transport.TransportError as error:
        raise UsageError(f'--listen: {error}') from None
    try:
        loop = target.TargetLoop(emulator, link, rig.sample_period_ns(emulator.settings),
                                 report=say)
        loops.append(loop)
        if stopping:
            loop.stop()
        keep_deadlines(values['realtime_priority'], say)
        host, port = link.address
        if ready_file:
            write_at_once(ready_file, f'{host}:{port}')
        say(f'listening on {host}:{port}')
        loop.run(duration)
    except (rig.EmulatorError, transport.TransportError) as error:
        if summary_file:
            with contextlib.suppress(UsageError):   # the error itself is what to report
                write_summary(summary_file, summary_figures(
                    emulator, profile, failure=' '.join(str(error).split())))
        raise
    finally:
        link.close()
    valid, why = emulator.validity()
    say(f'stopped: {emulator.summary()}, overruns {loop.figures.overruns}; '
        f'{"valid" if valid else "NOT VALID"}: {why}')
    if summary_file:
        try:
            write_summary(summary_file, summary_figures(emulator, profile))
        except UsageError as error:
            raise OutputError(str(error)) from None
