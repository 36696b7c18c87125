"""Kinematics (2): η̇ = J(η) v, with J, J⁻¹, J̇ and J̈ for the reference velocities (31)–(32).

Conventions follow Fossen: η = (x, y, z, φ, θ, ψ) in NED, v = (u, v, w, p, q, r) in the body frame (FRD),
Euler angles in the zyx convention. Three forms are provided:

* :class:`Euler6DOF`: J(η) = diag(R(Θ), T(Θ)), singular at θ = ±90°.
* :class:`Planar3DOF`: the horizontal-plane reduction η = (x, y, ψ), J = R_z(ψ).
* :class:`Identity`: the 1-DOF (or decoupled) reduction J = I, e.g. surge speed or Nomoto yaw.

J̇ and J̈ take η̇ (and η̈) because the paper's J̇(η) is a total time derivative along the trajectory.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import SingularityError

#: Default margin from θ = ±90° inside which :class:`Euler6DOF` refuses to compute J(η).
DEFAULT_PITCH_MARGIN_RAD = math.radians(0.5)


def wrap_angle(a):
    """Smallest signed angle, mapped to [−π, π)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


class Kinematics:
    """Interface: n DOF, which components of η are angles, and J with its inverse and derivatives."""

    n: int
    angular: np.ndarray  # bool mask, shape (n,)

    def J(self, eta: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def J_inv(self, eta: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def J_dot(self, eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def J_ddot(self, eta, eta_dot, eta_ddot) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def position_error(self, eta: np.ndarray, eta_d: np.ndarray) -> np.ndarray:
        """η̃ = η − η_d, with angular components wrapped to [−π, π)."""
        e = eta - eta_d
        if self.angular.any():
            e = np.where(self.angular, wrap_angle(e), e)
        return e


class Identity(Kinematics):
    """J(η) = I_n: 1-DOF surge (Example 1) or yaw (Example 2, η = ψ, v = r)."""

    def __init__(self, n: int = 1, angular=None):
        self.n = int(n)
        self.angular = np.zeros(self.n, bool) if angular is None else np.array(angular, bool).reshape(self.n)
        self._eye = np.eye(self.n)
        self._zero = np.zeros((self.n, self.n))

    def J(self, eta):
        return self._eye

    def J_inv(self, eta):
        return self._eye

    def J_dot(self, eta, eta_dot):
        return self._zero

    def J_ddot(self, eta, eta_dot, eta_ddot):
        return self._zero


class Planar3DOF(Kinematics):
    """Horizontal plane: η = (x, y, ψ) (NED), v = (u, v, r); J(η) = R_z(ψ)."""

    n = 3

    def __init__(self):
        self.angular = np.array([False, False, True])

    @staticmethod
    def _rot(psi, order):
        c, s = math.cos(psi), math.sin(psi)
        if order == 0:
            return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        if order == 1:  # dR/dψ
            return np.array([[-s, -c, 0.0], [c, -s, 0.0], [0.0, 0.0, 0.0]])
        return np.array([[-c, s, 0.0], [-s, -c, 0.0], [0.0, 0.0, 0.0]])  # d²R/dψ²

    def J(self, eta):
        return self._rot(eta[2], 0)

    def J_inv(self, eta):
        return self._rot(eta[2], 0).T

    def J_dot(self, eta, eta_dot):
        # J̇ = ψ̇ ∂R/∂ψ
        return eta_dot[2] * self._rot(eta[2], 1)

    def J_ddot(self, eta, eta_dot, eta_ddot):
        # J̈ = ψ̈ ∂R/∂ψ + ψ̇² ∂²R/∂ψ²
        return eta_ddot[2] * self._rot(eta[2], 1) + eta_dot[2] ** 2 * self._rot(eta[2], 2)


def skew(w):
    """S(w), the skew-symmetric matrix with S(w) x = w × x."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class Euler6DOF(Kinematics):
    """6 DOF: J(η) = diag(R_zyx(φ, θ, ψ), T(φ, θ)), Fossen's zyx Euler angles.

    Raises :class:`SingularityError` when |θ| is within ``pitch_margin`` of 90°, where T(Θ) and so J⁻¹
    (needed by (31)–(32)) do not exist.
    """

    n = 6

    def __init__(self, pitch_margin: float = DEFAULT_PITCH_MARGIN_RAD):
        self.angular = np.array([False, False, False, True, True, True])
        self.pitch_margin = float(pitch_margin)
        self._cos_min = math.sin(self.pitch_margin)
        # (attitude, (R, T⁻¹, trigonometry)) of the last attitude, one tuple so a reader never pairs one
        # attitude with another's values (one step evaluates J, J⁻¹, J̇ and J̈ at the same η several times)
        self._memo = (None, None)

    def _at(self, eta):
        """(R, T⁻¹, cos φ, sin φ, cos θ, sin θ) at η's attitude, computed once per attitude (the same numbers as
        :meth:`rotation` and :meth:`_T_inv`); :class:`SingularityError` near θ = ±90°.
        """
        angles = (float(eta[3]), float(eta[4]), float(eta[5]))
        memo = self._memo
        if angles != memo[0]:
            phi, theta, psi = angles
            self._check(theta)
            memo = (angles, (self.rotation(phi, theta, psi), self._T_inv(phi, theta), math.cos(phi), math.sin(phi),
                             math.cos(theta), math.sin(theta)))
            self._memo = memo
        return memo[1]

    def _check(self, theta):
        if abs(math.cos(theta)) < self._cos_min:
            raise SingularityError(
                f"pitch θ = {math.degrees(theta):.3f}° is within {math.degrees(self.pitch_margin):.3g}° of ±90°: "
                "J(η) is singular there (Euler-angle singularity, Section 3.2)"
            )

    @staticmethod
    def rotation(phi, theta, psi):
        """R_zyx(φ, θ, ψ): body → NED."""
        cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                  math.cos(psi), math.sin(psi))
        return np.array([
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ])

    def _T_parts(self, phi, theta):
        """T(Θ) and its first and second partial derivatives in φ and θ."""
        self._check(theta)
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        tt, sc = st / ct, 1.0 / ct
        T = np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf * sc, cf * sc]])
        Tf = np.array([[0.0, cf * tt, -sf * tt], [0.0, -sf, -cf], [0.0, cf * sc, -sf * sc]])
        Tt = np.array([[0.0, sf * sc ** 2, cf * sc ** 2], [0.0, 0.0, 0.0], [0.0, sf * tt * sc, cf * tt * sc]])
        Tff = np.array([[0.0, -sf * tt, -cf * tt], [0.0, -cf, sf], [0.0, -sf * sc, -cf * sc]])
        Tft = np.array([[0.0, cf * sc ** 2, -sf * sc ** 2], [0.0, 0.0, 0.0], [0.0, cf * tt * sc, -sf * tt * sc]])
        k2, k3 = 2.0 * st * sc ** 3, (1.0 + st * st) * sc ** 3
        Ttt = np.array([[0.0, sf * k2, cf * k2], [0.0, 0.0, 0.0], [0.0, sf * k3, cf * k3]])
        return T, Tf, Tt, Tff, Tft, Ttt

    @staticmethod
    def _T_inv(phi, theta):
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        return np.array([[1.0, 0.0, -st], [0.0, cf, ct * sf], [0.0, -sf, ct * cf]])

    @staticmethod
    def _block(a, b):
        out = np.zeros((6, 6))
        out[:3, :3] = a
        out[3:, 3:] = b
        return out

    def J(self, eta):
        R, _, cf, sf, ct, st = self._at(eta)
        tt, sc = st / ct, 1.0 / ct                          # T(Θ) as in _T_parts
        return self._block(R, np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf * sc, cf * sc]]))

    def J_inv(self, eta):
        R, T_inv = self._at(eta)[:2]
        return self._block(R.T, T_inv)

    def _rates(self, eta, eta_dot):
        _, T_inv, cf, sf, ct, st = self._at(eta)
        tt, sc = st / ct, 1.0 / ct                          # ∂T/∂φ, ∂T/∂θ as in _T_parts
        Tf = np.array([[0.0, cf * tt, -sf * tt], [0.0, -sf, -cf], [0.0, cf * sc, -sf * sc]])
        Tt = np.array([[0.0, sf * sc ** 2, cf * sc ** 2], [0.0, 0.0, 0.0], [0.0, sf * tt * sc, cf * tt * sc]])
        T_dot = Tf * eta_dot[3] + Tt * eta_dot[4]
        omega = T_inv @ eta_dot[3:]  # body angular rates, Θ̇ = T ω
        return T_dot, omega

    def J_dot(self, eta, eta_dot):
        # Ṙ = R S(ω), Ṫ = ∂T/∂φ φ̇ + ∂T/∂θ θ̇
        T_dot, omega = self._rates(eta, eta_dot)
        R = self._at(eta)[0]
        return self._block(R @ skew(omega), T_dot)

    def J_ddot(self, eta, eta_dot, eta_ddot):
        # R̈ = R S(ω)² + R S(ω̇) with ω̇ = T⁻¹(Θ̈ − Ṫ ω); T̈ from the second partial derivatives of T.
        T, Tf, Tt, Tff, Tft, Ttt = self._T_parts(eta[3], eta[4])
        fd, td = eta_dot[3], eta_dot[4]
        T_dot = Tf * fd + Tt * td
        T_ddot = Tf * eta_ddot[3] + Tt * eta_ddot[4] + Tff * fd * fd + 2.0 * Tft * fd * td + Ttt * td * td
        R, T_inv = self._at(eta)[:2]
        omega = T_inv @ eta_dot[3:]
        omega_dot = T_inv @ (eta_ddot[3:] - T_dot @ omega)
        S = skew(omega)
        return self._block(R @ (S @ S + skew(omega_dot)), T_ddot)
