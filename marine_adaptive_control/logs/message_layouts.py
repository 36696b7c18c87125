"""How the nodes' messages are laid out, read without ROS: the log tools' and the nodes' one table of it.

The readers here only read attributes, so they work on rclpy messages and on the objects ``mcap_ros2``
decodes alike (the log report reads MCAP files with them, no ROS message package needed); the message
builders are in :mod:`..ros.ros_bridge`, which re-exports everything here:

* **stamps**: ``builtin_interfaces/Time`` as integer nanoseconds (:func:`stamp_ns`);
* **set-point topics** (:data:`SETPOINT_TOPICS`): which topic serves which mode and DOF, and the value
  conversion ROS ↔ core; **pose / twist set-points** (:data:`VECTOR_SETPOINT_TOPICS`), checked and read as
  NED/FRD (:func:`pose_setpoint`, :func:`twist_setpoint`);
* **measurements**: Odometry and AccelStamped read as the ENU/FLU layouts
  :class:`~..vehicles.VehicleFrames` converts (:func:`odom_state`, :func:`accel_state`, the planar readers);
* **JointState packing** of the estimates and of the controller state by name (:func:`by_name`,
  :data:`STATE_FIELDS`, :func:`estimate_names`, :func:`state_names`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..vehicles.frames import (
    FRD_SUFFIXES,
    NED_SUFFIX,
    heading_ned_to_yaw_enu,
    pose_ned_from_ros,
    quaternion_to_yaw,
    twist_frd_from_ros,
    yaw_enu_to_heading_ned,
)

NS_PER_S = 1_000_000_000


def stamp_ns(stamp) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


@dataclass(frozen=True)
class SetpointTopic:
    """One set-point topic (std_msgs/Float64).

    Attributes:
        mode: the control mode it serves (``velocity`` or ``position``).
        dof: the DOF name it sets (``surge``, ``yaw``).
        to_core: ROS value → core value.
        to_ros: core value → ROS value (inverse of ``to_core``).
        meaning: the ROS convention, for docs and logs.
    """

    mode: str
    dof: str
    to_core: Callable[[float], float]
    to_ros: Callable[[float], float]
    meaning: str


#: The set-point topics by relative name.
SETPOINT_TOPICS: Dict[str, SetpointTopic] = {
    "reference/speed": SetpointTopic("velocity", "surge", float, float, "surge speed [m/s]"),
    "reference/yaw_rate": SetpointTopic("velocity", "yaw", lambda w: -float(w), lambda r: -float(r),
                                        "yaw rate about FLU z [rad/s] (core: FRD r)"),
    "reference/heading": SetpointTopic("position", "yaw", lambda yaw: float(yaw_enu_to_heading_ned(yaw)),
                                       lambda psi: float(heading_ned_to_yaw_enu(psi)),
                                       "REP-103 ENU yaw [rad] (core: NED heading ψ)"),
}


def served_setpoint_topics(mode: str, dof_names: Sequence[str]) -> List[Tuple[str, int]]:
    """(topic, index of its DOF) of every set-point topic a vehicle with ``dof_names`` uses in ``mode``."""
    return [(t, list(dof_names).index(s.dof)) for t, s in SETPOINT_TOPICS.items()
            if s.mode == mode and s.dof in dof_names]


#: The vector set-point topics by relative name → the control mode they serve.
VECTOR_SETPOINT_TOPICS: Dict[str, str] = {"reference/pose": "position", "reference/twist": "velocity"}


#: Largest accepted deviation of a set-point quaternion's norm from 1 (as for odom).
SETPOINT_QUATERNION_TOL = 1e-3


def _frame_kind(frame_id: str, base: str, suffixes: Sequence[str], what: str) -> Tuple[Optional[bool], str]:
    """(True for ``base + suffix``, False for ``base``, None otherwise; the reason's detail)."""
    if frame_id == base:
        return False, ""
    if frame_id in [base + x for x in suffixes]:
        return True, ""
    options = " or ".join(repr(base + x) for x in suffixes)
    return None, f"frame_id {frame_id!r}; expected {base!r} ({what}) or {options}"


def pose_setpoint(msg, world_frame_id: str) -> Tuple[Optional[np.ndarray], str, str]:
    """(η6 = (x_N, y_E, z_D, φ, θ, ψ), "", "") of a PoseStamped set-point, or (None, reason, detail).

    ``header.frame_id`` must be ``world_frame_id`` (ENU, REP-103) or ``world_frame_id + "_ned"`` (NED
    with an FRD attitude); reasons: ``non_finite``, ``wrong_frame``, ``bad_quaternion``. The header
    stamp is not checked (``ros2 topic pub`` leaves it zero).
    """
    p, q = msg.pose.position, msg.pose.orientation
    position, quat = (p.x, p.y, p.z), (q.x, q.y, q.z, q.w)
    if not all(np.isfinite(position + quat)):
        return None, "non_finite", ""
    ned, detail = _frame_kind(msg.header.frame_id, world_frame_id, (NED_SUFFIX,), "ENU")
    if ned is None:
        return None, "wrong_frame", detail
    norm = math.hypot(*quat)                 # no overflow for huge components (then |q| is huge, not inf)
    if abs(norm - 1.0) > SETPOINT_QUATERNION_TOL:
        return None, "bad_quaternion", f"|q| = {norm:.6g}, not a unit quaternion"
    return pose_ned_from_ros(position, quat, ned=ned), "", ""


def twist_setpoint(msg, body_frame_id: str) -> Tuple[Optional[np.ndarray], str, str]:
    """(ν6 = (u, v, w, p, q, r) in FRD, "", "") of a TwistStamped set-point, or (None, reason, detail).

    ``header.frame_id`` must be ``body_frame_id`` (FLU, REP-103) or ``body_frame_id + "_frd"`` / ``"_fsd"``;
    reasons: ``non_finite``, ``wrong_frame``.
    """
    lin, ang = msg.twist.linear, msg.twist.angular
    linear, angular = (lin.x, lin.y, lin.z), (ang.x, ang.y, ang.z)
    if not all(np.isfinite(linear + angular)):
        return None, "non_finite", ""
    frd, detail = _frame_kind(msg.header.frame_id, body_frame_id, FRD_SUFFIXES, "FLU")
    if frd is None:
        return None, "wrong_frame", detail
    return twist_frd_from_ros(linear, angular, frd=frd), "", ""


def odom_values(msg) -> tuple:
    """Every number of an Odometry the controller uses or checks: position, quaternion, twist."""
    p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w, t.linear.x, t.linear.y, t.linear.z,
            t.angular.x, t.angular.y, t.angular.z)


