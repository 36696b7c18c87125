"""Property-based tests of the controller node's message callbacks (Hypothesis, 10,000 cases, fixed seed).

The node runs in-process on a private ROS domain; random (often malformed) odom, accel, joint_states and
set-point messages go through its callbacks, then a control tick. Nothing may escape a callback, and
every command it publishes is finite and within the actuator limits.
"""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import AccelStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from ros_processes import new_domain_id  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from marine_adaptive_control.runs.settings import config_dir  # noqa: E402

pytestmark = [pytest.mark.offline, pytest.mark.slow]

CASES = 10_000
fl = st.one_of(st.floats(min_value=-50, max_value=50), st.floats(allow_nan=True, allow_infinity=True),
               st.sampled_from([0.0, 1e300, -1e300, 1e-300]))
# Built once, not per case (a strategy made inside a composite is re-validated at every draw); same draws.
coin = st.booleans()
yaw_angle = st.floats(-10, 10)
joint_names = st.one_of(st.just(["rudder"]), st.lists(st.sampled_from(["rudder", "x", ""]), max_size=3))
joint_positions = st.lists(fl, min_size=0, max_size=4)


@pytest.fixture(scope="module")
def node():
    os.environ["ROS_DOMAIN_ID"] = str(new_domain_id())
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from marine_adaptive_control.ros.nodes.controller import ControllerNode

    ctx = rclpy.context.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / "ship_heading.yaml")], context=ctx)
    n = ControllerNode(context=ctx)
    sent = []
    n.pub_cmd.publish = lambda msg: sent.append(list(msg.data))
    n.pub_est.publish = lambda msg: None
    yield n, sent
    n.destroy_node()
    rclpy.shutdown(context=ctx)


@st.composite
def odom(draw):
    m = Odometry()
    p, q, t = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
    p.x, p.y, p.z = draw(fl), draw(fl), draw(fl)
    if draw(coin):
        yaw = draw(yaw_angle)
        q.z, q.w = math.sin(yaw / 2), math.cos(yaw / 2)
    else:
        q.x, q.y, q.z, q.w = draw(fl), draw(fl), draw(fl), draw(fl)
    t.linear.x, t.linear.y, t.angular.z = draw(fl), draw(fl), draw(fl)
    return m


@st.composite
def accel(draw):
    m = AccelStamped()
    m.accel.linear.x, m.accel.linear.y, m.accel.angular.z = draw(fl), draw(fl), draw(fl)
    return m


@st.composite
def joints(draw):
    m = JointState()
    m.name = draw(joint_names)
    m.position = draw(joint_positions)
    return m


def _source(n, o, a, j, stamped):
    """Frame ids of the configured source; a current stamp (or none: unstamped, to be rejected)."""
    o.header.frame_id, o.child_frame_id = "odom", "base_link"
    a.header.frame_id = j.header.frame_id = "base_link"
    if stamped:
        for m in (o, a, j):
            m.header.stamp = n.get_clock().now().to_msg()


@pytest.mark.slow(seconds=139)
def test_controller_callbacks_never_escape_and_commands_stay_finite(node):
    n, sent = node
    lo, hi = n.ctrl.limits.lower, n.ctrl.limits.upper

    @seed(20261213)
    @settings(max_examples=CASES, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(o=odom(), a=accel(), j=joints(), ref=st.one_of(st.none(), fl),
           stamped=st.sampled_from([True, True, True, False]))
    def check(o, a, j, ref, stamped):
        sent.clear()
        _source(n, o, a, j, stamped)
        n._on_odom(o)
        n._on_accel(a)
        n._on_joints(j)
        if ref is not None:
            n._reference_callback("reference/heading")(Float64(data=ref), {})
        n._tick()
        for cmd in sent:
            assert len(cmd) == 1 and math.isfinite(cmd[0]) and lo[0] <= cmd[0] <= hi[0]
        assert np.all(np.isfinite(n.ctrl.theta_hat)) and np.all(np.isfinite(n.ctrl.T_hat))

    check()
    assert n.steps > 100                     # the law did run on the valid cases
    assert sum(n.rejects.counts.values()) > 100   # and malformed ones were rejected and counted


def test_badly_stamped_or_out_of_range_messages_are_rejected_and_never_refresh_the_timeout(node):
    n, sent = node
    good = Odometry()
    good.pose.pose.orientation.w = 1.0
    good.header.frame_id, good.child_frame_id = "odom", "base_link"
    good.header.stamp = n.get_clock().now().to_msg()
    n._on_odom(good)
    assert n._odom is not None
    kept = n._odom
    before = dict(n.rejects.counts)

    def count(key):
        return n.rejects.counts.get(key, 0) - before.get(key, 0)

    bad_ns = Odometry()
    bad_ns.pose.pose.orientation.w = 1.0
    bad_ns.header.stamp.sec, bad_ns.header.stamp.nanosec = 5, 1_500_000_000
    old = Odometry()
    old.pose.pose.orientation.w = 1.0
    t = n.get_clock().now().nanoseconds - 10 * 10 ** 9
    old.header.stamp.sec, old.header.stamp.nanosec = t // 10 ** 9, t % 10 ** 9
    huge = Odometry()
    huge.pose.pose.orientation.w = 1.0
    huge.twist.twist.linear.x = 1e6
    future = Odometry()
    future.pose.pose.orientation.w = 1.0
    t = n.get_clock().now().nanoseconds + 10 * 10 ** 9
    future.header.stamp.sec, future.header.stamp.nanosec = t // 10 ** 9, t % 10 ** 9
    unstamped = Odometry()
    unstamped.pose.pose.orientation.w = 1.0
    repeated = Odometry()
    repeated.pose.pose.orientation.w = 1.0
    repeated.header.stamp = good.header.stamp
    foreign = Odometry()                                  # current stamp, but no frame ids (a second source)
    foreign.pose.pose.orientation.w = 1.0
    foreign.header.stamp = n.get_clock().now().to_msg()
    for msg in (bad_ns, old, huge, future, unstamped, repeated, foreign):
        if msg is not foreign:
            msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
        n._on_odom(msg)
    assert n._odom is kept                                    # the timeout clock was not refreshed
    assert count("odom: bad_stamp") == 3 and count("odom: out_of_range") == 1
    assert count("odom: unstamped") == 1 and count("odom: stamp_not_increasing") == 1
    assert count("odom: wrong_frame") == 1
