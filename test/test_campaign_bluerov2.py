"""`campaign --example bluerov2_heavy`: the 6-DOF campaign end to end, its run draws and `reproduce --from-campaign`.

The 6-DOF campaign runs each run through the single-run path inside the Dask task
(marine_adaptive_control/campaigns/single_run_campaign.py), so "batch ≡ single" is the same function; what can go
wrong is
the draw of run K, the settings' round trip through campaign_definition.json, the row's columns and the
re-run from the folder, which these tests check. Runs are 2 s at 100 Hz (≈ 0.2 s CPU each). The file costs
≈ 9 s CPU (24 s wall, run serially on the loaded machine), mostly its two local Dask clusters (the campaign
and its resume): the Dask path end to end is what a campaign user runs.
"""

import json
import math

import pyarrow.parquet as pq
import pytest

from marine_adaptive_control.campaigns import campaign_cluster
from marine_adaptive_control.campaigns import single_run_campaign as bc
from marine_adaptive_control.campaigns.campaign_draws import draw_run, read_definition
from marine_adaptive_control.campaigns.campaign_space import make_definition
from marine_adaptive_control.cli import campaign, reproduce
from marine_adaptive_control.runs import analysis, assembly
from marine_adaptive_control.runs.settings import SettingsError, config_dir, load_yaml
from marine_adaptive_control.vehicles import bluerov2_heavy
from marine_vehicle_data import bluerov2_heavy as data

pytestmark = [pytest.mark.offline, pytest.mark.slow]

CONFIG = config_dir() / "offline" / "bluerov2_heavy.yaml"
NAMES = list(data.DATA.parameter_names) + list(data.DATA.time_constant_names)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def base(duration=2.0):
    return load_yaml(CONFIG).replace(duration_s=duration)


def rows(out):
    return pq.read_table(out / "runs.parquet").to_pylist()


@pytest.fixture(scope="module")
def small_campaign(tmp_path_factory):
    """Three runs of 2 s on a local cluster of one worker, one run per batch (a cluster start: ≈ 3 s CPU)."""
    out = tmp_path_factory.mktemp("bluerov2") / "c"
    argv = ["--example", "bluerov2_heavy", "--runs", "3", "--true-range", "0.5:2", "T=0.8:1.25", "--duration", "2",
            "--seed", "4", "--out", str(out), "--workers", "1", "--batch-size", "1", "--quiet"]
    assert campaign.main(argv) == 0
    return out, argv


def test_campaign_writes_the_table_summary_and_figures(small_campaign):
    out, _ = small_campaign
    table = rows(out)
    assert [r["run"] for r in table] == [0, 1, 2]
    for prefix in ("true.", "initial.", "final."):
        assert {prefix + n for n in NAMES} <= set(table[0])
    for col in ("settled_5", "settled_2", "settled_1", "rms_tracking_error", "stable", "settings_hash",
                *bc.EXTRA_COLUMNS):
        assert col in table[0]
    definition = read_definition(out)
    for k, row in enumerate(table):
        truth, init, seed = draw_run(definition, k)
        assert row["seed"] == seed
        assert {n: row[f"true.{n}"] for n in NAMES} == truth
        assert {n: row[f"initial.{n}"] for n in NAMES} == data.WU2018_ESTIMATES == init   # the datasheet start
        assert row["stable"] and row["rms_tracking_error"] == row["position_rms_m"] > 0
        assert all(0.8 <= row[f"true.{n}"] / 0.05 <= 1.25 for n in data.DATA.time_constant_names)   # T=0.8:1.25
        assert row["true.dl2"] == 0.0                                           # a zero true value stays 0
        assert row["thrusters_settled_5"] is None                               # T̂(0) = 2T: not in 2 s
    summary = json.loads((out / "campaign.json").read_text())
    assert summary["example"] == "bluerov2_heavy" and summary["runs"] == summary["stable_runs"] == 3
    assert summary["initial_range"] == bc.DATASHEET
    b = summary["bluerov2"]
    assert b["fraction_every_thruster_T_within_5pct_from"] == {"60": None, "120": None, "300": None}
    assert b["position_rms_m"]["max"] == max(r["position_rms_m"] for r in table)
    assert b["fraction_tracking_targets_met"] == 1.0
    assert summary["runs_per_second"] > 0 and summary["simulated_seconds_per_wall_second"] > 0
    for path in summary["figures"].values():
        with open(path, "rb") as f:
            assert f.read(8) == PNG_MAGIC


