"""Period-n detection on Poincare sections and quasi-periodic versus chaotic evidence."""

from dataclasses import dataclass

import numpy as np
from scipy.spatial.distance import pdist

# A section repeats with period n when every point is within this fraction of the signal's
# peak-to-peak amplitude (per coordinate) of the point n strobes later.
PERIOD_TOLERANCE_REL = 1e-3
# Largest period looked for; longer repetitions count as aperiodic.
MAX_PERIOD = 16
# The repetition must be seen over at least this many periods.
MIN_REPEATS = 3


@dataclass(frozen=True)
class PeriodResult:
    """
    Outcome of the period-n test.

    Attributes
    ----------
    period : the smallest n <= max_period that repeats within tolerance, or 0 if none.
    residual : the scaled residual of that n (or the smallest residual found when none).
    best_n : the n with the smallest residual.
    tolerance_rel : the tolerance used, as a fraction of each coordinate's scale.
    n_points : section points used.

    """

    period: int
    residual: float
    best_n: int
    tolerance_rel: float
    n_points: int


def scaled_points(points: np.ndarray, scales: np.ndarray = None) -> np.ndarray:
    """Divide each column of points by its scale (default: the column's peak-to-peak)."""
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[:, None]
    if scales is None:
        scales = np.ptp(p, axis=0) if p.shape[0] else np.ones(p.shape[1])
    s = np.array(scales, dtype=float).reshape(-1)
    if s.size != p.shape[1]:
        raise ValueError(f'{s.size} scales given for {p.shape[1]} coordinates')
    s[~(s > 0.0)] = 1.0
    return p / s


def detect_period(points: np.ndarray, scales: np.ndarray = None,
                  tolerance_rel: float = PERIOD_TOLERANCE_REL, max_period: int = MAX_PERIOD,
                  min_repeats: int = MIN_REPEATS) -> PeriodResult:
    """
    Find the smallest n with |p[k + n] - p[k]| <= tolerance_rel * scale for all k.

    points is (n_points, d), e.g. the section (x, x', y, y'); scales is (d,), normally the
    peak-to-peak of each signal over the whole record (not of the section points, which
    collapse to one point for a period-1 response). Only n with at least min_repeats
    repetitions in the data are tried.
    """
    if not tolerance_rel > 0.0:
        raise ValueError(f'tolerance_rel = {tolerance_rel!r} must be > 0')
    p = scaled_points(points, scales)
    n_pts = p.shape[0]
    best_n, best_res = 0, np.inf
    for n in range(1, max_period + 1):
        if n_pts < n * (min_repeats + 1):
            break
        res = float(np.max(np.abs(p[n:] - p[:-n])))
        if res < best_res:
            best_n, best_res = n, res
        if res <= tolerance_rel:
            return PeriodResult(n, res, n, tolerance_rel, n_pts)
    return PeriodResult(0, best_res, best_n, tolerance_rel, n_pts)


def correlation_dimension(points: np.ndarray, scales: np.ndarray = None,
                          max_points: int = 1500) -> float:
    """
    Estimate the correlation dimension of a point set (Grassberger-Procaccia slope).

    A section of a quasi-periodic response lies on closed curves (dimension about 1), a
    periodic one on isolated points (about 0) and a strange attractor's section on a fractal
    set (often between 1 and 2). With a few hundred points this is rough evidence only. The
    slope of log C(r) against log r is fitted between the 5th and 40th percentile distances.
    Returns nan when there are fewer than 20 distinct points.
    """
    p = scaled_points(points, scales)
    if p.shape[0] > max_points:
        p = p[np.linspace(0, p.shape[0] - 1, max_points).astype(int)]
    if p.shape[0] < 20:
        return float('nan')
    d = pdist(p)
    d = d[d > 0.0]
    if d.size < 50:
        return float('nan')
    r_lo, r_hi = np.percentile(d, [5.0, 40.0])
    if not r_hi > r_lo > 0.0:
        return float('nan')
    radii = np.geomspace(r_lo, r_hi, 12)
    d_sorted = np.sort(d)
    c = np.searchsorted(d_sorted, radii) / d_sorted.size
    slope = np.polyfit(np.log(radii), np.log(c), 1)[0]
    return float(slope)
