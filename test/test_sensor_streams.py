"""The controller node's windowed read of sensor streams is the offline suite's read, bit for bit.

No ROS: :class:`~marine_adaptive_control.runs.sensor_streams.SampleWindows` is fed every sample of a
``typical`` suite stamped as the simulator stamps it, and read at the controller's instants k·h; values
and ages must equal :meth:`SensorSuite.read` / :meth:`SensorSuite.ages` exactly. Plus the supervisor's
optional topics (an absent acceleration topic is not stale) and the message builders' covariances.
"""

import math

import numpy as np
import pytest

from marine_adaptive_control.core import supervisor as sv
from marine_adaptive_control.runs.sensor_streams import SampleWindows, expected_stamp_ns, sample_stamp_ns
from marine_sim.sensors import make_suite

pytestmark = pytest.mark.offline

H = 0.1
H_NS = 100_000_000


@pytest.mark.parametrize("vehicle", ["rov_surge", "nomoto_ship"])
def test_windowed_read_equals_the_suite_read(vehicle):
    suite = make_suite(vehicle, "typical", seed=3)
    suite.average_s = H
    windows = SampleWindows(H_NS)
    rng = np.random.default_rng(0)
    taken = {q: 0 for q in suite.channels}
    for k in range(30):
        t = k * H                                   # the runner's float k·h
        for q, ch in suite.channels.items():       # every sample up to t, as the simulator publishes them
            while taken[q] <= ch.index_at(t):
                i = taken[q]
                windows.add(q, sample_stamp_ns(ch, i), suite.sample(q, i, rng.normal(size=1)))
                taken[q] += 1
        eta, v, v_dot, u = suite.read(t, None, None, None, None)
        ages = suite.ages(t)
        for q, want in zip(("eta", "v", "v_dot", "u"), (eta, v, v_dot, u)):
            got, age = windows.read(q, k * H_NS, t)
            if want is None:
                assert got is None and not suite.measures(q)
                continue
            assert np.array_equal(got, want), (q, k, got, want)
            assert age == ages[q], (q, k, age, ages[q])
        for ch in suite.channels.values():         # lockstep: the sample due at t_k is the newest one read
            assert expected_stamp_ns(ch, t) == sample_stamp_ns(ch, ch.index_at(t))
            assert sample_stamp_ns(ch, ch.index_at(t)) / 1e9 == ch.instant(ch.index_at(t))


def test_a_resent_sample_replaces_and_an_older_one_is_ignored():
    w = SampleWindows(H_NS)
    w.add("v", 0, [1.0])
    w.add("v", 50_000_000, [2.0])
    w.add("v", 50_000_000, [2.0])                  # a lockstep resend
    w.add("v", 10_000_000, [9.0])                  # older than the newest: not kept
    value, age = w.read("v", H_NS, H)
    assert value.tolist() == [2.0] and age == pytest.approx(0.05)
    assert w.newest_stamp("v") == 50_000_000 and w.read("u", H_NS, H) == (None, 0.0)


def test_an_absent_optional_topic_is_not_stale_but_a_silent_one_is():
    cfg = sv.SupervisorConfig(topics=("odom", "joint_states"), optional_topics=("imu", "accel"), p=1, h=H,
                              rate=[math.inf], timeout_s=0.5, hold_after_s=0.25)
    s = sv.Supervisor(cfg)
    s.accept("odom", 0, 0)
    assert s.mode(0) == sv.WAITING                 # a required topic is missing
    s.accept("joint_states", 0, 0)
    assert s.mode(100_000_000) == sv.FRESH and set(s.ages(0)) == {"odom", "joint_states"}
    s.accept("imu", 0, 0)                           # the IMU delivers once, then falls silent
    for t in ("odom", "joint_states"):
        s.accept(t, 600_000_000, 600_000_000)
    assert s.mode(600_000_000) == sv.STALE and "imu" in s.ages(0)


def test_sensor_messages_carry_the_profile_covariances():
    pytest.importorskip("nav_msgs")
    from marine_adaptive_control.ros import ros_bridge as bridge
    from marine_adaptive_control.vehicles import VehicleFrames

    f = VehicleFrames("nomoto_ship")
    suite = make_suite("nomoto_ship", "typical")
    assert bridge.sensor_topic(f, "v_dot") == bridge.ACCEL          # yaw acceleration: no IMU field
    assert bridge.sensor_topic(VehicleFrames("rov_surge"), "v_dot") == bridge.IMU
    cov_pose = bridge.planar_covariance(f, "pose", np.diag(suite.covariance("eta", 1)))
    cov_twist = bridge.planar_covariance(f, "twist", np.diag(suite.covariance("v", 1)))
    odom = bridge.odom_sample(bridge.stamp_msg(0), "odom", "base_link", twist=(0.0, 0.0, -0.01), twist_cov=cov_twist)
    assert odom.pose.covariance[0] == bridge.NOT_IN_MESSAGE and odom.twist.covariance[35] == pytest.approx(0.002 ** 2)
    assert bridge.odom_samples(odom)[0] is None and bridge.odom_samples(odom)[1][2] == -0.01
    odom = bridge.odom_sample(bridge.stamp_msg(0), "odom", "base_link", pose=(0.0, 0.0, 1.0), pose_cov=cov_pose)
    assert odom.pose.covariance[35] == pytest.approx(0.005 ** 2) and bridge.odom_samples(odom)[1] is None
    imu = bridge.imu_sample(bridge.stamp_msg(0), "base_link", (0.3, 0.0, 0.0),
                            bridge.planar_covariance(VehicleFrames("rov_surge"), "accel", [0.05 ** 2]))
    assert imu.linear_acceleration_covariance[0] == pytest.approx(0.05 ** 2)
    assert imu.angular_velocity_covariance[0] == imu.orientation_covariance[0] == bridge.NOT_IN_MESSAGE
    assert bridge.imu_accel_planar(imu) == (0.3, 0.0, 0.0)
