# Copyright 2026 rotor_bearing_sim developers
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
The core's Newmark trajectories against independent integrations of the same equations.

Both models start from Section 3.1 (x0 = y0 = 1 um, rollers at R_p, i.e. a hard initial
impact) at a constant 1500 rev/min and are compared over the first 20 ms at every 10 us.
The error of a coordinate is its largest absolute difference over the window divided by the
reference's peak-to-peak of that coordinate (all rollers together for rho).

Two references, both from MODEL_NOTES.md only (test/reference_model.py):
- scipy solve_ivp (LSODA, rtol 1e-10, atol 1e-14 m): the exact solution of the equations.
- a plain-Python Newmark (beta 1/4, gamma 1/2) at the core's step: the same discrete scheme,
  so it must agree to the Newton tolerance; it pins the equations at the production step.
"""

from conftest import run_core
import numpy as np
import pytest
from reference_model import newmark_reference, ReferenceModel
from rotor_bearing_sim.core import BearingSimulator

DURATION_S = 0.02
SPEED_RPM = 1500.0
PRODUCTION_DT_S = 1e-5
FINE_DT_S = 1e-6
# Measured errors against scipy (c_r = 320 N s/m, 1500 rev/min, 20 ms, fraction of p-p):
#                    dt = 1e-5                        dt = 1e-6
#   reduced outer:   x 1.9e-1 y 8.3e-2                x 3.7e-3 y 1.7e-3
#   full    outer:   x 5.0e-2 y 3.0e-2 rho 1.2e-1     x 8.6e-4 y 4.8e-4 rho 2.0e-3
#   reduced inner:   x 1.1e-1 y 6.8e-2                x 7.0e-4 y 6.6e-4
# The error falls ~50-100x from dt = 1e-5 to 1e-6 (second order): it is Newmark's
# truncation error, not a model difference (the Newmark twin below agrees to <= 6e-9 at
# dt = 1e-5). At the production step it is large because the initial impact excites the
# ~2 kHz shaft and ~14 kHz roller contact modes, which 100 kHz resolves with 50 and 7 steps
# per period; the phase error accumulates over the bouncing transient.
# (full + inner waviness is not compared with scipy: its rattling transient is so sensitive
# that even dt = 1e-6 is 3-5 % off; the Newmark twin covers that case.)
#
# Bounds: at dt = 1e-6, REL_TOL = 1 % (2.7x the worst measured 3.7e-3). A contact stiffness
# x1.2 in the reference gives 29-64 % (test_wrong_reference_disagrees asserts > REL_TOL).
# At dt = 1e-5, PRODUCTION_REL_TOL = 30 % (1.6x the worst measured 0.19): a gross check only,
# the discriminating ones are the fine-step and the twin comparisons.
REL_TOL = 0.01
PRODUCTION_REL_TOL = 0.3
WRONG_STIFFNESS_SCALE = 1.2
# Newmark twin: 5 ms at the production step; measured agreement 1e-14..3e-13 (reduced) and
# 5e-11..6.4e-9 (full; worst with Nb = 12) of p-p, limited by the Newton tolerances. Bound
# 1e-7; a 1 % stiffness error shows up at 8e-2 (asserted > 1e-4).
TWIN_STEPS = 500
TWIN_REL_TOL = 1e-7
# None: the project's configured waviness.
CASES = [('reduced', None), ('full', None), ('reduced', 'inner')]


def _params_for(params, race):
    """Return the parameters of a case (its waviness race)."""
    return params if race is None else params.replace(wavy_race=race)


def _reference(p, model, t_eval, stiffness_scale=1.0, method='LSODA'):
    """Integrate the reference model at the test speed and return its solution."""
    ref = ReferenceModel(p, speed_rpm=SPEED_RPM, stiffness_scale=stiffness_scale)
    return ref.integrate(model, t_eval[-1] + 1e-9, t_eval=t_eval, method=method,
                         rtol=1e-10, atol_position_m=1e-14)


def _core_at(p, model, dt, t_eval):
    """Run the core with step dt; return {x, y, rho} sampled at t_eval."""
    out, _ = run_core(p.replace(dt_s=dt), model, DURATION_S, SPEED_RPM)
    k = int(round(PRODUCTION_DT_S / dt))
    idx = np.arange(k - 1, out.t.size, k)
    np.testing.assert_allclose(out.t[idx], t_eval, rtol=0.0, atol=1e-12)
    return {'x': out.x[idx], 'y': out.y[idx], 'rho': out.rho[idx] if model == 'full' else None}


def _relative_errors(core, sol):
    """Return {coordinate: max |core - ref| / ptp(ref)} over the window."""
    errors = {}
    for name, row in (('x', 0), ('y', 1)):
        errors[name] = np.max(np.abs(core[name] - sol.y[row])) / np.ptp(sol.y[row])
    if core['rho'] is not None:
        ref_rho = sol.y[2:2 + core['rho'].shape[1]].T
        errors['rho'] = np.max(np.abs(core['rho'] - ref_rho)) / np.ptp(ref_rho)
    return errors


def _fmt(errors):
    return ' '.join(f'{k}={v:.2e}' for k, v in errors.items())


@pytest.fixture(scope='module', params=CASES, ids=lambda c: f'{c[0]}-{c[1] or "config"}')
def case(request, params):
    """Run the core (two steps) and the scipy reference once per case."""
    model, race = request.param
    p = _params_for(params, race)
    t_eval = np.arange(1, int(round(DURATION_S / PRODUCTION_DT_S)) + 1) * PRODUCTION_DT_S
    sol = _reference(p, model, t_eval)
    return {'model': model, 'race': race, 'p': p, 't': t_eval, 'ref': sol,
            'coarse': _core_at(p, model, PRODUCTION_DT_S, t_eval),
            'fine': _core_at(p, model, FINE_DT_S, t_eval)}


def test_core_converges_to_reference(case):
    """At dt = 1e-6 the core's x, y (and rho) stay within REL_TOL of scipy for 20 ms."""
    errors = _relative_errors(case['fine'], case['ref'])
    print(case['model'], case['race'], 'dt=1e-6', _fmt(errors))
    assert set(errors) == ({'x', 'y', 'rho'} if case['model'] == 'full' else {'x', 'y'})
    for name, err in errors.items():
        assert err < REL_TOL, f'{name}: max error {err:.3e} of peak-to-peak'
    # The motion compared is not trivial: the initial impact moves the shaft by micrometres.
    assert np.ptp(case['ref'].y[1]) > 0.5 * case['p'].clearance_m


