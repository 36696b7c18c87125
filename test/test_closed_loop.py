"""Theorems 1 and 2 in the sampled closed loop (10 Hz, zero-order hold, RK4 plant), as shipped.

The example settings are the ones in config/; the paper examples' target is every estimate within 2 % of
its true value from t ≤ 50 s on. Off the paper's plant, the plants and starts are drawn from the campaign
space (``campaign_space``, the evaluation stream, fixed seed): not the tuning plants of the shipped gains
(docs/notes/tuning.md).
"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from marine_adaptive_control.campaigns.campaign_draws import draw_run
from marine_adaptive_control.campaigns.campaign_space import make_definition, run_settings
from marine_adaptive_control.runs.batch_runs import BATCH_TOLERANCES, run_batch
from marine_adaptive_control.runs.examples import run, summarize, summarize_log
from marine_adaptive_control.runs.settings import config_dir, load_yaml

pytestmark = [pytest.mark.offline, pytest.mark.slow]

TUNING_RECORDS = Path(__file__).resolve().parents[1] / "studies" / "tuning"


def settings(example, **changes):
    s = load_yaml(config_dir() / f"{example}.yaml")
    return s.replace(**changes) if changes else s


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_paper_example_meets_target(example):
    s = settings(example)
    summary, log, base_log = summarize(s)
    assert summary["stable"] and summary["completed"]
    st = summary["settling_time_s"]
    assert st["2%"] is not None and st["2%"] <= 50.0, st
    assert st["1%"] is not None, st
    for name, val in summary["final_estimates"].items():
        assert abs(val / summary["true_values"][name] - 1.0) < 0.01, (name, val)
    # tracking errors go to zero: the second half is far below the first seconds' error
    err = np.abs(log["eta_tilde"] if s.mode == "position" else log["error"])[:, 0]
    t = log["t"]
    assert err[t > s.duration_s / 2].max() < 0.05 * err[t < 30].max()
    assert np.abs(log["u_tilde"][t > s.duration_s / 2]).max() < 0.05 * np.abs(log["u_tilde"][t < 30]).max()
    # estimates stay bounded
    assert np.all(np.isfinite(log["theta_hat"])) and np.abs(log["theta_hat"]).max() < 10 * 6
    # the baseline is reported side by side
    assert summary["baseline"]["rms_tracking_error"] > summary["rms_tracking_error"]
    assert summary["baseline"]["rms_tracking_error_ratio_baseline_over_adaptive"] > 1.0


#: Seed of the closed-loop tests' draws from the campaign space (the *evaluation* stream, as ``campaign
#: --seed CLOSED_LOOP_SEED`` draws them); ``tune`` draws its plants from the tuning stream
#: (``campaign_draws.STREAMS``), so these plants are not the ones the shipped gains were tuned on.
CLOSED_LOOP_SEED = 20261216
CAMPAIGN_RUNS = 24
#: The campaign spaces: the default campaign's (every true factor in [0.5, 2], the shipped projection box)
#: and the wide-actuator space of the campaign targets (actuator time constant 0.1-3 s, which needs the T̂ box
#: widened to hold 0.25-4x of it; docs/notes/campaign-targets.md).
SPACES = {
    "default": (["0.5:2"], {}),
    "wide-actuator": (["0.5:2", "T=0.1s:3s"], {"T_min": (0.02,), "T_max": (15.0,)}),
}
#: Runs of the 24 allowed to settle (2 %) after 100 s (see test_converges_over_the_campaign_space).
SLOW_RUNS_ALLOWED = {("rov_speed", "default"): 0, ("rov_speed", "wide-actuator"): 0,
                     ("ship_heading", "default"): 0, ("ship_heading", "wide-actuator"): 0}


def campaign_draw(example, space, runs=CAMPAIGN_RUNS, duration=300.0):
    """(definition, per-run settings) of ``runs`` runs drawn as ``campaign`` draws them."""
    true_range, box = SPACES[space]
    base = settings(example, duration_s=duration)
    if box:
        base = base.replace(adaptation=dataclasses.replace(base.adaptation, **box))
    d = make_definition(example, base, runs=runs, true_range=true_range, initial_range=["0.25:4"],
                        seed=CLOSED_LOOP_SEED)
    return d, [run_settings(d, k) for k in range(runs)]


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_closed_loop_plants_are_not_the_tuning_plants(example):
    """The study records (studies/tuning/) name their tuning draws; none of their plants is drawn here."""
    records = sorted(TUNING_RECORDS.glob(f"{example}*_study.json"))          # every study of this example
    assert records
    tuned_on = set()
    for record in records:
        study = json.loads(record.read_text())
        for tuning in study.get("definitions", {"": study["definition"]}).values():    # one per sensor profile
            assert tuning["stream"] == "tuning"
            tuned_on |= {tuple(draw_run(tuning, k)[0].values()) for k in range(tuning["runs"])}
    for space in SPACES:
        d, _ = campaign_draw(example, space)
        drawn = {tuple(draw_run(d, k)[0].values()) for k in range(d["runs"])}
        assert len(drawn) == d["runs"] and not drawn & tuned_on


@pytest.mark.parametrize("space", sorted(SPACES))
@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_converges_over_the_campaign_space(example, space):
    """Shipped gains, 24 plants and starts drawn from the campaign space (true factors 0.5-2, initial
    estimates 0.25-4x the truth), run together in the batch core for 300 s (about 3 CPU s per case).

    The controller is never told the truth. The campaign targets' noise-free criteria: every run is stable, no estimate
    sits on a projection bound after 60 s, the median 2 % settling time is ≤ 50 s, every estimate of every
    run ends within 2 % of the truth, and ≥ 99 % of the runs have every estimate within 2 % from 100 s on.
    Held out over 1000 runs (docs/notes/tuning.md, the shipped gains, `tune`'s) that fraction is 100 % / 100 %
    (ROV) and 99.6 % / 99.7 % (ship) in the default / wide-actuator space. Here all 24 runs must do it in both
    spaces (the medians of this draw: ROV 30.5 / 32.6 s, ship 43.7 / 46.1 s). (Before the hold refinements of
    docs/notes/campaign-targets.md, 3 of the ship's wide-actuator draws, fast actuators, settled after 280 s; with the
    gains chosen by the first gated ship study, studies/tuning/ship_heading_gated_first_study.json, one default-space
    draw settled at 100.9 s: that is why that choice was not shipped.)
    """
    d, runs = campaign_draw(example, space)
    res = run_batch(runs)
    settled = dict(zip([name for name, _ in BATCH_TOLERANCES], res["settled"].T))
    assert res["stable"].all()
    assert np.all(res["bound_time_s"] == 0.0)
    assert not np.isnan(settled["2%"]).any(), settled["2%"]
    assert np.sum(settled["2%"] > 100.0) <= SLOW_RUNS_ALLOWED[example, space], settled["2%"]
    assert np.median(settled["2%"]) <= 50.0, settled["2%"]
    truth = np.array([[r.true_values[n] for n in d["parameters"]] for r in runs])
    assert np.all(np.abs(res["final"] / truth - 1.0) < 0.02)


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_hold_correction_removes_the_time_constant_bias(example):
    """A plain zero-order hold leaves T̂ several percent high (≈ T + h/2); the corrected law does not."""
    s = settings(example, duration_s=300.0)
    plain = summarize_log(s, run(s.replace(hold_compensation=False)))["final_estimates"]["T"]
    fixed = summarize_log(s, run(s))["final_estimates"]["T"]
    assert plain > 1.02, plain
    assert abs(fixed - 1.0) < 0.005, fixed


def test_baseline_is_the_negligible_actuator_law():
    s = settings("rov_speed", duration_s=60.0)
    log = run(s, law_name="negligible_actuator")
    # Remark 2: u_c = u_d, and no time-constant adaptation
    assert np.allclose(log["u_c"], log["u_d"])
    assert np.all(log["T_hat"] == log["T_hat"][0])


@pytest.mark.parametrize("example", ["vessel_velocity", "vessel_position"])
def test_multi_dof_vessel_converges(example):
    s = settings(example)
    log = run(s)
    summary = summarize_log(s, log)
    assert summary["stable"]
    t = log["t"]
    err = np.linalg.norm(log["eta_tilde"] if s.mode == "position" else log["error"], axis=1)
    assert err[t > s.duration_s - 50].max() < 0.05 * err.max()
    # ũ: the tunnel thrusters' lag (T = 0.3 s) is only 3 samples long, so a sampling floor of ũ remains
    # (O(h²), see docs/theory/sampled-hold.md); its RMS still falls by more than 10x.
    u_t = log["u_tilde"]
    assert np.sqrt(np.mean(u_t[t > s.duration_s - 50] ** 2)) < 0.1 * np.sqrt(np.mean(u_t[t < 50] ** 2))
    for name, val in summary["final_estimates"].items():
        assert abs(val / summary_true(s)[name] - 1.0) < 0.05, (name, val)
    # each thruster has its own time-constant estimate, and they differ
    assert log["T_hat"].shape[1] == 4
    assert len(set(np.round(log["T_hat"][-1], 3))) > 1


def summary_true(s):
    from marine_adaptive_control.runs.examples import true_values
    return true_values(s)


def test_log_grows_linearly():
    s = settings("rov_speed", duration_s=100.0)
    a = run(s)
    b = run(s.replace(duration_s=200.0))
    assert len(b) == 2 * len(a) - 1
    assert b.nbytes <= 2.05 * a.nbytes
    # and the log doubles, it does not grow per row
    from marine_adaptive_control.core.runner import SampleLog
    log = SampleLog({"x": (3,)}, capacity=4)
    caps = set()
    for i in range(1000):
        log.append(x=np.full(3, i))
        caps.add(log._cap)
    assert caps == {4, 8, 16, 32, 64, 128, 256, 512, 1024}
    assert np.array_equal(log["x"][:, 0], np.arange(1000))
