"""The learning status of closed-loop runs (the offline log's per-step codes and the run summary's ``learning``):
a frigate-class ship on the shipped ship config, whose every exciting sample the anti-windup freezes, is reported
blocked by saturation with the warning; the shipped examples learn and never warn; the dead zone, a bound and a
law that does not adapt T̂ each give their own status.
"""

import numpy as np
import pytest

from marine_adaptive_control.core import learning_status as ls
from marine_adaptive_control.runs import examples
from marine_adaptive_control.runs.overrides import apply_sets
from marine_adaptive_control.runs.settings import config_dir, from_mapping, load_yaml, to_mapping

pytestmark = [pytest.mark.offline, pytest.mark.slow(seconds=10)]

#: A frigate-class Nomoto ship (K = 0.18 1/s, T = 27 s: m = 150, d = 5.56) with a 1 s rudder servo, ±30°, 10°/s,
#: from a rough start (m̂ 300, d̂ 11.1, T̂ 3 s), on the shipped ship config (its ±20° heading steps, gains and
#: reference model) with the projection box widened so the truth lies inside.
FRIGATE = ["true_values={m: 150.0, d: 5.56, T: 1.0}", "initial_estimates={m: 300.0, d: 11.1, T: 3.0}",
           "limits.u_min=[-0.5235988]", "limits.u_max=[0.5235988]", "limits.rate_max=[0.1745329]",
           "adaptation.theta_max=[1000.0, 100.0]", "duration_s=640.0"]


def _settings(example, sets=()):
    m = to_mapping(load_yaml(config_dir() / f"{example}.yaml"))
    apply_sets(m, list(sets))
    return from_mapping(m)


@pytest.fixture(scope="module")
def frigate():
    s = _settings("ship_heading", FRIGATE)
    log = examples.run(s)
    return s, log, examples.summarize_log(s, log)["learning"]


def test_the_frigate_is_reported_blocked_by_saturation_with_the_warning(frigate):
    s, log, learning = frigate
    for name in ("theta", "T"):
        g = learning["groups"][name]
        assert g["warnings"], name
        first = g["warnings"][0]
        assert first["reason"] == "frozen_saturation" and first["t_s"] <= 60.0, first
        assert g["blocked_while_reference_moves"] and g["reason"] == "frozen_saturation"
        assert g["run_fractions"]["frozen_saturation"] > 0.9 and g["run_fractions"]["adapting"] < 0.02, g
        assert g["seconds_warned"] > 500.0
    # ... and the codes are the facts: a frozen_saturation step clipped the rudder and left θ̂ where it was,
    # an adapting one moved it
    codes = log["learning"][:-1, 0]
    moved = np.any(np.diff(log["theta_hat"], axis=0) != 0.0, axis=1)
    clipped = np.abs(log["u_c"][:-1, 0]) == s.limits.u_max[0]
    assert np.array_equal(moved, codes == ls.ADAPTING)
    frozen = codes == ls.FROZEN_SATURATION
    assert frozen.sum() > 5000 and np.all(clipped[frozen]) and not np.any(moved[frozen])


def test_the_shipped_rov_learns_from_the_start_and_never_warns():
    s = load_yaml(config_dir() / "rov_speed.yaml")
    log = examples.run(s)
    first = log["t"] < 50.0
    for g, name in enumerate(ls.GROUPS):
        assert np.mean(log["learning"][first, g] == ls.ADAPTING) > 0.95, name
    learning = examples.summarize_log(s, log)["learning"]
    for name in ls.GROUPS:
        assert learning["groups"][name]["warnings"] == [] and learning["groups"][name]["status"] == "adapting"


def test_the_shipped_ship_never_warns():
    s = load_yaml(config_dir() / "ship_heading.yaml")
    learning = examples.summarize_log(s, examples.run(s))["learning"]
    for name in ls.GROUPS:
        g = learning["groups"][name]
        assert g["warnings"] == [] and g["run_fractions"]["adapting"] > 0.9, g


def test_the_dead_zone_is_learning_as_intended_and_a_bound_blocks():
    s = _settings("rov_speed", ["adaptation.dead_zone=1000.0", "duration_s=60.0"])
    learning = examples.summarize_log(s, examples.run(s))["learning"]["groups"]
    assert learning["theta"]["run_fractions"]["within_dead_zone"] > 0.95 and not learning["theta"]["warnings"]
    # the box's upper bounds at the start, below the truth (m 4, d0 1): θ̂ leaves them only while the speed steps
    # down, and on them it cannot move (at_bound); T̂ learns on (pushed to its own floor now and then by the wrong θ̂)
    s = _settings("rov_speed", ["adaptation.theta_max=[2.0, 0.5]", "duration_s=60.0"])
    log = examples.run(s)
    codes = log["learning"][:-1, 0]
    at_bound = codes == ls.AT_BOUND
    assert at_bound.mean() > 0.3
    assert np.all(np.diff(log["theta_hat"], axis=0)[at_bound] == 0.0)
    assert np.all(np.any(log["theta_hat"][:-1][at_bound] == [2.0, 0.5], axis=1))
    learning = examples.summarize_log(s, log)["learning"]["groups"]
    assert learning["T"]["run_fractions"]["adapting"] > 0.8 and not learning["T"]["warnings"]


def test_the_remark_baseline_does_not_adapt_T():
    s = _settings("rov_speed", ["duration_s=20.0"])
    log = examples.run(s, law_name="negligible_actuator")
    assert np.all(log["learning"][:, 1] == ls.OFF)
    assert np.mean(log["learning"][:, 0] == ls.ADAPTING) > 0.95


def test_reproduce_says_the_frigate_is_not_learning(tmp_path, capsys):
    import json

    from marine_adaptive_control.cli import reproduce

    assert reproduce.main(["--example", "ship_heading", "--true", "m=150", "d=5.56", "T=1", "--initial", "m=300",
                           "d=11.1", "T=3", "--set", *FRIGATE[2:-1], "--duration", "100", "--no-plots",
                           "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("[reproduce] learning:"))
    assert "θ̂ adapting" in line and "BLOCKED while the reference moves from t = 40.0 s (frozen_saturation" in line
    summary = json.loads((tmp_path / "ship_heading" / "summary.json").read_text())
    assert summary["learning"]["groups"]["theta"]["warnings"][0] == {"t_s": 40.0, "reason": "frozen_saturation"}