def test_reproduce_from_campaign_equals_the_row(small_campaign, tmp_path, capsys):
    out, _ = small_campaign
    assert reproduce.main(["--from-campaign", str(out), "--run", "2", "--out", str(tmp_path), "--no-plots"]) == 0
    got = json.loads((tmp_path / "bluerov2_heavy" / "summary.json").read_text())
    assert got["campaign_row"] == rows(out)[2]
    s = bc.run_settings(read_definition(out), 2)
    alone = analysis.summarize_pose_log(s, assembly.run(s))
    assert alone["position_rms_m"] == rows(out)[2]["position_rms_m"]             # the common run path's run
    assert got["adaptive"]["final_estimates"] == {n: rows(out)[2][f"final.{n}"] for n in NAMES}
    with pytest.raises(SystemExit):
        reproduce.main(["--from-campaign", str(out), "--run", "1", "--sensors", "typical", "--out", str(tmp_path)])
    assert "ran with --sensors ideal" in capsys.readouterr().err


def test_resume_runs_only_the_missing_batch(small_campaign):
    out, argv = small_campaign
    before = rows(out)
    manifest = json.loads((out / "manifest.json").read_text())
    part = out / "parts" / "batch-00001.parquet"
    part.unlink()
    kept = (out / "parts" / "batch-00000.parquet").read_bytes()
    assert campaign.main(argv) == 0                 # a second local cluster (≈ 3 s CPU)
    summary = json.loads((out / "campaign.json").read_text())
    assert summary["batches_run_now"] == 1 and manifest["batches"] == 3
    assert (out / "parts" / "batch-00000.parquet").read_bytes() == kept
    assert rows(out) == before


def test_definition_ranges_and_starts():
    b = base()
    d = make_definition("bluerov2_heavy", b, runs=4, true_range=["0.5:2", "T=0.02s:0.1s"],
                        initial_range=["0.8:1.25"], seed=1)
    assert d["initial_range"]["m1"] == [0.8, 1.25] and "initial_values" not in d
    assert all(d["true_range"][n] == pytest.approx([0.4, 2.0]) for n in data.DATA.time_constant_names)
    for k in range(4):
        truth, init, _ = draw_run(d, k)
        assert all(0.02 - 1e-12 <= truth[n] <= 0.1 + 1e-12 for n in data.DATA.time_constant_names)
        assert len({truth[n] for n in data.DATA.time_constant_names}) == 8           # one draw per thruster
        assert all(truth[n] == 0.0 or 0.8 <= init[n] / truth[n] <= 1.25 for n in NAMES)
        s = bc.run_settings(d, k)
        assert dict(s.true_values) == truth and dict(s.initial_estimates) == init
        assert s.duration_s == 2.0 and s.gains == b.gains
    again = make_definition("bluerov2_heavy", b, runs=4, true_range=["0.5:2"], initial_range=None, seed=1)
    assert again["initial_values"] == {n: b.initial_estimates[n] for n in NAMES}


BAD = [
    (["--sensors", "typical"], "ideal sensors only"),
    (["--initial-range", "0.001:4"], "projection box"),
    (["--true-range", "0.5:2", "T=0.001s:0.1s"], "shorter than the plant's RK4 step"),
    (["--true-range", "0.5:2", "X=1:2"], "unknown parameter 'X'"),
    (["--set", "gains.k=[-1]"], "gains.k"),
    (["--set", "nosuch=1"], "nosuch"),
    (["--duration", "0"], "--duration"),
]


@pytest.mark.parametrize("extra,message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_arguments_fail_before_anything_starts(tmp_path, monkeypatch, capsys, extra, message):
    monkeypatch.setattr(campaign_cluster, "connect", lambda *a, **k: pytest.fail("a cluster was started"))
    out = tmp_path / "c"
    with pytest.raises(SystemExit) as exc:
        campaign.main(["--example", "bluerov2_heavy", "--runs", "2", "--duration", "2", "--out", str(out)] + extra)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_a_long_campaign_is_refused_with_its_estimate(tmp_path, capsys):
    assert campaign.main(["--example", "bluerov2_heavy", "--runs", "1000", "--duration", "300",
                          "--out", str(tmp_path / "c"), "--workers", "2"]) == 2
    err = capsys.readouterr().err
    assert "longer than 1 h" in err and "1,000 runs x 30,001 samples" in err


def test_summary_of_the_thruster_criterion():
    table = {"thrusters_settled_5": [30.0, 119.99, None, 150.0], "position_rms_m": [0.01, 0.02, None, 0.06],
             "attitude_rms_deg": [0.1, 0.2, None, 0.3], "position_max_m": [0.1] * 4,
             "attitude_max_deg": [1.0] * 4, "max_thrust_N": [10.0] * 4}
    got = bc.summarize_extra(table, 300.0, bluerov2_heavy.TARGETS["ideal"])
    assert got["fraction_every_thruster_T_within_5pct_from"] == {"60": 0.25, "120": 0.5, "300": 0.75}
    assert got["thrusters_settled_5_s"]["never_or_unstable"] == 1
    assert got["fraction_tracking_targets_met"] == 0.5
    assert math.isclose(got["position_rms_m"]["max"], 0.06)
    with pytest.raises(SettingsError, match="ideal sensors only"):
        bc.make_definition("bluerov2_heavy", base(), runs=1, true_range=["1:1"], initial_range=None, seed=0,
                           sensors="harsh")
