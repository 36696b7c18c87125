"""``simulator`` node: integrates a vehicle with its actuator lag and publishes what sensors would see.

Topics (relative names; REP-103 frames, see :mod:`marine_adaptive_control.vehicles.frames`):

==================  ===============================  ==========================================================
topic               type                             content
==================  ===============================  ==========================================================
``odom`` (pub)      nav_msgs/Odometry                pose in ``frame_id`` (ENU, m, rad as a quaternion), twist
                                                     in ``child_frame_id`` (FLU body, m/s, rad/s); covariances 0
                                                     (ideal) or σ² of the profile's sensors
``accel`` (pub)     geometry_msgs/AccelStamped       body acceleration v̇ in ``child_frame_id`` (FLU, m/s², rad/s²)
                                                     (ideal; a profile's angular-acceleration sensor)
``imu`` (pub)       sensor_msgs/Imu                  sensor profiles with a linear-acceleration sensor: v̇ as
                                                     ``linear_acceleration`` (FLU, gravity removed) with σ²
``joint_states``    sensor_msgs/JointState           one joint per actuator, named as the vehicle's actuators
(pub)                                                (``propeller``, ``rudder``, ...), ``frame_id`` =
                                                     ``child_frame_id``: position = actuator state u,
                                                     velocity = u̇, in the model's units and sign (u = n|n| for the
                                                     propeller, δ [rad] for the rudder, positive = turn to starboard)
``ground_truth``    nav_msgs/Odometry                sensor profiles: the plant's exact state at each control
(pub)                                                instant (lockstep) or tick, for logs (judged on the truth)
``u_c`` (sub)       std_msgs/Float64MultiArray       commanded actuator inputs, one per actuator in the vehicle's
                                                     order (``layout.dim[0].label``, if set, must name them)
==================  ===============================  ==========================================================

With ``sensors: ideal`` (the default, the paper) all three publications carry the same stamp (the node
clock, so ``use_sim_time`` works) and come from the same plant state.

Sensor profiles (``sensors: typical`` or ``harsh``; docs/guides/sensors.md, docs/guides/sensors-over-ros.md): each
sensor of the profile (:func:`marine_sim.sensors.make_suite` with the settings' seed — the offline
runner's suite) is sampled at its own instants, with its noise and bias, and published stamped with its
sampling instant: η as the ``odom`` pose and v as the ``odom`` twist (each with its covariance from σ;
an odom message carrying only one of them marks the other with covariance[0] = −1), v̇ as the
``imu`` (sensor_msgs/Imu) linear acceleration with its covariance (orientation and angular velocity
marked −1) — or on ``accel`` for an angular acceleration, which no IMU field carries — and u as the
``joint_states`` positions (no velocity). A quantity the profile does not measure is not published
(the ship's ``typical``: no acceleration at all). The plant is integrated between the sampling
instants exactly as the offline runner does (:func:`~marine_adaptive_control.core.runner.take_samples`),
so in lockstep the samples are the offline ones, bit for bit.

The latest valid command is held (zero-order hold, as the actuator model (3) assumes); commands of the
wrong size, with other actuator names or non-finite values are rejected with a throttled warning and
counted by reason, and the last good command stays.

Integration: on every tick of a ``publish_rate_hz`` timer (default 50 Hz, faster than the 10 Hz
controller) the plant is advanced over the clock time elapsed since the previous tick with RK4, using
as many sub-steps as keep the step at most ``1 / (sample_rate_hz · substeps)`` (the offline step). A
gap longer than :data:`MAX_STEP_S` (a paused process) is integrated as :data:`MAX_STEP_S` only.

Simulated-time lockstep (``lockstep: true``; start the controller with ``lockstep: true`` and
``use_sim_time: true``): the simulator is the clock. It waits until the controller's subscriptions and
command publisher are matched (and, with ``lockstep_wait_subscribers: N``, N observers such as a recorder on
every state topic: a recorder that subscribes after the first samples would miss them, and a short run can
be over before its graph poll sees the simulator at all), then for k = 0, 1, ..., round(duration_s ·
sample_rate_hz) it publishes ``/clock`` = t_k = k h and the state at t_k (stamped t_k), waits for the one
command the controller answers with, and integrates the plant over exactly h with ``substeps`` RK4 steps —
the offline loop of :func:`~marine_adaptive_control.core.runner.simulate`, noise draws included. With a
sensor profile it publishes the samples of (t_k−1, t_k] first and then ``/clock`` = t_k; each sample is
stamped with its own instant on the simulated clock. Any sensor rate works (the 8 Hz DVL is no multiple of
10 Hz): the hold interval is split at the sampling instants, as offline, and the controller knows from the
profile which samples are due at t_k. The loop runs as fast as the two processes exchange messages, and the
same settings give the same result every run. If no answer comes within :data:`LOCKSTEP_RESEND_S`, the state
is published again with the same stamp (the controller answers each stamp once, so a resend can never shift
the sequence).

Faults (``faults.schedule``, the run settings' spec strings, docs/guides/faults.md): the plant and the sensor
suite apply them as the offline runner does (:mod:`marine_sim.faults`: from the first sample at or after each
start, in lockstep bit for bit the offline run), and each onset and end is published once on ``fault_events``
(diagnostic_msgs/DiagnosticArray, stamped with the simulated instant the plant changed): one status named
``simulator: fault``, level WARN at an onset and OK at an end, message ``began: SPEC`` / ``ended: SPEC`` and the
values ``phase`` (onset / end), ``spec``, ``kind``, ``scheduled_s`` (the schedule's time) and ``applied_s`` (the
simulated time it took effect). The topic exists only when a fault is scheduled; the recorder records it.

Parameters: every RunSettings field (see :mod:`marine_adaptive_control.ros.ros_params`; ``true_values.*``
and ``noise.*`` can be changed while running; ``noise.*`` applies to ``sensors: ideal`` only), plus
``publish_rate_hz``, ``frame_id``, ``child_frame_id``, ``lockstep``, ``lockstep_wait_subscribers`` and
``sensors``; ``use_sim_time`` is fixed at start (a change is refused with the reason). The true values
are physical (:func:`~marine_adaptive_control.runs.vehicle_settings.truth_ranges`, stated in each
descriptor): an inertia > 0, a damping > 0 or ≥ 0 as the vehicle's projection box has it, each bounded;
a time constant > 0, at most ten times ``adaptation.T_max``'s default and no shorter than the
integration step 1 / (``sample_rate_hz`` · ``substeps``); a value outside (1e300, zero, a negative
damping) is refused with the reason, at start and on ``ros2 param set``. Messages are built by
:mod:`~marine_adaptive_control.ros.ros_bridge`.
"""

