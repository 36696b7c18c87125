"""The adaptive law with direction-dependent thruster gains (46)/(55): docs/theory/nonlinear-actuator.md.

* V̇ identity (64)/(65): along fine continuous closed loops (RK4, small gains), V of (58) is differenced
  (5-point) and compared with −ṽᵀ(K_v + D)ṽ − ũᵀK_uũ (velocity) or −sᵀK_ηs − σᵀDσ − ũᵀK_uũ (position),
  everything on the right and in V computed here from the paper's formulas, the regressor and the plant —
  not from core/nonlinear_actuator.py. The runs cross both thrust directions.
* Reduction: with k̂⁺ = k̂⁻ = 1 the law is Theorem 1/2's (20)/(22) and (34)/(36) (CascadedLaw's output).
* Convergence of every estimate in a persistently exciting continuous run.
* Mutations of the law's source are caught by the identity.
"""

import sys
import types
from pathlib import Path

import numpy as np
import pytest

import marine_adaptive_control.core.nonlinear_actuator as nla
from marine_adaptive_control.core.laws import CascadedLaw, Gains
from marine_adaptive_control.core.linalg import right_pinv
from marine_adaptive_control.core.runner import simulate_continuous
from marine_adaptive_control.vehicles import make_vehicle
from marine_sim.models import RovSurgePlant, Vessel3DOFPlant
from marine_sim.models.nonlinear_actuators import AsymmetricActuatorPlant, AsymmetricThrusters

pytestmark = pytest.mark.offline

DT = 0.002
DT_3DOF = 0.001
REL_TOL = 1e-6
SMALL = {"K": 0.3, "K_u": 0.5, "gamma": 0.5, "alpha": 0.5, "beta": 0.1, "lam": 0.4}
#: Known lower bound of every thruster gain, the projection floor (66).
K_MIN = 0.3
#: T200 ratio of reverse to forward thrust, 4.1/5.1 kgf (marine_sim.models.nonlinear_actuators).
REVERSE_RATIO = 4.1 / 5.1


def make_case(name, branch="command"):
    """(vehicle spec, plant, true θ, true T, true k⁺, true k⁻)."""
    veh = make_vehicle(name)
    if name == "rov_surge":
        base = RovSurgePlant(4.0, 1.0, 1.0)
        T, k_f = np.array([1.0]), np.array([1.0])
    else:
        base = Vessel3DOFPlant()
        T, k_f = base.T.copy(), np.array([1.0, 1.1, 0.9, 1.2])
    k_r = REVERSE_RATIO * k_f
    plant = AsymmetricActuatorPlant(base, AsymmetricThrusters(T, k_f, k_r, veh.p, branch))
    theta = np.array([base.true_parameters[k] for k in veh.parameter_names])
    return veh, plant, theta, T, k_f, k_r


def make_law(veh, mode, branch, module=nla, gains=None, beta=None, **kw):
    n, p, q = veh.n, veh.p, veh.regressor.q
    g = gains or Gains.make(n, p, q, SMALL["K"], SMALL["K_u"], np.eye(q) * SMALL["gamma"], SMALL["alpha"],
                            SMALL["lam"])
    ag = module.ActuatorGains.make(p, SMALL["beta"] if beta is None else beta, k_min=K_MIN)
    return module.NonlinearActuatorLaw(veh, g, ag, mode=mode, branch=branch, **kw)


# -- the paper's quantities and (58), computed independently of core/nonlinear_actuator.py ---------------
def desired(veh, gains, mode, eta, v, th, r):
    """(u_d of (19)/(33), e = ṽ or σ = J⁻¹(η)s, the K term ṽᵀK_vṽ or sᵀK_ηs)."""
    K, lam, kin, reg = gains.K, gains.lam, veh.kinematics, veh.regressor
    Bp = right_pinv(veh.input_matrix(v))
    if mode == "velocity":
        e = v - r[0]                                              # ṽ
        tau = reg.phi(r[1], r[0], v, eta) @ th - K @ e            # (19)
        return Bp @ tau, e, e @ K @ e
    J, J_inv = kin.J(eta), kin.J_inv(eta)
    eta_dot = J @ v
    e_eta = kin.position_error(eta, r[0])                         # η̃
    s = (eta_dot - r[1]) + lam * e_eta                            # (28)
    v_r = J_inv @ (r[1] - lam * e_eta)                            # (29), (31)
    v_r_dot = J_inv @ (r[2] - lam * (eta_dot - r[1]) - kin.J_dot(eta, eta_dot) @ v_r)   # (32)
    tau = reg.phi(v_r_dot, v_r, v, eta) @ th - J.T @ K @ s        # (33)
    return Bp @ tau, J_inv @ s, s @ K @ s                         # σ = J⁻¹s