def test_production_step_error(case):
    """At dt = 1e-5 the error is within PRODUCTION_REL_TOL and >10x the dt = 1e-6 error."""
    coarse = _relative_errors(case['coarse'], case['ref'])
    fine = _relative_errors(case['fine'], case['ref'])
    print(case['model'], case['race'], 'dt=1e-5', _fmt(coarse))
    for name, err in coarse.items():
        assert err < PRODUCTION_REL_TOL, f'{name}: max error {err:.3e} of peak-to-peak'
    # Second order predicts 100x for a 10x smaller step; impacts make it less regular.
    assert max(coarse.values()) > 10.0 * max(fine.values())


@pytest.mark.parametrize('model', ['reduced', 'full'])
def test_wrong_reference_disagrees(params, model):
    """A reference with contact stiffness x1.2 falls outside REL_TOL of the core."""
    t_eval = np.arange(1, int(round(DURATION_S / PRODUCTION_DT_S)) + 1) * PRODUCTION_DT_S
    core = _core_at(params, model, FINE_DT_S, t_eval)
    wrong = _reference(params, model, t_eval, stiffness_scale=WRONG_STIFFNESS_SCALE)
    errors = _relative_errors(core, wrong)
    print(model, 'wrong K', _fmt(errors))
    assert max(errors['x'], errors['y']) > REL_TOL


