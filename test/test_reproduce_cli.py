"""The `reproduce` command as a user runs it: `ros2 run marine_adaptive_control reproduce ...`.

Runs the installed executable found through the ament index exactly as `ros2 run` does (first prefix on
AMENT_PREFIX_PATH that has the package, then `<prefix>/lib/<pkg>/<exe>`); falls back to
`python -m marine_adaptive_control.cli.reproduce` outside the dev.sh environment.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.offline

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def reproduce_cmd():
    try:
        from ament_index_python.packages import get_package_prefix

        exe = Path(get_package_prefix("marine_adaptive_control")) / "lib" / "marine_adaptive_control" / "reproduce"
        if exe.is_file():
            return [str(exe)]
    except Exception:  # noqa: BLE001 - not installed through colcon
        pass
    if os.environ.get("MARINE_ADAPTIVE_CONTROL_DEV_ENV") == "1":
        pytest.fail("reproduce is not installed in the colcon install space")
    return [sys.executable, "-m", "marine_adaptive_control.cli.reproduce"]


def run(*args, timeout=300):
    return subprocess.run(reproduce_cmd() + list(args), capture_output=True, text=True, timeout=timeout)


def test_help():
    r = run("--help")
    assert r.returncode == 0
    for word in ("--example", "--true", "--initial", "--out", "rov_speed", "ship_heading"):
        assert word in r.stdout


@pytest.mark.slow
@pytest.mark.parametrize("example,true,initial", [
    ("rov_speed", ["m=2", "d0=0.5", "T=0.5"], ["m=1", "d0=0.25", "T=0.2"]),
    ("ship_heading", ["m=2", "d=0.5", "T=0.5"], ["m=1", "d=0.25", "T=0.2"]),
])
def test_writes_summary_and_figures(tmp_path, example, true, initial):
    r = run("--example", example, "--true", *true, "--initial", *initial, "--duration", "80", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    out = tmp_path / example
    summary = json.loads((out / "summary.json").read_text())
    expected_true = {k: float(v) for k, v in (kv.split("=") for kv in true)}
    assert summary["true_values"] == expected_true
    assert summary["initial_estimates"] == {k: float(v) for k, v in (kv.split("=") for kv in initial)}
    assert set(summary["final_estimates"]) == set(expected_true)
    assert set(summary["settling_time_s"]) == {"5%", "2%", "1%"}
    assert summary["settling_time_s"]["2%"] is not None and summary["settling_time_s"]["2%"] < 50
    for key in ("rms_tracking_error", "rms_actuator_error"):
        assert 0 < summary[key] < 0.01
    b = summary["baseline"]
    assert {"stable", "rms_tracking_error", "rms_tracking_error_ratio_baseline_over_adaptive"} <= set(b)
    assert summary["settings"]["duration_s"] == 80.0
    for name in ("states", "estimates", "baseline"):
        data = (out / f"{name}.png").read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 20_000
    assert "2 %:" in r.stdout and "adaptive run 100 %" in r.stdout  # progress and result lines


@pytest.mark.parametrize("args,message", [
    (["--true", "mass=2"], "true_values.mass"),
    (["--true", "m=abc"], "not a number"),
    (["--true", "m"], "NAME=VALUE"),
    (["--initial", "T=-1"], "time constant"),
    (["--example", "submarine"], "invalid choice"),
    (["--set", "gains.k_u=[0.0]"], "gains.k_u"),
    (["--config", "/nonexistent.yaml"], "cannot read config"),
])
def test_bad_arguments_give_clear_errors(tmp_path, args, message):
    r = run(*args, "--out", str(tmp_path), "--no-plots")
    assert r.returncode == 2
    assert message in r.stderr
    assert "Traceback" not in r.stderr


def test_initial_estimates_outside_the_box_are_one_line_naming_each(tmp_path):
    """A rough start outside the projection box (the shipped ship's box ends at m̂ = 100, T̂ = 10 s): one error
    line naming every estimate outside, its value and its bounds, exit 2, no run, no traceback.
    """
    r = run("--example", "ship_heading", "--initial", "m=300", "d=0.5", "T=30", "--out", str(tmp_path),
            "--no-plots")
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, r.stderr
    assert "m = 300 not in [0.5, 100] (adaptation.theta_min/max)" in lines[0]
    assert "T = 30 not in [0.05, 10] (adaptation.T_min/max)" in lines[0]
    assert "d =" not in lines[0]                  # inside its bounds: not named
    assert not (tmp_path / "ship_heading" / "summary.json").exists()