def lyapunov_terms(veh, gains, beta, mode, plant, x, th, act, r, truth):
    """(V (58), closed-form V̇ (64)/(65), scale of its terms) at one point."""
    theta_true, T, k_f, k_r = truth
    K_u, Gamma, alpha, reg, p = gains.K_u, gains.Gamma, gains.alpha, veh.regressor, veh.p
    eta, v, _, u = plant.measure(x)
    u_d, e, k_term = desired(veh, gains, mode, eta, v, th, r)
    z = np.zeros(veh.n)
    d_term = e @ (reg.phi(z, v, v, eta) - reg.phi(z, v - e, v, eta)) @ theta_true   # σᵀD(v)σ (C skew)
    u_t = u - u_d                                                 # ũ = u − u_d
    T_hat, kf_hat, kr_hat = act[:p], act[p:2 * p], act[2 * p:]
    th_t = th - theta_true
    V = 0.5 * (e @ plant.M @ e + u_t @ (T * u_t) + th_t @ np.linalg.solve(Gamma, th_t)
               + np.sum((T_hat - T) ** 2 / alpha) + np.sum((kf_hat - k_f) ** 2 / beta)
               + np.sum((kr_hat - k_r) ** 2 / beta))              # (58)
    ku_term = u_t @ K_u @ u_t
    return V, -k_term - d_term - ku_term, abs(k_term) + abs(d_term) + abs(ku_term)


def speed_ref(n, amp=0.4, w=2.0, base=0.05, phase0=1.2):
    phase = phase0 + np.arange(n) * 0.7

    def ref(t):
        s, c = np.sin(w * t + phase), np.cos(w * t + phase)
        return (base + amp * s, amp * w * c, -amp * w * w * s)
    return ref


def pos_ref(n, amp=0.2, w=2.0, phase0=1.2):
    phase = phase0 + np.arange(n) * 0.9

    def ref(t):
        a = w * t + phase
        return (amp * np.sin(a), amp * w * np.cos(a), -amp * w ** 2 * np.sin(a), -amp * w ** 3 * np.cos(a))
    return ref


#: Per vehicle and mode: reference amplitude, frequency and phase, RK4 step, run length. The references are
#: fast enough for the thrust demand to change sign within the run; the ROV's position loop then needs a
#: finer step (at 2 ms its O(dt⁴) integration error exceeds REL_TOL where V̇ is small).
SETUP = {("rov_surge", "velocity"): {"amp": 0.15, "w": 4.0, "phase0": 0.0, "dt": DT, "duration": 1.0},
         ("rov_surge", "position"): {"amp": 0.15, "w": 4.0, "phase0": 0.0, "dt": DT / 4, "duration": 1.0},
         ("vessel_3dof", "velocity"): {"amp": 0.1, "w": 3.0, "phase0": 0.0, "dt": DT_3DOF, "duration": 0.6},
         ("vessel_3dof", "position"): {"amp": 0.1, "w": 3.0, "phase0": 0.0, "dt": DT_3DOF, "duration": 0.6}}


def start(veh, gains, mode, plant, ref, theta0, offset=0.1):
    """Initial state: η, v off the reference; u = u_d(0) + offset·(±1 alternating), so ũ(0) is modest."""
    n, p = veh.n, veh.p
    eta0, v0 = np.full(n, 0.1) + 0.05 * np.arange(n), np.full(n, 0.2) - 0.15 * np.arange(n)
    u_d, _, _ = desired(veh, gains, mode, eta0, v0, theta0, ref(0.0))
    return plant.initial_state(eta0=eta0, v0=v0, u0=u_d + offset * (-1.0) ** np.arange(p))


