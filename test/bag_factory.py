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
Synthetic runs whose figures of merit are known exactly, and damaged bags, for the bag tests.

The bags themselves are written by the package's writer (``edob_hydraulics.bag.writer``),
as ``ros2 bag record`` writes them; this module only makes the RunData they are written
from, the recorder's custom_data (``bag.run_info.to_custom_data``), bags as a killed
recorder leaves them (:func:`recoverable_bag`, :func:`unclosed`), and finds the genuine
rosbag2 bags of ``../shared/fixtures`` beside the repository, where there are any.
"""

import os
import pathlib
import signal

from edob_hydraulics.bag import recording, run_info, writer
from edob_hydraulics.core import config, laws, observer, simulation
from edob_hydraulics.core.rundata import RunData, RunInfo, units_of
import msg_adapters
import numpy as np
import pytest
from rosbags.rosbag2 import Reader

REPOSITORY = pathlib.Path(__file__).resolve().parent.parent
# Bags recorded by a genuine ``ros2 bag record`` (talker-mcap, talker-sqlite3), kept outside
# the repository; the tests that read them skip where they are absent.
SHARED_FIXTURES = REPOSITORY.parent / 'shared' / 'fixtures' / 'rosbag2'
needs_shared_fixtures = pytest.mark.skipif(
    not SHARED_FIXTURES.is_dir(),
    reason=f'no genuine rosbag2 bags at {SHARED_FIXTURES} (../shared beside the repository)')
PISTON_PRESSURE = 5.0e6
ROD_PRESSURE = 8.0e6
SUPPLY_PRESSURE = 2.5e7
DRIVING_FORCE = 1000.0   # the JointState effort; not A1 P1 - A2 P2, so its source shows
DISTURBANCE_BOUNDS = (-2.0e4, 2.0e4)
MAX_COMMAND = 10.0
CASCADE = laws.law_module(laws.controller('edobnc'))


def synthetic_info(controller='edobnc', trajectory='slow', solenoid_on=True,
                   sample_time=0.001, max_command=MAX_COMMAND, period=10.0,
                   disturbance=DISTURBANCE_BOUNDS):
    """Return the RunInfo of a synthetic run (the observer's estimates, d^ bounded)."""
    bounds = {'d': disturbance}
    estimates = tuple((name, signal, bounds.get(name))
                      for name, signal in simulation.OBSERVER_ESTIMATES)
    return RunInfo(controller=controller, label=laws.label(controller), trajectory=trajectory,
                   solenoid_on=solenoid_on, sample_time=sample_time, max_command=max_command,
                   period=period, estimates=estimates, source='synthetic')


def recorder_custom_data(**kwargs):
    """Return the custom_data the package's recorder writes for ``synthetic_info(**kwargs)``."""
    return run_info.to_custom_data(synthetic_info(**kwargs))


def sinusoid_run(cycles, samples_per_cycle, sample_time, amplitudes, offset=0.2,
                 reference_amplitude=0.1, extra_sample=True, with_optional=True):
    """
    Return a RunData whose tracking error is ``amplitudes[c] sin(2 pi k / N)`` in cycle c.

    The reference period is ``N`` samples. With ``extra_sample`` the run ends one sample after
    the last cycle, so the last cycle is complete by the per-cycle rule of core.metrics.
    ``with_optional`` adds the estimates, the cascade law's controller state (valve command,
    error, zeros), the sliding variable and the true load force.
    """
    count = cycles * samples_per_cycle + (1 if extra_sample else 0)
    sample = np.arange(count, dtype=np.int64)
    stamp_ns = sample * int(round(sample_time * msg_adapters.NANOSECONDS))
    phase = 2.0 * np.pi * sample / samples_per_cycle
    cycle = np.minimum(sample // samples_per_cycle, cycles - 1)
    error = np.asarray(amplitudes, dtype=float)[cycle] * np.sin(phase)
    reference = offset + reference_amplitude * np.sin(phase)
    velocity = reference_amplitude * np.cos(phase)
    valve = np.clip(np.sin(phase) * 12.0, -MAX_COMMAND, MAX_COMMAND)
    signals = {
        'sample': sample, 'stamp': stamp_ns,
        'rod_position': reference + error, 'rod_velocity': velocity,
        'piston_pressure': np.full(count, PISTON_PRESSURE),
        'rod_pressure': np.full(count, ROD_PRESSURE),
        'supply_pressure': np.full(count, SUPPLY_PRESSURE),
        'valve_command': valve, 'tracking_error': (reference + error) - reference,
        'reference_position': reference, 'reference_velocity': velocity,
        'reference_acceleration': np.zeros(count), 'reference_jerk': np.zeros(count),
        'driving_force': np.full(count, DRIVING_FORCE),
    }
    if with_optional:
        estimates = dict(zip(observer.ESTIMATE_FIELDS, (
            velocity, 3.54e6 + sample, 2.45e6 - sample, 100.0 * np.cos(phase),
            500.0 * np.sin(phase))))
        signals.update(estimates)
        signals.update({field: np.zeros(count) for field in CASCADE.FIELDS
                        if field not in signals})
        signals['true_load_force'] = 450.0 * np.sin(phase)
    info = synthetic_info(sample_time=sample_time, period=samples_per_cycle * sample_time)
    return RunData(time=sample * sample_time, signals=signals, info=info,
                   units=units_of(signals, CASCADE.UNITS))


def exact_error(run):
    """Return the tracking error of ``run`` as the evaluation computes it: x1 - xd."""
    return run['rod_position'] - run['reference_position']


def recoverable_bag(path, run, storage='mcap', flush_period=None,
                    custom_data=True, kill_at=None):
    """
    Write ``run`` as the package's recorder writes it and leave it as a killed recorder does.

    The bag is written with ``recording.RecoverableWriter`` on a clock of the sample stamps
    (a flush every ``flush_period`` of sample time), then rosbags' own writer is closed, so
    the storage file and metadata.yaml are complete and the sidecar stays: remove
    metadata.yaml and cut the storage file to have what a SIGKILL leaves. Returns ``path``.
    With ``kill_at`` the process SIGKILLs itself instead, before it writes that sample (call
    it in a child process).
    """
    if custom_data is True:
        custom_data = run_info.to_custom_data(run.info)
    if flush_period is None:
        flush_period = config.load_parameters()['bag.flush_period']   # the params file's
    now = [0.0]
    bag = recording.RecoverableWriter(os.fspath(path), storage, custom_data,
                                      flush_period=flush_period, clock=lambda: now[0])
    connections = {}
    messages = list(writer.run_messages(run, fast=True))
    for topic, msgtype, _, _ in messages:
        if topic not in connections:
            connections[topic] = bag.add_connection(topic, msgtype, typestore=writer.TYPESTORE)
    bag.start()
    for topic, _, stamp_ns, raw in messages:
        if kill_at is not None and stamp_ns >= msg_adapters.sample_stamp_ns(
                kill_at, run.info.sample_time):
            os.kill(os.getpid(), signal.SIGKILL)
        now[0] = stamp_ns / msg_adapters.NANOSECONDS
        bag.write(connections[topic], stamp_ns, raw)
        bag.tick()
    bag.writer.close()   # rosbags' writer alone: the sidecar stays, as after a SIGKILL
    return path


def storage_file(path):
    """Return the .mcap or .db3 file of the bag directory ``path``."""
    return next(item for item in pathlib.Path(path).iterdir()
                if item.suffix in ('.mcap', '.db3'))


def chunk_ends(path):
    """Return ``[(end offset, messages)]`` of each mcap chunk record, from rosbags' index."""
    with Reader(os.fspath(storage_file(path))) as opened:
        return sorted((chunk.chunk_start_offset + chunk.chunk_length,
                       sum(chunk.channel_count.values())) for chunk in opened.storage.chunks)


def chunk_starts(path):
    """Return the offset of each mcap chunk record, from rosbags' index."""
    with Reader(os.fspath(storage_file(path))) as opened:
        return sorted(chunk.chunk_start_offset for chunk in opened.storage.chunks)


def unclosed(source, target, cut=None):
    """
    Copy the bag ``source`` to ``target`` as a recorder killed mid-write leaves it.

    metadata.yaml is left out and the storage file is cut to its first ``cut`` bytes (None
    keeps it whole). Returns ``target``.
    """
    source, target = pathlib.Path(source), pathlib.Path(target)
    target.mkdir(parents=True)
    for item in source.iterdir():
        if item.name == 'metadata.yaml':
            continue
        data = item.read_bytes()
        if item == storage_file(source) and cut is not None:
            data = data[:cut]
        (target / item.name).write_bytes(data)
    return target


def corrupt_sqlite_pages(path, step=997):
    """
    Damage a sqlite3 bag so that rosbags opens it but fails while reading its messages.

    Flips one byte at a time, every ``step`` bytes from the middle of the database on,
    until rosbags' own reader raises apsw's error for it; returns that error.
    """
    database = next(pathlib.Path(path).glob('*.db3'))
    original = database.read_bytes()
    for offset in range(len(original) // 2, len(original), step):
        damaged = bytearray(original)
        damaged[offset] ^= 0xff
        database.write_bytes(bytes(damaged))
        try:
            with Reader(os.fspath(path)) as reader:
                for _ in reader.messages():
                    pass
        except Exception as error:  # what rosbags raised, to be checked by the caller
            if type(error).__module__.startswith('apsw'):
                return error
    raise AssertionError('no byte of the database makes rosbags fail while reading')
