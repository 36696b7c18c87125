"""Actuator limits, projection and anti-windup (core/protection.py) and the plant's physical limits."""

from dataclasses import replace

import numpy as np
import pytest

from marine_adaptive_control.core.errors import GainError
from marine_adaptive_control.core.protection import ActuatorLimits, ParameterBounds, project_rate, projected_step
from marine_adaptive_control.runs.assembly import settings_estimator
from marine_adaptive_control.runs.examples import make_controller, make_plant, run
from marine_adaptive_control.runs.settings import config_dir, load_yaml
from marine_sim.models import NomotoShipPlant

pytestmark = pytest.mark.offline


def test_projection_zeroes_only_outward_rates():
    x = np.array([0.0, 1.0, 0.5, 0.0])
    lo, hi = np.zeros(4), np.ones(4)
    r = project_rate(x, np.array([-1.0, 1.0, -1.0, 1.0]), lo, hi)
    assert r.tolist() == [0.0, 0.0, -1.0, 1.0]
    x2, used = projected_step(x, np.array([-1.0, 1.0, -10.0, 0.3]), 0.1, lo, hi)
    assert np.all((x2 >= lo) & (x2 <= hi)) and x2[2] == 0.0 and abs(x2[3] - 0.03) < 1e-15


def test_limits_clip_and_flag_saturation():
    lim = ActuatorLimits.make(2, lower=[-1, -1], upper=[1, 1], rate=[0.5, 10.0])
    uc, sat = lim.apply(np.array([2.0, 0.2]), np.array([0.0, 0.0]), np.array([1.0, 1.0]))
    assert uc.tolist() == [1.0, 0.2] and sat.tolist() == [True, False]
    uc, sat = lim.apply(np.array([0.9, 0.2]), np.array([0.0, 0.0]), np.array([1.0, 1.0]))
    assert sat.tolist() == [True, False]     # |u_c − u|/T = 0.9 > rate 0.5
    with pytest.raises(GainError):
        ActuatorLimits.make(1, lower=1.0, upper=-1.0)
    with pytest.raises(GainError):
        ParameterBounds.make(2, 1, T_lower=0.0)


def test_plant_obeys_rudder_magnitude_and_rate_limits():
    lim = ActuatorLimits.make(1, lower=-0.61, upper=0.61, rate=0.0873)
    plant = NomotoShipPlant(4.0, 1.0, 1.0, limits=lim)
    x = plant.initial_state()
    us = []
    for k in range(300):
        x = plant.propagate(x, [5.0 if k < 150 else -5.0], 0.1)  # far beyond the limits
        us.append(x[2])
    us = np.array(us)
    assert us.max() <= 0.61 + 1e-12 and us.min() >= -0.61 - 1e-12
    assert np.abs(np.diff(us)).max() <= 0.0873 * 0.1 + 1e-12
    assert us.max() > 0.6  # and it does get there


def test_saturation_freezes_adaptation_and_projection_holds_bounds():
    s = load_yaml(config_dir() / "ship_heading.yaml")
    # a set-point far away: the rudder saturates in the turn
    s = s.replace(duration_s=60.0, reference=s.reference.__class__(
        **{**s.reference.__dict__, "rate_limit": (1.0,), "schedule_values": (0.0, 2.5, 0.0, -2.5)}))
    ctrl = make_controller(s)
    plant = make_plant(s)
    x = plant.initial_state()
    frozen = 0
    for _k in range(600):
        eta, v, v_dot, u = plant.measure(x)
        th, Th = ctrl.theta_hat.copy(), ctrl.T_hat.copy()
        out = ctrl.step(eta, v, v_dot, u, [2.5])
        assert abs(out.u_c[0]) <= 0.6108652 + 1e-12
        if ctrl.adaptation_frozen:
            frozen += 1
            assert np.array_equal(th, ctrl.theta_hat) and np.array_equal(Th, ctrl.T_hat)
        assert ctrl.bounds.contains(ctrl.theta_hat, ctrl.T_hat)
        x = plant.propagate(x, out.u_c, 0.1)
    assert frozen > 10


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_protections_do_not_slow_the_paper_examples(example):
    """The shipped limits, projection, anti-windup and excitation gate cost no convergence time."""
    from marine_adaptive_control.runs.examples import summarize_log

    s = load_yaml(config_dir() / f"{example}.yaml")
    protected = summarize_log(s, run(s))
    bare = s.replace(limits=s.limits.__class__(), adaptation=s.adaptation.__class__())
    unprotected = summarize_log(bare, run(bare))
    for tol in ("5%", "2%", "1%"):
        assert protected["settling_time_s"][tol] is not None
        assert protected["settling_time_s"][tol] <= unprotected["settling_time_s"][tol] + 1e-9, tol
    for name, val in protected["final_estimates"].items():
        assert abs(val / unprotected["final_estimates"][name] - 1.0) < 1e-3