def initial_estimates(theta, T, k_f, k_r):
    """θ̂ 40 % low, T̂ 40 % low, k̂⁺ 30 % low, k̂⁻ 30 % high (so k̂⁻ > k̂⁺: swapped branches show)."""
    return 0.6 * theta, np.concatenate((0.6 * T, 0.7 * k_f, 1.3 * k_r))


def switches(law, plant, run, ref):
    """Per recorded interval j → j+1: does any actuator change branch (sign of u_c or of u), or v sign?
    Also the branch signs (N, p).
    """
    signs = []
    for t, x, th, act in zip(run["t"], run["x"], run["theta_hat"], run["T_hat"]):
        eta, v, v_dot, u = plant.measure(x)
        u_c = law.evaluate(th, act, eta, v, v_dot, u, ref(t)).u_c
        branch = u_c >= 0.0 if law.branch == "command" else u >= 0.0
        signs.append(np.concatenate((branch, v >= 0.0)))      # v: the kink of |v| in D(v) (ROV)
    signs = np.array(signs)
    return np.any(signs[1:] != signs[:-1], axis=1), signs[:, :law.vehicle.p]


def check_identity(name, mode, branch="command", module=nla):
    """Integrate the closed loop and check V̇ (finite difference of (58)) against (64)/(65) pointwise.

    The field is not smooth where an actuator changes branch (a kink of κ for the command rule, a jump
    for the state rule), so the few 5-point stencils that straddle a switch are left out (≤ 10 % of the
    points, asserted); both branches must occur in the run.
    """
    veh, plant, theta, T, k_f, k_r = make_case(name, branch)
    law = make_law(veh, mode, branch, module=module)
    cfg = SETUP[name, mode]
    dt = cfg["dt"]
    ref = (speed_ref if mode == "velocity" else pos_ref)(veh.n, amp=cfg["amp"], w=cfg["w"], phase0=cfg["phase0"])
    theta0, act0 = initial_estimates(theta, T, k_f, k_r)
    run = simulate_continuous(plant, law, ref, theta0, act0, duration=cfg["duration"], dt=dt,
                              x0=start(veh, law.gains, mode, plant, ref, theta0))
    truth = (theta, T, k_f, k_r)
    rows = [lyapunov_terms(veh, law.gains, SMALL["beta"], mode, plant, x, th, act, ref(t), truth)
            for t, x, th, act in zip(run["t"], run["x"], run["theta_hat"], run["T_hat"])]
    V, rhs, scale = (np.array(c) for c in zip(*rows))
    dV = (V[:-4] - 8 * V[1:-3] + 8 * V[3:-1] - V[4:]) / (12 * dt)   # 5-point central difference at 2..N-3
    sw, signs = switches(nla.NonlinearActuatorLaw(veh, law.gains, law.actuator_gains, mode=mode, branch=branch),
                         plant, run, ref)
    N = len(V)
    keep = np.array([not sw[max(0, i - 3):min(N - 1, i + 3)].any() for i in range(2, N - 2)])
    assert np.any(signs.any(axis=0) & ~signs.all(axis=0)), "the run must use both thrust directions"
    assert keep.mean() >= 0.9, f"too many branch switches: {keep.mean():.2f} of the points kept"
    resid = np.abs(dV - rhs[2:-2])[keep]
    bound = (REL_TOL * (scale[2:-2] + 1e-3 * scale.max()))[keep]
    i = int(np.argmax(resid / bound))
    assert resid[i] <= bound[i], (f"V̇ identity broken: finite difference {dV[keep][i]:.6g}, "
                                  f"closed form {rhs[2:-2][keep][i]:.6g} (ratio {resid[i] / bound[i]:.3g})")
    assert scale.max() > 1e-2
    return run, V


