"""``controller`` node: the sampled cascaded adaptive controller (Theorem 1 or 2) at ``sample_rate_hz``.

Topics (relative names; REP-103 frames, see :mod:`marine_adaptive_control.frames`):

=======================  ============================  =====================================================
topic                    type                          content
=======================  ============================  =====================================================
``odom`` (sub)           nav_msgs/Odometry             η from the pose (ENU), v from the twist (FLU body)
``accel`` (sub)          geometry_msgs/AccelStamped    v̇ (FLU body)
``joint_states`` (sub)   sensor_msgs/JointState        actuator states u, matched by joint name
``reference/speed``      std_msgs/Float64              surge speed set-point [m/s] (velocity mode; ``rov_surge``,
(sub)                                                  ``vessel_3dof``)
``reference/heading``    std_msgs/Float64              heading set-point [rad] as a REP-103 ENU yaw (from east,
(sub)                                                  anticlockwise; compass c° is yaw = π/2 − radians(c)) (position
                                                       mode; ``nomoto_ship``, ``vessel_3dof``)
``reference/yaw_rate``   std_msgs/Float64              yaw-rate set-point [rad/s] about the FLU z axis (up; a
(sub)                                                  starboard turn is negative) (velocity mode; ``nomoto_ship``,
                                                       ``vessel_3dof``)
``u_c`` (pub)            std_msgs/Float64MultiArray    commanded actuator inputs, ``layout.dim[0].label`` = the
                                                       actuator names, comma-separated, in the order of ``data``
                                                       (the ros2_control forward-command convention)
``estimates`` (pub)      sensor_msgs/JointState        θ̂ and T̂: ``name`` = parameter names (``m``, ``d0``, ``T``),
                                                       ``position`` = their values used for this sample's u_c,
                                                       ``header.stamp`` = the control time
``controller_state``     sensor_msgs/JointState        what the law computed at that sample, by name, in the
(pub)                                                  core's NED/FRD convention: ``setpoint/<dof>``,
                                                       ``x_d/<dof>``, ``x_d_dot/<dof>`` (desired trajectory),
                                                       ``error/<dof>`` (ṽ or s), ``eta_tilde/<dof>``,
                                                       ``u_d/<actuator>``, ``u_tilde/<actuator>``, and
                                                       ``state_age_s`` (control time − stamp of the odom used)
=======================  ============================  =====================================================

Why JointState for the estimates: it is the common_interfaces type that carries *named* values with a
stamp (``ros2 topic echo`` shows name and value side by side; PlotJuggler and Foxglove plot each
``position[name]`` series by its name), and its variable length fits every vehicle (3 values for the
examples, 11 for the 3-DOF vessel). Float64MultiArray would lose the names and the stamp.

Set-points: until a set-point arrives, each component holds the value measured at the first control
step (the vehicle keeps its speed / heading); a component a mode does not control (e.g. a speed in
position mode) is rejected and counted. Each set-point topic has two subscriptions (see
``_common.REFERENCE_SUB_QOS_*``): a reliable volatile one, which matches ``ros2 topic pub``'s default
(reliable, volatile) and transient-local publishers alike, and a reliable transient-local one, which
also receives the latched value of a transient-local publisher started before the controller. A
message seen on both is applied twice with the same value (harmless; counted as a duplicate when the
source stamps agree). Best-effort set-point publishers are not matched (a set-point must arrive).

Loop: a timer at ``sample_rate_hz`` on the node clock. On each tick the newest odom, accel and
joint_states (each validated on arrival: finite values, unit quaternion, every actuator named) go
through :meth:`SampledController.step`; its u_c is published. Until the first full set of measurements
has arrived nothing is published. If any measurement is older than ``measurement_timeout_s``, the
controller publishes a neutral command (zeros), stops adapting, and restarts its reference model from
the measured state once measurements are fresh again. Messages with non-finite values, values beyond
``measurement_limit``, the wrong size, a malformed stamp (nanosec ≥ 1e9) or a stamp more than
``measurement_timeout_s`` away from the node clock (wall-clock mode; an all-zero stamp counts as
unstamped and is accepted) are rejected and counted by reason; a rejected message never refreshes
the timeout, so no NaN reaches the law or the command and garbage cannot keep a stale loop alive.

Set-point source (``setpoint_source``): ``topics`` (the default, above) or ``schedule``: the offline
schedule of the settings (``reference.schedule_*``), evaluated at the controller's own time k h.

Simulated-time lockstep (``lockstep: true``, with the simulator's ``lockstep: true``): no timer; the
controller steps once for each new stamp on which odom, accel and joint_states agree (the simulator
publishes them together at t_k) and answers with exactly one u_c; a repeated stamp gets no second
answer. Measurements are then subscribed reliably, and u_c and the estimates published with a deep
queue. ``lockstep_wait_subscribers: N`` holds the first answer until N subscribers (a recorder, a test
probe) are matched on ``estimates``, so they see the run from t = 0 (the simulator re-sends the first
state until answered). With ``setpoint_source: schedule`` this is the
offline closed loop of ``reproduce``, over DDS and deterministic.

Parameters: every RunSettings field (``gains.*`` can be changed while running), plus
``measurement_timeout_s``, ``setpoint_source`` and ``lockstep``.
"""

