"""`tune`: an Optuna gain search on tuning plants drawn apart from the campaign's evaluation plants."""

import argparse
import dataclasses
import json

import numpy as np
import pytest
from test_campaign import run

from marine_adaptive_control.campaigns.campaign_draws import draw_run
from marine_adaptive_control.campaigns.campaign_space import make_definition
from marine_adaptive_control.campaigns.shipping_checks import (
    CHECKS,
    halved_plant,
    paper_example,
    run_checks,
    with_gains,
)
from marine_adaptive_control.campaigns.tuning import (
    NEVER_FACTOR,
    TIE_BREAK,
    best_record,
    bound_name,
    bound_violations,
    check_violation,
    combine,
    gains_mapping,
    ideal_within_by,
    profiles_of,
    refused_violation,
    score,
    search_space,
    shippable,
)
from marine_adaptive_control.runs.settings import SettingsError, config_dir, load_yaml

pytestmark = [pytest.mark.offline, pytest.mark.slow]


def test_tuning_plants_are_not_the_evaluation_plants():
    base = load_yaml(config_dir() / "rov_speed.yaml")
    kw = dict(runs=50, true_range=["0.5:2"], initial_range=["0.25:4"], seed=0)
    ev = make_definition("rov_speed", base, **kw)
    tu = make_definition("rov_speed", base, stream="tuning", **kw)
    ev_draws = {tuple(draw_run(ev, k)[0].values()) for k in range(50)}
    tu_draws = {tuple(draw_run(tu, k)[0].values()) for k in range(50)}
    assert len(ev_draws) == len(tu_draws) == 50 and not ev_draws & tu_draws
    assert "stream" not in ev        # campaign definitions (and their hashes) are unchanged by tuning


def test_tune_writes_a_config_and_the_study(tmp_path):
    """Two trials of the ideal and the typical profile (2 runs and 1 run of 10 s), with the two cheap shipping
    checks (≈ 1.5 CPU s per trial): the study records both, and the config written passes the checks.
    """
    checks = ["paper_example", "halved_plant"]
    r = run("tune", "--example", "ship_heading", "--trials", 2, "--sensors", "ideal", "typical", "--runs", 2, 1,
            "--duration", 10, "--statistic", "p95", "mean", "--combine", "sum", "--max-bound-stay", 1,
            "--max-saturated", 0.01, "--gain-range", "0.25:4", "gamma_0=0.25:2", "--workers", 1,
            "--shipping-checks", *checks, "--out", tmp_path)
    assert r.returncode == 0, r.stderr
    study = json.loads((tmp_path / "study.json").read_text())
    assert len(study["trials"]) == 2
    assert study["constraints"]["shipping_checks"] == checks
    assert study["trials"][0]["shipping_checks"] == {c: [] for c in checks}     # today's gains pass
    assert shippable(study["best"])
    for t in study["trials"]:
        assert list(t["shipping_checks"]) == checks
        if not shippable(t):                       # campaigns skipped, never chosen
            assert t["profiles"] == {} and t["number"] != study["best"]["number"]
    base = load_yaml(config_dir() / "ship_heading.yaml")
    first = study["trials"][0]["gains"]            # the config's own gains are the first trial
    assert first == {"k": list(base.gains.k), "k_u": list(base.gains.k_u), "gamma": list(base.gains.gamma),
                     "alpha": list(base.gains.alpha), "lam": base.gains.lam}
    best = best_record(study["trials"])             # feasible first, then the lowest objective
    tuned = load_yaml(tmp_path / "ship_heading_tuned.yaml")
    assert [list(tuned.gains.k), list(tuned.gains.k_u), list(tuned.gains.gamma), list(tuned.gains.alpha),
            tuned.gains.lam] == [best["gains"][k] for k in ("k", "k_u", "gamma", "alpha", "lam")]
    assert tuned.replace(gains=base.gains) == base  # only the gains differ from the config
    assert run_checks("ship_heading", best["gains"], names=checks) == {c: [] for c in checks}
    assert study["stability_bound"] and study["command"].startswith("tune --example ship_heading")
    for t in study["trials"]:                      # every trial run is inside the sampled loop's bound
        assert bound_violations(study["definition"], t["gains"]) == []
    for t in study["refused"]:                     # and every refused one outside it, with the reasons
        assert t["refused"] and bound_violations(study["definition"], t["gains"])
    trial = study["trials"][0]                     # (run: it passed the checks)
    assert study["profiles"] == {"ideal": {"runs": 2, "tolerance_pct": 2, "statistic": "p95"},
                                 "typical": {"runs": 1, "tolerance_pct": 5, "statistic": "mean"}}
    assert {n: d["sensors"] for n, d in study["definitions"].items()} == {"ideal": "ideal", "typical": "typical"}
    assert study["definitions"]["typical"]["runs"] == 1 and study["definition"] == study["definitions"]["ideal"]
    p = trial["profiles"]
    assert trial["objective"] == pytest.approx(p["ideal"]["objective"] + p["typical"]["objective"])
    assert p["ideal"]["objective"] == pytest.approx(p["ideal"]["p95_settled_2_s"]
                                                    + TIE_BREAK * p["ideal"]["mean_settled_2_s"])
    assert p["typical"]["objective"] == pytest.approx((1 + TIE_BREAK) * p["typical"]["mean_settled_5_s"])
    assert trial["constraints"] == {c: p["ideal"][c] + p["typical"][c]
                                    for c in ("unstable_runs", "bound_stay_runs", "saturated_runs")}
    assert study["constraints"]["max_bound_stay_s"] == 1.0
    assert study["search_space"]["gamma_0"][1] == 2 * base.gains.gamma[0]


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_stability_bound_refuses_gains_a_live_change_would_refuse(example):
    """K ≥ M_min/(2h) (the hold correction's feed-forward loop) and a 100x Γ are outside the bound."""
    base = load_yaml(config_dir() / f"{example}.yaml")
    d = make_definition(example, base, runs=1, true_range=["0.5:2"], initial_range=["0.25:4"], seed=0,
                        stream="tuning")
    start = {name: v for name, (_, _, v) in search_space(base, "1:1").items()}
    assert bound_violations(d, gains_mapping(start, base)) == []        # the shipped gains pass
    m_min = base.adaptation.theta_min[0]
    fast = gains_mapping({**start, "k": 0.5 * m_min / base.sample_time}, base)
    assert [bound_name(r) for r in bound_violations(d, fast)] == ["K"]
    greedy = gains_mapping({**start, "gamma_0": 100 * start["gamma_0"]}, base)
    assert [bound_name(r) for r in bound_violations(d, greedy)] == ["Gamma"]
    slow = gains_mapping({**start, "k_u": 10.0}, base)                  # the actuator loop's K_u < 4.36
    assert [bound_name(r) for r in bound_violations(d, slow)] == ["K_u"]
    assert bound_violations(d, fast, check_bound=False) == []


