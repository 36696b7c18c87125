"""Pose / twist set-points and the wrench output: ROS (REP-103, or ``_ned``/``_frd``) ↔ the core's NED/FRD."""

import math

import numpy as np
import pytest

pytest.importorskip("geometry_msgs")
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402

from marine_adaptive_control.core.setpoints import HeldSetpoint  # noqa: E402
from marine_adaptive_control.ros import ros_bridge as bridge  # noqa: E402
from marine_adaptive_control.vehicles import VehicleFrames, make_vehicle  # noqa: E402
from marine_adaptive_control.vehicles.frames import (  # noqa: E402
    body_frd_to_flu,
    euler_zyx_to_quaternion,
    wrap_to_pi,
    yaw_to_quaternion,
)

pytestmark = pytest.mark.offline

STAMP = Time()


def pose(frame_id, x=0.0, y=0.0, z=0.0, q=(0.0, 0.0, 0.0, 1.0)):
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, z
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = q
    return msg


def twist(frame_id, linear=(0.0, 0.0, 0.0), angular=(0.0, 0.0, 0.0)):
    msg = TwistStamped()
    msg.header.frame_id = frame_id
    t = msg.twist
    t.linear.x, t.linear.y, t.linear.z = linear
    t.angular.x, t.angular.y, t.angular.z = angular
    return msg


def vessel_pose_setpoint(msg):
    eta3, reason, detail = bridge.pose_setpoint(msg, "odom")
    assert eta3 is not None, (reason, detail)
    return VehicleFrames("vessel_3dof").pose_setpoint(eta3)


def test_enu_pose_known_case():
    """3 m east, 2 m north, facing north (ENU yaw π/2): η = (x_N, y_E, ψ) = (2, 3, 0)."""
    eta = vessel_pose_setpoint(pose("odom", 3.0, 2.0, q=tuple(yaw_to_quaternion(math.pi / 2))))
    assert eta == pytest.approx([2.0, 3.0, 0.0], abs=1e-12)
    # facing east (the default quaternion, yaw 0) is ψ = π/2
    assert vessel_pose_setpoint(pose("odom", 3.0, 2.0))[2] == pytest.approx(math.pi / 2, abs=1e-12)


