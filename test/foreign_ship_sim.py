"""A minimal outside simulator for the end-to-end test of the controller's simulator contract
(docs/guides/simulator-contract.md): written here, sharing no code with ``marine_sim`` or the package.

The vessel is a frigate-class Nomoto ship that is none of the shipped examples: K = 0.18 1/s, T₁ = 27 s,
i.e. m ṙ + d r = δ with m = T₁/K = 150, d = 1/K = 5.56 (r about the body z axis pointing down, positive
to starboard; δ the rudder angle [rad], positive turns to starboard), and a rudder servo
T_δ δ̇ = δ_c − δ with T_δ = 1 s, |δ| ≤ 30° = 0.5236 rad, |δ̇| ≤ 10°/s. Integrated with RK4 at 100 Hz.

It publishes what such a simulator would, and nothing else:

* ``odom`` (nav_msgs/Odometry): pose in ``odom`` (REP-103 ENU: yaw measured from east, anticlockwise, as a
  quaternion), twist in ``base_link`` (FLU: angular.z = −r);
* ``joint_states`` (sensor_msgs/JointState): one joint ``rudder``, position δ, velocity δ̇, frame
  ``base_link``;
* lockstep only: ``/clock``.

No ``accel``, no ``imu``. It subscribes ``u_c`` (std_msgs/Float64MultiArray, one value: δ_c).

Wall clock (default): a timer at ``--rate`` Hz advances the ship over the elapsed steady time and
publishes the state stamped with the system clock. Lockstep (``--lockstep``): once the controller's
subscriptions and its u_c publisher are matched (and ``--observers`` more subscribers on each state
topic), for k = 0, 1, … it publishes the samples of (t_k−1, t_k] — odom at ``--odom-rate``, joint_states
at ``--joints-rate`` (default: both at the control rate, i.e. the state at t_k), each stamped with its
own instant i / rate — then ``/clock`` = t_k, waits for one u_c, and integrates on over the control
period ``--period``, for ``--duration`` simulated seconds; without an answer for 1 s it publishes the
newest sample of each topic and ``/clock`` again. Then it prints ``lockstep done`` and exits 0.

Run: ``python foreign_ship_sim.py [--lockstep] [--rate HZ] [--period S] [--duration S] --ros-args ...``.
"""

import argparse
import math
import sys
import time

import rclpy
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

M, D = 150.0, 5.56                   # m ṙ + d r = δ
T_SERVO, DELTA_MAX, RATE_MAX = 1.0, math.radians(30.0), math.radians(10.0)
DT = 0.01                            # integration step [s]


def derivative(state, delta_c):
    """(ψ̇, ṙ, δ̇) of the ship with its rate-limited, saturated rudder servo (NED heading ψ, FRD rate r)."""
    psi, r, delta = state
    delta_dot = max(-RATE_MAX, min(RATE_MAX, (max(-DELTA_MAX, min(DELTA_MAX, delta_c)) - delta) / T_SERVO))
    return (r, (delta - D * r) / M, delta_dot)


def rk4(state, delta_c, dt):
    k1 = derivative(state, delta_c)
    k2 = derivative([s + 0.5 * dt * k for s, k in zip(state, k1)], delta_c)
    k3 = derivative([s + 0.5 * dt * k for s, k in zip(state, k2)], delta_c)
    k4 = derivative([s + dt * k for s, k in zip(state, k3)], delta_c)
    out = [s + dt / 6.0 * (a + 2 * b + 2 * c + d) for s, a, b, c, d in zip(state, k1, k2, k3, k4)]
    out[2] = max(-DELTA_MAX, min(DELTA_MAX, out[2]))
    return out


