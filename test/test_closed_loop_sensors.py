"""Closed loop with the `typical` sensor profile on plants and starts other than the defaults.

Measured (seed 1, 400 s): ship (m, d, T) = (3, 1.5, 2) from (10, 3, 3): every estimate within 3.6 % from
200 s on, means within 0.7 %; ROV (3, 1.5, 1.5) from (6, 0.6, 0.6): within 4.8 %, means within 0.8 % (θ̂'s
product filter 0.5 s in velocity mode, docs/notes/estimates-under-noise.md, "`typical` sensors"; it was 3.5 % / 0.2 %
with 3 s). With the fixes of docs/notes/campaign-targets.md, "`typical` and `harsh`" (exact read instants, relative T̂
gradient, capped T̂ filter loop, observer gain 0.5): ship m̂, d̂, T̂ within 3.9, 3.5, 1.7 %, means within 0.14 %; ROV within
4.9, 1.7, 1.5 %, means within 0.5 %. With the ship's rate observer (docs/notes/estimates-under-noise.md, "Fast rudders
behind a 5 deg/s rate limit"): ship within 4.4, 1.8, 2.5 %, means within 0.71 % (T̂ −0.71 %).
"""

from dataclasses import replace

import numpy as np
import pytest

from marine_adaptive_control.core.estimator_config import gradient_time_constant_law
from marine_adaptive_control.runs import examples
from marine_adaptive_control.runs.settings import config_dir, load_yaml
from marine_adaptive_control.vehicles import make_vehicle
from marine_sim.sensors import TYPICAL

pytestmark = [pytest.mark.offline, pytest.mark.slow]

CASES = {
    "ship_heading": ({"m": 3.0, "d": 1.5, "T": 2.0}, {"m": 10.0, "d": 3.0, "T": 3.0}, 0.05, "eta"),
    "rov_speed": ({"m": 3.0, "d0": 1.5, "T": 1.5}, {"m": 6.0, "d0": 0.6, "T": 0.6}, 0.05, "v"),
}


@pytest.mark.parametrize("example", sorted(CASES))
def test_typical_sensors_other_plant_and_start(example):
    true, init, max_dev, noise_q = CASES[example]
    s = load_yaml(config_dir() / f"{example}.yaml")
    s = s.replace(duration_s=400.0, seed=1, true_values={**s.true_values, **true},
                  initial_estimates={**s.initial_estimates, **init})
    log = examples.run(s, sensors="typical")
    summary = examples.summarize_log(s, log)
    assert summary["stable"] and summary["completed"]
    veh = make_vehicle(s.vehicle)
    names = list(veh.parameter_names) + list(veh.time_constant_names)
    est = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1)
    rel = est / np.array([true[n] for n in names]) - 1.0
    late = log["t"] >= 200.0
    assert np.abs(rel[late]).max() <= max_dev, dict(zip(names, np.abs(rel[late]).max(axis=0)))
    assert np.abs(rel[late].mean(axis=0)).max() <= 0.01, dict(zip(names, rel[late].mean(axis=0)))
    # judged on the truth: the plant's true tracking error within 1.5x the noise sigma
    sigma = TYPICAL[s.vehicle][noise_q][1]
    assert summary["rms_tracking_error_true"] <= 1.5 * sigma


def test_reproduce_sensors_option(tmp_path):
    import json

    from marine_adaptive_control.cli.reproduce import main

    assert main(["--example", "ship_heading", "--sensors", "typical", "--duration", "20", "--no-plots",
                 "--quiet", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "ship_heading" / "summary.json").read_text())
    assert summary["sensors"] == "typical"
    assert summary["rms_tracking_error_true"] > 0 and summary["rms_tracking_error"] > 0
    assert summary["rms_tracking_error_true"] != summary["rms_tracking_error"]     # noise: they differ
    assert summary["baseline"]["rms_tracking_error_true_ratio_baseline_over_adaptive"] > 0
    with pytest.raises(SystemExit) as exc:
        main(["--example", "ship_heading", "--sensors", "awful", "--out", str(tmp_path)])
    assert exc.value.code == 2