from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock as RclpyClock
from rclpy.clock import ClockType
from rclpy.duration import Duration as RclpyDuration
from rclpy.node import Node
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from marine_sim.faults import mark_status
from marine_sim.sensors import PROFILE_NAMES

from ...core.runner import read_horizon, take_samples
from ...runs import examples
from ...runs.sensor_streams import NS_PER_S, sample_stamp_ns
from ...runs.settings import SettingsError
from ...vehicles import VehicleFrames, make_vehicle
from ...vehicles import get as get_vehicle
from .. import ros_bridge as bridge
from ..ros_params import SettingsParameters, declare_extra
from ._common import (
    LOCKSTEP_QOS,
    LOCKSTEP_SETTLE_S,
    STREAM_QOS,
    RejectCounter,
    apply_scheduling_priority,
    fix_use_sim_time,
    run_node,
)

#: Longest interval integrated in one tick [s]; longer gaps (a stopped process, a paused /clock) are cut.
MAX_STEP_S = 0.5
#: Lockstep: wall time without an answer after which the current state is published again [s].
LOCKSTEP_RESEND_S = 1.0
#: Lockstep: wall time in discovery after which the unmatched topics are named in a warning [s].
LOCKSTEP_DISCOVERY_WARN_S = 10.0
#: Lockstep with exit_when_done: how long the simulator waits for its last samples to be acknowledged [s].
EXIT_ACK_TIMEOUT_S = 10.0


