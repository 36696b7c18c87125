"""Message ↔ core conversions: the one place that knows how the core's vectors travel as ROS messages.

Used by every node, by replay and by the log report, so a topic's convention is written once:

* **frames**: odom / accel read as (and built from) the planar REP-103 ENU/FLU state that
  :class:`~..vehicles.VehicleFrames` converts to and from the core's NED/FRD (η, v, v̇) (its math;
  nothing is converted here by hand);
* **set-point topics** (:data:`SETPOINT_TOPICS`), in both directions: which topic serves which mode and
  DOF, and the value conversion ROS → core (controller, log report) and core → ROS (reference
  publisher);
* **pose / twist set-points** (:data:`VECTOR_SETPOINT_TOPICS`: ``reference/pose`` as PoseStamped,
  ``reference/twist`` as TwistStamped), checked and read as planar NED/FRD (:func:`pose_setpoint`,
  :func:`twist_setpoint`), and built (:func:`pose_message`, :func:`twist_message`);
* **outputs** other stacks expect: the commanded wrench τ = B u_c (:func:`wrench_message`) and the
  gz-sim thruster plugin's per-thruster topics (:func:`gz_thrust_topic`);
* **JointState packing** of the estimates (``name`` = parameter names) and of the controller state
  (``setpoint/<dof>``, ``x_d/<dof>``, …, ``state_age_s``), by name;
* **commands** (``u_c`` as Float64MultiArray with the actuator names in ``layout.dim[0].label``);
* **stamps** (integer nanoseconds ↔ ``builtin_interfaces/Time``) and **diagnostics**.

The readers (``*_planar``, :func:`by_name`, :func:`stamp_ns`) only read attributes, so they work on
rclpy messages and on the objects ``mcap_ros2`` decodes alike; the builders import their message
class when called. The readers and the layouts (topic tables, field order) live in the logs layer,
:mod:`..logs.message_layouts`, so the log tools read logs without this ROS layer; they are re-exported here.
No rclpy node machinery here.
"""

from __future__ import annotations

from typing import List, Optional, Sequence, Tuple, Union

import numpy as np

from ..logs.message_layouts import (  # noqa: F401  (re-exported: the nodes read every layout here)
    LEARNING_STATE,
    NS_PER_S,
    SETPOINT_QUATERNION_TOL,
    SETPOINT_TOPICS,
    STATE_AGE,
    STATE_FIELDS,
    VECTOR_SETPOINT_TOPICS,
    SetpointTopic,
    accel_planar,
    accel_state,
    accel_values,
    by_name,
    estimate_names,
    odom_planar,
    odom_state,
    odom_values,
    pose_setpoint,
    quaternion_norm_error,
    served_setpoint_topics,
    stamp_ns,
    state_names,
    twist_setpoint,
)
from ..vehicles.frames import PlanarState, SpatialState, yaw_to_quaternion

# -- stamps -------------------------------------------------------------------------------------------


def stamp_msg(ns: int):
    """Integer nanoseconds (≥ 0) as a ``builtin_interfaces/Time``."""
    from builtin_interfaces.msg import Time

    ns = int(ns)
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


# -- set-point topics -----------------------------------------------------------------------------------


# -- pose and twist set-points ----------------------------------------------------------------------


def _full_pose(pose) -> np.ndarray:
    """(x, y, z, q_x, q_y, q_z, q_w) of a planar (x, y, yaw) or full ENU pose."""
    pose = np.asarray(pose, float).reshape(-1)
    if pose.shape == (3,):
        return np.concatenate(([pose[0], pose[1], 0.0], yaw_to_quaternion(pose[2])))
    return pose.reshape(7)


def _full_body(vec) -> np.ndarray:
    """(x, y, z, ω_x, ω_y, ω_z) of a planar (x, y, ω_z) or full FLU body vector."""
    vec = np.asarray(vec, float).reshape(-1)
    return np.array([vec[0], vec[1], 0.0, 0.0, 0.0, vec[2]]) if vec.shape == (3,) else vec.reshape(6)


