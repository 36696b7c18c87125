#!/usr/bin/env python3
"""The wall-clock control loop over DDS: command period and state-to-command latency, as JSON.

Starts simulator (50 Hz), controller (10 Hz) and recorder as separate processes (found through the
ament index, as ``ros2 run`` does) on a private domain, and listens with a probe node:

* period: intervals between received u_c messages (p50 / p99 / max, ms);
* latency: state-to-command = age of the state the controller used at its tick (``state_age_s`` of
  ``controller_state``) + the time from the tick to the probe receiving u_c (ms).

Three phases in one command: quiet, with two competing busy processes (one per core), and under a flood of
malformed messages (~200 Hz of NaN / out-of-range / unstamped odom, accel, joint_states and set-points from
another process, which the controller must reject without missing its period); the JSON gives each and
the busy / quiet ratios. (The end-to-end tests check that the flood never reaches the law; its cost to the
period is measured here.) Needs the colcon install space (run under ``bash scripts/dev.sh`` or after
``source install/setup.bash``):

    python bench/dds_loop.py [--seconds 30]
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from marine_adaptive_control.cli.run_examples import executable  # noqa: E402
from marine_adaptive_control.runs.settings import config_dir  # noqa: E402


def stats(x):
    x = np.asarray(x) * 1e3
    return {"n": int(x.size), "p50_ms": float(np.percentile(x, 50)), "p99_ms": float(np.percentile(x, 99)),
            "max_ms": float(x.max()), "mean_ms": float(x.mean())}


#: A process publishing malformed measurements and set-points at about 200 Hz (the ``malformed_flood`` phase).
FLOOD = r"""
import time
import rclpy
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
rclpy.init()
node = rclpy.create_node("malformed_flood", namespace="/rov")
nan, inf = float("nan"), float("inf")
bad, huge, skew, acc = Odometry(), Odometry(), Odometry(), AccelStamped()
bad.twist.twist.linear.x = nan
huge.pose.pose.orientation.w = 1.0
huge.twist.twist.linear.x = 1e9
skew.pose.pose.orientation.w = 0.3
acc.accel.linear.x = inf
garbage = [(node.create_publisher(Odometry, "odom", 10), m) for m in (bad, huge, skew)] + [
    (node.create_publisher(AccelStamped, "accel", 10), acc),
    (node.create_publisher(JointState, "joint_states", 10), JointState(name=["propeller"], position=[nan])),
    (node.create_publisher(Float64, "reference/speed", 10), Float64(data=nan))]
i = 0
while True:
    pub, msg = garbage[i % len(garbage)]
    pub.publish(msg)
    i += 1
    time.sleep(0.005)
"""


def measure(seconds, domain_id):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, Float64MultiArray

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id, args=[])
    node = rclpy.create_node("dds_loop_probe", context=ctx, namespace="/rov")
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    cmds, states = [], []
    node.create_subscription(Float64MultiArray, "u_c", lambda m: cmds.append(time.time()), 100)
    node.create_subscription(JointState, "controller_state", lambda m: states.append(
        (time.time(), m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.position[-1])), 100)
    pub = node.create_publisher(Float64, "reference/speed", 10)
    end = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    pub.publish(Float64(data=1.0))

    def spin(t):
        end = time.monotonic() + t
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)

    spin(5.0)                                   # settle
    results = {}
    for phase in ("quiet", "two_busy_processes", "malformed_flood"):
        hogs = []
        if phase == "two_busy_processes":
            hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
            spin(1.0)
        if phase == "malformed_flood":
            hogs = [subprocess.Popen([sys.executable, "-c", FLOOD], stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)]
            spin(3.0)                           # its start-up and discovery
        c0, s0 = len(cmds), len(states)
        spin(seconds)
        for h in hogs:
            h.kill()
            h.wait()
        c = cmds[c0:]
        lat = [(recv - stamp) + age for recv, stamp, age in states[s0:]]
        results[phase] = {"period": stats(np.diff(c)), "state_to_command_latency": stats(lat)}
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    return results


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="length of each phase [s]")
    ap.add_argument("--domain-id", type=int, default=97)
    ap.add_argument("--controller-nice", type=int, default=0,
                    help="run the controller with this niceness (e.g. -10: above the competing processes; root)")
    args = ap.parse_args(argv)
    os.environ.update(ROS_DOMAIN_ID=str(args.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    cfg = config_dir() / "rov_speed.yaml"
    common = ["--ros-args", "--params-file", str(cfg), "-r", "__ns:=/rov"]
    tmp = tempfile.mkdtemp()
    def cmd(n):
        if n == "controller" and args.controller_nice:
            return ["nice", "-n", str(args.controller_nice)] + executable(n)
        return executable(n)

    procs = [subprocess.Popen(cmd(n) + common + extra, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
             for n, extra in (("simulator", []), ("controller", []),
                              ("recorder", ["-p", f"output:={tmp}/loop.mcap"]))]
    try:
        res = measure(args.seconds, args.domain_id)
    finally:
        for p in procs:
            os.killpg(p.pid, signal.SIGINT)
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
    q, b = res["quiet"], res["two_busy_processes"]
    res["ratios_busy_over_quiet"] = {
        "period_p99": b["period"]["p99_ms"] / q["period"]["p99_ms"],
        "latency_p99": b["state_to_command_latency"]["p99_ms"] / q["state_to_command_latency"]["p99_ms"]}
    res["target"] = "p99 period within 100 ± 5 ms"
    res["meets_target"] = {ph: abs(res[ph]["period"]["p99_ms"] - 100) <= 5 and res[ph]["period"]["p50_ms"] > 95
                           for ph in ("quiet", "two_busy_processes", "malformed_flood")}
    print(json.dumps({"benchmark": "dds_loop", "cpus": os.cpu_count(), "seconds_per_phase": args.seconds,
                      "controller_nice": args.controller_nice,
                      "results": res}, indent=2))


if __name__ == "__main__":
    main()
