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
The full (Nb+2)-DOF and reduced 2-DOF models agree at low speed.

The reduced model is the full one with massless rollers: the two contacts in series,
Q = K/2^1.08 (delta_in + delta_out)^1.08. Two effects of the rollers' mass separate them:
their weight (m_r g = 0.59 N each, ~1.4 N resting on the shaft, i.e. ~11 % of M g + W) and
their inertia (the centrifugal m_r rho omega_c^2 grows as speed^2: 0.03 N at 100 rev/min,
2.9 N at 1000 rev/min). To see the inertia part alone, the 'weightless' cases set g = 0 and
carry the same shaft load by W' = W + M g; the 'config' cases keep gravity.
Each case settles 1 s and is then observed over 4 VC periods.
"""

from conftest import run_core
import numpy as np
import pytest

SETTLE_S = 1.0
N_PERIODS = 4
# Weightless rollers, measured (relative to the reduced model):
#   mean y: 1.5e-4 (100 rev/min), 1.3e-3 (300);  p-p y: <= 1.5e-2 (none), <= 3e-4 (outer);
#   p-p x: <= 4.0e-3.  At 1000 rev/min the mean differs by 1.4e-2: inertia is no longer
#   negligible. Bounds 3-4x the worst measured at <= 300 rev/min:
WEIGHTLESS_MEAN_TOL = 5e-3
WEIGHTLESS_PTP_TOL = 5e-2
# With gravity and outer waviness (the project's configuration), measured: mean y 0.76-0.97 %,
# p-p y 0.16-0.41 %, p-p x 0.25-1.6 %: the rollers' weight. Bounds ~2x:
CONFIG_MEAN_TOL = 2e-2
CONFIG_PTP_Y_TOL = 1e-2
CONFIG_PTP_X_TOL = 3e-2
# At rest with weightless rollers the two models have the same static solution (exactly the
# series law); measured 1.5e-14 m (none) and 1.1e-13 m (outer) apart.
STATIC_TOL_M = 1e-11


def _weightless(params, race):
    """Return parameters with g = 0 and the same shaft load carried by W."""
    g = params.gravity_m_per_s2
    return params.replace(wavy_race=race, gravity_m_per_s2=0.0,
                          load_n=params.load_n + params.rotor_total_mass_kg * g)


def _observe(p, model, speed_rpm):
    """Return (mean y, p-p y, p-p x) over N_PERIODS VC periods after SETTLE_S."""
    if speed_rpm > 0.0:
        f_vc = p.n_rollers * speed_rpm / 120.0 * (1.0 - p.roller_radius_m / p.pitch_radius_m)
        record = N_PERIODS / f_vc
    else:
        record = 0.2
    out, _ = run_core(p, model, SETTLE_S + record, speed_rpm, decimate=10)
    tail = out.t > SETTLE_S
    return np.mean(out.y[tail]), np.ptp(out.y[tail]), np.ptp(out.x[tail])


@pytest.mark.parametrize('race', ['none', 'outer'])
def test_static_weightless_models_identical(params, race):
    """At rest with weightless rollers the full and reduced models rest at the same y."""
    p = _weightless(params, race)
    y_full = _observe(p, 'full', 0.0)[0]
    y_red = _observe(p, 'reduced', 0.0)[0]
    print(race, 'static', y_full, y_red, y_full - y_red)
    assert abs(y_full - y_red) < STATIC_TOL_M
    assert y_red < 0.0


@pytest.mark.parametrize('race', ['none', 'outer'])
def test_low_speed_weightless_agree(params, race):
    """At 100 and 300 rev/min mean y, p-p y and p-p x agree; the gap grows as speed^2."""
    p = _weightless(params, race)
    gaps = []
    for speed_rpm in (100.0, 300.0):
        full = _observe(p, 'full', speed_rpm)
        red = _observe(p, 'reduced', speed_rpm)
        rel = [abs(f - r) / abs(r) for f, r in zip(full, red)]
        print(race, speed_rpm, 'rel diff mean y %.2e ptp y %.2e ptp x %.2e' % tuple(rel))
        assert rel[0] < WEIGHTLESS_MEAN_TOL
        assert rel[1] < WEIGHTLESS_PTP_TOL and rel[2] < WEIGHTLESS_PTP_TOL
        # Centrifugal load on the rollers adds outer-contact deflection: the full model's
        # shaft sits lower.
        assert full[0] < red[0]
        gaps.append(red[0] - full[0])
    # Tripling the speed multiplies the inertia effect by ~9 (omega_c^2).
    assert 5.0 < gaps[1] / gaps[0] < 15.0, gaps


@pytest.mark.parametrize('speed_rpm', [100.0, 300.0])
def test_low_speed_config_agree(params, speed_rpm):
    """With gravity and outer waviness the models agree within the roller weight's effect."""
    p = params.replace(wavy_race='outer')
    full = _observe(p, 'full', speed_rpm)
    red = _observe(p, 'reduced', speed_rpm)
    rel = [abs(f - r) / abs(r) for f, r in zip(full, red)]
    print(speed_rpm, 'rel diff mean y %.2e ptp y %.2e ptp x %.2e' % tuple(rel))
    assert rel[0] < CONFIG_MEAN_TOL
    assert rel[1] < CONFIG_PTP_Y_TOL
    assert rel[2] < CONFIG_PTP_X_TOL
