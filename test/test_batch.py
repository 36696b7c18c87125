"""The batch core equals the single-run path, run by run, bit for bit.

Every run of a batch (own true plant, initial estimates, gains and protections) is compared with
``examples.run`` of the same settings alone: the final estimates, the settling times (which depend on the
whole estimate trajectory), the RMS tracking error over the second half (the whole error trajectory) and the
stability verdict must be *equal*, not close. A batch of one equals the single-run path too. These
comparisons are the guard for the batch hold (``core.batch.batch_held_command``): a change of
``core.laws.held_command`` (or of any other line of the law) that the batch does not mirror fails here.
"""

import math

import numpy as np
import pytest

from marine_adaptive_control.core.batch import simulate_batch
from marine_adaptive_control.core.kinematics import wrap_angle
from marine_adaptive_control.core.runner import rms, settling_time
from marine_adaptive_control.runs.batch_runs import build_batch, run_batch
from marine_adaptive_control.runs.examples import make_plant, run, summarize_log, true_values
from marine_adaptive_control.runs.sensor_runs import longest_stay
from marine_adaptive_control.runs.settings import SettingsError, config_dir, load_yaml
from marine_adaptive_control.vehicles import make_vehicle
from marine_sim.models.batch_plants import BatchScalarPlant

pytestmark = pytest.mark.offline

NAMES = {"rov_speed": ["m", "d0", "T"], "ship_heading": ["m", "d", "T"]}
DEFAULTS = {"m": 4.0, "d0": 1.0, "d": 1.0, "T": 1.0}


def base(example, duration):
    return load_yaml(config_dir() / f"{example}.yaml").replace(duration_s=duration)


def random_runs(example, n, duration, seed, vary_gains=False):
    """N settings with log-uniform true values in [0.5, 2] x default and starts in [0.25, 4] x truth."""
    rng = np.random.default_rng(seed)
    b = base(example, duration)
    out = []
    for i in range(n):
        tv = {k: DEFAULTS[k] * float(np.exp(rng.uniform(math.log(0.5), math.log(2.0)))) for k in NAMES[example]}
        iv = {k: tv[k] * float(np.exp(rng.uniform(math.log(0.25), math.log(4.0)))) for k in NAMES[example]}
        s = b.replace(true_values=tv, initial_estimates=iv, seed=i)
        if vary_gains:   # each run its own gains and protections
            g = s.gains
            s = s.replace(gains=type(g)(k=(g.k[0] * rng.uniform(0.5, 2),), k_u=(g.k_u[0] * rng.uniform(0.5, 2),),
                                        gamma=tuple(x * rng.uniform(0.5, 2) for x in g.gamma),
                                        alpha=(g.alpha[0] * rng.uniform(0.5, 2),), lam=g.lam * rng.uniform(0.7, 1.4)),
                          adaptation=s.adaptation.__class__(**{**s.adaptation.__dict__,
                                                               "dead_zone": [0.0, 1e-4][i % 2]}))
        out.append(s)
    return out


def settled_every(log, truth, names, tol):
    """The single-run settling time of every estimate at one tolerance, from the log."""
    est = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1)
    times = [settling_time(log["t"], est[:, j], truth[n], tol) for j, n in enumerate(names)]
    return None if any(x is None for x in times) else max(times)


def single(s, law_name=None):
    log = run(s, law_name)
    sm = summarize_log(s, log)
    names = list(sm["final_estimates"])
    return {"final": np.array([sm["final_estimates"][k] for k in names]),
            "settled": [sm["settling_time_s"][k] for k in ("5%", "2%", "1%")]
            + [settled_every(log, true_values(s), names, 0.10)],
            "rms": sm["rms_tracking_error"], "stable": sm["stable"], "log": log}


def assert_equal_runs(settings, res, law_name=None):
    for i, s in enumerate(settings):
        one = single(s, law_name)
        assert bool(res["stable"][i]) == one["stable"], i
        assert np.array_equal(res["final"][i], one["final"]), (i, res["final"][i] - one["final"])
        if one["stable"]:
            got = [None if math.isnan(x) else float(x) for x in res["settled"][i]]
            assert got == one["settled"], i
            assert res["rms_tracking_error"][i] == one["rms"], i


