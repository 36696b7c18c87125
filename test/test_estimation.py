"""Acceleration-free operation and the noise-decorrelated adaptation (core.estimation), offline."""

from dataclasses import replace

import numpy as np
import pytest

from marine_adaptive_control.core.estimation import (
    ModelAcceleration,
    align_to_now,
    desired_compensation_rates,
)
from marine_adaptive_control.core.runner import simulate
from marine_adaptive_control.runs import examples
from marine_adaptive_control.runs.assembly import settings_estimator
from marine_adaptive_control.runs.settings import config_dir, load_yaml
from marine_adaptive_control.vehicles import make_vehicle
from marine_sim.models import VESSEL_3DOF_DEFAULTS, Vessel3DOFPlant
from marine_sim.sensors import Channel, SensorSuite

pytestmark = pytest.mark.offline


def settings(example, **changes):
    s = load_yaml(config_dir() / f"{example}.yaml")
    return s.replace(**changes) if changes else s


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_model_acceleration_is_the_plant_acceleration_along_a_noise_free_run(example):
    s = settings(example, duration_s=30.0)
    log = examples.run(s)
    veh = make_vehicle(s.vehicle)
    truth = examples.true_values(s)
    theta = np.array([truth[k] for k in veh.parameter_names])
    est = ModelAcceleration(veh)
    got = np.array([est.estimate(theta, e, v, u) for e, v, u in zip(log["eta"], log["v"], log["u"])])
    np.testing.assert_allclose(got, log["v_dot"], rtol=0, atol=1e-12 * max(1.0, np.abs(log["v_dot"]).max()))
    assert est.lag_s == 0.0


def test_model_acceleration_matches_the_3dof_vessel_with_coupled_inertia():
    plant = Vessel3DOFPlant(**VESSEL_3DOF_DEFAULTS)
    veh = make_vehicle("vessel_3dof")
    theta = np.array([VESSEL_3DOF_DEFAULTS[k] for k in veh.parameter_names])
    rng = np.random.default_rng(1)
    est = ModelAcceleration(veh)
    for _ in range(20):
        x = rng.normal(size=plant.state_size)
        eta, v, v_dot, u = plant.measure(x)
        np.testing.assert_allclose(est.estimate(theta, eta, v, u), v_dot, atol=1e-12)
        np.testing.assert_allclose(est.mass_matrix(theta, v, eta), plant.M, atol=1e-14)


def test_controller_without_accel_sensor_converges_like_with_one():
    # noise-free sensors sampled on read, but no v̇ channel: the controller estimates v̇ itself
    s = settings("ship_heading")
    suite = SensorSuite([Channel("eta"), Channel("v"), Channel("u")], name="no-accel")
    log = simulate(examples.make_plant(s), examples.make_controller(s), examples.make_schedule(s), s.duration_s,
                   sensors=suite)          # the paper's law, v̇ from ModelAcceleration
    summary = examples.summarize_log(s, log)
    assert summary["settling_time_s"]["2%"] is not None and summary["settling_time_s"]["2%"] <= 50.0
    for name, val in summary["final_estimates"].items():
        assert abs(val / examples.true_values(s)[name] - 1.0) < 0.01, (name, val)