# -- the V̇ identity (64)/(65) --------------------------------------------------------------------------
@pytest.mark.parametrize("branch", ["command", "state"])
@pytest.mark.parametrize("mode", ["velocity", "position"])
def test_identity_rov_surge(mode, branch):
    check_identity("rov_surge", mode, branch)


@pytest.mark.parametrize("mode,branch", [("velocity", "command"), ("position", "command"), ("velocity", "state")])
def test_identity_vessel_four_thrusters(mode, branch):
    """3 DOF, p = 4 > n: B⁺ ≠ B⁻¹, J(ψ) a rotation (position mode), four thrusters with their own gains."""
    check_identity("vessel_3dof", mode, branch)


def test_projection_in_the_loop_only_lowers_vdot():
    """(66) active along a continuous loop: k̂⁻ starts on the floor k_min just below the true k⁻ and is held
    there while (62) would lower it; V̇ ≤ (64) everywhere, strictly below it where the projection acts, and
    k̂⁻ never leaves [k_min, ∞) by more than one RK4 step's worth. Stencils at branch switches or at
    projection on/off (the rate jumps) are left out.
    """
    veh, plant, theta, T, k_f, k_r = make_case("rov_surge")
    k_min = 0.97 * k_r[0]
    law = nla.NonlinearActuatorLaw(veh, Gains.make(1, 1, 2, SMALL["K"], SMALL["K_u"], np.eye(2) * SMALL["gamma"],
                                                   SMALL["alpha"]),
                                   nla.ActuatorGains.make(1, SMALL["beta"], k_min=k_min), mode="velocity")
    cfg = SETUP["rov_surge", "velocity"]
    ref = speed_ref(1, amp=cfg["amp"], w=cfg["w"], phase0=cfg["phase0"])
    theta0 = 0.6 * theta
    act0 = np.concatenate((0.6 * T, 1.3 * k_f, [k_min]))
    dt = cfg["dt"]
    run = simulate_continuous(plant, law, ref, theta0, act0, duration=cfg["duration"], dt=dt,
                              x0=start(veh, law.gains, "velocity", plant, ref, theta0))
    truth = (theta, T, k_f, k_r)
    rows = [lyapunov_terms(veh, law.gains, SMALL["beta"], "velocity", plant, x, th, act, ref(t), truth)
            for t, x, th, act in zip(run["t"], run["x"], run["theta_hat"], run["T_hat"])]
    V, rhs, scale = (np.array(c) for c in zip(*rows))
    dV = (V[:-4] - 8 * V[1:-3] + 8 * V[3:-1] - V[4:]) / (12 * dt)
    k_r_hat = run["T_hat"][:, 2]
    held = []                                             # (66) acting: on the floor, (62) pointing down
    for t, x, th, act in zip(run["t"], run["x"], run["theta_hat"], run["T_hat"]):
        eta, v, v_dot, u = plant.measure(x)
        out = law.evaluate(th, act, eta, v, v_dot, u, ref(t))
        held.append(act[2] <= k_min and SMALL["beta"] * out.u_tilde[0] * out.chi_reverse[0] < 0.0)
    held = np.array(held)
    sw, _ = switches(law, plant, run, ref)
    jumps = sw | (held[1:] != held[:-1])
    N = len(V)
    keep = np.array([not jumps[max(0, i - 3):min(N - 1, i + 3)].any() for i in range(2, N - 2)])
    bound = REL_TOL * (scale[2:-2] + 1e-3 * scale.max())
    assert keep.mean() >= 0.8
    assert np.all((dV - rhs[2:-2])[keep] <= bound[keep])              # V̇ ≤ (64)
    acting = keep & held[2:-2]
    assert acting.sum() >= 20, "the projection must act in the run"
    assert np.all((dV - rhs[2:-2])[acting] < -100 * bound[acting])     # strictly below where it acts
    assert k_r_hat.min() >= k_min - 1e-3 * k_min


# -- forward = reverse gain: Theorem 1/2 exactly -----------------------------------------------------------
def random_point(veh, mode, rng):
    n, p, q = veh.n, veh.p, veh.regressor.q
    ref = tuple(rng.normal(size=n) for _ in range(3 if mode == "velocity" else 4))
    return (rng.uniform(0.5, 2.0, q), rng.uniform(0.2, 1.5, p), rng.normal(size=n) * 0.5, rng.normal(size=n),
            rng.normal(size=n), rng.normal(size=p) * 3.0, ref)


