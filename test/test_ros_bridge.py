"""The ROS bridge (ros_bridge.py): one set-point table both ways, measurement messages ↔ core, packing by name."""

import math

import numpy as np
import pytest

pytest.importorskip("nav_msgs")
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402

from marine_adaptive_control.ros import ros_bridge as bridge  # noqa: E402
from marine_adaptive_control.vehicles import (
    VehicleFrames,  # noqa: E402
    make_vehicle,  # noqa: E402
)

pytestmark = pytest.mark.offline


@pytest.mark.parametrize("topic, core, ros", [
    ("reference/speed", 1.25, 1.25),
    ("reference/yaw_rate", 0.1, -0.1),                        # FRD r > 0 (starboard) is FLU z < 0
    ("reference/heading", 0.0, math.pi / 2),                  # north is ENU yaw π/2
    ("reference/heading", math.pi / 2, 0.0),                  # east is ENU yaw 0
])
def test_setpoint_topics_convert_both_ways(topic, core, ros):
    spec = bridge.SETPOINT_TOPICS[topic]
    assert spec.to_ros(core) == pytest.approx(ros, abs=1e-15)
    assert spec.to_core(spec.to_ros(core)) == pytest.approx(core, abs=1e-15)


def test_served_topics_per_vehicle_and_mode():
    assert bridge.served_setpoint_topics("velocity", make_vehicle("rov_surge").dof_names) == [("reference/speed", 0)]
    ship = make_vehicle("nomoto_ship").dof_names
    assert bridge.served_setpoint_topics("position", ship) == [("reference/heading", 0)]
    vessel = make_vehicle("vessel_3dof").dof_names
    assert bridge.served_setpoint_topics("velocity", vessel) == [("reference/speed", 0), ("reference/yaw_rate", 2)]
    assert bridge.served_setpoint_topics("position", make_vehicle("rov_surge").dof_names) == []


@pytest.mark.parametrize("vehicle", ["rov_surge", "nomoto_ship", "vessel_3dof"])
def test_measurement_messages_read_back_as_the_core_state(vehicle):
    veh = make_vehicle(vehicle)
    frames = VehicleFrames(vehicle)
    rng = np.random.default_rng(7)
    eta, v, v_dot = (rng.uniform(-1, 1, veh.n) for _ in range(3))
    u, u_dot = rng.uniform(-1, 1, veh.p), rng.uniform(-1, 1, veh.p)
    stamp = bridge.stamp_msg(1_234_567_890_123)
    odom, acc, js = bridge.measurement_messages(frames.to_ros(eta, v, v_dot), u, u_dot, stamp, "odom", "base_link",
                                                veh.actuator_names, "base_link")
    assert (odom.header.frame_id, odom.child_frame_id, acc.header.frame_id, js.header.frame_id) == \
        ("odom", "base_link", "base_link", "base_link")
    assert bridge.stamp_ns(odom.header.stamp) == bridge.stamp_ns(js.header.stamp) == 1_234_567_890_123
    assert bridge.quaternion_norm_error(odom) < 1e-15
    pose, twist = bridge.odom_planar(odom)
    eta2, v2, v_dot2 = frames.from_ros(pose, twist, bridge.accel_planar(acc))
    assert np.allclose(eta2, eta, atol=1e-12) and np.allclose(v2, v, atol=1e-15) and np.allclose(v_dot2, v_dot)
    assert bridge.by_name(js.name, js.position, veh.actuator_names) == pytest.approx(list(u))
    assert list(js.velocity) == pytest.approx(list(u_dot))


def test_by_name_reports_size_and_missing_names():
    assert bridge.by_name(["b", "a"], [2.0, 1.0], ["a", "b"]) == [1.0, 2.0]
    with pytest.raises(ValueError, match="2 names but 1 values"):
        bridge.by_name(["a", "b"], [1.0], ["a"])
    with pytest.raises(KeyError, match="c"):
        bridge.by_name(["a"], [1.0], ["a", "c"])


def test_commands_both_ways():
    msg = bridge.command_message([0.5, -1.0], ["propeller", "rudder"])
    assert msg.layout.dim[0].label == "propeller,rudder" and list(msg.data) == [0.5, -1.0]
    u, reason, _ = bridge.command_from_message(msg, ["propeller", "rudder"])
    assert reason == "" and list(u) == [0.5, -1.0]
    assert bridge.command_from_message(Float64MultiArray(data=[1.0]), ["a", "b"])[1] == "wrong_size"
    assert bridge.command_from_message(Float64MultiArray(data=[math.nan]), ["a"])[1] == "non_finite"
    named = Float64MultiArray(data=[1.0])
    named.layout.dim = [MultiArrayDimension(label="rudder", size=1, stride=1)]
    assert bridge.command_from_message(named, ["propeller"])[1] == "wrong_names"


def test_state_and_estimate_names():
    veh = make_vehicle("nomoto_ship")
    assert bridge.estimate_names(veh) == ["m", "d", "T"]
    names = bridge.state_names(veh)
    assert names == ["setpoint/yaw", "x_d/yaw", "x_d_dot/yaw", "error/yaw", "eta_tilde/yaw", "u_d/rudder",
                     "u_tilde/rudder", "state_age_s"]
    msg = bridge.named_values_message(bridge.stamp_msg(5), names, range(len(names)))
    assert dict(zip(msg.name, msg.position))["u_d/rudder"] == 5.0


def test_diagnostic_array():
    arr = bridge.diagnostic_array(bridge.stamp_msg(0), [("n: s", "n", 2, "bad", {"odom publishers": 2})])
    s = arr.status[0]
    assert (s.level, s.name, s.message, s.values[0].key, s.values[0].value) == (b"\x02", "n: s", "bad",
                                                                                "odom publishers", "2")