@pytest.mark.parametrize("extra,message", [(["--trials", "0"], "--trials"), (["--gain-range", "4:1"], "LO <= HI"),
                                           (["--sensors", "noisy"], "unknown sensor profile"),
                                           (["--sensors", "ideal", "typical", "--runs", "2", "3", "4"], "--runs"),
                                           (["--tolerance", "3"], "--tolerance"),
                                           (["--gain-range", "0.5:2", "beta=1:2"], "unknown gain 'beta'"),
                                           (["--max-saturated", "0"], "--max-saturated")])
def test_bad_arguments(tmp_path, extra, message):
    r = run("tune", "--runs", 2, "--duration", 5, "--out", tmp_path / "t", *extra)
    assert r.returncode == 2 and message in r.stderr
    assert not (tmp_path / "t").exists()


def _args(**kw):
    base = dict(sensors=["ideal"], runs=[200], tolerance=None, statistic=["p95"], max_bound_stay=None,
                max_saturated=None)
    return argparse.Namespace(**{**base, **kw})


def test_profiles_take_one_value_for_all_or_one_each():
    assert profiles_of(_args()) == [("ideal", 200, 2, "p95")]
    got = profiles_of(_args(sensors=["ideal,typical"], runs=[100, 30], statistic=["p95", "mean"]))
    assert got == [("ideal", 100, 2, "p95"), ("typical", 30, 5, "mean")]     # the campaign targets' 2 % / 5 %
    assert profiles_of(_args(sensors=["ideal", "harsh"], tolerance=[10]))[1] == ("harsh", 200, 10, "p95")
    for bad in (_args(sensors=["ideal", "ideal"]), _args(sensors=["ideal", "typical"], runs=[1, 2, 3]),
                _args(tolerance=[3]), _args(max_bound_stay=-1.0)):
        with pytest.raises(SettingsError):
            profiles_of(bad)


def _cols(settled_5, stable=None, bound=None, saturated=None):
    n = len(settled_5)
    return {"settled_5": settled_5, "stable": stable or [True] * n, "bound_longest_s": bound or [0.0] * n,
            "saturated_fraction": saturated or [0.0] * n}