@pytest.mark.parametrize('model', ['reduced', 'full'])
def test_reference_is_converged(params, model):
    """LSODA and DOP853 agree 100x inside REL_TOL: the reference's own error is negligible."""
    t_eval = np.arange(1, int(round(DURATION_S / PRODUCTION_DT_S)) + 1) * PRODUCTION_DT_S
    a = _reference(params, model, t_eval, method='LSODA')
    b = _reference(params, model, t_eval, method='DOP853')
    for row in range(a.y.shape[0] // 2):
        diff = np.max(np.abs(a.y[row] - b.y[row])) / np.ptp(a.y[row])
        assert diff < REL_TOL / 100.0, f'row {row}: LSODA vs DOP853 {diff:.2e}'


def _twin_error(p, model: str) -> float:
    """Return the largest core-vs-twin difference over TWIN_STEPS, as a fraction of the ptp."""
    out, _ = run_core(p, model, TWIN_STEPS * PRODUCTION_DT_S, SPEED_RPM)
    twin = newmark_reference(ReferenceModel(p, speed_rpm=SPEED_RPM), model, TWIN_STEPS,
                             PRODUCTION_DT_S)
    core = np.column_stack([out.x, out.y] + ([out.rho] if model == 'full' else []))
    return float((np.max(np.abs(core - twin), axis=0) / np.ptp(twin, axis=0)).max())


@pytest.mark.parametrize('race', ['none', 'outer', 'inner'])
@pytest.mark.parametrize('model', ['reduced', 'full'])
def test_core_matches_newmark_twin(params, model, race):
    """At the production step the core equals an independent Newmark of the same equations."""
    err = _twin_error(params.replace(wavy_race=race, dt_s=PRODUCTION_DT_S), model)
    print(model, race, 'twin max rel error', err)
    assert err < TWIN_REL_TOL


def test_newmark_twin_detects_one_percent_stiffness(params):
    """The twin comparison can fail: a 1 % stiffer twin is far outside TWIN_REL_TOL."""
    p = params.replace(dt_s=PRODUCTION_DT_S)
    out, _ = run_core(p, 'reduced', TWIN_STEPS * PRODUCTION_DT_S, SPEED_RPM)
    twin = newmark_reference(ReferenceModel(p, speed_rpm=SPEED_RPM, stiffness_scale=1.01),
                             'reduced', TWIN_STEPS, PRODUCTION_DT_S)
    err = np.max(np.abs(out.y - twin[:, 1])) / np.ptp(twin[:, 1])
    assert err > 1e3 * TWIN_REL_TOL


@pytest.mark.parametrize('race', ['outer', 'inner'])
@pytest.mark.parametrize('model', ['reduced', 'full'])
def test_speed_and_load_ramp_matches_newmark_twin(params, model, race):
    """Per-step speed (1000 to 4000 rev/min) and load (6 to 12 N) arrays: core equals twin."""
    p = params.replace(wavy_race=race, dt_s=PRODUCTION_DT_S, speed_rpm=1000.0, load_n=6.0)
    speed = np.linspace(1000.0, 4000.0, TWIN_STEPS)
    load = np.linspace(6.0, 12.0, TWIN_STEPS)
    sim = BearingSimulator(p, model=model)
    out = sim.advance(n_steps=TWIN_STEPS, speed_rpm=speed, load_n=load)
    twin = newmark_reference(ReferenceModel(p, speed_rpm=1000.0, load_n=6.0), model,
                             TWIN_STEPS, PRODUCTION_DT_S, speed_steps_rpm=speed,
                             load_steps_n=load)
    core = np.column_stack([out.x, out.y] + ([out.rho] if model == 'full' else []))
    err = np.max(np.abs(core - twin), axis=0) / np.ptp(twin, axis=0)
    print(model, race, 'ramp twin max rel error', err.max())
    assert err.max() < TWIN_REL_TOL
    # The cage angle is the integral of the per-step speed (wrapped to [0, 2 pi)).
    cage_ratio = 0.5 * (1.0 - p.roller_radius_m / p.pitch_radius_m)
    phi_c = np.cumsum(speed * 2.0 * np.pi / 60.0 * cage_ratio * PRODUCTION_DT_S)
    np.testing.assert_allclose(np.unwrap(out.theta_cage), phi_c, rtol=0.0, atol=1e-9)


# With N_w = Nb (the paper's 8 and 8) every roller sees the same waviness phase, so a slip in
# the per-roller phase of the waviness would not show; these variants break that symmetry
# and switch the unbalance force on.
VARIANTS = [
    {'n_rollers': 9, 'waviness_lobes': 5, 'wavy_race': 'outer', 'unbalance_force_n': 5.0},
    {'n_rollers': 8, 'waviness_lobes': 3, 'wavy_race': 'inner', 'unbalance_force_n': 2.0},
    {'n_rollers': 12, 'waviness_lobes': 13, 'wavy_race': 'inner', 'unbalance_force_n': 0.0},
]


VARIANT_KEYS = ('n_rollers', 'waviness_lobes', 'wavy_race', 'unbalance_force_n')


def _variant_id(variant):
    return '-'.join(f'{key.split("_")[0]}{variant[key]}' for key in VARIANT_KEYS)


@pytest.mark.parametrize('variant', VARIANTS, ids=_variant_id)
@pytest.mark.parametrize('model', ['reduced', 'full'])
def test_variants_match_newmark_twin(params, model, variant):
    """Other Nb, N_w != Nb and an unbalance force: the core equals the independent twin."""
    err = _twin_error(params.replace(dt_s=PRODUCTION_DT_S, speed_rpm=SPEED_RPM, **variant),
                      model)
    print(model, variant, 'twin max rel error', err)
    assert err < TWIN_REL_TOL
