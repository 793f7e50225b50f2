"""Tests of the chaos tools on textbook systems (Duffing), then on the bearing."""

import math

import numpy as np
import pytest

from rotor_bearing_sim.analysis.classify import classify_response
from rotor_bearing_sim.analysis.duffing import DuffingStepper
from rotor_bearing_sim.analysis.lyapunov import BearingStepper, largest_lyapunov
from rotor_bearing_sim.analysis.periodicity import detect_period
from rotor_bearing_sim.analysis.sweep import run_speed, SweepSettings
from rotor_bearing_sim.analysis.zero_one import zero_one_test
from rotor_bearing_sim.core import BearingParams, BearingSimulator

STEPS = 100          # RK4 steps per forcing period
TRANSIENT = 300      # forcing periods discarded
RECORD = 1000        # forcing periods strobed


def duffing_run(gamma: float):
    """Return (stepper at the end of the transient, strobed (x, v), record samples)."""
    s = DuffingStepper(gamma, steps_per_period=STEPS)
    s.advance(STEPS * TRANSIENT)
    start = s.state
    out = s.advance(STEPS * RECORD)
    s.set_state(start)
    return s, out[STEPS - 1::STEPS, 1:], out


@pytest.fixture(scope='module')
def periodic():
    """Duffing delta=0.3, omega=1.2, gamma=0.20: the textbook period-1 orbit."""
    return duffing_run(0.20)


@pytest.fixture(scope='module')
def chaotic():
    """Duffing delta=0.3, omega=1.2, gamma=0.50: the textbook strange attractor."""
    return duffing_run(0.50)


@pytest.mark.parametrize('gamma, n', [(0.20, 1), (0.28, 2), (0.29, 4), (0.37, 5)])
def test_duffing_period_doubling_cascade_is_found(gamma, n):
    """The periods of the Guckenheimer-Holmes Duffing cascade are detected."""
    _, sec, out = duffing_run(gamma)
    result = detect_period(sec, np.ptp(out[:, 1:], axis=0))
    assert result.period == n, result


def test_duffing_chaotic_section_has_no_period(chaotic):
    """The chaotic Duffing section does not repeat within 16 strobes."""
    _, sec, out = chaotic
    result = detect_period(sec, np.ptp(out[:, 1:], axis=0))
    assert result.period == 0
    assert result.residual > 0.1


def test_lyapunov_periodic_negative_chaotic_positive(periodic, chaotic):
    """The Benettin exponent is about -delta/2 on the period-1 orbit and > 0.05 on chaos."""
    lam_p = largest_lyapunov(periodic[0], 300, STEPS, [1, 2], [1.0, 1.0])
    lam_c = largest_lyapunov(chaotic[0], 600, STEPS, [1, 2], [1.0, 1.0])
    # Exponents of the period-1 orbit sum to -delta; a complex pair gives -delta/2 each.
    assert lam_p.exponent_per_s == pytest.approx(-0.15, abs=0.02)
    # Published values for this attractor are about 0.1-0.15 per unit time.
    assert 0.05 < lam_c.exponent_per_s < 0.25
    assert lam_c.half_difference_per_s < 0.05


def test_lyapunov_leaves_the_stepper_on_the_reference(periodic):
    """After the estimate the stepper is where an undisturbed run would be."""
    s = periodic[0]
    start = s.state
    plain = DuffingStepper(0.20, steps_per_period=STEPS)
    plain.set_state(start)
    for _ in range(10):
        plain.advance(STEPS)
    largest_lyapunov(s, 10, STEPS, [1, 2], [1.0, 1.0])
    assert np.array_equal(s.state, plain.state)
    s.set_state(start)


def test_zero_one_k_near_zero_periodic_near_one_chaotic(periodic, chaotic):
    """K is near 0 for the periodic and near 1 for the chaotic strobed x."""
    k_p = zero_one_test(periodic[1][:, 0])
    k_c = zero_one_test(chaotic[1][:, 0])
    assert k_p.k < 0.1
    assert k_c.k > 0.9
    assert k_c.reliable


