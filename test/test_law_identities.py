"""Pointwise Lyapunov identities of the paper along fine continuous closed loops, with small gains.

Theorem 1 / Lemma 1 (17)/(4):  V̇ = −ṽᵀ(K_v + D(v))ṽ − ũᵀK_uũ,
Theorem 2 (27):                 V̇ = −sᵀK_η s − σᵀD(v)σ − ũᵀK_uũ,  σ = J⁻¹(η)s,
Remarks 1–3 (15), (23), (37):   the same without the ũ terms (no actuator dynamics, u = u_c).

Everything on the right and inside V (ṽ, s, u_d, ũ, D(v)) is computed here from the paper's formulas,
the regressor and the kinematics — not taken from ``core/laws.py`` — and V̇ on the left is a 5-point
finite difference of V along the RK4 trajectory (2 ms), so a wrong term anywhere in the law shows up
as a residual far above the integration error. Small gains keep the other terms from hiding it.
``scripts/mutate_laws.py`` checks that this file catches every listed mutation of the law.
"""

from dataclasses import dataclass

import numpy as np
import pytest

from marine_adaptive_control.core.kinematics import Identity
from marine_adaptive_control.core.laws import ARC_SERIES_BELOW, CascadedLaw, Gains, arc_lead, held_command
from marine_adaptive_control.core.linalg import expm, right_pinv
from marine_adaptive_control.core.reference import ReferenceModel
from marine_adaptive_control.core.regressors import RovSurgeRegressor
from marine_adaptive_control.core.runner import simulate_continuous
from marine_adaptive_control.core.vehicles import VehicleSpec
from marine_adaptive_control.vehicles import make_vehicle
from marine_sim.models import NomotoShipPlant, RovSurgePlant, Vessel3DOFPlant
from marine_sim.models.kinematics import IdentityJ
from marine_sim.models.plants import VehiclePlant

pytestmark = pytest.mark.offline

DT = 0.002
DT_3DOF = 0.001   # the vessel's light yaw makes its loop stiffer
#: Largest accepted |V̇_fd − V̇_closed form| relative to the size of the closed-form terms.
REL_TOL = 1e-6
SMALL = dict(K=0.3, K_u=0.5, gamma=0.5, alpha=0.5, lam=0.4)


# -- a vehicle with a velocity-dependent input matrix B(v) (two surge thrusters) ------------------------
def b_of_v(v):
    """B(v) (1 x 2): thrust efficiency falling with speed, differently for the two thrusters."""
    return np.array([[1.0 + 0.3 * np.sin(v[0]), 0.8 - 0.1 * v[0]]])


def b_dot(v, v_dot):
    return np.array([[0.3 * np.cos(v[0]) * v_dot[0], -0.1 * v_dot[0]]])


@dataclass(frozen=True)
class SpeedDependentB(VehicleSpec):
    def input_matrix(self, v):
        return b_of_v(v)

    def input_matrix_pinv(self, v):
        return right_pinv(b_of_v(v))

    def input_matrix_dot(self, v, v_dot):
        return b_dot(v, v_dot)


class SpeedDependentBPlant(VehiclePlant):
    """m v̇ + d₀|v|v = B(v) u, two first-order thrusters."""

    def __init__(self, m=4.0, d0=1.0, T=(1.0, 0.6)):
        super().__init__([[m]], b_of_v([0.0]), T, IdentityJ(1), {"m": m, "d0": d0})
        self.d0 = d0

    def forces(self, eta, v):
        return self.d0 * np.abs(v) * v

    def acceleration(self, eta, v, u):
        return self._M_inv @ (b_of_v(v) @ u + self.tau_ext - self.forces(eta, v))


class NoActuatorLag:
    """The plant with u = u_c (the Remarks' assumption): state [η, v]."""

    def __init__(self, plant):
        self.plant, self.n = plant, plant.n
        self.state_size = 2 * plant.n
        self.M, self.T = plant.M, np.zeros(plant.p)
        self.true_parameters = plant.true_parameters

    def initial_state(self, eta0, v0):
        return np.concatenate((eta0, v0))

    def measure(self, x):   # the Remarks' laws use neither v̇ nor u for u_c or the adaptation
        n = self.n
        return x[:n].copy(), x[n:].copy(), np.zeros(n), np.zeros(self.plant.p)

    def derivatives(self, x, u_c):
        eta, v = x[:self.n], x[self.n:]
        return np.concatenate((self.plant.kinematics.J(eta) @ v, self.plant.acceleration(eta, v, u_c)))


