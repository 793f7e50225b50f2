"""Classification of a steady-state response: period-n, quasi-periodic or chaotic."""

from dataclasses import dataclass

import numpy as np

from rotor_bearing_sim.analysis.periodicity import (correlation_dimension, detect_period,
                                                    PERIOD_TOLERANCE_REL)
from rotor_bearing_sim.analysis.zero_one import zero_one_test

# |lambda| * T_strobe below this counts as zero (neutral, quasi-periodic); above it as
# positive (chaotic). T_strobe is the section period, so the threshold is a 1 % mean growth
# of a perturbation per forcing period.
LYAPUNOV_ZERO_PER_PERIOD = 0.01
# The 0-1 test K above this counts as chaotic when no Lyapunov exponent is at hand.
ZERO_ONE_CHAOS_K = 0.5

LABELS = ('period-n', 'quasi-periodic', 'chaotic', 'periodic-long')


@dataclass(frozen=True)
class Classification:
    """
    Label of a response with its evidence.

    Attributes
    ----------
    label : 'period-<n>', 'quasi-periodic', 'chaotic' or 'periodic-long' (stable, since the
        Lyapunov exponent is negative, but not repeating within max_period strobes at the
        stated tolerance: a long period or a transient that is not over).
    period : n of a period-n response, 0 otherwise.
    lyapunov_per_s : largest Lyapunov exponent in 1/s, nan if not computed.
    lyapunov_per_period : lyapunov_per_s * strobe period (dimensionless).
    k01 : 0-1 test K on the strobed y, nan if too few points.
    k01_reliable : whether the 0-1 test had enough samples.
    correlation_dimension : rough dimension of the section point set, nan if periodic.
    period_residual : scaled residual of the best repetition.
    evidence : one line saying why.

    """

    label: str
    period: int
    lyapunov_per_s: float
    lyapunov_per_period: float
    k01: float
    k01_reliable: bool
    correlation_dimension: float
    period_residual: float
    evidence: str


def classify_response(section_points: np.ndarray, scales: np.ndarray, strobe_period_s: float,
                      lyapunov_per_s: float = float('nan'),
                      tolerance_rel: float = PERIOD_TOLERANCE_REL,
                      max_period: int = 16, strobes_per_period: int = 1) -> Classification:
    """
    Classify a steady-state response from its Poincare section and Lyapunov exponent.

    section_points is (n, d) with d >= 3 where column 2 is y (the (x, x', y, y') layout);
    scales are the peak-to-peak of each coordinate over the record. Rules, in order:
    a repetition within tolerance_rel * scale after n <= max_period strobes gives 'period-n';
    otherwise the Lyapunov exponent decides (> +LYAPUNOV_ZERO_PER_PERIOD per strobe period:
    'chaotic'; < -LYAPUNOV_ZERO_PER_PERIOD: 'periodic-long'; else 'quasi-periodic'); without
    a Lyapunov exponent the 0-1 test decides (K > ZERO_ONE_CHAOS_K: 'chaotic').
    strobes_per_period is how many strobes make one period of the whole forcing (e.g. 11 VC
    periods with an inner-race waviness, see poincare.strobes_per_forcing_period): n is then
    counted in forcing periods, up to max_period of them. 0 means the forcing is not periodic
    (incommensurate frequencies): no period-n exists and a stable response is labelled
    quasi-periodic, as it follows the two-frequency forcing.
    """
    pts = np.asarray(section_points, dtype=float)
    q = int(strobes_per_period)
    if q > 0:
        pr = detect_period(pts, scales, tolerance_rel=tolerance_rel,
                           max_period=max_period * q)
        if pr.period % q:
            pr = type(pr)(0, pr.residual, pr.best_n, pr.tolerance_rel, pr.n_points)
    else:
        pr = detect_period(pts, scales, tolerance_rel=tolerance_rel, max_period=0)
    n_forcing = pr.period // q if q > 0 else 0
    lam = float(lyapunov_per_s)
    lam_t = lam * float(strobe_period_s)
    y_col = 2 if pts.shape[1] > 2 else 0
    if pts.shape[0] >= 20:
        zo = zero_one_test(pts[:, y_col])
        k01, k_ok = zo.k, zo.reliable
    else:
        k01, k_ok = float('nan'), False
    cdim = float('nan') if pr.period else correlation_dimension(pts, scales)
    k_txt = f'K={k01:.2f}' + ('' if k_ok else ' (few points)')
    lam_txt = ('no Lyapunov' if not np.isfinite(lam)
               else f'lambda={lam:.3g}/s ({lam_t:+.3f}/strobe)')
    forcing_txt = '' if q == 1 else (
        f'; forcing period = {q} strobes' if q else '; forcing not periodic')
    if pr.period:
        label = f'period-{n_forcing}'
        why = (f'section repeats after {pr.period} strobe(s) within '
               f'{tolerance_rel:g} of pp (residual {pr.residual:.1e}){forcing_txt}; '
               f'{lam_txt}; {k_txt}')
        if np.isfinite(lam) and lam_t > LYAPUNOV_ZERO_PER_PERIOD:
            why += '; CONFLICT: positive Lyapunov exponent'
    elif np.isfinite(lam):
        if lam_t > LYAPUNOV_ZERO_PER_PERIOD:
            label = 'chaotic'
        elif lam_t < -LYAPUNOV_ZERO_PER_PERIOD:
            label = 'periodic-long' if q else 'quasi-periodic'
        else:
            label = 'quasi-periodic'
        why = (f'no repetition up to {max_period} forcing periods (best n={pr.best_n} strobes, '
               f'residual {pr.residual:.1e}){forcing_txt}; {lam_txt}; {k_txt}; '
               f'D2~{cdim:.2f}')
    elif np.isfinite(k01):
        label = 'chaotic' if k01 > ZERO_ONE_CHAOS_K else 'quasi-periodic'
        why = (f'no repetition up to {max_period} strobes; 0-1 test {k_txt} decides '
               f'(threshold {ZERO_ONE_CHAOS_K}); D2~{cdim:.2f}')
    else:
        label = 'quasi-periodic'
        why = f'no repetition up to {max_period} strobes; too few points for other tests'
    return Classification(label=label, period=n_forcing, lyapunov_per_s=lam,
                          lyapunov_per_period=lam_t, k01=k01, k01_reliable=k_ok,
                          correlation_dimension=cdim, period_residual=pr.residual,
                          evidence=why)