def test_ideal_profile_is_the_noise_free_paper_run():
    s = load_yaml(config_dir() / "rov_speed.yaml").replace(duration_s=20.0)
    a, b = examples.run(s), examples.run(s, sensors="ideal")
    np.testing.assert_array_equal(a["theta_hat"], b["theta_hat"])
    np.testing.assert_array_equal(a["u_c"], b["u_c"])


def _noise_free_typical_run(example, true, init, duration, hook=None, T_box=None, estimator=None):
    """The `typical` machinery (rates, averaging, observers, filter) with every σ and bias 0; ``T_box``
    (T_min, T_max) replaces the config's T̂ box (the typical campaigns use (0.02, 15)); ``estimator`` changes the
    real-sensor estimator (``assembly.run``'s); ``hook`` observes the controller.
    """
    import dataclasses

    from marine_sim.sensors import SensorSuite, profile_channels
    s = load_yaml(config_dir() / f"{example}.yaml")
    s = s.replace(duration_s=duration, true_values={**s.true_values, **true},
                  initial_estimates={**s.initial_estimates, **init})
    if T_box is not None:
        s = s.replace(adaptation=dataclasses.replace(s.adaptation, T_min=(T_box[0],), T_max=(T_box[1],)))
    suite = SensorSuite([c.scaled(0.0) for c in profile_channels(s.vehicle, "typical")], name="typical")
    log = examples.run(s, sensors=suite, controller_hook=hook, estimator=estimator)
    veh = make_vehicle(s.vehicle)
    names = list(veh.parameter_names) + list(veh.time_constant_names)
    est = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1)
    return log["t"], est / np.array([true[n] for n in names]) - 1.0


def paper_time_constant_law(c, mode="position"):
    """Estimator: the gradient T̂ law — T̂ by (22)/(36) with its protections and the saturation error model, not
    the actuator identifier the real-sensor preset ships for one-DOF vehicles, and the position-mode gain decay
    from t_a = 60 s, not 30 s (core/estimator_config.gradient_time_constant_law; docs/notes/campaign-targets.md,
    "T̂ from the actuator channel"). The tests of the mechanisms found before the identifier run this law (whose T̂
    path the BlueROV2 and any vehicle without a noisy actuator feedback profile still use).
    """
    assert c.identifier is not None                           # what the real-sensor preset ships
    return gradient_time_constant_law(c, mode)


# wide-space campaign (seed 7) ROV run 23: heavy, slow actuator, started at (2.05, 2.52, 0.87) × truth
HEAVY_ROV = ({"m": 7.428, "d0": 0.7132, "T": 1.2738}, {"m": 15.2, "d0": 1.80, "T": 1.114})


def test_filtered_time_constant_loop_is_capped_on_a_heavy_far_start():
    """Fix 2 of docs/notes/campaign-targets.md, "`typical` and `harsh`": without the cap, the 3 s product filter's lag
    inside the T̂ loop (λ = α T̂ r²/K_u ≫ 1/τ while m̂ and T̂ are large) keeps T̂ swinging by multiples of T, noise-free (>
    50 % off after 100 s); with λτ ≤ 1/4 the same run is within 1 % from 100 s. (≈ 3 s CPU: two 120 s runs with the
    sensor path's extra plant samples.) Both with constant gains (``gain_decay`` None): docs/notes/campaign-targets.md,
    "`typical` and `harsh`" predates the decreasing gain (docs/notes/campaign-targets.md, "The estimator's variance"),
    whose shipped decay from t_a = 40 s would also slow the uncapped loop below 1/τ by 100 s and hide what the cap does.
    """
    def constant_gains(c):
        return replace(paper_time_constant_law(c, "velocity"), gain_decay=None)
    t, rel = _noise_free_typical_run("rov_speed", *HEAVY_ROV, 120.0, estimator=constant_gains)
    assert np.abs(rel[t >= 100.0]).max() < 0.01, np.abs(rel[t >= 100.0]).max(axis=0)

    def no_cap(c):
        return replace(constant_gains(c), time_constant_filter_cap=None, filter_T_s=3.0, filter_theta_s=0.5)
    t, rel = _noise_free_typical_run("rov_speed", *HEAVY_ROV, 120.0, estimator=no_cap)
    assert np.abs(rel[t >= 100.0]).max() > 0.5