def test_score_uses_the_profile_tolerance_statistic_and_counts_the_constraint_runs():
    cols = _cols([10.0, 20.0, None, 40.0], bound=[0.0, 1.5, 1.0, 0.0], saturated=[0.0, 0.01, 0.002, 0.5])
    times = np.array([10.0, 20.0, NEVER_FACTOR * 100.0, 40.0])
    value, st = score(cols, 100.0, 5, max_bound_stay=1.0, max_saturated=0.01, statistic="mean")
    assert value == pytest.approx(times.mean() * (1 + TIE_BREAK))
    assert st["p95_settled_5_s"] == 200.0 and st["never_settled_5"] == 1 and st["median_settled_5_s"] == 30.0
    assert (st["bound_stay_runs"], st["saturated_runs"], st["unstable_runs"]) == (1, 2, 0)   # > 1 s; ≥ 1 %
    value, st = score(cols, 100.0, 5)                                       # constraints not asked for
    assert value == pytest.approx(200.0 + TIE_BREAK * times.mean())
    assert (st["bound_stay_runs"], st["saturated_runs"]) == (0, 0)
    value, st = score(_cols([10.0, 20.0], stable=[True, False]), 100.0, 5)
    assert st["unstable_runs"] == 1 and value > 1000.0


def test_combine_and_best_record():
    a = (50.0, {"unstable_runs": 0, "bound_stay_runs": 1, "saturated_runs": 0})
    b = (300.0, {"unstable_runs": 0, "bound_stay_runs": 2, "saturated_runs": 3})
    assert combine({"ideal": a, "typical": b}) == (300.0, {"unstable_runs": 0, "bound_stay_runs": 3,
                                                           "saturated_runs": 3})
    assert combine({"ideal": a, "typical": b}, "sum")[0] == 350.0
    feasible = {"objective": 90.0, "constraints": {"unstable_runs": 0, "bound_stay_runs": 0}}
    better_but_infeasible = {"objective": 10.0, "constraints": {"unstable_runs": 0, "bound_stay_runs": 1}}
    assert best_record([better_but_infeasible, feasible]) is feasible
    # a gain set refused unrun ranks below any run trial in Optuna's infeasible order (sum of the constraints)
    worst_run = {"ideal": (0.0, {"unstable_runs": 100, "bound_stay_runs": 100, "saturated_runs": 100}),
                 "typical": (0.0, {"unstable_runs": 30, "bound_stay_runs": 30, "saturated_runs": 30})}
    defs = {"ideal": {"runs": 100}, "typical": {"runs": 30}}
    assert refused_violation(defs) > (len(CHECKS) + 1) * check_violation(defs)     # (+ --ideal-within-by)
    assert check_violation(defs) > sum(combine(worst_run)[1].values())


def test_best_record_never_chooses_a_gain_set_failing_a_shipping_check():
    ok = {"number": 0, "objective": 90.0, "constraints": {"bound_stay_runs": 3}, "shipping_checks": {"a": []}}
    failing = {"number": 1, "objective": 10.0, "constraints": {"bound_stay_runs": 0},
               "shipping_checks": {"a": ["paper example: 2 % settling 58.2 s > 50 s"]}}
    assert best_record([failing, ok]) is ok        # even with fewer violating runs and a lower objective
    assert best_record([failing]) is None
    assert shippable({"objective": 1.0, "constraints": {}})        # a study without checks


#: The gains shipped before `tune` chose them (docs/notes/tuning.md), fixed here so the cases below do not move.
HAND_GAINS = {"rov_speed": {"k": [2.0], "k_u": [3.0], "gamma": [40.0, 2.0], "alpha": [8.0]},
              "ship_heading": {"k": [1.6], "k_u": [1.0], "gamma": [8000.0, 1000.0], "alpha": [3200.0], "lam": 0.24}}


def test_ideal_within_by_is_the_campaign_targets_99_percent_criterion():
    """At most 1 % of the ideal runs may settle (2 %) after the given time or never."""
    settled = [30.0] * 198 + [120.0, None]
    assert ideal_within_by({"settled_2": settled}, 100.0) == []                        # 2 of 200 = 1 %
    fails = ideal_within_by({"settled_2": settled[:-1] + [101.0] + [None]}, 100.0)     # 3 of 201
    assert fails == ["ideal runs: 3 of 201 not within 2 % from 100 s on (allowed 2)"]
    assert ideal_within_by({"settled_2": [30.0] * 98 + [100.5, None]}, 100.0) == [
        "ideal runs: 2 of 100 not within 2 % from 100 s on (allowed 1)"]


