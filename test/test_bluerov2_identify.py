"""``identify``: parameters and thruster time constants from a recorded run (MCAP), no control in the loop.

The BlueROV2 Heavy log is the offline example flown by the PID baseline for one full waypoint pattern
(95 s at 100 Hz), written with the simulator's topics by :mod:`marine_adaptive_control.logs.offline_log`;
the 1-DOF check is the ``rov_speed`` example (Theorem 1 in the loop) written the same way. Ideal sensors:
the equations (1) and (3) hold exactly on the samples, so what is excited is identified to rounding.
"""

import json
import math

import numpy as np
import pytest

from marine_adaptive_control.cli import identify as cli
from marine_adaptive_control.core.identification import exact_time_constant, identify
from marine_adaptive_control.logs.offline_log import ned_to_ros, ros_to_ned, write_pid_log, write_run_log
from marine_adaptive_control.runs import assembly
from marine_adaptive_control.runs.settings import config_dir, load_yaml
from marine_adaptive_control.vehicles import get
from marine_vehicle_data import bluerov2_heavy as data

pytestmark = [pytest.mark.offline, pytest.mark.slow]

PATTERN_S = 95.0      #: one pass through the example's waypoints (its repeat period)


@pytest.fixture(scope="module")
def bluerov_summary(tmp_path_factory):
    """Costs about 10 s of CPU (95 s of PID flight at 100 Hz, 38 000 messages written, read and fitted):
    one full waypoint pattern is the shortest flight that moves every translational DOF and yaw, which
    is what the identification claim is about.
    """
    d = tmp_path_factory.mktemp("bluerov_id")
    s = load_yaml(config_dir() / "offline" / "bluerov2_heavy.yaml").replace(duration_s=PATTERN_S)
    log_path = write_pid_log(s, assembly.run(s, "pid"), d / "pid_run.mcap")
    assert cli.main([log_path, "--out", str(d / "out"), "--no-plots", "--quiet"]) == 0
    return json.loads((d / "out" / "summary.json").read_text())


def test_the_pid_flown_bluerov2_log_gives_back_the_plant(bluerov_summary):
    s = bluerov_summary
    assert s["vehicle"] == "bluerov2_heavy" and s["samples"] == int(PATTERN_S * 100) + 1
    assert s["acceleration_source"] == "accel topic" and s["read"]["notes"] == []
    assert s["true_values"] == dict(data.DATA.true_values)      # from the log's run metadata
    assert s["initial_estimates"] == pytest.approx(data.WU2018_ESTIMATES)
    err, rel = s["error"], s["relative_error"]
    for k in data.DATA.time_constant_names:                     # measured < 1e-6 (exact hold inversion)
        assert abs(rel[k]) <= 1e-3, (k, rel[k])
    excited = [k for k, on in s["excited"].items() if on]
    # what a pilot's waypoints move: surge, sway, heave and yaw (mass, damping), net buoyancy
    assert {"m1", "m2", "m3", "m6", "dl1", "dl3", "dq1", "dq2", "dq3", "dq6", "w_minus_b"} <= set(excited)
    for k in excited:                                           # measured ≤ 1e-5 relative (or absolute for 0)
        assert abs(err[k]) <= 1e-3 * max(abs(s["true_values"][k]), 1.0), (k, err[k])
    # roll and pitch barely move (BG keeps the vehicle level): their quadratic damping is not excited
    assert not s["excited"]["dq4"] and not s["excited"]["dq5"]


