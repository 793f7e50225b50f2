"""BearingSimulator through its public API: outputs, chunking, per-step speed, errors."""

import math

import numpy as np
import pytest

from rotor_bearing_sim.core import (BearingParams, BearingSimulator, DivergenceError,
                                    ParameterError)
from rotor_bearing_sim.core.layout import NEWTON_TOL_M

MODELS = ['full', 'reduced']


@pytest.fixture(scope='module')
def params():
    return BearingParams.from_yaml('config/harsha2005.yaml')


@pytest.mark.parametrize('model', MODELS)
def test_output_shapes_and_time(params, model):
    """Every output has one row per decimated step; t runs in steps of decimate * dt."""
    sim = BearingSimulator(params, model)
    out = sim.advance(1000, 1500.0, decimate=10)
    assert len(out) == 100
    for name in ('t', 'x', 'y', 'vx', 'vy', 'ax', 'ay', 'theta_cage', 'theta_shaft'):
        assert getattr(out, name).shape == (100,)
    for name in ('rho', 'q_in', 'q_out'):
        assert getattr(out, name).shape == (100, params.n_rollers)
    np.testing.assert_allclose(out.t, np.arange(1, 101) * 10 * params.dt_s, rtol=1e-12)
    assert sim.steps == 1000 and sim.t_s == pytest.approx(0.01)
    assert sim.newton_iterations_total >= 1000 and sim.nonconverged_steps == 0


@pytest.mark.parametrize('model', MODELS)
def test_chunked_run_equals_one_run(params, model):
    """Advancing in chunks gives the same trajectory as one long call."""
    one = BearingSimulator(params, model).advance(3000, 2000.0)
    sim = BearingSimulator(params, model)
    parts = [sim.advance(n, 2000.0) for n in (1000, 7, 993, 1000)]
    joined = np.concatenate([p.y for p in parts])
    # Newton stops within NEWTON_TOL_M = 1e-14 m, so two call patterns may end a step on
    # different iterates: the trajectories agree to far below that, not bit for bit.
    np.testing.assert_allclose(joined, one.y, rtol=0, atol=1e-15)
    # Forces likewise, within a tangent stiffness (~2e8 N/m) times that tolerance.
    np.testing.assert_allclose(np.concatenate([p.q_in for p in parts]), one.q_in,
                               rtol=1e-9, atol=2e8 * 1e-14)


@pytest.mark.parametrize('model', MODELS)
def test_per_step_speed_keeps_phase_continuous(params, model):
    """A speed ramp given per step integrates the cage angle without a jump."""
    sim = BearingSimulator(params, model)
    speed = np.linspace(1000.0, 3000.0, 5000)
    out = sim.advance(5000, speed)
    omega = speed * 2 * math.pi / 60 * 0.5 * (1 - params.roller_radius_m
                                              / params.pitch_radius_m)
    expected = np.cumsum(omega * params.dt_s) % (2 * math.pi)
    np.testing.assert_allclose(np.unwrap(out.theta_cage), np.unwrap(expected), atol=1e-9)


def test_inner_contact_forces_follow_hertz_law(params):
    """q_in equals K [delta_in]_+**1.08 recomputed from the reported positions and angles."""
    sim = BearingSimulator(params, 'full')
    sim.advance(20000, 3000.0)
    out = sim.advance(2000, 3000.0)
    nb = params.n_rollers
    theta = out.theta_cage[:, None] + 2 * math.pi * np.arange(nb) / nb
    px = out.rho * np.cos(theta) - out.x[:, None]
    py = out.rho * np.sin(theta) - out.y[:, None]
    delta = params.pitch_radius_m - np.hypot(px, py)
    expected = params.contact_stiffness * np.clip(delta, 0, None) ** 1.08
    # The reported force is that of the last Newton iterate, which lies within NEWTON_TOL_M in
    # each of x, y, rho of the end state: at most a tangent stiffness times that apart.
    tangent = 1.08 * params.contact_stiffness * max(delta.max(), 1e-12) ** 0.08
    np.testing.assert_allclose(out.q_in, expected, rtol=1e-9, atol=3 * tangent * NEWTON_TOL_M)
    assert (out.q_in > 0).sum() > 0 and (out.n_contacts == (out.q_in > 0).sum(axis=1)).all()


@pytest.mark.parametrize('bad, words', [
    (math.nan, 'speed_rpm = nan'),
    (-100.0, 'speed_rpm = -100.0'),
    (np.ones(7), 'n_steps = 10'),
])
def test_bad_speed_is_refused(params, bad, words):
    """A NaN, negative or mis-sized speed raises ParameterError before reaching the kernel."""
    sim = BearingSimulator(params, 'reduced')
    with pytest.raises(ParameterError, match=words.replace('(', r'\(')):
        sim.advance(10, bad)
    assert sim.steps == 0 and sim.status == 'running'


def test_bad_counts_are_refused(params):
    """n_steps must be a non-negative integer and a multiple of decimate."""
    sim = BearingSimulator(params, 'reduced')
    with pytest.raises(ParameterError, match='n_steps = 15.*multiple of decimate = 10'):
        sim.advance(15, 1000.0, decimate=10)
    with pytest.raises(ParameterError, match='decimate = 0'):
        sim.advance(10, 1000.0, decimate=0)
    with pytest.raises(ParameterError, match='n_steps = 2.5'):
        sim.advance(2.5, 1000.0)


def test_divergence_stops_with_clear_error(params):
    """A state that runs away raises DivergenceError and the simulator refuses to go on."""
    sim = BearingSimulator(params, 'reduced')
    state = sim.state
    state[5] = 1e3  # vx of 1 km/s leaves the bearing within a step
    sim.set_state(state)
    with pytest.raises(DivergenceError, match='model diverged at t = .* half a roller'):
        sim.advance(100, 1000.0)
    assert sim.status == 'failed'
    with pytest.raises(DivergenceError):
        sim.advance(10, 1000.0)
    sim.reset()
    assert sim.status == 'running' and len(sim.advance(10, 1000.0)) == 10


def test_state_round_trip_reproduces_trajectory(params):
    """set_state(state) continues exactly where the state was taken (for twin trajectories)."""
    sim = BearingSimulator(params, 'full')
    sim.advance(1000, 2500.0)
    saved = sim.state
    a = sim.advance(500, 2500.0).x
    sim.set_state(saved)
    b = sim.advance(500, 2500.0).x
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ParameterError, match='state'):
        sim.set_state(saved[:-1])


def test_reduced_model_reports_equal_inner_and_outer_forces(params):
    """Massless rollers: the series contact carries the same force at both races."""
    out = BearingSimulator(params, 'reduced').advance(2000, 1500.0)
    np.testing.assert_array_equal(out.q_in, out.q_out)
    assert out.q_in.max() > 0


def test_first_advance_starts_in_equilibrium_at_its_own_speed(params):
    """A fresh simulator run at another speed than params.speed_rpm starts consistent."""
    at_zero = BearingSimulator(params.replace(speed_rpm=0.0), 'full').advance(200, 1500.0)
    at_speed = BearingSimulator(params.replace(speed_rpm=1500.0), 'full').advance(200, 1500.0)
    np.testing.assert_array_equal(at_zero.ay, at_speed.ay)
    np.testing.assert_array_equal(at_zero.rho, at_speed.rho)
