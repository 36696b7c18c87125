"""The plant's own kinematics (2), η̇ = J(η) v — written here, not shared with the controller's core.

Fossen's conventions: η in NED, v in the body frame FRD; the 6-DOF form uses zyx Euler angles
Θ = (φ, θ, ψ): J(η) = diag(R_z(ψ) R_y(θ) R_x(φ), T(Θ)). The plant needs J only (no inverse or
derivatives), and integrates through pitch ±90° only up to the point where T(Θ) stops existing.
Numpy only.
"""

from __future__ import annotations

import math

import numpy as np


class PlantKinematicsError(ArithmeticError):
    """J(η) does not exist (pitch at ±90°, the Euler-angle singularity)."""


def skew(w):
    """S(w) with S(w) x = w × x, shape (3, 3)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class IdentityJ:
    """J = I_n (the 1-DOF examples: η = surge position or heading ψ)."""

    def __init__(self, n=1):
        self.n = int(n)
        self._eye = np.eye(self.n)

    def J(self, eta):
        return self._eye


class PlanarJ:
    """Horizontal plane η = (x_N, y_E, ψ), v = (u, v, r): J = R_z(ψ)."""

    n = 3

    def J(self, eta):
        c, s = math.cos(eta[2]), math.sin(eta[2])
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class EulerJ:
    """6 DOF, η = (x, y, z, φ, θ, ψ), v = (u, v, w, p, q, r): J = diag(R_z R_y R_x, T(Θ))."""

    n = 6

    @staticmethod
    def rotation(phi, theta, psi):
        """R_zyx = R_z(ψ) R_y(θ) R_x(φ), body → NED, as the product of the three elementary rotations."""
        cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                  math.cos(psi), math.sin(psi))
        rx = np.array([[1.0, 0.0, 0.0], [0.0, cf, -sf], [0.0, sf, cf]])
        ry = np.array([[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]])
        rz = np.array([[cp, -sp, 0.0], [sp, cp, 0.0], [0.0, 0.0, 1.0]])
        return rz @ ry @ rx

    def J(self, eta):
        phi, theta = eta[3], eta[4]
        ct = math.cos(theta)
        if ct == 0.0:
            raise PlantKinematicsError("pitch at ±90°: the Euler-angle rates T(Θ) do not exist")
        cf, sf, tt = math.cos(phi), math.sin(phi), math.tan(theta)
        out = np.zeros((6, 6))
        out[:3, :3] = self.rotation(phi, theta, eta[5])
        out[3:, 3:] = [[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]]  # Θ̇ = T(Θ) ω
        return out
