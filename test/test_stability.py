"""The sampled-loop stability bounds of core/stability.py against real sampled closed loops (core.runner)."""

import math

import numpy as np
import pytest

from marine_adaptive_control.core.controller import SampledController
from marine_adaptive_control.core.laws import CascadedLaw, Gains
from marine_adaptive_control.core.reference import ReferenceModel, SetpointSchedule
from marine_adaptive_control.core.runner import simulate
from marine_adaptive_control.core.stability import (
    actuator_multiplier,
    envelope_kwargs,
    gain_violations,
    max_actuator_gain,
)
from marine_adaptive_control.runs.examples import make_controller
from marine_adaptive_control.vehicles import make_vehicle
from marine_sim.models import NomotoShipPlant

pytestmark = pytest.mark.offline

H = 0.1


def check_settings(s, **overrides):
    """gain_violations for a config, with the vehicle bounds derived from it (as a live check would)."""
    veh = make_vehicle(s.vehicle)
    n, p, q = veh.n, veh.p, veh.regressor.q
    g = s.gains

    def per(x, k):
        return list(x) * k if len(x) == 1 else list(x)
    gains = Gains.make(n, p, q, np.diag(per(overrides.get("k", g.k), n)),
                       np.diag(per(overrides.get("k_u", g.k_u), p)),
                       np.diag(per(overrides.get("gamma", g.gamma), q)), per(overrides.get("alpha", g.alpha), p), g.lam)
    ctrl = make_controller(s)
    rate, acc = ctrl.reference.bounds()
    r = s.reference
    kw = envelope_kwargs(veh.regressor, s.mode, per(s.adaptation.theta_min, q), rate, acc, per(r.lower, n),
                         per(r.upper, n))
    assert bool(kw) == (n == 1)     # the paper examples carry a scalar inertia; the vessel's is a matrix
    return gain_violations(gains, s.sample_time, min(s.adaptation.T_min), max(s.adaptation.T_max),
                           hold_correction=s.hold_compensation, **kw)


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading", "vessel_velocity", "vessel_position"])
def test_shipped_gains_pass(example, example_settings):
    assert check_settings(example_settings(example)) == []


@pytest.mark.parametrize("k_u", [15.0, 20.0, 50.0])
def test_destabilising_actuator_gains_are_refused(k_u, example_settings):
    reasons = check_settings(example_settings("rov_speed"), k_u=[k_u])
    assert len(reasons) == 1 and reasons[0].startswith("K_u") and "need K_u <" in reasons[0]


def test_huge_adaptation_gain_is_refused_with_the_numbers(example_settings):
    reasons = check_settings(example_settings("rov_speed"), gamma=[1e6])
    assert len(reasons) == 1 and reasons[0].startswith("Gamma") and "> 1" in reasons[0]
    reasons = check_settings(example_settings("rov_speed"), k=[10.0])
    assert len(reasons) == 1 and reasons[0].startswith("K:")


def test_closed_forms():
    # plain hold: K_u < 2/(1 − e^{−h/T_min})
    assert max_actuator_gain(H, 0.2, 5.0, hold_correction=False) == pytest.approx(2 / (1 - math.exp(-0.5)))
    # hold correction at T̂ = T: ũ_{k+1} = e^{−K_u h/T} ũ_k, stable for any K_u
    for T in (0.05, 0.1, 1.0, 5.0):
        assert actuator_multiplier(1e3, H, T, T) == pytest.approx(math.exp(-1e3 * H / T), abs=1e-12)
    # no mismatch limit below T̂/T = 2 (r < 2)
    assert max_actuator_gain(H, 0.1, 5.0, mismatch=1.9) == math.inf
    # matrix and closed-form paths agree
    K = np.array([[3.0, 0.5], [0.5, 2.0]])
    m = actuator_multiplier(K, H, [0.3, 0.3], [0.9, 0.9])
    w, V = np.linalg.eigh(K)
    r = (1 - math.exp(-H / 0.3)) / (1 - math.exp(-H / 0.9))
    assert m == pytest.approx(np.max(np.abs(1 - r * (1 - np.exp(-w * H / 0.9)))), rel=1e-9)
    assert gain_violations(Gains.make(1, 1, 2, 1.0, 3.0, np.eye(2), 1.0), H, 0.0, 1.0) != []