def pose_message(stamp, frame_id: str, pose):
    """A PoseStamped in ``frame_id`` of a planar ENU pose (x, y, yaw) (z = 0, a pure-yaw quaternion) or
    a full one (x, y, z, q_x, q_y, q_z, q_w).
    """
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = (float(c) for c in _full_pose(pose))
    return msg


def twist_message(stamp, frame_id: str, twist):
    """A TwistStamped in ``frame_id`` of a planar FLU twist (v_x, v_y, ω_z) or a full one (6,)."""
    from geometry_msgs.msg import TwistStamped

    msg = TwistStamped()
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    t = msg.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = (float(c) for c in _full_body(twist))
    return msg


# -- outputs: wrench and per-thruster commands ------------------------------------------------------

def wrench_message(stamp, frame_id: str, force, torque):
    """A WrenchStamped of ``force`` (3,) [N] and ``torque`` (3,) [N·m] in the body frame ``frame_id``."""
    from geometry_msgs.msg import WrenchStamped

    msg = WrenchStamped()
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    w = msg.wrench
    w.force.x, w.force.y, w.force.z = (float(c) for c in force)
    w.torque.x, w.torque.y, w.torque.z = (float(c) for c in torque)
    return msg


def gz_thrust_topic(model: str, joint: str) -> str:
    """The gz-sim Thruster system's command topic of one thruster: ``/model/<model>/joint/<joint>/cmd_thrust``.

    The system subscribes to ``"/model/" + ns + "/joint/" + jointName + "/cmd_thrust"`` (gz.msgs.Double,
    thrust in N), ``ns`` being its ``<namespace>`` or else the model's name (gazebosim/gz-sim,
    ``src/systems/thruster/Thruster.cc``, ``Thruster::Configure``).
    """
    return f"/model/{model}/joint/{joint}/cmd_thrust"


# -- measurements -------------------------------------------------------------------------------------


def measurement_messages(state: Union[PlanarState, SpatialState], u, u_dot, stamp, frame_id: str,
                         child_frame_id: str, joint_names: Sequence[str], joint_frame_id: str):
    """(Odometry, AccelStamped, JointState) of one planar or 6-DOF state and actuator state, all stamped ``stamp``.

    The pose is in ``frame_id`` (ENU), twist and acceleration in ``child_frame_id`` (FLU); the joint
    states (position u, velocity u̇) carry ``joint_frame_id``; covariances are 0.
    """
    from geometry_msgs.msg import AccelStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    odom = Odometry()
    odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, frame_id, child_frame_id
    acc = AccelStamped()
    acc.header.stamp, acc.header.frame_id = stamp, child_frame_id
    if isinstance(state, SpatialState):   # 6 DOF: every component (frames.SpatialState)
        p, o, t = odom.pose.pose.position, odom.pose.pose.orientation, odom.twist.twist
        p.x, p.y, p.z, o.x, o.y, o.z, o.w = (float(c) for c in state.pose)
        t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = (float(c) for c in state.twist)
        a = acc.accel
        a.linear.x, a.linear.y, a.linear.z, a.angular.x, a.angular.y, a.angular.z = (float(c) for c in state.accel)
    else:
        odom.pose.pose.position.x, odom.pose.pose.position.y = float(state.pose[0]), float(state.pose[1])
        o = odom.pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in yaw_to_quaternion(state.pose[2]))
        odom.twist.twist.linear.x, odom.twist.twist.linear.y = float(state.twist[0]), float(state.twist[1])
        odom.twist.twist.angular.z = float(state.twist[2])
        acc.accel.linear.x, acc.accel.linear.y = float(state.accel[0]), float(state.accel[1])
        acc.accel.angular.z = float(state.accel[2])
    js = JointState()
    js.header.stamp, js.header.frame_id = stamp, joint_frame_id
    js.name = list(joint_names)
    js.position = [float(x) for x in u]
    js.velocity = [float(x) for x in u_dot]
    return odom, acc, js


# -- sensor samples (non-ideal sensor profiles) ----------------------------------------------------------

