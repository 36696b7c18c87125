"""Closed loop with the `typical` sensor profile on plants and starts other than the defaults.

Measured (seed 1, 400 s): ship (m, d, T) = (3, 1.5, 2) from (10, 3, 3): every estimate within 3.6 % from
200 s on, means within 0.7 %; ROV (3, 1.5, 1.5) from (6, 0.6, 0.6): within 4.8 %, means within 0.8 % (θ̂'s
product filter 0.5 s in velocity mode, docs/noise.md §5; it was 3.5 % / 0.2 % with 3 s).
"""

import numpy as np
import pytest

from marine_adaptive_control import examples
from marine_adaptive_control.settings import config_dir, load_yaml
from marine_adaptive_control.vehicles import make_vehicle
from marine_sim.sensors import TYPICAL

CASES = {
    "ship_heading": ({"m": 3.0, "d": 1.5, "T": 2.0}, {"m": 10.0, "d": 3.0, "T": 3.0}, 0.05, "eta"),
    "rov_speed": ({"m": 3.0, "d0": 1.5, "T": 1.5}, {"m": 6.0, "d0": 0.6, "T": 0.6}, 0.05, "v"),
}


@pytest.mark.parametrize("example", sorted(CASES))
def test_typical_sensors_other_plant_and_start(example):
    true, init, max_dev, noise_q = CASES[example]
    s = load_yaml(config_dir() / f"{example}.yaml")
    s = s.replace(duration_s=400.0, seed=1, true_values={**s.true_values, **true},
                  initial_estimates={**s.initial_estimates, **init})
    log = examples.run(s, sensors="typical")
    summary = examples.summarize_log(s, log)
    assert summary["stable"] and summary["completed"]
    veh = make_vehicle(s.vehicle)
    names = list(veh.parameter_names) + list(veh.time_constant_names)
    est = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1)
    rel = est / np.array([true[n] for n in names]) - 1.0
    late = log["t"] >= 200.0
    assert np.abs(rel[late]).max() <= max_dev, dict(zip(names, np.abs(rel[late]).max(axis=0)))
    assert np.abs(rel[late].mean(axis=0)).max() <= 0.01, dict(zip(names, rel[late].mean(axis=0)))
    # judged on the truth: the plant's true tracking error within 1.5x the noise sigma
    sigma = TYPICAL[s.vehicle][noise_q][1]
    assert summary["rms_tracking_error_true"] <= 1.5 * sigma


def test_reproduce_sensors_option(tmp_path):
    import json

    from marine_adaptive_control.cli.reproduce import main

    assert main(["--example", "ship_heading", "--sensors", "typical", "--duration", "20", "--no-plots",
                 "--quiet", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "ship_heading" / "summary.json").read_text())
    assert summary["sensors"] == "typical"
    assert summary["rms_tracking_error_true"] > 0 and summary["rms_tracking_error"] > 0
    assert summary["rms_tracking_error_true"] != summary["rms_tracking_error"]     # noise: they differ
    assert summary["baseline"]["rms_tracking_error_true_ratio_baseline_over_adaptive"] > 0
    with pytest.raises(SystemExit) as exc:
        main(["--example", "ship_heading", "--sensors", "awful", "--out", str(tmp_path)])
    assert exc.value.code == 2


def test_ideal_profile_is_the_noise_free_paper_run():
    s = load_yaml(config_dir() / "rov_speed.yaml").replace(duration_s=20.0)
    a, b = examples.run(s), examples.run(s, sensors="ideal")
    np.testing.assert_array_equal(a["theta_hat"], b["theta_hat"])
    np.testing.assert_array_equal(a["u_c"], b["u_c"])