def test_time_constant_adapts_on_the_raw_feedback_for_a_fast_rudder():
    """docs/notes/campaign-targets.md, "Fast rudders": held-out ship run 116 (T = 0.104 s, T̂(0) = 0.43 T, m̂(0) = 0.27
    m), `typical` timing without noise. T̂'s ũ from the raw feedback (shipped): T̂ within 2.7 % from 150 s (the campaign
    targets' instant). From the actuator observer's estimate, half of it T̂'s own model: still 43 % off from 150 s,
    because T̂'s update sees about half of its error while the decay (from t_a = 60 s) takes the gain. (≈ 4 s CPU.)
    Before the θ̂ filter cap (docs/notes/campaign-targets.md, "Runs on a bound") this was 3.2 % against 20.7 % from 100
    s; with the cap m̂, started 0.27×, converges later and T̂ with it (5.4 % from 100 s), so the check is now at 150 s.
    """
    true, init = {"m": 2.3880, "d": 1.0581, "T": 0.10356}, {"m": 0.6517, "d": 0.7838, "T": 0.04498}
    worst = {}
    for feedback in ("raw", "observed"):
        def law(c, feedback=feedback):
            assert c.time_constant_feedback == "raw"          # what the real-sensor preset ships
            return replace(paper_time_constant_law(c), time_constant_feedback=feedback)
        t, rel = _noise_free_typical_run("ship_heading", true, init, 200.0, estimator=law, T_box=(0.02, 15.0))
        worst[feedback] = np.abs(rel[t >= 150.0, 2]).max()
    assert worst["raw"] < 0.05, worst
    assert worst["observed"] > 0.15, worst


# wide-space tuning campaign (seed 0) ship run 82: heavy (m = 5.80), slow rudder, m̂ started 3.3× high and d̂ 0.41×
FAR_HEAVY_SHIP = ({"m": 5.8028, "d": 0.68827, "T": 2.4838}, {"m": 19.1098, "d": 0.28095, "T": 5.8483})
# the same campaign's run 36: the heaviest far start, every estimate 2.6–3.4× high
LIMIT_CYCLE_SHIP = ({"m": 7.666, "d": 1.687, "T": 2.251}, {"m": 20.18, "d": 5.983, "T": 7.743})
SHIP_LOWER = np.array([0.5, 0.01, 0.02])        # the campaign's box: adaptation.theta_min, T_min


def _samples_on_the_lower_bound(rel, true, t, after=60.0):
    """Samples after ``after`` with an estimate on its lower bound (rel: relative errors, the ship's m, d, T)."""
    lower = SHIP_LOWER / np.array([true["m"], true["d"], true["T"]]) - 1.0
    return int(np.isclose(rel[t >= after], lower[None, :], rtol=0.0, atol=1e-9).sum())


def test_theta_filter_loop_is_capped_after_a_far_heavy_start():
    """docs/notes/campaign-targets.md, "Runs on a bound": with τ_θ = 1.5 s and no cap, the [θ̂, filter] loop of a heavy
    ship started far (λ ≫ 1/τ_θ while m̂ is 3× high) swings d̂ onto its lower bound 0.01 again and again, noise-free: 4.7
    s on it after 60 s, and d̂, T̂ still 3–4 % off at 150 s. With λτ_θ ≤ 1/2 (shipped) it never touches the bound after 60
    s and is within
    0.2 % at 150 s. (≈ 4 s CPU.)
    """
    true, init = FAR_HEAVY_SHIP
    t, rel = _noise_free_typical_run("ship_heading", true, init, 150.0, estimator=paper_time_constant_law,
                                     T_box=(0.02, 15.0))
    assert _samples_on_the_lower_bound(rel, true, t) == 0
    assert np.abs(rel[-1]).max() < 0.01, rel[-1]

    def no_cap(c):
        assert c.theta_filter_cap == 0.5                  # what the real-sensor preset ships
        return replace(paper_time_constant_law(c), theta_filter_cap=None)
    t, rel = _noise_free_typical_run("ship_heading", true, init, 150.0, estimator=no_cap, T_box=(0.02, 15.0))
    assert _samples_on_the_lower_bound(rel, true, t) > 20
    assert np.abs(rel[-1]).max() > 0.02, rel[-1]