class SimulatorNode(Node):
    NODE_NAME = "simulator"

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.params = SettingsParameters(self, live=("true_values.", "noise."), check=self._check_plant,
                                         on_change=self._on_settings_change)
        self.publish_rate_hz = float(declare_extra(
            self, "publish_rate_hz", 50.0, "rate of the odom, accel and joint_states publications (the plant "
            "is integrated between them); keep it above the controller's sample_rate_hz", "Hz", 1.0, 1000.0))
        self.frame_id = declare_extra(self, "frame_id", "odom", "world frame of the odom pose (ENU, REP-103)")
        self.child_frame_id = declare_extra(self, "child_frame_id", "base_link",
                                            "body frame of twist and acceleration (FLU, REP-103)")
        self.lockstep = bool(declare_extra(
            self, "lockstep", False, "simulated time: publish /clock and step the plant once per controller "
            "command, as fast as possible, for duration_s (the controller needs lockstep: true too)"))
        self.command_timeout_s = float(declare_extra(
            self, "command_timeout_s", 0.3, "actuator watchdog (wall-clock mode): with no valid u_c for this "
            "long the actuators are commanded to neutral (zero) until commands come again", "s", 0.01, 60.0))
        self.lockstep_wait_subscribers = int(declare_extra(
            self, "lockstep_wait_subscribers", 0, "lockstep: number of observers (a recorder) besides the "
            "controller to wait for on each state topic (odom, accel or imu, joint_states; ground_truth: these "
            "alone) before the first sample, and with exit_when_done for their acknowledgement of the last ones, so "
            "they miss none", "", 0, 1000))
        self.exit_when_done = bool(declare_extra(
            self, "exit_when_done", False, "lockstep: shut the node down (exit code 0) once duration_s is "
            "simulated, so a script can wait for the run to end"))
        self.sensors = declare_extra(
            self, "sensors", "ideal", "sensor profile (docs/guides/sensors.md): ideal publishes the exact state on "
            "odom, accel and joint_states at every tick; typical / harsh publish each sensor at its own rate with its "
            "noise and bias (odom pose / twist, imu or accel, joint_states)", choices=PROFILE_NAMES)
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
        s = self.params.settings
        self.vehicle = make_vehicle(s.vehicle)
        self.frames = VehicleFrames(s.vehicle)
        self._init_sensors(s)
        self.plant = examples.make_plant(s)
        self.x = self.plant.initial_state()
        self.u_c = np.zeros(self.vehicle.p)
        self.max_rk4_step = s.sample_time / s.substeps
        self.rng = np.random.default_rng(s.seed)
        self.rejects = RejectCounter(self.get_logger())
        fix_use_sim_time(self)
        self.commands_received = 0
        self._last_command_time = None       # node-clock time of the last valid u_c
        self.watchdog_trips = 0
        self._watchdog_tripped = False
        self._last_time = None
        self._frozen = False

        qos = LOCKSTEP_QOS if self.lockstep else STREAM_QOS   # lockstep: deep, for an observer falling behind
        self.pub_odom = self.create_publisher(Odometry, "odom", qos)
        self.pub_accel = (self.create_publisher(AccelStamped, "accel", qos)
                          if self.suite is None or bridge.ACCEL in self.topics.values() else None)
        self.pub_imu = (self.create_publisher(Imu, "imu", qos)
                        if self.suite is not None and bridge.IMU in self.topics.values() else None)
        self.pub_truth = (self.create_publisher(Odometry, "ground_truth", qos)
                          if self.suite is not None else None)
        self.pub_joints = self.create_publisher(JointState, "joint_states", qos)
        self.sub_cmd = self.create_subscription(Float64MultiArray, "u_c", self._on_command, STREAM_QOS)
        self.fault_marks = s.faults.events.onsets()    # (time, spec) of each onset and end, in time order
        self._next_fault_mark = 0
        self._sim_t = 0.0                              # wall-clock mode, ideal sensors: the time integrated
        self.pub_faults = (self.create_publisher(DiagnosticArray, "fault_events", LOCKSTEP_QOS)
                           if self.fault_marks else None)
        if self.lockstep:
            self.pub_clock = self.create_publisher(Clock, "/clock", qos)
            self.h_ns = int(round(1e9 / s.sample_rate_hz))
            self.k = 0
            self.steps = int(round(s.duration_s / s.sample_time))
            self._state = "discovery"         # discovery → settle → waiting (for u_c of step k) → done
            self._since = time.monotonic()
            self.timer = self.create_timer(0.01, self._lockstep_watch,
                                           clock=RclpyClock(clock_type=ClockType.STEADY_TIME))
            rate = f"lockstep, {self.steps + 1} samples of {s.sample_time:g} s"
        else:
            self.timer = self.create_timer(1.0 / self.publish_rate_hz, self._tick)
            rate = f"{self.publish_rate_hz:g} Hz"
        if self.suite is not None:
            rate += "; sensors " + self.sensors + ": " + ", ".join(
                f"{q} on {self.topics[q]} at {ch.rate_hz:g} Hz" for q, ch in self.suite.channels.items())
        self.get_logger().info(
            f"simulating {s.vehicle} (true values {examples.true_values(s)}) at {rate}; "
            f"actuators {list(self.vehicle.actuator_names)}")

    # -- parameters ---------------------------------------------------------------------------
    @staticmethod
    def _check_plant(settings):
        """The plant can be built, and each true time constant is at least the RK4 step (h / substeps): a
        shorter lag is integrated unstably (RK4 on u̇ = (u_c − u)/T needs step/T < 2.8) and, beyond that,
        is no lag the sampled loop could see.
        """
        examples.make_plant(settings)
        step = 1.0 / (settings.sample_rate_hz * settings.substeps)
        veh = get_vehicle(settings.vehicle)
        short = [f"true_values.{k}: {settings.true_values[k]:g} s is shorter than the simulator's integration "
                 f"step {step:g} s (1 / (sample_rate_hz · substeps))"
                 for k in veh.time_constant_names if k in settings.true_values and settings.true_values[k] < step]
        if short:
            raise SettingsError("; ".join(short))

    def _on_settings_change(self, settings, names):
        self.plant = examples.make_plant(settings)   # same state layout: x carries over
        self.get_logger().info(f"applied {', '.join(names)}: true values now {examples.true_values(settings)}")

    # -- faults ---------------------------------------------------------------------------------
    def _apply_faults(self, t, stamp=None):
        """The faults at simulated time t [s] on the plant (``set_time``, the hold interval from t), and each
        onset or end reached so far published once on ``fault_events`` (stamped ``stamp``, default t).
        """
        if not self.fault_marks:
            return
        self.plant.set_time(t)
        marks = self.fault_marks
        while self._next_fault_mark < len(marks) and marks[self._next_fault_mark][0] <= t + 1e-9:
            status = mark_status(marks[self._next_fault_mark], t)
            self._next_fault_mark += 1
            self.pub_faults.publish(bridge.diagnostic_array(
                stamp if stamp is not None else Time(nanoseconds=int(round(t * NS_PER_S))).to_msg(), [status]))
            self.get_logger().warning(f"fault {status[3]} at t = {t:g} s")

    # -- command --------------------------------------------------------------------------------
    def _on_command(self, msg: Float64MultiArray):
        u_c, reason, detail = bridge.command_from_message(msg, self.vehicle.actuator_names)
        if u_c is None:
            self.rejects.reject("u_c", reason, detail)
            return
        self.u_c = u_c
        self.commands_received += 1
        self._last_command_time = self.get_clock().now()
        if self._watchdog_tripped:
            self._watchdog_tripped = False
            self.get_logger().info("actuator watchdog: commands are back")
        if self.lockstep:
            self._lockstep_command()

    # -- integration and publication ------------------------------------------------------------
    def _advance(self, dt: float):
        if self._frozen or dt <= 0.0:
            return
        self.plant.substeps = max(1, int(math.ceil(dt / self.max_rk4_step - 1e-9)))
        self._apply_faults(self._sim_t)
        x = self.plant.propagate(self.x, self.u_c, dt)
        self._sim_t += dt
        if not np.all(np.isfinite(x)):
            self._frozen = True
            self.get_logger().error("the plant state became non-finite; integration stopped (restart the node)")
            return
        self.x = x

    def _watchdog(self, now):
        """Neutral actuators when the controller has gone quiet (it died, or its link did)."""
        if self._last_command_time is None or self._watchdog_tripped:
            return
        if (now - self._last_command_time).nanoseconds * 1e-9 > self.command_timeout_s:
            self.u_c = np.zeros(self.vehicle.p)
            self._watchdog_tripped = True
            self.watchdog_trips += 1
            self.get_logger().warning(f"actuator watchdog: no u_c for {self.command_timeout_s:g} s; "
                                      "actuators commanded to neutral")

    def _tick(self):
        now = self.get_clock().now()
        self._watchdog(now)
        if self.suite is not None:
            self._tick_sensors(now)
            return
        if self._last_time is not None:
            dt = (now - self._last_time).nanoseconds * 1e-9
            if dt > MAX_STEP_S:
                self.get_logger().warning(f"{dt:.3f} s since the last tick; integrating {MAX_STEP_S} s only",
                                          throttle_duration_sec=5.0)
                dt = MAX_STEP_S
            self._advance(dt)
        self._last_time = now
        self.publish_state(now.to_msg())

    # -- lockstep ---------------------------------------------------------------------------------
    def _short_of_subscribers(self) -> list[str]:
        """State topics with fewer subscribers than the controller plus ``lockstep_wait_subscribers``
        observers (ground_truth, which the controller does not read: the observers alone).
        """
        n = self.lockstep_wait_subscribers
        wanted = [(p, 1 + n) for p in (self.pub_odom, self.pub_accel, self.pub_imu, self.pub_joints) if p is not None]
        if self.pub_truth is not None:
            wanted.append((self.pub_truth, n))
        return [p.topic_name for p, need in wanted if p.get_subscription_count() < need]

    def _controller_matched(self) -> bool:
        return not self._short_of_subscribers() and self.sub_cmd.get_publisher_count() >= 1

    def _lockstep_publish(self):
        stamp = Time(nanoseconds=self.k * self.h_ns).to_msg()
        self._apply_faults(self.k * self.params.settings.sample_time, stamp)   # as the offline loop, before t_k's state
        if self.suite is not None:   # the samples of (t_k−1, t_k] (taken while integrating), then /clock = t_k
            if self.k == 0:
                self._sample_until(-1.0, 0.0, [0.0])
            self._pending.append((self.pub_truth, self._truth_message(stamp)))
            self._publish_pending()
            self.pub_clock.publish(Clock(clock=stamp))
        else:
            self.pub_clock.publish(Clock(clock=stamp))
            self.publish_state(stamp)
        self._since = time.monotonic()

    def _lockstep_watch(self):
        now = time.monotonic()
        if self._state == "discovery" and self._controller_matched():
            self._state, self._since = "settle", now
        elif self._state == "discovery" and now - self._since >= LOCKSTEP_DISCOVERY_WARN_S:
            unmatched = self._short_of_subscribers()
            self.get_logger().warning(f"lockstep: waiting for subscribers of {', '.join(unmatched) or 'none'} "
                                      f"(the controller + {self.lockstep_wait_subscribers} observer(s)) and a "
                                      f"u_c publisher (with sensors: {self.sensors}, the controller needs the same "
                                      "sensors parameter)", throttle_duration_sec=10.0)
        elif self._state == "settle" and now - self._since >= LOCKSTEP_SETTLE_S:
            self._state, self._wall_start = "waiting", now
            self._lockstep_publish()
        elif self._state == "waiting" and now - self._since >= LOCKSTEP_RESEND_S:
            self.get_logger().warning(f"lockstep: no command for step {self.k} within {LOCKSTEP_RESEND_S:g} s; "
                                      "publishing the state again", throttle_duration_sec=5.0)
            self.publish_state_again()

    def publish_state_again(self):
        # The same state and noise as before (the controller ignores a stamp it has answered already).
        stamp = Time(nanoseconds=self.k * self.h_ns).to_msg()
        if self.suite is not None:
            for pub, msg in self._sent:
                pub.publish(msg)
            self.pub_clock.publish(Clock(clock=stamp))
        else:
            self.publish_state(stamp, reuse=True)
        self._since = time.monotonic()

    def _lockstep_command(self):
        if self._state != "waiting":
            self.rejects.reject("u_c", "unexpected_in_lockstep", f"no step is waiting (state {self._state})")
            return
        if self.k == 0:
            self._wall_start = time.monotonic()   # the speed-up counts from the first answer
        if self.k >= self.steps:
            self._state = "done"
            wall = time.monotonic() - self._wall_start
            sim = self.k * self.h_ns * 1e-9
            self.get_logger().info(f"lockstep run finished: {self.k + 1} samples, {sim:g} s simulated in "
                                   f"{wall:.2f} s wall time ({sim / wall if wall > 0 else math.inf:.1f}x real time)")
            if self.exit_when_done:
                if self.lockstep_wait_subscribers > 0:   # observers (a recorder) must have every sample
                    self._wait_for_acknowledgements()
                raise SystemExit(0)
            return
        self._advance_exact(self.params.settings.sample_time)
        self.k += 1
        self._lockstep_publish()

    def _wait_for_acknowledgements(self):
        """Before exiting: until every matched reader has acknowledged the state samples (at most
        :data:`EXIT_ACK_TIMEOUT_S`). A reliable writer's unacknowledged samples die with the process: a
        recorder behind the loop lost the run's last 0.4 s of odom, accel and joint_states (1 of 4
        record_example runs at load average 20 on 2 cores). Acknowledgements follow the writer's
        heartbeat, so this costs about 2.2 s per run (measured); hence only with observers.
        """
        pubs = [p for p in (self.pub_odom, self.pub_accel, self.pub_imu, self.pub_truth, self.pub_joints,
                            self.pub_clock) if p is not None]
        start = time.monotonic()
        end = start + EXIT_ACK_TIMEOUT_S
        for pub in pubs:
            left = max(0.0, end - time.monotonic())
            if not pub.wait_for_all_acked(RclpyDuration(seconds=left)):
                self.get_logger().warning(f"lockstep: {pub.topic_name} not acknowledged by every subscriber "
                                          f"within {EXIT_ACK_TIMEOUT_S:g} s of the end; exiting anyway")
                return
        self.get_logger().info(f"lockstep: the last samples acknowledged by every subscriber "
                               f"({time.monotonic() - start:.2f} s)")

    def _advance_exact(self, h):
        """One hold interval with the configured substeps, as the offline runner does."""
        self.plant.substeps = self.params.settings.substeps
        if self.suite is not None:   # split at the sensor instants the runner splits at, sampling there
            k = self.k
            x = self._sample_until(k * h, (k + 1) * h, [(k + 1 + j) * h for j in range(self._ahead)])
        else:
            x = self.plant.propagate(self.x, self.u_c, h)
        if not np.all(np.isfinite(x)):
            self._state = "done"
            self.get_logger().error("the plant state became non-finite; lockstep run stopped")
            return
        self.x = x

    # -- sensors (typical / harsh profiles) -------------------------------------------------------
    def _init_sensors(self, s):
        """The sensor suite of ``sensors`` (None for ideal): the offline runner's, same seed and reader."""
        self.suite = None
        self._pending, self._sent = [], []
        if self.sensors == "ideal":
            return
        if self.frames.spatial:   # the windowed sensor streams carry planar blocks only
            raise SettingsError(f"sensors: {self.sensors!r} is not available over ROS for the 6-DOF "
                                f"{s.vehicle}; use sensors: ideal (offline, reproduce --sensors)")
        try:
            self.suite = examples.make_sensors(s, self.sensors)
        except ValueError as exc:
            raise SettingsError(f"sensors: {exc}") from None
        self.suite.average_s = s.sample_time          # as examples.run: the controller reads every sample
        self.topics = {q: bridge.sensor_topic(self.frames, q) for q in self.suite.channels}
        self._ahead = read_horizon(self.suite, s.sample_time)
        n, p = self.vehicle.n, self.vehicle.p
        block = {"eta": "pose", "v": "twist", "v_dot": "accel"}
        self._cov = {q: bridge.planar_covariance(self.frames, block[q], np.diag(self.suite.covariance(q, n)))
                     for q in self.suite.channels if q != "u"}
        self._zero_n, self._u_size = np.zeros(n), p
        self._t_start_ns = None                       # wall-clock mode: node time of sensor time 0

    def _sample_until(self, t0, t1, reads):
        """Integrate from t0 to t1 [s] (u_c held) as the offline runner does, sampling every sensor instant
        in (t0, t1] that a read in ``reads`` sees; queue the samples' messages; returns the state at t1.
        """
        taken = []
        suite = self.suite

        class _Taking:                      # the suite, noting each sample taken
            needed_instants = staticmethod(suite.needed_instants)

            @staticmethod
            def sample(q, i, value):
                y = suite.sample(q, i, value)
                taken.append((sample_stamp_ns(suite.channels[q], i), q, y))
                return y

        x = take_samples(_Taking, t0, t1, reads, self.x, self.plant, self.u_c)
        by_stamp = {}
        for st, q, y in taken:
            by_stamp.setdefault(st, {})[q] = y
        for st in sorted(by_stamp):
            self._pending.extend(self._sample_messages(st, by_stamp[st]))
        return x

    def _sample_messages(self, stamp_ns, samples):
        """(publisher, message) of the samples taken at one instant (stamp_ns [ns] of sensor time)."""
        offset = self._t_start_ns or 0
        stamp = Time(nanoseconds=offset + stamp_ns).to_msg()
        z = self._zero_n
        out = []
        if "eta" in samples or "v" in samples:
            pose = self.frames.to_ros(samples["eta"], z, z).pose if "eta" in samples else None
            twist = self.frames.to_ros(z, samples["v"], z).twist if "v" in samples else None
            out.append((self.pub_odom, bridge.odom_sample(stamp, self.frame_id, self.child_frame_id, pose,
                                                          self._cov.get("eta"), twist, self._cov.get("v"))))
        if "v_dot" in samples:
            acc = self.frames.to_ros(z, z, samples["v_dot"]).accel
            if self.topics["v_dot"] == bridge.IMU:
                out.append((self.pub_imu, bridge.imu_sample(stamp, self.child_frame_id, acc, self._cov["v_dot"])))
            else:
                out.append((self.pub_accel, bridge.accel_sample(stamp, self.child_frame_id, acc)))
        if "u" in samples:
            out.append((self.pub_joints, bridge.joint_sample(stamp, self.child_frame_id, self.vehicle.actuator_names,
                                                             samples["u"])))
        return out

    def _publish_pending(self):
        for pub, msg in self._pending:
            pub.publish(msg)
        self._sent, self._pending = self._pending, []

    def _tick_sensors(self, now):
        """Wall-clock mode with a sensor profile: integrate to now, publishing each sample at its instant."""
        if self._t_start_ns is None:
            self._t_start_ns = now.nanoseconds
            self._sensor_t = 0.0
            self._sample_until(-1.0, 0.0, [0.0])
            self._publish_pending()
            return
        t1 = (now.nanoseconds - self._t_start_ns) / NS_PER_S
        dt = t1 - self._sensor_t
        if dt > MAX_STEP_S:
            self.get_logger().warning(f"{dt:.3f} s since the last tick; integrating {MAX_STEP_S} s only",
                                      throttle_duration_sec=5.0)
            self._sensor_t, dt = t1 - MAX_STEP_S, MAX_STEP_S
        if self._frozen or dt <= 0.0:
            return
        h = self.params.settings.sample_time
        self.plant.substeps = max(1, int(math.ceil(dt / self.max_rk4_step - 1e-9)))
        reads = [self._sensor_t + h * (j + 1) for j in range(int(math.ceil(dt / h)))] + [t1]
        self._apply_faults(self._sensor_t)
        x = self._sample_until(self._sensor_t, t1, reads)
        self._sensor_t = t1
        if not np.all(np.isfinite(x)):
            self._frozen, self._pending = True, []
            self.get_logger().error("the plant state became non-finite; integration stopped (restart the node)")
            return
        self.x = x
        self._pending.append((self.pub_truth, self._truth_message(now.to_msg())))
        self._publish_pending()

    def _truth_message(self, stamp):
        """``ground_truth``: the plant's exact state (an Odometry with zero covariances), for logs and
        for judging a run on the truth; no controller input.
        """
        eta, v, v_dot, _ = self.plant.measure(self.x)
        st = self.frames.to_ros(eta, v, v_dot)
        zero = np.zeros((3, 3))
        return bridge.odom_sample(stamp, self.frame_id, self.child_frame_id, st.pose, zero, st.twist, zero)

    def measurements(self, reuse=False):
        """(η, v, v̇, u) of the current state, with the configured measurement noise.

        The noise is drawn in the offline runner's order (v, v̇, η, u); ``reuse`` returns the previous
        draw again (a lockstep resend).
        """
        if reuse and getattr(self, "_last_measurements", None) is not None:
            return self._last_measurements
        eta, v, v_dot, u = self.plant.measure(self.x)
        noise = self.params.settings.noise
        meas = {"eta": eta, "v": v, "v_dot": v_dot, "u": u}
        for key in ("v", "v_dot", "eta", "u"):
            sigma = getattr(noise, key)
            if sigma > 0:
                meas[key] = meas[key] + self.rng.normal(0.0, sigma, meas[key].shape)
        self._last_measurements = (meas["eta"], meas["v"], meas["v_dot"], meas["u"])
        return self._last_measurements

    def publish_state(self, stamp, reuse=False):
        eta, v, v_dot, u = self.measurements(reuse)
        u_dot = (self.u_c - self.plant.split(self.x)[2]) / self.plant.T          # u̇ of (3)
        odom, acc, js = bridge.measurement_messages(self.frames.to_ros(eta, v, v_dot), u, u_dot, stamp,
                                                    self.frame_id, self.child_frame_id, self.vehicle.actuator_names,
                                                    self.child_frame_id)
        self.pub_odom.publish(odom)
        self.pub_accel.publish(acc)
        self.pub_joints.publish(js)

    def summary(self) -> str:
        return f"commands received: {self.commands_received}; rejected: {self.rejects.summary()}"


def main(args=None):
    return run_node(SimulatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
