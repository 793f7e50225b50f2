"""Tests of the streaming anti-aliasing decimator (rotor_bearing_sim.core.decimation)."""

import numpy as np
import pytest

from rotor_bearing_sim.core.decimation import Decimator, design_lowpass

FACTORS = (2, 5, 10)


def _gain_db(taps, freqs_cycles_per_sample):
    """Return the filter's magnitude response in dB at the given frequencies."""
    n = np.arange(taps.shape[0])
    response = np.exp(-2j * np.pi * np.outer(freqs_cycles_per_sample, n)) @ taps
    return 20.0 * np.log10(np.abs(response))


def _feed_in_chunks(decimator, signal, rng):
    """Feed `signal` in random chunks (0 to 700 rows, 1 included) and join the outputs."""
    parts = []
    i = 0
    while i < signal.shape[0]:
        n = int(rng.choice([0, 1, 2, int(rng.integers(3, 700))]))
        parts.append(decimator.process(signal[i:i + n]))
        i += n
    return np.concatenate(parts)


@pytest.mark.parametrize('factor', FACTORS)
def test_chunked_equals_one_go_exactly(factor):
    """Processing a signal in arbitrary chunks gives bit for bit the one-call output."""
    rng = np.random.default_rng(factor)
    signal = rng.standard_normal((30_000, 4))
    whole = Decimator(factor, 4, n_sampled=1).process(signal)
    chunked = _feed_in_chunks(Decimator(factor, 4, n_sampled=1), signal, rng)
    assert chunked.shape == whole.shape
    assert np.array_equal(chunked, whole)


@pytest.mark.parametrize('factor', FACTORS)
def test_design_passband_and_stopband(factor):
    """The low-pass is flat to 0.3 f_out, -6 dB at 0.4 f_out, 80 dB down from 0.5 f_out."""
    taps = design_lowpass(factor)
    assert taps.shape[0] % 2 == 1
    assert np.allclose(taps, taps[::-1])
    assert taps.sum() == pytest.approx(1.0, abs=1e-12)
    f_out = 1.0 / factor                         # output rate in cycles per input sample
    passband = _gain_db(taps, np.linspace(0.0, 0.3 * f_out, 200))
    assert np.max(np.abs(passband)) < 0.01
    assert _gain_db(taps, [0.4 * f_out])[0] == pytest.approx(-6.02, abs=0.1)
    stopband = _gain_db(taps, np.linspace(0.5 * f_out, 0.5, 4000))
    assert np.max(stopband) < -79.0


@pytest.mark.parametrize('factor', FACTORS)
def test_output_aligned_with_advance_decimate_samples(factor):
    """Output k is the in-band signal at input sample k*factor + factor - 1, no delay."""
    n = 20_000
    i = np.arange(n)
    tone = np.sin(2.0 * np.pi * 0.2 / factor * i + 0.3)   # 0.2 f_out, in the passband
    ramp = i.astype(float)
    out = Decimator(factor, 2, n_sampled=1).process(np.column_stack((tone, ramp)))
    centres = np.arange(out.shape[0]) * factor + factor - 1
    assert np.array_equal(out[:, 1], ramp[centres])
    settled = centres > 300                                # after the start-up extension
    assert np.max(np.abs(out[settled, 0] - tone[centres[settled]])) < 2e-3


@pytest.mark.parametrize('factor', FACTORS)
def test_tone_above_output_nyquist_is_removed(factor):
    """A tone at 0.7 f_out, which would alias to 0.3 f_out, is at least 79 dB down."""
    n = 40_000
    tone = np.sin(2.0 * np.pi * 0.7 / factor * np.arange(n))
    out = Decimator(factor, 1).process(tone[:, None])[200:, 0]
    assert np.max(np.abs(out)) < 10.0 ** (-79.0 / 20.0) * 1.5


@pytest.mark.parametrize('factor', FACTORS)
def test_output_count_follows_input(factor):
    """After n inputs exactly the outputs whose filter window is complete are returned."""
    d = Decimator(factor, 1)
    total = 0
    for n_in in (1, 37, 500, 1234):
        total += d.process(np.zeros((n_in, 1))).shape[0]
        expected = max(0, (d.n_in - 1 - d.delay_samples - (factor - 1)) // factor + 1)
        assert total == expected == d.n_out


def test_constant_signal_passes_unchanged_from_the_start():
    """A constant input comes out constant, first sample included (edge extension)."""
    out = Decimator(5, 3).process(np.full((1000, 3), 2.5))
    assert np.allclose(out, 2.5, rtol=1e-12)


def test_factor_one_is_identity():
    """Decimation by 1 returns the input unchanged and holds nothing back."""
    signal = np.random.default_rng(1).standard_normal((100, 3))
    d = Decimator(1, 3)
    assert np.array_equal(np.concatenate([d.process(signal[:7]), d.process(signal[7:])]),
                          signal)


def test_reset_starts_a_new_signal():
    """After reset the decimator behaves as a fresh one."""
    signal = np.random.default_rng(2).standard_normal((5000, 2))
    d = Decimator(10, 2)
    d.process(signal[::-1])
    d.reset()
    assert np.array_equal(d.process(signal), Decimator(10, 2).process(signal))


@pytest.mark.parametrize('kwargs, match', [
    ({'factor': 0, 'n_channels': 1}, 'factor = 0'),
    ({'factor': 2.5, 'n_channels': 1}, 'factor = 2.5'),
    ({'factor': 2, 'n_channels': 2, 'n_sampled': 3}, 'n_sampled = 3'),
    ({'factor': 2, 'n_channels': 1, 'taps': np.ones(4)}, 'odd length'),
])
def test_bad_arguments_are_refused(kwargs, match):
    """Bad construction arguments raise ValueError naming the value."""
    with pytest.raises(ValueError, match=match):
        Decimator(**kwargs)


def test_block_of_wrong_width_is_refused():
    """A block with the wrong number of columns raises ValueError."""
    with pytest.raises(ValueError, match=r'must be \(n, 3\)'):
        Decimator(5, 3).process(np.zeros((10, 2)))