# -- the paper's quantities, computed independently of core/laws.py -------------------------------------
def paper_terms(veh, law, plant, t, x, th, Th, ref, theta_true, lag):
    """(V, closed-form V̇) at one point of the trajectory."""
    g = law.gains
    K, K_u, Gamma, alpha, lam = g.K, g.K_u, g.Gamma, g.alpha, g.lam
    kin, reg = veh.kinematics, veh.regressor
    if lag:
        eta, v, _, u = plant.measure(x)
    else:
        eta, v = x[:veh.n], x[veh.n:]
        u = None
    r = ref(t)
    B = veh.input_matrix(v)
    Bp = right_pinv(B)
    if law.mode == "velocity":
        v_d, v_d_dot = r[0], r[1]
        e = v - v_d                                               # ṽ
        tau = reg.phi(v_d_dot, v_d, v, eta) @ th - K @ e          # (12)/(19)
        k_term = e @ K @ e
    else:
        eta_d, eta_d_dot, eta_d_ddot = r[0], r[1], r[2]
        J, J_inv = kin.J(eta), kin.J_inv(eta)
        eta_dot = J @ v
        e_eta = kin.position_error(eta, eta_d)                   # η̃
        s = (eta_dot - eta_d_dot) + lam * e_eta                   # (28)
        eta_r_dot = eta_d_dot - lam * e_eta                       # (29)
        v_r = J_inv @ eta_r_dot                                   # (31)
        eta_r_ddot = eta_d_ddot - lam * (eta_dot - eta_d_dot)
        v_r_dot = J_inv @ (eta_r_ddot - kin.J_dot(eta, eta_dot) @ v_r)   # (32)
        tau = reg.phi(v_r_dot, v_r, v, eta) @ th - J.T @ K @ s    # (33)
        e = J_inv @ s                                             # σ = J⁻¹s = v − v_r
        k_term = s @ K @ s
    # σᵀ(C(v) + D(v))σ = σᵀD(v)σ (C skew), from the regressor with the true θ (linear in its 2nd argument)
    z = np.zeros(veh.n)
    d_term = e @ (reg.phi(z, v, v, eta) - reg.phi(z, v - e, v, eta)) @ theta_true
    val = e @ plant.M @ e
    rhs = -k_term - d_term
    scale = abs(k_term) + abs(d_term)
    if law.adaptive:
        th_t = th - theta_true
        val += th_t @ np.linalg.solve(Gamma, th_t)
    if lag:
        u_t = u - Bp @ tau                                        # ũ = u − u_d
        val += u_t @ (plant.T * u_t)
        rhs -= u_t @ K_u @ u_t
        scale += abs(u_t @ K_u @ u_t)
        if law.adaptive:
            val += np.sum((Th - plant.T) ** 2 / alpha)
    return 0.5 * val, rhs, scale


def check_identity(veh, plant, mode, *, adaptive=True, lag=True, K=None, duration=0.6, x0=None, theta0=None,
                   T0=None, ref=None, dt=DT):
    """Integrate the closed loop (RK4, step ``dt``) and check V̇ against the closed form at every point.

    The residual of the correct law is the integration error, O(dt⁴) (measured: 16x smaller per halving
    of dt, ≤ 1e-6 relative at the steps used here).
    """
    n, p, q = veh.n, veh.p, veh.regressor.q
    gains = Gains.make(n, p, q, SMALL["K"] if K is None else K, SMALL["K_u"], np.eye(q) * SMALL["gamma"],
                       SMALL["alpha"], SMALL["lam"])
    law = CascadedLaw(veh, gains, mode=mode, adaptive=adaptive, actuator_model=lag)
    theta_true = np.array([plant.true_parameters[k] for k in veh.parameter_names])
    T_true = plant.T if lag else np.ones(p)
    theta0 = (0.6 * theta_true if adaptive else theta_true) if theta0 is None else theta0
    T0 = (0.6 * T_true if adaptive else T_true) if T0 is None else T0
    if ref is None:
        ref = speed_ref(n) if mode == "velocity" else pos_ref(n)
    run = simulate_continuous(plant, law, ref, theta0, T0, duration=duration, dt=dt, x0=x0)
    rows = [paper_terms(veh, law, plant, t, x, th, Th, ref, theta_true, lag)
            for t, x, th, Th in zip(run["t"], run["x"], run["theta_hat"], run["T_hat"])]
    V, rhs, scale = (np.array(c) for c in zip(*rows))
    dV = (V[:-4] - 8 * V[1:-3] + 8 * V[3:-1] - V[4:]) / (12 * dt)   # 5-point central difference
    resid = np.abs(dV - rhs[2:-2])
    bound = REL_TOL * (scale[2:-2] + 1e-3 * scale.max())
    i = int(np.argmax(resid / bound))
    assert resid[i] <= bound[i], (f"V̇ identity broken at t = {run['t'][i + 2]:.3f} s: finite difference "
                                  f"{dV[i]:.6g}, closed form {rhs[i + 2]:.6g}")
    assert scale.max() > 1e-2   # the terms are not trivially small
    return run, V


