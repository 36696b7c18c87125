"""The gz-sim thruster topics are global (``/model/<model>/joint/<joint>/cmd_thrust``): two BlueROV2 controllers
in different namespaces with the default model name would both command one vehicle's thrusters. A second
publisher there is detected on the graph and refused: zero thrust once, then nothing, with the reason,
until the node is alone again. In-process, two controller nodes in one ROS context (a real graph, no
processes).
"""

import time

import numpy as np
import pytest

pytestmark = pytest.mark.offline

rclpy = pytest.importorskip("rclpy")
from ros_processes import new_domain_id  # noqa: E402

from marine_adaptive_control.runs.settings import config_dir  # noqa: E402


class _Log:
    def __init__(self):
        self.lines = []

    def __getattr__(self, level):
        return lambda text, **_: self.lines.append((level, text))


def test_a_second_controller_on_the_gz_thruster_topics_is_refused_with_the_reason():
    from rclpy.executors import SingleThreadedExecutor

    from marine_adaptive_control.ros.nodes.controller import ControllerNode

    ctx = rclpy.context.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / "offline" / "bluerov2_heavy.yaml"),
                     "-p", "gz_thruster_commands:=true"], context=ctx, domain_id=new_domain_id())
    nodes = []
    try:
        first = ControllerNode(context=ctx, namespace="/bluerov2_a")
        nodes.append(first)
        sent, log = [], _Log()
        first.get_logger = lambda: log
        for pub in first.pub_gz:
            pub.publish = lambda msg, topic=pub.topic_name: sent.append((topic, msg.data))
        topics = [pub.topic_name for pub in first.pub_gz]
        assert topics[0] == "/model/bluerov2_heavy/joint/thruster1/cmd_thrust" and len(topics) == 8
        u = np.linspace(1.0, 8.0, 8)
        first._check_sources()
        first._publish_command(u)
        assert [v for _, v in sent] == list(u)                                # alone: publishes
        second = ControllerNode(context=ctx, namespace="/bluerov2_b")
        nodes.append(second)
        executor = SingleThreadedExecutor(context=ctx)
        for n in nodes:
            executor.add_node(n)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and first.count_publishers(topics[0]) < 2:
            executor.spin_once(timeout_sec=0.05)
        assert first.count_publishers(topics[0]) == 2
        sent.clear()
        first._check_sources()
        assert sent == [(t, 0.0) for t in topics]                              # zero thrust, once
        errors = [t for level, t in log.lines if level == "error"]
        assert len(errors) == 1 and "/bluerov2_b/controller" in errors[0] and "gz_model_name" in errors[0]
        sent.clear()
        first._publish_command(u)
        first._check_sources()
        assert sent == []                                                     # then nothing, still refused
        assert first.rejects.counts["gz_thrust: extra_publishers"] == 2
        second.destroy_node()
        nodes.remove(second)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and first.count_publishers(topics[0]) > 1:
            executor.spin_once(timeout_sec=0.05)
        first._check_sources()
        first._publish_command(u)
        assert [v for _, v in sent] == list(u)                                # alone again: publishes
        assert any("alone on the gz-sim thruster topics again" in t for _, t in log.lines)
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.shutdown(context=ctx)
