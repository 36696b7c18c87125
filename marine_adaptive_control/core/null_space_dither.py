"""Excitation for T̂ that the vehicle does not feel: a known thrust pattern in the null space of B.

An over-actuated vehicle (p > n, B of full row rank) has thrust patterns N z with B N = 0: they exert
no force or moment. Adding one to the desired actuator state,

    u_d = B⁺ τ + N z(t),      u̇_d = d/dt(B⁺ τ) + N ż(t)                                  (33) + N z

leaves Theorem 2 as it is: the proof uses u_d only through B u_d = τ (the step B u = B u_d + B ũ of
(50)–(52)), which N z does not change; ũ = u − u_d, the command (34) and the T̂ update (36) are the
paper's with this u_d. What it adds is excitation of (36): T̂ learns from ũ u̇_d, and a pilot's slow
waypoints give u̇_d of well under 1 N/s (BlueROV2: 0.6 N/s rms), too little against a thrust feedback
of σ 0.9 N (docs/notes/bluerov2-heavy.md, "Typical sensors": the variance of the update, and the
Cramér–Rao bound of any estimator of T from such data). A dither of amplitude A and frequency f
gives each thruster in the pattern an rms rate 2πfA/√2 while the vehicle stays on its trajectory.

The BlueROV2 Heavy's eight thrusters have two exact null-space patterns, one per group
(:func:`group_patterns`): the four horizontal thrusters all pushing forward (their 45° forces and
moments cancel), and the four vertical ones in the pattern (+, −, −, +) (heave, roll and pitch cancel).

:class:`DitheredLaw` wraps a :class:`~.laws.CascadedLaw` (position or velocity mode) and adds N z(t) to
its output; :class:`DitheredController` gives it the sample time. Numpy only.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .controller import SampledController
from .laws import MIN_TIME_CONSTANT, CascadedLaw, arc_lead

#: Null-space residual ‖B N‖ / ‖N‖ above which a pattern is refused.
NULL_TOLERANCE = 1e-9


class SineDither:
    """z(t) = A_j sin(2π f_j t) per pattern j; its rate. Shapes (m,) for m patterns.

    Args: amplitude A [N] (m,), frequency f [Hz] (m,), start ramp [s]: A rises as a half-cosine over it
    (0: none), so that the dither does not start with a step in ż.
    """

    def __init__(self, amplitude, frequency, ramp_s: float = 2.0):
        self.A = np.asarray(amplitude, float).reshape(-1)
        self.w = 2.0 * np.pi * np.broadcast_to(np.asarray(frequency, float), self.A.shape)
        if np.any(self.A < 0) or np.any(self.w <= 0):
            raise ValueError("dither amplitudes must be ≥ 0 and frequencies > 0")
        self.ramp = float(ramp_s)

    def __call__(self, t: float):
        """(z (m,), ż (m,)) at t ≥ 0."""
        g, gd = 1.0, 0.0
        if self.ramp > 0.0 and t < self.ramp:
            g = 0.5 - 0.5 * np.cos(np.pi * t / self.ramp)
            gd = 0.5 * np.pi / self.ramp * np.sin(np.pi * t / self.ramp)
        s, c = np.sin(self.w * t), np.cos(self.w * t)
        return self.A * g * s, self.A * (gd * s + g * self.w * c)


def group_patterns(B, groups) -> np.ndarray:
    """N (p, m): for each group of thruster indices the null-space direction of B restricted to it.

    Raises ValueError when a group's columns have no null direction within it (their forces and moments
    do not cancel in any combination).
    """
    B = np.asarray(B, float)
    cols = []
    for g in groups:
        sub = B[:, list(g)]
        _, sv, vt = np.linalg.svd(sub)
        if len(g) <= np.sum(sv > 1e-9 * sv.max()):
            raise ValueError(f"thrusters {list(g)}: no thrust pattern of this group cancels in B")
        n = np.zeros(B.shape[1])
        n[list(g)] = vt[-1] / np.abs(vt[-1]).max()          # largest entry ±1: z is a thrust [N]
        if n[list(g)][0] < 0:
            n = -n
        cols.append(n)
    N = np.column_stack(cols)
    if np.linalg.norm(B @ N) > NULL_TOLERANCE * np.linalg.norm(N):
        raise ValueError("pattern not in the null space of B")
    return N


class DitheredLaw:
    """A :class:`~.laws.CascadedLaw` whose u_d carries N z(t) (module doc); the same interface.

    ``t`` is the time of the current sample, set by :class:`DitheredController` before each step.
    The held command's predicted increment of the dither is exact (z is known ahead), so the hold
    correction (:func:`~.laws.held_command`) is extended by the dither's exact increment instead of its
    Adams–Bashforth extrapolation. K_u must be diagonal.
    """

    def __init__(self, law: CascadedLaw, N, dither):
        if not law.actuator_model:
            raise ValueError("the null-space dither needs the actuator model (u_d is the actuator's target)")
        K_u = law.gains.K_u
        if np.any(K_u - np.diag(np.diag(K_u))):
            raise ValueError("the null-space dither supports a diagonal K_u only")
        self.base = law
        self.N = np.asarray(N, float)
        self.dither = dither
        self.t = 0.0

    def __getattr__(self, name):          # every other attribute is the wrapped law's
        return getattr(self.base, name)

    def offsets(self, t):
        """(N z(t), N ż(t)) (p,) each."""
        z, zd = self.dither(t)
        return self.N @ z, self.N @ zd

    def evaluate(self, theta_hat, T_hat, eta, v, v_dot, u, ref, *, u_d_dot_prev=None, **kw):
        law, h = self.base, self.base.h
        d, dd = self.offsets(self.t)
        prev = None if u_d_dot_prev is None else u_d_dot_prev - self.offsets(self.t - h)[1]
        out = law.evaluate(theta_hat, T_hat, eta, v, v_dot, u, ref, u_d_dot_prev=prev, **kw)
        T_hat = np.asarray(T_hat, float)
        lead = np.zeros_like(d)
        if law.hold_correction:
            lead = arc_lead(T_hat, h)
        u_d, u_d_dot = out.u_d + d, out.u_d_dot + dd
        u_tilde = out.u_tilde - d + lead * dd                       # ũ = u − (u_d − ℓu̇_d) with the new u_d
        K = np.diag(law.gains.K_u)
        drive = out.drive + T_hat * dd + K * (d - lead * dd)        # w = T̂u̇_d − c − K_u ũ
        if not law.hold_correction:
            u_c = u + drive
        else:                                                       # the dither's exact increment, held
            d1, dd1 = self.offsets(self.t + h)
            Tc = np.maximum(T_hat, MIN_TIME_CONSTANT)
            one_minus_E = -np.expm1(-h * K / Tc)
            move = (d1 - d) - lead * (dd1 - dd) + one_minus_E * (d - lead * dd)
            u_c = out.u_c + move / -np.expm1(-h / Tc)
        T_dot = -law.gains.alpha * u_tilde * u_d_dot if law.adaptive else out.T_dot   # (36) with this u_d
        return replace(out, u_c=u_c, drive=drive, u_d=u_d, u_d_dot=u_d_dot, u_tilde=u_tilde, T_dot=T_dot)


class DitheredController(SampledController):
    """A :class:`~.controller.SampledController` running a :class:`DitheredLaw`: sets its time each step."""

    def __init__(self, law: DitheredLaw, *args, **kw):
        super().__init__(law, *args, **kw)
        self._k = 0

    def reset_reference(self, x0):
        super().reset_reference(x0)
        self._k = 0

    def step(self, eta, v, v_dot, u, setpoint):
        self.law.t = self._k * self.h
        out = super().step(eta, v, v_dot, u, setpoint)
        self._k += 1
        return out