@pytest.mark.slow
@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_every_run_of_a_batch_equals_the_run_alone(example):
    settings = random_runs(example, 5, 60.0, seed={"rov_speed": 1, "ship_heading": 2}[example])
    res = run_batch(settings)
    assert_equal_runs(settings, res)
    assert res["stable"].all()
    # the runs really differ (no run accidentally shares another's numbers)
    assert len({tuple(f) for f in res["final"]}) == len(settings)


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_runs_with_their_own_gains_and_dead_zone(example):
    settings = random_runs(example, 4, 40.0, seed=7, vary_gains=True)
    assert_equal_runs(settings, run_batch(settings))


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_batch_of_one_equals_the_single_run_path(example):
    s = base(example, 60.0)
    res = run_batch([s])
    one = single(s)
    assert res["settled"].shape == (1, 4)
    assert np.array_equal(res["final"][0], one["final"])
    assert [float(x) for x in res["settled"][0]] == one["settled"]
    assert res["rms_tracking_error"][0] == one["rms"]


@pytest.mark.parametrize("example,variant", [("rov_speed", "plain_hold"), ("ship_heading", "plain_hold"),
                                             ("rov_speed", "negligible_actuator"),
                                             ("ship_heading", "negligible_actuator"), ("rov_speed", "known")])
def test_law_variants(example, variant):
    settings = random_runs(example, 2, 30.0, seed=3)
    law_name = None
    if variant == "plain_hold":
        settings = [s.replace(hold_compensation=False) for s in settings]
    else:
        law_name = variant
    assert_equal_runs(settings, run_batch(settings, law_name), law_name)


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_noisy_runs_get_the_noise_they_get_alone(example):
    """White noise on v, v̇, η and u, each run its own seed: same numbers; RMS from the true state."""
    sigma = {"rov_speed": dict(v=0.01, v_dot=0.05, u=0.02), "ship_heading": dict(v=0.002, eta=0.005, u=0.002)}
    settings = [s.replace(noise=s.noise.__class__(**sigma[example])) for s in random_runs(example, 3, 30.0, seed=4)]
    res = run_batch(settings)
    for i, s in enumerate(settings):
        log = run(s)
        sm = summarize_log(s, log)
        assert np.array_equal(res["final"][i], [sm["final_estimates"][k] for k in NAMES[example]]), i
        assert [None if math.isnan(x) else float(x) for x in res["settled"][i][:3]] == \
            [sm["settling_time_s"][k] for k in ("5%", "2%", "1%")]
        half = log["t"] >= log["t"][-1] / 2.0
        true_err = (log["v"] - log["x_d"]) if example == "rov_speed" else \
            np.array(wrap_angle(log["eta"] - log["x_d"]))
        assert res["rms_tracking_error"][i] == rms(true_err[half]), i
        assert res["rms_tracking_error"][i] != sm["rms_tracking_error"]     # the measured one differs


@pytest.mark.slow
def test_saturating_runs_freeze_adaptation_as_alone():
    """Tight actuator limits: the command is clipped and adaptation frozen in the same samples; the
    saturated-sample fraction and the time on a projection bound are those of the run alone.
    """
    u_max, rate = 1.5, 1.0
    settings = []
    for s in random_runs("rov_speed", 3, 40.0, seed=11):
        T0, a = s.initial_estimates["T"], s.adaptation       # a narrow box for T̂, so that it reaches a bound
        settings.append(s.replace(limits=type(s.limits)(u_min=(-u_max,), u_max=(u_max,), rate_max=(rate,)),
                                  adaptation=type(a)(**{**a.__dict__, "T_min": (0.9 * T0,), "T_max": (1.1 * T0,)})))
    res = run_batch(settings)
    assert_equal_runs(settings, res)
    plant, ctrl, schedule, truth, _ = build_batch(settings)
    res0 = simulate_batch(plant, ctrl, schedule, 40.0, truth, bound_after_s=0.0)
    for i, s in enumerate(settings):
        log = run(s)
        # the anti-windup's saturation test (SampledController, rate_saturation="observed"): the command was
        # clipped, or the actuator moved at ≥ 90 % of its rate limit over the last sample
        moved = np.abs(np.diff(log["u"][:, 0], prepend=log["u"][0, 0]))
        sat = (np.abs(log["u_c"][:, 0]) == u_max) | (moved >= 0.9 * rate * 0.1)
        assert res["saturated_fraction"][i] == np.mean(sat) > 0.0, i
        a = s.adaptation
        est = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1)
        lo, hi = np.array(list(a.theta_min) + list(a.T_min)), np.array(list(a.theta_max) + list(a.T_max))
        on = ((est <= lo) | (est >= hi)).any(axis=1)
        assert res0["bound_time_s"][i] == np.sum(on) * 0.1, i
        assert res0["bound_longest_s"][i] == longest_stay(on) * 0.1 <= res0["bound_time_s"][i], i
    assert np.count_nonzero(res0["bound_time_s"]) >= 2        # the count is exercised, not trivially 0