def test_align_to_now_predicts_a_held_sample_exactly_for_constant_acceleration():
    s = settings("rov_speed")
    ctrl = examples.make_controller(s)
    v_then, a, tau = np.array([0.7]), np.array([0.4]), 0.075
    _, v, _, u = align_to_now(ctrl, np.zeros(1), v_then, a, np.array([1.0]), {"v": tau, "eta": 0.0, "u": 0.0})
    assert v[0] == pytest.approx(0.7 + 0.4 * tau, abs=1e-15)
    np.testing.assert_array_equal(u, [1.0])


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_desired_regressors_equal_the_paper_rates_on_the_desired_trajectory(example):
    s = settings(example)
    ctrl = examples.make_controller(s)
    law = ctrl.law
    ctrl.reset_reference(np.zeros(1))
    for _ in range(57):                      # move the reference model to a moving point
        ctrl.reference.advance(np.array([0.3 if example == "ship_heading" else 1.2]))
    ref = ctrl.reference.outputs()
    from marine_adaptive_control.core.estimation import desired_state
    eta_d, v_d, v_d_dot = desired_state(law, ref)
    theta, T = ctrl.theta_hat, ctrl.T_hat
    u = np.array([0.3])
    eta = eta_d if law.mode == "position" else np.zeros(1)
    # off the trajectory by a small error: the rates differ only by terms of that error's order
    out = law.evaluate(theta, T, eta, v_d, v_d_dot, u, ref, checked=True)
    th_dot, T_dot, r = desired_compensation_rates(law, theta, T, eta, u, ref, out)
    np.testing.assert_allclose(th_dot, out.theta_dot, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(T_dot, out.T_dot, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r, out.u_d_dot, rtol=1e-12, atol=1e-15)   # on the trajectory, r = u̇_d
    assert np.any(T_dot != 0.0)


def test_far_start_above_the_truth_no_longer_locks_t_hat_at_its_bound():
    # ship from m̂ = 10, d̂ = 3, T̂ = 3 (truth 4, 1, 1), noise-free, the paper's law
    s = settings("ship_heading", initial_estimates={"m": 10.0, "d": 3.0, "T": 3.0})
    finals = {}
    for test, margin in (("predicted", None), ("observed", None), ("predicted", "default")):
        base = settings_estimator(s)
        ctrl = examples.make_controller(s, config=replace(
            base, rate_saturation=test, time_constant_margin=None if margin is None else base.time_constant_margin))
        log = simulate(examples.make_plant(s), ctrl, examples.make_schedule(s), s.duration_s)
        finals[test, margin] = examples.summarize_log(s, log)
    # Under the old Adams–Bashforth hold T̂ overshot to its bound (that loop is unstable for K_u h/T̂ ≥ 1),
    # then the T̂-based rate test |u_c − u| > ṙ_max T̂ flagged almost every sample and froze T̂ there for
    # good (docs/notes/estimates-under-noise.md, "The ship from m̂ = 10"). The exact-ZOH hold
    # (docs/theory/sampled-hold.md) removed the overshoot: with the plain Euler step of (36) the T̂-based test lets the
    # run converge, but it still freezes many samples while T̂ is small (≈ 108 s to 2 %); the observed test, which does
    # not depend on T̂, converges like the default start. The sampled-loop margin on T̂'s step
    # (docs/notes/estimates-under-noise.md, "The `ideal` campaign's failing runs") keeps T̂ from falling that far in the
    # first place, so with it even the T̂-based test converges by 50 s. Since the hold targets the arc-shifted u_d and
    # predicts its increment from the reference model and the arc's mean acceleration (docs/notes/campaign-targets.md),
    # T̂ no longer falls far enough for the T̂-based test to freeze it at all: without the margin it now converges too
    # (48.4 s, was ≈ 108 s), so all three must.
    st = {key: finals[key]["settling_time_s"]["2%"] for key in finals}
    assert st["observed", None] is not None and st["observed", None] <= 50.0, st
    assert st["predicted", None] is not None and st["predicted", None] <= 50.0, st
    assert st["predicted", "default"] is not None and st["predicted", "default"] <= 50.0, st


def test_actuator_observer_predicts_the_held_response_and_filters_noise():
    from marine_adaptive_control.core.estimation import ActuatorObserver
    h, T = 0.1, 0.8
    obs = ActuatorObserver(gain=0.3)
    u, u_c = 0.0, 1.0
    obs.correct(np.array([u]))
    for _ in range(30):                  # exact model, exact measurement: û = u at every sample
        obs.predict(np.array([u_c]), np.array([T]), h)
        u = u_c + (u - u_c) * np.exp(-h / T)
        assert obs.correct(np.array([u]))[0] == pytest.approx(u, abs=1e-12)
    # white measurement noise on a constant u: variance × L/(2 − L)
    rng = np.random.default_rng(0)
    obs = ActuatorObserver(gain=0.3)
    y = []
    for _k in range(20000):
        y.append(obs.correct(np.array([rng.normal()]))[0])
        obs.predict(np.array([0.0]), np.array([1e9]), h)      # T̂ → ∞: û held
    assert np.var(y[100:]) == pytest.approx(0.3 / 1.7, rel=0.05)
    with pytest.raises(ValueError):
        ActuatorObserver(gain=0.0)


def test_position_observer_follows_an_exact_rate_and_filters_the_fix_noise():
    from marine_adaptive_control.core.estimation import PositionObserver
    from marine_adaptive_control.core.kinematics import Identity
    kin = Identity(1, angular=[True])
    h, r = 0.1, 0.05
    obs = PositionObserver(kin, gain=0.3)
    for k in range(200):                 # exact rate and fix: η̂ = η (a ramp through ±π)
        psi = 3.0 + r * k * h
        got = obs.update(np.array([np.angle(np.exp(1j * psi))]), np.array([r]), h)
        assert kin.position_error(got, np.array([psi]))[0] == pytest.approx(0.0, abs=1e-12)
    rng = np.random.default_rng(0)
    obs = PositionObserver(kin, gain=0.3)
    y = [obs.update(rng.normal(0.0, 0.005, 1), np.zeros(1), h)[0] for _ in range(20000)]
    assert np.std(y[100:]) == pytest.approx(0.005 * np.sqrt(0.3 / 1.7), rel=0.05)


def test_rate_observer_prediction_is_stable_for_any_estimate_in_the_box():
    """docs/notes/campaign-targets.md, "T̂ from the actuator channel": the one-DOF rate observer's model step is linearly
    implicit. With m̂ on its floor (0.5) and d̂ far high (34, inside the box) the explicit step's factor (1 − L)(1 − h
    d̂/m̂) has modulus 3.2, and v̂ diverged (fresh seed-10 ship run 199); now v̂ stays between the measurement and the
    model's equilibrium ū/d̂. Against the explicit form, whose divergence this checks too.
    """
    from marine_adaptive_control.core.estimation import RateObserver
    from marine_adaptive_control.runs import assembly
    from marine_adaptive_control.runs.settings import config_dir, load_yaml

    c = assembly.make_controller(load_yaml(config_dir() / "ship_heading.yaml"))
    theta = np.array([0.5, 34.0])
    eta, u = np.zeros(1), np.full(1, 0.3)
    obs = RateObserver(0.5)
    obs.update(np.full(1, 0.05), theta, eta, u, c.acceleration, 0.1)
    for _ in range(200):
        v_hat = obs.update(np.full(1, 0.05), theta, eta, u, c.acceleration, 0.1)
    assert np.all(np.isfinite(v_hat)) and 0.3 / 34.0 - 1e-9 <= v_hat[0] <= 0.05 + 1e-9, v_hat
    v = np.full(1, 0.05)                                       # the explicit step it replaced: diverges
    for _ in range(60):
        pred = v + 0.1 * c.acceleration.estimate(theta, eta, v, u)
        v = pred + 0.5 * (0.05 - pred)
    assert abs(v[0]) > 1e6
