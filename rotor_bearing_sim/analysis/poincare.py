"""Poincare sections by interpolation at exact section times."""

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

# Two forcing frequencies whose ratio is p / q with q up to this are taken as commensurate.
MAX_STROBES_PER_FORCING_PERIOD = 32


@dataclass(frozen=True)
class PoincareSection:
    """
    Section points of a run, one row per section time.

    Attributes
    ----------
    t_s : (n,) section times in s.
    x_m, vx_m_per_s, y_m, vy_m_per_s : (n,) the state at those times.
    period_s : the strobe period in s.
    period_kind : 'vc', 'shaft' or 'user'.

    """

    t_s: np.ndarray
    x_m: np.ndarray
    vx_m_per_s: np.ndarray
    y_m: np.ndarray
    vy_m_per_s: np.ndarray
    period_s: float
    period_kind: str

    @property
    def points(self) -> np.ndarray:
        """Return the section points as an (n, 4) array (x, x', y, y')."""
        return np.column_stack([self.x_m, self.vx_m_per_s, self.y_m, self.vy_m_per_s])

    def __len__(self) -> int:
        """Return the number of section points."""
        return int(self.t_s.size)


def section_times(t_start_s: float, t_end_s: float, period_s: float,
                  phase_time_s: float = 0.0) -> np.ndarray:
    """Return the times phase_time_s + k * period_s that lie in [t_start_s, t_end_s]."""
    if not period_s > 0.0 or not np.isfinite(period_s):
        raise ValueError(f'period_s = {period_s!r} must be a finite value > 0')
    k0 = int(np.ceil((t_start_s - phase_time_s) / period_s - 1e-9))
    k1 = int(np.floor((t_end_s - phase_time_s) / period_s + 1e-9))
    if k1 < k0:
        return np.empty(0)
    times = phase_time_s + period_s * np.arange(k0, k1 + 1)
    return times[(times >= t_start_s - 1e-12 * period_s) & (times <= t_end_s + 1e-12 * period_s)]


def hermite_interpolate(t: np.ndarray, f: np.ndarray, dfdt: np.ndarray,
                        t_query: np.ndarray) -> np.ndarray:
    """
    Interpolate f at t_query with the cubic Hermite spline through (f, df/dt).

    The samples t must be increasing; t_query must lie within [t[0], t[-1]]. The error is
    O(h^4) for a smooth signal with sample spacing h.
    """
    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    dfdt = np.asarray(dfdt, dtype=float)
    t_query = np.asarray(t_query, dtype=float)
    if t.ndim != 1 or t.size < 2 or f.shape != t.shape or dfdt.shape != t.shape:
        raise ValueError(f't, f, dfdt must be 1-D of equal length >= 2, got {t.shape}, '
                         f'{f.shape}, {dfdt.shape}')
    if t_query.size and (t_query.min() < t[0] - 1e-12 or t_query.max() > t[-1] + 1e-12):
        raise ValueError(f'query times [{t_query.min()}, {t_query.max()}] leave the sampled '
                         f'range [{t[0]}, {t[-1]}]')
    i = np.clip(np.searchsorted(t, t_query, side='right') - 1, 0, t.size - 2)
    h = t[i + 1] - t[i]
    s = (t_query - t[i]) / h
    h00 = (1.0 + 2.0 * s) * (1.0 - s) ** 2
    h10 = s * (1.0 - s) ** 2
    h01 = s * s * (3.0 - 2.0 * s)
    h11 = s * s * (s - 1.0)
    return h00 * f[i] + h10 * h * dfdt[i] + h01 * f[i + 1] + h11 * h * dfdt[i + 1]


def poincare_section(t: np.ndarray, x: np.ndarray, vx: np.ndarray, y: np.ndarray,
                     vy: np.ndarray, ax: np.ndarray, ay: np.ndarray, period_s: float,
                     period_kind: str = 'user', phase_time_s: float = 0.0) -> PoincareSection:
    """
    Strobe a run once per period_s, interpolating each state at the exact section time.

    Positions are interpolated with (x, x') and velocities with (x', x'') as cubic Hermite
    splines, so the section does not depend on where the samples happen to fall.
    """
    t = np.asarray(t, dtype=float)
    times = section_times(float(t[0]), float(t[-1]), period_s, phase_time_s)
    return PoincareSection(
        t_s=times,
        x_m=hermite_interpolate(t, x, vx, times),
        vx_m_per_s=hermite_interpolate(t, vx, ax, times),
        y_m=hermite_interpolate(t, y, vy, times),
        vy_m_per_s=hermite_interpolate(t, vy, ay, times),
        period_s=float(period_s), period_kind=period_kind)


def forcing_period_s(speed_rpm: float, params, kind: str = 'auto',
                     user_period_s: float = None) -> tuple:
    """
    Return (period_s, kind) of the strobe for a run at speed_rpm.

    kind 'auto' takes the shaft period when the rotor is unbalanced (unbalance_force_n > 0)
    and the varying-compliance (VC) period otherwise; 'vc', 'shaft' force one of them and
    'user' takes user_period_s.
    """
    from rotor_bearing_sim.core import geometry

    if kind == 'user' or user_period_s is not None:
        if user_period_s is None or not user_period_s > 0.0:
            raise ValueError(f'user_period_s = {user_period_s!r} must be > 0')
        return float(user_period_s), 'user'
    if kind == 'auto':
        kind = 'shaft' if float(getattr(params, 'unbalance_force_n', 0.0)) > 0.0 else 'vc'
    if kind == 'vc':
        return 1.0 / float(geometry.vc_frequency_hz(speed_rpm, params)), 'vc'
    if kind == 'shaft':
        return 1.0 / float(geometry.shaft_frequency_hz(speed_rpm)), 'shaft'
    raise ValueError(f"period kind {kind!r} must be 'auto', 'vc', 'shaft' or 'user'")


def strobes_per_forcing_period(speed_rpm: float, params, kind: str) -> int:
    """
    Return how many strobes make one period of the whole forcing (0: not periodic).

    The roller set repeats every VC period. An inner-race waviness of N_w lobes adds the
    frequency N_w (f_shaft - f_cage) and an unbalance the shaft frequency; the forcing is then
    periodic only if the frequency ratio is a fraction p / q (q <= 32), and one period is
    q strobes of the smaller period. 1 when the strobe period is the forcing period.
    """
    from rotor_bearing_sim.core import geometry

    if kind == 'user' or speed_rpm <= 0.0:
        return 1
    f_s = geometry.shaft_frequency_hz(speed_rpm)
    f_c = geometry.cage_frequency_hz(speed_rpm, params)
    f_strobe = geometry.vc_frequency_hz(speed_rpm, params) if kind == 'vc' else f_s
    others = []
    if params.unbalance_force_n > 0.0 and kind == 'vc':
        others.append(f_s)
    if kind == 'shaft':
        others.append(geometry.vc_frequency_hz(speed_rpm, params))
    if (params.wavy_race == 'inner' and params.waviness_amplitude_m > 0.0
            and params.waviness_lobes > 0):
        others.append(params.waviness_lobes * (f_s - f_c))
    q = 1
    for f in others:
        ratio = f / f_strobe
        frac = Fraction(ratio).limit_denominator(MAX_STROBES_PER_FORCING_PERIOD)
        if abs(float(frac) - ratio) > 1e-9 * max(1.0, ratio):
            return 0
        q = q * frac.denominator // np.gcd(q, frac.denominator)
    return int(q) if q <= MAX_STROBES_PER_FORCING_PERIOD else 0
