"""Pins today's offline results of the two paper examples, so restructuring cannot change them.

The numbers were computed on main (commit 50fc67a) with ``examples.summarize`` on the shipped
``config/rov_speed.yaml`` and ``config/ship_heading.yaml`` (what ``reproduce`` reports). Settling times
are on the 0.1 s sample grid and compare exactly; the other figures to 1e-12 relative (bit-identical in
this environment, a margin of a few ulps for a different BLAS summation order).
"""

import pytest

from marine_adaptive_control.examples import summarize
from marine_adaptive_control.settings import config_dir
from marine_adaptive_control.settings import load_yaml

REL = 1e-12

PINNED = {
    "rov_speed": {
        "settling_time_s": {"5%": 18.6, "2%": 23.200000000000003, "1%": 28.3},
        "final_estimates": {"m": 4.000808573225642, "d0": 0.99986169461056, "T": 0.9977382801761379},
        "rms_tracking_error": 0.00014821498212019038,
        "rms_actuator_error": 0.0005064085449556338,
        "baseline_rms": 0.2101377644643778,
        "max_abs_u_c": 2.2567435121353445,
    },
    "ship_heading": {
        "settling_time_s": {"5%": 20.5, "2%": 29.700000000000003, "1%": 31.8},
        "final_estimates": {"m": 3.99989812511898, "d": 1.000019755198128, "T": 0.9991514852526456},
        "rms_tracking_error": 7.636963936033493e-06,
        "rms_actuator_error": 4.48391262516279e-05,
        # 0.01353908344805754 on 50fc67a; the anti-windup's rate-saturation test now looks at the actuator's
        # motion instead of |u_c − u| > ṙ_max T̂ (docs/noise.md §3), which changes only the Remark 3 baseline
        "baseline_rms": 0.01843933908764442,
        "max_abs_u_c": 0.10253753752451258,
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
