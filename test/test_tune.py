"""`tune`: an Optuna gain search on tuning plants drawn apart from the campaign's evaluation plants."""

import json

import pytest
from test_campaign import run

from marine_adaptive_control.campaign_space import draw_run, make_definition
from marine_adaptive_control.cli.tune import bound_name, bound_violations, gains_mapping, search_space
from marine_adaptive_control.settings import config_dir, load_yaml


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
    r = run("tune", "--example", "ship_heading", "--trials", 2, "--runs", 2, "--duration", 10, "--workers", 1,
            "--out", tmp_path)
    assert r.returncode == 0, r.stderr
    study = json.loads((tmp_path / "study.json").read_text())
    assert len(study["trials"]) == 2
    base = load_yaml(config_dir() / "ship_heading.yaml")
    first = study["trials"][0]["gains"]            # the config's own gains are the first trial
    assert first == {"k": list(base.gains.k), "k_u": list(base.gains.k_u), "gamma": list(base.gains.gamma),
                     "alpha": list(base.gains.alpha), "lam": base.gains.lam}
    best = min(study["trials"], key=lambda t: t["objective"])
    tuned = load_yaml(tmp_path / "ship_heading_tuned.yaml")
    assert [list(tuned.gains.k), list(tuned.gains.k_u), list(tuned.gains.gamma), list(tuned.gains.alpha),
            tuned.gains.lam] == [best["gains"][k] for k in ("k", "k_u", "gamma", "alpha", "lam")]
    assert tuned.replace(gains=base.gains) == base  # only the gains differ from the config
    assert study["stability_bound"] and study["command"].startswith("tune --example ship_heading")
    for t in study["trials"]:                      # every trial run is inside the sampled loop's bound
        assert bound_violations(study["definition"], t["gains"]) == []
    for t in study["refused"]:                     # and every refused one outside it, with the reasons
        assert t["refused"] and bound_violations(study["definition"], t["gains"])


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
                                           (["--sensors", "noisy"], "unknown sensor profile")])
def test_bad_arguments(tmp_path, extra, message):
    r = run("tune", "--runs", 2, "--duration", 5, "--out", tmp_path / "t", *extra)
    assert r.returncode == 2 and message in r.stderr
    assert not (tmp_path / "t").exists()
