"""Pins today's offline results of the two paper examples, so restructuring cannot change them.

The numbers were computed with ``examples.summarize`` on the shipped ``config/rov_speed.yaml`` and
``config/ship_heading.yaml`` (what ``reproduce`` reports): first on main at commit 50fc67a, then again
after the hold correction became an exact zero-order-hold target (docs/sampled_hold.md, section 5: a
deliberate change of the discretisation; the Remark 2/3 baseline is unchanged), and again (the ROV) when
its shipped gains became `tune`'s (docs/tuning.md; the earlier values are in the comment). Settling times
are on the 0.1 s sample grid and compare exactly; the other figures to 1e-12 relative (bit-identical in
this environment, a margin of a few ulps for a different BLAS summation order).
"""

import pytest

from marine_adaptive_control.examples import summarize
from marine_adaptive_control.settings import config_dir, load_yaml

REL = 1e-12

PINNED = {
    "rov_speed": {
        # gains from `tune` (docs/tuning.md); with the earlier hand-searched gains (K_v 2, K_u 3, Γ diag(40, 2),
        # α 8): 5/2/1 % at 18.5/23.0/28.3 s, m̂ 4.001135643079158, d̂0 0.9998609851000958, T̂ 0.9977063320748378,
        # RMS 1.592898473358541e-4 / 6.124560100127363e-4, baseline 0.2101377644643778, |u_c| 2.2564446401121034
        "settling_time_s": {"5%": 20.5, "2%": 22.8, "1%": 28.6},
        "final_estimates": {"m": 4.000704262069196, "d0": 0.999874869670072, "T": 0.9973751390739732},
        "rms_tracking_error": 0.00014666687005051676,
        "rms_actuator_error": 0.0005488353059942915,
        "baseline_rms": 0.2120306191436785,
        "max_abs_u_c": 2.256507229159138,
    },
    "ship_heading": {
        "settling_time_s": {"5%": 21.1, "2%": 30.200000000000003, "1%": 31.700000000000003},
        "final_estimates": {"m": 4.000005833612878, "d": 0.9999880800203129, "T": 0.9992789804074133},
        "rms_tracking_error": 7.938193263385024e-06,
        "rms_actuator_error": 4.737844249650853e-05,
        # 0.01353908344805754 on 50fc67a; the anti-windup's rate-saturation test now looks at the actuator's
        # motion instead of |u_c − u| > ṙ_max T̂ (docs/noise.md §3), which changes only the Remark 3 baseline
        "baseline_rms": 0.01843933908764442,
        "max_abs_u_c": 0.10207503737899434,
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