def test_ned_pose_is_taken_as_it_is():
    """odom_ned: position (x_N, y_E, z_D), the FRD body's yaw about NED z (down) is ψ."""
    eta = vessel_pose_setpoint(pose("odom_ned", 2.0, 3.0, z=-1.0, q=tuple(yaw_to_quaternion(0.4))))
    assert eta == pytest.approx([2.0, 3.0, 0.4], abs=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_pose_message_of_a_core_pose_reads_back(seed):
    """Core η → odom pose (the simulator's conversion) → PoseStamped → set-point η, for the vessel."""
    rng = np.random.default_rng(seed)
    frames = VehicleFrames("vessel_3dof")
    eta = np.array([*rng.uniform(-50, 50, 2), rng.uniform(-math.pi, math.pi)])
    enu = frames.to_ros(eta, np.zeros(3), np.zeros(3)).pose
    back = vessel_pose_setpoint(bridge.pose_message(STAMP, "odom", enu))
    assert back[:2] == pytest.approx(eta[:2], abs=1e-12)
    assert float(wrap_to_pi(back[2] - eta[2])) == pytest.approx(0.0, abs=1e-12)


def test_one_dof_vehicles_take_their_component():
    ship, rov = VehicleFrames("nomoto_ship"), VehicleFrames("rov_surge")
    eta6, _, _ = bridge.pose_setpoint(pose("odom", 7.0, -4.0, q=tuple(yaw_to_quaternion(math.pi / 2 - 0.3))), "odom")
    assert ship.pose_setpoint(eta6) == pytest.approx([0.3], abs=1e-12)           # ψ only
    assert rov.pose_setpoint(eta6) == pytest.approx([7.0], abs=1e-12)            # projection on its (east) track


def test_twist_flu_and_frd():
    nu6, _, _ = bridge.twist_setpoint(twist("base_link", (1.0, 0.2, 9.0), (8.0, 7.0, 0.1)), "base_link")
    assert nu6 == pytest.approx([1.0, -0.2, -9.0, 8.0, -7.0, -0.1])      # FLU → FRD (u, v, w, p, q, r)
    nu6, _, _ = bridge.twist_setpoint(twist("base_link_frd", (1.0, 0.2, 9.0), (8.0, 7.0, 0.1)), "base_link")
    assert nu6 == pytest.approx([1.0, 0.2, 9.0, 8.0, 7.0, 0.1])
    fsd, _, _ = bridge.twist_setpoint(twist("base_link_fsd", (1.0, 0.2, 9.0), (8.0, 7.0, 0.1)), "base_link")
    assert np.array_equal(fsd, nu6)
    assert VehicleFrames("vessel_3dof").twist_setpoint(nu6) == pytest.approx([1.0, 0.2, 0.1])
    assert VehicleFrames("rov_surge").twist_setpoint(nu6) == pytest.approx([1.0])
    assert VehicleFrames("nomoto_ship").twist_setpoint(nu6) == pytest.approx([0.1])
    assert VehicleFrames("bluerov2_heavy").twist_setpoint(nu6) == pytest.approx([1.0, 0.2, 9.0, 8.0, 7.0, 0.1])
    # a core twist built back into a message reads back the same
    v = np.array([0.7, -0.3, 0.05])
    msg = bridge.twist_message(STAMP, "base_link", body_frd_to_flu(v))
    assert bridge.twist_setpoint(msg, "base_link")[0] == pytest.approx([0.7, -0.3, 0.0, 0.0, 0.0, 0.05], abs=1e-15)


@pytest.mark.parametrize("msg, reason", [
    (pose("odom", float("nan")), "non_finite"),
    (pose("odom", q=(0.0, 0.0, 0.0, float("inf"))), "non_finite"),
    (pose("map", 1.0), "wrong_frame"),
    (pose("", 1.0), "wrong_frame"),
    (pose("odom_enu", 1.0), "wrong_frame"),
    (pose("odom", q=(0.0, 0.0, 0.0, 0.9)), "bad_quaternion"),
    (pose("odom", q=(0.0, 0.0, 0.0, 0.0)), "bad_quaternion"),
])
def test_bad_pose_rejected_by_reason(msg, reason):
    value, got, detail = bridge.pose_setpoint(msg, "odom")
    assert value is None and got == reason
    if reason == "wrong_frame":
        assert "'odom'" in detail and "'odom_ned'" in detail


@pytest.mark.parametrize("msg, reason", [
    (twist("base_link", (float("nan"), 0.0, 0.0)), "non_finite"),
    (twist("base_link", angular=(0.0, 0.0, float("-inf"))), "non_finite"),
    (twist("odom", (1.0, 0.0, 0.0)), "wrong_frame"),
    (twist("", (1.0, 0.0, 0.0)), "wrong_frame"),
])
def test_bad_twist_rejected_by_reason(msg, reason):
    value, got, _ = bridge.twist_setpoint(msg, "base_link")
    assert value is None and got == reason


def test_set_all_sets_every_component_and_reports_a_change():
    sp = HeldSetpoint(3)
    sp.set(2, 0.5)
    assert sp.set_all([1.0, 2.0, 3.0]) is True
    assert sp.set_all([1.0, 2.0, 3.0]) is False
    assert np.array_equal(sp.value([9.0, 9.0, 9.0]), [1.0, 2.0, 3.0])
    assert sp.set(0, -1.0) is True                       # a scalar topic after a pose: the last one wins
    assert np.array_equal(sp.value([0.0, 0.0, 0.0]), [-1.0, 2.0, 3.0])


def test_vessel_wrench_is_B_u_in_flu():
    """Main thrusters ahead: surge force only; the bow tunnel thruster (x = +0.8 m, pushing to starboard):
    FRD Y > 0 and N = 0.8 Y > 0, so FLU force.y < 0 and torque.z < 0.
    """
    veh, frames = make_vehicle("vessel_3dof"), VehicleFrames("vessel_3dof")
    force, torque = frames.wrench_to_ros(veh.B @ np.array([5.0, 5.0, 0.0, 0.0]))
    assert force == pytest.approx([10.0, 0.0, 0.0], abs=1e-12) and torque == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
    force, torque = frames.wrench_to_ros(veh.B @ np.array([0.0, 0.0, 2.0, 0.0]))
    assert force == pytest.approx([0.0, -2.0, 0.0], abs=1e-12)
    assert torque == pytest.approx([0.0, 0.0, -1.6], abs=1e-12)
    rng = np.random.default_rng(1)
    for _ in range(5):
        tau = veh.B @ rng.normal(size=4)
        force, torque = frames.wrench_to_ros(tau)
        assert np.array_equal([force[0], force[1], torque[2]], body_frd_to_flu(tau))
        assert force[2] == torque[0] == torque[1] == 0.0


def test_one_dof_wrench_components():
    force, torque = VehicleFrames("rov_surge").wrench_to_ros([3.0])
    assert list(force) == [3.0, 0.0, 0.0] and list(torque) == [0.0, 0.0, 0.0]
    force, torque = VehicleFrames("nomoto_ship").wrench_to_ros([0.2])          # starboard moment: −z in FLU
    assert list(force) == [0.0, 0.0, 0.0] and list(torque) == [0.0, 0.0, -0.2]


def test_wrench_message_and_gz_topic():
    msg = bridge.wrench_message(STAMP, "base_link", (1.0, 2.0, 3.0), (4.0, 5.0, 6.0))
    w = msg.wrench
    assert msg.header.frame_id == "base_link"
    assert (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z) == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert bridge.gz_thrust_topic("vessel", "main_port") == "/model/vessel/joint/main_port/cmd_thrust"


@pytest.mark.parametrize("vehicle", ["rov_surge", "nomoto_ship", "vessel_3dof", "bluerov2_heavy"])
def test_core_setpoints_travel_as_pose_and_twist_and_back(vehicle):
    """What reference_publisher's vector_setpoints sends (the simulator's embedding) reads back exactly."""
    frames, n = VehicleFrames(vehicle), make_vehicle(vehicle).n
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.uniform(-1.4, 1.4, n)          # |pitch| < π/2: one zyx Euler triple per attitude
        z = np.zeros(n)
        msg = bridge.pose_message(STAMP, "odom", frames.to_ros(x, z, z).pose)
        eta = frames.pose_setpoint(bridge.pose_setpoint(msg, "odom")[0])
        assert eta == pytest.approx(x, abs=1e-12)
        msg = bridge.twist_message(STAMP, "base_link", frames.to_ros(z, x, z).twist)
        assert frames.twist_setpoint(bridge.twist_setpoint(msg, "base_link")[0]) == pytest.approx(x, abs=1e-15)
        msg = bridge.wrench_message(STAMP, "base_link", *frames.wrench_to_ros(x))   # τ: the body vector's places
        w = msg.wrench
        flu = [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]
        assert frames.twist_setpoint(body_frd_to_flu(flu)) == pytest.approx(x, abs=1e-15)


@pytest.mark.parametrize("example, msg_type", [("vessel_position", PoseStamped), ("vessel_velocity", TwistStamped)])
def test_reference_publisher_vector_setpoints(example, msg_type, example_settings):
    """In-process: the schedule's first set-point goes out once on reference/pose or reference/twist."""
    rclpy = pytest.importorskip("rclpy")
    from ros_processes import new_domain_id

    from marine_adaptive_control.ros.nodes.reference_publisher import ReferencePublisherNode
    from marine_adaptive_control.runs import examples
    from marine_adaptive_control.runs.settings import config_dir

    ctx = rclpy.context.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / f"{example}.yaml"), "-p",
                     "vector_setpoints:=true"],
               context=ctx, domain_id=new_domain_id())
    try:
        node = ReferencePublisherNode(context=ctx)
        sent = []
        ((_, topic, pub),) = node.channels
        pub.publish = sent.append
        node._tick()
        node._tick()                                   # no change: nothing more
        expected = examples.make_schedule(example_settings(example))(0.0)
        assert len(sent) == 1 and isinstance(sent[0], msg_type)
        frames = VehicleFrames("vessel_3dof")
        if msg_type is PoseStamped:
            assert topic == "reference/pose" and sent[0].header.frame_id == "odom"
            got = frames.pose_setpoint(bridge.pose_setpoint(sent[0], "odom")[0])
        else:
            assert topic == "reference/twist" and sent[0].header.frame_id == "base_link"
            got = frames.twist_setpoint(bridge.twist_setpoint(sent[0], "base_link")[0])
        assert got == pytest.approx(expected, abs=1e-12)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_controller_node_takes_a_6dof_pose_and_refuses_a_singular_one():
    """In-process controller for bluerov2_heavy (position mode): a pose sets all six η components; one
    pitched to 89.9° (J(η) singular within the kinematics' margin) is rejected by its reason.
    """
    rclpy = pytest.importorskip("rclpy")
    from ros_processes import new_domain_id

    from marine_adaptive_control.ros.nodes.controller import ControllerNode
    from marine_adaptive_control.runs.settings import config_dir
    from marine_adaptive_control.vehicles.frames import euler_zyx_to_quaternion

    ctx = rclpy.context.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / "offline" / "bluerov2_heavy.yaml")],
               context=ctx, domain_id=new_domain_id())
    try:
        node = ControllerNode(context=ctx)
        callback = node._vector_reference_callback("reference/pose")
        # ENU (x, y, z) = (1 east, 2 north, −3 up); FLU roll 0.1, pitch −0.2, yaw 0.3
        callback(pose("odom", 1.0, 2.0, -3.0, q=tuple(euler_zyx_to_quaternion(0.1, -0.2, 0.3))), {})
        eta = node.setpoints.value(np.zeros(6))
        assert eta == pytest.approx([2.0, 1.0, 3.0, 0.1, 0.2, math.pi / 2 - 0.3], abs=1e-12)
        callback(pose("odom", q=tuple(euler_zyx_to_quaternion(0.0, math.radians(89.9), 0.0))), {})
        assert node.rejects.counts.get("reference/pose: singular_attitude") == 1
        assert node.setpoints.value(np.zeros(6)) == pytest.approx(eta, abs=0)      # unchanged
        node._vector_reference_callback("reference/twist")(twist("base_link", (0.3, 0.0, 0.0)), {})
        assert node.rejects.counts.get("reference/twist: unused_in_mode") == 1
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