#: covariance[0] of a block a message does not carry (sensor_msgs/Imu's "no estimate" convention, used on
#: odom too: a pose-only or twist-only sample of a sensor with its own rate)
NOT_IN_MESSAGE = -1.0
#: Rows/columns of planar x, y, yaw in a 6×6 pose/twist covariance (x, y, z, rot x, rot y, rot z).
_COV6 = (0, 1, 5)
#: Which topic carries each measured quantity of a sensor profile (see :func:`sensor_topic`).
ODOM, IMU, ACCEL, JOINTS = "odom", "imu", "accel", "joint_states"


def sensor_topic(frames, quantity: str) -> str:
    """The topic a sensor of ``quantity`` (``eta``, ``v``, ``v_dot``, ``u``) publishes on.

    η is the odom pose and v the odom twist (a navigation sensor: DVL, compass, gyro as fused
    odometry), u the joint_states positions; v̇ goes in the IMU's linear acceleration when the
    vehicle's accelerations are all linear (the ROV's surge), otherwise (an angular acceleration,
    which no IMU field carries) on the ``accel`` topic.
    """
    if quantity != "v_dot":
        return {"eta": ODOM, "v": ODOM, "u": JOINTS}[quantity]
    n = frames.embedding.n
    angular = any(abs(frames.to_ros(np.zeros(n), np.zeros(n), e).accel[2]) > 0 for e in np.eye(n))
    return ACCEL if angular else IMU


def planar_covariance(frames, block: str, variances) -> np.ndarray:
    """The planar (x, y, yaw) covariance (3, 3) of the ``block`` (``pose``, ``twist``, ``accel``) of a
    sample whose core components have ``variances`` (n,): A diag(σ²) Aᵀ with A the (linear) map of
    :meth:`~..vehicles.VehicleFrames.to_ros` from the core vector to that block.
    """
    n = frames.embedding.n
    z = np.zeros(n)

    def part(i):
        args = [z, z, z]
        args[("pose", "twist", "accel").index(block)] = np.eye(n)[i] if i >= 0 else z
        return np.asarray(getattr(frames.to_ros(*args), block), float)

    base = part(-1)
    A = np.column_stack([part(i) - base for i in range(n)])
    return A @ np.diag(np.asarray(variances, float).reshape(n)) @ A.T


def _cov6(planar3) -> List[float]:
    c = np.zeros((6, 6))
    c[np.ix_(_COV6, _COV6)] = planar3
    return [float(x) for x in c.reshape(-1)]


def odom_sample(stamp, frame_id: str, child_frame_id: str, pose=None, pose_cov=None, twist=None, twist_cov=None):
    """An Odometry carrying a pose sample and/or a twist sample (planar, ROS frames) with their
    covariances (3, 3) planar; a block without a sample has zeros and covariance[0] = :data:`NOT_IN_MESSAGE`.
    """
    from nav_msgs.msg import Odometry

    odom = Odometry()
    odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, frame_id, child_frame_id
    odom.pose.pose.orientation.w = 1.0
    if pose is None:
        odom.pose.covariance[0] = NOT_IN_MESSAGE
    else:
        odom.pose.pose.position.x, odom.pose.pose.position.y = float(pose[0]), float(pose[1])
        o = odom.pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in yaw_to_quaternion(pose[2]))
        odom.pose.covariance = _cov6(pose_cov)
    if twist is None:
        odom.twist.covariance[0] = NOT_IN_MESSAGE
    else:
        t = odom.twist.twist
        t.linear.x, t.linear.y, t.angular.z = float(twist[0]), float(twist[1]), float(twist[2])
        odom.twist.covariance = _cov6(twist_cov)
    return odom


def odom_samples(msg):
    """(pose or None, twist or None) of an Odometry: the planar blocks it carries (see :func:`odom_sample`)."""
    pose, twist = odom_planar(msg)
    return (None if msg.pose.covariance[0] == NOT_IN_MESSAGE else pose,
            None if msg.twist.covariance[0] == NOT_IN_MESSAGE else twist)


