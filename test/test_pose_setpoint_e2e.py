"""A pose sent once moves the vessel there: ``simulator`` + ``controller`` (vessel_position) over real DDS.

What ``ros2 topic pub --once <ns>/reference/pose geometry_msgs/msg/PoseStamped "{header: {frame_id:
odom}, pose: {...}}"`` does — default QoS (reliable, volatile, depth 10), publish once after a matching
subscription is found — done by the test process, in simulated-time lockstep so that the run is fast
and deterministic: the controller's first step waits (``lockstep_wait_subscribers``) until the pose has
been accepted, so the set-point holds from t = 0 and the closed loop is the offline one of the same
constant set-point.

The test costs about 3.5 s of CPU (measured: pytest's user time with it minus without, on a loaded
machine; two node processes start, 201 lockstep steps): the only way to show the set-point path end
to end over DDS between processes.
"""

import dataclasses
import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
import test_nodes_e2e as e2e  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray  # noqa: E402

from marine_adaptive_control.ros import ros_bridge as bridge  # noqa: E402
from marine_adaptive_control.vehicles import VehicleFrames, make_vehicle  # noqa: E402
from marine_adaptive_control.vehicles.frames import quaternion_to_yaw, wrap_to_pi, yaw_to_quaternion  # noqa: E402

pytestmark = [pytest.mark.lockstep, pytest.mark.slow]

# the end-to-end fixtures (a test's own domain, its processes), shared with test_nodes_e2e
launcher, domain_id, processes = e2e.launcher, e2e.domain_id, e2e.processes

#: Simulated run length [s]: offline, the vessel is within 1.5 mm and 1e-4 rad of this pose after 20 s.
DURATION_S = 20.0
#: The pose sent: 3 m east, 2 m north of the start, ENU yaw π/2 + 0.5 (compass heading −0.5 rad).
TARGET_ENU = (3.0, 2.0, math.pi / 2 + 0.5)
TARGET_ETA = (2.0, 3.0, -0.5)                       # NED (x_N, y_E, ψ)
#: Largest final position [m] and heading [rad] error from the target (offline: 1.5e-3, 1e-4).
POSITION_TOL, HEADING_TOL = 0.01, 0.005
#: Largest difference from the offline closed loop of the same set-point (headings pass a quaternion).
OFFLINE_TOL = 1e-9
DEEP = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
GZ_MODEL = "vessel"


