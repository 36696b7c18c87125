"""Continuous-time claims of the paper: the Lyapunov functions (4), (17) and (27) never increase.

The closed loop is integrated finely (RK4, 2 ms) with the law evaluated at every stage, as in the proofs.
"""

import numpy as np
import pytest

from marine_adaptive_control.core.laws import CascadedLaw, Gains
from marine_adaptive_control.core.runner import simulate_continuous
from marine_adaptive_control.vehicles import make_vehicle, rov_6dof
from marine_sim.models import NomotoShipPlant, Rov6DOFPlant, RovSurgePlant, Vessel3DOFPlant

pytestmark = [pytest.mark.offline, pytest.mark.slow]


def speed_ref(n, amp=0.5, w=0.4, base=1.0):
    phase = np.arange(n) * 0.7

    def ref(t):
        s, c = np.sin(w * t + phase), np.cos(w * t + phase)
        return (base + amp * s, amp * w * c, -amp * w * w * s)
    return ref


def pos_ref(n, amp=0.5, w=0.3):
    phase = np.arange(n) * 0.9

    def ref(t):
        a = w * t + phase
        return (amp * np.sin(a), amp * w * np.cos(a), -amp * w ** 2 * np.sin(a), -amp * w ** 3 * np.cos(a))
    return ref


def case(name):
    if name == "rov":
        return make_vehicle("rov_surge"), RovSurgePlant(4.0, 1.0, 1.0), "velocity"
    if name == "ship":
        return make_vehicle("nomoto_ship"), NomotoShipPlant(4.0, 1.0, 1.0), "position"
    if name == "vessel_velocity":
        return make_vehicle("vessel_3dof"), Vessel3DOFPlant(), "velocity"
    if name.startswith("rov6dof"):
        return rov_6dof.spec(), Rov6DOFPlant(), name.split("_")[1]
    return make_vehicle("vessel_3dof"), Vessel3DOFPlant(), "position"


def lyapunov(veh, plant, law, run, ref, theta_true, gains):
    """V of (4)/(17) (velocity) or (27) (position) along the recorded trajectory."""
    V = []
    T = plant.T
    for t, x, th, Th in zip(run["t"], run["x"], run["theta_hat"], run["T_hat"]):
        eta, v, v_dot, u = plant.measure(x)
        out = law.evaluate(th, Th, eta, v, v_dot, u, ref(t), checked=True)
        if law.mode == "velocity":
            e = out.error                                    # ṽ
        else:
            e = veh.kinematics.J_inv(eta) @ out.error        # J⁻¹ s, so sᵀ M_η s = (J⁻¹s)ᵀ M (J⁻¹s)
        val = e @ plant.M @ e + out.u_tilde @ (T * out.u_tilde)
        if law.adaptive:
            th_t = th - theta_true
            val += th_t @ np.linalg.solve(gains.Gamma, th_t) + np.sum((Th - T) ** 2 / gains.alpha)
        V.append(0.5 * val)
    return np.array(V)


@pytest.mark.parametrize("name", ["rov", "ship", "vessel_velocity", "vessel_position", "rov6dof_velocity",
                                  "rov6dof_position"])
@pytest.mark.parametrize("adaptive", [False, True], ids=["known", "adaptive"])
def test_lyapunov_function_does_not_increase(name, adaptive):
    veh, plant, mode = case(name)
    n, p, q = veh.n, veh.p, veh.regressor.q
    gamma = {1: 5.0, 3: 20.0, 6: 1.0}[n]  # the 6-DOF ROV's light roll/pitch inertia makes large Γ stiff for RK4
    gains = Gains.make(n, p, q, K=1.0, K_u=2.0, Gamma=np.eye(q) * gamma, alpha=1.0, lam=0.8)
    law = CascadedLaw(veh, gains, mode=mode, adaptive=adaptive, actuator_model=True, sample_time=None)
    theta_true = np.array([plant.true_parameters[k] for k in veh.parameter_names])
    if adaptive:
        theta0, T0 = 0.5 * theta_true, 0.5 * plant.T
    else:
        theta0, T0 = theta_true, plant.T
    ref = speed_ref(n) if mode == "velocity" else pos_ref(n)
    x0 = plant.initial_state(eta0=np.full(n, 0.3), v0=np.full(n, 0.2), u0=np.full(p, 0.1))
    run = simulate_continuous(plant, law, ref, theta0, T0, duration=12.0, dt=0.004, x0=x0, record_every=5)
    V = lyapunov(veh, plant, law, run, ref, theta_true, gains)
    assert np.all(np.isfinite(V)) and V[0] > 1e-3
    dV = np.diff(V)
    # never increases, up to the integration error (relative 1e-9 of V(0))
    assert dV.max() <= 1e-9 * V[0], f"V increased by {dV.max():.3g} (V0 = {V[0]:.3g})"
    assert V[-1] < V[0]


