"""Remark 2/3 with B = I and T = 0 is the adaptive law of Slotine and Li (1987).

Checked against an independent few-line implementation whose regressor is built from the plant's own
M, C, D (linear in the parameters: column j is the dynamics with parameter vector e_j), not from the
package's regressor code.
"""

import numpy as np
import pytest

from marine_adaptive_control.core.kinematics import Identity
from marine_adaptive_control.core.laws import CascadedLaw, Gains
from marine_adaptive_control.core.regressors import NomotoRegressor, Vessel3DOFRegressor
from marine_adaptive_control.core.vehicles import VehicleSpec
from marine_sim.models import Vessel3DOFPlant

pytestmark = pytest.mark.offline

NAMES = Vessel3DOFRegressor.names


def slotine_li_regressor(a, b, v):
    """Y(v, b, a) with Y θ = M a + C(v) b + D b, column by column from the plant model."""
    cols = []
    for j in range(len(NAMES)):
        params = {k: (1.0 if i == j else 0.0) for i, k in enumerate(NAMES)}
        plant = Vessel3DOFPlant.__new__(Vessel3DOFPlant)  # matrices only; M may be singular here
        plant.p_ = params
        M = np.array([[params["m11"], 0, 0], [0, params["m22"], params["m23"]], [0, params["m23"], params["m33"]]])
        D = np.diag([params["d11"], params["d22"], params["d33"]])
        cols.append(M @ a + plant.coriolis(v) @ b + D @ b)
    return np.array(cols).T


def test_velocity_remark2_equals_slotine_li_on_vessel():
    rng = np.random.default_rng(7)
    spec = VehicleSpec("vessel_BI", Vessel3DOFRegressor(), Identity(3), np.eye(3), ("u", "v", "r"),
                       ("X", "Y", "N"), ("Tx", "Ty", "Tn"))
    K, Gamma = np.diag([2.0, 3.0, 1.5]), np.diag(np.linspace(1.0, 7.0, 7))
    law = CascadedLaw(spec, Gains.make(3, 3, 7, K, 1.0, Gamma, 1.0), mode="velocity", adaptive=True,
                      actuator_model=False, sample_time=0.1)
    theta_pkg = theta_ref = rng.uniform(1, 5, 7)
    h = 0.1
    for _k in range(300):
        v, v_d, v_d_dot, v_d_ddot = (rng.normal(size=3) for _ in range(4))
        out = law.evaluate(theta_pkg, np.ones(3), np.zeros(3), v, rng.normal(size=3), rng.normal(size=3),
                           (v_d, v_d_dot, v_d_ddot))
        # Slotine & Li: s = v − v_d, τ = Y â − K s, â̇ = −Γ Yᵀ s
        s = v - v_d
        Y = slotine_li_regressor(v_d_dot, v_d, v)
        tau = Y @ theta_ref - K @ s
        assert np.allclose(out.u_c, tau, atol=1e-10)
        theta_ref = theta_ref - h * Gamma @ Y.T @ s
        theta_pkg = theta_pkg + h * out.theta_dot
        assert np.allclose(theta_pkg, theta_ref, atol=1e-9)


def test_position_remark3_equals_slotine_li_closed_loop():
    """Ship (J = 1) without actuator lag, in closed loop: q̇_r = q̇_d − λq̃, s = q̇ − q̇_r, τ = Y â − K s."""
    spec = VehicleSpec("ship_BI", NomotoRegressor(), Identity(1), np.eye(1), ("yaw",), ("rudder",), ("T",))
    lam, K, G = 0.5, 2.0, np.diag([4.0, 2.0])
    law = CascadedLaw(spec, Gains.make(1, 1, 2, K, 1.0, G, 1.0, lam), mode="position", adaptive=True,
                      actuator_model=False)
    m, d, h, dt = 4.0, 1.0, 0.1, 0.01

    def plant_step(q, qd, tau):  # m q̈ + d q̇ = τ, τ held; RK4
        f = lambda q_, qd_: (qd_, (tau - d * qd_) / m)  # noqa: E731
        for _ in range(int(h / dt)):
            k1 = f(q, qd)
            k2 = f(q + dt / 2 * k1[0], qd + dt / 2 * k1[1])
            k3 = f(q + dt / 2 * k2[0], qd + dt / 2 * k2[1])
            k4 = f(q + dt * k3[0], qd + dt * k3[1])
            q, qd = (q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
                     qd + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]))
        return q, qd

    qa = qb = 0.0
    qda = qdb = 0.0
    tha = thb = np.array([1.0, 0.3])
    for k in range(600):
        t = k * h
        qdes, qdes_d = np.sin(0.3 * t), 0.3 * np.cos(0.3 * t)
        qdes_dd, qdes_ddd = -0.09 * np.sin(0.3 * t), -0.027 * np.cos(0.3 * t)
        # package
        acc_a = 0.0  # accelerations do not enter the T = 0 law's command
        out = law.evaluate(tha, np.ones(1), [qa], [qda], [acc_a], [0.0], ([qdes], [qdes_d], [qdes_dd], [qdes_ddd]))
        tau_a = out.u_c[0]
        tha = tha + h * out.theta_dot
        # reference implementation
        qr_d = qdes_d - lam * (qb - qdes)
        qr_dd = qdes_dd - lam * (qdb - qdes_d)
        s = qdb - qr_d
        Y = np.array([qr_dd, qr_d])
        tau_b = Y @ thb - K * s
        thb = thb - h * G @ Y * s
        assert abs(tau_a - tau_b) < 1e-9
        assert np.allclose(tha, thb, atol=1e-9)
        qa, qda = plant_step(qa, qda, tau_a)
        qb, qdb = plant_step(qb, qdb, tau_b)
