"""Theorems 1 and 2 in the sampled closed loop (10 Hz, zero-order hold, RK4 plant), as shipped.

The example settings are the ones in config/; the target is every estimate within 2 % of its true
value from t ≤ 50 s on.
"""

import numpy as np
import pytest

from marine_adaptive_control.examples import run, summarize, summarize_log
from marine_adaptive_control.settings import config_dir, load_yaml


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


@pytest.mark.parametrize("example,truth,initial", [
    ("rov_speed", {"m": 2.0, "d0": 0.5, "T": 0.5}, {"m": 1.0, "d0": 0.25, "T": 0.2}),
    ("rov_speed", {"m": 6.0, "d0": 2.0, "T": 1.5}, {"m": 2.0, "d0": 0.5, "T": 0.4}),
    ("ship_heading", {"m": 2.0, "d": 0.5, "T": 0.5}, {"m": 1.0, "d": 0.25, "T": 0.2}),
    ("ship_heading", {"m": 6.0, "d": 2.0, "T": 1.5}, {"m": 2.0, "d": 0.5, "T": 0.4}),
])
def test_converges_for_other_true_parameters(example, truth, initial):
    """Same controller settings, other plants: the controller is never told the truth."""
    s = settings(example, true_values=truth, initial_estimates=initial)
    summary = summarize_log(s, run(s))
    assert summary["stable"]
    assert summary["settling_time_s"]["2%"] is not None and summary["settling_time_s"]["2%"] <= 50.0
    for name, val in summary["final_estimates"].items():
        assert abs(val / truth[name] - 1.0) < 0.01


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
    # (O(h²), see docs/sampled_hold.md); its RMS still falls by more than 10x.
    u_t = log["u_tilde"]
    assert np.sqrt(np.mean(u_t[t > s.duration_s - 50] ** 2)) < 0.1 * np.sqrt(np.mean(u_t[t < 50] ** 2))
    for name, val in summary["final_estimates"].items():
        assert abs(val / summary_true(s)[name] - 1.0) < 0.05, (name, val)
    # each thruster has its own time-constant estimate, and they differ
    assert log["T_hat"].shape[1] == 4
    assert len(set(np.round(log["T_hat"][-1], 3))) > 1


def summary_true(s):
    from marine_adaptive_control.examples import true_values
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