def test_zero_one_on_a_quasi_periodic_series_is_near_zero():
    """A two-frequency (quasi-periodic) series gives K near 0."""
    n = np.arange(2000)
    phi = np.cos(2 * np.pi * n * (math.sqrt(5) - 1) / 2) + 0.5 * np.cos(2 * np.pi * n * 0.1)
    assert zero_one_test(phi).k < 0.2


def test_classify_duffing_periodic_and_chaotic(periodic, chaotic):
    """The combined classifier labels the two Duffing cases right, with evidence."""
    labels = []
    for s, sec, out in (periodic, chaotic):
        lam = largest_lyapunov(s, 300, STEPS, [1, 2], [1.0, 1.0]).exponent_per_s
        pts = np.column_stack([sec, sec])  # (x, x', y, y') layout: y = x here
        scale = np.ptp(out[:, 1:], axis=0)
        c = classify_response(pts, np.concatenate([scale, scale]), s.period_s, lam)
        labels.append(c)
    assert labels[0].label == 'period-1'
    assert labels[1].label == 'chaotic'
    assert labels[1].lyapunov_per_period > 0.1
    assert 'lambda' in labels[1].evidence and 'K=' in labels[1].evidence


def test_classify_without_lyapunov_uses_the_zero_one_test(chaotic):
    """Without a Lyapunov exponent the 0-1 test decides."""
    _, sec, out = chaotic
    scale = np.ptp(out[:, 1:], axis=0)
    c = classify_response(np.column_stack([sec, sec]), np.concatenate([scale, scale]), 1.0)
    assert c.label == 'chaotic'
    assert '0-1 test' in c.evidence


def test_bearing_lyapunov_on_a_stable_speed_is_the_damping_rate():
    """At 500 rpm (stable period-1) the exponent is close to -c / (2 M) of the rotor."""
    p = BearingParams(model='reduced', speed_rpm=500.0)
    sim = BearingSimulator(p, model='reduced')
    sim.advance(50000, speed_rpm=500.0, load_n=p.load_n, decimate=50000)
    stepper = BearingStepper(sim, 500.0, p.load_n, p.clearance_m, p.clearance_m * 170.0)
    lam = largest_lyapunov(stepper, 200, 100, stepper.measured_indices, stepper.scales,
                           stepper.renormalized_indices, 1e-5).exponent_per_s
    rate = p.damping_n_s_per_m / (2.0 * p.rotor_total_mass_kg)
    assert lam == pytest.approx(-rate, rel=0.15)


@pytest.mark.parametrize('model', ['reduced', 'full'])
def test_bearing_twin_trajectory_does_not_disturb_the_record(model):
    """A sweep point with and without the Lyapunov twin has the same response."""
    p = BearingParams()
    base = {'model': model, 'transient_s': 0.2, 'record_s': 0.1}
    with_twin = run_speed(p.to_dict(), 3000.0, SweepSettings(**base).to_dict())
    without = run_speed(p.to_dict(), 3000.0, SweepSettings(**base, lyapunov=False).to_dict())
    assert with_twin['pp_x_m'] == without['pp_x_m']
    assert np.array_equal(with_twin['section'], without['section'])
    assert math.isfinite(with_twin['lyapunov_per_s'])
    assert math.isnan(without['lyapunov_per_s'])


def test_bearing_stable_speed_is_period_one():
    """The bearing at 500 rpm (paper: stable period-1) is labelled period-1 with lambda < 0."""
    r = run_speed(BearingParams().to_dict(), 500.0,
                  SweepSettings(model='reduced', transient_s=0.5, record_s=0.5).to_dict())
    assert r['label'] == 'period-1', r['evidence']
    assert r['lyapunov_per_s'] < 0.0
