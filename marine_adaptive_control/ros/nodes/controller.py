"""``controller`` node: the sampled cascaded adaptive controller (Theorem 1 or 2) at ``sample_rate_hz``.

Topics (relative names; REP-103 frames, see :mod:`marine_adaptive_control.vehicles.frames`):

=======================  ============================  =====================================================
topic                    type                          content
=======================  ============================  =====================================================
``odom`` (sub)           nav_msgs/Odometry             η from the pose (ENU), v from the twist (FLU body)
``accel`` (sub)          geometry_msgs/AccelStamped    v̇ (FLU body); optional with every profile (without it or
                                                       ``imu``: the model's v̇)
``imu`` (sub)            sensor_msgs/Imu               v̇ of surge and sway from ``linear_acceleration`` (FLU
                                                       body, gravity removed; planar vehicles), optional; a
                                                       sensor profile prefers it to ``accel`` once it has
                                                       delivered one, ``sensors: ideal`` takes ``accel`` first
``joint_states`` (sub)   sensor_msgs/JointState        actuator states u, matched by joint name
``reference/speed``      std_msgs/Float64              surge speed set-point [m/s] (velocity mode; ``rov_surge``,
(sub)                                                  ``vessel_3dof``)
``reference/heading``    std_msgs/Float64              heading set-point [rad] as a REP-103 ENU yaw (from east,
(sub)                                                  anticlockwise; compass c° is yaw = π/2 − radians(c)) (position
                                                       mode; ``nomoto_ship``, ``vessel_3dof``)
``reference/yaw_rate``   std_msgs/Float64              yaw-rate set-point [rad/s] about the FLU z axis (up; a
(sub)                                                  starboard turn is negative) (velocity mode; ``nomoto_ship``,
                                                       ``vessel_3dof``)
``reference/pose``       geometry_msgs/PoseStamped     pose set-point (position mode, every DOF at once): in
(sub)                                                  ``odom_frame_id`` (ENU position, attitude of the FLU body) or
                                                       ``<odom_frame_id>_ned`` (NED, FRD body); the vehicle takes
                                                       the components it has (``bluerov2_heavy``: all six; vessel:
                                                       x, y, yaw; ship: yaw; ROV: the position's projection on its
                                                       track)
``reference/twist``      geometry_msgs/TwistStamped    body-velocity set-point (velocity mode, every DOF): in
(sub)                                                  ``base_frame_id`` (FLU) or ``<base_frame_id>_frd`` (FRD)
``wrench`` (pub)         geometry_msgs/WrenchStamped   the commanded generalised force τ = B u_c of every published
                                                       u_c, in ``base_frame_id`` (FLU); DOF a vehicle lacks are 0
``/model/<m>/joint/<j>   std_msgs/Float64              with ``gz_thruster_commands``: u_c of each thruster [N] on the
/cmd_thrust`` (pub)                                    gz-sim Thruster system's topic (``gz_model_name``,
                                                       ``gz_joint_names``)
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
                                                       ``u_d/<actuator>``, ``u_tilde/<actuator>``,
                                                       ``state_age_s`` (control time − stamp of the odom used),
                                                       ``learning/theta``, ``learning/T`` (the step's learning
                                                       status codes, core/learning_status.py: 0 adapting,
                                                       1 within_dead_zone, 2 not_excited, 3 frozen_saturation,
                                                       4 frozen_rate_limit, 5 at_bound, 7 off) and
                                                       ``reference_moving`` (1 or 0)
=======================  ============================  =====================================================

Why JointState for the estimates: it is the common_interfaces type that carries *named* values with a
stamp (``ros2 topic echo`` shows name and value side by side; PlotJuggler and Foxglove plot each
``position[name]`` series by its name), and its variable length fits every vehicle (3 values for the
examples, 11 for the 3-DOF vessel). Float64MultiArray would lose the names and the stamp.

Set-points (:class:`~marine_adaptive_control.core.setpoints.HeldSetpoint`): until a set-point arrives,
each component holds the value measured at the first control step (the vehicle keeps its speed /
heading); a component a mode does not control (e.g. a speed in
position mode) is rejected and counted. A pose or twist sets every component (the last set-point
received wins per component); one with a non-finite value, another frame id or (pose) a quaternion
whose norm is off by more than 1e-3 is rejected by reason (``non_finite``, ``wrong_frame``,
``bad_quaternion``; a 6-DOF pose with a pitch within the kinematics' margin of ±90°, where J(η) is
singular: ``singular_attitude``); one (scalar or not) with a component outside the example's set-point
limits ``reference.lower`` / ``upper`` (finite in every shipped parameter file: the BlueROV2's box around
its start and between the surface and its rated depth; an angle is read modulo 2π) is refused whole as
``outside_limits``, naming the components and their limits, and the previous set-point holds;
its stamp is not checked (``ros2 topic pub`` leaves it zero). The reference model
smooths a pose or twist step as it does a scalar one. Each set-point topic has two subscriptions (see
``_common.REFERENCE_SUB_QOS_*``): a reliable volatile one, which matches ``ros2 topic pub``'s default
(reliable, volatile) and transient-local publishers alike, and a reliable transient-local one, which
also receives the latched value of a transient-local publisher started before the controller. A
message seen on both is applied twice with the same value (harmless; counted as a duplicate when the
source stamps agree). Best-effort set-point publishers are not matched (a set-point must arrive).

Loop: a timer at ``sample_rate_hz`` on the node clock. Each measurement is checked on arrival by the
supervisor (:mod:`~marine_adaptive_control.core.supervisor`; the checks, in this order): finite values
within ``measurement_limit``, a unit quaternion, every actuator named; a well-formed stamp, not
all-zero (unstamped), at most ``measurement_timeout_s`` from the node clock (wall-clock mode; the
message says "ahead … (in the future)" or "behind … (in the past)"), strictly later than the topic's
previous accepted stamp; and the frame ids of the configured source (``odom_frame_id`` for the odom
pose, ``base_frame_id`` for the odom twist and the acceleration, ``joint_states_frame_id`` for the
joint states; the simulator's frames by default). A rejected message is counted by ``topic: reason``,
warned about at most every 2 s per reason, never reaches the law and never refreshes the timeout.

Required: ``odom`` and ``joint_states``, with every profile; ``accel`` and ``imu`` are optional: a topic
that has never delivered is not stale, one that has delivered is held to the timeouts like the others
(when it stops, the controller holds and then commands neutral, as for odom). Without an acceleration
message v̇ is the model's (``core.estimation.ModelAcceleration``); ``sensors: ideal`` waits for the first
message of an acceleration topic that has a publisher, at most ``measurement_timeout_s``, before its
first step. The whole contract for an outside simulator: docs/guides/simulator-contract.md.

On each tick, by the age of the newest accepted message of each topic:

* all at most ``measurement_hold_s`` old: the newest odom, joint_states (and accel or imu, if they
  deliver) go through :meth:`SampledController.step`; its u_c is published;
* one older than ``measurement_hold_s`` (default 0.25 s = 2.5 samples at 10 Hz, a dozen missed
  simulator publications): the measurements have stopped moving, and stepping the law on them would
  only extrapolate (the reference model and the estimates would run on while the state stands
  still). The law is not stepped and the last command is held unchanged — the zero-order hold of the
  actuator model (3) — counted as ``control: hold``; when they move again, the command goes from the
  held one to the law's no faster than the actuator rate limit;
* one older than ``measurement_timeout_s``: the neutral command (zeros); adaptation stops; the
  reference model restarts from the measured state once measurements are fresh again, and the
  command returns no faster than the actuator rate limit.

Until the first full set of measurements has arrived nothing is published.

Sensor profiles (``sensors: typical`` or ``harsh``, as the simulator's; docs/guides/sensors-over-ros.md):
each sensor's samples are kept with their stamps (odom pose and twist separately: a message whose
block has covariance[0] = −1 does not carry it), and a control step at t reads, per quantity, the
mean of the samples stamped in (t − h, t] (else the newest one) and predicts it to t by its mean age
(:func:`~marine_adaptive_control.core.estimation.align_to_now`) — the offline runner's read; a stream whose
mean rate over its first :data:`RATE_SAMPLES` samples is off its profile sensor's by more than
:data:`RATE_TOLERANCE` is reported once (log, ``/diagnostics``) and read as it comes. The
controller is configured as ``reproduce --sensors`` configures it
(:func:`~marine_adaptive_control.runs.assembly.run_estimator`); a setting that profile's estimator replaces
(``adaptation.freeze_on_saturation``) is logged at start and reported in the run summary. v̇ comes from the
IMU, else from ``accel``, else (no acceleration sensor: the ship) from the model
(``core.estimation.ModelAcceleration``). In lockstep the controller steps at t_k = k h once ``/clock`` has
reached t_k and the sample of every stream due at t_k has arrived: while a stream keeps to its profile
sensor's instants and rate, that sensor's newest instant ≤ t_k — so the package's simulator's DDS run is
the offline run, sample for sample; a stream at other instants or another rate (an outside simulator), or
of a quantity the profile does not measure, is warned about once, reported on ``/diagnostics`` and
then due its next sample once its own observed period has passed since its newest one, waited for at
most :data:`STRAGGLER_WAIT_S` (wall time) after ``/clock`` reached t_k; a stream that has not brought the
profile's sample within :data:`PROFILE_WAIT_S` is taken as off the profile. v̇ is waited for only while an
acceleration topic has delivered or has a publisher.

Second state source (the default ``multiple_publishers: neutral``): a measurement topic (odom, accel,
joint_states, imu) is contested while the graph shows more than one publisher on it (counted every
second; logged with the publishing nodes and their GIDs, counted as ``<topic>: extra_publishers``) and
for a second after a message that passed every other check carried a publication sequence number at or
below that of the topic's last accepted message (the middleware numbers each publisher's messages 1, 2,
3, …: such a message is another publisher's; it is rejected as ``<topic>: second_writer``; a source
restarted after a second's silence counts afresh). This needs no graph poll: a second source that
copies the simulator's frame ids and current stamps is seen at its first message interleaved with the
simulator's (at most its first message is used, when its numbers run ahead of the simulator's).
While a topic is contested the controller commands neutral (zeros; counted as ``control:
contested``), logs why once, and says so on ``/diagnostics``; once one source remains,
the command returns at the actuator rate limit, as after a stale spell. ``multiple_publishers: warn``
is the permissive opt-in: the same reports, but the law goes on with whatever passes the frame-id and
stamp checks (then a source indistinguishable from the configured one steers the loop).
``/diagnostics`` (diagnostic_msgs/DiagnosticArray, 1 Hz) carries five statuses,
``<node>: measurement sources`` (publisher counts and nodes, rejections), ``<node>: control loop``
(fresh / hold / stale, measurement ages, steps; with real sensors also the decreasing adaptation gain γ
and the time spent adapting it falls with, docs/notes/campaign-targets.md, "The estimator's variance"),
and ``<node>: learning θ̂`` / ``<node>: learning T̂``: whether each estimate group learns
(:mod:`~marine_adaptive_control.core.learning_status`: the status of the last tick, the fraction of the last
60 s in each status, seconds since adapting; WARN, with one log line when it starts, once 30 s of reference
motion passed with learning blocked — by saturation, the rate limit, the excitation gate, a bound or stale
input — in 90 % of it; docs/guides/learning-status.md). A tick on which the law is not stepped (hold, stale,
contested, a refused sample) counts as ``stale_input``.
``<node>: model fit``: whether the vehicle fits its kind (:mod:`~marine_adaptive_control.core.model_fit`: over
the last 60 s of stepped ticks, the share of the actuator force B u the kind's best θ leaves unexplained, and
that of θ̂; WARN above 10 %: the vehicle does not fit its regressor — choose another damping form or bias,
docs/guides/your-own-vehicle.md, "Damping form and bias"). Without an acceleration sample v̇ is the difference
of v over one tick.
``<node>: actuator <name>``, one per actuator: its health (:mod:`~marine_adaptive_control.core.actuator_health`):
OK, WARN (degraded: it follows its command slower than T̂, or T̂ is at least twice the settings' time constant
with a small σ) or ERROR (failed: its state does not follow its command, or the vehicle feels no force from it;
latched until the node restarts), with T̂, σ(ln T̂), the one-step residual, the following gain, the thrust
effectiveness and the time in the status; one log line when a status changes (docs/guides/faults.md, "Actuator
health").

Set-point source (``setpoint_source``): ``topics`` (the default, above) or ``schedule``: the offline
schedule of the settings (``reference.schedule_*``), evaluated at the controller's own time k h.

Simulated-time lockstep (``lockstep: true``, with the simulator's ``lockstep: true``): no timer; the
controller steps once for each new stamp on which odom and joint_states agree (the simulator publishes them
together at t_k) — and accel or imu, while that topic has delivered or has a publisher — and answers with
exactly one u_c; a repeated stamp gets no second answer. Measurements are then subscribed reliably, and u_c
and the estimates published with a deep queue. ``lockstep_wait_subscribers: N`` holds the first answer until
N observers (a recorder, a test probe) are matched on each output, ``estimates``, ``controller_state``,
``wrench`` and ``u_c`` (there N plus the simulator), so they see the run from t = 0 (the simulator re-sends
the first state until answered). Every output, not only ``estimates``: a recorder subscribes to each topic
when its graph poll (every 0.2 s) first sees the topic's publisher, so one poll may find ``estimates`` but
not yet ``u_c``; gated on ``estimates`` alone, the lockstep loop (several hundred steps per second) then ran
ahead, and the first 60-250 commands never reached the log (seen as 170 of 401 recorded). Once matched, it
waits ``LOCKSTEP_SETTLE_S`` more, as the simulator does. With ``setpoint_source: schedule`` this is the
offline closed loop of ``reproduce``, over DDS and deterministic.

Parameters: every RunSettings field, plus ``measurement_timeout_s``, ``measurement_hold_s``,
``measurement_limit``, the expected frame ids, ``multiple_publishers``, ``setpoint_source``,
``lockstep``, ``lockstep_wait_subscribers``, ``state_file``, ``resume`` and the gz-sim thruster outputs
(``gz_thruster_commands``, ``gz_model_name``, ``gz_joint_names``). Only ``gains.*`` can change
while running, and a change is checked against the sampled loop's stability bound
(:mod:`~marine_adaptive_control.runs.live_gains`; refused with the bound's reason beyond it, without
building a controller); gains from the start-up configuration outside the bound are warned about
at start. Everything else is read-only (descriptor ``read_only``). A ``state_file`` that is a
directory or lies in a missing directory stops the node at start with the reason; with ``resume``, one
that is not a regular file (a FIFO) or is larger than ``estimates_store.MAX_FILE_BYTES`` is refused
unread with the reason, and the run starts from ``initial_estimates``; the file is read once. The gz-sim
thruster topics are global: while another node publishes on them, the controller commands zero thrust
there once and then publishes nothing on them, with the reason, until it is alone again. ``use_sim_time``
cannot change after the start either (a switch would move the clock under the stamps and the
timeout, and without ``/clock`` stop the timer): the change is refused with the reason. A set-point
change is logged at most once per second.
"""