def test_theta_is_not_frozen_in_the_limit_cycle_of_its_own_start():
    """docs/notes/campaign-targets.md, "Runs on a bound": a ship started 2.6–3.4× above the truth commands a rudder that
    swings between its limits. With θ̂ frozen while saturated (the paper's anti-windup) the estimates causing the cycle
    are kept: noise-free, m̂ is still > 50 % off at 200 s. Without the freeze (shipped with real sensors) every estimate
    is within 10 % from 150 s. (≈ 5 s CPU.)
    """
    true, init = LIMIT_CYCLE_SHIP
    t, rel = _noise_free_typical_run("ship_heading", true, init, 200.0, estimator=paper_time_constant_law,
                                     T_box=(0.02, 15.0))
    assert np.abs(rel[t >= 150.0]).max() < 0.10, np.abs(rel[t >= 150.0]).max(axis=0)

    def freeze(c):
        assert c.freeze_on_saturation is False            # what the real-sensor preset ships
        # the saturation error model also ends this cycle (frozen: 0.1 % at 200 s)
        return replace(paper_time_constant_law(c), freeze_on_saturation=True, saturation_error_model=False)
    t, rel = _noise_free_typical_run("ship_heading", true, init, 200.0, estimator=freeze, T_box=(0.02, 15.0))
    assert abs(rel[-1, 0]) > 0.5, rel[-1]


# the second held-out stream (seed 8), ship run 51: the heaviest far start of its harsh campaign
SATURATED_SHIP = ({"m": 7.5046, "d": 0.8649, "T": 2.7811}, {"m": 29.607, "d": 1.4051, "T": 6.9329}, 1859631796)


def test_saturation_error_model_ends_the_limit_cycle_of_a_far_heavy_start_under_harsh_sensors():
    """docs/notes/campaign-targets.md, "A second held-out stream": with `harsh` sensors this ship (m̂, T̂ started 3.9× and
    2.5× high) swings its rudder between the limits; without the saturation error model T̂ reads the clipped command's
    deficit as actuator lag and the run never leaves the cycle (at 300 s m̂ 0.03×, d̂ 102×, T̂ on its lower bound; before
    the implicit rate-observer step m̂ was 8× high there; the campaign's
    600 s run: 93 % of the samples saturated, 96 s on a bound). With it (shipped) every estimate is within 5 %
    from 200 s. (≈ 8 s CPU: two 300 s runs.)
    """
    import dataclasses

    true, init, seed = SATURATED_SHIP
    s = load_yaml(config_dir() / "ship_heading.yaml")
    s = s.replace(duration_s=300.0, seed=seed, true_values={**s.true_values, **true},
                  initial_estimates={**s.initial_estimates, **init},
                  adaptation=dataclasses.replace(s.adaptation, T_min=(0.02,), T_max=(15.0,)))
    truth = np.array([true["m"], true["d"], true["T"]])
    zs = []

    def off(c):
        c = paper_time_constant_law(c)
        assert c.saturation_error_model is True           # the gradient T̂ law's
        return replace(c, saturation_error_model=False)

    ctrls = []

    def watch(c):
        ctrls.append(c)
        step = c.step

        def stepped(*a, **k):
            out = step(*a, **k)
            zs.append(c.saturation_error[1][0])
            return out
        c.step = stepped

    for hook, law, ok in ((watch, paper_time_constant_law, True), (None, off, False)):
        log = examples.run(s, sensors="harsh", controller_hook=hook, estimator=law)
        t = log["t"]
        rel = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1) / truth - 1.0
        if ok:
            assert np.abs(rel[t >= 200.0]).max() < 0.05, np.abs(rel[t >= 200.0]).max(axis=0)
            assert np.max(np.abs(zs)) > 0.01                # the model acted (z_u is 0 without saturation)
            c = ctrls[0]                                     # a restarted reference restarts z (the node's resume)
            c.saturation_error = (np.full(1, 0.1), np.full(1, 0.2))
            c.reset_reference(np.zeros(1))
            assert not np.any(c.saturation_error[0]) and not np.any(c.saturation_error[1])
        else:
            assert np.abs(rel[-1]).max() > 0.5, rel[-1]   # still in the cycle: estimates far off, on bounds


