"""log_report and the offline tools on MCAP logs: round trip, truncation, corruption (no ROS processes).

A log is synthesised from the offline closed loop (``examples.run``) the way the nodes publish it
(simulator: odom/accel/joint_states in REP-103 frames stamped t_k; controller: u_c and estimates
stamped t_k; /clock), serialised with rclpy and written by the package's MCAP writer with the
recorder's run metadata. log_report must give the offline arrays back; damaged copies of the file
(many cut points, flipped bytes) must never crash ``log_report``, ``replay --report`` or ``recover``.
"""

import json
import random
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import AccelStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from ros_processes import installed_or_module  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension  # noqa: E402

from marine_adaptive_control import __version__  # noqa: E402
from marine_adaptive_control.logs import log_report  # noqa: E402
from marine_adaptive_control.logs.mcap_io import Ros2McapWriter  # noqa: E402
from marine_adaptive_control.ros import ros_bridge as bridge  # noqa: E402
from marine_adaptive_control.runs import examples  # noqa: E402
from marine_adaptive_control.runs.settings import load_yaml, to_mapping  # noqa: E402
from marine_adaptive_control.vehicles import (
    VehicleFrames,  # noqa: E402
    make_vehicle,  # noqa: E402
)
from marine_adaptive_control.vehicles.frames import yaw_to_quaternion  # noqa: E402

pytestmark = pytest.mark.offline

REPO_ROOT = Path(__file__).resolve().parent.parent
PKG = "marine_adaptive_control"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
STREAM_QOS = {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}
LATCHED_QOS = {"history": "keep_last", "depth": 1, "reliability": "reliable", "durability": "transient_local"}
DURATION_S = 20.0


