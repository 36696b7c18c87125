"""Pins today's offline results of the two paper examples, so restructuring cannot change them.

The numbers were computed with ``examples.summarize`` on the shipped ``config/rov_speed.yaml`` and
``config/ship_heading.yaml`` (what ``reproduce`` reports): first on main at commit 50fc67a, then again
after the hold correction became an exact zero-order-hold target (docs/theory/sampled-hold.md, "Measured: T̂ over T = 0.1
… 5 s": a deliberate change of the discretisation; the Remark 2/3 baseline is unchanged), and again after it
targeted the arc-shifted u_d − ℓu̇_d and took the reference's part of u_d(t_k + h) from the reference
model, with the arc's mean acceleration in its predicted increment (docs/notes/campaign-targets.md; baseline unchanged),
and again when the shipped gains became `tune`'s choice (docs/notes/tuning.md; the baseline shares K and λ, so it
changed too). Settling times
are on the 0.1 s sample grid and compare exactly; the estimates and the command to 1e-12 relative (a margin of a
few ulps for a different BLAS kernel's summation order, e.g. OpenBLAS with ``OPENBLAS_CORETYPE=Haswell``). The RMS
errors are differences of states of the set-points' size, near zero: a summation order moves them by ulps of those
states, not of themselves (ship heading: 6e-18 rad, 1.3e-12 of the 4.6e-6 rad error, 0.02 ulp of the 0.35 rad
heading), so they compare to 1e-12 of the set-points' amplitude (ũ: of the
command's largest magnitude).
"""

import pytest

from marine_adaptive_control.runs.examples import resolve, summarize
from marine_adaptive_control.runs.settings import config_dir, load_yaml

pytestmark = pytest.mark.offline

REL = 1e-12

PINNED = {
    "rov_speed": {
        # with the gains before `tune`'s (K_v 2, K_u 3, Γ diag(40, 2), α 8): 5/2/1 % at 18.5 / 22.9 / 28.3 s
        "settling_time_s": {"5%": 12.3, "2%": 17.8, "1%": 21.6},
        "final_estimates": {"m": 4.001480045553445, "d0": 0.9999330128035289, "T": 0.9998046735236853},
        "rms_tracking_error": 4.628870560020946e-05,
        "rms_actuator_error": 0.00018831350802370078,
        "baseline_rms": 0.18816789717132432,
        "max_abs_u_c": 2.254302010124773,
    },
    "ship_heading": {
        # with the gains before `tune`'s (K_η 1.6, K_u 1, Γ diag(8000, 1000), α 3200, λ 0.24): 21.3 / 29.6 /
        # 31.6 s, baseline RMS 0.01843933908764442; with trial 36 of the second gated study (withdrawn: it
        # failed the far start, shipping_checks.far_start): 30.9 / 32.5 / 34.6 s
        "settling_time_s": {"5%": 30.700000000000003, "2%": 31.400000000000002, "1%": 35.1},
        "final_estimates": {"m": 4.001339149800589, "d": 1.0000713809264794, "T": 1.0002273377661604},
        "rms_tracking_error": 4.630980605667006e-06,
        "rms_actuator_error": 5.373199936790701e-06,
        "baseline_rms": 0.01336165564454762,
        "max_abs_u_c": 0.10139857941224682,
    },
}


@pytest.mark.parametrize("example", sorted(PINNED))
def test_reproduce_summary_is_pinned(example):
    pinned = PINNED[example]
    settings = load_yaml(config_dir() / f"{example}.yaml")
    summary, _, _ = summarize(settings)
    amplitude = float(abs(resolve(settings).schedule_values).max())   # the tracked signal's size
    assert summary["settling_time_s"] == pinned["settling_time_s"]
    assert list(summary["final_estimates"]) == list(pinned["final_estimates"])
    for name, value in pinned["final_estimates"].items():
        assert summary["final_estimates"][name] == pytest.approx(value, rel=REL, abs=0), name
    assert summary["max_abs_u_c"] == pytest.approx(pinned["max_abs_u_c"], rel=REL, abs=0)
    assert summary["rms_tracking_error"] == pytest.approx(pinned["rms_tracking_error"], rel=0, abs=REL * amplitude)
    assert summary["rms_actuator_error"] == pytest.approx(pinned["rms_actuator_error"], rel=0,
                                                          abs=REL * pinned["max_abs_u_c"])   # ũ: of the command's size
    assert summary["baseline"]["rms_tracking_error"] == pytest.approx(pinned["baseline_rms"], rel=0,
                                                                      abs=REL * amplitude)
