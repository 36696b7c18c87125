"""The BlueROV2 Heavy plant of von Benzon et al. 2022 (:mod:`marine_vehicle_data.bluerov2_heavy`).

Written out from the model (Fossen, Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed.
2021: the 6-DOF rigid body and hydrodynamic terms for a diagonal M,
r_g = 0 and the centre of buoyancy r_b = (0, 0, z_b)), not from the controller's regressor:

    M = M_RB + M_A = diag(m + X_u̇', m + Y_v̇', m + Z_ẇ', I_x + K_ṗ', I_y + M_q̇', I_z + N_ṙ')
    C(v) = C_RB(v) + C_A(v),   C_RB = [[0, −m S(v₁)], [−m S(v₁), −S(I_o v₂)]],
                               C_A  = [[0, −S(A₁₁ v₁)], [−S(A₁₁ v₁), −S(A₂₂ v₂)]]
    D(v) = diag(d_l) + diag(d_q) diag(|v|)              (linear plus quadratic damping, [vB22])
    g(η) = [ (W−B) sθ, −(W−B) cθ sφ, −(W−B) cθ cφ, −z_b B cθ sφ, −z_b B sθ, 0 ]  (restoring, submerged)

with the primes denoting the magnitudes of [vB22]'s Table A1; M_RB, M_A and C_RB, C_A are kept
separate (as the model has them), and the thrust mapping is computed component by component from the
thruster layout (:func:`marine_sim.models.thrust.thrust_matrix`). Actuators: the first-order lag
T u̇ + u = u_c with the asymmetric magnitude limits and rate limit of the T200 class (the ``limits``
argument; :data:`T200_LIMITS` gives the data's values). Numpy and :mod:`marine_vehicle_data` only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from marine_vehicle_data import bluerov2_heavy as data

from .kinematics import EulerJ, skew
from .plants import VehiclePlant, _split_params
from .thrust import thrust_matrix

#: Default true values (θ of [vB22] and T = 0.05 s per thruster).
DEFAULTS = dict(data.DATA.true_values)


@dataclass(frozen=True)
class T200Limits:
    """Per-thruster magnitude and rate limits (arrays (p,)), the shape :class:`VehiclePlant` expects."""

    lower: np.ndarray
    upper: np.ndarray
    rate: np.ndarray


#: The data's T200 limits: reverse −40.2 N, forward 50.0 N, 500 N/s (see the data module's sources).
T200_LIMITS = T200Limits(np.full(data.DATA.p, data.U_MIN_N), np.full(data.DATA.p, data.U_MAX_N),
                         np.full(data.DATA.p, data.RATE_MAX_N_PER_S))


def _cross(a, b):
    """A × b for two 3-vectors (faster than ``np.cross`` at this size)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class BlueROV2HeavyPlant(VehiclePlant):
    """BlueROV2 Heavy, 6 DOF, eight thrusters (see the module docstring).

    Keyword arguments: any of the parameter or time-constant names of the data (``m1`` … ``bg_w``,
    ``T_thruster1`` …), plus ``substeps`` and ``limits``. The total inertias ``m1 … m6`` are split into
    the rigid body of [vB22] (m = 13.5 kg on all three axes, I_x, I_y, I_z) and added mass M_A = M − M_RB,
    so that C_RB (one m for the three axes) and C_A keep the model's structure for any ``m1 … m6``.
    """

    def __init__(self, **params):
        kw, p = _split_params(params, DEFAULTS, data.DATA.name)
        total = np.array([p[f"m{i}"] for i in range(1, 7)])
        self._rigid = np.array([data.MASS] * 3 + list(data.INERTIA))   # diag(M_RB): m, m, m, I_x, I_y, I_z
        self._added = total - self._rigid                             # diag(M_A) = M − M_RB
        B = thrust_matrix(data.DATA.thrusters, data.DATA.dof_names)    # (X, Y, Z, K, M, N) per thruster
        super().__init__(np.diag(total), B, [p[k] for k in data.DATA.time_constant_names], EulerJ(), p, **kw)
        self.d_lin = np.array([p[f"dl{i}"] for i in range(1, 7)])
        self.d_quad = np.array([p[f"dq{i}"] for i in range(1, 7)])
        self.w_minus_b = float(p["w_minus_b"])
        self.bg_w = float(p["bg_w"])

    def coriolis(self, v):
        """C(v) = C_RB(v) + C_A(v), shape (6, 6)."""
        v1, v2 = v[:3], v[3:]
        C = np.zeros((6, 6))
        # C_RB with r_g = 0: m is the same on the three translational axes.
        m = self._rigid[0]
        C[:3, 3:] = -m * skew(v1)
        C[3:, :3] = -m * skew(v1)
        C[3:, 3:] = -skew(self._rigid[3:] * v2)
        # C_A for a diagonal added-mass matrix.
        a1 = skew(self._added[:3] * v1)
        C[:3, 3:] += -a1
        C[3:, :3] += -a1
        C[3:, 3:] += -skew(self._added[3:] * v2)
        return C

    def damping(self, v):
        """D(v) = diag(d_l + d_q |v|), shape (6, 6)."""
        return np.diag(self.d_lin + self.d_quad * np.abs(v))

    def restoring(self, eta):
        """g(η) (6,) of a submerged vehicle with r_g = 0, r_b = (0, 0, z_b): W − B and z_g W − z_b B = ``bg_w``."""
        phi, theta = eta[3], eta[4]
        cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
        wb, bg = self.w_minus_b, self.bg_w
        return np.array([wb * st, -wb * ct * sf, -wb * ct * cf, bg * ct * sf, bg * st, 0.0])

    def forces(self, eta, v):
        """C(v)v + D(v)v + g(η), the same terms as :meth:`coriolis`, :meth:`damping` and :meth:`restoring`
        but with C(v)v written as cross products (−S(a) b = b × a), which is ~5x cheaper per RK4 stage:

            C_RB(v)v = [v₂ × m v₁; v₁ × m v₁ + v₂ × I_o v₂] = [m v₂ × v₁; v₂ × I_o v₂],
            C_A(v)v  = [v₂ × A₁₁v₁; v₁ × A₁₁v₁ + v₂ × A₂₂v₂].
        """
        v1, v2 = v[:3], v[3:]
        m = self._rigid[0]
        a1 = self._added[:3] * v1
        top = _cross(v2, m * v1 + a1)                                    # C_RB + C_A, rows 1–3
        bottom = _cross(v1, a1) + _cross(v2, (self._rigid[3:] + self._added[3:]) * v2)   # rows 4–6
        return (np.concatenate((top, bottom)) + (self.d_lin + self.d_quad * np.abs(v)) * v
                + self.restoring(eta))                                     # C(v)v + D(v)v + g(η)
