"""The 0-1 test for chaos (Gottwald and Melbourne), correlation method."""

from dataclasses import dataclass

import numpy as np

# Samples below which the test is reported as unreliable (Gottwald and Melbourne 2009 use
# thousands; a few hundred strobed samples still separate clear cases).
MIN_RELIABLE_SAMPLES = 500
# c is drawn from (pi/5, 4 pi/5) to keep away from resonances at 0 and pi.
C_LOW, C_HIGH = np.pi / 5.0, 4.0 * np.pi / 5.0
N_C = 100
SEED = 20050101


@dataclass(frozen=True)
class ZeroOneResult:
    """
    Result of the 0-1 test: K near 0 for regular, near 1 for chaotic dynamics.

    Attributes
    ----------
    k : the median of K_c over the sampled c.
    k_values : (n_c,) K_c for each c.
    n_samples : length of the series.
    reliable : n_samples >= MIN_RELIABLE_SAMPLES and the series is not constant.

    """

    k: float
    k_values: np.ndarray
    n_samples: int
    reliable: bool


def zero_one_test(phi: np.ndarray, n_c: int = N_C, seed: int = SEED,
                  n_cut_fraction: float = 0.1) -> ZeroOneResult:
    """
    Run the 0-1 test (correlation method) on a series of strobed samples phi.

    For each c: p_c(n) = sum_j phi_j cos(j c), q_c(n) = sum_j phi_j sin(j c); the mean square
    displacement M_c(n) for n <= n_cut = n_cut_fraction * N is correlated with n; K is the
    median over c. The mean of phi is removed first, which removes the oscillatory term
    (E phi)^2 (1 - cos n c) / (1 - cos c) of M_c. A constant series (a period-1 section)
    returns K = 0.
    """
    x = np.asarray(phi, dtype=float).ravel()
    n = x.size
    if n < 20:
        raise ValueError(f'the 0-1 test needs >= 20 samples, got {n}')
    if not np.all(np.isfinite(x)):
        raise ValueError('series contains non-finite values')
    spread = np.ptp(x)
    if spread <= 1e-12 * max(1.0, np.max(np.abs(x))):
        return ZeroOneResult(0.0, np.zeros(n_c), n, False)
    x = (x - x.mean()) / spread
    n_cut = max(2, int(n * n_cut_fraction))
    rng = np.random.default_rng(seed)
    cs = rng.uniform(C_LOW, C_HIGH, n_c)
    j = np.arange(1, n + 1)
    lags = np.arange(1, n_cut + 1)
    k_values = np.empty(n_c)
    for ic, c in enumerate(cs):
        p = np.cumsum(x * np.cos(j * c))
        q = np.cumsum(x * np.sin(j * c))
        m = np.empty(n_cut)
        for il, lag in enumerate(lags):
            dp = p[lag:] - p[:-lag]
            dq = q[lag:] - q[:-lag]
            m[il] = np.mean(dp * dp + dq * dq)
        if np.std(m) == 0.0:
            k_values[ic] = 0.0
        else:
            k_values[ic] = np.corrcoef(lags, m)[0, 1]
    return ZeroOneResult(float(np.median(k_values)), k_values, n, n >= MIN_RELIABLE_SAMPLES)