def rate_loop(K_u, T, T_hat, hold_correction, duration=30.0):
    """Known-parameter yaw-rate loop of the Nomoto ship (Theorem 1's law on v = r, K_v = 0, θ̂ = θ, T̂ held at
    ``T_hat``) at 10 Hz; returns max |ũ| in the first and the last 5 s.

    With K_v = 0 and a linear plant, u̇_d does not depend on ũ, so the actuator loop is exactly the
    analysed map (plus the weak −Bᵀṽ coupling).
    """
    veh = make_vehicle("nomoto_ship")
    gains = Gains.make(1, 1, 2, 0.0, K_u, np.diag([1.0, 1.0]), 1.0)
    law = CascadedLaw(veh, gains, adaptive=False, sample_time=H, hold_correction=hold_correction)
    ref = ReferenceModel(1, 1.0, 1.0, 0.5, -np.inf, np.inf, H)
    ctrl = SampledController(law, ref, [4.0, 1.0], [T_hat])
    sched = SetpointSchedule([0.0, 5.0], [1.0, 0.5], repeat_period=10.0)
    log = simulate(NomotoShipPlant(4.0, 1.0, T), ctrl, sched, duration, diverge_at=1e8)
    ut = np.abs(log["u_tilde"][:, 0])
    return float(ut[:50].max()), float(ut[-50:].max()) if len(ut) > 250 else math.inf


@pytest.mark.parametrize("T,T_hat", [(1.0, 4.0), (0.3, 1.2)])
def test_hold_corrected_bound_is_sharp_in_a_sampled_simulation(T, T_hat):
    r = (1 - math.exp(-H / T)) / (1 - math.exp(-H / T_hat))
    k_crit = -(T_hat / H) * math.log(1 - 2 / r)
    assert actuator_multiplier(0.95 * k_crit, H, T, T_hat) < 1 < actuator_multiplier(1.05 * k_crit, H, T, T_hat)
    first, last = rate_loop(0.95 * k_crit, T, T_hat, True)
    assert last < first < 1.0                   # inside: bounded (the offset is T̂'s mismatch)
    first, last = rate_loop(1.05 * k_crit, T, T_hat, True)
    assert first < 1.0 and last > 1e3           # outside: it grows without bound


@pytest.mark.parametrize("T", [0.2, 1.0])
def test_plain_hold_bound_is_sharp_in_a_sampled_simulation(T):
    k_crit = 2 / (1 - math.exp(-H / T))
    first, last = rate_loop(0.95 * k_crit, T, T, False)
    assert last < 2 * first < 0.1
    first, last = rate_loop(1.05 * k_crit, T, T, False)
    assert first < 1.0 and last > 1e3


def test_gamma_at_the_bound_is_stable_and_far_beyond_it_is_not(example_settings):
    """The Γ bound (no overshoot in one sample) is conservative: at it the loop converges; at 1e6 not."""
    s = example_settings("rov_speed")
    ratio = float(check_settings(s, gamma=[400.0, 20.0])[0].split("need Γ ≤ ")[1].split(" ")[0])
    at_bound = [400.0 * ratio * 0.999, 20.0 * ratio * 0.999]
    assert check_settings(s, gamma=at_bound) == []
    from marine_adaptive_control.runs.examples import run, summarize_log
    g = s.gains
    ok = summarize_log(s, run(s.replace(gains=type(g)(**{**g.__dict__, "gamma": tuple(at_bound)}))))
    assert ok["stable"] and ok["settling_time_s"]["5%"] is not None
    bad = run(s.replace(gains=type(g)(**{**g.__dict__, "gamma": (1e6, 1e6)}), duration_s=30.0))
    assert np.abs(np.diff(bad["u_c"][:, 0])).max() > 5.0    # the command jumps across the range


@pytest.mark.slow
@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
@pytest.mark.parametrize("T", [0.1, 0.2, 5.0])
def test_fast_and_slow_actuators_are_estimated_without_bias(example, T, example_settings):
    """h/T from 1 to 0.02 at 10 Hz: the corrected law ends with T̂ within 0.5 % on average over the last
    50 s (the plain hold is T + h/2-biased: > 20 % for h/T ≥ 0.5); docs/theory/sampled-hold.md, "Measured: T̂ over T =
    0.1 … 5 s".
    """
    from marine_adaptive_control.runs.examples import run
    s = example_settings(example, duration_s=300.0)
    s = s.replace(true_values={**s.true_values, "T": T})
    log = run(s)
    assert len(log["t"]) == 3001
    last = log["t"] >= 250.0
    assert abs(np.mean(log["T_hat"][last, 0]) / T - 1) < 0.005
    assert np.all(np.abs(log["theta_hat"][-1] / [4.0, 1.0] - 1) < 0.01)
    if T <= 0.2:
        plain = run(s.replace(hold_compensation=False))
        assert plain["T_hat"][-1, 0] / T - 1 > 0.2