class _WeightedTimeConstantLaw:
    """The law with T̂̇ = −α g(T̂) ũ u̇_d, g = T̂^power (protection.time_constant_gain_weight), as the
    controller applies it with real sensors (docs/notes/campaign-targets.md, "`typical` and `harsh`", fix 3); everything
    else delegated.
    """

    def __init__(self, law, power):
        self._law, self.power = law, power

    def __getattr__(self, name):
        return getattr(self._law, name)

    def evaluate(self, theta_hat, T_hat, *args, **kwargs):
        from dataclasses import replace

        from marine_adaptive_control.core.protection import time_constant_gain_weight
        out = self._law.evaluate(theta_hat, T_hat, *args, **kwargs)
        return replace(out, T_dot=time_constant_gain_weight(T_hat, self.power) * out.T_dot)


def weighted_time_constant_term(T_hat, T, alpha, power):
    """V_T = Σ ∫_T^T̂ (x − T)/(α x^power) dx in closed form (power 1: (T̂ − T − T ln(T̂/T))/α; 0.5 the shipped)."""
    T_hat, T, alpha = (np.asarray(x, float) for x in (T_hat, T, alpha))
    if power == 0.5:   # (2/3)(T̂^{3/2} − T^{3/2}) − 2T(√T̂ − √T), over α
        return float(np.sum((2.0 / 3.0 * (T_hat ** 1.5 - T ** 1.5) - 2.0 * T * (np.sqrt(T_hat) - np.sqrt(T))) / alpha))
    if power == 1:
        return float(np.sum((T_hat - T - T * np.log(T_hat / T)) / alpha))
    if power == 2:
        return float(np.sum((np.log(T_hat / T) + T / T_hat - 1.0) / alpha))
    raise ValueError(power)


@pytest.mark.parametrize("power", [0.5, 1, 2])
@pytest.mark.parametrize("name", ["rov", "ship"])
def test_weighted_time_constant_gradient_keeps_the_lyapunov_identity(name, power):
    """(22)/(36) with α → α T̂^power: V with V_T = ∫(T̂ − T)/(α T̂^power) dT̂ in place of T̃²/(2α) satisfies
    V̇ = −ṽᵀ(K_v + D)ṽ − ũᵀK_uũ (velocity) / Theorem 2's form (position): never increases.
    """
    veh, plant, mode = case(name)
    n, p, q = veh.n, veh.p, veh.regressor.q
    gains = Gains.make(n, p, q, K=1.0, K_u=2.0, Gamma=np.eye(q) * 5.0, alpha=1.0, lam=0.8)
    law = _WeightedTimeConstantLaw(CascadedLaw(veh, gains, mode=mode, adaptive=True, actuator_model=True,
                                               sample_time=None), power)
    theta_true = np.array([plant.true_parameters[k] for k in veh.parameter_names])
    ref = speed_ref(n) if mode == "velocity" else pos_ref(n)
    x0 = plant.initial_state(eta0=np.full(n, 0.3), v0=np.full(n, 0.2), u0=np.full(p, 0.1))
    run = simulate_continuous(plant, law, ref, 0.5 * theta_true, 0.4 * plant.T, duration=12.0, dt=0.004, x0=x0,
                              record_every=5)
    paper = lyapunov(veh, plant, law, run, ref, theta_true, gains)
    V = paper - np.array([0.5 * np.sum((Th - plant.T) ** 2 / gains.alpha) for Th in run["T_hat"]]) \
        + np.array([weighted_time_constant_term(Th, plant.T, gains.alpha, power) for Th in run["T_hat"]])
    assert np.all(np.isfinite(V)) and V[0] > 1e-3
    assert np.diff(V).max() <= 1e-9 * V[0], f"V increased by {np.diff(V).max():.3g} (V0 = {V[0]:.3g})"
    assert V[-1] < V[0]
    # the closed form is the integral: dV_T/dT̂ = (T̂ − T)/(α T̂^power), zero and minimal at T̂ = T
    for x in (0.3, 0.9, 2.5):
        d = 1e-6
        fd = (weighted_time_constant_term(x + d, 1.0, 2.0, power) - weighted_time_constant_term(x - d, 1.0, 2.0, power))
        assert fd / (2 * d) == pytest.approx((x - 1.0) / (2.0 * x ** power), rel=1e-6, abs=1e-9)
    assert weighted_time_constant_term(1.0, 1.0, 2.0, power) == 0.0