def test_law_output_is_immutable_and_protect_is_pure():
    import dataclasses

    from marine_adaptive_control.core.laws import CascadedLaw, Gains, LawOutput
    from marine_adaptive_control.core.protection import protect
    from marine_adaptive_control.vehicles import make_vehicle
    law = CascadedLaw(make_vehicle("rov_surge"), Gains.make(1, 1, 2, 1.0, 2.0, np.eye(2), 1.0), sample_time=0.1,
                      hold_correction=True)
    out = law.evaluate([2.0, 0.5], [0.4], [0.0], [0.2], [0.1], [0.0], ([1.0], [0.5], [0.0]))
    assert isinstance(out, LawOutput)
    with pytest.raises(dataclasses.FrozenInstanceError):
        out.u_c = np.zeros(1)
    before = {f.name: getattr(out, f.name).copy() for f in dataclasses.fields(out)}
    lim = ActuatorLimits.make(1, lower=-0.1, upper=0.1)
    bounds = ParameterBounds.make(2, 1, theta_lower=[1.0, 0.1], T_lower=0.05)
    prot = protect(out, np.zeros(1), np.array([1.0, 0.5]), np.array([0.4]), 0.1, lim, bounds, scale=0.5)
    for name, value in before.items():                      # the law's output is untouched
        assert np.array_equal(getattr(out, name), value), name
    assert prot.saturated.tolist() == [True] and prot.frozen
    assert abs(prot.output.u_c[0]) == 0.1 and not prot.output.theta_dot.any() and not prot.output.T_dot.any()
    free = protect(out, np.zeros(1), np.array([1.0, 0.5]), np.array([0.4]), 0.1, ActuatorLimits.make(1), bounds,
                   scale=0.5)
    assert not free.frozen and np.allclose(free.output.T_dot, 0.5 * out.T_dot)
    assert np.array_equal(free.output.u_c, out.u_c)
    # projection: θ̂_1 sits on its lower bound, so an outward rate is zeroed there
    assert (free.theta_next >= bounds.theta_lower).all()
    assert free.output.theta_dot[0] == (0.0 if out.theta_dot[0] < 0 else 0.5 * out.theta_dot[0])
    with pytest.raises(GainError, match="sample_time"):
        CascadedLaw(make_vehicle("rov_surge"), law.gains, hold_correction=True)


