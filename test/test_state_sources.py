"""A second source of the vehicle's state never steers the loop under the shipped defaults (in-process: the
controller node's callbacks and ticks, no DDS): detected by the graph's publisher count and by the
publication sequence numbers of the messages, it makes the controller hold neutral and say why until
one source remains; ``multiple_publishers: warn`` is the permissive opt-in.
"""

import time
from types import SimpleNamespace

import numpy as np
import pytest

pytestmark = pytest.mark.offline

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import AccelStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from ros_processes import new_domain_id  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from marine_adaptive_control.runs.settings import config_dir  # noqa: E402


class _Log:
    def __init__(self):
        self.lines = []

    def warning(self, text, **_):
        self.lines.append(("warning", text))

    def info(self, text, **_):
        self.lines.append(("info", text))

    def debug(self, text, **_):
        pass

    def text(self):
        return "\n".join(t for _, t in self.lines)


@pytest.fixture
def make_node():
    made = []

    def make(*extra):
        from marine_adaptive_control.ros.nodes.controller import ControllerNode

        ctx = rclpy.context.Context()
        rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / "rov_speed.yaml"), *extra], context=ctx,
                   domain_id=new_domain_id())
        node = ControllerNode(context=ctx)
        sent, diags, log = [], [], _Log()
        node.pub_cmd.publish = lambda msg: sent.append(list(msg.data))
        node.pub_est.publish = node.pub_state.publish = node.pub_wrench.publish = lambda msg: None
        node.pub_diag.publish = diags.append
        node.rejects.logger = log
        node.get_logger = lambda: log
        made.append((node, ctx))
        return node, sent, diags, log

    yield make
    for node, ctx in made:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def _state(node, surge, sequence):
    """odom, accel, joint_states as the simulator sends them: its frame ids, current stamps, ``sequence``."""
    stamp = node.get_clock().now().to_msg()
    o, a, j = Odometry(), AccelStamped(), JointState(name=["propeller"], position=[0.5])
    o.header.frame_id, o.child_frame_id = "odom", "base_link"
    o.pose.pose.orientation.w = 1.0
    o.twist.twist.linear.x = surge
    a.header.frame_id = j.header.frame_id = "base_link"
    for m in (o, a, j):
        m.header.stamp = stamp
    info = {"publication_sequence_number": sequence}
    node._on_odom(o, info)
    node._on_accel(a, info)
    node._on_joints(j, info)


def _run_source(node, sent, seconds, first_sequence, period=0.02):
    """The configured source alone for ``seconds`` (wall clock: the node's clock), a tick after each state."""
    seq, t_end = first_sequence, time.monotonic() + seconds
    while time.monotonic() < t_end:
        _state(node, 0.3, seq)
        node._tick()
        seq += 1
        time.sleep(period)
    return seq


def test_the_shipped_default_is_the_safe_mode(make_node):
    node, *_ = make_node()
    assert node.multiple_publishers == "neutral" and node.supervisor.config.exclusive_source


def test_a_second_source_with_the_simulators_frame_ids_and_stamps_makes_the_command_neutral(make_node):
    node, sent, diags, log = make_node()
    seq = _run_source(node, sent, 0.3, first_sequence=1)
    assert node.steps > 3 and any(abs(u[0]) > 0 for u in sent)
    steps = node.steps
    sent.clear()
    # the attacker: same frame ids, current stamps, a surge of 3 m/s; its messages are numbered from 1
    for k in range(1, 6):
        _state(node, 3.0, k)
        node._tick()
        _state(node, 0.3, seq)
        seq += 1
        node._tick()
    assert node.steps == steps                                       # the law never ran on it
    assert sent and all(u == [0.0] for u in sent), sent              # neutral, every tick
    assert node.rejects.counts["odom: second_writer"] >= 1
    assert node.rejects.counts["control: contested"] == len(sent)
    assert "more than one source of the state: odom: broken publication sequence" in log.text()
    assert "commanding neutral until one remains" in log.text()
    node._check_sources()
    status = {s.name.split(": ")[-1]: s for s in diags[-1].status}["measurement sources"]
    assert status.level == b"\x02" and "commanding neutral until one remains" in status.message
    # the attacker stops: after the hold the law runs again, from neutral at the rate limit
    sent.clear()
    _run_source(node, sent, node.supervisor.config.second_writer_hold_s + 0.4, first_sequence=seq)
    assert node.steps > steps and sent[-1] != [0.0]
    assert "one source of the state again" in log.text()


def test_a_second_source_numbered_ahead_of_the_simulator_is_used_at_most_once(make_node):
    """A second source that has published more messages than the simulator (numbers ahead of its): its first
    message passes, then the simulator's next one is at or below it, and the controller goes neutral.
    """
    node, sent, diags, log = make_node()
    seq = _run_source(node, sent, 0.3, first_sequence=1)
    steps = node.steps
    sent.clear()
    for k in range(5):
        _state(node, 3.0, 100_000 + k)
        node._tick()
        _state(node, 0.3, seq + k)
        node._tick()
    assert node.steps - steps <= 1                        # the law ran on at most its first message
    assert sent[1:] and all(u == [0.0] for u in sent[1:]), sent
    assert node.rejects.counts["odom: second_writer"] >= 1 and "commanding neutral until one remains" in log.text()


def test_a_second_publisher_on_the_graph_makes_the_command_neutral_and_names_it(make_node):
    node, sent, diags, log = make_node()
    seq = _run_source(node, sent, 0.3, first_sequence=1)
    infos = [SimpleNamespace(node_namespace="/", node_name=n, endpoint_gid=[1, 15, g]) for n, g in
             (("simulator", 3), ("second_source", 4))]
    node.count_publishers = lambda topic: 2 if topic == "odom" else 1
    node.get_publishers_info_by_topic = lambda topic: infos
    node._check_sources()
    sent.clear()
    steps = node.steps
    _run_source(node, sent, 0.2, first_sequence=seq)
    assert node.steps == steps and sent and all(u == [0.0] for u in sent)
    text = log.text()
    assert "/second_source (GID 01.0f.04)" in text and "odom: 2 publishers" in text
    node.count_publishers = lambda topic: 1
    node._check_sources()
    sent.clear()
    _run_source(node, sent, 0.2, first_sequence=seq + 100)
    assert node.steps > steps and sent[-1] != [0.0]


def test_warn_is_the_permissive_opt_in(make_node):
    node, sent, diags, log = make_node("-p", "multiple_publishers:=warn")
    seq = _run_source(node, sent, 0.2, first_sequence=1)
    node.count_publishers = lambda topic: 2
    node.get_publishers_info_by_topic = lambda topic: []
    node._check_sources()
    steps = node.steps
    _run_source(node, sent, 0.2, first_sequence=seq)
    assert node.steps > steps                                           # the law goes on
    status = {s.name.split(": ")[-1]: s for s in diags[-1].status}["measurement sources"]
    assert status.level == b"\x02" and "accepted (multiple_publishers: warn)" in status.message
    assert np.all(np.isfinite(node.ctrl.theta_hat))
