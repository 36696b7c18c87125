"""The offline ``bluerov2_heavy`` example (the ``thrusters_and_pose`` summary of the common run path): a shortened
closed loop, and ``reproduce --example bluerov2_heavy``.

The full example (240 s) is reported in the summary it writes; here its first 40 s (the first pass
through the waypoints: 3 m north, dive with a 90° turn, 3 m east) with the shipped settings, flown by
the adaptive law, the known-parameter law and the PID baseline (three 40 s runs at 100 Hz, the module's
fixture). Figures measured for this window (ideal sensors; see the bounds' comments) are asserted with
margin.
"""

import json

import numpy as np
import pytest
import yaml

from marine_adaptive_control.cli import reproduce
from marine_adaptive_control.runs.analysis import summarize_thrusters_and_pose
from marine_adaptive_control.runs.assembly import make_controller
from marine_adaptive_control.runs.settings import SettingsError, config_dir, from_mapping, load_yaml
from marine_adaptive_control.runs.vehicle_settings import resolve
from marine_adaptive_control.vehicles import bluerov2_heavy
from marine_vehicle_data import bluerov2_heavy as data

pytestmark = [pytest.mark.offline, pytest.mark.slow]

SHORT_S = 40.0
#: [vB22]'s measured maximum wrench [X, Y, Z] N, [K, M, N] N·m and top surge speed (shared reference).
WRENCH_LIMITS = np.array([85.0, 85.0, 120.0, 26.0, 14.0, 22.0])
TOP_SPEED = 0.72
#: The PID baseline over the same 40 s (measured 0.44 cm and 0.064°; the adaptive law 0.21 cm, 0.039°).
PID_POS_MAX, PID_ATT_MAX = 0.008, 0.12


@pytest.fixture(scope="module")
def short_run():
    s = load_yaml(config_dir() / "offline" / "bluerov2_heavy.yaml").replace(duration_s=SHORT_S)
    return (s,) + summarize_thrusters_and_pose(s)


def test_the_example_starts_from_the_wu2018_datasheet_and_the_von_benzon_plant(short_run):
    s = short_run[0]
    assert dict(s.initial_estimates) == pytest.approx(data.WU2018_ESTIMATES, rel=1e-3)
    assert dict(resolve(s).true_values) == dict(data.DATA.true_values)
    assert s.sample_rate_hz == 100.0 and s.limits.u_max[0] > -s.limits.u_min[0]   # forward > reverse


def test_adaptive_law_tracks_and_identifies_over_the_first_pass(short_run):
    _, summary, *_ = short_run
    a = summary["adaptive"]
    assert a["completed"]
    assert a["position_rms_m"] <= 0.010       # measured 0.0021 m (20–40 s)
    assert a["attitude_rms_deg"] <= 0.2       # measured 0.039°
    T_hat = np.array([a["final_estimates"][k] for k in data.DATA.time_constant_names])
    assert np.all(np.abs(T_hat / 0.05 - 1.0) <= 0.03)      # measured 2.5 % horizontal (α = 0.07), 0.8 % vertical
    # Net buoyancy W − B (Wu 2018: −2 N, von Benzon: +0.98 N) is identified while hovering.
    assert a["final_estimates"]["w_minus_b"] == pytest.approx(data.TRUE_THETA["w_minus_b"], rel=0.01)  # 0.02 %


def test_known_parameter_law_is_the_yardstick(short_run):
    summary = short_run[1]
    k, r = summary["known"], summary["ratio_adaptive_over_known"]
    assert k["position_rms_m"] <= 5e-5 and k["attitude_rms_deg"] <= 1e-3      # measured 5.6e-6 m, 6.8e-5°
    assert r["position_rms_m"] > 1.0 and r["attitude_rms_deg"] > 1.0
    assert summary["targets_met"]["T_hat_within_5pct_from_s"] is None           # 40 s: too short to judge
    assert summary["sampled_loop_violations"] == []     # core.stability bounds hold for the run's |u̇_d|max


def test_the_pilot_stays_within_the_vehicle_envelope(short_run):
    _, _, log, known_log, pid_log = short_run
    B = bluerov2_heavy.spec().B
    for lg in (log, known_log, pid_log):
        wrench = np.abs(np.asarray(lg["u"]) @ B.T).max(axis=0)
        assert np.all(wrench <= WRENCH_LIMITS), wrench
        assert np.linalg.norm(np.asarray(lg["v"])[:, :3], axis=1).max() <= TOP_SPEED


def test_reproduce_runs_the_example(tmp_path, capsys):
    code = reproduce.main(["--example", "bluerov2_heavy", "--duration", "4", "--out", str(tmp_path),
                           "--no-plots", "--quiet", "--true", "dq1=150"])
    assert code == 0
    path = capsys.readouterr().out.strip().splitlines()[-1]
    with open(path) as f:
        summary = json.load(f)
    assert summary["example"] == "bluerov2_heavy" and summary["true_values"]["dq1"] == 150.0
    names = data.DATA.parameter_names + data.DATA.time_constant_names
    assert list(summary["adaptive"]["final_estimates"]) == list(names)
    assert set(summary["ratio_adaptive_over_known"]) == {"position_rms_m", "attitude_rms_deg"}


