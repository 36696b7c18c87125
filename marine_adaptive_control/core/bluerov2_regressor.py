"""Regressor Φ of the BlueROV2 Heavy (von Benzon et al. 2022 model structure), linear in θ:

    M a + C(v) b + D(v) b + g(η) = Φ(a, b, v, η) θ,   θ = (m1 … m6, dl1 … dl6, dq1 … dq6, w_minus_b, bg_w)

* M = diag(m1 … m6) (rigid body + added mass per DOF);
* C(v) = [[0, −S(M₁v₁)], [−S(M₁v₁), −S(M₂v₂)]] (the sum C_RB + C_A for r_g = 0 and diagonal M_RB, M_A:
  m S(v₁) + S(A₁₁v₁) = S(M₁v₁)), skew-symmetric (Property 2); with −S(x) y = y × x,
  C(v) b = [b₂ × M₁v₁; b₁ × M₁v₁ + b₂ × M₂v₂];
* D(v) b = (dl + dq ∘ |v|) ∘ b (linear plus quadratic damping per DOF);
* g(η) = (W − B) [sθ, −cθ sφ, −cθ cφ, 0, 0, 0] + (z_g W − z_b B) [0, 0, 0, cθ sφ, sθ, 0] (Fossen's
  restoring terms of a submerged vehicle, r_g and r_b on the z axis).

Why these 20 unknowns: they are what differs between published BlueROV2 models (Wu 2018 against
von Benzon 2022: added mass, linear and quadratic damping by up to 8×, net buoyancy even in sign) and
what changes with payload and ballast (W − B, BG), while everything else the model needs — the Euler
kinematics and the thruster layout B — is geometry the user knows. They enter (1) linearly once the
rigid-body and added mass of each DOF are lumped (the Coriolis terms then depend on the same m_i), so
(7)/(30) hold. Off-diagonal inertia, CG/CB offsets in x, y and damping coupling are left out: zero in
[vB22] and not identifiable from the motions a pilot flies.

Numpy only. Shapes as in :mod:`.regressors`: a, b, v, derivatives (6,); Φ, Φ̇ (6, 20).
"""

from __future__ import annotations

import math

import numpy as np

from .regressors import Regressor

NAMES = (tuple(f"m{i}" for i in range(1, 7)) + tuple(f"dl{i}" for i in range(1, 7))
         + tuple(f"dq{i}" for i in range(1, 7)) + ("w_minus_b", "bg_w"))

_I6 = np.arange(6)


def _coriolis_columns(P, b, v):
    """Columns 0–5 of C(v) b: the coefficient of m_i (in place)."""
    b1x, b1y, b1z, b2x, b2y, b2z = b
    u, vv, w, p, q, r = v
    # b₂ × (m_i v_i e_i) in rows 0–2 and b₁ × (m_i v_i e_i) in rows 3–5, i = 1..3 (e × components)
    # b × e1 = (0, b_z, −b_y), b × e2 = (−b_z, 0, b_x), b × e3 = (b_y, −b_x, 0)
    P[1, 0] += u * b2z
    P[2, 0] -= u * b2y
    P[4, 0] += u * b1z
    P[5, 0] -= u * b1y
    P[0, 1] -= vv * b2z
    P[2, 1] += vv * b2x
    P[3, 1] -= vv * b1z
    P[5, 1] += vv * b1x
    P[0, 2] += w * b2y
    P[1, 2] -= w * b2x
    P[3, 2] += w * b1y
    P[4, 2] -= w * b1x
    # b₂ × (m_{i+3} v_{i+3} e_i) in rows 3–5
    P[4, 3] += p * b2z
    P[5, 3] -= p * b2y
    P[3, 4] -= q * b2z
    P[5, 4] += q * b2x
    P[3, 5] += r * b2y
    P[4, 5] -= r * b2x


class BlueROV2HeavyRegressor(Regressor):
    """Φ and Φ̇ of the module docstring's model (n = 6, q = 20)."""

    n = 6
    names = NAMES
    closed_form_inertia = True

    def phi(self, a, b, v, eta):
        P = np.zeros((6, 20))
        P[_I6, _I6] = a                                   # M a
        _coriolis_columns(P, b, v)                        # C(v) b
        P[_I6, 6 + _I6] = b                               # D_l b
        P[_I6, 12 + _I6] = np.abs(v) * b                  # D_q(|v|) b
        cf, sf, ct, st = math.cos(eta[3]), math.sin(eta[3]), math.cos(eta[4]), math.sin(eta[4])
        P[0, 18], P[1, 18], P[2, 18] = st, -ct * sf, -ct * cf   # g(η): W − B
        P[3, 19], P[4, 19] = ct * sf, st                        # g(η): z_g W − z_b B
        return P

    def inertia(self, theta, v, eta):
        """M̂ = diag(m̂1 … m̂6): the M a block is the only one linear in a (C(v)b and D(v)b vanish at b = 0)."""
        return np.diag(np.asarray(theta, float)[:6])

    def phi_dot(self, a, b, v, eta, a_dot, b_dot, v_dot, eta_dot):
        P = np.zeros((6, 20))
        P[_I6, _I6] = a_dot
        _coriolis_columns(P, b, v_dot)                    # bilinear in (b, v): d/dt = (b, v̇) + (ḃ, v)
        _coriolis_columns(P, b_dot, v)
        P[_I6, 6 + _I6] = b_dot
        P[_I6, 12 + _I6] = np.sign(v) * v_dot * b + np.abs(v) * b_dot   # d/dt |v| b
        cf, sf, ct, st = math.cos(eta[3]), math.sin(eta[3]), math.cos(eta[4]), math.sin(eta[4])
        fd, td = eta_dot[3], eta_dot[4]
        P[0, 18] = ct * td
        P[1, 18] = st * td * sf - ct * cf * fd
        P[2, 18] = st * td * cf + ct * sf * fd
        P[3, 19] = -st * td * sf + ct * cf * fd
        P[4, 19] = ct * td
        return P