from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray

from marine_sim.sensors import PROFILE_NAMES

from ...core import actuator_health, learning_status, model_fit
from ...core import supervisor as sv
from ...core.errors import GainError, SingularityError
from ...core.estimation import align_to_now
from ...core.setpoints import HeldSetpoint
from ...logs import estimates_store
from ...runs import assembly, examples, live_gains
from ...runs.analysis import health_monitor
from ...runs.sensor_streams import SampleWindows, expected_stamp_ns, sample_stamp_ns
from ...runs.settings import SettingsError
from ...runs.vehicle_settings import resolve
from ...vehicles import VehicleFrames
from ...vehicles import get as get_vehicle
from .. import ros_bridge as bridge
from ..ros_params import SettingsParameters, declare_extra
from ._common import (
    LOCKSTEP_QOS,
    LOCKSTEP_SETTLE_S,
    MEASUREMENT_SUB_QOS,
    QUATERNION_NORM_TOL,
    REFERENCE_SUB_QOS_LATCHED,
    REFERENCE_SUB_QOS_VOLATILE,
    STREAM_QOS,
    RejectCounter,
    apply_scheduling_priority,
    fix_use_sim_time,
    run_node,
)

#: Set-point topics (see :data:`~marine_adaptive_control.ros.ros_bridge.SETPOINT_TOPICS`).
REFERENCE_TOPICS = bridge.SETPOINT_TOPICS
#: Pose / twist set-point topics → message type (modes: :data:`.ros_bridge.VECTOR_SETPOINT_TOPICS`).
VECTOR_REFERENCE_TOPICS = {"reference/pose": PoseStamped, "reference/twist": TwistStamped}
#: Measurement topics of every profile: the required ones, and the optional acceleration ones (used once
#: they have delivered; without one, v̇ is the model's estimate).
REQUIRED_TOPICS, ACCELERATION_TOPICS = ("odom", "joint_states"), ("imu", "accel")
MEASUREMENT_TOPICS = REQUIRED_TOPICS + ACCELERATION_TOPICS
#: ``sensors: ideal``: the order the topics are reported in (logs, /diagnostics): the state's, then the IMU.
IDEAL_REPORT_ORDER = ("odom", "accel", "joint_states", "imu")
#: The windowed quantities of a sensor profile, in the order lockstep checks them.
QUANTITIES = ("eta", "v", "v_dot", "u")
#: Lockstep with a sensor profile: slack [ns] on a stream's observed period (integer-ns stamps of a rate
#: whose period is no whole number of nanoseconds alternate by 1 ns).
PERIOD_SLACK_NS = 1000
#: Lockstep with a sensor profile: wall time [s] after /clock reached t_k beyond which a stream off the
#: profile's instants that has not brought its next sample is not waited for (an irregular source).
STRAGGLER_WAIT_S = 0.5
#: Lockstep with a sensor profile: wall time [s] after /clock reached t_k beyond which a stream without its
#: sample at the profile's instant is taken as off the profile (a source slower than the profile's sensor).
PROFILE_WAIT_S = 2.0
#: Wall clock with a sensor profile: samples over which a stream's mean rate is compared with its profile
#: sensor's, and the relative difference beyond which it is reported.
RATE_SAMPLES, RATE_TOLERANCE = 50, 0.2
#: Lockstep: longest wait for the observers' acknowledgement of the first step's outputs [s]
FIRST_ACK_TIMEOUT_S = 5.0
#: Period of the publisher-count check and of /diagnostics [s] (steady clock).
DIAGNOSTICS_PERIOD_S = 1.0
#: Seconds between log lines about a set-point change (set by an outside party: rate-limited).
SETPOINT_LOG_THROTTLE_S = 1.0
#: Seconds between saves of the estimates to ``state_file``.
SAVE_PERIOD_S = 1.0


