"""``replay`` never publishes a command or state topic into a graph where a live controller or simulator of this
package runs, unless ``--into-live-nodes`` says so, and it says what it refused (a short DDS test: a node named
``simulator`` in ``/rov`` stands in for the live one; the replay is a process, as a user runs it).
"""

import os
import subprocess
import time

import pytest

pytestmark = pytest.mark.dds

rclpy = pytest.importorskip("rclpy")
from rclpy.serialization import serialize_message  # noqa: E402
from ros_processes import installed_or_module, new_domain_id  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray  # noqa: E402

from marine_adaptive_control.ros.nodes import replay  # noqa: E402


def test_guarded_topics_and_live_node_names():
    from marine_adaptive_control.ros.nodes.controller import ControllerNode
    from marine_adaptive_control.ros.nodes.simulator import SimulatorNode

    assert set(replay.LIVE_NODE_NAMES) == {ControllerNode.NODE_NAME, SimulatorNode.NODE_NAME}
    for topic in ("/rov/u_c", "/odom", "/ship/accel", "/rov/imu", "/vessel/joint_states", "/clock",
                  "/model/bluerov2_heavy/joint/thruster1/cmd_thrust"):
        assert replay.guarded(topic), topic
    for topic in ("/rov/estimates", "/rov/reference/speed", "/rov/controller_state", "/rosout", "/rov/wrench"):
        assert not replay.guarded(topic), topic
    assert replay.live_nodes([("simulator", "/rov"), ("test_probe", "/"), ("controller", "/")]) == [
        "/controller", "/rov/simulator"]


def _log(path):
    from marine_adaptive_control.logs.mcap_io import Ros2McapWriter

    qos = [{"reliability": "reliable", "durability": "volatile", "history": "keep_last", "depth": 10}]
    with Ros2McapWriter(path, flush_period_s=None, fsync=False) as w:
        w.add_channel("/rov/u_c", "std_msgs/msg/Float64MultiArray", qos)
        w.add_channel("/rov/reference/speed", "std_msgs/msg/Float64", qos)
        for k in range(5):
            t = (k + 1) * 10 ** 8
            w.write("/rov/u_c", serialize_message(Float64MultiArray(data=[0.6 - 0.2 * k])), t)
            w.write("/rov/reference/speed", serialize_message(Float64(data=1.0)), t + 1)


def test_replay_refuses_commands_into_a_live_simulator_and_plays_them_when_told(tmp_path):
    path = tmp_path / "run.mcap"
    _log(path)
    domain = new_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain, args=[])
    got = {"/rov/u_c": [], "/rov/reference/speed": []}
    try:
        live = rclpy.create_node("simulator", namespace="/rov", context=ctx)
        live.create_subscription(Float64MultiArray, "u_c", lambda m: got["/rov/u_c"].append(m.data[0]), 10)
        live.create_subscription(Float64, "reference/speed", lambda m: got["/rov/reference/speed"].append(m.data),
                                 10)
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(live)

        def run(*extra):
            proc = subprocess.Popen(installed_or_module("replay", "marine_adaptive_control.ros.nodes.replay")
                                    + [str(path), "--wait-for-subscribers", "1", "--ack-timeout", "2", *extra],
                                    env=env, stderr=subprocess.PIPE, text=True)
            deadline = time.monotonic() + 60
            while proc.poll() is None and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            _, err = proc.communicate(timeout=30)
            for _ in range(10):
                executor.spin_once(timeout_sec=0.03)
            return proc.returncode, err

        code, err = run()
        assert code == 0 and "Traceback" not in err, err[-2000:]
        assert "refused /rov/u_c: live nodes of this package run on the graph (/rov/simulator)" in err, err[-2000:]
        assert "--into-live-nodes" in err
        assert got["/rov/u_c"] == [] and len(got["/rov/reference/speed"]) == 5      # the rest is played
        code, err = run("--into-live-nodes")
        assert code == 0 and "refused" not in err, err[-2000:]
        assert got["/rov/u_c"] == pytest.approx([0.6, 0.4, 0.2, 0.0, -0.2])
    finally:
        rclpy.shutdown(context=ctx)


def test_a_live_node_discovered_only_after_the_first_look_is_still_refused(tmp_path):
    """Under load, discovery of a live simulator took longer than replay's first look at the graph (a fresh-clone
    run replayed recorded commands into it). Here the simulator starts only after that look: every message is
    still checked against the graph before it is published, so no recorded command reaches it.
    """
    path = tmp_path / "run.mcap"
    _log(path)
    domain = new_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain, args=[])
    got = {"/rov/u_c": [], "/rov/reference/speed": []}
    try:
        proc = subprocess.Popen(installed_or_module("replay", "marine_adaptive_control.ros.nodes.replay")
                                + [str(path), "--wait-for-subscribers", "1", "--wait-timeout", "60",
                                   "--ack-timeout", "2"], env=env, stderr=subprocess.PIPE, text=True)
        err_lines = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:       # until its first look is over
            line = proc.stderr.readline()
            err_lines.append(line)
            if "looking for live controllers" in line or not line:
                break
        time.sleep(replay.GRAPH_SETTLE_S + 0.5)
        live = rclpy.create_node("simulator", namespace="/rov", context=ctx)
        live.create_subscription(Float64MultiArray, "u_c", lambda m: got["/rov/u_c"].append(m.data[0]), 10)
        live.create_subscription(Float64, "reference/speed", lambda m: got["/rov/reference/speed"].append(m.data),
                                 10)
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(live)
        deadline = time.monotonic() + 90
        while proc.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        _, rest = proc.communicate(timeout=30)
        for _ in range(10):
            executor.spin_once(timeout_sec=0.03)
        err = "".join(err_lines) + rest
        assert proc.returncode == 0 and "Traceback" not in err, err[-2000:]
        assert "found during the replay" in err and "(/rov/simulator)" in err, err[-2000:]
        assert got["/rov/u_c"] == [], err[-2000:]
        assert len(got["/rov/reference/speed"]) == 5, err[-2000:]
    finally:
        rclpy.shutdown(context=ctx)