def quaternion_norm_error(msg) -> float:
    """|‖q‖ − 1| of an Odometry's orientation."""
    q = msg.pose.pose.orientation
    return abs((q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) ** 0.5 - 1.0)


def odom_planar(msg) -> Tuple[Tuple[float, float, float], Tuple[float, float, float]]:
    """An Odometry's planar pose (x, y, yaw) in its ENU frame and twist (v_x, v_y, ω_z) in FLU."""
    p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    return ((float(p.x), float(p.y), quaternion_to_yaw((q.x, q.y, q.z, q.w))),
            (float(t.linear.x), float(t.linear.y), float(t.angular.z)))


def odom_state(msg) -> Tuple[np.ndarray, np.ndarray]:
    """An Odometry's full pose (x, y, z, q_x, q_y, q_z, q_w) in ENU and twist (6,) in FLU
    (:class:`~..vehicles.frames.SpatialState` layouts; :meth:`~..vehicles.VehicleFrames.from_ros` takes the planar
    part for planar vehicles, the same numbers as :func:`odom_planar`).
    """
    p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    return (np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], float),
            np.array([t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z], float))


def accel_state(msg) -> np.ndarray:
    """An AccelStamped's full (a_x, a_y, a_z, α_x, α_y, α_z) in FLU."""
    return np.array(accel_values(msg), float)


def accel_values(msg) -> tuple:
    a = msg.accel
    return (a.linear.x, a.linear.y, a.linear.z, a.angular.x, a.angular.y, a.angular.z)


def accel_planar(msg) -> Tuple[float, float, float]:
    """An AccelStamped's planar (a_x, a_y, α_z) in FLU."""
    a = msg.accel
    return (float(a.linear.x), float(a.linear.y), float(a.angular.z))


def by_name(names: Sequence[str], values: Sequence[float], wanted: Sequence[str]) -> List[float]:
    """The values of ``wanted`` from parallel ``names`` / ``values`` (a JointState's name / position).

    Raises:
        ValueError: the lengths differ.
        KeyError: a wanted name is missing (the message names the missing ones).
    """
    if len(values) != len(names):
        raise ValueError(f"{len(names)} names but {len(values)} values")
    index = {n: i for i, n in enumerate(names)}
    missing = [w for w in wanted if w not in index]
    if missing:
        raise KeyError(", ".join(missing))
    return [float(values[index[w]]) for w in wanted]


#: Controller-state groups: (prefix, "dof" or "act"), in the order they are packed.
STATE_FIELDS = (("setpoint", "dof"), ("x_d", "dof"), ("x_d_dot", "dof"), ("error", "dof"), ("eta_tilde", "dof"),
                ("u_d", "act"), ("u_tilde", "act"))


STATE_AGE = "state_age_s"
#: Controller-state values after ``state_age_s``: each estimate group's learning status code of the step
#: (:mod:`~marine_adaptive_control.core.learning_status`), then 1 while the reference moves, else 0.
LEARNING_STATE = ("learning/theta", "learning/T", "reference_moving")


def estimate_names(vehicle) -> List[str]:
    """Names of θ̂ then T̂ (the vehicle's parameter and time-constant names)."""
    return list(vehicle.parameter_names) + list(vehicle.time_constant_names)


def state_names(vehicle) -> List[str]:
    """Names of the controller-state values: ``<field>/<dof or actuator>`` then ``state_age_s``."""
    groups = {"dof": vehicle.dof_names, "act": vehicle.actuator_names}
    return [f"{key}/{x}" for key, group in STATE_FIELDS for x in groups[group]] + [STATE_AGE]