def test_gain_decay_factor_and_its_inverse_rate():
    """γ(t_a) = max(γ_min, 1/(1 + max(0, t_a − t₀)/τ)) and d(1/γ)/dt_a = 1/τ exactly while γ falls."""
    from marine_adaptive_control.core.protection import GainDecay
    d = GainDecay(10.0, 20.0, 0.25)
    t = np.array([0.0, 10.0, 30.0, 50.0, 70.0, 80.0, 1e6])
    np.testing.assert_allclose(d.factor(t), [1.0, 1.0, 0.5, 1 / 3, 0.25, 0.25, 0.25], rtol=1e-15)
    assert isinstance(float(d.factor(5.0)), float) and d.factor(5.0) == 1.0
    np.testing.assert_array_equal(d.inverse_rate(np.array([5.0, 11.0, 60.0, 71.0])), [0.0, 0.05, 0.05, 0.0])
    # the finite difference of 1/γ is the inverse rate inside each piece
    for x in (20.0, 45.0):
        assert (1 / d.factor(x + 1e-4) - 1 / d.factor(x - 1e-4)) / 2e-4 == pytest.approx(d.inverse_rate(x))
    for bad in [dict(delay_s=-1.0), dict(time_s=0.0), dict(time_s=float("inf")), dict(floor=0.0),
                dict(floor=1.5), dict(delay_s=float("nan"))]:
        kw = dict(delay_s=10.0, time_s=20.0, floor=0.25) | bad
        with pytest.raises(GainError):
            GainDecay(**kw)


def test_gain_decay_counts_only_the_time_spent_adapting():
    """The controller's t_a grows by h per sample the excitation gate lets through, and γ(t_a) reaches the law."""
    from marine_adaptive_control.core.protection import GainDecay
    s = load_yaml(config_dir() / "ship_heading.yaml")
    ctrl = make_controller(s, config=replace(settings_estimator(s), gain_decay=GainDecay(0.0, 1.0, 0.1)))
    steps, excited = 0, 0
    for k in range(40):
        set_point = np.array([0.0 if k < 20 else 0.5])    # still, then a heading step: the gate opens
        ctrl.step(np.zeros(1), np.zeros(1), None, np.zeros(1), set_point)
        steps += 1
        excited += ctrl.excited
    assert 0 < excited < steps
    assert ctrl.adaptation_time == pytest.approx(excited * ctrl.h)
    assert ctrl.law.adaptation_gain == pytest.approx(float(ctrl.gain_decay.factor((excited - 1) * ctrl.h)))


def test_theta_filter_loop_scale_bounds_lambda_tau_at_the_cap():
    """docs/notes/campaign-targets.md, "Runs on a bound": θ̂'s rates × min(1, c/(λ̂τ_θ)), λ̂ = γ tr(K_b⁻¹F[Φ]ΓF[Φ]ᵀ): the
    capped loop has λ̂τ_θ = c exactly, a slower one is unchanged, and λ̂ bounds the true loop rate λ_max(ΓΦᵀ(K_b + D)⁻¹Φ)
    for any D ≥ 0.
    """
    from marine_adaptive_control.core.protection import theta_filter_loop_scale
    h, tau, cap = 0.1, 1.5, 0.5
    beta = -np.expm1(-h / tau)
    phi, Gamma, K = np.array([[0.3, 0.2]]), np.diag([100.0, 50.0]), np.array([[2.0]])
    lam = 0.5 * (100.0 * 0.09 + 50.0 * 0.04) / 2.0                        # γ Σ Γ_jj φ_j² / k by hand
    scale = theta_filter_loop_scale(phi, Gamma, K, 0.5, beta, h, cap)
    assert scale < 1.0 and scale * lam * tau == pytest.approx(cap, rel=1e-12)
    assert theta_filter_loop_scale(1e-3 * phi, Gamma, K, 0.5, beta, h, cap) == 1.0     # a slow loop: unchanged
    assert theta_filter_loop_scale(phi, Gamma, K, 0.5, 1.0, h, cap) == 1.0              # no filter: no cap
    assert theta_filter_loop_scale(phi, Gamma, np.zeros((1, 1)), 0.5, beta, h, cap) == 1.0   # K = 0: off
    # the damping ratio the cap keeps: τs² + s + λ at λτ = 1/2 has ζ = 1/√2
    roots = np.roots([tau, 1.0, cap / tau])
    np.testing.assert_allclose(-roots.real / np.abs(roots), 1 / np.sqrt(2), rtol=1e-12)
    rng = np.random.default_rng(3)
    for _ in range(50):                                   # n = 3, full Γ and K_b: the bound and the identity
        n, q = 3, 4
        Phi = rng.normal(size=(n, q))
        A = rng.normal(size=(q, q))
        G = A @ A.T + 0.1 * np.eye(q)
        B = rng.normal(size=(n, n))
        Kb = B @ B.T + 0.5 * np.eye(n)
        C = rng.normal(size=(n, n))
        D = C @ C.T * rng.uniform(0.0, 3.0)
        lam_hat = float(np.trace(np.linalg.solve(Kb, Phi @ G @ Phi.T)))
        lam_true = np.max(np.linalg.eigvals(G @ Phi.T @ np.linalg.solve(Kb + D, Phi)).real)
        assert lam_true <= lam_hat * (1 + 1e-12)
        s = theta_filter_loop_scale(Phi, G, Kb, 1.0, beta, h, cap)
        assert s == pytest.approx(min(1.0, cap / (lam_hat * tau)), rel=1e-12)