from __future__ import annotations

import json
import math
import os
import time

import numpy as np
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from .. import examples
from ..frames import VehicleFrames, quaternion_to_yaw, yaw_enu_to_heading_ned
from ..ros_params import SettingsParameters, declare_extra
from ._common import (LOCKSTEP_QOS, MEASUREMENT_SUB_QOS, QUATERNION_NORM_TOL, REFERENCE_SUB_QOS_LATCHED,
                      REFERENCE_SUB_QOS_VOLATILE, STREAM_QOS, RejectCounter, all_finite, run_node)

#: Set-point topics: name → (mode it serves, DOF name it sets, conversion ROS value → core value).
REFERENCE_TOPICS = {
    "reference/speed": ("velocity", "surge", float),
    "reference/yaw_rate": ("velocity", "yaw", lambda w: -float(w)),                     # FLU z → FRD r
    "reference/heading": ("position", "yaw", lambda yaw: float(yaw_enu_to_heading_ned(yaw))),  # ENU → ψ
}


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class ControllerNode(Node):
    NODE_NAME = "controller"

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.params = SettingsParameters(self, live=("gains.",), on_change=self._on_settings_change)
        self.measurement_timeout_s = float(declare_extra(
            self, "measurement_timeout_s", 0.5, "largest age of the newest odom, accel and joint_states; older "
            "measurements make the controller command zeros and stop adapting", "s", 0.01, 60.0))
        self.setpoint_source = declare_extra(
            self, "setpoint_source", "topics", "where set-points come from: the reference/* topics, or the "
            "offline schedule of the settings (reference.schedule_*) at the controller's time k h",
            choices=("topics", "schedule"))
        self.lockstep = bool(declare_extra(
            self, "lockstep", False, "simulated time: step once per new measurement stamp instead of on a "
            "timer (the simulator needs lockstep: true too)"))
        self.state_file = declare_extra(
            self, "state_file", "", "if set: θ̂ and T̂ are saved there (JSON, atomically) every second, and a "
            "restarted controller with resume: true starts from them")
        self.resume = bool(declare_extra(
            self, "resume", False, "start from the estimates in state_file (if it exists and fits this vehicle)"))
        self.measurement_limit = float(declare_extra(
            self, "measurement_limit", 1e4, "largest plausible magnitude of any measured position, velocity, "
            "acceleration or actuator value; larger ones are rejected as out of range", "", 1e-6, 1e12))
        self.lockstep_wait_subscribers = int(declare_extra(
            self, "lockstep_wait_subscribers", 0, "lockstep: number of subscribers of estimates to wait "
            "for before the first step", "", 0, 1000))
        unknown = self.params.unknown_overrides()
        if unknown:
            self.get_logger().warning(f"parameters given but not used by this node: {', '.join(unknown)}")
        s = self.params.settings
        self.settings = s
        self.ctrl = examples.make_controller(s)
        self.vehicle = self.ctrl.law.vehicle
        self._last_cmd = None                                   # last published u_c
        self._ramping = False                                   # leaving the neutral command after a stale spell
        self._last_saved = None
        self.frames = VehicleFrames(s.vehicle)
        self.estimate_names = list(self.vehicle.parameter_names) + list(self.vehicle.time_constant_names)
        if self.resume and self.state_file:
            self._load_state()
        self.actuator_label = ",".join(self.vehicle.actuator_names)
        self.rejects = RejectCounter(self.get_logger())
        self._odom = self._accel = self._joints = None          # (receive time [ns], value(s)..., stamp [ns])
        self._setpoint_base = None                              # measured v or η at the first step
        self._setpoint_overrides = {}                           # DOF index → set-point (core frame)
        self._last_ref_stamp = {}
        self._running = False                                   # stepping (fresh measurements)
        self._last_lockstep_stamp = -1
        self.schedule = examples.make_schedule(s) if self.setpoint_source == "schedule" else None
        self.steps = 0

        meas_qos = LOCKSTEP_QOS if self.lockstep else MEASUREMENT_SUB_QOS
        self.create_subscription(Odometry, "odom", self._on_odom, meas_qos)
        self.create_subscription(AccelStamped, "accel", self._on_accel, meas_qos)
        self.create_subscription(JointState, "joint_states", self._on_joints, meas_qos)
        for topic in REFERENCE_TOPICS:
            callback = self._reference_callback(topic)
            self.create_subscription(Float64, topic, callback, REFERENCE_SUB_QOS_VOLATILE)
            # A volatile publisher (ros2 topic pub's default) cannot match this one; that is expected
            # (the volatile subscription takes its messages), so rclpy's warning is replaced by a debug line.
            self.create_subscription(Float64, topic, callback, REFERENCE_SUB_QOS_LATCHED,
                                     event_callbacks=SubscriptionEventCallbacks(
                                         incompatible_qos=self._latched_incompatible(topic)))
        out_qos = LOCKSTEP_QOS if self.lockstep else STREAM_QOS
        self.pub_cmd = self.create_publisher(Float64MultiArray, "u_c", out_qos)
        self.pub_est = self.create_publisher(JointState, "estimates", out_qos)
        self.pub_state = self.create_publisher(JointState, "controller_state", out_qos)
        dofs, acts = self.vehicle.dof_names, self.vehicle.actuator_names
        self.state_names = ([f"{k}/{d}" for k in ("setpoint", "x_d", "x_d_dot", "error", "eta_tilde") for d in dofs]
                            + [f"{k}/{a}" for k in ("u_d", "u_tilde") for a in acts] + ["state_age_s"])
        self._gate_open = self.lockstep_wait_subscribers == 0
        self.timer = None if self.lockstep else self.create_timer(s.sample_time, self._tick)
        served = [t for t, (mode, dof, _) in REFERENCE_TOPICS.items()
                  if mode == s.mode and dof in self.vehicle.dof_names]
        if self.schedule is not None:
            served = "the settings' schedule"
        self.get_logger().info(
            f"{s.law} law, {s.mode} mode, {s.vehicle} at {s.sample_rate_hz:g} Hz; set-points on {served or 'none'}; "
            f"u_c = [{self.actuator_label}]; estimates {self.estimate_names}")

    # -- parameters ---------------------------------------------------------------------------
    def _on_settings_change(self, settings, names):
        self.ctrl.law.gains = self.params.resolved.gains   # only gains.* are live; validated by resolve
        self.settings = settings
        self.get_logger().info(f"applied {', '.join(names)}")

    # -- measurements -----------------------------------------------------------------------------
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _bad(self, topic, header, values) -> bool:
        """Reject (and count) a measurement that is non-finite, out of range or badly stamped.

        A rejected message never reaches the law and never refreshes the measurement timeout.
        """
        if not all_finite(values):
            self.rejects.reject(topic, "non_finite")
            return True
        if any(abs(x) > self.measurement_limit for x in values):
            self.rejects.reject(topic, "out_of_range", f"a value exceeds measurement_limit {self.measurement_limit:g}")
            return True
        st = header.stamp
        if st.nanosec >= 1_000_000_000 or st.sec < 0:
            self.rejects.reject(topic, "bad_stamp", "nanosec ≥ 1e9 or negative seconds")
            return True
        if not self.lockstep and (st.sec or st.nanosec):
            age = (self._now_ns() - _stamp_ns(st)) * 1e-9
            if age > self.measurement_timeout_s or age < -self.measurement_timeout_s:
                self.rejects.reject(topic, "bad_stamp", f"stamp {age:+.3f} s from now (timeout "
                                    f"{self.measurement_timeout_s:g} s)")
                return True
        return False

    def _on_odom(self, msg: Odometry):
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        t = msg.twist.twist
        values = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, t.linear.x, t.linear.y, t.linear.z,
                  t.angular.x, t.angular.y, t.angular.z)
        if self._bad("odom", msg.header, values):
            return
        if abs(math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) - 1.0) > QUATERNION_NORM_TOL:
            self.rejects.reject("odom", "bad_quaternion", "orientation is not a unit quaternion")
            return
        pose = (p.x, p.y, quaternion_to_yaw((q.x, q.y, q.z, q.w)))
        twist = (t.linear.x, t.linear.y, t.angular.z)
        self._odom = (self._now_ns(), pose, twist, _stamp_ns(msg.header.stamp))
        self._lockstep_try()

    def _on_accel(self, msg: AccelStamped):
        a = msg.accel
        values = (a.linear.x, a.linear.y, a.linear.z, a.angular.x, a.angular.y, a.angular.z)
        if self._bad("accel", msg.header, values):
            return
        self._accel = (self._now_ns(), (a.linear.x, a.linear.y, a.angular.z), _stamp_ns(msg.header.stamp))
        self._lockstep_try()

    def _on_joints(self, msg: JointState):
        if len(msg.position) != len(msg.name):
            self.rejects.reject("joint_states", "wrong_size",
                                f"{len(msg.name)} names but {len(msg.position)} positions")
            return
        index = {name: i for i, name in enumerate(msg.name)}
        missing = [a for a in self.vehicle.actuator_names if a not in index]
        if missing:
            self.rejects.reject("joint_states", "missing_joint", f"no joint named {', '.join(missing)}")
            return
        u = [msg.position[index[a]] for a in self.vehicle.actuator_names]
        if self._bad("joint_states", msg.header, u):
            return
        self._joints = (self._now_ns(), np.array(u, float), _stamp_ns(msg.header.stamp))
        self._lockstep_try()

    # -- set-points ----------------------------------------------------------------------------------
    def _reference_callback(self, topic):
        mode, dof, convert = REFERENCE_TOPICS[topic]

        def callback(msg: Float64, info):
            if not math.isfinite(msg.data):
                self.rejects.reject(topic, "non_finite")
                return
            if mode != self.settings.mode or dof not in self.vehicle.dof_names:
                self.rejects.reject(topic, "unused_in_mode",
                                    f"{self.settings.vehicle} in {self.settings.mode} mode does not use it")
                return
            stamp = info.get("source_timestamp") if isinstance(info, dict) else None
            if stamp is not None and self._last_ref_stamp.get(topic) == (stamp, msg.data):
                return   # the same sample through the second subscription
            self._last_ref_stamp[topic] = (stamp, msg.data)
            idx = self.vehicle.dof_names.index(dof)
            value = convert(msg.data)
            if self._setpoint_overrides.get(idx) != value:
                self.get_logger().info(f"{topic}: set-point {msg.data:g}")
            self._setpoint_overrides[idx] = value

        return callback

    def _latched_incompatible(self, topic):
        def callback(event):
            self.get_logger().debug(f"{topic}: a volatile publisher does not match the transient-local "
                                    "subscription (expected; the volatile subscription receives it)")
        return callback

    def setpoint(self) -> np.ndarray:
        if self.schedule is not None:
            return self.schedule(self.steps * self.ctrl.h)   # t_k = k h, as the offline runner computes it
        sp = self._setpoint_base.copy()
        for idx, value in self._setpoint_overrides.items():
            sp[idx] = value
        return sp

    # -- control loop ----------------------------------------------------------------------------
    def _fresh(self, now_ns) -> bool:
        limit = self.measurement_timeout_s * 1e9
        return all(now_ns - m[0] <= limit for m in (self._odom, self._accel, self._joints))

    # -- saved estimates ---------------------------------------------------------------------------
    def _load_state(self):
        try:
            with open(self.state_file) as f:
                data = json.load(f)
            names = self.estimate_names
            values = [float(data["estimates"][k]) for k in names]
            if data.get("vehicle") != self.settings.vehicle:
                raise ValueError(f"saved for vehicle {data.get('vehicle')!r}")
            q = self.vehicle.regressor.q
            theta, T = np.array(values[:q]), np.array(values[q:])
            if not (np.all(np.isfinite(values)) and self.ctrl.bounds.contains(theta, T)):
                raise ValueError("non-finite or outside the projection bounds")
        except FileNotFoundError:
            self.get_logger().info(f"resume: {self.state_file} does not exist yet; starting from initial_estimates")
            return
        except (OSError, ValueError, KeyError, TypeError) as exc:
            self.get_logger().warning(f"resume: ignoring {self.state_file}: {exc}")
            return
        self.ctrl.theta_hat, self.ctrl.T_hat = theta, T
        self.get_logger().info(f"resume: estimates from {self.state_file}: {dict(zip(names, values))}")

    def _save_state(self):
        now = time.monotonic()
        if not self.state_file or (self._last_saved is not None and now - self._last_saved < 1.0):
            return
        self._last_saved = now
        values = list(self.ctrl.theta_hat) + list(self.ctrl.T_hat)
        data = {"vehicle": self.settings.vehicle, "estimates": dict(zip(self.estimate_names, map(float, values))),
                "steps": self.steps}
        tmp = f"{self.state_file}.tmp"
        try:
            with open(tmp, "w") as f:
                json.dump(data, f)
            os.replace(tmp, self.state_file)
        except OSError as exc:
            self.get_logger().warning(f"cannot save the estimates to {self.state_file}: {exc}",
                                      throttle_duration_sec=10.0)

    def _publish_command(self, u_c):
        msg = Float64MultiArray()
        p = len(u_c)
        msg.layout.dim = [MultiArrayDimension(label=self.actuator_label, size=p, stride=p)]
        msg.data = [float(x) for x in u_c]
        self._last_cmd = np.array(msg.data)
        self.pub_cmd.publish(msg)

    def _publish_estimates(self, stamp, theta_hat, T_hat):
        msg = JointState()
        msg.header.stamp = stamp
        msg.name = self.estimate_names
        msg.position = [float(x) for x in theta_hat] + [float(x) for x in T_hat]
        self.pub_est.publish(msg)

    def _tick(self):
        if self._odom is None or self._accel is None or self._joints is None:
            return   # nothing to control with yet: publish nothing
        now = self.get_clock().now()
        if not self._fresh(now.nanoseconds):
            if self._running:
                self.get_logger().warning("measurements are stale: commanding zeros, adaptation stopped")
            self._running = False
            self.rejects.reject("control", "stale_measurements")
            self._publish_command(np.zeros(self.vehicle.p))
            return
        self._control(now.to_msg())

    def _lockstep_try(self):
        """Lockstep: step once when odom, accel and joint_states share a stamp not answered yet."""
        if not self.lockstep or self._odom is None or self._accel is None or self._joints is None:
            return
        stamp = self._odom[3]
        if stamp != self._accel[2] or stamp != self._joints[2] or stamp <= self._last_lockstep_stamp:
            return
        if not self._gate_open:
            if self.pub_est.get_subscription_count() < self.lockstep_wait_subscribers:
                self.get_logger().info(f"lockstep: waiting for {self.lockstep_wait_subscribers} subscriber(s) "
                                       "of estimates", throttle_duration_sec=5.0)
                return   # unanswered: the simulator publishes this state again
            self._gate_open = True
        self._last_lockstep_stamp = stamp
        self._control(Time(nanoseconds=stamp).to_msg())

    def _control(self, stamp):
        """One control step on the newest measurements; publishes u_c and the estimates used."""
        eta, v, v_dot = self.frames.from_ros(self._odom[1], self._odom[2], self._accel[1])
        u = self._joints[1]
        if self._setpoint_base is None:
            self._setpoint_base = (v if self.settings.mode == "velocity" else eta).copy()
        if not self._running:
            self.ctrl.reset_reference(v if self.settings.mode == "velocity" else eta)
            self._ramping = self._last_cmd is not None and bool(np.all(np.isfinite(self.ctrl.limits.rate)))
            self._running = True
        theta_hat, T_hat = self.ctrl.theta_hat.copy(), self.ctrl.T_hat.copy()
        sp = self.setpoint()
        try:
            out = self.ctrl.step(eta, v, v_dot, u, sp)
        except (ValueError, ArithmeticError) as exc:
            self.rejects.reject("control", type(exc).__name__, str(exc))
            self._publish_command(np.zeros(self.vehicle.p))
            return
        if not np.all(np.isfinite(out.u_c)):
            self.rejects.reject("control", "non_finite_output", "the law produced a non-finite command")
            self._publish_command(np.zeros(self.vehicle.p))
            return
        self.steps += 1
        u_c = out.u_c
        if self._ramping and self._last_cmd is not None:
            # after a stale spell: from the neutral command to the law's, no faster than the rate limit
            step = self.ctrl.limits.rate * self.ctrl.h
            u_c = self._last_cmd + np.clip(u_c - self._last_cmd, -step, step)
            self._ramping = bool(np.any(np.abs(out.u_c - u_c) > 0))
        self._publish_command(u_c)
        self._publish_estimates(stamp, theta_hat, T_hat)
        ref = self.ctrl.last_reference
        state = JointState()
        state.header.stamp = stamp
        state.name = self.state_names
        state.position = [float(x) for x in np.concatenate((sp, ref[0], ref[1], out.error, out.eta_tilde,
                                                            out.u_d, out.u_tilde))]
        state.position.append((_stamp_ns(stamp) - self._odom[3]) * 1e-9)   # age of the state used
        self.pub_state.publish(state)
        self._save_state()

    def summary(self) -> str:
        return f"control steps: {self.steps}; rejected: {self.rejects.summary()}"


def main(args=None):
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
