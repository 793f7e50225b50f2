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
The core at zero speed settles on the quasi-static load-distribution solution.

The reference solves sum_j Q_j(x, y) = (0, -(M g + W)) with scipy (fsolve) for the reduced
contact law; for the full model the rollers are in static equilibrium too (nested brentq on
each roller's radial balance, with its weight). The core runs 0.3 s from Section 3.1: with
c = 320 N s/m the shaft's contact mode (~2 kHz) decays with a time constant of ~4 ms, so 0.3 s
is ~70 time constants and the transient is far below the tolerance.
"""

from conftest import run_core
import numpy as np
import pytest
from reference_model import ReferenceModel

SETTLE_S = 0.3
# Tolerance on the settled position: 1e-11 m, i.e. ~1e-4 of the contact deflection
# (~0.15 um) and ~1e-5 of the clearance. At rest Newmark's equilibrium is exact (a = v = 0),
# so only the Newton tolerance and the decayed transient remain: measured <= 3e-14 m.
# A contact stiffness 20 % off moves the solution by ~2e-8 m (checked below).
POS_TOL_M = 1e-11


@pytest.mark.parametrize('model', ['reduced', 'full'])
@pytest.mark.parametrize('wavy_race', ['none', 'outer', 'inner'])
def test_zero_speed_settles_on_static_solution(params, model, wavy_race):
    """After 0.3 s at 0 rev/min the shaft rests where the contact forces balance M g + W."""
    p = params.replace(wavy_race=wavy_race)
    out, sim = run_core(p, model, SETTLE_S, speed_rpm=0.0, decimate=100)
    ref = ReferenceModel(p, speed_rpm=0.0)
    # The root-finder starts from the core's rest position. Where the shaft rests on the
    # bottom roller only (no waviness), x is not fixed by the statics (reduced: no horizontal
    # stiffness; full: the shaft on one roller is an inverted pendulum and rolls aside onto
    # its neighbours), so the question asked is: is the core's rest state within POS_TOL_M of
    # an equilibrium of the reference equations? fsolve moves away from any point that is not.
    guess = (out.x[-1], out.y[-1])
    if model == 'reduced':
        x_ref, y_ref = ref.static_reduced(guess=guess)
    else:
        x_ref, y_ref, rho_ref = ref.static_full(guess=guess)
    # Settled: the last 10 ms move by less than the tolerance.
    tail = out.t > SETTLE_S - 0.01
    assert np.ptp(out.y[tail]) < POS_TOL_M and np.ptp(out.x[tail]) < POS_TOL_M
    print(model, wavy_race, 'core', out.x[-1], out.y[-1], 'diff', out.x[-1] - x_ref,
          out.y[-1] - y_ref)
    assert abs(out.x[-1] - x_ref) < POS_TOL_M
    assert abs(out.y[-1] - y_ref) < POS_TOL_M
    # Independently of the guess, y is fixed by the vertical balance: the root-finder started
    # at the centred position lands on the same height.
    y_centred = (ref.static_reduced() if model == 'reduced' else ref.static_full())[1]
    assert abs(out.y[-1] - y_centred) < POS_TOL_M
    # The load is carried: the shaft sits below the clearance-free position.
    assert y_ref < 0.0
    if model == 'full':
        # Rollers with a radial weight component are held by contacts, so their radius is
        # determined; those at theta = 0, pi float freely in their gap and are not compared.
        theta = 2.0 * np.pi * np.arange(p.n_rollers) / p.n_rollers
        held = np.abs(np.sin(theta)) > 0.1
        err_rho = np.abs(out.rho[-1] - rho_ref)[held]
        assert np.max(err_rho) < POS_TOL_M, f'rho error {err_rho}'
    # The core's reported contact forces balance M g + W at rest (rotor force -Q_in n_j).
    theta = ref.offsets
    if model == 'full':
        _, _, nx, ny, _ = ref.full_contacts(0.0, out.x[-1], out.y[-1], out.rho[-1])
    else:
        nx, ny = np.cos(theta), np.sin(theta)
    weight = p.rotor_total_mass_kg * p.gravity_m_per_s2 + p.load_n
    assert np.dot(out.q_in[-1], nx) == pytest.approx(0.0, abs=1e-6 * weight)
    assert -np.dot(out.q_in[-1], ny) == pytest.approx(weight, rel=1e-6)


@pytest.mark.parametrize('model', ['reduced', 'full'])
def test_static_solution_is_sensitive(params, model):
    """A 20 % stiffness error moves the static solution by far more than the tolerance."""
    p = params.replace(wavy_race='none')
    right = ReferenceModel(p)
    wrong = ReferenceModel(p, stiffness_scale=1.2)
    if model == 'reduced':
        shift = abs(right.static_reduced()[1] - wrong.static_reduced()[1])
    else:
        shift = abs(right.static_full()[1] - wrong.static_full()[1])
    assert shift > 100.0 * POS_TOL_M
