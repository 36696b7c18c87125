"""`campaign --sensors typical|harsh`: every run (batch core) is the single-run path's run, re-runnable alone.

Tiny campaigns (a few runs of 15 s) so the file stays fast on 2 cores; the executables are found as in
test_campaign.py.
"""

import json
import math

import pytest
from test_campaign import in_process_rows, rows, run

from marine_adaptive_control.campaigns.campaign_draws import read_definition
from marine_adaptive_control.campaigns.campaign_space import run_settings
from marine_adaptive_control.runs.assembly import run as run_single

pytestmark = [pytest.mark.offline, pytest.mark.slow]

NAMES = ("m", "d0", "T")


@pytest.fixture(scope="module")
def typical_campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("typ") / "c"
    r = run("campaign", "--example", "rov_speed", "--runs", 3, "--duration", 15, "--seed", 4, "--sensors", "typical",
            "--true-range", "0.5:2", "T=0.2s:2s", "--out", out, "--workers", 1, "--batch-size", 2, "--no-plots")
    assert r.returncode == 0, r.stderr
    return out


def test_each_run_is_reproduce_from_campaign(typical_campaign, tmp_path):
    out = typical_campaign
    table = rows(out)
    assert [row["run"] for row in table] == [0, 1, 2]
    assert len({row["seed"] for row in table}) == 3                      # each run its own sensor seed
    summary = json.loads((out / "campaign.json").read_text())
    assert summary["sensors"] == "typical" and summary["criteria"]["diverged_runs"] == sum(
        not row["stable"] for row in table)
    for k in (0, 2):
        rep = run("reproduce", "--from-campaign", out, "--run", k, "--out", tmp_path / f"r{k}", "--no-plots",
                  "--quiet")
        assert rep.returncode == 0, rep.stderr
        one = json.loads((tmp_path / f"r{k}" / "rov_speed" / "summary.json").read_text())
        assert one["sensors"] == "typical"
        assert one["final_estimates"] == {n: table[k][f"final.{n}"] for n in NAMES}
        assert [one["settling_time_s"][x] for x in ("5%", "2%", "1%")] == [
            table[k][c] for c in ("settled_5", "settled_2", "settled_1")]
        assert one["rms_tracking_error_true"] == table[k]["rms_tracking_error"]
        assert one["rms_tracking_error"] == table[k]["rms_tracking_error_measured"]
        # real sensors: the controller's measured error is not the plant's true one
        assert one["rms_tracking_error"] != one["rms_tracking_error_true"]


def test_rows_equal_assembly_run_with_the_profile(typical_campaign):
    out = typical_campaign
    definition = read_definition(out)
    assert rows(out)[1:] == in_process_rows(out, [1, 2])                # batching does not matter
    log = run_single(run_settings(definition, 1), sensors="typical")
    row = rows(out)[1]
    assert [log["theta_hat"][-1][0], log["theta_hat"][-1][1], log["T_hat"][-1][0]] == [
        row[f"final.{n}"] for n in NAMES]
    ideal = run_single(run_settings(definition, 1))                     # the profile changes the run
    assert ideal["T_hat"][-1][0] != row["final.T"]


def test_true_time_constants_in_seconds(typical_campaign):
    definition = read_definition(typical_campaign)
    assert definition["true_range"]["T"] == [0.2, 2.0]                  # seconds / base T (1 s)
    for row in rows(typical_campaign):
        assert 0.2 - 1e-12 <= row["true.T"] <= 2.0 + 1e-12
        assert 0.5 - 1e-12 <= row["true.m"] / 4.0 <= 2.0 + 1e-12


def test_reproduce_refuses_another_profile(typical_campaign, tmp_path):
    r = run("reproduce", "--from-campaign", typical_campaign, "--run", 0, "--sensors", "harsh",
            "--out", tmp_path)
    assert r.returncode == 2 and "--sensors typical" in r.stderr


def test_criteria_from_the_columns():
    from marine_adaptive_control.campaigns.campaign_report import criteria

    table = {"run": [0, 1, 2, 3], "stable": [True, True, True, False],
             "settled_5": [10.0, 150.0, 150.1, None], "settled_2": [20.0, 40.0, None, None],
             "settled_10": [5.0, 300.0, 301.0, None], "bound_time_s": [0.0, 0.5, 1.5, 0.0],
             "saturated_fraction": [0.0, 0.005, 0.02, 0.0], "rms_tracking_error": [1.0, 2.0, 3.0, None],
             "rms_tracking_error_measured": [1.5, 2.5, 3.5, None]}
    c = criteria(table, 600.0)
    assert c["fraction_within_5pct_from_150s"] == 0.5 and c["fraction_within_10pct_from_300s"] == 0.5
    assert c["fraction_within_2pct_from_100s"] == 0.5
    assert c["median_settled_2_s"] is None                               # 2 of 4 never settle: median ∞
    assert c["diverged_runs"] == 1 and c["max_bound_time_after_60s_s"] == 1.5
    assert c["runs_on_a_bound_over_1s_after_60s"] == 1
    assert c["saturated_fraction"] == {"max": 0.02, "median": 0.0025, "fraction_of_runs_below_1pct": 0.75}
    assert c["median_rms_tracking_error_true"] == 2.0 and c["median_rms_tracking_error_measured"] == 2.5
    assert math.isclose(criteria(table, 200.0)["fraction_within_5pct_from_150s"], 0.5)
    assert criteria(table, 200.0)["fraction_within_10pct_from_300s"] is None   # runs shorter than 300 s


def test_ship_harsh_rows_equal_single_runs(example_settings):
    from marine_adaptive_control.campaigns.campaign_cluster import run_campaign_batch
    from marine_adaptive_control.campaigns.campaign_space import make_definition

    base = example_settings("ship_heading", duration_s=10.0)
    definition = make_definition("ship_heading", base, runs=2, true_range=["0.5:2"], initial_range=["0.5:2"],
                                 seed=9, sensors="harsh")
    cols = run_campaign_batch(definition, [0, 1])["columns"]
    for i, k in enumerate((0, 1)):
        log = run_single(run_settings(definition, k), sensors="harsh")
        assert [cols[f"final.{n}"][i] for n in ("m", "d", "T")] == [
            log["theta_hat"][-1][0], log["theta_hat"][-1][1], log["T_hat"][-1][0]]
        assert cols["seed"][i] == run_settings(definition, k).seed