def _time(ns):
    return Time(sec=ns // 10 ** 9, nanosec=ns % 10 ** 9)


def synthesize(path, config="rov_speed.yaml", duration=DURATION_S, lockstep=True, chunk_size=4096, skip_u_c=(),
               settings=None, setpoints=(), state=False, law_name=None):
    """Write the offline run of ``config`` as the nodes and the recorder would; returns (settings, log).

    ``state``: also write the controller's ``controller_state`` (what the law computed, the learning status codes).

    ``setpoints``: (log time [ns], topic, type name, message) of set-point messages; given, the run's
    metadata says the controller took its set-points from topics (else: from its schedule).
    """
    settings = settings or load_yaml(REPO_ROOT / "config" / config).replace(duration_s=duration)
    log = examples.run(settings, law_name=law_name)
    veh = make_vehicle(settings.vehicle)
    frames = VehicleFrames(settings.vehicle)
    names = list(veh.parameter_names) + list(veh.time_constant_names)
    h_ns = int(round(1e9 / settings.sample_rate_hz))
    meta = {
        "example": settings.example, "vehicle": settings.vehicle, "mode": settings.mode, "law": settings.law,
        "true_values": json.dumps(examples.true_values(settings)),
        "initial_estimates": json.dumps(examples.initial_estimates(settings)),
        "gains": json.dumps(to_mapping(settings.gains)), "settings": json.dumps(to_mapping(settings)),
        "package_version": __version__, "config_file": config, "use_sim_time": "true",
        "lockstep": "true" if lockstep else "false", "setpoint_source": "topics" if setpoints else "schedule",
        "namespace": "/",
    }
    w = Ros2McapWriter(path, chunk_size=chunk_size, fsync=False, overwrite=True)
    w.add_metadata("marine_adaptive_control.run", meta)
    for topic, type_name, qos in (("/clock", "rosgraph_msgs/msg/Clock", STREAM_QOS),
                                  ("/odom", "nav_msgs/msg/Odometry", STREAM_QOS),
                                  ("/accel", "geometry_msgs/msg/AccelStamped", STREAM_QOS),
                                  ("/joint_states", "sensor_msgs/msg/JointState", STREAM_QOS),
                                  ("/u_c", "std_msgs/msg/Float64MultiArray", STREAM_QOS),
                                  ("/estimates", "sensor_msgs/msg/JointState", STREAM_QOS),
                                  ("/reference/speed", "std_msgs/msg/Float64", LATCHED_QOS)) + (
                                      (("/controller_state", "sensor_msgs/msg/JointState", STREAM_QOS),) if state
                                      else ()) + tuple(
                                      (t, n, LATCHED_QOS) for t, n in sorted({(t, n) for _, t, n, _ in setpoints})):
        w.add_channel(topic, type_name, [qos])
    if setpoints:
        for log_ns, topic, _, msg in setpoints:
            w.write(topic, serialize_message(msg), log_ns)
    else:   # a set-point the controller ignores (it runs its schedule)
        w.write("/reference/speed", serialize_message(Float64(data=0.8)), 0)
    for k in range(len(log["t"])):
        t_ns = k * h_ns
        stamp = _time(t_ns)
        ros = frames.to_ros(log["eta"][k], log["v"][k], log["v_dot"][k])
        w.write("/clock", serialize_message(Clock(clock=stamp)), t_ns)
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, "odom", "base_link"
        odom.pose.pose.position.x, odom.pose.pose.position.y = float(ros.pose[0]), float(ros.pose[1])
        o = odom.pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in yaw_to_quaternion(ros.pose[2]))
        odom.twist.twist.linear.x, odom.twist.twist.linear.y = float(ros.twist[0]), float(ros.twist[1])
        odom.twist.twist.angular.z = float(ros.twist[2])
        w.write("/odom", serialize_message(odom), t_ns, t_ns)
        acc = AccelStamped()
        acc.header.stamp = stamp
        acc.accel.linear.x, acc.accel.linear.y = float(ros.accel[0]), float(ros.accel[1])
        acc.accel.angular.z = float(ros.accel[2])
        w.write("/accel", serialize_message(acc), t_ns, t_ns)
        js = JointState()
        js.header.stamp, js.name = stamp, list(veh.actuator_names)
        js.position = [float(x) for x in log["u"][k]]
        w.write("/joint_states", serialize_message(js), t_ns, t_ns)
        cmd = Float64MultiArray()
        cmd.layout.dim = [MultiArrayDimension(label=",".join(veh.actuator_names), size=veh.p, stride=veh.p)]
        cmd.data = [float(x) for x in log["u_c"][k]]
        if k not in skip_u_c:
            w.write("/u_c", serialize_message(cmd), t_ns + 1000)
        est = JointState()
        est.header.stamp, est.name = stamp, names
        est.position = [float(x) for x in log["theta_hat"][k]] + [float(x) for x in log["T_hat"][k]]
        w.write("/estimates", serialize_message(est), t_ns + 2000, t_ns)
        if state:   # as the controller node packs it (nodes/controller.py)
            values = np.concatenate([log[key][k] for key, _ in bridge.STATE_FIELDS] + [[0.0], log["learning"][k],
                                                                                        [log["reference_moving"][k]]])
            w.write("/controller_state", serialize_message(bridge.named_values_message(
                stamp, bridge.state_names(veh) + list(bridge.LEARNING_STATE), values)), t_ns + 3000, t_ns)
    assert w.close() == Path(path)
    return settings, log


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    settings, log = synthesize(path)
    return path, settings, log


def test_round_trip_gives_the_offline_arrays(synthetic):
    path, settings, log = synthetic
    data = log_report.load_log(path)
    a = data.arrays
    assert data.read.complete and not data.notes, data.notes
    assert data.settings == settings
    n = len(log["t"])
    assert n == int(round(DURATION_S * settings.sample_rate_hz)) + 1 and len(a["t"]) == n
    np.testing.assert_allclose(a["t"], log["t"], rtol=0, atol=1e-12)
    # Estimates and commands travel as float64: exact. States go through the REP-103 frame conversion.
    for key in ("theta_hat", "T_hat", "u_c", "u"):
        assert np.array_equal(a[key], log[key]), key
    for key in ("eta", "v", "v_dot"):
        np.testing.assert_allclose(a[key], log[key], rtol=0, atol=1e-12)
    # What the controller does not publish is recomputed from the recorded inputs.
    rec = data.recomputation
    assert rec["samples"] == n and rec["setpoint_source"] == "schedule"
    assert rec["max_abs_estimate_difference"] < 1e-9
    for key in ("x_d", "x_d_dot", "u_d", "u_tilde", "error", "setpoint"):
        np.testing.assert_allclose(a[key], log[key], rtol=0, atol=1e-9, err_msg=key)
    # the learning status codes too (the recomputed controller's steps)
    assert np.array_equal(a["learning"], log["learning"]) and np.array_equal(a["reference_moving"],
                                                                             log["reference_moving"])


