"""One-sided amplitude spectra with a stated window and frequency resolution."""

from dataclasses import dataclass

import numpy as np
from scipy.signal import get_window


@dataclass(frozen=True)
class Spectrum:
    """
    A one-sided amplitude spectrum.

    Attributes
    ----------
    frequency_hz : (m,) bin frequencies in Hz, from 0 to the Nyquist frequency.
    amplitude : (m,) amplitude in the unit of the signal (a sine of amplitude A gives a peak
        of about A at its bin, the window's coherent gain removed).
    resolution_hz : the bin spacing fs / n in Hz.
    window : the window name (scipy.signal.get_window).
    n_samples : samples used.

    """

    frequency_hz: np.ndarray
    amplitude: np.ndarray
    resolution_hz: float
    window: str
    n_samples: int

    def peak_frequency_hz(self, f_min_hz: float = 0.0, f_max_hz: float = np.inf) -> float:
        """Return the frequency of the largest bin within [f_min_hz, f_max_hz]."""
        mask = (self.frequency_hz >= f_min_hz) & (self.frequency_hz <= f_max_hz)
        if not mask.any():
            raise ValueError(f'no bin in [{f_min_hz}, {f_max_hz}] Hz (resolution '
                             f'{self.resolution_hz} Hz, Nyquist {self.frequency_hz[-1]} Hz)')
        idx = np.flatnonzero(mask)
        return float(self.frequency_hz[idx[np.argmax(self.amplitude[idx])]])


def amplitude_spectrum(signal: np.ndarray, dt_s: float, window: str = 'hann',
                       detrend_mean: bool = True) -> Spectrum:
    """
    Return the one-sided amplitude spectrum of a uniformly sampled signal.

    The mean is removed first (detrend_mean), the window applied, and the amplitude scaled by
    2 / sum(window) so that a sine reads its amplitude. The resolution is fs / n.
    """
    x = np.asarray(signal, dtype=float)
    if x.ndim != 1 or x.size < 4:
        raise ValueError(f'signal must be 1-D with >= 4 samples, got shape {x.shape}')
    if not dt_s > 0.0:
        raise ValueError(f'dt_s = {dt_s!r} must be > 0')
    if not np.all(np.isfinite(x)):
        raise ValueError('signal contains non-finite values')
    if detrend_mean:
        x = x - x.mean()
    w = get_window(window, x.size, fftbins=True)
    amp = np.abs(np.fft.rfft(x * w)) * 2.0 / w.sum()
    amp[0] *= 0.5
    if x.size % 2 == 0:
        amp[-1] *= 0.5
    freq = np.fft.rfftfreq(x.size, dt_s)
    return Spectrum(frequency_hz=freq, amplitude=amp, resolution_hz=1.0 / (x.size * dt_s),
                    window=window, n_samples=int(x.size))


def broadband_fraction(spec: Spectrum, line_frequencies_hz, half_width_bins: int = 3,
                       f_max_hz: float = None) -> float:
    """
    Return the share of spectral power outside narrow bands around the given lines.

    A periodic response puts its power in the lines (VC and harmonics); a chaotic one
    spreads it between them. Bands are +-half_width_bins around each line, up to f_max_hz.
    """
    f = spec.frequency_hz
    power = spec.amplitude ** 2
    keep = f > 0.0
    if f_max_hz is not None:
        keep &= f <= f_max_hz
    in_line = np.zeros_like(keep)
    tol = (half_width_bins + 0.5) * spec.resolution_hz
    for fl in np.atleast_1d(line_frequencies_hz):
        in_line |= np.abs(f - fl) <= tol
    total = power[keep].sum()
    if total <= 0.0:
        return 0.0
    return float(power[keep & ~in_line].sum() / total)