@pytest.mark.parametrize("branch", ["command", "state"])
@pytest.mark.parametrize("name,mode", [("rov_surge", "velocity"), ("nomoto_ship", "position"),
                                       ("vessel_3dof", "velocity"), ("vessel_3dof", "position")])
def test_symmetric_unit_gains_are_theorems_1_and_2(name, mode, branch):
    """k̂⁺ = k̂⁻ = 1: u_c, θ̂̇, T̂̇ are (20)–(22) / (34)–(36) bit for bit; k̂̇⁺ + k̂̇⁻ = βũu_c (one symmetric
    gain's update); with known gains (no adaptation) k̂̇± = 0. Equal gains k ≠ 1: u_c = (20)/k.
    """
    veh = make_vehicle(name)
    law = make_law(veh, mode, branch)
    known = make_law(veh, mode, branch, adapt_gains=False)
    paper = CascadedLaw(veh, law.gains, mode=mode, adaptive=True, actuator_model=True)
    rng = np.random.default_rng(7)
    p = veh.p
    for _ in range(20):
        th, T_hat, eta, v, v_dot, u, ref = random_point(veh, mode, rng)
        ref_out = paper.evaluate(th, T_hat, eta, v, v_dot, u, ref)
        for lw in (law, known):
            out = lw.evaluate(th, np.concatenate((T_hat, np.ones(p), np.ones(p))), eta, v, v_dot, u, ref)
            np.testing.assert_array_equal(out.u_c, ref_out.u_c)
            np.testing.assert_array_equal(out.theta_dot, ref_out.theta_dot)
            np.testing.assert_array_equal(out.T_dot[:p], ref_out.T_dot)
        np.testing.assert_allclose(out.T_dot[p:], 0.0)
        out = law.evaluate(th, np.concatenate((T_hat, np.ones(p), np.ones(p))), eta, v, v_dot, u, ref)
        np.testing.assert_allclose(out.T_dot[p:2 * p] + out.T_dot[2 * p:], SMALL["beta"] * ref_out.u_tilde * out.u_c,
                                   rtol=1e-14, atol=1e-14)
        k = rng.uniform(0.5, 2.0, p)
        out = law.evaluate(th, np.concatenate((T_hat, k, k)), eta, v, v_dot, u, ref)
        np.testing.assert_allclose(out.u_c, ref_out.u_c / k, rtol=1e-14, atol=1e-14)


def test_symmetric_unit_gain_plant_is_the_first_order_lag():
    """The plant with k⁺ = k⁻ = 1 is (3): same derivatives as the paper's plant."""
    base = Vessel3DOFPlant()
    rng = np.random.default_rng(1)
    for branch in ("command", "state"):
        plant = AsymmetricActuatorPlant(base, AsymmetricThrusters(base.T, 1.0, 1.0, base.p, branch))
        for _ in range(10):
            x, u_c = rng.normal(size=base.state_size), rng.normal(size=base.p)
            np.testing.assert_allclose(plant.derivatives(x, u_c), base.derivatives(x, u_c), rtol=1e-14, atol=1e-14)


# -- the plant's actuator --------------------------------------------------------------------------------
@pytest.mark.parametrize("branch", ["command", "state"])
def test_steady_state_thrust_is_asymmetric(branch):
    """Held command ±0.5 for 20 T: thrust k⁺·0.5 forward, k⁻·0.5 reverse (T200: 5.1 / 4.1 kgf)."""
    thr = AsymmetricThrusters.t200(1, branch)
    plant = AsymmetricActuatorPlant(RovSurgePlant(), thr)
    for u_c, k in ((0.5, thr.k_forward[0]), (-0.5, thr.k_reverse[0])):
        x = plant.initial_state(u0=[-0.3 * k * np.sign(u_c)])      # start on the other branch
        x = plant.propagate(x, [u_c], 20 * thr.T[0])
        assert x[2] == pytest.approx(k * u_c, rel=1e-6)
    assert thr.k_reverse[0] / thr.k_forward[0] == pytest.approx(4.1 / 5.1)
    assert thr.k_forward[0] == pytest.approx(50.01, abs=0.01)