@pytest.mark.parametrize("example, topic", [("vessel_position", "/reference/pose"),
                                            ("vessel_velocity", "/reference/twist")])
def test_pose_and_twist_setpoints_are_recomputed_as_the_controller_took_them(tmp_path, example, topic):
    """A run driven by PoseStamped / TwistStamped set-points, logged without ``controller_state``: the
    report rebuilds the set-point, reference and estimates from those messages (every DOF at once), as
    the offline run with the same set-points on its schedule computed them.
    """
    values = [[3.0, 0.0, 0.5], [3.0, 2.0, -0.3]] if example == "vessel_position" else [[1.0, 0.0, 0.0],
                                                                                       [0.5, 0.2, 0.1]]
    times = [0.0, 8.0]
    settings = load_yaml(REPO_ROOT / "config" / f"{example}.yaml")
    settings = settings.replace(duration_s=15.0, reference=settings.reference.__class__(**{
        **{f: getattr(settings.reference, f) for f in settings.reference.__dataclass_fields__},
        "schedule_times": tuple(times), "schedule_values": tuple(x for v in values for x in v),
        "repeat_period": 0.0}))
    frames, zero = VehicleFrames(settings.vehicle), np.zeros(3)
    msgs = []
    for t, v in zip(times, values):
        stamp = _time(int(t * 1e9))
        if topic == "/reference/pose":
            msg = bridge.pose_message(stamp, "odom", frames.to_ros(np.array(v), zero, zero).pose)
            msgs.append((int(t * 1e9), topic, "geometry_msgs/msg/PoseStamped", msg))
        else:
            msg = bridge.twist_message(stamp, "base_link", frames.to_ros(zero, np.array(v), zero).twist)
            msgs.append((int(t * 1e9), topic, "geometry_msgs/msg/TwistStamped", msg))
    path = tmp_path / f"{example}.mcap"
    settings, log = synthesize(path, settings=settings, setpoints=msgs)
    data = log_report.load_log(path)
    rec, a = data.recomputation, data.arrays
    assert rec["setpoint_source"] == "topics" and rec["samples"] == len(log["t"])
    np.testing.assert_allclose(a["setpoint"], log["setpoint"], rtol=0, atol=1e-12)
    assert rec["max_abs_estimate_difference"] < 1e-9
    for key in ("x_d", "x_d_dot", "u_d", "error"):
        np.testing.assert_allclose(a[key], log[key], rtol=0, atol=1e-9, err_msg=key)


def test_missing_commands_are_paired_by_receive_time_and_filled_by_recomputation(tmp_path):
    skip = {0, 5, 6, 100}
    settings, log = synthesize(tmp_path / "gaps.mcap", duration=15.0, skip_u_c=skip)
    data = log_report.load_log(tmp_path / "gaps.mcap")
    assert any("paired each with the newest u_c" in n for n in data.notes), data.notes
    a = data.arrays
    assert np.all(np.isfinite(a["u_c"]))
    keep = [k for k in range(len(log["t"])) if k not in skip]
    assert np.array_equal(a["u_c"][keep], log["u_c"][keep])            # paired with their own u_c
    np.testing.assert_allclose(a["u_c"][sorted(skip)], log["u_c"][sorted(skip)], rtol=0, atol=1e-9)  # recomputed


