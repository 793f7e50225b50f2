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
The steady-state spectrum of y has its lines at the VC frequency Nb * f_cage and harmonics.

f_cage = f_shaft / 2 * (1 - rho_r / R_p) is computed here from the geometry (Eq. 8), not
taken from the core. Each case runs 1 s to steady state, then records 40 VC periods at
100 kHz; the FFT (Hann window) has a bin of f_vc / 40.

Cases are speeds where this model's response was measured to be periodic at the VC period
(Poincare points once per VC period spread by < 4 % of the peak-to-peak): the varying
compliance alone ('none') and with the configured outer-race waviness (N_w = Nb, so the
waviness also forces at f_vc). Measured and left out: period doubling (lines at odd
multiples of f_vc / 2) for the full model at 2000 rev/min without waviness, and chaotic
responses (broadband) at 3000 (full, none), 6000 (both, none) and 5800-6000 (reduced, outer).
The strongest line is 4 f_vc at 6500 rev/min (reduced, none) and 2 f_vc at 6500 (reduced,
outer): harmonics, as the test allows.
"""

from conftest import run_core
import numpy as np
import pytest
from rotor_bearing_sim.core import BearingSimulator, geometry

SETTLE_S = 1.0
N_PERIODS = 40
# Premise of the test (periodic at the VC period): Poincare spread / peak-to-peak.
# Measured 7e-5 .. 3.1e-2 on these cases; chaotic speeds give 0.1-0.6.
PERIODIC_SPREAD = 0.05
# Lines: local maxima of the spectrum above this fraction of the largest one.
LINE_FRACTION = 0.01
CASES = [
    ('reduced', 'none', 1000.0), ('reduced', 'none', 3000.0), ('reduced', 'none', 6500.0),
    ('full', 'none', 1000.0), ('full', 'none', 1500.0), ('full', 'none', 5800.0),
    ('reduced', 'outer', 1000.0), ('reduced', 'outer', 2000.0), ('reduced', 'outer', 6500.0),
    ('full', 'outer', 1000.0), ('full', 'outer', 3000.0),
]


def vc_frequency_from_geometry(speed_rpm, p):
    """Return Nb * f_cage in Hz from Eq. 8 for a stationary outer race."""
    f_shaft = speed_rpm / 60.0
    f_cage = 0.5 * f_shaft * (1.0 - p.roller_radius_m / p.pitch_radius_m)
    return p.n_rollers * f_cage


@pytest.mark.parametrize('speed_rpm', [0.0, 1000.0, 3000.0, 6000.0, 10350.0])
def test_core_geometry_agrees(params, speed_rpm):
    """The core's cage and VC frequencies equal the ones computed here."""
    f_vc = vc_frequency_from_geometry(speed_rpm, params)
    core_f_vc = geometry.vc_frequency_hz(speed_rpm, params)
    assert core_f_vc == pytest.approx(f_vc, rel=1e-12, abs=1e-12)
    assert geometry.cage_frequency_hz(speed_rpm, params) == pytest.approx(
        f_vc / params.n_rollers, rel=1e-12, abs=1e-12)
    # 1500 rev/min, R_p = 27 mm, rho_r = 5 mm: f_vc = 8 * 12.5 * 22/27 = 81.48 Hz.
    if speed_rpm == 1000.0 and params.roller_radius_m == 0.005:
        assert f_vc == pytest.approx(8 * 1000.0 / 120.0 * 22.0 / 27.0, rel=1e-12)


@pytest.mark.parametrize('model,race,speed_rpm', CASES)
def test_spectrum_lines_at_vc_harmonics(params, model, race, speed_rpm):
    """Every strong line of the steady-state y spectrum is at k * Nb * f_cage within a bin."""
    p = params.replace(wavy_race=race)
    dt = p.dt_s
    f_vc = vc_frequency_from_geometry(speed_rpm, p)
    sim = BearingSimulator(p, model=model)
    n_settle = int(round(SETTLE_S / dt))
    sim.advance(n_steps=n_settle, speed_rpm=speed_rpm, decimate=n_settle)
    n = int(round(N_PERIODS / (f_vc * dt)))
    out = sim.advance(n_steps=n, speed_rpm=speed_rpm, decimate=1)
    assert sim.status == 'running'

    # Premise: periodic at the VC period (Poincare section once per VC period).
    idx = np.round(np.arange(N_PERIODS) / (f_vc * dt)).astype(int)
    spread = np.ptp(out.y[idx]) / np.ptp(out.y)
    assert spread < PERIODIC_SPREAD, f'not periodic at the VC period: spread {spread:.2e}'

    y = out.y - np.mean(out.y)
    amp = np.abs(np.fft.rfft(y * np.hanning(n)))
    freq = np.fft.rfftfreq(n, dt)
    df = freq[1]
    assert df == pytest.approx(f_vc / N_PERIODS, rel=1e-3)
    amp[0] = 0.0
    peak = np.argmax(amp)
    harmonic = max(1, int(round(freq[peak] / f_vc)))
    print(model, race, speed_rpm, f'f_vc {f_vc:.3f} Hz, strongest {freq[peak]:.3f} Hz '
          f'= {freq[peak] / f_vc:.4f} f_vc')
    assert abs(freq[peak] - harmonic * f_vc) <= df

    # A line at f_vc itself, far above the floor of the spectrum.
    near = np.abs(freq - f_vc) <= df
    assert np.max(amp[near]) > 100.0 * np.median(amp[1:])

    # Every line above LINE_FRACTION of the strongest is at a harmonic within one bin.
    local_max = np.r_[False, (amp[1:-1] > amp[:-2]) & (amp[1:-1] >= amp[2:]), False]
    lines = np.flatnonzero(local_max & (amp > LINE_FRACTION * amp[peak]))
    off = np.abs(freq[lines] - np.round(freq[lines] / f_vc) * f_vc)
    assert np.all(off <= df), f'lines off the VC harmonics at {freq[lines][off > df]} Hz'
    assert np.all(np.round(freq[lines] / f_vc) >= 1)


def test_spectrum_check_can_fail(params):
    """With a wrong cage-speed factor (1 + rho_r/R_p) the strongest line is off its bin."""
    p = params.replace(wavy_race='none')
    speed_rpm = 1000.0
    f_wrong = p.n_rollers * 0.5 * speed_rpm / 60.0 * (1.0 + p.roller_radius_m / p.pitch_radius_m)
    f_vc = vc_frequency_from_geometry(speed_rpm, p)
    out, _ = run_core(p, 'reduced', 0.5 + N_PERIODS / f_vc, speed_rpm)
    tail = out.t > 0.5
    y = out.y[tail] - np.mean(out.y[tail])
    amp = np.abs(np.fft.rfft(y * np.hanning(y.size)))
    freq = np.fft.rfftfreq(y.size, p.dt_s)
    amp[0] = 0.0
    peak = np.argmax(amp)
    harmonic = max(1, int(round(freq[peak] / f_wrong)))
    assert abs(freq[peak] - harmonic * f_wrong) > freq[1]