def test_the_actuator_identifier_converges_where_the_paper_time_constant_law_needed_its_protections():
    """docs/notes/campaign-targets.md, "T̂ from the actuator channel": with the shipped identifier (T̂ from the actuator
    channel), noise-free `typical` timing: the fast rudder of "Fast rudders" (T = 0.104 s, T̂(0) = 0.43 T; (22)/(36) on
    the raw feedback: 2.7 % from 150 s) has T̂ within 1 % from 150 s (measured 0.06 %), and the limit-cycle ship of "Runs
    on a bound" (every estimate started 2.6–3.4× high) every estimate within 5 % from 150 s. Without the rate limit in
    the identifier's model the fast rudder's T̂ is biased high (``test_actuator_identifier.py``). (≈ 6 s CPU.)
    """
    true, init = {"m": 2.3880, "d": 1.0581, "T": 0.10356}, {"m": 0.6517, "d": 0.7838, "T": 0.04498}
    seen = []

    def shipped(c):
        assert c.time_constant_identifier is not None
        seen.append(c)
    t, rel = _noise_free_typical_run("ship_heading", true, init, 200.0, hook=shipped, T_box=(0.02, 15.0))
    assert np.abs(rel[t >= 150.0, 2]).max() < 0.01, np.abs(rel[t >= 150.0]).max(axis=0)
    assert seen[0].identifier_state is not None and seen[0].identifier_state.P[0] < 0.01   # it learnt
    true, init = LIMIT_CYCLE_SHIP
    t, rel = _noise_free_typical_run("ship_heading", true, init, 200.0, T_box=(0.02, 15.0))
    assert np.abs(rel[t >= 150.0]).max() < 0.05, np.abs(rel[t >= 150.0]).max(axis=0)


def test_known_law_runs_with_real_sensors_and_the_theta_cap():
    """The known-parameter law adapts nothing, so θ̂'s product filter never runs: the θ̂ filter cap that
    the real-sensor preset sets must not look for its filtered regressor there (it raised KeyError 'phi').
    """
    s = load_yaml(config_dir() / "ship_heading.yaml").replace(duration_s=5.0)
    log = examples.run(s, law_name="known", sensors="typical")
    assert np.all(np.isfinite(log["u_c"])) and len(log["t"]) >= 50


def test_read_instants_are_exact_on_a_fast_actuator_without_noise():
    """Fix 1 of docs/notes/campaign-targets.md, "`typical` and `harsh`": campaign ROV run 3 (m = 7.81, T = 0.104 s),
    `typical` timing without noise. Before, the averaged accelerometer reached the law ≈ 0.045 s late and T̂ settled 7–9
    % low (mean over 150–300 s −7.5 %); with the window aligned along the model T̂'s mean error is below 1 %.
    (≈ 2 s CPU.)
    """
    t, rel = _noise_free_typical_run("rov_speed", {"m": 7.8063, "d0": 0.5441, "T": 0.1041},
                                     {"m": 8.2394, "d0": 0.2541, "T": 0.1142}, 200.0)
    late = t >= 150.0
    assert abs(rel[late, 2].mean()) < 0.01, rel[late].mean(axis=0)