def test_summary_equals_the_offline_summary(synthetic):
    path, settings, log = synthetic
    data = log_report.load_log(path)
    got = log_report.summarize(data, with_baseline=False)
    want = examples.summarize_log(settings, log)
    assert got["completed"] and got["stable"]
    assert got["final_estimates"] == want["final_estimates"]
    assert got["settling_time_s"] == want["settling_time_s"]
    assert got["rms_tracking_error"] == pytest.approx(want["rms_tracking_error"], rel=1e-6)
    assert got["true_values"] == examples.true_values(settings)
    assert got["learning"] == want["learning"] and got["learning"]["groups"]["theta"]["status"] == "adapting"


def test_the_learning_status_is_read_from_the_recorded_controller_state(tmp_path):
    """Recorded codes are used as recorded (here T̂ 'off': the Remark 2 law, which the report's controller, built
    from the settings' law, would not recompute), and a stretch without control steps counts as stale input.
    """
    path = tmp_path / "run.mcap"
    settings, log = synthesize(path, duration=5.0, state=True, law_name="negligible_actuator")
    data = log_report.load_log(path)
    assert data.recomputation["source"] == "recorded controller_state"
    assert np.array_equal(data.arrays["learning"], log["learning"]) and np.all(data.arrays["learning"][:, 1] == 7)
    learning = log_report.summarize(data, with_baseline=False)["learning"]
    assert learning == examples.summarize_log(settings, log)["learning"]
    assert learning["groups"]["T"]["run_fractions"]["off"] == 1.0
    gap = {k: (np.delete(v, range(10, 20), axis=0) if isinstance(v, np.ndarray) else v) for k, v in data.arrays.items()}
    g = examples.summarize_log(settings, gap)["learning"]["groups"]["T"]
    assert g["run_fractions"]["stale_input"] == pytest.approx(10 / 51)
    assert g["run_fractions"]["off"] == pytest.approx(41 / 51)


def test_write_report_writes_summary_and_figures(synthetic, tmp_path):
    path, settings, _ = synthetic
    summary = log_report.write_report(path, tmp_path)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["final_estimates"] == summary["final_estimates"]
    assert {"5%", "2%", "1%"} == set(on_disk["settling_time_s"])
    assert on_disk["log"]["complete"] is True
    assert on_disk["log"]["messages_per_topic"]["/estimates"] == int(DURATION_S * 10) + 1
    assert "baseline" in on_disk and "rms_tracking_error" in on_disk["baseline"]
    for name in ("states", "estimates", "baseline"):
        data = (tmp_path / f"{name}.png").read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000


def _check_damaged(path, tmp_path):
    """log_report on a damaged file: a report or LogReportError, never anything else."""
    try:
        summary = log_report.write_report(path, tmp_path, plots=False)
    except log_report.LogReportError as exc:
        assert str(exc)
        on_disk = json.loads((tmp_path / "summary.json").read_text())
        assert "error" in on_disk
        return None
    log = summary["log"]
    assert summary["samples"] >= 2
    if not log["complete"]:
        assert log["reason"] and (log["problems"] or log["notes"])
    return summary