class Listener:
    """An rclpy node on the test's domain with no subscriptions of its own (unlike test_nodes_e2e's probe),
    so the controller's lockstep gate (``lockstep_wait_subscribers``) opens only on this test's observers.
    """

    def __init__(self, domain_id):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, args=[])
        self.node = rclpy.create_node("pose_e2e_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    spin_until, spin_for, close = e2e.Probe.spin_until, e2e.Probe.spin_for, e2e.Probe.close


@pytest.fixture
def probe(domain_id, monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    p = Listener(domain_id)
    yield p
    p.close()


def publish_once(probe, msg_type, topic, msg):
    """``ros2 topic pub --once``: default QoS (depth 10, reliable, volatile), wait for a subscriber, publish.

    The publisher is kept until the subscriber has acknowledged the sample: a volatile writer destroyed
    after a fixed 0.1 s lost it when the controller's side of the match was not complete yet (CI, once in
    a fresh clone: the good pose never arrived, every earlier message did).
    """
    from rclpy.duration import Duration

    pub = probe.node.create_publisher(msg_type, topic, 10)
    assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 10.0), f"nobody subscribes to {topic}"
    pub.publish(msg)
    assert pub.wait_for_all_acked(Duration(seconds=10.0)), f"{topic}: the sample was not acknowledged in 10 s"
    probe.spin_for(0.1)
    probe.node.destroy_publisher(pub)


def offline_final_eta(config_dir, eta_sp):
    from marine_adaptive_control.runs import examples
    from marine_adaptive_control.runs.settings import load_yaml

    s = load_yaml(config_dir / "vessel_position.yaml")
    ref = dataclasses.replace(s.reference, schedule_times=(0.0,), schedule_values=tuple(eta_sp), repeat_period=0.0)
    return examples.run(s.replace(duration_s=DURATION_S, reference=ref))["eta"][-1]


def test_pose_sent_once_moves_the_vessel_there(processes, launcher, probe):
    command, config_dir = launcher
    base = ["--ros-args", "--params-file", str(config_dir / "vessel_position.yaml"), "-p", "lockstep:=true",
            "-p", f"duration_s:={DURATION_S}"]
    processes.start("simulator", command("simulator") + base)
    # the first step waits for this test's observers, subscribed once the pose is in
    processes.start("controller", command("controller") + base + [
        "-p", "use_sim_time:=true", "-p", "lockstep_wait_subscribers:=1",
        "-p", "gz_thruster_commands:=true", "-p", f"gz_model_name:={GZ_MODEL}"])

    # bad set-points first: each rejected by its reason (waited for in the controller's log before the
    # next, since a set-point subscription keeps one sample), none reaches the law
    bad_frame = bridge.pose_message(e2e_stamp(), "map", TARGET_ENU)
    skew = bridge.pose_message(e2e_stamp(), "odom", TARGET_ENU)
    skew.pose.orientation.w *= 1.1
    nan = bridge.pose_message(e2e_stamp(), "odom", TARGET_ENU)
    nan.pose.position.x = float("nan")
    for msg_type, topic, msg, reason in (
            (PoseStamped, "reference/pose", bad_frame, "wrong_frame"),
            (PoseStamped, "reference/pose", skew, "bad_quaternion"),
            (TwistStamped, "reference/twist", bridge.twist_message(e2e_stamp(), "base_link", (1.0, 0, 0)),
             "unused_in_mode"),
            (PoseStamped, "reference/pose", nan, "non_finite")):
        publish_once(probe, msg_type, topic, msg)
        line = f"rejected on {topic}: {reason}"
        assert probe.spin_until(lambda line=line: line in processes.output("controller"), 10.0), \
            (reason, processes.output("controller")[-2000:])

    # the pose, as `ros2 topic pub --once` sends it (stamp zero)
    good = PoseStamped()
    good.header.frame_id = "odom"
    good.pose.position.x, good.pose.position.y = TARGET_ENU[:2]
    o = good.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in yaw_to_quaternion(TARGET_ENU[2]))
    publish_once(probe, PoseStamped, "reference/pose", good)
    assert probe.spin_until(lambda: "reference/pose: set-point accepted" in processes.output("controller"), 10.0), \
        processes.output("controller")[-2000:]

    veh = make_vehicle("vessel_3dof")
    got = {"odom": [], "u_c": [], "wrench": [], "state": [], "gz": []}
    node = probe.node
    subs = [node.create_subscription(Odometry, "odom", got["odom"].append, DEEP),
            node.create_subscription(Float64MultiArray, "u_c", got["u_c"].append, DEEP),
            node.create_subscription(WrenchStamped, "wrench", got["wrench"].append, DEEP),
            node.create_subscription(JointState, "controller_state", got["state"].append, DEEP),
            node.create_subscription(Float64, bridge.gz_thrust_topic(GZ_MODEL, veh.actuator_names[2]),
                                     got["gz"].append, DEEP)]
    assert probe.spin_until(lambda: all(s.get_publisher_count() >= 1 for s in subs), 10.0), "outputs not matched"
    node.create_subscription(JointState, "estimates", lambda m: None, DEEP)   # the last observer: opens the gate
    assert probe.spin_until(lambda: "lockstep run finished" in processes.output("simulator"), 60.0), \
        processes.output("simulator")[-2000:]
    steps = int(round(DURATION_S * 10.0))
    probe.spin_until(lambda: all(len(got[k]) >= steps + 1 for k in got), 5.0)   # the last ones in flight
    for name, proc, _ in processes.procs:
        assert processes.stop(proc) == 0, name

    # the controller accepted the set-point (core NED η) and used it at every step from t = 0
    frames = VehicleFrames("vessel_3dof")
    sp_names = [f"setpoint/{d}" for d in veh.dof_names]
    setpoints = np.array([bridge.by_name(m.name, m.position, sp_names) for m in got["state"]])
    assert len(setpoints) == steps + 1
    assert np.abs(setpoints - TARGET_ETA).max() <= 1e-12
    out = processes.output("controller")
    for reason in ("reference/pose: wrong_frame ×1", "reference/pose: bad_quaternion ×1",
                   "reference/pose: non_finite ×1", "reference/twist: unused_in_mode ×1"):
        assert reason in out, (reason, out[-2000:])
    assert "Traceback" not in out

    # the true final pose, from the simulator's odometry at t = DURATION_S
    final = max(got["odom"], key=lambda m: bridge.stamp_ns(m.header.stamp))
    assert bridge.stamp_ns(final.header.stamp) == steps * 10 ** 8
    p, q = final.pose.pose.position, final.pose.pose.orientation
    assert math.hypot(p.x - TARGET_ENU[0], p.y - TARGET_ENU[1]) <= POSITION_TOL, (p.x, p.y)
    yaw = quaternion_to_yaw((q.x, q.y, q.z, q.w))
    assert abs(float(wrap_to_pi(yaw - TARGET_ENU[2]))) <= HEADING_TOL, yaw
    eta = frames.from_ros((p.x, p.y, yaw), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))[0]
    offline = offline_final_eta(config_dir, TARGET_ETA)
    assert np.abs(eta - offline).max() <= OFFLINE_TOL, (eta, offline)

    # outputs: one wrench τ = B u_c (FLU) and one gz thruster command per u_c, in order
    assert len(got["wrench"]) == len(got["u_c"]) == len(got["gz"]) == steps + 1
    for w, c, g in zip(got["wrench"], got["u_c"], got["gz"]):
        force, torque = frames.wrench_to_ros(veh.B @ np.array(c.data))
        assert w.header.frame_id == "base_link"
        assert (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z) == tuple(force)
        assert (w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z) == tuple(torque)
        assert g.data == c.data[2]
    assert max(abs(w.wrench.force.y) for w in got["wrench"]) > 1.0, "no sway force on a sideways move"


def e2e_stamp():
    from builtin_interfaces.msg import Time

    return Time(sec=int(time.time()))