@pytest.mark.slow
@pytest.mark.parametrize("config", ["vessel_position.yaml", "vessel_velocity.yaml"])
def test_random_pose_and_twist_messages_never_escape_and_keep_the_setpoint_finite(config):
    """Hypothesis, 300 cases per mode (about 1 s of CPU each): random (often malformed) PoseStamped /
    TwistStamped through the controller's callbacks: nothing escapes, the held set-point stays finite,
    every message is either applied or counted by a reason.
    """
    rclpy = pytest.importorskip("rclpy")
    hypothesis = pytest.importorskip("hypothesis")
    from hypothesis import strategies as st
    from ros_processes import new_domain_id

    from marine_adaptive_control.ros.nodes.controller import ControllerNode
    from marine_adaptive_control.runs.settings import config_dir

    fl = st.one_of(st.floats(-100, 100), st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, 1e300, -1e300]))
    frame = st.sampled_from(["odom", "odom_ned", "base_link", "base_link_frd", "map", ""])
    ctx = rclpy.context.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / config)], context=ctx,
               domain_id=new_domain_id())
    node = ControllerNode(context=ctx)
    callbacks = {k: node._vector_reference_callback(k) for k in ("reference/pose", "reference/twist")}
    try:
        @hypothesis.seed(20261216)
        @hypothesis.settings(max_examples=300, deadline=None, derandomize=True, database=None,
                             suppress_health_check=list(hypothesis.HealthCheck))
        @hypothesis.given(values=st.lists(fl, min_size=7, max_size=7), f=frame, unit=st.booleans(),
                          is_pose=st.booleans())
        def check(values, f, unit, is_pose):
            if is_pose:
                q = values[3:7]
                if unit:                                   # often a valid attitude
                    q = list(euler_zyx_to_quaternion(*(x if math.isfinite(x) else 0.0 for x in values[3:6])))
                msg, topic = pose(f, *values[:3], q=tuple(q)), "reference/pose"
            else:
                msg, topic = twist(f, tuple(values[:3]), tuple(values[3:6])), "reference/twist"
            before = sum(node.rejects.counts.values())
            overrides = dict(node.setpoints.overrides)
            callbacks[topic](msg, {})
            rejected = sum(node.rejects.counts.values()) - before
            assert rejected in (0, 1)
            if rejected:
                assert node.setpoints.overrides == overrides
            assert all(math.isfinite(x) for x in node.setpoints.overrides.values())

        check()
        assert node.setpoints.overrides, "no random set-point was ever applied"
        assert sum(node.rejects.counts.values()) > 100
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
