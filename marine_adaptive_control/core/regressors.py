"""Regressors Φ of the linear parameterisations (7) and (30):

    M a + C(v) b + D(v) b + g(η) = Φ(a, b, v, η) θ

with (a, b) = (v̇_d, v_d) in Theorem 1 and (v̇_r, v_r) in Theorem 2. Each regressor also gives the total
time derivative Φ̇ along a trajectory, needed for u̇_d (the derivative of (19) or (33)).

Shapes: ``a, b, v, a_dot, b_dot, v_dot``: (n,); ``eta, eta_dot``: (n,) in the vehicle's kinematic
coordinates; returned Φ and Φ̇: (n, q).
"""

from __future__ import annotations

import numpy as np


class Regressor:
    """Interface of a regressor: ``n`` DOF, ``q`` parameters named ``names``."""

    n: int
    names: tuple
    #: The scalar damping law the batch core (:mod:`.batch`) implements for this regressor: ``"quadratic"``
    #: (d₀|v|v, (40)) or ``"linear"`` (d v, (44)); None where the batch core does not run it.
    batch_damping = None

    @property
    def q(self) -> int:
        return len(self.names)

    def phi(self, a, b, v, eta) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def phi_dot(self, a, b, v, eta, a_dot, b_dot, v_dot, eta_dot) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    #: True when :meth:`inertia` is the regressor's explicit M̂ (cheaper than Φ̇ with only ȧ nonzero, which
    #: :meth:`.laws.CascadedLaw.reference_correction` then uses instead); False: the generic n + 1 evaluations
    closed_form_inertia = False

    def inertia(self, theta, v, eta) -> np.ndarray:
        """M̂ = ∂(Φ(a, 0, v, η)θ)/∂a (n, n): Φ is linear in its first argument (the inertia term of (1)).
        Generic: n + 1 evaluations of Φ; a regressor whose M is explicit overrides it (and sets
        :attr:`closed_form_inertia`).
        """
        n = self.n
        z = np.zeros(n)
        base = self.phi(z, z, v, eta) @ theta
        M = np.empty((n, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1.0
            M[:, j] = self.phi(e, z, v, eta) @ theta - base
        return M


#: Damping forms of the scalar kinds: D(v)v = d₁ v (``linear``), d₀|v|v (``quadratic``) or both
#: (``linear_quadratic``), the forms marine models use for a hull's surge or yaw damping.
DAMPING_FORMS = ("linear", "quadratic", "linear_quadratic")


class RegressorFormError(ValueError):
    """A damping form that is not one of :data:`DAMPING_FORMS`, or a bias flag that is not a bool."""


class ScalarDampingRegressor(Regressor):
    """A 1-DOF kind m v̇ + D(v)v + b = u with a chosen damping form and an optional constant bias b.

    The bias is the constant part of g(η) in (7)/(30), on the left like g: m v̇ + d₁ v + d₀|v|v + b = u, so a
    steady current or trim force F on the vehicle is b = −F. θ is (m, d₁, d₀, b) with the terms the form
    leaves out dropped, in that order; Φ(a, b, v) = [a, b, |v| b, 1] likewise. ``linear_name`` is the linear
    coefficient's name (the Nomoto kind keeps its ``d``).
    """

    n = 1
    linear_name = "d1"
    default_damping = "quadratic"

    def __init__(self, damping=None, bias=False):
        damping = self.default_damping if damping is None else damping
        if damping not in DAMPING_FORMS:
            raise RegressorFormError(f"damping must be one of {list(DAMPING_FORMS)}, got {damping!r}")
        if not isinstance(bias, bool):
            raise RegressorFormError(f"bias must be true or false, got {bias!r}")
        self.damping, self.bias = damping, bias
        self.linear = damping in ("linear", "linear_quadratic")
        self.quadratic = damping in ("quadratic", "linear_quadratic")
        #: True for the kind's paper form (no bias, the default damping)
        self.default_form = damping == self.default_damping and not bias
        #: the batch core runs the paper form only (Φ = [a, |v| b] or [a, b], θ of two entries)
        self.batch_damping = damping if self.default_form else None
        self.names = (("m",) + ((self.linear_name,) if self.linear else ()) + (("d0",) if self.quadratic else ())
                      + (("b",) if bias else ()))

    def phi(self, a, b, v, eta):
        row = [a[0]]
        if self.linear:
            row.append(b[0])                       # d₁ v  (linear damping)
        if self.quadratic:
            row.append(abs(v[0]) * b[0])           # d₀|v|v  (quadratic damping)
        if self.bias:
            row.append(1.0)                        # b  (constant part of g(η))
        return np.array([row])

    def phi_dot(self, a, b, v, eta, a_dot, b_dot, v_dot, eta_dot):
        row = [a_dot[0]]
        if self.linear:
            row.append(b_dot[0])
        if self.quadratic:
            row.append(np.sign(v[0]) * v_dot[0] * b[0] + abs(v[0]) * b_dot[0])   # d/dt |v| b = sign(v) v̇ b + |v| ḃ
        if self.bias:
            row.append(0.0)
        return np.array([row])


class RovSurgeRegressor(ScalarDampingRegressor):
    """Example 1, (40): m v̇ + d₀|v|v = u, θ = (m, d₀); Φ(a, b, v) = [a, |v| b] (the default form).

    Other forms (:class:`ScalarDampingRegressor`): ``linear`` θ = (m, d1), ``linear_quadratic`` θ = (m, d1, d0),
    each with an optional bias b.
    """

    def phi(self, a, b, v, eta):
        if self.default_form:
            return np.array([[a[0], abs(v[0]) * b[0]]])
        return super().phi(a, b, v, eta)

    def phi_dot(self, a, b, v, eta, a_dot, b_dot, v_dot, eta_dot):
        if self.default_form:
            # d/dt |v| b = sign(v) v̇ b + |v| ḃ
            return np.array([[a_dot[0], np.sign(v[0]) * v_dot[0] * b[0] + abs(v[0]) * b_dot[0]]])
        return super().phi_dot(a, b, v, eta, a_dot, b_dot, v_dot, eta_dot)


class NomotoRegressor(ScalarDampingRegressor):
    """Example 2, (44): m η̈ + d η̇ = u with η = ψ, v = r; θ = (m, d); Φ(a, b) = [a, b] (the default form).

    Other forms (:class:`ScalarDampingRegressor`): ``linear_quadratic`` θ = (m, d, d0) adds quadratic yaw
    damping d₀|r|r, ``quadratic`` θ = (m, d0); a bias b is a constant rudder offset or current moment.
    """

    linear_name = "d"
    default_damping = "linear"

    def phi(self, a, b, v, eta):
        if self.default_form:
            return np.array([[a[0], b[0]]])
        return super().phi(a, b, v, eta)

    def phi_dot(self, a, b, v, eta, a_dot, b_dot, v_dot, eta_dot):
        if self.default_form:
            return np.array([[a_dot[0], b_dot[0]]])
        return super().phi_dot(a, b, v, eta, a_dot, b_dot, v_dot, eta_dot)


class Vessel3DOFRegressor(Regressor):
    """Horizontal-plane vessel, v = (u, v, r):

    M = [[m11, 0, 0], [0, m22, m23], [0, m23, m33]],  D = diag(d11, d22, d33),
    C(v) = [[0, 0, −(m22 v + m23 r)], [0, 0, m11 u], [m22 v + m23 r, −m11 u, 0]]  (skew, Property 2),
    θ = (m11, m22, m23, m33, d11, d22, d33).
    """

    n = 3
    names = ("m11", "m22", "m23", "m33", "d11", "d22", "d33")

    def phi(self, a, b, v, eta):
        u_, v_, r_ = v
        a1, a2, a3 = a
        b1, b2, b3 = b
        return np.array([
            [a1, -v_ * b3, -r_ * b3, 0.0, b1, 0.0, 0.0],
            [u_ * b3, a2, a3, 0.0, 0.0, b2, 0.0],
            [-u_ * b2, v_ * b1, a2 + r_ * b1, a3, 0.0, 0.0, b3],
        ])

    def phi_dot(self, a, b, v, eta, a_dot, b_dot, v_dot, eta_dot):
        u_, v_, r_ = v
        ud, vd, rd = v_dot
        b1, b2, b3 = b
        a1d, a2d, a3d = a_dot
        b1d, b2d, b3d = b_dot
        return np.array([
            [a1d, -(vd * b3 + v_ * b3d), -(rd * b3 + r_ * b3d), 0.0, b1d, 0.0, 0.0],
            [ud * b3 + u_ * b3d, a2d, a3d, 0.0, 0.0, b2d, 0.0],
            [-(ud * b2 + u_ * b2d), vd * b1 + v_ * b1d, a2d + rd * b1 + r_ * b1d, a3d, 0.0, 0.0, b3d],
        ])


def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


_E3 = np.eye(3)


class Rov6DOFRegressor(Regressor):
    """6-DOF ROV with diagonal inertia, linear damping and a righting moment (Fossen's ROV form):

    M = diag(m1 … m6), D = diag(d1 … d6),
    C(v) = [[0, −S(M₁v₁)], [−S(M₁v₁), −S(M₂v₂)]]  (skew-symmetric, Property 2),
    g(η) = [0, 0, 0, W·BG cosθ sinφ, W·BG sinθ, 0]  (neutrally buoyant, CG below CB),
    θ = (m1 … m6, d1 … d6, w_bg).  With −S(x) y = y × x, C(v) b = [b₂ × M₁v₁; b₁ × M₁v₁ + b₂ × M₂v₂].
    """

    n = 6
    names = ("m1", "m2", "m3", "m4", "m5", "m6", "d1", "d2", "d3", "d4", "d5", "d6", "w_bg")

    def phi(self, a, b, v, eta):
        P = np.zeros((6, 13))
        b1, b2 = b[:3], b[3:]
        for i in range(3):
            P[i, i] = a[i]
            P[:3, i] += v[i] * _cross(b2, _E3[i])          # b₂ × (m_i v_i e_i)
            P[3:, i] += v[i] * _cross(b1, _E3[i])          # b₁ × (m_i v_i e_i)
            P[i + 3, i + 3] = a[i + 3]
            P[3:, i + 3] += v[i + 3] * _cross(b2, _E3[i])  # b₂ × (m_{i+3} v_{i+3} e_i)
        P[np.arange(6), 6 + np.arange(6)] = b                # D b
        phi_, theta_ = eta[3], eta[4]
        P[3, 12] = np.cos(theta_) * np.sin(phi_)            # g(η)
        P[4, 12] = np.sin(theta_)
        return P

    def phi_dot(self, a, b, v, eta, a_dot, b_dot, v_dot, eta_dot):
        P = np.zeros((6, 13))
        b1, b2, b1d, b2d = b[:3], b[3:], b_dot[:3], b_dot[3:]
        for i in range(3):
            P[i, i] = a_dot[i]
            P[:3, i] += v_dot[i] * _cross(b2, _E3[i]) + v[i] * _cross(b2d, _E3[i])
            P[3:, i] += v_dot[i] * _cross(b1, _E3[i]) + v[i] * _cross(b1d, _E3[i])
            P[i + 3, i + 3] = a_dot[i + 3]
            P[3:, i + 3] += v_dot[i + 3] * _cross(b2, _E3[i]) + v[i + 3] * _cross(b2d, _E3[i])
        P[np.arange(6), 6 + np.arange(6)] = b_dot
        phi_, theta_ = eta[3], eta[4]
        phid, thetad = eta_dot[3], eta_dot[4]
        P[3, 12] = -np.sin(theta_) * thetad * np.sin(phi_) + np.cos(theta_) * np.cos(phi_) * phid
        P[4, 12] = np.cos(theta_) * thetad
        return P
