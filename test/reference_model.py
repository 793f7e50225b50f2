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
Independent numpy/scipy reference of the rotor-bearing equations.

Written from /work/shared/docs/MODEL_NOTES.md only, not from the core's code, so that the
tests comparing the two can catch a slip in either. Everything is SI. Parameters are read by
name from any object with the BearingParams fields (docs/ARCHITECTURE.md).

State vectors (first-order form for scipy):
- full model, n = 2 (Nb + 2): ``z = [x, y, rho_1..rho_Nb, vx, vy, vrho_1..vrho_Nb]``
- reduced model, n = 4: ``z = [x, y, vx, vy]``

The cage and shaft angles are ``phi_c = omega_c t`` and ``phi_s = omega_s t`` (constant speed).
"""

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve

#: Hertz line-contact coefficient of MODEL_NOTES (Eqs. 11-13), N and mm units.
HERTZ_COEFF_N_MM = 56065.703
#: Exponent of the effective length in the contact stiffness.
HERTZ_LENGTH_EXPONENT = 0.92
#: Load-deflection exponent of a line contact.
HERTZ_EXPONENT = 1.08
RPM_TO_RAD_S = 2.0 * math.pi / 60.0


def contact_stiffness_si(effective_length_m: float) -> float:
    """Return the contact stiffness K in N/m^1.08 for an effective roller length in m."""
    l_eff_mm = effective_length_m * 1000.0
    k_n_per_mm108 = HERTZ_COEFF_N_MM * l_eff_mm ** HERTZ_LENGTH_EXPONENT
    # Q = K_mm (1000 delta_m)^1.08 = (K_mm 1000^1.08) delta_m^1.08
    return k_n_per_mm108 * 1000.0 ** HERTZ_EXPONENT


def cage_speed_rad_s(shaft_rad_s: float, pitch_radius_m: float, roller_radius_m: float) -> float:
    """Return the cage speed for a stationary outer race (Eq. 8)."""
    return 0.5 * shaft_rad_s * (1.0 - roller_radius_m / pitch_radius_m)


def vc_frequency_hz(speed_rpm: float, n_rollers: int, pitch_radius_m: float,
                    roller_radius_m: float) -> float:
    """Return the varying-compliance frequency Nb * f_cage in Hz (Eq. 9)."""
    f_shaft = speed_rpm / 60.0
    f_cage = 0.5 * f_shaft * (1.0 - roller_radius_m / pitch_radius_m)
    return n_rollers * f_cage


class ReferenceModel:
    """Plain numpy right-hand sides, energies and static solutions of both models."""

    def __init__(self, params, speed_rpm: float = 0.0, load_n: float = None,
                 stiffness_scale: float = 1.0):
        """
        Build the constants from a BearingParams-like object.

        ``speed_rpm`` and ``load_n`` are held constant. ``stiffness_scale`` multiplies the
        contact stiffness: it exists only to build deliberately wrong references for the
        negative checks of the tests.
        """
        p = params
        self.nb = int(p.n_rollers)
        self.r_pitch = float(p.pitch_radius_m)
        self.r_roller = float(p.roller_radius_m)
        self.gamma0 = float(p.clearance_m)
        self.r_inner_race = self.r_pitch - self.r_roller
        self.r_outer_race = self.r_pitch + self.r_roller + self.gamma0
        self.k = contact_stiffness_si(float(p.effective_length_m)) * stiffness_scale
        self.k_series = self.k / 2.0 ** HERTZ_EXPONENT
        self.mass = float(p.inner_race_mass_kg) + float(p.rotor_mass_kg)
        self.m_roller = float(p.roller_mass_kg)
        self.c = float(p.damping_n_s_per_m)
        self.c_roller = float(p.roller_damping_n_s_per_m)
        self.g = float(p.gravity_m_per_s2)
        self.load = float(p.load_n if load_n is None else load_n)
        self.f_unbalance = float(p.unbalance_force_n)
        self.n_lobes = int(p.waviness_lobes)
        self.wav_amp = float(p.waviness_amplitude_m)
        self.wav_off = float(p.waviness_offset_m)
        self.wavy_race = str(p.wavy_race)
        if self.wavy_race not in ('outer', 'inner', 'none'):
            raise ValueError(f'wavy_race={self.wavy_race!r} is not outer, inner or none')
        self.x0 = float(p.initial_x_m)
        self.y0 = float(p.initial_y_m)
        self.offsets = 2.0 * math.pi * np.arange(self.nb) / self.nb
        self.set_speed(speed_rpm)

    # ----------------------------------------------------------------- kinematics
    def set_speed(self, speed_rpm: float, t0: float = 0.0, phi_s0: float = 0.0,
                  phi_c0: float = 0.0) -> None:
        """
        Hold the shaft speed constant from time t0, where the angles are phi_s0, phi_c0.

        Piecewise-constant speed is a sequence of such calls: phi(t) = phi0 + omega (t - t0).
        """
        self.speed_rpm = float(speed_rpm)
        self.omega_s = self.speed_rpm * RPM_TO_RAD_S
        self.omega_c = cage_speed_rad_s(self.omega_s, self.r_pitch, self.r_roller)
        self._t0, self._phi_s0, self._phi_c0 = float(t0), float(phi_s0), float(phi_c0)

    def angles(self, t: float):
        """Return (theta_j (Nb,), phi_s) at time t in rad (not wrapped)."""
        tau = t - self._t0
        return self._phi_c0 + self.omega_c * tau + self.offsets, self._phi_s0 + self.omega_s * tau

    def waviness(self, theta, phi_s):
        """Return (w_in, w_out), the race surface heights in m seen by each roller."""
        zero = np.zeros_like(theta)
        if self.wavy_race == 'outer':
            return zero, self.wav_off + self.wav_amp * np.sin(self.n_lobes * theta)
        if self.wavy_race == 'inner':
            return self.wav_off + self.wav_amp * np.sin(self.n_lobes * (theta - phi_s)), zero
        return zero, zero

    # ----------------------------------------------------------------- full model
    def full_contacts(self, t: float, x: float, y: float, rho):
        """Return (delta_in, delta_out, n_x, n_y, theta) of the full model at one instant."""
        theta, phi_s = self.angles(t)
        cth, sth = np.cos(theta), np.sin(theta)
        w_in, w_out = self.waviness(theta, phi_s)
        px = rho * cth - x
        py = rho * sth - y
        d = np.sqrt(px * px + py * py)
        delta_in = (self.r_inner_race + self.r_roller) - d + w_in
        delta_out = rho + self.r_roller - self.r_outer_race + w_out
        return delta_in, delta_out, px / d, py / d, theta

    def rhs_full(self, t: float, z):
        """Return dz/dt of the full (Nb+2)-DOF model, z = [x, y, rho, vx, vy, vrho]."""
        nb = self.nb
        x, y = z[0], z[1]
        rho = z[2:2 + nb]
        vx, vy = z[nb + 2], z[nb + 3]
        vrho = z[nb + 4:]
        delta_in, delta_out, nx, ny, theta = self.full_contacts(t, x, y, rho)
        q_in = self.k * np.maximum(delta_in, 0.0) ** HERTZ_EXPONENT
        q_out = self.k * np.maximum(delta_out, 0.0) ** HERTZ_EXPONENT
        phi_s = self.angles(t)[1]
        cth, sth = np.cos(theta), np.sin(theta)
        ax = (-np.dot(q_in, nx) - self.c * vx + self.f_unbalance * math.cos(phi_s)) / self.mass
        ay = (-np.dot(q_in, ny) - self.c * vy - self.mass * self.g - self.load
              + self.f_unbalance * math.sin(phi_s)) / self.mass
        arho = (q_in * (nx * cth + ny * sth) - q_out
                + self.m_roller * rho * self.omega_c ** 2
                - self.m_roller * self.g * sth - self.c_roller * vrho) / self.m_roller
        dz = np.empty_like(z)
        dz[:nb + 2] = z[nb + 2:]
        dz[nb + 2] = ax
        dz[nb + 3] = ay
        dz[nb + 4:] = arho
        return dz

    def initial_full(self):
        """Return the Section 3.1 initial state of the full model."""
        z = np.zeros(2 * (self.nb + 2))
        z[0], z[1] = self.x0, self.y0
        z[2:2 + self.nb] = self.r_pitch
        return z

    def energy_full(self, z):
        """Return the mechanical energy in J of a full-model state at zero speed."""
        nb = self.nb
        x, y = z[0], z[1]
        rho = z[2:2 + nb]
        v = z[nb + 2:]
        delta_in, delta_out, _, _, theta = self.full_contacts(0.0, x, y, rho)
        e_kin = 0.5 * self.mass * (v[0] ** 2 + v[1] ** 2) + 0.5 * self.m_roller * np.sum(
            v[2:] ** 2)
        e_contact = self.k / (HERTZ_EXPONENT + 1.0) * (
            np.sum(np.maximum(delta_in, 0.0) ** (HERTZ_EXPONENT + 1.0))
            + np.sum(np.maximum(delta_out, 0.0) ** (HERTZ_EXPONENT + 1.0)))
        e_grav = (self.mass * self.g + self.load) * y + self.m_roller * self.g * np.sum(
            rho * np.sin(theta))
        return e_kin + e_contact + e_grav

    def damping_power_full(self, z):
        """Return the power in W dissipated by the dampers in a full-model state."""
        v = z[self.nb + 2:]
        return self.c * (v[0] ** 2 + v[1] ** 2) + self.c_roller * np.sum(v[2:] ** 2)

    # -------------------------------------------------------------- reduced model
    def reduced_overlap(self, t: float, x: float, y: float):
        """Return (delta_j (Nb,), theta) of the reduced model at one instant."""
        theta, phi_s = self.angles(t)
        w_in, w_out = self.waviness(theta, phi_s)
        delta = x * np.cos(theta) + y * np.sin(theta) - self.gamma0 + w_in + w_out
        return delta, theta

    def rhs_reduced(self, t: float, z):
        """Return dz/dt of the reduced 2-DOF model, z = [x, y, vx, vy]."""
        x, y, vx, vy = z
        delta, theta = self.reduced_overlap(t, x, y)
        q = self.k_series * np.maximum(delta, 0.0) ** HERTZ_EXPONENT
        phi_s = self.angles(t)[1]
        ax = (-np.dot(q, np.cos(theta)) - self.c * vx
              + self.f_unbalance * math.cos(phi_s)) / self.mass
        ay = (-np.dot(q, np.sin(theta)) - self.c * vy - self.mass * self.g - self.load
              + self.f_unbalance * math.sin(phi_s)) / self.mass
        return np.array([vx, vy, ax, ay])

    def initial_reduced(self):
        """Return the Section 3.1 initial state of the reduced model."""
        return np.array([self.x0, self.y0, 0.0, 0.0])

    def energy_reduced(self, z):
        """Return the mechanical energy in J of a reduced-model state at zero speed."""
        x, y, vx, vy = z
        delta, _ = self.reduced_overlap(0.0, x, y)
        e_contact = self.k_series / (HERTZ_EXPONENT + 1.0) * np.sum(
            np.maximum(delta, 0.0) ** (HERTZ_EXPONENT + 1.0))
        return (0.5 * self.mass * (vx * vx + vy * vy) + e_contact
                + (self.mass * self.g + self.load) * y)

    def damping_power_reduced(self, z):
        """Return the power in W dissipated by the damper in a reduced-model state."""
        return self.c * (z[2] ** 2 + z[3] ** 2)

    # ------------------------------------------------------------------- generic
    def rhs(self, model: str):
        """Return the right-hand side f(t, z) of 'full' or 'reduced'."""
        return {'full': self.rhs_full, 'reduced': self.rhs_reduced}[model]

    def initial(self, model: str):
        """Return the initial state of 'full' or 'reduced'."""
        return {'full': self.initial_full, 'reduced': self.initial_reduced}[model]()

    def integrate(self, model: str, t_end: float, t_eval=None, method: str = 'LSODA',
                  rtol: float = 1e-10, atol_position_m: float = 1e-14, z0=None,
                  max_step: float = np.inf):
        """
        Integrate one model with scipy solve_ivp from z0 (default: Section 3.1).

        The absolute tolerance is ``atol_position_m`` on positions and that value times
        1e4 1/s on velocities (velocities are ~1e4 times the positions over the fastest
        contact periods).
        """
        z0 = self.initial(model) if z0 is None else np.asarray(z0, dtype=float)
        n = z0.size // 2
        atol = np.concatenate([np.full(n, atol_position_m), np.full(n, atol_position_m * 1e4)])
        sol = solve_ivp(self.rhs(model), (0.0, t_end), z0, method=method, t_eval=t_eval,
                        rtol=rtol, atol=atol, max_step=max_step)
        if not sol.success:
            raise RuntimeError(f'solve_ivp({method}) failed: {sol.message}')
        return sol

    # ------------------------------------------------------------ static solutions
    def static_reduced(self, t: float = 0.0, guess=None):
        """Return (x, y) where the reduced model's contact forces balance M g + W at t."""
        def residual(s):
            delta, theta = self.reduced_overlap(t, s[0] * 1e-6, s[1] * 1e-6)
            q = self.k_series * np.maximum(delta, 0.0) ** HERTZ_EXPONENT
            return [np.dot(q, np.cos(theta)),
                    np.dot(q, np.sin(theta)) + self.mass * self.g + self.load]
        return self._solve_static(residual, guess)

    def static_roller_rho(self, t: float, x: float, y: float):
        """
        Return each roller's quasi-static radius for a shaft at (x, y).

        Solves Q_in (n.e) - Q_out + m_r rho omega_c^2 - m_r g sin(theta) = 0 for each
        roller; the residual decreases monotonically in rho, so the root is unique.
        """
        theta, _ = self.angles(t)
        rho = np.empty(self.nb)
        span = 100.0 * self.gamma0 + 1e-4 + math.hypot(x, y)
        for j in range(self.nb):
            def residual(r_j, j=j):
                r_vec = np.full(self.nb, r_j)
                d_in, d_out, nx, ny, th = self.full_contacts(t, x, y, r_vec)
                q_in = self.k * max(d_in[j], 0.0) ** HERTZ_EXPONENT
                q_out = self.k * max(d_out[j], 0.0) ** HERTZ_EXPONENT
                return (q_in * (nx[j] * math.cos(th[j]) + ny[j] * math.sin(th[j])) - q_out
                        + self.m_roller * r_j * self.omega_c ** 2
                        - self.m_roller * self.g * math.sin(th[j]))
            rho[j] = brentq(residual, self.r_pitch - span, self.r_outer_race + span,
                            xtol=1e-17, rtol=1e-15, maxiter=500)
        return rho

    def static_full(self, t: float = 0.0, guess=None):
        """
        Return (x, y, rho) of the full model at rest at time t (rollers in equilibrium).

        The rollers are solved inside the shaft residual (nested root-finding).
        """
        if guess is None:
            guess = self.static_reduced(t)

        def residual(s):
            x, y = s[0] * 1e-6, s[1] * 1e-6
            rho = self.static_roller_rho(t, x, y)
            d_in, _, nx, ny, _ = self.full_contacts(t, x, y, rho)
            q_in = self.k * np.maximum(d_in, 0.0) ** HERTZ_EXPONENT
            return [-np.dot(q_in, nx), -np.dot(q_in, ny) - self.mass * self.g - self.load]
        x, y = self._solve_static(residual, guess)
        return x, y, self.static_roller_rho(t, x, y)

    def _vertical_guess_um(self, residual):
        """Bracket and solve the vertical balance at x = 0, in micrometres."""
        lo, hi = -1e3 * (self.gamma0 + self.wav_off + self.wav_amp) * 1e6 - 1e3, 0.0
        while residual([0.0, hi])[1] <= 0.0:
            hi += 10.0 * (self.gamma0 + self.wav_off + self.wav_amp + 1e-6) * 1e6
        return brentq(lambda s_y: residual([0.0, s_y])[1], lo, hi, xtol=1e-12)

    def _solve_static(self, residual, guess):
        """Solve a 2-D force balance in micrometres, return (x, y) in m."""
        if guess is None:
            s0 = np.array([0.0, self._vertical_guess_um(residual)])
        else:
            s0 = np.asarray(guess) * 1e6
        sol, info, ier, msg = fsolve(residual, s0, xtol=1e-13, full_output=True)
        # Judged on the force residual in N (fsolve's own flag trips on the nested
        # brentq's ~1e-10 N noise once converged).
        if np.max(np.abs(residual(sol))) > 1e-8:
            raise RuntimeError(f'static solution failed: {msg} residual={residual(sol)}')
        return sol[0] * 1e-6, sol[1] * 1e-6