def test_shipping_checks_fail_where_the_shipped_gains_tests_would():
    """Γ/4 leaves the ROV's paper example 2 % out at 58 s (> 50 s); the ship's halved plant with Γ/4 never
    settles within 2 % in 80 s (≈ 1.5 CPU s). The hand-chosen gains pass both.
    """
    rov = with_gains(load_yaml(config_dir() / "rov_speed.yaml"), HAND_GAINS["rov_speed"])
    assert paper_example(rov) == []
    slow = paper_example(with_gains(rov, {"gamma": [10.0, 0.5]}))
    assert len(slow) == 1 and slow[0].startswith("paper example: 2 % settling 58.2 s")
    ship = with_gains(load_yaml(config_dir() / "ship_heading.yaml"), HAND_GAINS["ship_heading"])
    assert halved_plant(ship, "ship_heading") == []
    assert halved_plant(with_gains(ship, {"gamma": [2000.0, 250.0]}), "ship_heading")[0].startswith(
        "halved plant: 2 % settling None")
    with pytest.raises(ValueError, match="unknown"):
        run_checks("rov_speed", names=["nope"])


def test_typical_shipping_check_refuses_a_noisy_adaptation_gain():
    """The ship with γ_m 4x (the first study's lesson), with constant adaptation gains: m̂ more than 5 % off
    after 200 s with `typical` sensors, where test_closed_loop_sensors allows 5 %; the hand gains pass. With
    the shipped real-sensor law the same gain now passes: the θ̂ filter cap ("Runs on a bound") bounds θ̂'s [θ̂, filter]
    loop at λτ_θ ≤ 1/2 whatever Γ is, so most of a 4x γ_m is capped away (docs/notes/campaign-targets.md, "Runs on a
    bound"). Before the cap it was refused on T̂'s mean (1.57 % from 200 s, where the check allows 1 %), and with the
    gain decay ("The estimator's variance") alone it passed. So the check's own sensitivity is tested on the law without
    either (constant gains, no cap; measured: with the cap and constant gains the 4x γ_m passes as well). One 400 s run
    with sensors each, ≈ 8 CPU s.
    """
    import re

    noisy = {**HAND_GAINS["ship_heading"], "gamma": [32000.0, 1000.0]}
    assert run_checks("ship_heading", noisy, names=["typical_other_plant"]) == {"typical_other_plant": []}
    def constant_uncapped(c):   # the law without the decay and the θ̂ filter cap
        return dataclasses.replace(c, gain_decay=None, theta_filter_cap=None)
    assert run_checks("ship_heading", HAND_GAINS["ship_heading"], names=["typical_other_plant"],
                      estimator=constant_uncapped) == {"typical_other_plant": []}
    fails = run_checks("ship_heading", noisy, names=["typical_other_plant"], estimator=constant_uncapped)
    assert list(fails) == ["typical_other_plant"] and len(fails["typical_other_plant"]) >= 1   # τ_θ 1.5 s: + means
    m = re.match(r"typical, other plant: max deviation from 200 s m ([0-9.]+) %", fails["typical_other_plant"][0])
    assert m and float(m.group(1)) > 5.0, fails


def test_gain_range_caps_single_gains():
    base = load_yaml(config_dir() / "ship_heading.yaml")
    space = search_space(base, ["0.25:4", "gamma_0=0.25:2", "alpha=0.5:1"])
    g = base.gains
    assert space["gamma_0"] == (0.25 * g.gamma[0], 2 * g.gamma[0], g.gamma[0])
    assert space["alpha"] == (0.5 * g.alpha[0], g.alpha[0], g.alpha[0])
    assert space["k"] == (0.25 * g.k[0], 4 * g.k[0], g.k[0]) and space["lam"][2] == g.lam
    assert search_space(base, "0.25:4") == search_space(base, ["0.25:4"])
    with pytest.raises(SettingsError, match="LO:HI for all gains"):
        search_space(base, ["alpha=0.5:1"])


def test_far_start_check_refuses_the_gains_that_lock_t_hat():
    """The ship from m̂, d̂, T̂ = 10, 3, 3: trial 36 of the second gated study (K_η 0.9836, K_u 1.153, …) locks T̂
    at its bound with the T̂-predicted rate test; the hand gains and the shipped ones pass (six 150 s noise-free
    runs, ≈ 6 CPU s: the check is what withdrew trial 36).
    """
    withdrawn = {"k": [0.9836], "k_u": [1.153], "gamma": [8570.0, 720.5], "alpha": [1791.0], "lam": 0.2651}
    fails = run_checks("ship_heading", withdrawn, names=["far_start"])["far_start"]
    assert len(fails) == 2 and all("predicted rate test" in f for f in fails), fails
    assert run_checks("ship_heading", HAND_GAINS["ship_heading"], names=["far_start"]) == {"far_start": []}
    assert run_checks("ship_heading", names=["far_start"]) == {"far_start": []}
    assert run_checks("rov_speed", names=["far_start"]) == {"far_start": []}     # no ROV case