def test_saturation_error_model_is_zero_without_saturation_and_solves_its_equations():
    """core/protection.saturation_error_step (docs/notes/campaign-targets.md, "A second held-out stream"): no clipping
    (Δ = 0) from z = 0 stays exactly 0, so the paper's laws are untouched; a constant Δ drives z to the equilibrium of
    M̂ż_s = −Kz_s + z_u, T̂ż_u = −K_u z_u − z_s + Δ (z_u = Δ/(K_u + 1/K), z_s = z_u/K); for small h the steps follow the
    ODE's exact solution to O(h); the (N,) form of the batch core gives the single form's bits.
    """
    from marine_adaptive_control.core.protection import saturation_error_step

    M, K, K_u, T, h = 4.0, 2.0, 3.0, 0.7, 0.1
    z = (0.0, 0.0)
    for _ in range(50):
        z = saturation_error_step(*z, 0.0, M, K, K_u, T, h)
    assert z == (0.0, 0.0)
    delta = 0.3
    for _ in range(2000):
        z = saturation_error_step(*z, delta, M, K, K_u, T, h)
    z_u = delta / (K_u + 1.0 / K)
    assert z == pytest.approx((z_u / K, z_u), rel=1e-12)
    # the ODE from rest for 1 s, A = [[−K/M, 1/M], [−1/T, −K_u/T]], input Δ/T on ż_u
    A = np.array([[-K / M, 1.0 / M], [-1.0 / T, -K_u / T]])
    w, V = np.linalg.eig(A)
    expA = (V @ np.diag(np.exp(w * 1.0)) @ np.linalg.inv(V)).real
    exact = np.linalg.solve(A, (expA - np.eye(2)) @ np.array([0.0, delta / T]))
    errs = []
    for hh in (0.01, 0.001):
        z = (0.0, 0.0)
        for _ in range(int(round(1.0 / hh))):
            z = saturation_error_step(*z, delta, M, K, K_u, T, hh)
        errs.append(np.abs(np.array(z) - exact).max())
    assert errs[1] < 0.2 * errs[0] and errs[1] < 1e-3 * np.abs(exact).max(), errs
    rng = np.random.default_rng(3)
    zs, zu, d, Ms, Ts = (rng.uniform(0.1, 2.0, 5) for _ in range(5))
    batch = saturation_error_step(zs, zu, d, Ms, K, K_u, Ts, h)
    for i in range(5):
        one = saturation_error_step(zs[i], zu[i], d[i], Ms[i], K, K_u, Ts[i], h)
        assert (batch[0][i], batch[1][i]) == one


def test_saturation_error_model_is_refused_on_a_multi_dof_vehicle():
    from marine_adaptive_control.runs.examples import make_controller as make

    s = load_yaml(config_dir() / "vessel_position.yaml")
    with pytest.raises(GainError, match="one-DOF vehicles"):
        make(s, config=replace(settings_estimator(s), saturation_error_model=True))
    assert make(s).saturation_error_model is False