def test_batch_plant_is_the_scalar_plant():
    """One hold interval of the batch RK4 == ScalarPlant.propagate, with and without limits."""
    rng = np.random.default_rng(5)
    for limited in (False, True):
        s = base("rov_speed", 10.0)
        if not limited:
            s = s.replace(limits=type(s.limits)())
        for kind, example in (("rov_surge", "rov_speed"), ("nomoto_ship", "ship_heading")):
            N = 6
            m, d, T = rng.uniform(1, 8, N), rng.uniform(0.5, 2, N), rng.uniform(0.1, 3, N)
            lim = s.limits
            bp = BatchScalarPlant(make_vehicle(kind).regressor.batch_damping, m, d, T, N, u_min=lim.u_min[0],
                                  u_max=lim.u_max[0], rate_max=lim.rate_max[0])
            x0 = rng.normal(size=(N, 3)) * [1.0, 1.0, 3.0]
            bp.eta, bp.v, bp.u = x0[:, 0].copy(), x0[:, 1].copy(), x0[:, 2].copy()
            u_c = rng.normal(size=N) * 12.0          # beyond the ±10 limits for some runs
            bp.propagate(u_c, 0.1)
            damping = "d0" if kind == "rov_surge" else "d"
            for i in range(N):
                sp = s.replace(vehicle=kind, example=example, mode="velocity",
                               true_values={"m": m[i], damping: d[i], "T": T[i]}, initial_estimates={})
                want = make_plant(sp).propagate(x0[i], [u_c[i]], 0.1)
                assert np.array_equal([bp.eta[i], bp.v[i], bp.u[i]], want), (kind, limited, i)


def test_bad_batches_are_refused():
    rov, ship = base("rov_speed", 10.0), base("ship_heading", 10.0)
    with pytest.raises(SettingsError, match="same vehicle"):
        build_batch([rov, ship])
    with pytest.raises(SettingsError, match="batch core runs"):
        build_batch([rov.replace(vehicle="vessel_3dof", example="vessel_velocity", true_values={},
                                 initial_estimates={}, reference=rov.reference.__class__(
                                     schedule_times=(0.0,), schedule_values=(0.0, 0.0, 0.0)))])
    with pytest.raises(SettingsError, match="projection"):
        build_batch([rov.replace(initial_estimates={"m": 1000.0})])
    with pytest.raises(SettingsError, match="same vehicle"):       # noise is shared by a batch's runs
        build_batch([rov, rov.replace(noise=rov.noise.__class__(v=0.01))])


#: A schedule with every plant fault the one-DOF plants model, each acting within 40 s.
EVERY_PLANT_FAULT = ("mass_step:t=10,factor=1.3; damping_step:t=15,duration=10,factor=0.7; "
                     "lag_step:t=20,factor=3; thrust_loss:t=25,duration=5,loss=0.5; force_step:t=30,force=0.2")


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_every_run_of_a_faulted_batch_equals_the_run_alone(example):
    """Faults (marine_sim.faults) are applied by the batch plant as by the single-run plant: the same bits, and
    they act (the estimates differ from the fault-free batch's).
    """
    from marine_adaptive_control.runs.settings import FaultSettings
    settings = [s.replace(faults=FaultSettings(EVERY_PLANT_FAULT)) for s in random_runs(example, 3, 40.0, seed=11)]
    res = run_batch(settings)
    assert_equal_runs(settings, res)
    clean = run_batch([s.replace(faults=FaultSettings()) for s in settings])
    assert np.all(np.abs(res["final"] - clean["final"]).max(axis=1) > 1e-3)
