"""The acceleration topics are optional with every profile (in-process: the controller node's callbacks and
ticks, no DDS; docs/guides/simulator-contract.md, "Which topics, which acceleration"): with odom and
joint_states alone the controller steps on the model's v̇; an accel message, once it arrives, is used and
then held to the timeouts like the state; an IMU's missing angular acceleration is unmeasured, not zero.
With a sensor profile in wall-clock time, a stream at another rate than its profile sensor's is read as it
comes and reported once.
"""

import math
import time

import numpy as np
import pytest

pytestmark = pytest.mark.offline

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import AccelStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from ros_processes import new_domain_id  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402

from marine_adaptive_control.runs.settings import config_dir  # noqa: E402


@pytest.fixture
def make_node():
    made = []

    def make(config, *extra):
        from marine_adaptive_control.ros.nodes.controller import ControllerNode

        ctx = rclpy.context.Context()
        rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / f"{config}.yaml"), *extra], context=ctx,
                   domain_id=new_domain_id())
        node = ControllerNode(context=ctx)
        sent = []
        node.pub_cmd.publish = lambda msg: sent.append(list(msg.data))
        node.pub_est.publish = node.pub_state.publish = node.pub_wrench.publish = node.pub_diag.publish = \
            lambda msg: None
        made.append((node, ctx))
        return node, sent

    yield make
    for node, ctx in made:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def _odom_joints(node, joint, value, yaw_rate=0.0):
    stamp = node.get_clock().now().to_msg()
    o, j = Odometry(), JointState(name=[joint], position=[value])
    o.header.frame_id, o.child_frame_id = "odom", "base_link"
    o.pose.pose.orientation.w = 1.0
    o.twist.twist.linear.x = 0.3
    o.twist.twist.angular.z = yaw_rate
    j.header.frame_id = "base_link"
    o.header.stamp = j.header.stamp = stamp
    node._on_odom(o)
    node._on_joints(j)
    return stamp


def _accel(node, stamp, a_x):
    a = AccelStamped()
    a.header.frame_id, a.header.stamp = "base_link", stamp
    a.accel.linear.x = a_x
    node._on_accel(a)


def test_odom_and_joint_states_alone_are_enough_with_ideal_sensors(make_node):
    node, sent = make_node("rov_speed")
    assert node.sensors == "ideal"
    for _ in range(5):
        _odom_joints(node, "propeller", 0.5)
        node._tick()
        time.sleep(0.02)
    assert node.steps == 5 and len(sent) == 5 and all(np.isfinite(u).all() for u in sent)
    _, _, v_dot, _ = node._measurements(node.get_clock().now().to_msg())
    assert v_dot is None                                    # the controller's model estimate


def test_odom_and_joint_states_alone_are_enough_for_a_6dof_vehicle(make_node):
    node, sent = make_node("offline/bluerov2_heavy")
    assert node.frames.spatial and node.acceleration_topics == ("accel",)   # an IMU has no angular part
    names = list(node.vehicle.actuator_names)
    for _ in range(3):
        stamp = node.get_clock().now().to_msg()
        o, j = Odometry(), JointState(name=names, position=[0.0] * len(names))
        o.header.frame_id, o.child_frame_id = "odom", "base_link"
        o.pose.pose.orientation.w = 1.0
        j.header.frame_id = "base_link"
        o.header.stamp = j.header.stamp = stamp
        node._on_odom(o)
        node._on_joints(j)
        node._tick()
        time.sleep(0.02)
    assert node.steps == 3 and len(sent[-1]) == len(names) and np.isfinite(sent[-1]).all()


def test_an_accel_that_arrives_is_used_and_then_held_to_the_timeouts(make_node):
    node, sent = make_node("rov_speed", "-p", "measurement_timeout_s:=0.3", "-p", "measurement_hold_s:=0.1")
    _odom_joints(node, "propeller", 0.5)
    node._tick()
    assert node.steps == 1
    stamp = _odom_joints(node, "propeller", 0.5)
    _accel(node, stamp, 0.25)
    _, _, v_dot, _ = node._measurements(stamp)
    assert v_dot is not None and v_dot[0] == 0.25          # measured (FLU surge = core surge)
    node._tick()
    steps = node.steps
    t_end = time.monotonic() + 0.5                          # the accel stops, the state goes on
    while time.monotonic() < t_end:
        _odom_joints(node, "propeller", 0.5)
        node._tick()
        time.sleep(0.02)
    assert node.supervisor.mode(node._now_ns()) == "stale"
    assert node.steps <= steps + 6                          # stepped only while the accel was fresh
    assert sent[-1] == [0.0]                                # neutral, as for a silent odom


def test_an_imu_on_a_ship_leaves_the_yaw_acceleration_to_the_model(make_node):
    node, sent = make_node("ship_heading")
    stamp = _odom_joints(node, "rudder", 0.1, yaw_rate=-0.01)
    imu = Imu()
    imu.header.frame_id, imu.header.stamp = "base_link", stamp
    imu.linear_acceleration.x = 0.2                        # surge: a ship's heading has no use for it
    node._on_imu(imu)
    _, _, v_dot, _ = node._measurements(stamp)
    assert v_dot is not None and v_dot.shape == (1,) and math.isnan(v_dot[0])   # not read as ṙ = 0
    node._tick()
    assert node.steps == 1 and np.isfinite(sent[-1]).all()  # the core fills it with the model's ṙ


def test_a_stream_at_another_rate_than_its_profile_sensor_is_reported_and_read(make_node):
    """The ship's typical profile reads the rudder at 20 Hz; this rudder feedback comes at ~100 Hz."""
    node, sent = make_node("ship_heading", "-p", "sensors:=typical")
    from marine_adaptive_control.ros.nodes.controller import RATE_SAMPLES

    for k in range(RATE_SAMPLES + 5):
        _odom_joints(node, "rudder", 0.01 * k)
        if k % 10 == 9:
            node._tick()
        time.sleep(0.01)
    why = node._off_profile.get("u", "")
    assert "the typical profile's 20 Hz" in why, node._off_profile
    observed = float(why.split("observed ")[1].split(" Hz")[0])
    assert observed > 30.0, why                              # 100 Hz less the loop's own time
    assert "the typical profile's 10 Hz" in node._off_profile.get("eta", ""), node._off_profile   # the compass
    assert node.steps > 0 and np.isfinite(sent[-1]).all()    # controlled on what came
