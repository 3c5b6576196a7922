"""The cascade controller (core/laws/cascade.py), eqs. 19-34, and its NC/DOBNC/EDOBNC variants."""

import math

from edob_hydraulics.core import config, laws, observer, simulation
from edob_hydraulics.core.laws import cascade
from edob_hydraulics.core.metrics import summary
import numpy as np
import pytest

CASCADE_VARIANTS = ('edobnc', 'dobnc', 'nc')
OBSERVER_GAINS = ('observer.k11', 'observer.k12', 'observer.k13')
# Ideal plant: no friction, no hysteresis, solenoid off, initial estimates = true b1, b2.
IDEAL = ['load.solenoid_on=false', 'load.coulomb_friction=0.0', 'load.hysteresis_model=none',
         'observer.initial_b1=3.54e6', 'observer.initial_b2=2.45e6']
MICROMETRE = 1.0e-6


@pytest.fixture(scope='module')
def values():
    """Return the default parameters."""
    return config.load_parameters()


def command(values, measurement, estimates=None, reference=(0.2, 0.0, 0.0, 0.0)):
    """Return ``(u, internals)`` of one call of the controller."""
    if estimates is None:
        estimates = np.zeros(observer.ESTIMATE_SIZE)
    out = np.empty(len(cascade.FIELDS))
    u = cascade.control(np.asarray(measurement, dtype=float), estimates,
                        np.asarray(reference, dtype=float), np.zeros(0),
                        cascade.build_params(values), out)
    return u, out


@pytest.mark.parametrize('controller, zeroed', [
    ('edobnc', set()), ('dobnc', {'observer.k11', 'observer.k12'}),
    ('nc', {'observer.k11', 'observer.k12', 'observer.k13'})])
def test_variants_differ_only_by_their_gains(values, controller, zeroed):
    configured = simulation.configure(values, controller)
    changed = {name for name in values if configured[name] != values[name]}
    assert changed == zeroed
    assert all(configured[name] == 0.0 for name in zeroed)
    assert laws.controller(controller).law == cascade.__name__


def test_variants_use_one_control_law(values):
    """NC is EDOBNC with k11 = k12 = k13 = 0 set by hand: identical traces."""
    by_name = simulation.simulate(values, 'nc', 2.0)
    by_gains = simulation.simulate(
        dict(values, **dict.fromkeys(OBSERVER_GAINS, 0.0)), 'edobnc', 2.0)
    for name, trace in by_name.signals.items():
        np.testing.assert_array_equal(trace, by_gains[name], err_msg=name)


@pytest.mark.parametrize('controller', CASCADE_VARIANTS)
def test_ideal_conditions_track_within_micrometres(controller):
    values = config.load_parameters(overrides=IDEAL)
    result = summary(simulation.simulate(values, controller, 10.0))
    assert result['max_abs_error_m'] < 2.0 * MICROMETRE


def test_sign_of_u_is_the_sign_of_ub(values):
    """Remark 3: f3 > 0, so u has the sign the pressure loop asks for."""
    p1, p2 = 5.0e6, 1.0e7
    behind, _ = command(values, [0.19, 0.0, p1, p2])   # rod behind the reference: extend
    ahead, _ = command(values, [0.21, 0.0, p1, p2])
    assert behind > 0.0 > ahead


@pytest.mark.parametrize('measurement', [
    [0.0, 5.0, 2.5e7, 1.0e5], [0.7, -5.0, 1.0e5, 2.5e7], [0.3, 0.0, 2.5e7, 2.5e7],
    [0.3, 0.0, 1.0e5, 1.0e5], [0.3, 100.0, 1.2e7, 1.2e7]])
def test_command_is_bounded_at_pressure_saturation(values, measurement):
    u, internals = command(values, measurement)
    assert math.isfinite(u) and abs(u) <= values['valve.max_command']
    assert internals[0] == u


def test_non_finite_input_gives_zero_command(values):
    u, _ = command(values, [0.3, math.nan, 1.0e7, 1.0e7])
    assert u == 0.0


def test_internals_are_eq_19_and_21(values):
    position, velocity = 0.21, 0.01
    reference = (0.2, 0.02, 0.1, 0.0)
    _, out = command(values, [position, velocity, 1.0e7, 1.0e7], reference=reference)
    k = values['controller.k']
    error = position - reference[0]
    s = velocity - reference[1] + k * error
    assert out[1] == pytest.approx(error)
    assert out[cascade.SLIDING_VARIABLE] == pytest.approx(s)
    m = values['cylinder.mass']
    a3 = m * (reference[2] - k * (velocity - reference[1]) - values['controller.c1'] * s
              - values['controller.c2'] * math.tanh(s / values['controller.eps']))
    assert out[3] == pytest.approx(a3 / values['cylinder.piston_area'])


def test_observer_acceleration_source_is_selectable(values):
    tuned = dict(values, **{'controller.acceleration_source': 'observer'})
    assert cascade.build_params(tuned).acceleration_source == cascade.ACCELERATION_OBSERVER
    ratio = values['cylinder.annulus_area'] / values['cylinder.piston_area']
    measurement = [0.2, 1.0e-4, ratio * 1.2e7 + 1.0e4, 1.2e7]  # near force balance: small u
    desired, observed = command(values, measurement)[0], command(tuned, measurement)[0]
    assert abs(desired) < values['valve.max_command']
    assert observed != desired