@pytest.mark.parametrize("argv, message", [
    (["--true", "mass=3"], "true_values.mass: unknown for vehicle bluerov2_heavy"),
    (["--duration", "-1"], "duration_s: -1 is below the minimum 0"),
    (["--set", "pid.k_p=[1, 2]"], "pid.k_p: expected 1 or 6 values, got 2"),
])
def test_reproduce_refuses_what_the_example_does_not_take(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        reproduce.main(["--example", "bluerov2_heavy", "--out", str(tmp_path), "--no-plots"] + argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_bad_settings_name_the_setting():
    doc = yaml.safe_load((config_dir() / "offline" / "bluerov2_heavy.yaml").read_text())["/**"]["ros__parameters"]
    with pytest.raises(SettingsError, match="gainz: unknown setting"):
        from_mapping(dict(doc, gainz={}))
    with pytest.raises(SettingsError, match="gains.k_u"):
        from_mapping(dict(doc, gains={"k_u": [-1.0]}))
    with pytest.raises(SettingsError, match=r"schedule_values: need 6 value\(s\) per switch time"):
        from_mapping(dict(doc, reference={"schedule_times": [0.0], "schedule_values": [1.0, 2.0]}))
    with pytest.raises(SettingsError, match=r"initial_pose: expected 6 values"):
        from_mapping(dict(doc, initial_pose=[0.0, 1.0]))
    for pid, message in (({"k_v": [-1.0]}, r"pid.k_v: -1 must be > 0"),
                         ({"k_i": [-1.0]}, r"pid.k_i: -1 is below the minimum 0"),
                         ({"kd": [1.0]}, r"pid.kd: unknown")):
        with pytest.raises(SettingsError, match=message):
            from_mapping(dict(doc, pid=pid))
    with pytest.raises(SettingsError, match=r"pid.k_p: vehicle rov_surge has no PID baseline"):
        resolve(from_mapping({"pid": {"k_p": [1.0]}, "reference": {"schedule_values": [0.5]}}))
    doc["gains"]["k"] = [1.0, 2.0]
    with pytest.raises(SettingsError, match=r"gains.k: expected 1 or 6 values, got 2"):
        make_controller(from_mapping(doc))


def test_the_ros_main_job_runs_the_example_with_ideal_sensors_only(capsys, tmp_path):
    """The main job offers bluerov2_heavy (its run over DDS: test_main_job.py); a sensor profile over ROS
    is refused for the 6-DOF vehicle, before any node starts.
    """
    from marine_adaptive_control.cli import run_examples
    from marine_adaptive_control.runs.example_registry import main_job_examples

    assert "bluerov2_heavy" in main_job_examples()
    with pytest.raises(SystemExit) as exc:
        run_examples.main(["--examples", "bluerov2_heavy", "--sensors", "typical", "--out", str(tmp_path)])
    assert exc.value.code == 2 and "with --sensors ideal only" in capsys.readouterr().err


def test_pid_gains_keep_a_45_degree_phase_margin_in_every_loop():
    """The shipped PID gains are ArduSub's ratios scaled per axis to 45° of phase margin of the velocity /
    rate loop (K_v + K_i/s)·e^{−sh/2}/((Ts + 1)s) against the thruster lag T and the hold's delay h/2.
    """
    g, T, h = bluerov2_heavy.PID_DEFAULTS, 0.05, 0.01
    w = np.logspace(-1, 3, 400001)
    for i in range(6):
        L = (g["k_v"][i] + g["k_i"][i] / (1j * w)) * np.exp(-0.5j * w * h) / ((1j * w * T + 1) * 1j * w)
        k = np.argmin(np.abs(np.abs(L) - 1.0))                 # gain crossover
        assert 180.0 + np.degrees(np.angle(L[k])) == pytest.approx(45.0, abs=0.1), i


def test_the_pid_baseline_flies_the_same_pattern(short_run):
    s, summary, log, _, pid_log = short_run
    p, r = summary["pid"], summary["ratio_pid_over_adaptive"]
    assert p["completed"] and summary["pid_gains"] == {k: tuple(v) for k, v in bluerov2_heavy.PID_DEFAULTS.items()}
    assert p["position_rms_m"] <= PID_POS_MAX and p["attitude_rms_deg"] <= PID_ATT_MAX
    assert r["position_rms_m"] == pytest.approx(p["position_rms_m"] / summary["adaptive"]["position_rms_m"])
    assert r["position_rms_m"] > 1.0 and r["attitude_rms_deg"] > 1.0     # measured 2.1 and 1.6
    # the PID adapts nothing: its estimate columns stay at the datasheet values it was set up from
    assert np.array_equal(np.asarray(pid_log["theta_hat"])[-1], np.asarray(log["theta_hat"])[0])
