"""The controller node says whether it is learning (in-process: its callbacks and ticks, no DDS): one /diagnostics
status per estimate group, the status codes in controller_state, a single log warning when learning has been
blocked for 30 s of reference motion, and ticks on which the law is not stepped counted as stale input; and
whether the vehicle fits its kind (the model-fit status).
"""

import time

import pytest

pytestmark = pytest.mark.offline

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import AccelStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from ros_processes import new_domain_id  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from marine_adaptive_control.core import learning_status as ls  # noqa: E402
from marine_adaptive_control.ros import ros_bridge as bridge  # noqa: E402
from marine_adaptive_control.runs.settings import config_dir  # noqa: E402


class _Log:
    def __init__(self):
        self.lines = []

    def warning(self, text, **_):
        self.lines.append(("warning", text))

    def info(self, text, **_):
        self.lines.append(("info", text))

    def error(self, text, **_):
        self.lines.append(("error", text))

    def debug(self, text, **_):
        pass


@pytest.fixture
def make_node():
    made = []

    def make(*extra):
        from marine_adaptive_control.ros.nodes.controller import ControllerNode

        ctx = rclpy.context.Context()
        rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / "rov_speed.yaml"), *extra], context=ctx,
                   domain_id=new_domain_id())
        node = ControllerNode(context=ctx)
        states, diags, log = [], [], _Log()
        node.pub_cmd.publish = node.pub_est.publish = node.pub_wrench.publish = lambda msg: None
        node.pub_state.publish = states.append
        node.pub_diag.publish = diags.append
        node.rejects.logger = log
        node.get_logger = lambda: log
        made.append((node, ctx))
        return node, states, diags, log

    yield make
    for node, ctx in made:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def _state(node, stamp, surge=0.0, sequence=None):
    o, a, j = Odometry(), AccelStamped(), JointState(name=["propeller"], position=[0.0])
    o.header.frame_id, o.child_frame_id = "odom", "base_link"
    o.pose.pose.orientation.w = 1.0
    o.twist.twist.linear.x = surge
    a.header.frame_id = j.header.frame_id = "base_link"
    for m in (o, a, j):
        m.header.stamp = stamp
    info = {"publication_sequence_number": sequence} if sequence is not None else None
    node._on_odom(o, info)
    node._on_accel(a, info)
    node._on_joints(j, info)


def _status(diags, what):
    return {s.name.split(": ")[-1]: s for s in diags[-1].status}[what]


def test_a_saturated_actuator_is_reported_on_diagnostics_in_controller_state_and_once_in_the_log(make_node):
    # lockstep on the settings' schedule, the propeller limited to ±0.01 and the vehicle standing still: every
    # command is clipped, so the anti-windup freezes every step while the reference runs its speed steps
    node, states, diags, log = make_node("-p", "lockstep:=true", "-p", "setpoint_source:=schedule",
                                         "-p", "limits.u_min:=[-0.01]", "-p", "limits.u_max:=[0.01]")
    h_ns = int(round(node.ctrl.h * 1e9))
    for k in range(1, 701):
        _state(node, bridge.stamp_msg(k * h_ns))
    assert node.steps == 700
    node._publish_diagnostics()
    for label in ("θ̂", "T̂"):
        st = _status(diags, f"learning {label}")
        values = {kv.key: kv.value for kv in st.values}
        assert st.level == b"\x01" and st.message.startswith("not learning: frozen_saturation"), st.message
        assert values["status"] == "frozen_saturation" and values["blocked while the reference moves"] == "True"
        assert float(values["fraction frozen_saturation"]) > 0.9
    warned = [t for kind, t in log.lines if kind == "warning" and t.startswith("learning ")]
    assert len(warned) == 2 and all("frozen_saturation" in t and "magnitude limit" in t for t in warned), warned
    last = dict(zip(states[-1].name, states[-1].position))
    assert last["learning/theta"] == ls.FROZEN_SATURATION and last["learning/T"] == ls.FROZEN_SATURATION
    assert last["reference_moving"] in (0.0, 1.0)
    assert sum(dict(zip(m.name, m.position))["reference_moving"] for m in states) >= 300
    assert "learning: θ̂ adapting 0.0 % of the run, BLOCKED while the reference moves from t = " in node.summary()


def test_learning_is_ok_when_adapting_and_held_ticks_are_stale_input(make_node):
    node, states, diags, log = make_node("-p", "setpoint_source:=schedule")   # wall clock, the reference moving
    seq = 1
    t_end = time.monotonic() + 0.3
    while time.monotonic() < t_end:
        _state(node, node.get_clock().now().to_msg(), sequence=seq)   # at rest, the set-point 0.3 m/s
        node._tick()
        seq += 1
        time.sleep(0.02)
    assert node.steps > 3
    node._publish_diagnostics()
    st = _status(diags, "learning θ̂")
    assert st.level == b"\x00" and st.message.startswith("adapting; adapting"), st.message
    time.sleep(0.3)                             # measurements older than measurement_hold_s: held, law not stepped
    node._tick()
    f = node.learning.group("theta")
    assert f["status"] == "stale_input" and f["fractions"]["stale_input"] == pytest.approx(1 / node.learning.samples)
    assert not [t for kind, t in log.lines if kind == "warning" and t.startswith("learning ")]


def test_model_fit_warns_on_diagnostics_when_the_vehicle_does_not_fit_its_kind(make_node):
    # lockstep, the rov_surge (quadratic) kind fed the states of a linear-damping hull, 4 v̇ + 2 v = u, with its
    # acceleration and thrust: the kind's best θ leaves 20 % of u unexplained
    import math
    node, states, diags, log = make_node("-p", "lockstep:=true", "-p", "setpoint_source:=schedule")
    h = node.ctrl.h
    for k in range(1, 701):
        t = k * h
        v, v_dot = 0.55 + 0.45 * math.sin(0.5 * t), 0.225 * math.cos(0.5 * t)
        o, a, j = Odometry(), AccelStamped(), JointState(name=["propeller"], position=[4.0 * v_dot + 2.0 * v])
        o.header.frame_id, o.child_frame_id = "odom", "base_link"
        o.pose.pose.orientation.w = 1.0
        o.twist.twist.linear.x, a.accel.linear.x = v, v_dot
        a.header.frame_id = j.header.frame_id = "base_link"
        for m in (o, a, j):
            m.header.stamp = bridge.stamp_msg(int(round(t * 1e9)))
        node._on_odom(o, None)
        node._on_accel(a, None)
        node._on_joints(j, None)
    assert node.steps == 700
    node._publish_diagnostics()
    st = _status(diags, "model fit")
    values = {kv.key: kv.value for kv in st.values}
    assert st.level == b"\x01" and st.message.startswith("does not fit its kind"), st.message
    assert 0.15 < float(values["best residual"]) < 0.25 and values["status"] == "does not fit its kind"
