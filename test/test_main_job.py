"""The main job (`run_examples`): an example end to end over DDS, one MCAP, summary from the MCAP.

Runs the installed executable exactly as `ros2 run marine_adaptive_control run_examples` would, and
checks the MCAP file with the independent reader (mcap + mcap_ros2), the set-point changes published
during the run, and the convergence summary computed from the recording. The main job runs each example
with ``ideal`` and ``typical`` sensors; to stay cheap, this test runs the ROV with ``ideal`` and the ship
with ``typical`` sensors (its heading at 10 Hz and yaw rate at 50 Hz on odom, no acceleration topic),
and the 6-DOF BlueROV2 Heavy for 10 s of its 100 Hz lockstep (the main job flies 150 s).
"""

import json
import os
import subprocess
from pathlib import Path

import pytest
from ros_processes import new_domain_id

pytestmark = [pytest.mark.lockstep, pytest.mark.slow]

PKG = "marine_adaptive_control"


def installed(name):
    try:
        from ament_index_python.packages import get_package_prefix

        exe = Path(get_package_prefix(PKG)) / "lib" / PKG / name
    except Exception:  # noqa: BLE001
        exe = None
    if exe is None or not exe.is_file():
        if os.environ.get("MARINE_ADAPTIVE_CONTROL_DEV_ENV") == "1":
            pytest.fail(f"{name} is not installed in the colcon install space")
        pytest.skip(f"{name} not installed; run `bash scripts/dev.sh test`")
    return str(exe)


@pytest.mark.parametrize("example,ref_topic,sensors", [("rov_speed", "/rov/reference/speed", "ideal"),
                                                       ("ship_heading", "/ship/reference/heading", "typical")])