@pytest.mark.slow
def test_truncated_logs_never_crash_the_report(synthetic, tmp_path):
    path, _, log = synthetic
    blob = path.read_bytes()
    size = len(blob)
    rng = random.Random(1)
    cuts = sorted({0, 1, 7, 8, 9, 20, 100, size // 3, size // 2, size - 1, size - 8, size - 30}
                  | {rng.randrange(size) for _ in range(28)})
    reported = 0
    for i, cut in enumerate(cuts):
        damaged = tmp_path / f"cut_{cut}.mcap"
        damaged.write_bytes(blob[:cut])
        summary = _check_damaged(damaged, tmp_path / f"out_{i}")
        if summary is not None:
            reported += 1
            assert not summary["log"]["complete"], cut
            assert summary["samples"] <= len(log["t"])
            # What is intact is the beginning of the run, unchanged.
            k = summary["samples"]
            data = log_report.load_log(damaged)
            assert np.array_equal(data.arrays["theta_hat"], log["theta_hat"][:k])
    assert reported >= len(cuts) // 2, f"only {reported} of {len(cuts)} cut files gave a report"


@pytest.mark.slow
def test_flipped_bytes_never_crash_the_report(synthetic, tmp_path):
    path, _, _ = synthetic
    blob = path.read_bytes()
    rng = random.Random(2)
    for trial in range(40):
        damaged = bytearray(blob)
        for _ in range(rng.choice((1, 2, 5, 20))):
            damaged[rng.randrange(len(damaged))] ^= 1 << rng.randrange(8)
        p = tmp_path / f"flip_{trial}.mcap"
        p.write_bytes(bytes(damaged))
        _check_damaged(p, tmp_path / f"out_{trial}")


# -- the command-line tools on damaged files -------------------------------------------------------

#: The tools' modules, run with ``python -m`` outside the colcon install.
TOOL_MODULES = {"replay": "marine_adaptive_control.ros.nodes.replay", "recover": "marine_adaptive_control.cli.recover"}


def exe(name):
    return installed_or_module(name, TOOL_MODULES[name])


def run(name, *args, timeout=120):
    return subprocess.run(exe(name) + [str(a) for a in args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
def test_replay_report_cli_on_good_truncated_and_corrupted_logs(synthetic, tmp_path):
    path, _, _ = synthetic
    blob = path.read_bytes()
    r = run("replay", path, "--report", tmp_path / "good")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "good" / "summary.json").is_file() and (tmp_path / "good" / "states.png").is_file()
    half = tmp_path / "half.mcap.part"
    half.write_bytes(blob[: len(blob) // 2])
    r = run("replay", half, "--report", tmp_path / "half", "--no-plots")
    assert r.returncode == 0, r.stderr
    assert "damaged or incomplete" in r.stderr and "bytes unread" in r.stderr
    assert json.loads((tmp_path / "half" / "summary.json").read_text())["log"]["complete"] is False
    for name, data in (("empty.mcap", b""), ("magic.mcap", blob[:8]), ("garbage.mcap", b"x" * 5000)):
        p = tmp_path / name
        p.write_bytes(data)
        r = run("replay", p, "--report", tmp_path / f"out_{name}", "--no-plots")
        assert r.returncode in (1, 2), r.stderr
        assert "Traceback" not in r.stderr and "no report" in r.stderr
    flipped = bytearray(blob)
    for i in range(len(blob) // 3, len(blob) // 3 + 50):
        flipped[i] ^= 0x5A
    p = tmp_path / "flipped.mcap"
    p.write_bytes(bytes(flipped))
    r = run("replay", p, "--report", tmp_path / "flipped", "--no-plots")
    assert r.returncode in (0, 1), r.stderr
    assert "Traceback" not in r.stderr
    assert "damaged or incomplete" in r.stderr or "no report" in r.stderr


def test_recover_cli(synthetic, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path, _, log = synthetic
    blob = path.read_bytes()
    part = tmp_path / "run.mcap.part"
    part.write_bytes(blob[: int(len(blob) * 0.6)])
    r = run("recover", part)
    assert r.returncode == 0, r.stderr
    fixed = tmp_path / "run.mcap"
    assert fixed.is_file() and part.read_bytes() == blob[: int(len(blob) * 0.6)]   # input untouched
    with open(fixed, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        count = sum(1 for _ in reader.iter_decoded_messages())
    assert 0 < count == summary.statistics.message_count < 6 * len(log["t"]) + 1
    assert "INCOMPLETE" in r.stdout and "recovered ->" in r.stdout
    r = run("recover", part, "-o", tmp_path / "other.mcap")
    assert r.returncode == 0 and (tmp_path / "other.mcap").is_file()
    for data in (b"", b"not an mcap file at all"):
        bad = tmp_path / "bad.mcap"
        bad.write_bytes(data)
        r = run("recover", bad)
        assert r.returncode == 2 and "nothing readable" in r.stderr and "Traceback" not in r.stderr
    r = run("recover", tmp_path / "missing.mcap")
    assert r.returncode == 2