def test_the_rov_example_log_gives_back_its_three_parameters(tmp_path, example_settings):
    s = example_settings("rov_speed", duration_s=60.0)
    log = assembly.run(s)
    path = write_run_log(tmp_path / "rov.mcap", log, vehicle="rov_surge",
                         actuator_names=get("rov_surge").actuator_names, namespace="/rov",
                         metadata={"true_values": assembly.true_values(s),
                                   "initial_estimates": assembly.initial_estimates(s)})
    out = tmp_path / "out"
    assert cli.main([str(path), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["vehicle"] == "rov_surge" and summary["topics"]["odom"] == "/rov/odom"
    for k in ("m", "d0", "T"):                                  # measured ≤ 1e-6
        assert abs(summary["relative_error"][k]) <= 1e-3, (k, summary["relative_error"][k])
    for fig in summary["figures"].values():
        assert (out / fig.split("/")[-1]).stat().st_size > 1000


def test_exact_hold_inversion_is_the_inverse_of_the_trapezoid_fit():
    h = 0.01
    for T in (0.02, 0.05, 0.3, 2.0):
        rho = -math.expm1(-h / T)                 # u_{k+1} − u_k = ρ (u_c − u_k) under a held command
        T_trap = h * (1.0 / rho - 0.5)            # the zero of the trapezoidal equation error
        assert exact_time_constant(np.array([T_trap]), h)[0] == pytest.approx(T, rel=1e-12)


def test_the_estimator_recovers_a_lag_from_its_held_response():
    from marine_adaptive_control.vehicles import rov_surge

    spec, T, h = rov_surge.spec(), 0.4, 0.1
    rng = np.random.default_rng(3)
    u_c = rng.uniform(-2, 2, 200)
    u = np.zeros(200)
    for k in range(199):
        u[k + 1] = u[k] + -math.expm1(-h / T) * (u_c[k] - u[k])
    t = h * np.arange(200)
    z = np.zeros((200, 1))
    res = identify(spec, t, z, z, z, u[:, None], u_c[:, None], [1.0, 1.0], [1.0])
    # exact up to the prior's weight 1/P(0) in the least-squares fit (measured 1.2e-7 relative)
    assert res.T_final[0] == pytest.approx(T, rel=1e-6)


def test_pose_round_trip_through_ros_frames():
    rng = np.random.default_rng(1)
    for _ in range(50):
        eta = np.concatenate((rng.normal(size=3), rng.uniform(-3, 3, 1), rng.uniform(-1.3, 1.3, 1),
                              rng.uniform(-3, 3, 1)))
        v = rng.normal(size=6)
        pos, quat, tw = ned_to_ros(eta, v)
        eta2, v2 = ros_to_ned(pos, quat, tw)
        assert np.allclose(eta2, eta, atol=1e-12) and np.allclose(v2, v, atol=1e-12)
    # heading north, level: the body x axis is ENU's y axis; 1 m deep is z = −1 in ENU
    pos, quat, _ = ned_to_ros([0, 0, 1, 0, 0, 0], np.zeros(6))
    assert np.allclose(pos, [0, 0, -1]) and np.allclose(quat, [0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)])


@pytest.mark.parametrize("argv, message", [
    (["missing.mcap"], "no such file"),
    (["NOT_MCAP"], "not a readable MCAP file"),
    (["ROV", "--odom-topic", "/elsewhere/odom"], "no usable /elsewhere/odom messages (set the topic with --odom-topic"),
    (["ROV", "--vehicle", "submarine"], "unknown vehicle 'submarine'"),
    (["ROV", "--initial", "mass=3"], "--initial mass: unknown for vehicle rov_surge"),
    (["ROV", "--true", "m"], "expected NAME=VALUE"),
    (["BARE"], "no run metadata naming the vehicle; give --vehicle"),
])
def test_bad_input_is_a_clear_error(argv, message, tmp_path, capsys, example_settings):
    s = example_settings("rov_speed", duration_s=2.0)
    log = assembly.run(s)
    names = get("rov_surge").actuator_names
    files = {"ROV": write_run_log(tmp_path / "rov.mcap", log, vehicle="rov_surge", actuator_names=names),
             "BARE": _bare_log(tmp_path / "bare.mcap", log, names),    # topics, but no run metadata
             "NOT_MCAP": tmp_path / "x.mcap", "missing.mcap": tmp_path / "missing.mcap"}
    (tmp_path / "x.mcap").write_text("not an mcap file")
    argv = [str(files[argv[0]])] + argv[1:] + ["--out", str(tmp_path / "o"), "--no-plots"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def _bare_log(path, log, names):
    """The ROV run's actuator topic without the run metadata record (what another stack would record)."""
    from marine_adaptive_control.logs.mcap_io import Ros2McapWriter
    from marine_adaptive_control.logs.offline_log import _encoders

    enc = _encoders(["sensor_msgs/msg/JointState"])["sensor_msgs/msg/JointState"]
    qos = [{"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}]
    with Ros2McapWriter(path, flush_period_s=None, fsync=False) as w:
        w.add_channel("/joint_states", "sensor_msgs/msg/JointState", qos)
        for k in range(len(log["t"])):
            w.write("/joint_states", enc({"name": list(names), "position": [float(log["u"][k][0])]}), k, k)
    return path


def test_help_names_the_options(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for opt in ("--vehicle", "--out", "--namespace", "--odom-topic", "--accel-topic", "--joint-states-topic",
                "--command-topic", "--initial", "--true"):
        assert opt in out