def test_plant_and_law_reject_bad_input():
    with pytest.raises(ValueError, match="T"):
        AsymmetricThrusters([0.1, -0.1], 1.0, 1.0, 2)
    with pytest.raises(ValueError, match="branch"):
        AsymmetricThrusters(0.1, 1.0, 1.0, 1, branch="speed")
    with pytest.raises(ValueError, match="actuators"):
        AsymmetricActuatorPlant(RovSurgePlant(), AsymmetricThrusters(0.1, 1.0, 1.0, 2))
    veh = make_vehicle("rov_surge")
    with pytest.raises(ValueError, match="branch"):
        make_law(veh, "velocity", "speed")
    with pytest.raises(ValueError, match="beta_forward"):
        nla.ActuatorGains.make(1, 0.0, k_min=K_MIN)
    with pytest.raises(ValueError, match="k_min"):
        nla.ActuatorGains.make(1, 1.0, k_min=0.0)
    law = make_law(veh, "velocity", "command")
    args = ([4.0, 1.0], [0.0], [0.5], [0.0], [0.2], ([1.0], [0.0], [0.0]))
    with pytest.raises(ValueError, match="actuator parameters"):
        law.evaluate(args[0], [1.0, 1.0], *args[1:])
    with pytest.raises(ValueError, match="non-finite"):
        law.evaluate(args[0], [1.0, np.nan, 1.0], *args[1:])
    # k̂ at or below zero (only from outside the projection): inverted as k_min, the command stays finite
    out = law.evaluate(args[0], [1.0, 0.0, -1.0], *args[1:])
    assert np.all(np.isfinite(out.u_c)) and out.u_c[0] == pytest.approx(out.nu[0] / K_MIN)


def test_projection_keeps_gains_above_the_floor():
    """(66): at k̂ ≤ k_min a decreasing rate is zeroed, an increasing one kept; above k_min nothing changes."""
    k_hat = np.array([K_MIN, K_MIN, 0.5 * K_MIN, 2 * K_MIN])
    rate = np.array([-1.0, 1.0, -2.0, -3.0])
    np.testing.assert_array_equal(nla.project_rate(k_hat, rate, K_MIN), [0.0, 1.0, 0.0, -3.0])


# -- convergence under persistent excitation -------------------------------------------------------------
def test_estimates_converge_under_persistent_excitation():
    """ROV surge, every parameter unknown (m, d₀, T, k⁺, k⁻; started 40 %/30 % off): a two-sine speed reference
    around zero (both thrust directions, rich enough for five parameters). Continuous loop, RK4 25 ms.
    Measured: all within 1 % from 80 s on (0.83 % at 80 s), 0.04 % at 120 s.
    """
    veh, plant, theta, T, k_f, k_r = make_case("rov_surge")
    gains = Gains.make(1, 1, 2, 1.0, 2.0, np.eye(2) * 4.0, 2.0)
    law = make_law(veh, "velocity", "command", gains=gains, beta=2.0)
    w, a = np.array([0.5, 1.3]), np.array([0.6, 0.3])

    def ref(t):
        s, c = np.sin(w * t), np.cos(w * t)
        return (np.array([0.05 + a @ s]), np.array([a @ (w * c)]), np.array([-a @ (w * w * s)]))

    theta0, act0 = initial_estimates(theta, T, k_f, k_r)
    run = simulate_continuous(plant, law, ref, theta0, act0, duration=120.0, dt=0.025, x0=plant.initial_state(),
                              record_every=40)
    truth = np.concatenate((theta, T, k_f, k_r))
    err = np.abs(np.hstack((run["theta_hat"], run["T_hat"])) / truth - 1.0)
    late = run["t"] >= 80.0
    assert err[0].max() == pytest.approx(0.4)
    assert err[late].max() < 0.01, f"largest relative error after 80 s: {err[late].max(axis=0)}"
    assert err[-1].max() < 2e-3
    v_err = abs(run["x"][-1, 1] - ref(run["t"][-1])[0][0])
    assert v_err < 1e-3


