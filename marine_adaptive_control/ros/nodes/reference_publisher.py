"""``reference_publisher`` node: publishes the settings' set-point schedule on the reference topics.

What a person would do with ``ros2 topic pub`` during a run, scripted: at each switch time of
``reference.schedule_times`` (repeating every ``reference.repeat_period`` if set) it publishes the new
set-point on the topic the controller listens to for that DOF (``reference/speed`` for surge speed,
``reference/heading`` for heading, ``reference/yaw_rate`` for yaw rate; see the controller's docs), in
the topic's ROS convention (heading as a REP-103 ENU yaw, yaw rate about FLU z; the conversions are
:data:`~marine_adaptive_control.ros.ros_bridge.SETPOINT_TOPICS`). Schedule values are in
the core's convention (NED heading ψ, FRD yaw rate r), as in the config files. With ``reference.program`` set
(an excitation program: heading steps, zigzag, speed steps, a sequence per DOF; :mod:`...core.excitation`) the
schedule is the one the program compiles to, the same the offline runner and the controller's
``setpoint_source: schedule`` follow.

With ``vector_setpoints: true`` it publishes the whole set-point instead, as the controller's
``reference/pose`` (position mode: a PoseStamped in ``frame_id``, ENU, z = 0, a pure-yaw
quaternion) or ``reference/twist`` (velocity mode: a TwistStamped in ``child_frame_id``, FLU), the
vehicle's η or v placed in the plane as the simulator places its state
(:class:`~marine_adaptive_control.vehicles.VehicleFrames`): every DOF of ``vessel_position`` follows the
schedule over topics (the scalar topics serve the heading only).

The publishers are reliable and transient-local (depth 1), so a controller started later still gets
the current set-point. Time is the node clock: with ``use_sim_time`` it follows the simulator's
``/clock`` and the schedule runs in simulated time. Every publication is logged.

Parameters: the RunSettings (for ``vehicle``, ``mode`` and ``reference.*``), plus ``check_rate_hz``,
``vector_setpoints``, ``frame_id`` and ``child_frame_id``.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

from ...runs import examples
from ...vehicles import VehicleFrames, make_vehicle
from .. import ros_bridge as bridge
from ..ros_bridge import SETPOINT_TOPICS, served_setpoint_topics
from ..ros_params import SettingsParameters, declare_extra
from ._common import fix_use_sim_time, run_node

LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


class ReferencePublisherNode(Node):
    NODE_NAME = "reference_publisher"

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.params = SettingsParameters(self)
        rate = float(declare_extra(self, "check_rate_hz", 20.0, "how often the schedule is checked", "Hz",
                                   1.0, 1000.0))
        self.vector = bool(declare_extra(
            self, "vector_setpoints", False, "publish the whole set-point on reference/pose (position mode) or "
            "reference/twist (velocity mode) instead of the scalar reference topics"))
        self.frame_id = declare_extra(self, "frame_id", "odom", "vector_setpoints: frame of the pose (ENU)")
        self.child_frame_id = declare_extra(self, "child_frame_id", "base_link",
                                            "vector_setpoints: frame of the twist (FLU body)")
        s = self.params.settings
        veh = make_vehicle(s.vehicle)
        self.mode = s.mode
        self.frames = VehicleFrames(s.vehicle)
        self.schedule = examples.make_schedule(s)
        fix_use_sim_time(self)
        if self.vector:
            topic = next(t for t, mode in bridge.VECTOR_SETPOINT_TOPICS.items() if mode == s.mode)
            msg_type = PoseStamped if s.mode == "position" else TwistStamped
            self.channels = [(None, topic, self.create_publisher(msg_type, topic, LATCHED_QOS))]
        else:
            self.channels = [(i, topic, self.create_publisher(Float64, topic, LATCHED_QOS))   # (DOF index, topic, pub)
                             for topic, i in served_setpoint_topics(s.mode, veh.dof_names)]
        if not self.channels:
            self.get_logger().warning(f"no reference topic serves {s.vehicle} in {s.mode} mode; nothing to publish")
        self.last = {}
        self.start = None
        self.published = 0
        self.timer = self.create_timer(1.0 / rate, self._tick)
        self.get_logger().info(f"publishing the schedule of {s.example} on {[c[1] for c in self.channels]}")

    def _tick(self):
        now = self.get_clock().now().nanoseconds * 1e-9
        if self.start is None:
            # sim time: the schedule is in simulated time from t = 0; wall time: from the node's start
            self.start = 0.0 if self.get_parameter("use_sim_time").value else now
        value = self.schedule(now - self.start)
        if self.vector:
            self._publish_vector(now - self.start, value)
            return
        for i, topic, pub in self.channels:
            if self.last.get(topic) != value[i]:
                self.last[topic] = value[i]
                ros_value = SETPOINT_TOPICS[topic].to_ros(value[i])
                pub.publish(Float64(data=ros_value))
                self.published += 1
                self.get_logger().info(f"t = {now - self.start:.1f} s: {topic} := {ros_value:.6g}")

    def _publish_vector(self, t, value):
        """The whole set-point (n,) (core NED/FRD) as a PoseStamped or TwistStamped, when it changed."""
        _, topic, pub = self.channels[0]
        key = tuple(float(x) for x in value)
        if self.last.get(topic) == key:
            return
        self.last[topic] = key
        zeros = np.zeros(len(key))
        stamp = self.get_clock().now().to_msg()
        if self.mode == "position":
            ros = self.frames.to_ros(value, zeros, zeros).pose
            pub.publish(bridge.pose_message(stamp, self.frame_id, ros))
        else:
            ros = self.frames.to_ros(zeros, value, zeros).twist
            pub.publish(bridge.twist_message(stamp, self.child_frame_id, ros))
        self.published += 1
        self.get_logger().info(f"t = {t:.1f} s: {topic} := ({', '.join(f'{x:.6g}' for x in ros)})")

    def summary(self) -> str:
        return f"published {self.published} set-points"


def main(args=None):
    return run_node(ReferencePublisherNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
