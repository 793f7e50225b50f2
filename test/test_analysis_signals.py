"""Tests of the Poincare section interpolation and the amplitude spectrum."""

import numpy as np
import pytest

from rotor_bearing_sim.analysis.poincare import (hermite_interpolate, poincare_section,
                                                 section_times)
from rotor_bearing_sim.analysis.spectrum import amplitude_spectrum, broadband_fraction


def test_section_times_are_exact_multiples_of_the_period():
    """Section times are phase + k T inside the window, none missing."""
    times = section_times(0.013, 1.0, 0.01, phase_time_s=0.0005)
    assert times[0] == pytest.approx(0.0205)
    assert np.allclose(np.diff(times), 0.01)
    assert times[-1] <= 1.0 and times[-1] + 0.01 > 1.0


def test_section_times_refuse_a_bad_period():
    """A zero period is refused with its value in the message."""
    with pytest.raises(ValueError, match='period_s = 0'):
        section_times(0.0, 1.0, 0.0)


def test_hermite_section_of_a_sine_is_exact_at_off_grid_times():
    """Strobing x = sin(w t) between samples recovers sin and w cos at the section times."""
    w = 2.0 * np.pi * 37.0
    dt = 1e-4
    t = np.arange(0.0, 0.5, dt)
    x, v, a = np.sin(w * t), w * np.cos(w * t), -w * w * np.sin(w * t)
    period = 1.0 / 37.0
    phase = 0.3 * dt
    sec = poincare_section(t, x, v, 0.5 * x, 0.5 * v, a, 0.5 * a, period,
                           phase_time_s=phase)
    exact_t = section_times(t[0], t[-1], period, phase)
    assert np.array_equal(sec.t_s, exact_t)
    # Hermite error bound (w h)^4 / 384 relative: about 7e-8 here.
    assert np.max(np.abs(sec.x_m - np.sin(w * exact_t))) < 2e-7
    assert np.max(np.abs(sec.vx_m_per_s - w * np.cos(w * exact_t))) < 2e-7 * w
    # A sine strobed at its own period is one point: sin(w phase).
    assert np.ptp(sec.x_m) < 2e-7
    assert sec.x_m[0] == pytest.approx(np.sin(w * phase), abs=2e-7)
    nearest = x[np.searchsorted(t, exact_t)]
    assert np.max(np.abs(nearest - np.sin(w * exact_t))) > 100 * np.max(
        np.abs(sec.x_m - np.sin(w * exact_t)))


def test_hermite_refuses_queries_outside_the_samples():
    """Extrapolation is refused."""
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match='leave the sampled range'):
        hermite_interpolate(t, t, np.ones_like(t), np.array([1.5]))


@pytest.mark.parametrize('f0', [50.0, 123.4, 487.0])
def test_spectrum_peak_within_one_bin_and_amplitude_read(f0):
    """A sine's peak is within one bin of its frequency and reads its amplitude (Hann)."""
    dt = 1e-4
    t = np.arange(0.0, 1.0, dt)
    spec = amplitude_spectrum(2.5e-6 * np.sin(2 * np.pi * f0 * t) + 1e-6, dt)
    assert spec.resolution_hz == pytest.approx(1.0)
    assert spec.window == 'hann'
    assert abs(spec.peak_frequency_hz() - f0) <= spec.resolution_hz
    # Hann scalloping loss is at most 1.42 dB (0.85) half a bin off.
    assert 0.84 * 2.5e-6 <= spec.amplitude.max() <= 1.01 * 2.5e-6


def test_broadband_fraction_separates_lines_from_noise():
    """Power in the lines gives a small broadband share; noise a large one."""
    dt = 1e-3
    t = np.arange(0.0, 4.0, dt)
    lines = np.sin(2 * np.pi * 20 * t) + 0.3 * np.sin(2 * np.pi * 40 * t)
    noise = np.random.default_rng(3).standard_normal(t.size)
    assert broadband_fraction(amplitude_spectrum(lines, dt), [20.0, 40.0]) < 0.01
    assert broadband_fraction(amplitude_spectrum(noise, dt), [20.0, 40.0]) > 0.9


def test_strobes_per_forcing_period():
    """Outer waviness: the VC period; inner waviness: the common period of both lobes sets."""
    from rotor_bearing_sim.analysis.poincare import strobes_per_forcing_period
    from rotor_bearing_sim.core import BearingParams

    p = BearingParams()  # rho_r / R_p = 5 / 27: f_cage / f_shaft = 11 / 27
    assert strobes_per_forcing_period(3000.0, p, 'vc') == 1
    # N_w (f_s - f_c) / (N_b f_c) = 16 / 11 for N_w = N_b = 8.
    assert strobes_per_forcing_period(3000.0, p.replace(wavy_race='inner'), 'vc') == 11
    odd = p.replace(wavy_race='inner', roller_radius_m=0.0051234567)
    assert strobes_per_forcing_period(3000.0, odd, 'vc') == 0