class ControllerNode(Node):
    NODE_NAME = "controller"

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self._started = False            # start-up settings: stability violations warn; live changes: refused
        self.params = SettingsParameters(self, live=("gains.",),
                                         check=lambda s: live_gains.check(s, strict=self._started),
                                         on_change=self._on_settings_change)
        self.measurement_timeout_s = float(declare_extra(
            self, "measurement_timeout_s", 0.5, "largest age of the newest odom, accel and joint_states; older "
            "measurements make the controller command zeros and stop adapting", "s", 0.01, 60.0))
        self.measurement_hold_s = float(declare_extra(
            self, "measurement_hold_s", 0.25, "age of the newest measurement beyond which the law is not "
            "stepped and the last command is held (at most measurement_timeout_s; larger values act as it)",
            "s", 0.001, 60.0))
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
            self, "lockstep_wait_subscribers", 0, "lockstep: number of observers (recorder, "
            "probe) to wait for on each of estimates, controller_state, wrench and u_c before the first step",
            "", 0, 1000))
        self.odom_frame_id = declare_extra(
            self, "odom_frame_id", "odom", "header.frame_id an odom message of the configured source carries "
            "(ENU world frame); others are rejected")
        self.base_frame_id = declare_extra(
            self, "base_frame_id", "base_link", "child_frame_id of odom and header.frame_id of accel of the "
            "configured source (FLU body frame); others are rejected")
        self.joint_states_frame_id = declare_extra(
            self, "joint_states_frame_id", "base_link", "header.frame_id of the configured source's "
            "joint_states; others are rejected")
        self.multiple_publishers = declare_extra(
            self, "multiple_publishers", "neutral", "what a second source on odom, accel or joint_states (more "
            "than one publisher on the graph, or a publication sequence that does not move forward) does: "
            "neutral (the default: command zeros until one source remains, saying why in the log and on "
            "/diagnostics) or warn (the permissive opt-in: log, count and report at ERROR, but keep controlling "
            "on whatever passes the frame-id and stamp checks)", choices=("neutral", "warn"))
        self.sensors = declare_extra(
            self, "sensors", "ideal", "measurement sensor profile (docs/guides/sensors.md): ideal reads odom and "
            "joint_states (and accel or imu, when published) as exact, simultaneous samples (the paper); "
            "typical / harsh read each sensor at its own rate (mean of the samples of the last period, aligned to "
            "now), the IMU's or accel's acceleration when there is one, and use the estimation settings of "
            "reproduce --sensors", choices=PROFILE_NAMES)
        self.gz_thruster_commands = bool(declare_extra(
            self, "gz_thruster_commands", False, "also publish each thruster's u_c as std_msgs/Float64 on the "
            "gz-sim Thruster system's /model/<gz_model_name>/joint/<joint>/cmd_thrust (vehicles with thrusters)"))
        self.gz_model_name = declare_extra(
            self, "gz_model_name", "", "gz_thruster_commands: the Gazebo model name (or the Thruster system's "
            "<namespace>); empty: the vehicle key")
        self.gz_joint_names = declare_extra(
            self, "gz_joint_names", [""], "gz_thruster_commands: the thruster joint names in actuator order; "
            "[''] (default): the actuator names")
        self.scheduling_priority = declare_extra(
            self, "scheduling_priority", "default", "default: run at the priority the process was started with; "
            "elevated: put every thread of the process under the real-time round-robin policy (SCHED_RR) at "
            "scheduling_rt_priority at start (needs CAP_SYS_NICE, e.g. root; refused: one warning and the node "
            "runs on at default priority; docs/guides/running-over-ros.md, Scheduling priority)",
            choices=("default", "elevated"))
        self.scheduling_rt_priority = int(declare_extra(
            self, "scheduling_rt_priority", 10, "scheduling_priority elevated: the SCHED_RR priority (1-49: below "
            "the kernel's threaded interrupt handlers at 50)", "", 1, 49))
        apply_scheduling_priority(self, self.scheduling_priority, self.scheduling_rt_priority)
        unknown = self.params.unknown_overrides()
        if unknown:
            self.get_logger().warning(f"parameters given but not used by this node: {', '.join(unknown)}")
        if self.state_file:
            try:
                estimates_store.check_path(self.state_file)
            except estimates_store.StoreError as exc:
                raise SettingsError(f"state_file: {exc}") from None
        s = self.params.settings
        self.settings = s
        self._init_sensors(s)   # before the controller: its estimator is the sensor profile's
        try:
            config = assembly.run_estimator(s, self.sensors)   # exactly what examples.run configures
            self.ctrl = examples.make_controller(s, config=config)
        except ValueError as exc:
            raise SettingsError(str(exc)) from None
        #: settings the sensor profile's estimator replaces (logged here, and in the run summary)
        self.replaced_settings = assembly.overridden_settings(assembly.settings_estimator(s), config, self.sensors)
        for line in self.replaced_settings:
            self.get_logger().warning(f"sensors: {line}")
        for reason in live_gains.violations(s, self.ctrl.law.gains):
            self.get_logger().warning(f"the configured gains are outside the sampled loop's stability bound: "
                                      f"{reason} (live gain changes must come within it)")
        self._started = True
        self.vehicle = self.ctrl.law.vehicle
        self.frames = VehicleFrames(s.vehicle)
        self.estimate_names = bridge.estimate_names(self.vehicle)
        self.state_names = bridge.state_names(self.vehicle) + list(bridge.LEARNING_STATE)
        self._gz_topics = self._gz_thrust_topics(s.vehicle) if self.gz_thruster_commands else []
        # a 6-DOF vehicle reads v̇ from accel only (an IMU carries no angular acceleration)
        self.acceleration_topics = ("accel",) if self.frames.spatial else ACCELERATION_TOPICS
        self.supervisor = sv.Supervisor(sv.SupervisorConfig(
            topics=REQUIRED_TOPICS, optional_topics=self.acceleration_topics,
            order=tuple(t for t in IDEAL_REPORT_ORDER if t in MEASUREMENT_TOPICS and (
                t in REQUIRED_TOPICS or t in self.acceleration_topics)) if self.windows is None else (),
            p=self.vehicle.p, h=self.ctrl.h, rate=self.ctrl.limits.rate,
            timeout_s=self.measurement_timeout_s,
            hold_after_s=min(self.measurement_hold_s, self.measurement_timeout_s),
            limit=self.measurement_limit, stamp_age_check=not self.lockstep, zero_stamp_ok=self.lockstep,
            allow_repeated_stamp=self.lockstep, exclusive_source=self.multiple_publishers == "neutral"))
        self._last_saved = None
        if self.resume and self.state_file:
            self._load_state()
        self.rejects = RejectCounter(self.get_logger())
        fix_use_sim_time(self)
        self._odom = self._accel = self._joints = None          # (receive time [ns], value(s)..., stamp [ns])
        self._imu = None          # ideal: (receive time [ns], FLU acceleration (6,) or None, stamp [ns])
        self._accel_wait_since = None   # ideal: when the first step began waiting for an advertised acceleration
        self._accel_wait_over = False
        self.setpoints = HeldSetpoint(self.vehicle.n)           # topic set-points, held on the first measurement
        self._last_ref_stamp = {}
        self._last_lockstep_stamp = -1
        self._mode = sv.WAITING
        self._gz_others = ""       # other publishers on the gz-sim thruster topics (then this node publishes none)
        self._contested = ""                                     # why the state is contested, as last logged
        self.schedule = examples.make_schedule(s) if self.setpoint_source == "schedule" else None
        self.steps = 0
        #: whether each estimate group learns (core/learning_status.py): fed every tick, on /diagnostics
        self.learning = learning_status.LearningMonitor(learning_status.LearningMonitorConfig(self.ctrl.h))
        #: whether the vehicle fits its kind (core/model_fit.py): fed every stepped tick, on /diagnostics
        self.model_fit = model_fit.ModelFitMonitor(self.ctrl.law.vehicle.regressor, self.ctrl.law.vehicle.B,
                                                   self.ctrl.h)
        #: each actuator's health (core/actuator_health.py): fed every stepped tick, on /diagnostics; the settings'
        #: time constants are the commissioned ones
        self.actuator_health = health_monitor(resolve(s), self.ctrl)

        meas_qos = LOCKSTEP_QOS if self.lockstep else MEASUREMENT_SUB_QOS
        # two-argument callbacks: rclpy then hands over the message info (its publication sequence number)
        self.create_subscription(Odometry, "odom", lambda m, info: self._on_odom(m, info), meas_qos)
        self.create_subscription(AccelStamped, "accel", lambda m, info: self._on_accel(m, info), meas_qos)
        self.create_subscription(JointState, "joint_states", lambda m, info: self._on_joints(m, info), meas_qos)
        if "imu" in self.acceleration_topics:
            self.create_subscription(Imu, "imu", lambda m, info: self._on_imu(m, info), meas_qos)
        self._straggler_timer = None
        if self.windows is not None and self.lockstep:   # the simulator's /clock t_k follows the samples of
            self.create_subscription(ClockMsg, "/clock", self._on_clock, LOCKSTEP_QOS)   # (t_k−1, t_k]
            # re-checks a step that waits for an irregular stream (STRAGGLER_WAIT_S; no message may come)
            self._straggler_timer = self.create_timer(0.1, self._lockstep_try,
                                                      clock=Clock(clock_type=ClockType.STEADY_TIME))
        for topic in REFERENCE_TOPICS:
            callback = self._reference_callback(topic)
            self.create_subscription(Float64, topic, callback, REFERENCE_SUB_QOS_VOLATILE)
            # A volatile publisher (ros2 topic pub's default) cannot match this one; that is expected
            # (the volatile subscription takes its messages), so rclpy's warning is replaced by a debug line.
            self.create_subscription(Float64, topic, callback, REFERENCE_SUB_QOS_LATCHED,
                                     event_callbacks=SubscriptionEventCallbacks(
                                         incompatible_qos=self._latched_incompatible(topic)))
        for topic, msg_type in VECTOR_REFERENCE_TOPICS.items():
            callback = self._vector_reference_callback(topic)
            self.create_subscription(msg_type, topic, callback, REFERENCE_SUB_QOS_VOLATILE)
            self.create_subscription(msg_type, topic, callback, REFERENCE_SUB_QOS_LATCHED,
                                     event_callbacks=SubscriptionEventCallbacks(
                                         incompatible_qos=self._latched_incompatible(topic)))
        out_qos = LOCKSTEP_QOS if self.lockstep else STREAM_QOS
        self.pub_cmd = self.create_publisher(Float64MultiArray, "u_c", out_qos)
        self.pub_wrench = self.create_publisher(WrenchStamped, "wrench", out_qos)
        self.pub_gz = [self.create_publisher(Float64, topic, STREAM_QOS) for topic in self._gz_topics]
        self.pub_est = self.create_publisher(JointState, "estimates", out_qos)
        self.pub_state = self.create_publisher(JointState, "controller_state", out_qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._gate_open = self.lockstep_wait_subscribers == 0
        self._gate_since = None     # wall time at which every output first had its observers
        self._gate_timer = None
        self.timer = None if self.lockstep else self.create_timer(s.sample_time, self._tick)
        self.diag_timer = self.create_timer(DIAGNOSTICS_PERIOD_S, self._check_sources,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME))
        served = [t for t, _ in bridge.served_setpoint_topics(s.mode, self.vehicle.dof_names)]
        served += [t for t, mode in bridge.VECTOR_SETPOINT_TOPICS.items() if mode == s.mode]
        if self.schedule is not None:
            served = "the settings' schedule"
        self.get_logger().info(
            f"{s.law} law, {s.mode} mode, {s.vehicle} at {s.sample_rate_hz:g} Hz; set-points on {served or 'none'}; "
            f"u_c = [{','.join(self.vehicle.actuator_names)}]; estimates {self.estimate_names}")

    # -- parameters ---------------------------------------------------------------------------
    def _on_settings_change(self, settings, names):
        self.ctrl.law.gains = self.params.resolved.gains   # only gains.* are live; resolved and checked
        self.settings = settings
        self.get_logger().info(f"applied {', '.join(names)}")

    # -- measurements -----------------------------------------------------------------------------
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _admit(self, topic, header, values, frames=(), expected=(), what=(), extra=None, info=None) -> bool:
        """The supervisor's checks in order: values, ``extra()`` (a further plausibility check), stamp, source
        frame ids, and last the publication sequence (``info``: the message info rclpy hands a two-argument
        callback), so only a message that would otherwise pass can mark its topic as contested. True (and
        recorded) if the message is accepted.
        """
        sup = self.supervisor
        now = self._now_ns()
        sequence = info.get("publication_sequence_number") if isinstance(info, dict) else None
        rejection = (sup.check_values(values) or (extra() if extra is not None else None)
                     or sup.check_stamp(topic, header.stamp.sec, header.stamp.nanosec, now)
                     or sup.check_source(tuple(frames), tuple(expected), tuple(what))
                     or sup.check_sequence(topic, sequence, now))
        if rejection is not None:
            self.rejects.reject(topic, *rejection)
            return False
        sup.accept(topic, now, bridge.stamp_ns(header.stamp), sequence)
        return True

    def _on_odom(self, msg: Odometry, info=None):
        def unit_quaternion():
            if bridge.quaternion_norm_error(msg) > QUATERNION_NORM_TOL:
                return "bad_quaternion", "orientation is not a unit quaternion"
            return None

        if not self._admit("odom", msg.header, bridge.odom_values(msg), (msg.header.frame_id, msg.child_frame_id),
                           (self.odom_frame_id, self.base_frame_id), ("frame_id", "child_frame_id"),
                           extra=unit_quaternion, info=info):
            return
        pose, twist = bridge.odom_state(msg)         # full layouts; planar vehicles take their part
        self._odom = (self._now_ns(), pose, twist, bridge.stamp_ns(msg.header.stamp))
        if self.windows is not None:
            pose, twist = bridge.odom_samples(msg)
            z = (0.0, 0.0, 0.0)
            if pose is not None:
                self.windows.add("eta", self._odom[3], self.frames.from_ros(pose, z, z)[0])
                self._note_sample("eta", self._odom[3])
            if twist is not None:
                self.windows.add("v", self._odom[3], self.frames.from_ros(z, twist, z)[1])
                self._note_sample("v", self._odom[3])
        self._lockstep_try()

    def _on_accel(self, msg: AccelStamped, info=None):
        if not self._admit("accel", msg.header, bridge.accel_values(msg), (msg.header.frame_id,),
                           (self.base_frame_id,), ("frame_id",), info=info):
            return
        self._accel = (self._now_ns(), bridge.accel_state(msg), bridge.stamp_ns(msg.header.stamp))
        if self.windows is not None and not self._imu_accel:   # the IMU's, when there is one
            self.windows.add("v_dot", self._accel[2], self.frames.from_ros((0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                                                           self._accel[1])[2])
            self._note_sample("v_dot", self._accel[2])
        self._lockstep_try()

    def _on_imu(self, msg: Imu, info=None):
        """The IMU's linear acceleration (gravity removed) is v̇ of the surge and sway DOF (planar vehicles; its
        other fields are not used); an angular acceleration, which no IMU field carries, stays unmeasured
        (NaN: the model's estimate fills it, :func:`~.core.estimation.fill_unmeasured`).
        """
        if not self._admit("imu", msg.header, bridge.imu_values(msg), (msg.header.frame_id,),
                           (self.base_frame_id,), ("frame_id",), info=info):
            return
        accel = bridge.imu_accel_planar(msg)
        stamp = bridge.stamp_ns(msg.header.stamp)
        linear = None if accel is None else (accel[0], accel[1], math.nan)    # (a_x, a_y, α_z unmeasured)
        if self.windows is None:
            self._imu = (self._now_ns(), None if linear is None else np.array(linear, float), stamp)
        elif linear is not None:
            self._imu_accel = True
            self.windows.add("v_dot", stamp, self.frames.from_ros((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), linear)[2])
            self._note_sample("v_dot", stamp)
        self._lockstep_try()

    def _on_clock(self, msg: ClockMsg):
        self._clock_ns = max(self._clock_ns, bridge.stamp_ns(msg.clock))
        self._lockstep_try()

    def _on_joints(self, msg: JointState, info=None):
        try:
            u = bridge.by_name(msg.name, msg.position, self.vehicle.actuator_names)
        except ValueError as exc:
            self.rejects.reject("joint_states", "wrong_size", str(exc))
            return
        except KeyError as exc:
            self.rejects.reject("joint_states", "missing_joint", f"no joint named {exc.args[0]}")
            return
        if not self._admit("joint_states", msg.header, u, (msg.header.frame_id,), (self.joint_states_frame_id,),
                           ("frame_id",), info=info):
            return
        self._joints = (self._now_ns(), np.array(u, float), bridge.stamp_ns(msg.header.stamp))
        if self.windows is not None:
            self.windows.add("u", self._joints[2], self._joints[1])
            self._note_sample("u", self._joints[2])
        self._lockstep_try()

    def _init_sensors(self, s):
        """``sensors`` typical / harsh: the offline runner's estimation settings and a windowed reader."""
        self.windows, self.suite, self._imu_accel, self._clock_ns = None, None, False, -1
        # quantity → observed sample period [ns], newest stamp [ns], why it is off the profile (lockstep)
        self._period_ns, self._newest_ns, self._off_profile = {}, {}, {}
        self._rate_count = {}                          # wall clock: quantity → (samples, first stamp [ns])
        self._clock_wall = None                        # lockstep: (t_k, steady time /clock reached it)
        if self.sensors == "ideal":
            return
        if VehicleFrames(s.vehicle).spatial:   # the windowed sensor streams carry planar blocks only
            raise SettingsError(f"sensors: {self.sensors!r} is not available over ROS for the 6-DOF "
                                f"{s.vehicle}; use sensors: ideal (offline, reproduce --sensors)")
        try:   # the profile's channels: which quantities exist and (lockstep) when their samples are due
            self.suite = examples.make_sensors(s, self.sensors)
        except ValueError as exc:
            raise SettingsError(f"sensors: {exc}") from None
        self.h_ns = int(round(1e9 / s.sample_rate_hz))
        self.windows = SampleWindows(self.h_ns)
        self._lockstep_k = 0

    def _measurements(self, stamp):
        """(η, v, v̇, u) for the control step at ``stamp``: ideal — the newest odom, accel, joint_states;
        a sensor profile — each quantity's windowed read (v̇ None without an IMU / accel sample: the
        controller's model estimate), aligned to the control time by the samples' ages, as the offline
        runner does (:func:`~.core.estimation.align_to_now`).
        """
        if self.windows is None:   # accel (complete) once it has delivered, else the IMU's linear part, else none
            accel = self._accel[1] if self._accel is not None else self._imu[1] if self._imu is not None else None
            eta, v, v_dot = self.frames.from_ros(self._odom[1], self._odom[2],
                                                 np.zeros(6) if accel is None else accel)
            return eta, v, None if accel is None else v_dot, self._joints[1]
        t_ns = bridge.stamp_ns(stamp)
        t_s = self._lockstep_k * self.ctrl.h if self.lockstep else t_ns / 1e9   # lockstep: the runner's k·h
        read = {q: self.windows.read(q, t_ns, t_s) for q in ("eta", "v", "v_dot", "u")}
        ages = {q: age for q, (_, age) in read.items()}
        windows = {q: self.windows.window_ages(q, t_ns, t_s) for q in ("u", "v_dot")}   # exact window alignment
        return align_to_now(self.ctrl, read["eta"][0], read["v"][0], read["v_dot"][0], read["u"][0], ages,
                            self.supervisor.last_command, windows)

    def _samples_ready(self) -> bool:
        """A sensor profile: a sample of every measured quantity but v̇ has arrived (odom may bring the
        twist before the first pose). Ideal: before the first step, an acceleration topic with a publisher
        that has not delivered yet is waited for, at most ``measurement_timeout_s``.
        """
        if self.windows is None:
            return self._first_acceleration_settled()
        return all(self.windows.has(q) for q in self.suite.channels if q != "v_dot")

    def _acceleration_expected(self, topic, sample) -> bool:
        """An acceleration topic is part of the state once it has delivered, or while it has a publisher."""
        if topic not in self.acceleration_topics:
            return False
        return sample is not None or self.count_publishers(topic) > 0

    def _first_acceleration_settled(self) -> bool:
        if self.steps or self._accel_wait_over:
            return True
        pending = [t for t, sample in (("accel", self._accel), ("imu", self._imu))
                   if sample is None and self._acceleration_expected(t, sample)]
        if not pending:
            return True
        now = self._now_ns()
        if self._accel_wait_since is None:
            self._accel_wait_since = now
        if (now - self._accel_wait_since) * 1e-9 < self.measurement_timeout_s:
            return False
        self._accel_wait_over = True
        self.get_logger().warning(f"{', '.join(pending)}: a publisher but no accepted message within "
                                  f"measurement_timeout_s = {self.measurement_timeout_s:g} s; controlling on the "
                                  "model's acceleration until one arrives")
        return True

    def _note_sample(self, quantity, stamp_ns):
        """A sensor profile: the stream's observed period, and whether it keeps to the profile's sensor —
        lockstep: its instants and rate, sample by sample; wall clock: its mean rate over the first
        :data:`RATE_SAMPLES` samples, within :data:`RATE_TOLERANCE`. A stream off them is warned about once
        and reported on /diagnostics (wall clock: a report only; the windowed read takes the samples as
        they come).
        """
        prev = self._newest_ns.get(quantity)
        if prev is not None and stamp_ns > prev:
            self._period_ns[quantity] = stamp_ns - prev
        if prev is None or stamp_ns > prev:
            self._newest_ns[quantity] = stamp_ns
        ch = self.suite.channels.get(quantity)
        if quantity in self._off_profile:
            return
        if not self.lockstep:
            count, first = self._rate_count.get(quantity, (0, stamp_ns))
            self._rate_count[quantity] = (count + 1, first)
            if count + 1 == RATE_SAMPLES and stamp_ns > first:
                observed = count * 1e9 / (stamp_ns - first)
                if ch is None:
                    self._mark_off_profile(quantity, f"not measured by the {self.sensors} profile")
                elif abs(observed / ch.rate_hz - 1.0) > RATE_TOLERANCE:
                    self._mark_off_profile(quantity, f"observed {observed:.4g} Hz over {RATE_SAMPLES} samples, "
                                                     f"the {self.sensors} profile's {ch.rate_hz:g} Hz")
            return
        period = self._period_ns.get(quantity)
        if ch is None:
            why = f"not measured by the {self.sensors} profile"
        elif sample_stamp_ns(ch, round(stamp_ns * ch.rate_hz / 1e9)) != stamp_ns:
            why = f"stamp {stamp_ns * 1e-9:.9g} s is not an instant of the {self.sensors} profile's {ch.rate_hz:g} Hz"
        elif period is not None and abs(period - 1e9 / ch.rate_hz) > PERIOD_SLACK_NS:
            why = f"observed {1e9 / period:.6g} Hz, the {self.sensors} profile's {ch.rate_hz:g} Hz"
        else:
            return
        self._mark_off_profile(quantity, why)

    def _mark_off_profile(self, quantity, why):
        self._off_profile[quantity] = why
        if self.lockstep:
            self.get_logger().warning(f"lockstep: {quantity} samples: {why}; stepping on the stream's own period")
        else:
            self.get_logger().warning(f"{quantity} samples: {why} (the profile's rates are a hint here: each "
                                      "control step reads the samples of its last period as they come)")

    def _lockstep_ready_sensors(self) -> bool:
        """Lockstep with a sensor profile: /clock has reached t_k and every quantity's sample due at t_k is here.

        Due: while a stream keeps to its profile sensor's instants, that sensor's newest instant ≤ t_k (the
        offline run, sample for sample); a stream off them (another rate, other instants, a quantity the
        profile does not measure) is due its next sample once its observed period has elapsed since its
        newest one, and is not waited for beyond :data:`STRAGGLER_WAIT_S` (wall time) after /clock reached
        t_k. v̇ counts only while an acceleration topic has delivered or has a publisher.
        """
        t_ns = self._lockstep_k * self.h_ns
        if self._clock_ns < t_ns:
            return False
        t_s = self._lockstep_k * self.ctrl.h
        strict, loose = [], []     # due samples not here yet: by the profile; by the stream's own period
        for q in QUANTITIES:
            ch = self.suite.channels.get(q)
            on_profile = ch is not None and q not in self._off_profile
            newest = self.windows.newest_stamp(q)
            if newest is None:
                if q != "v_dot":
                    if ch is not None:
                        return False   # a quantity of the profile that has never arrived: nothing to read
                elif any(self._acceleration_expected(t, None) for t in self.acceleration_topics):
                    (strict if on_profile else loose).append(q)   # v̇: only while a topic is advertised
                continue
            if on_profile:
                if newest < expected_stamp_ns(ch, t_s):
                    strict.append(q)
            elif q in self._period_ns and t_ns - newest >= self._period_ns[q] - PERIOD_SLACK_NS:
                loose.append(q)
        if not strict and not loose:
            return True
        now = time.monotonic()
        if self._clock_wall is None or self._clock_wall[0] != t_ns:
            self._clock_wall = (t_ns, now)
        waited = now - self._clock_wall[1]
        if strict and waited >= PROFILE_WAIT_S:
            for q in strict:
                self._mark_off_profile(q, f"no sample at the {self.sensors} profile's instant "
                                          f"{expected_stamp_ns(self.suite.channels[q], t_s) * 1e-9:.9g} s within "
                                          f"{PROFILE_WAIT_S:g} s of /clock reaching {t_ns * 1e-9:.9g} s")
            strict = []
        return not strict and (not loose or waited >= STRAGGLER_WAIT_S)

    def _check_sources(self):
        """Publisher counts of the measurement topics (a second state source), then /diagnostics."""
        for topic in self.supervisor.config.topics + self.supervisor.config.optional_topics:
            count = self.count_publishers(topic)
            before = self.supervisor.publishers.get(topic, 0)
            self.supervisor.note_publishers(topic, count)
            if count > 1:
                nodes = sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name} (GID "
                               f"{'.'.join(f'{b:02x}' for b in i.endpoint_gid)})"
                               for i in self.get_publishers_info_by_topic(topic))
                self.rejects.reject(topic, "extra_publishers",
                                    f"{count} publishers ({', '.join(nodes)}); "
                                    + (f"only the configured source (frame ids {self.odom_frame_id}/"
                                       f"{self.base_frame_id}, forward stamps) is accepted (multiple_publishers: "
                                       "warn)" if self.multiple_publishers == "warn"
                                       else "commanding neutral until one remains"))
            elif before > 1:
                self.get_logger().info(f"{topic}: {count} publisher(s) now")
        if self.pub_gz:
            self._check_gz_publishers()
        self._publish_diagnostics()

    def _check_gz_publishers(self):
        """The gz-sim thruster topics are global (``/model/<m>/joint/<j>/cmd_thrust``, no namespace): a second
        publisher there (another controller of a vehicle with the same model name, in another namespace)
        would mix two controllers' thrusts on one vehicle. While there is one, this node commands zero thrust
        once and then publishes nothing there, saying why; it resumes when it is alone again.
        """
        me = (self.get_namespace().rstrip("/"), self.get_name())
        others = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                         for pub in self.pub_gz for i in self.get_publishers_info_by_topic(pub.topic_name)
                         if (i.node_namespace.rstrip("/"), i.node_name) != me})
        others += [f"{n - 1} more on {pub.topic_name}" for pub in self.pub_gz
                   for n in [self.count_publishers(pub.topic_name)] if n > 1 and not others]
        text = ", ".join(others)
        if text and not self._gz_others:
            for pub in self.pub_gz:
                pub.publish(Float64(data=0.0))
            self.get_logger().error(
                f"another publisher on the gz-sim thruster topics ({self.pub_gz[0].topic_name}, …): {text}; "
                "commanded zero thrust and publishing no thruster commands there until this node is alone "
                "(give each vehicle its own gz_model_name)")
        elif self._gz_others and not text:
            self.get_logger().info("alone on the gz-sim thruster topics again: publishing thruster commands")
        self._gz_others = text
        if text:
            self.rejects.reject("gz_thrust", "extra_publishers", text)

    def _publish_diagnostics(self):
        name = self.get_fully_qualified_name()
        statuses = self.supervisor.diagnostics(self._now_ns(), self._mode, dict(self.rejects.counts), self.steps)
        for quantity, why in self._off_profile.items():   # lockstep: streams off the profile
            statuses[0][3][f"{quantity} samples"] = why + ("; stepped on the stream's own period" if self.lockstep
                                                           else "; read as it comes")
        if self.ctrl.gain_decay is not None:   # real sensors: the decreasing adaptation gain
                                               # (docs/notes/campaign-targets.md, "The estimator's variance")
            loop_values = statuses[1][3]
            loop_values["adaptation gain"] = f"{self.ctrl.law.adaptation_gain:.4f}"
            loop_values["adaptation time [s]"] = f"{self.ctrl.adaptation_time:.1f}"
        if self.ctrl.identifier_state is not None:   # the actuator identifier's confidence
                                                     # (docs/notes/campaign-targets.md, "T̂ from the actuator channel")
            statuses[1][3]["T identifier sigma(ln T)"] = ", ".join(f"{np.sqrt(P):.4f}"
                                                                   for P in self.ctrl.identifier_state.P)
        statuses += learning_status.diagnostics(self.learning)   # one status per estimate group
        statuses += model_fit.diagnostics(self.model_fit)         # whether the vehicle fits its kind
        statuses += actuator_health.diagnostics(self.actuator_health, self.vehicle.actuator_names)   # per actuator
        self.pub_diag.publish(bridge.diagnostic_array(self.get_clock().now().to_msg(), [
            (f"{name}: {what}", name, level, message, values) for what, level, message, values in statuses]))

    # -- set-points ----------------------------------------------------------------------------------
    def _reference_callback(self, topic):
        spec = REFERENCE_TOPICS[topic]

        def callback(msg: Float64, info):
            if not math.isfinite(msg.data):
                self.rejects.reject(topic, "non_finite")
                return
            if spec.mode != self.settings.mode or spec.dof not in self.vehicle.dof_names:
                self.rejects.reject(topic, "unused_in_mode",
                                    f"{self.settings.vehicle} in {self.settings.mode} mode does not use it")
                return
            stamp = info.get("source_timestamp") if isinstance(info, dict) else None
            if stamp is not None and self._last_ref_stamp.get(topic) == (stamp, msg.data):
                return   # the same sample through the second subscription
            self._last_ref_stamp[topic] = (stamp, msg.data)
            index, value = self.vehicle.dof_names.index(spec.dof), spec.to_core(msg.data)
            if self._outside_limits(topic, {index: value}):
                return
            if self.setpoints.set(index, value):
                self.get_logger().info(f"{topic}: set-point {msg.data:g}",
                                       throttle_duration_sec=SETPOINT_LOG_THROTTLE_S)

        return callback

    def _vector_reference_callback(self, topic):
        """A pose (position mode) or twist (velocity mode) set-point: every DOF at once (see module docs)."""
        mode = bridge.VECTOR_SETPOINT_TOPICS[topic]
        if mode == "position":
            read, frame, to_core = bridge.pose_setpoint, self.odom_frame_id, self.frames.pose_setpoint
        else:
            read, frame, to_core = bridge.twist_setpoint, self.base_frame_id, self.frames.twist_setpoint

        def callback(msg, info):
            value, reason, detail = read(msg, frame)      # η6 or ν6, NED/FRD
            if value is None:
                self.rejects.reject(topic, reason, detail)
                return
            if mode != self.settings.mode:
                self.rejects.reject(topic, "unused_in_mode",
                                    f"{self.settings.vehicle} in {self.settings.mode} mode does not use it")
                return
            sp = to_core(value)
            if mode == "position":
                try:   # J(η_d) must exist where the reference model goes: θ ≠ ±90° (Section 3.2)
                    self.vehicle.kinematics.J(sp)
                except SingularityError as exc:
                    self.rejects.reject(topic, "singular_attitude", str(exc))
                    return
            stamp = info.get("source_timestamp") if isinstance(info, dict) else None
            if stamp is not None and self._last_ref_stamp.get(topic) == (stamp, tuple(sp)):
                return   # the same sample through the second subscription
            self._last_ref_stamp[topic] = (stamp, tuple(sp))
            if self._outside_limits(topic, dict(enumerate(sp))):
                return
            if self.setpoints.set_all(sp):
                core = ", ".join(f"{d}={x:g}" for d, x in zip(self.vehicle.dof_names, sp))
                self.get_logger().info(f"{topic}: set-point accepted (core {'η' if mode == 'position' else 'v'}: "
                                       f"{core})", throttle_duration_sec=SETPOINT_LOG_THROTTLE_S)

        return callback

    def _outside_limits(self, topic, components) -> bool:
        """True (refused, counted and warned about with the offending components) when any of ``components``
        (DOF index → core set-point) lies outside ``reference.lower`` / ``upper`` (angles: as an angle).
        """
        ref = self.ctrl.reference
        full = np.clip(np.zeros(self.vehicle.n), ref.lower, ref.upper)     # the other components: inside
        for index, value in components.items():
            full[index] = value
        outside = ref.outside(full)
        bad = [i for i in components if outside[i]]
        if not bad:
            return False
        detail = "; ".join(f"{self.vehicle.dof_names[i]}={full[i]:g} outside [{ref.lower[i]:g}, {ref.upper[i]:g}]"
                           for i in bad)
        self.rejects.reject(topic, "outside_limits", f"{detail} (core frame; reference.lower / upper); "
                            "the previous set-point holds")
        return True

    def _latched_incompatible(self, topic):
        def callback(event):
            self.get_logger().debug(f"{topic}: a volatile publisher does not match the transient-local "
                                    "subscription (expected; the volatile subscription receives it)")
        return callback

    def setpoint(self, measured) -> np.ndarray:
        """The set-point of this step; ``measured``: v (velocity mode) or η (position mode)."""
        if self.schedule is not None:
            return self.schedule(self.steps * self.ctrl.h)   # t_k = k h, as the offline runner computes it
        return self.setpoints.value(measured)

    # -- saved estimates ---------------------------------------------------------------------------
    def _load_state(self):
        """``resume``: the estimates and the learning state from one read of ``state_file`` (a path that is not
        a regular file, or a file too large to be one, is refused with the reason, unread; the run starts from
        ``initial_estimates``).
        """
        names = self.estimate_names
        try:
            saved = estimates_store.read(self.state_file, self.settings.vehicle, names)
            values = saved.values
            q = self.vehicle.regressor.q
            theta, T = np.array(values[:q]), np.array(values[q:])
            if not self.ctrl.bounds.contains(theta, T):
                raise estimates_store.StoreError("outside the projection bounds")
        except FileNotFoundError:
            self.get_logger().info(f"resume: {self.state_file} does not exist yet; starting from initial_estimates")
            return
        except estimates_store.StoreError as exc:
            self.get_logger().warning(f"resume: ignoring {self.state_file}: {exc}; starting from initial_estimates")
            return
        self.ctrl.theta_hat, self.ctrl.T_hat = theta, T
        self.get_logger().info(f"resume: estimates from {self.state_file}: {dict(zip(names, values))}")
        try:   # how far the estimator had got (a file without it, or a bad one: the estimates alone)
            if saved.learning_error is not None:
                raise estimates_store.StoreError(saved.learning_error)
            learning = saved.learning
            self.ctrl.restore_learning(learning)
        except (estimates_store.StoreError, GainError) as exc:
            self.get_logger().warning(f"resume: ignoring the learning state in {self.state_file}: {exc}")
            return
        if learning:
            self.get_logger().info(f"resume: learning state {learning}")

    def _save_state(self):
        now = time.monotonic()
        if not self.state_file or (self._last_saved is not None and now - self._last_saved < SAVE_PERIOD_S):
            return
        self._last_saved = now
        try:
            estimates_store.save(self.state_file, self.settings.vehicle, self.estimate_names,
                                 list(self.ctrl.theta_hat) + list(self.ctrl.T_hat), self.steps,
                                 learning=self.ctrl.learning_state())
        except OSError as exc:
            self.get_logger().warning(f"cannot save the estimates to {self.state_file}: {exc}",
                                      throttle_duration_sec=10.0)

    # -- control loop ----------------------------------------------------------------------------
    def _publish_command(self, u_c, stamp=None):
        """u_c, and the outputs computed from it: the wrench τ = B u_c and the gz-sim thruster commands."""
        u_c = self.supervisor.record(u_c)
        self.pub_cmd.publish(bridge.command_message(u_c, self.vehicle.actuator_names))
        force, torque = self.frames.wrench_to_ros(self.vehicle.B @ u_c)        # τ = B u_c, (1)
        stamp = self.get_clock().now().to_msg() if stamp is None else stamp
        self.pub_wrench.publish(bridge.wrench_message(stamp, self.base_frame_id, force, torque))
        if not self._gz_others:
            for pub, value in zip(self.pub_gz, u_c):
                pub.publish(Float64(data=float(value)))

    def _gz_thrust_topics(self, vehicle):
        """The gz-sim thruster topics, one per actuator (only for a vehicle with a thruster layout)."""
        if get_vehicle(vehicle).data.thrusters is None:
            raise SettingsError(f"gz_thruster_commands: {vehicle} has no thrusters (actuators "
                                f"{', '.join(self.vehicle.actuator_names)})")
        joints = list(self.gz_joint_names)
        if joints == [""]:
            joints = list(self.vehicle.actuator_names)
        if len(joints) != self.vehicle.p or not all(joints):
            raise SettingsError(f"gz_joint_names: expected {self.vehicle.p} non-empty names (one per actuator: "
                                f"{', '.join(self.vehicle.actuator_names)}), got {joints}")
        model = self.gz_model_name or vehicle
        return [bridge.gz_thrust_topic(model, joint) for joint in joints]

    def _tick(self):
        mode = self.supervisor.mode(self._now_ns())
        previous, self._mode = self._mode, mode
        if mode == sv.WAITING or (mode == sv.FRESH and not self._samples_ready()):
            return   # nothing to control with yet: publish nothing
        contested = self._contention()
        if contested != self._contested:
            if contested:
                self.get_logger().warning(f"more than one source of the state: {contested}; commanding neutral "
                                          "until one remains (multiple_publishers: neutral)")
            else:
                self.get_logger().info("one source of the state again")
            self._contested = contested
        if mode == sv.STALE:
            if previous in (sv.FRESH, sv.HOLD) and not contested:
                self.get_logger().warning("measurements are stale: commanding zeros, adaptation stopped")
            self.rejects.reject("control", "contested" if contested else "stale_measurements")
            self._publish_command(self.supervisor.neutral())
            self._learning_tick(None)
            return
        if mode == sv.HOLD:
            ages = self.supervisor.ages(self._now_ns())
            self.rejects.reject("control", "hold", "measurements paused (" + ", ".join(
                f"{t} {a:.2f} s" for t, a in ages.items()) + "); holding the last command, law not stepped")
            self._publish_command(self.supervisor.held())
            self._learning_tick(None)
            return
        self._control(self.get_clock().now().to_msg())

    def _contention(self) -> str:
        """With ``multiple_publishers: neutral``: the contested measurement topics and why ('' if none)."""
        if self.multiple_publishers != "neutral":
            return ""
        return "; ".join(f"{t}: {why}" for t, why in self.supervisor.contention(self._now_ns()).items())

    def _lockstep_try(self):
        """Lockstep: step once when odom, accel and joint_states share a stamp not answered yet."""
        if not self.lockstep:
            return
        if self.windows is not None:
            if not self._lockstep_ready_sensors():
                return
            stamp = self._lockstep_k * self.h_ns
        elif self._odom is None or self._joints is None:
            return
        else:
            stamp = self._odom[3]
            if stamp != self._joints[2] or stamp <= self._last_lockstep_stamp:
                return
            for topic, sample in (("accel", self._accel), ("imu", self._imu)):
                if self._acceleration_expected(topic, sample) and (sample is None or sample[-1] != stamp):
                    return   # an acceleration source exists: its sample of this state is part of the state
        if not self._gate_open:
            short = self._outputs_short_of_observers()
            if short:
                self._gate_since = None
                self.get_logger().info(f"lockstep: waiting for {self.lockstep_wait_subscribers} observer(s) "
                                       f"on {', '.join(short)}", throttle_duration_sec=5.0)
                return   # unanswered: the simulator publishes this state again
            # The counts are the writers' side of discovery; an observer that subscribed before this node
            # existed learns of these writers by a separate announcement, and a volatile reader misses
            # what was published before it matched. Settle as the simulator does, then answer.
            now = time.monotonic()
            if self._gate_since is None:
                self._gate_since = now
                self._gate_timer = self.create_timer(LOCKSTEP_SETTLE_S, self._gate_settled,
                                                     clock=Clock(clock_type=ClockType.STEADY_TIME))
            if now - self._gate_since < LOCKSTEP_SETTLE_S:
                return
            self._gate_open = True
            first = True
        else:
            first = False
        self._last_lockstep_stamp = stamp
        self._mode = self.supervisor.mode(self._now_ns())   # what /diagnostics reports (no timer in lockstep)
        contested = self._contention()
        if contested:        # answered (the simulator waits for one command per state), but neutral
            self.rejects.reject("control", "contested", f"{contested}; commanding neutral until one remains")
            self._publish_command(self.supervisor.neutral(), Time(nanoseconds=stamp).to_msg())
            self._learning_tick(None)
            if self.windows is not None:
                self._lockstep_k += 1
            return
        self._control(Time(nanoseconds=stamp).to_msg())
        if first:
            self._wait_first_outputs_acked()
        if self.windows is not None:
            self._lockstep_k += 1

    def _wait_first_outputs_acked(self):
        """Lockstep, once: hold until every matched observer acknowledged the first outputs.

        The settle time covers the usual gap between the two sides of discovery; under load an observer
        (a recorder) can take longer to learn of these writers, and a volatile reader misses what was sent
        before (CI: a recorder missed the first 138 of 401 steps). A reliable writer keeps an
        unacknowledged sample and repeats it, so waiting for the acknowledgements of the first step
        closes that gap for the whole run. Bounded by :data:`FIRST_ACK_TIMEOUT_S` (a warning, then on).
        """
        for pub in (self.pub_est, self.pub_state, self.pub_wrench, self.pub_cmd):
            if not pub.wait_for_all_acked(Duration(seconds=FIRST_ACK_TIMEOUT_S)):
                self.get_logger().warning(f"lockstep: {pub.topic_name}: the first step was not acknowledged by "
                                          f"every observer within {FIRST_ACK_TIMEOUT_S:g} s; going on")

    def _gate_settled(self):
        """One-shot: the settle time after the observers matched is over; answer the waiting state."""
        if self._gate_timer is not None:
            self.destroy_timer(self._gate_timer)
            self._gate_timer = None
        self._lockstep_try()

    def _outputs_short_of_observers(self):
        """Output topics with fewer than ``lockstep_wait_subscribers`` observers matched (u_c: plus the simulator)."""
        need = self.lockstep_wait_subscribers
        wanted = ((self.pub_est, need), (self.pub_state, need), (self.pub_wrench, need), (self.pub_cmd, need + 1))
        return [pub.topic_name for pub, n in wanted if pub.get_subscription_count() < n]

    def _control(self, stamp):
        """One control step on the newest measurements; publishes u_c and the estimates used."""
        eta, v, v_dot, u = self._measurements(stamp)
        measured = v if self.settings.mode == "velocity" else eta
        sp = self.setpoint(measured)
        if self.supervisor.begin_step():
            self.ctrl.reset_reference(measured)
        theta_hat, T_hat = self.ctrl.theta_hat.copy(), self.ctrl.T_hat.copy()
        try:
            out = self.ctrl.step(eta, v, v_dot, u, sp)
        except (ValueError, ArithmeticError) as exc:
            self.rejects.reject("control", type(exc).__name__, str(exc))
            self._publish_command(np.zeros(self.vehicle.p), stamp)
            self._learning_tick(None)
            return
        if not np.all(np.isfinite(out.u_c)):
            self.rejects.reject("control", "non_finite_output", "the law produced a non-finite command")
            self._publish_command(np.zeros(self.vehicle.p), stamp)
            self._learning_tick(None)
            return
        self.steps += 1
        learning = self._learning_tick((theta_hat, T_hat))
        self.model_fit.update(eta, v, v_dot, u, theta_hat)     # read-only: the facts this step used
        ident = self.ctrl.identifier_state
        for j, status in self.actuator_health.update(out.u_c, u, eta, v, theta_hat, T_hat,
                                                     None if ident is None else ident.P):
            self.get_logger().warning(f"actuator {self.vehicle.actuator_names[j]}: {status}: "
                                      f"{self.actuator_health.reason(j) or 'recovered'}")
        self._publish_command(self.supervisor.shape(out.u_c), stamp)
        self.pub_est.publish(bridge.named_values_message(stamp, self.estimate_names,
                                                         np.concatenate((theta_hat, T_hat))))
        ref = self.ctrl.last_reference
        values = np.concatenate((sp, ref[0], ref[1], out.error, out.eta_tilde, out.u_d, out.u_tilde,
                                 [(bridge.stamp_ns(stamp) - self._odom[3]) * 1e-9],   # age of the state used
                                 learning))
        self.pub_state.publish(bridge.named_values_message(stamp, self.state_names, values))
        self._save_state()

    def _learning_tick(self, before):
        """Feed the learning monitor one tick: the step just taken from the estimates ``before`` (θ̂, T̂), or None
        for a tick on which the law was not stepped; logs once when a group's warning is raised. Returns the
        tick's codes and the reference-moving flag (the controller_state values ``learning/*``, ``reference_moving``).
        """
        if before is None:
            codes, moving = learning_status.not_stepped_codes(), False
        else:
            codes = learning_status.step_codes(self.ctrl, *before)
            moving = learning_status.reference_moving(self.ctrl, self.learning.config.moving_level)
        for group in self.learning.update(codes, moving):
            self.get_logger().warning(learning_status.warning_text(self.learning, group))
        return [float(c) for c in codes] + [float(moving)]

    def summary(self) -> str:
        replaced = "".join(f"; {line}" for line in getattr(self, "replaced_settings", ()))
        learning = getattr(self, "learning", None)
        learned = f"; learning: {learning_status.summary_line(learning.summary())}" if learning and learning.samples \
            else ""
        return f"control steps: {self.steps}; rejected: {self.rejects.summary()}{replaced}{learned}"


def main(args=None):
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