# -- mutations of the law are caught ---------------------------------------------------------------------
SOURCE = Path(nla.__file__).read_text()
MUTATIONS = {
    "flip_forward_gain_update": ("ag.beta_forward * out.u_tilde * chi_f", "-ag.beta_forward * out.u_tilde * chi_f"),
    "drop_reverse_regressor": ("return np.maximum(u_c, 0.0), np.minimum(u_c, 0.0)",
                               "return np.maximum(u_c, 0.0), 0.0 * u_c"),
    "swap_branches_in_inversion": ("np.maximum(nu, 0.0) / k_f + np.minimum(nu, 0.0) / k_r",
                                   "np.maximum(nu, 0.0) / k_r + np.minimum(nu, 0.0) / k_f"),
    "regressor_at_demand_not_command": ("gain_regressor(u_c, u, self.branch)", "gain_regressor(nu, u, self.branch)"),
    "state_rule_multiplies": ("return nu / np.where(u >= 0.0, k_f, k_r)", "return nu * np.where(u >= 0.0, k_f, k_r)"),
    "drop_T_update": ("act_dot = np.concatenate((out.T_dot, ", "act_dot = np.concatenate((0.0 * out.T_dot, "),
}
MUTATION_CASE = {"state_rule_multiplies": "state"}


def mutant(name, monkeypatch):
    """The law module with one mutation, registered in sys.modules for the test's duration (dataclasses)."""
    old, new = MUTATIONS[name]
    assert SOURCE.count(old) == 1, f"mutation {name}: the original line is not in the source once"
    mod = types.ModuleType(f"{nla.__name__}_mutant_{name}")
    mod.__package__ = nla.__package__
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    exec(compile(SOURCE.replace(old, new), nla.__file__, "exec"), mod.__dict__)  # noqa: S102 (our own source, mutated)
    return mod


@pytest.mark.parametrize("name", sorted(MUTATIONS))
def test_mutation_is_caught_by_the_identity(name, monkeypatch):
    """Each mutant of core/nonlinear_actuator.py breaks the V̇ identity on the ROV velocity loop."""
    with pytest.raises(AssertionError, match="V̇ identity broken"):
        check_identity("rov_surge", "velocity", MUTATION_CASE.get(name, "command"), module=mutant(name, monkeypatch))


# -- the sampled form (zero-order hold) ------------------------------------------------------------------
def test_sampled_command_lands_each_thruster_on_the_hold_target():
    """Command rule with k̂ = k, T̂ = T: over one held sample the lag (55) ends exactly at the target of the
    sampled paper law, u_{k+1} = u_k + (ν − u_k)(1 − e^{−h/T}) with ν the held command of (59) — the thrust
    the hold must deliver — whichever direction each thruster turns. RK4 of the plant: 1e-9 agreement.
    """
    veh, plant, theta, T, k_f, k_r = make_case("vessel_3dof")
    h = 0.05
    law = make_law(veh, "position", "command", sample_time=h, hold_correction=True)
    rng = np.random.default_rng(5)
    act = np.concatenate((T, k_f, k_r))
    signs = set()
    for _ in range(20):
        x = np.concatenate((rng.normal(0, 1, 3), rng.normal(0, 0.3, 3), rng.normal(0, 2, 4)))
        eta, v, v_dot, u = plant.measure(x)
        ref = tuple(rng.normal(0, 0.5, 3) for _ in range(4))
        out = law.evaluate(theta, act, eta, v, v_dot, u, ref, u_d_dot_prev=rng.normal(0, 1, 4))
        u_next = plant.split(plant.propagate(x, out.u_c, h))[2]
        expected = u + (out.nu - u) * -np.expm1(-h / T)
        np.testing.assert_allclose(u_next, expected, rtol=1e-9, atol=1e-9)
        signs.update(np.sign(out.u_c).tolist())
    assert signs >= {-1.0, 1.0}       # both thrust directions met