def imu_sample(stamp, frame_id: str, accel, accel_cov):
    """A sensor_msgs/Imu with the planar linear acceleration (a_x, a_y) of ``accel`` and its covariance
    (from the planar (3, 3)); orientation and angular velocity not measured (covariance[0] = −1).
    """
    from sensor_msgs.msg import Imu

    imu = Imu()
    imu.header.stamp, imu.header.frame_id = stamp, frame_id
    imu.orientation.w = 1.0
    imu.orientation_covariance[0] = NOT_IN_MESSAGE
    imu.angular_velocity_covariance[0] = NOT_IN_MESSAGE
    imu.linear_acceleration.x, imu.linear_acceleration.y = float(accel[0]), float(accel[1])
    c = np.zeros((3, 3))
    c[:2, :2] = np.asarray(accel_cov, float)[:2, :2]
    imu.linear_acceleration_covariance = [float(x) for x in c.reshape(-1)]
    return imu


def imu_values(msg) -> tuple:
    a, w = msg.linear_acceleration, msg.angular_velocity
    return (a.x, a.y, a.z, w.x, w.y, w.z)


def imu_accel_planar(msg) -> Optional[Tuple[float, float, float]]:
    """An Imu's planar acceleration (a_x, a_y, 0) in FLU, or None when it carries none."""
    if msg.linear_acceleration_covariance[0] == NOT_IN_MESSAGE:
        return None
    a = msg.linear_acceleration
    return (float(a.x), float(a.y), 0.0)


def accel_sample(stamp, frame_id: str, accel):
    """An AccelStamped of the planar acceleration (a_x, a_y, α_z) (FLU) of one sample (no covariance field)."""
    from geometry_msgs.msg import AccelStamped

    acc = AccelStamped()
    acc.header.stamp, acc.header.frame_id = stamp, frame_id
    acc.accel.linear.x, acc.accel.linear.y = float(accel[0]), float(accel[1])
    acc.accel.angular.z = float(accel[2])
    return acc


def joint_sample(stamp, frame_id: str, joint_names: Sequence[str], u):
    """A JointState with the actuator feedback sample u as ``position`` (no velocity: not measured)."""
    from sensor_msgs.msg import JointState

    js = JointState()
    js.header.stamp, js.header.frame_id = stamp, frame_id
    js.name = list(joint_names)
    js.position = [float(x) for x in u]
    return js


# -- commands -----------------------------------------------------------------------------------------

def command_message(u_c, actuator_names: Sequence[str]):
    """u_c as Float64MultiArray, ``layout.dim[0].label`` = the actuator names, comma-separated."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    p = len(u_c)
    msg.layout.dim = [MultiArrayDimension(label=",".join(actuator_names), size=p, stride=p)]
    msg.data = [float(x) for x in u_c]
    return msg


def command_from_message(msg, actuator_names: Sequence[str]) -> Tuple[Optional[np.ndarray], str, str]:
    """(u_c, "", "") of a command, or (None, reason, detail) when it is unusable."""
    data = [float(x) for x in msg.data]
    p = len(actuator_names)
    if len(data) != p:
        return None, "wrong_size", f"expected {p} values, got {len(data)}"
    if not all(np.isfinite(data)):
        return None, "non_finite", ""
    if msg.layout.dim and msg.layout.dim[0].label:
        names = tuple(x.strip() for x in msg.layout.dim[0].label.split(","))
        if names != tuple(actuator_names):
            return None, "wrong_names", f"expected {','.join(actuator_names)}, got {msg.layout.dim[0].label}"
    return np.array(data, float), "", ""


# -- estimates and controller state (JointState by name) ------------------------------------------


def named_values_message(stamp, names: Sequence[str], values: Sequence[float]):
    """A JointState carrying ``values`` as ``position`` by ``name`` (estimates, controller state)."""
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(x) for x in values]
    return msg


# -- diagnostics ----------------------------------------------------------------------------------

def diagnostic_array(stamp, statuses):
    """A DiagnosticArray of ``statuses``: (name, hardware_id, level, message, {key: value})."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    arr = DiagnosticArray()
    arr.header.stamp = stamp
    for name, hw, level, message, values in statuses:
        arr.status.append(DiagnosticStatus(level=bytes([int(level)]), name=name, hardware_id=hw, message=message,
                                           values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()]))
    return arr