def newmark_reference(ref: ReferenceModel, model: str, n_steps: int, dt: float,
                      tol_m: float = 1e-15, speed_steps_rpm=None, load_steps_n=None):
    """
    Integrate with average-acceleration Newmark (beta 1/4, gamma 1/2), plain Python.

    The scheme of MODEL_NOTES 'Integration', written independently of the core: Newton on
    the accelerations' residual with a finite-difference Jacobian, iterated until the
    position update is below ``tol_m``. Returns positions (n_steps, n_dof) at the end of
    every step. ``speed_steps_rpm`` / ``load_steps_n`` (n_steps,) make speed and load
    piecewise constant, one value per step (held over the step ending at t_k); the angles
    are the integrals of the speed. The initial acceleration uses ref's speed and load.
    """
    f = ref.rhs(model)
    z = ref.initial(model)
    n = z.size // 2
    q, v = z[:n].copy(), z[n:].copy()
    a = f(0.0, z)[n:]
    positions = np.empty((n_steps, n))
    h = 1e-13

    def residual(t1, q1, q, v, a):
        a1 = 4.0 / dt ** 2 * (q1 - q - dt * v) - a
        v1 = v + 0.5 * dt * (a + a1)
        return a1 - f(t1, np.concatenate([q1, v1]))[n:], a1, v1

    for k in range(n_steps):
        t1 = (k + 1) * dt
        if speed_steps_rpm is not None:
            theta0, phi_s0 = ref.angles(k * dt)
            ref.set_speed(speed_steps_rpm[k], t0=k * dt, phi_s0=phi_s0,
                          phi_c0=theta0[0] - ref.offsets[0])
        if load_steps_n is not None:
            ref.load = float(load_steps_n[k])
        q1 = q + dt * v + 0.25 * dt ** 2 * a
        for _ in range(50):
            r, a1, v1 = residual(t1, q1, q, v, a)
            jac = np.empty((n, n))
            for i in range(n):
                qp = q1.copy()
                qp[i] += h
                jac[:, i] = (residual(t1, qp, q, v, a)[0] - r) / h
            dq = np.linalg.solve(jac, -r)
            q1 = q1 + dq
            if np.max(np.abs(dq)) < tol_m:
                break
        else:
            raise RuntimeError(f'Newmark reference: Newton did not converge at step {k}')
        _, a1, v1 = residual(t1, q1, q, v, a)
        q, v, a = q1, v1, a1
        positions[k] = q
    return positions
