"""
Streaming anti-aliasing decimation: a Kaiser-windowed sinc FIR with state across blocks.

A `Decimator` takes blocks of samples at the input rate (shape (n, C)) and returns the
low-pass filtered signal at 1/factor of that rate. Output k (0-based) is the filtered value
centred on input sample k * factor + factor - 1, the same samples `advance(decimate=factor)`
returns: with input sample i at time (i + 1) dt, output k lies at (k + 1) factor dt. The
filter is linear phase and centred, so the output has no delay relative to those times; it
holds back the last half filter length of input until the samples it needs have arrived.

Every output is computed by the same loop over the same input values whatever the block
boundaries are, so feeding a signal in arbitrary chunks gives bit-for-bit the output of one
call on the whole signal. Before the first sample the signal is extended with the value of
the first sample (no start-up step from zero).
"""

import math
from typing import Optional

from numba import njit
import numpy as np

# Default design, relative to the OUTPUT rate: -6 dB point at 0.4 f_out, transition band
# 0.3 f_out .. 0.5 f_out, so nothing above the output Nyquist frequency folds back, and an
# 80 dB stopband (Kaiser's formula sets the window shape and length).
CUTOFF_RATIO = 0.4
TRANSITION_RATIO = 0.2
STOPBAND_ATTENUATION_DB = 80.0
STOPBAND_GRID_POINTS = 2048   # where the designed stopband is checked


def kaiser_beta(attenuation_db: float) -> float:
    """Return Kaiser's window shape parameter for a stopband attenuation in dB."""
    if attenuation_db > 50.0:
        return 0.1102 * (attenuation_db - 8.7)
    if attenuation_db >= 21.0:
        return 0.5842 * (attenuation_db - 21.0) ** 0.4 + 0.07886 * (attenuation_db - 21.0)
    return 0.0


def design_lowpass(factor: int, cutoff_ratio: float = CUTOFF_RATIO,
                   transition_ratio: float = TRANSITION_RATIO,
                   attenuation_db: float = STOPBAND_ATTENUATION_DB) -> np.ndarray:
    """
    Design the anti-aliasing low-pass for decimation by `factor` (windowed sinc, Kaiser).

    `cutoff_ratio` (-6 dB point) and `transition_ratio` (width of the transition band) are
    fractions of the output rate. Returns an odd number of symmetric taps with unit DC gain.
    """
    if not isinstance(factor, (int, np.integer)) or factor < 1:
        raise ValueError(f'factor = {factor!r} is invalid: must be an integer >= 1')
    if not 0.0 < cutoff_ratio < 0.5:
        raise ValueError(f'cutoff_ratio = {cutoff_ratio!r} is invalid: must be in (0, 0.5)')
    if not 0.0 < transition_ratio <= 2.0 * min(cutoff_ratio, 0.5 - cutoff_ratio) + 1e-12:
        raise ValueError(f'transition_ratio = {transition_ratio!r} is invalid: must be in '
                         f'(0, {2.0 * min(cutoff_ratio, 0.5 - cutoff_ratio)}]')
    if factor == 1:
        return np.ones(1)
    fc = cutoff_ratio / factor                        # cycles per input sample
    width = transition_ratio / factor                 # cycles per input sample
    # Kaiser's length estimate, then grown until the measured stopband meets the target
    # (the estimate falls short by a dB or two for wide transition bands).
    n_taps = int(math.ceil((attenuation_db - 7.95) / (2.285 * 2.0 * math.pi * width))) + 1
    n_taps += 1 - n_taps % 2                          # odd: a centre tap, integer delay
    stopband = np.linspace(fc + width / 2.0, 0.5, STOPBAND_GRID_POINTS)
    while True:
        taps = _windowed_sinc(n_taps, fc, kaiser_beta(attenuation_db))
        if _peak_gain_db(taps, stopband) <= -attenuation_db:
            return taps
        n_taps += 2


def _windowed_sinc(n_taps: int, fc: float, beta: float) -> np.ndarray:
    """Return a Kaiser-windowed sinc low-pass of cutoff `fc` (cycles/sample), unit DC gain."""
    k = np.arange(n_taps) - (n_taps - 1) / 2.0
    taps = 2.0 * fc * np.sinc(2.0 * fc * k) * np.kaiser(n_taps, beta)
    return taps / taps.sum()


def _peak_gain_db(taps: np.ndarray, freqs: np.ndarray) -> float:
    """Return the largest magnitude response (dB) of `taps` over `freqs` (cycles/sample)."""
    k = np.arange(taps.shape[0]) - (taps.shape[0] - 1) / 2.0
    response = np.cos(2.0 * np.pi * np.outer(freqs, k)) @ taps    # symmetric: real
    return float(20.0 * np.log10(np.max(np.abs(response))))


