"""Set-point limits: every example's parameter file bounds every set-point finitely and physically, and the
controller node refuses a set-point outside them with the reason (in-process: its callbacks, no DDS).
"""

import math

import numpy as np
import pytest

from marine_adaptive_control.core.reference import ReferenceModel
from marine_adaptive_control.runs import example_registry
from marine_adaptive_control.runs.settings import from_mapping, read_parameter_file
from marine_adaptive_control.runs.vehicle_settings import resolve
from marine_adaptive_control.vehicles import make_vehicle

pytestmark = pytest.mark.offline

EXAMPLES = list(example_registry.EXAMPLES)


def _doc(name):
    return read_parameter_file(example_registry.get(name).config_path())


def _resolved(name):
    """The settings the controller node reads (without the keys only the offline run reads)."""
    drop = example_registry.get(name).offline_only_keys
    return resolve(from_mapping({k: v for k, v in _doc(name).items() if k not in drop}))


@pytest.mark.parametrize("name", EXAMPLES)
def test_every_setpoint_of_every_example_has_finite_limits_holding_its_schedule(name):
    res = _resolved(name)
    lo, hi = np.array(res.per["reference.lower"]), np.array(res.per["reference.upper"])
    vehicle = make_vehicle(res.settings.vehicle)
    assert lo.shape == hi.shape == (vehicle.n,)
    assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)), (name, lo, hi)
    assert np.all(lo < hi)
    values = np.array(res.settings.reference.schedule_values, float).reshape(-1, vehicle.n)
    assert np.all((values >= lo) & (values <= hi)), name          # the shipped runs never touch a limit
    angular = np.array(vehicle.kinematics.angular, bool) & (res.settings.mode == "position")
    # an angle's limits bound one turn: at most [−π, π]
    assert np.all(lo[angular] >= -math.pi) and np.all(hi[angular] <= math.pi)


def test_bluerov2_box_is_around_its_start_and_between_the_surface_and_its_rated_depth():
    res = _resolved("bluerov2_heavy")
    lo, hi = np.array(res.per["reference.lower"]), np.array(res.per["reference.upper"])
    start = np.array(_doc("bluerov2_heavy")["initial_pose"], float)
    assert np.all((start >= lo) & (start <= hi))
    assert lo[2] == 0.0 and hi[2] == 100.0          # η z is down (NED): the surface .. 100 m (the Heavy's rating)
    assert np.all(hi[:2] - start[:2] <= 100.0) and np.all(start[:2] - lo[:2] <= 100.0)
    assert np.all(np.abs(lo[3:5]) < math.pi / 2) and np.all(hi[3:5] < math.pi / 2)   # off J(η)'s singularity


def test_an_angle_limit_bounds_the_angle_not_the_number_of_turns():
    ref = ReferenceModel(1, 1.0, 1.0, 0.2, -math.pi, math.pi, 0.1, angular=[True], x0=[3.0])
    assert ref.target(np.array([-3.0]))[0] == pytest.approx(3.0 + (2 * math.pi - 6.0))    # the short way, past π
    assert -math.pi <= float(ref.as_limited(np.array([1e9]))[0]) < math.pi              # 1e9 rad: its angle
    assert not ref.outside(np.array([1e9]))[0]
    ref.reset(np.array([7.0]))                    # a measured heading on its second turn is kept as it is
    assert ref.setpoint_filtered[0] == 7.0
    assert ref.target(np.array([0.8]))[0] == pytest.approx(0.8 + 2 * math.pi)
    lin = ReferenceModel(2, 1.0, 1.0, 0.2, [0.0, -1.0], [100.0, 1.0], 0.1, angular=[False, True])
    assert list(lin.outside(np.array([-1.0, 0.5]))) == [True, False]
    assert list(lin.outside(np.array([101.0, 1.5]))) == [True, True]
    assert lin.target(np.array([101.0, 1.5]))[0] == 100.0


