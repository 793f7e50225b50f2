"""
Forced Duffing oscillator: a textbook reference system for the chaos tools.

x'' + delta x' - x + x^3 = gamma cos(omega t) (double well, Guckenheimer and Holmes). With
delta = 0.3 and omega = 1.2, gamma = 0.20 gives a period-1 orbit and gamma = 0.50 chaos.
"""

from numba import njit
import numpy as np


@njit(cache=True)
def _duffing_rhs(t, x, v, delta, gamma, omega):
    """Return (x', v') of the forced Duffing oscillator."""
    return v, -delta * v + x - x * x * x + gamma * np.cos(omega * t)


@njit(cache=True)
def _duffing_rk4(state, n_steps, dt, delta, gamma, omega, out):
    """Advance state = [t, x, v] by n_steps RK4 steps in place; out is (n_steps, 3)."""
    t, x, v = state[0], state[1], state[2]
    for i in range(n_steps):
        k1x, k1v = _duffing_rhs(t, x, v, delta, gamma, omega)
        k2x, k2v = _duffing_rhs(t + 0.5 * dt, x + 0.5 * dt * k1x, v + 0.5 * dt * k1v,
                                delta, gamma, omega)
        k3x, k3v = _duffing_rhs(t + 0.5 * dt, x + 0.5 * dt * k2x, v + 0.5 * dt * k2v,
                                delta, gamma, omega)
        k4x, k4v = _duffing_rhs(t + dt, x + dt * k3x, v + dt * k3v, delta, gamma, omega)
        x += dt * (k1x + 2.0 * k2x + 2.0 * k3x + k4x) / 6.0
        v += dt * (k1v + 2.0 * k2v + 2.0 * k3v + k4v) / 6.0
        t = state[0] + (i + 1) * dt
        out[i, 0] = t
        out[i, 1] = x
        out[i, 2] = v
    state[0], state[1], state[2] = t, x, v


class DuffingStepper:
    """
    Fixed-step RK4 integration of the Duffing oscillator, with the Stepper interface.

    The state is [t, x, v]; advance(n) returns an (n, 3) array of (t, x, v) after each step.
    """

    def __init__(self, gamma: float, delta: float = 0.3, omega: float = 1.2,
                 steps_per_period: int = 200, x0: float = 1.0, v0: float = 0.0):
        """Set up the oscillator; the step is (2 pi / omega) / steps_per_period."""
        self.gamma, self.delta, self.omega = float(gamma), float(delta), float(omega)
        self.period_s = 2.0 * np.pi / self.omega
        self.steps_per_period = int(steps_per_period)
        self.dt_s = self.period_s / self.steps_per_period
        self._state = np.array([0.0, float(x0), float(v0)])

    @property
    def state(self) -> np.ndarray:
        """Return a copy of [t, x, v]."""
        return self._state.copy()

    def set_state(self, state: np.ndarray) -> None:
        """Restore [t, x, v]."""
        self._state = np.array(state, dtype=float).copy()

    def advance(self, n_steps: int) -> np.ndarray:
        """Advance n_steps and return the (n_steps, 3) samples (t, x, v)."""
        out = np.empty((int(n_steps), 3))
        _duffing_rk4(self._state, int(n_steps), self.dt_s, self.delta, self.gamma,
                     self.omega, out)
        return out

    def acceleration(self, t: np.ndarray, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return x'' at the given samples (for Hermite interpolation of the velocity)."""
        return -self.delta * v + x - x ** 3 + self.gamma * np.cos(self.omega * t)