def speed_ref(n, amp=0.5, w=0.8, base=1.0):
    phase = np.arange(n) * 0.7

    def ref(t):
        s, c = np.sin(w * t + phase), np.cos(w * t + phase)
        return (base + amp * s, amp * w * c, -amp * w * w * s)
    return ref


def pos_ref(n, amp=0.5, w=0.6):
    phase = np.arange(n) * 0.9

    def ref(t):
        a = w * t + phase
        return (amp * np.sin(a), amp * w * np.cos(a), -amp * w ** 2 * np.sin(a), -amp * w ** 3 * np.cos(a))
    return ref


def start(plant, n, p, lag=True):
    eta0, v0 = np.full(n, 0.3) + 0.1 * np.arange(n), np.full(n, 0.6) - 0.2 * np.arange(n)
    if not lag:
        return NoActuatorLag(plant).initial_state(eta0, v0)
    return plant.initial_state(eta0=eta0, v0=v0, u0=np.full(p, 0.2))


# -- the hold correction: one sample of the exact first-order actuator lands on the target ---------------
@pytest.mark.parametrize("T", [0.1, 1.0, 5.0])
@pytest.mark.parametrize("diag", [True, False], ids=["diagonal_Ku", "full_Ku"])
def test_hold_correction_reaches_the_exact_target(T, diag):
    """u_{k+1} = e^{−h/T}u_k + (1 − e^{−h/T})u_c (exact under the hold) must equal u_d(t_k+h) + ũ(t_k+h) with
    ũ(t_k+h) = Eũ_k − (I − E)K_u⁻¹c, E = exp(−diag(T̂)⁻¹K_u h), and the AB2 prediction of u_d.
    """
    h, p = 0.1, 2
    rng = np.random.default_rng(3)
    K_u = np.array([[2.0, 0.0], [0.0, 0.7]]) if diag else np.array([[2.0, 0.4], [0.4, 0.7]])
    u, u_d, u_d_dot, u_d_dot_prev, c = (rng.normal(size=p) for _ in range(5))
    T_hat = np.array([T, 1.3 * T])
    kw = {"K_u_diag": np.diag(K_u)} if diag else {"K_u": K_u, "K_u_inv": np.linalg.inv(K_u)}
    u_c = held_command(u, u_d_dot, u - u_d, c, T_hat, h, u_d_dot_prev=u_d_dot_prev, **kw)
    a = np.exp(-h / T_hat)
    u_next = a * u + (1 - a) * u_c                                        # (3) under the hold, T = T̂
    E = expm(-h * K_u / T_hat[:, None])
    target = u_d + h * (1.5 * u_d_dot - 0.5 * u_d_dot_prev) + E @ (u - u_d) - (np.eye(p) - E) @ np.linalg.solve(K_u, c)
    np.testing.assert_allclose(u_next, target, rtol=1e-12, atol=1e-12)
    # and it tends to the continuous law u + w as h → 0
    hh = 1e-7
    u_c0 = held_command(u, u_d_dot, u - u_d, c, T_hat, hh, **kw)
    np.testing.assert_allclose(u_c0, u + T_hat * u_d_dot - c - K_u @ (u - u_d), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("x", [1e-5, 0.5 * ARC_SERIES_BELOW, 2.0 * ARC_SERIES_BELOW, 0.02, 0.1, 0.5, 1.0, 2.0])
def test_arc_lead_is_the_held_arc_over_its_chord(x):
    """The actuator under a held u_c moves u(s) = u_c + (u_k − u_c)e^{−s/T}; its mean over the sample is
    u_k + (1/2 + κ)(u_{k+1} − u_k) with κ = ℓ/h (:func:`arc_lead`), κ → x/12 as x = h/T → 0
    (docs/notes/campaign-targets.md).
    """
    h = 0.1
    T = h / x
    u_k, u_c = 0.3, -1.7
    s = np.linspace(0.0, h, 20001)
    arc = u_c + (u_k - u_c) * np.exp(-s / T)
    mean = np.sum((arc[1:] + arc[:-1]) / 2) * (s[1] - s[0]) / h      # trapezoid, error ~1e-10 relative
    kappa = float(arc_lead(np.array([T]), h)[0]) / h
    assert mean == pytest.approx(u_k + (0.5 + kappa) * (arc[-1] - u_k), rel=1e-8, abs=1e-12)
    assert 0.0 < kappa < 0.5 and kappa == pytest.approx(x / 12.0, rel=0.1 + x * x / 10)


def _corner_case(mode):
    """A law whose u_d is the reference's inertia term alone (K = 0, d̂ = 0, Γ ≈ 0 so no Φθ̂̇ off the state)."""
    if mode == "velocity":
        veh = make_vehicle("rov_surge")
        ref_model = ReferenceModel(1, 1.0, 1.0, 0.5, -np.inf, np.inf, 0.1)
        steps = ((0.3, 0), (1.2, 3), (0.6, 30))            # (set-point, from sample): ramps with corners
    else:
        veh = make_vehicle("nomoto_ship")
        ref_model = ReferenceModel(1, 0.5, 1.0, 0.0872665, -np.inf, np.inf, 0.1, angular=[True])
        steps = ((0.0, 0), (0.349, 3), (0.0, 60))
    # λ ≈ 0 in position mode: v̇ then enters u̇_d nowhere, so the mean-acceleration correction is zero here
    law = CascadedLaw(veh, Gains.make(1, 1, 2, 0.0, 1.0, np.diag([1e-12, 1e-12]), 8.0, lam=1e-9), mode=mode,
                      sample_time=0.1, hold_correction=True)
    return law, ref_model, steps


@pytest.mark.parametrize("mode", ["velocity", "position"])
def test_hold_correction_lands_on_the_shifted_target_through_the_reference_corners(mode):
    """With u_d = B⁺Φ(a, ·)θ̂ driven by the reference alone, one exact sample of the actuator (T = T̂) from
    ũ = 0 must land on u_d'(t_k + h) = u_d(t_k + h) − ℓu̇_d(t_k + h) at every sample, the rate limiter's
    corners included: the AB2 extrapolation alone misses there, the reference model's next state does not.
    """
    law, ref_model, steps = _corner_case(mode)
    theta, T_hat, h = np.array([4.0, 0.0]), np.array([0.2]), 0.1
    lead = arc_lead(T_hat, h)
    a_hat = np.exp(-h / T_hat)
    ref_model.reset(np.array([steps[0][0]]))
    eta = np.array([0.1])

    def state(ref):          # ṽ = 0 (velocity) or s = 0 (position), and v̇ = 0: no coupling, no θ̂̇
        if mode == "velocity":
            return eta, ref[0], np.zeros(1)
        return ref[0] + 0.01, ref[1] - 1e-9 * 0.01, np.zeros(1)

    def shifted_u_d(ref, e, vv, vd):
        out = law.evaluate(theta, T_hat, e, vv, vd, np.zeros(1), ref)
        return out.u_d - lead * out.u_d_dot

    ref_prev = prev_dot = None
    worst = 0.0
    for k in range(90):
        sp = np.array([next(val for val, k0 in reversed(steps) if k >= k0)])
        ref = ref_model.outputs()
        ref_next = ref_model.peek(sp)
        e, vv, vd = state(ref)
        u = shifted_u_d(ref, e, vv, vd)                     # ũ' = 0
        out = law.evaluate(theta, T_hat, e, vv, vd, u, ref, u_d_dot_prev=prev_dot, ref_next=ref_next,
                           ref_prev=ref_prev)
        assert np.all(np.abs(out.u_tilde) < 1e-15)
        u_next = a_hat * u + (1 - a_hat) * out.u_c               # (3) under the hold, T = T̂
        if mode == "velocity":
            target = shifted_u_d(ref_next, e, ref_next[0], vd)  # the same frozen state, the next reference
        else:
            target = shifted_u_d(ref_next, e, vv, vd)
        worst = max(worst, float(np.abs(u_next - target).max()))
        ref_prev, prev_dot = ref, out.u_d_dot
        ref_model.advance(sp)
    assert worst < 1e-12


@pytest.mark.parametrize("mode", ["velocity", "position"])
def test_mean_acceleration_correction_is_the_arc_mean_through_the_v_dot_terms(mode):
    """The hold's increment correction for the vehicle's mean acceleration over the arc
    (docs/notes/campaign-targets.md): h (∂u̇_d/∂v̇) M̂⁻¹ ℓu̇_d with, for these scalar examples, ∂u̇_d/∂v̇ = −K_v + d̂₀
    sgn(v)v_d (ROV) or −(m̂λ + K_η) (ship), M̂ = m̂.
    """
    h, K, lam = 0.1, 0.7, 0.3
    theta, T_hat = np.array([3.0, 0.8]), np.array([0.15])
    if mode == "velocity":
        veh, ref = make_vehicle("rov_surge"), (np.array([0.9]), np.array([0.2]), np.array([-0.1]))
        eta, v, v_dot = np.zeros(1), np.array([0.7]), np.array([0.3])
        dudv = -K + theta[1] * np.sign(v[0]) * ref[0][0]
    else:
        veh = make_vehicle("nomoto_ship")
        ref = (np.array([0.2]), np.array([0.05]), np.array([-0.01]), np.array([0.002]))
        eta, v, v_dot = np.array([0.25]), np.array([0.04]), np.array([0.01])
        dudv = -(theta[0] * lam + K)
    law = CascadedLaw(veh, Gains.make(1, 1, 2, K, 1.0, np.eye(2), 8.0, lam=lam), mode=mode, sample_time=h,
                      hold_correction=True)
    out = law.evaluate(theta, T_hat, eta, v, v_dot, np.array([0.1]), ref)
    lead = arc_lead(T_hat, h)
    got = law.mean_acceleration_correction(theta, eta, v, v_dot, ref, np.eye(1), np.eye(1), None, out.u_d_dot, lead)
    np.testing.assert_allclose(got, h * dudv * lead * out.u_d_dot / theta[0], rtol=1e-9, atol=1e-15)


def test_live_gain_change_reaches_the_hold_correction():
    """Replacing ``law.gains`` while running (the controller node's live gains) acts like a fresh law."""
    veh = make_vehicle("rov_surge")
    args = ([2.0, 0.5], [0.4], [0.0], [0.2], [0.1], [0.3], ([1.0], [0.5], [0.0]))
    law = CascadedLaw(veh, Gains.make(1, 1, 2, 1.0, 2.0, np.eye(2), 1.0), sample_time=0.1, hold_correction=True)
    new = Gains.make(1, 1, 2, 1.0, 4.0, np.eye(2), 1.0)
    law.gains = new
    fresh = CascadedLaw(veh, new, sample_time=0.1, hold_correction=True)
    np.testing.assert_array_equal(law.evaluate(*args).u_c, fresh.evaluate(*args).u_c)
    with pytest.raises(ValueError, match="K_u"):
        law.gains = Gains.make(1, 2, 2, 1.0, 4.0, np.eye(2), 1.0)


# -- Theorem 1 / Lemma 1 ---------------------------------------------------------------------------------
@pytest.mark.parametrize("adaptive", [True, False], ids=["theorem1", "lemma1"])
def test_theorem1_identity_rov(adaptive):
    veh, plant = make_vehicle("rov_surge"), RovSurgePlant(4.0, 1.0, 1.0)
    check_identity(veh, plant, "velocity", adaptive=adaptive, x0=start(plant, 1, 1))


def test_theorem1_identity_vessel():
    veh, plant = make_vehicle("vessel_3dof"), Vessel3DOFPlant()
    check_identity(veh, plant, "velocity", x0=start(plant, 3, 4), duration=0.4, dt=DT_3DOF)


def test_theorem1_identity_with_velocity_dependent_input_matrix():
    veh = SpeedDependentB("rov_bv", RovSurgeRegressor(), Identity(1), b_of_v([0.0]), ("surge",), ("a", "b"),
                          ("T_a", "T_b"))
    plant = SpeedDependentBPlant()
    check_identity(veh, plant, "velocity", x0=start(plant, 1, 2))


# -- Theorem 2 -------------------------------------------------------------------------------------------
def test_theorem2_identity_ship():
    veh, plant = make_vehicle("nomoto_ship"), NomotoShipPlant(4.0, 1.0, 1.0)
    check_identity(veh, plant, "position", x0=start(plant, 1, 1))


@pytest.mark.parametrize("adaptive", [True, False], ids=["theorem2", "known"])
def test_theorem2_identity_vessel(adaptive):
    """3 DOF: J(ψ) a rotation, J⁻¹ ≠ J, J̇ ≠ 0 — every J term of (28)–(36) matters."""
    veh, plant = make_vehicle("vessel_3dof"), Vessel3DOFPlant()
    check_identity(veh, plant, "position", adaptive=adaptive, x0=start(plant, 3, 4), duration=0.4,
                   dt=DT_3DOF)


# -- Remarks 1–3: (15), (23), (37) -----------------------------------------------------------------------
@pytest.mark.parametrize("adaptive", [False, True], ids=["remark1_eq15", "remark2_eq23"])
def test_remarks_1_2_identity(adaptive):
    veh, plant = make_vehicle("rov_surge"), RovSurgePlant(4.0, 1.0, 1.0)
    check_identity(veh, NoActuatorLag(plant), "velocity", adaptive=adaptive, lag=False,
                   x0=start(plant, 1, 1, lag=False))


def test_remark3_identity_eq37():
    veh, plant = make_vehicle("vessel_3dof"), Vessel3DOFPlant()
    check_identity(veh, NoActuatorLag(plant), "position", lag=False, x0=start(plant, 3, 4, lag=False),
                   duration=0.4, dt=DT_3DOF)


# -- "global asymptotic stability is guaranteed even for K_v = 0" (after Lemma 1) ------------------------
def test_stable_with_zero_velocity_gain():
    veh, plant = make_vehicle("rov_surge"), RovSurgePlant(4.0, 1.0, 1.0)
    ref = speed_ref(1, amp=0.3, w=0.3)
    run, V = check_identity(veh, plant, "velocity", adaptive=False, K=0.0, duration=1.2, x0=start(plant, 1, 1),
                            ref=ref)
    assert np.all(np.diff(V) <= 1e-12 * V[0])
    # and the tracking error goes to zero with K_v = 0 (damping D(v) alone): 40 s, coarser step
    n, p, q = 1, 1, 2
    gains = Gains.make(n, p, q, 0.0, SMALL["K_u"], np.eye(q), 1.0)
    law = CascadedLaw(veh, gains, mode="velocity", adaptive=False)
    long = simulate_continuous(plant, law, ref, [4.0, 1.0], [1.0], duration=40.0, dt=0.02,
                               x0=start(plant, 1, 1), record_every=50)
    v_err = [abs(plant.measure(x)[1][0] - ref(t)[0][0]) for t, x in zip(long["t"], long["x"])]
    assert v_err[0] > 0.2 and max(v_err[-5:]) < 0.01 * v_err[0]


# -- the decreasing adaptation gain of real-sensor profiles (core/protection.GainDecay, docs/notes/campaign-targets.md,
# "The estimator's variance") --
class _DecayingGainLaw:
    """The law with Γ(t) = γ(t)Γ, α(t) = γ(t)α. ``how``: "law" (``CascadedLaw.adaptation_gain``, as the
    controller does), or a wrong law: "after" (the rates multiplied after the law, so u̇_d's Φθ̂̇ is the
    rate of the constant Γ), "theta" (γ on θ̂̇ only). ``clock``: the reference, which the runner asks
    right before it evaluates the law.
    """

    def __init__(self, law, decay, clock, how):
        self._law, self.decay, self.clock, self.how = law, decay, clock, how

    def __getattr__(self, name):
        return getattr(self._law, name)

    def evaluate(self, *args, **kwargs):
        from dataclasses import replace
        g = float(self.decay.factor(self.clock.t))
        self._law.adaptation_gain = 1.0 if self.how == "after" else g
        out = self._law.evaluate(*args, **kwargs)
        if self.how == "after":
            return replace(out, theta_dot=g * out.theta_dot, T_dot=g * out.T_dot)
        if self.how == "theta":
            return replace(out, T_dot=out.T_dot / g)
        return out


class _Clock:
    def __init__(self, ref):
        self._ref, self.t = ref, 0.0

    def __call__(self, t):
        self.t = t
        return self._ref(t)


def _decaying_gain_residual(veh, plant, mode, how, dt=DT, duration=0.6, decay=None):
    """The largest |V̇_s,fd − closed form| / bound for V_s = V_track + V_θ/γ(t), closed form (paper's V̇) +
    (d/dt γ⁻¹)V_θ, V_θ = ½θ̃ᵀΓ⁻¹θ̃ + Σ T̃²/(2α); γ falls from t = 0 to 1/4 at 0.6 s.
    """
    from marine_adaptive_control.core.protection import GainDecay
    n, p, q = veh.n, veh.p, veh.regressor.q
    gains = Gains.make(n, p, q, SMALL["K"], SMALL["K_u"], np.eye(q) * SMALL["gamma"], SMALL["alpha"], SMALL["lam"])
    decay = GainDecay(0.0, 0.2, 0.2) if decay is None else decay
    clock = _Clock(speed_ref(n) if mode == "velocity" else pos_ref(n))
    law = _DecayingGainLaw(CascadedLaw(veh, gains, mode=mode, adaptive=True, actuator_model=True), decay, clock, how)
    theta_true = np.array([plant.true_parameters[k] for k in veh.parameter_names])
    run = simulate_continuous(plant, law, clock, 0.6 * theta_true, 0.6 * plant.T, duration=duration, dt=dt,
                              x0=start(plant, n, p))
    rows, V_theta = [], []
    for t, x, th, Th in zip(run["t"], run["x"], run["theta_hat"], run["T_hat"]):
        rows.append(paper_terms(veh, law, plant, t, x, th, Th, clock, theta_true, True))
        V_theta.append(0.5 * (th - theta_true) @ np.linalg.solve(gains.Gamma, th - theta_true)
                       + 0.5 * np.sum((Th - plant.T) ** 2 / gains.alpha))
    V, rhs, scale = (np.array(c) for c in zip(*rows))
    V_theta, t = np.array(V_theta), run["t"]
    V_s = V - V_theta + V_theta / decay.factor(t)
    rhs_s = rhs + decay.inverse_rate(t) * V_theta
    scale_s = scale + decay.inverse_rate(t) * V_theta
    dV = (V_s[:-4] - 8 * V_s[1:-3] + 8 * V_s[3:-1] - V_s[4:]) / (12 * dt)
    resid = np.abs(dV - rhs_s[2:-2])
    bound = REL_TOL * (scale_s[2:-2] + 1e-3 * scale_s.max())
    assert scale_s.max() > 1e-2
    return float(np.max(resid / bound))


@pytest.mark.parametrize("name", ["rov", "ship"])
def test_decaying_adaptation_gain_identity(name):
    """Γ(t) = γ(t)Γ, α(t) = γ(t)α (the real-sensor profiles' gain decay, set in the law through
    ``adaptation_gain``): V_s = V_track + V_θ/γ satisfies V̇_s = (Theorem 1's / 2's V̇) + (d/dt γ⁻¹)V_θ
    pointwise. Two wrong laws break it: the rates scaled after the law (u̇_d then carries the constant-Γ
    Φθ̂̇), and γ on θ̂̇ alone.
    """
    if name == "rov":
        veh, plant, mode = make_vehicle("rov_surge"), RovSurgePlant(4.0, 1.0, 1.0), "velocity"
    else:
        veh, plant, mode = make_vehicle("nomoto_ship"), NomotoShipPlant(4.0, 1.0, 1.0), "position"
    assert _decaying_gain_residual(veh, plant, mode, "law") <= 1.0
    assert _decaying_gain_residual(veh, plant, mode, "after") > 100.0
    assert _decaying_gain_residual(veh, plant, mode, "theta") > 100.0