@pytest.mark.parametrize("seed", range(3))
def test_inside_the_limits_the_target_is_the_unlimited_one_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    bounded = ReferenceModel(2, 1.0, 1.0, 0.2, [-50.0, -math.pi], [50.0, math.pi], 0.1, angular=[False, True])
    free = ReferenceModel(2, 1.0, 1.0, 0.2, -np.inf, np.inf, 0.1, angular=[False, True])
    for _ in range(200):
        sp = np.array([rng.uniform(-50, 50), rng.uniform(-math.pi, math.pi)])
        assert np.array_equal(bounded.target(sp), free.target(sp))
        bounded.advance(sp)
        free.advance(sp)
        assert np.array_equal(bounded.z, free.z)


# -- the controller node ------------------------------------------------------------------------------
class _Log:
    def __init__(self):
        self.lines = []

    def warning(self, text, **_):
        self.lines.append(text)


def _node(name):
    rclpy = pytest.importorskip("rclpy")
    from ros_processes import new_domain_id

    from marine_adaptive_control.ros.nodes.controller import ControllerNode

    ctx = rclpy.context.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(example_registry.get(name).config_path())], context=ctx,
               domain_id=new_domain_id())
    node = ControllerNode(context=ctx)
    log = _Log()
    node.rejects.logger = log
    return rclpy, ctx, node, log


def _pose(x, y, z):
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.frame_id = "odom"
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, z
    msg.pose.orientation.w = 1.0
    return msg


#: (example, topic, message maker, an out-of-box value, an in-box value)
SCALAR_CASES = [("rov_speed", "reference/speed", 1e9, 1.0), ("rov_speed", "reference/speed", -0.5, 0.0),
                ("vessel_velocity", "reference/speed", 7.0, 1.0), ("vessel_velocity", "reference/yaw_rate", 1e9, 0.1)]


@pytest.mark.parametrize("name, topic, bad, good", SCALAR_CASES)
def test_controller_refuses_a_scalar_setpoint_outside_the_limits_with_the_reason(name, topic, bad, good):
    from std_msgs.msg import Float64

    rclpy, ctx, node, log = _node(name)
    try:
        callback = node._reference_callback(topic)
        callback(Float64(data=good), {})
        held = dict(node.setpoints.overrides)
        assert held and not log.lines
        callback(Float64(data=bad), {})
        assert node.rejects.counts.get(f"{topic}: outside_limits") == 1
        assert node.setpoints.overrides == held                       # the previous set-point holds
        assert len(log.lines) == 1 and topic in log.lines[0] and "outside" in log.lines[0]
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_controller_refuses_a_bluerov2_pose_outside_its_box_and_takes_one_inside():
    rclpy, ctx, node, log = _node("bluerov2_heavy")
    try:
        callback = node._vector_reference_callback("reference/pose")
        for k, (x, y, z) in enumerate([(1e9, 1e9, 1e9), (0.0, 0.0, 2.0), (0.0, 0.0, -150.0), (0.0, 250.0, -5.0)]):
            callback(_pose(x, y, z), {})        # ENU: z up, so +2 is above the surface and −150 is 150 m deep
            assert node.rejects.counts.get("reference/pose: outside_limits") == k + 1
            assert not node.setpoints.overrides
        assert len(log.lines) == 1 and "heave=" in log.lines[0]          # warned once (throttled), naming the axis
        callback(_pose(3.0, 4.0, -50.0), {})                          # 4 m north, 3 m east, 50 m deep
        assert node.setpoints.value(np.zeros(6))[:3] == pytest.approx([4.0, 3.0, 50.0], abs=1e-12)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_controller_takes_any_finite_heading_as_an_angle_within_its_limits():
    from std_msgs.msg import Float64

    rclpy, ctx, node, log = _node("ship_heading")
    try:
        node._reference_callback("reference/heading")(Float64(data=1e9), {})
        assert not node.rejects.counts and len(node.setpoints.overrides) == 1
        target = node.ctrl.reference.target(np.array(list(node.setpoints.overrides.values())))
        assert -math.pi <= target[0] <= math.pi
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
