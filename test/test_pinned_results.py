"""Pins today's offline results of the two paper examples, so restructuring cannot change them.

The numbers were computed with ``examples.summarize`` on the shipped ``config/rov_speed.yaml`` and
``config/ship_heading.yaml`` (what ``reproduce`` reports): first on main at commit 50fc67a, then again
after the hold correction became an exact zero-order-hold target (docs/sampled_hold.md, section 5: a
deliberate change of the discretisation; the Remark 2/3 baseline is unchanged), and again after it
targeted the arc-shifted u_d − ℓu̇_d and took the reference's part of u_d(t_k + h) from the reference
model, with the arc's mean acceleration in its predicted increment (docs/quality.md; baseline unchanged). Settling times
are on the 0.1 s sample grid and compare exactly; the other figures to 1e-12 relative (bit-identical in
this environment, a margin of a few ulps for a different BLAS summation order).
"""

import pytest

from marine_adaptive_control.examples import summarize
from marine_adaptive_control.settings import config_dir, load_yaml

REL = 1e-12

PINNED = {
    "rov_speed": {
        "settling_time_s": {"5%": 18.5, "2%": 22.900000000000002, "1%": 28.3},
        "final_estimates": {"m": 4.001646459891613, "d0": 0.999819041246022, "T": 0.9998699321804013},
        "rms_tracking_error": 5.132519222472506e-05,
        "rms_actuator_error": 0.00021196710137749245,
        "baseline_rms": 0.2101377644643778,
        "max_abs_u_c": 2.2544734019103965,
    },
    "ship_heading": {
        "settling_time_s": {"5%": 21.3, "2%": 29.6, "1%": 31.6},
        "final_estimates": {"m": 4.000950950293723, "d": 0.999982580730642, "T": 0.9999273316503137},
        "rms_tracking_error": 5.375275556212906e-06,
        "rms_actuator_error": 4.137449375390982e-06,
        # 0.01353908344805754 on 50fc67a; the anti-windup's rate-saturation test now looks at the actuator's
        # motion instead of |u_c − u| > ṙ_max T̂ (docs/noise.md §3), which changes only the Remark 3 baseline
        "baseline_rms": 0.01843933908764442,
        "max_abs_u_c": 0.10103102007333006,
    },
}


@pytest.mark.parametrize("example", sorted(PINNED))
def test_reproduce_summary_is_pinned(example):
    pinned = PINNED[example]
    summary, _, _ = summarize(load_yaml(config_dir() / f"{example}.yaml"))
    assert summary["settling_time_s"] == pinned["settling_time_s"]
    assert list(summary["final_estimates"]) == list(pinned["final_estimates"])
    for name, value in pinned["final_estimates"].items():
        assert summary["final_estimates"][name] == pytest.approx(value, rel=REL, abs=0), name
    for key in ("rms_tracking_error", "rms_actuator_error", "max_abs_u_c"):
        assert summary[key] == pytest.approx(pinned[key], rel=REL, abs=0), key
    assert summary["baseline"]["rms_tracking_error"] == pytest.approx(pinned["baseline_rms"], rel=REL, abs=0)