@njit(cache=True, nogil=True)
def _fir_decimate(buf, taps, first_centre, factor, n_out, n_filtered):
    """
    Filter and decimate `buf` (n, C) at centres first_centre + k factor, k < n_out.

    Columns below `n_filtered` are filtered with `taps` (odd length, centred); the others
    are sampled at the centre (for wrapped angles, which a filter would smear at the wrap).
    Polyphase form: each column is split into its `factor` phases, so that tap i meets a
    contiguous run of inputs across all outputs; each output sums its taps in index order.
    """
    n_taps = taps.shape[0]
    half = (n_taps - 1) // 2
    n_rows = buf.shape[0]
    n_ch = buf.shape[1]
    out = np.empty((n_out, n_ch))
    if n_out == 0:
        return out
    n_phase = (n_rows + factor - 1) // factor
    phases = np.zeros((factor, n_phase))
    acc = np.empty(n_out)
    for c in range(n_filtered):
        for q in range(n_phase):
            for p in range(factor):
                r = q * factor + p
                if r < n_rows:
                    phases[p, q] = buf[r, c]
        acc[:] = 0.0
        for i in range(n_taps):
            h = taps[i]
            r0 = first_centre + half - i
            q0 = r0 // factor
            seg = phases[r0 % factor, q0:q0 + n_out]
            for k in range(n_out):
                acc[k] += h * seg[k]
        for k in range(n_out):
            out[k, c] = acc[k]
    for c in range(n_filtered, n_ch):
        for k in range(n_out):
            out[k, c] = buf[first_centre + k * factor, c]
    return out


class Decimator:
    """Streaming low-pass and decimate of C channels, state carried across blocks."""

    def __init__(self, factor: int, n_channels: int, n_sampled: int = 0,
                 taps: Optional[np.ndarray] = None):
        """
        Set up decimation by `factor` of `n_channels` columns.

        The last `n_sampled` columns are picked at the output instants without filtering.
        `taps` defaults to `design_lowpass(factor)`; it must have odd length.
        """
        if not isinstance(factor, (int, np.integer)) or factor < 1:
            raise ValueError(f'factor = {factor!r} is invalid: must be an integer >= 1')
        if not 0 <= n_sampled <= n_channels or n_channels < 1:
            raise ValueError(f'n_sampled = {n_sampled!r} is invalid: must be in '
                             f'[0, n_channels = {n_channels}]')
        self.factor = int(factor)
        self.n_channels = int(n_channels)
        self.n_filtered = self.n_channels - int(n_sampled)
        self.taps = np.ascontiguousarray(
            design_lowpass(self.factor) if taps is None else taps, dtype=np.float64)
        if self.taps.ndim != 1 or self.taps.shape[0] % 2 == 0:
            raise ValueError(f'taps of shape {self.taps.shape} are invalid: must be 1-D, '
                             'odd length')
        self.half = (self.taps.shape[0] - 1) // 2
        self.reset()

    def reset(self) -> None:
        """Forget the history: the next sample starts a new signal."""
        self._buf = None           # samples from global input index self._buf_start on
        self._buf_start = -self.half
        self._next_centre = self.factor - 1
        self.n_in = 0
        self.n_out = 0

    @property
    def delay_samples(self) -> int:
        """Input samples held back until the filter has seen all it needs (half the taps)."""
        return self.half

    def process(self, block: np.ndarray) -> np.ndarray:
        """Feed a block (n, C) of input samples; return the outputs now complete (m, C)."""
        block = np.asarray(block, dtype=np.float64)
        if block.ndim == 1 and self.n_channels == 1:
            block = block[:, None]
        if block.ndim != 2 or block.shape[1] != self.n_channels:
            raise ValueError(f'block of shape {block.shape} is invalid: must be '
                             f'(n, {self.n_channels})')
        if block.shape[0] == 0:
            return np.empty((0, self.n_channels))
        if self._buf is None:
            pad = np.repeat(block[:1], self.half, axis=0)
            self._buf = pad
        buf = np.concatenate((self._buf, block))
        self.n_in += block.shape[0]
        last_centre = self.n_in - 1 - self.half        # newest centre fully covered
        if last_centre < self._next_centre:
            n_out = 0
        else:
            n_out = (last_centre - self._next_centre) // self.factor + 1
        first = self._next_centre - self._buf_start    # index of the first centre in buf
        out = _fir_decimate(buf, self.taps, first, self.factor, n_out, self.n_filtered)
        self._next_centre += n_out * self.factor
        self.n_out += n_out
        keep_from = self._next_centre - self.half - self._buf_start
        self._buf = buf[keep_from:].copy()
        self._buf_start += keep_from
        return out
