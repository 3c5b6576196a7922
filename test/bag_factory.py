"""
Synthetic runs whose figures of merit are known exactly, and damaged bags, for the bag tests.

The bags themselves are written by the package's writer (``edob_hydraulics.bag.writer``),
as ``ros2 bag record`` writes them; this module only makes the RunData they are written
from, the recorder's custom_data (``bag.run_info.to_custom_data``), and finds the genuine
rosbag2 bags of ``../shared/fixtures`` beside the repository, where there are any.
"""

import os
import pathlib

from edob_hydraulics.bag import run_info
from edob_hydraulics.core import laws, observer, simulation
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