def test_example_end_to_end_over_dds(tmp_path, example, ref_topic, sensors):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    domain = new_domain_id()
    r = subprocess.run([installed("run_examples"), "--examples", example, "--out", str(tmp_path),
                        "--domain-id", str(domain), "--sensors", sensors], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    out = tmp_path / example / sensors
    mcap = out / f"{example}.mcap"
    assert mcap.is_file() and not (out / f"{example}.mcap.part").exists()

    with open(mcap, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts
        topics = {ch.topic: ch for ch in summary.channels.values()}
        ns = "/rov/" if example == "rov_speed" else "/ship/"
        streams = ("odom", "accel", "joint_states", "u_c", "estimates") if sensors == "ideal" else \
            ("odom", "joint_states", "u_c", "estimates")
        for t in streams:
            assert ns + t in topics, sorted(topics)
            assert counts[topics[ns + t].id] > 1000   # 150 s at 10 Hz
        if sensors == "typical":   # each sensor at its own rate: yaw rate 50 Hz on odom, rudder 20 Hz; no v̇
            assert ns + "accel" not in topics and ns + "imu" not in topics, sorted(topics)
            assert counts[topics[ns + "odom"].id] >= 150 * 50 and counts[topics[ns + "joint_states"].id] >= 150 * 20
        for ch in summary.channels.values():
            assert summary.schemas[ch.schema_id].encoding == "ros2msg"
            assert "offered_qos_profiles" in ch.metadata
        setpoints = [m.data for _, _, _, m in reader.iter_decoded_messages(topics=[ref_topic])]
        f.seek(0)
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert len(set(setpoints)) >= 3, setpoints           # the set-point changed during the run
    assert "marine_adaptive_control.run" in meta

    s = json.loads((out / "summary.json").read_text())
    assert s["sensors"] == sensors
    # ideal: the paper's result; typical: what the offline run with the same sensors achieves (5 % by 72 s)
    level, by, final = ("2%", 60.0, 0.02) if sensors == "ideal" else ("5%", 100.0, 0.05)
    assert s["settling_time_s"][level] is not None and s["settling_time_s"][level] <= by, s["settling_time_s"]
    for name, val in s["final_estimates"].items():
        assert abs(val / s["true_values"][name] - 1) < final, (name, val)
    assert f"| {example} | {sensors} |" in (tmp_path / "ros_summary.md").read_text()
    if sensors == "typical":   # judged on the truth (the simulator's ground_truth), as the offline run is
        from marine_adaptive_control.runs import examples
        from marine_adaptive_control.runs.settings import load_yaml

        assert s["log"]["messages_per_topic"].get(ns + "ground_truth", 0) > 1000, s["log"]
        settings = load_yaml(Path(__file__).resolve().parent.parent / "config" / f"{example}.yaml")
        offline = examples.summarize_log(settings, examples.run(settings, sensors="typical"))
        for key in ("rms_tracking_error", "rms_tracking_error_true"):
            assert s[key] == pytest.approx(offline[key], rel=0.05), (key, s[key], offline[key])
    for png in ("states.png", "estimates.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


#: Simulated seconds of the BlueROV2 test run (the main job flies 150 s): the first hold and half the first leg.
BLUEROV2_TEST_DURATION_S = 10.0


def test_bluerov2_heavy_end_to_end_over_dds(tmp_path):
    """``run_examples --examples bluerov2_heavy`` for 10 s (1001 lockstep steps at 100 Hz over DDS: about 15 s of CPU
    — four node processes, the report and a 10 s offline closed loop — and 25 s of wall time at load 3, 60 s at
    load 25; the main job's 150 s run is too long for the suite). The set-points go on ``reference/pose`` (the
    schedule's waypoints as PoseStamped); the MCAP holds every step of every stream; and, with ideal sensors in
    lockstep, the recorded run is the offline closed loop of the same settings on the set-points the controller
    used (``controller_state``), to rounding — so the 6-DOF frames, the hold and the law went through ROS
    unchanged. The summary's T̂ errors are those of the recorded T̂ (100 % at t = 0: T̂(0) = 2T).
    """
    import numpy as np
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from marine_adaptive_control.core.runner import simulate
    from marine_adaptive_control.logs.log_report import load_log, ros_settings
    from marine_adaptive_control.runs import examples
    from marine_adaptive_control.runs.example_registry import get as get_example
    from marine_adaptive_control.runs.settings import config_dir
    from marine_adaptive_control.vehicles import VehicleFrames

    example, dur = "bluerov2_heavy", BLUEROV2_TEST_DURATION_S
    r = subprocess.run([installed("run_examples"), "--examples", example, "--out", str(tmp_path), "--domain-id",
                        str(new_domain_id()), "--sensors", "ideal", "typical", "--duration", str(dur)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "typical skipped" in r.stdout                      # 6-DOF: ideal sensors only over ROS
    out = tmp_path / example / "ideal"
    mcap = out / f"{example}.mcap"
    assert mcap.is_file() and not (tmp_path / example / "typical").exists()
    steps = int(round(dur * 100)) + 1
    with open(mcap, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts
        topics = {ch.topic: ch for ch in summary.channels.values()}
        for t in ("u_c", "estimates", "controller_state", "wrench"):   # the controller answers each stamp once
            assert counts[topics["/bluerov2/" + t].id] == steps, t      # lockstep: one per step, none lost
        # The simulator publishes a state again, same stamp, when no answer came within LOCKSTEP_RESEND_S
        # (CI once: 1004 odom for 1001 steps while the controller's start gate waited for the recorder):
        # every step's stamp, none lost, and nothing but such repeats.
        want = {k * 10_000_000 for k in range(steps)}                   # t_k = k h, h = 10 ms [ns]
        for t in ("odom", "accel", "joint_states"):
            stamps = [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                      for _, _, _, m in reader.iter_decoded_messages(topics=["/bluerov2/" + t])]
            assert set(stamps) == want, (t, sorted(want - set(stamps))[:5], sorted(set(stamps) - want)[:5])
        poses = [m.pose for _, _, _, m in reader.iter_decoded_messages(topics=["/bluerov2/reference/pose"])]
    cfg = config_dir() / "offline" / f"{example}.yaml"
    settings = ros_settings(cfg, dur, get_example(example).offline_only_keys)
    sched = examples.make_schedule(settings)
    frames = VehicleFrames(example)
    for pose, t_switch in zip(poses, (0.0, 5.0), strict=True):   # the waypoints of 0 s and 5 s, in ENU
        want = frames.to_ros(sched(t_switch), np.zeros(6), np.zeros(6)).pose
        got = (pose.position.x, pose.position.y, pose.position.z, pose.orientation.x, pose.orientation.y,
               pose.orientation.z, pose.orientation.w)
        assert np.allclose(got, want, atol=1e-12), (got, want)

    rec = load_log(mcap, settings=settings, namespace="/bluerov2").arrays
    h = settings.sample_time
    setpoints = rec["setpoint"]
    offline = simulate(examples.make_plant(settings), examples.make_controller(settings),
                       lambda t: setpoints[int(round(t / h))], dur)
    for key in ("eta", "u_c", "T_hat", "theta_hat"):
        assert np.allclose(np.asarray(offline[key]), rec[key], rtol=1e-9, atol=1e-9), key

    s = json.loads((out / "summary.json").read_text())
    assert s["samples"] == steps and s["adaptive"]["completed"] and s["sensors"] == "ideal"
    err = s["T_hat_error_pct"]
    truth = examples.true_values(settings)
    T_true = [truth[k] for k in err["final"]]
    assert list(err["final"].values()) == pytest.approx(100 * np.abs(rec["T_hat"][-1] / T_true - 1), rel=1e-9)
    assert max(err["max_from"]["0"].values()) == pytest.approx(100.0)   # T̂(0) = 0.1 s = 2 T
    assert set(err["max_from"]) == {"0"} and s["targets_met"]["T_hat_within_5pct_from_s"] is None   # too short
    pos_err = np.linalg.norm(rec["eta"][:, :3] - rec["x_d"][:, :3], axis=1)[rec["t"] >= dur / 2]
    assert s["adaptive"]["position_rms_m"] == pytest.approx(float(np.sqrt(np.mean(pos_err ** 2))), rel=1e-12)
    assert f"| {example} | ideal | {dur:.0f} s |" in (tmp_path / "ros_summary.md").read_text()
    for png in ("estimates.png", "errors.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