class ForeignShip(Node):
    def __init__(self, args):
        super().__init__("foreign_ship")
        self.args = args
        self.state = [0.0, 0.0, 0.0]          # ψ (north), r, δ
        self.delta_c = 0.0
        self.pub_odom = self.create_publisher(Odometry, "odom", 10)
        self.pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self.create_subscription(Float64MultiArray, "u_c", self.on_command, 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if args.lockstep:
            self.pub_clock = self.create_publisher(ClockMsg, "/clock", 10)
            self.k, self.steps = 0, int(round(args.duration / args.period))
            self.phase, self.since = "discovery", time.monotonic()
            self.timer = self.create_timer(0.01, self.watch, clock=steady)
        else:
            self.last = time.monotonic()
            self.timer = self.create_timer(1.0 / args.rate, self.tick, clock=steady)

    def advance(self, seconds):
        n = max(1, int(round(seconds / DT)))
        for _ in range(n):
            self.state = rk4(self.state, self.delta_c, seconds / n)

    def publish(self, stamp_ns, odom=True, joints=True):
        sec, nanosec = divmod(int(stamp_ns), 10 ** 9)
        if odom:
            self.pub_odom.publish(self.odom_message(sec, nanosec))
        if joints:
            self.pub_joints.publish(self.joints_message(sec, nanosec))

    def odom_message(self, sec, nanosec):
        psi, r, _ = self.state
        odom = Odometry()
        odom.header.stamp.sec, odom.header.stamp.nanosec = sec, nanosec
        odom.header.frame_id, odom.child_frame_id = "odom", "base_link"
        yaw = math.pi / 2.0 - psi             # ENU yaw of the NED heading
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
        odom.twist.twist.angular.z = -r       # FLU
        return odom

    def joints_message(self, sec, nanosec):
        joints = JointState()
        joints.header.stamp.sec, joints.header.stamp.nanosec = sec, nanosec
        joints.header.frame_id = "base_link"
        joints.name = ["rudder"]
        joints.position = [self.state[2]]
        joints.velocity = [derivative(self.state, self.delta_c)[2]]
        return joints

    def on_command(self, msg):
        if len(msg.data) != 1 or not math.isfinite(msg.data[0]):
            return
        self.delta_c = float(msg.data[0])
        if self.args.lockstep and self.phase == "waiting":
            if self.k >= self.steps:
                self.phase = "done"
                print("lockstep done", flush=True)
                raise SystemExit(0)
            self.k += 1
            self.sample_step()
            self.publish_step()

    # -- wall clock ------------------------------------------------------------------------------
    def tick(self):
        now = time.monotonic()
        self.advance(min(now - self.last, 0.5))
        self.last = now
        self.publish(self.get_clock().now().nanoseconds)

    # -- lockstep --------------------------------------------------------------------------------
    def sample_step(self):
        """Integrate from t_k−1 to t_k, keeping the odom and joint_states samples of each rate's instants
        in (t_k−1, t_k] (at k = 0: the instant 0).
        """
        t0, t1 = (self.k - 1) * self.args.period, self.k * self.args.period
        rates = {"odom": self.args.odom_rate or 1 / self.args.period,
                 "joints": self.args.joints_rate or 1 / self.args.period}
        instants = sorted({(i, name) for name, rate in rates.items()
                           for i in range(math.floor(t0 * rate + 1e-9) + 1, math.floor(t1 * rate + 1e-9) + 1)},
                          key=lambda x: x[0] / rates[x[1]]) if self.k else [(0, "odom"), (0, "joints")]
        t, self.samples = t0 if self.k else 0.0, []
        for i, name in instants:
            stamp_ns = int(round(i * 1e9 / rates[name]))
            self.advance_to(t, stamp_ns * 1e-9)
            t = max(t, stamp_ns * 1e-9)
            sec, nanosec = divmod(stamp_ns, 10 ** 9)
            self.samples.append((self.pub_odom, self.odom_message(sec, nanosec)) if name == "odom"
                                else (self.pub_joints, self.joints_message(sec, nanosec)))
        self.advance_to(t, t1)

    def advance_to(self, t, t_end):
        if t_end > t + 1e-12:
            self.advance(t_end - t)

    def publish_step(self, resend=False):
        """The samples of (t_k−1, t_k], then /clock = t_k; on a resend the newest sample of each topic again."""
        samples = self.samples
        if resend:
            samples = [(pub, msg) for pub, msg in samples if msg is [m for p, m in samples if p is pub][-1]]
        for pub, msg in samples:
            pub.publish(msg)
        stamp_ns = int(round(self.k * self.args.period * 1e9))
        clock = ClockMsg()
        clock.clock.sec, clock.clock.nanosec = divmod(stamp_ns, 10 ** 9)
        self.pub_clock.publish(clock)
        self.since = time.monotonic()

    def watch(self):
        now = time.monotonic()
        need = 1 + self.args.observers
        if self.phase == "discovery":
            if (self.pub_odom.get_subscription_count() >= need and self.pub_joints.get_subscription_count() >= need
                    and self.count_publishers("u_c") >= 1):
                self.phase, self.since = "settle", now
        elif self.phase == "settle" and now - self.since >= 1.0:
            self.phase = "waiting"
            self.sample_step()
            self.publish_step()
        elif self.phase == "waiting" and now - self.since >= 1.0:
            self.publish_step(resend=True)    # no answer: the newest samples again (same stamps)


def main():
    argv = rclpy.utilities.remove_ros_args(sys.argv)[1:]
    parser = argparse.ArgumentParser()
    parser.add_argument("--lockstep", action="store_true")
    parser.add_argument("--rate", type=float, default=20.0, help="wall clock: publication rate [Hz]")
    parser.add_argument("--period", type=float, default=0.1, help="lockstep: control period [s]")
    parser.add_argument("--duration", type=float, default=60.0, help="lockstep: simulated time [s]")
    parser.add_argument("--observers", type=int, default=0, help="lockstep: subscribers besides the controller")
    parser.add_argument("--odom-rate", type=float, default=0.0, help="lockstep: odom rate [Hz] (0: 1 / period)")
    parser.add_argument("--joints-rate", type=float, default=0.0, help="lockstep: joint_states rate [Hz]")
    args = parser.parse_args(argv)
    rclpy.init()
    node = ForeignShip(args)
    try:
        rclpy.spin(node)
    except (SystemExit, KeyboardInterrupt):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