def test_rate_observer_follows_the_model_and_smooths_the_rest():
    """docs/notes/estimates-under-noise.md, "Fast rudders behind a 5 deg/s rate limit": v̂⁻ = v̂ + h â(θ̂, η, v̂, ū), v̂ = v̂⁻
    + L(v − v̂⁻). A measured rate that moves as the model says (constant â) is followed with no lag at all; a step the
    model does not explain decays as (1 − L)^k (the gain's closed form).
    """
    from marine_adaptive_control.core.estimation import ModelAcceleration, RateObserver
    acc, h, L = ModelAcceleration(make_vehicle("nomoto_ship")), 0.1, 0.5
    theta, eta = np.array([4.0, 0.0]), np.zeros(1)               # m̂ = 4, d̂ = 0: â = u/4
    obs = RateObserver(L)
    for k in range(20):                                          # u = 0.2: â = 0.05 rad/s², v_k = 0.01 + 0.05 k h
        v_hat = obs.update(np.array([0.01 + 0.05 * k * h]), theta, eta, np.array([0.2]), acc, h)
        np.testing.assert_allclose(v_hat, [0.01 + 0.05 * k * h], rtol=0, atol=1e-15)
    obs = RateObserver(L)
    obs.update(np.array([0.0]), theta, eta, np.zeros(1), acc, h)
    got = [obs.update(np.array([0.01]), theta, eta, np.zeros(1), acc, h)[0] for _ in range(8)]
    np.testing.assert_allclose(0.01 - np.array(got), 0.01 * (1 - L) ** np.arange(1, 9), rtol=1e-12)
    with pytest.raises(ValueError):
        RateObserver(0.0)


# wide-space campaign (seed 7) ship run 111: a heavy ship with a fast rudder behind the 5 deg/s rate limit
FAST_RUDDER_SHIP = {"m": 7.7372, "d": 0.6721, "T": 0.10004}


def test_gyro_noise_is_kept_off_a_fast_rudders_rate_limit():
    """docs/notes/estimates-under-noise.md, "Fast rudders behind a 5 deg/s rate limit": without the rate observer the
    gyro's noise, fed back with gain (m̂λ + K) into u_d, moves the 0.1 s rudder at its rate limit in 23 % of the samples
    (seeds 0–2: 21–24 %) and T̂, started at the truth, drifts to the saturated servo's slower response: mean over 100–200
    s +48 % (seeds 0–2: +37 to +52 %). With the rate observer: 1.7 % of the samples, T̂ +3.1 % (seeds 0–2: +0.6 to +7.1
    %). (≈ 2.5 s CPU.)
    """
    from marine_adaptive_control.runs.assembly import resolve
    s = load_yaml(config_dir() / "ship_heading.yaml")
    s = s.replace(duration_s=200.0, seed=0, true_values={**s.true_values, **FAST_RUDDER_SHIP},
                  initial_estimates={**s.initial_estimates, **FAST_RUDDER_SHIP})
    log = examples.run(s, sensors="typical")
    h = 1.0 / s.sample_rate_hz
    at_limit = np.abs(np.diff(log["u"][:, 0])) >= 0.9 * resolve(s).limits.rate[0] * h
    assert at_limit.mean() < 0.05, at_limit.mean()
    late = log["t"] >= 100.0
    assert abs(log["T_hat"][late, 0].mean() / FAST_RUDDER_SHIP["T"] - 1.0) < 0.10


def test_rate_observer_gain_follows_the_sensor_profile():
    """docs/notes/campaign-targets.md, "Fast rudders": the rate observer's gain by profile, `typical` 0.5, `harsh` 0.3
    (3× the gyro noise), a profile not listed the `typical` gain; the offline runner passes its suite's name (the node
    its ``sensors`` parameter); velocity mode has no rate observer.
    """
    from marine_adaptive_control.runs import assembly

    s = load_yaml(config_dir() / "ship_heading.yaml")
    gains = {}
    for profile in ("typical", "harsh", "custom"):
        ctrl = examples.make_controller(s, config=assembly.estimator_config(s.vehicle, "position", profile))
        gains[profile] = ctrl.rate_observer.gain
    assert gains == {"typical": 0.5, "harsh": 0.3, "custom": 0.5}
    got = []
    examples.run(s.replace(duration_s=0.5), sensors="harsh", controller_hook=lambda c: got.append(c))
    assert got[0].rate_observer.gain == 0.3
    rov = load_yaml(config_dir() / "rov_speed.yaml")
    assert assembly.estimator_config(rov.vehicle, "velocity", "harsh").rate_observer_gain is None

