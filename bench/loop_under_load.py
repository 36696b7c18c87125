#!/usr/bin/env python3
"""The wall-clock control loops under CPU contention, at default and elevated scheduling priority, as JSON.

Two loops, each the simulator and the controller as separate processes over real DDS (found through the ament
index, as ``ros2 run`` does), wall clock, the config's own set-point schedule (``setpoint_source: schedule``):

* ``rov_speed``: 1 DOF at 10 Hz (period 100 ms; simulator at 50 Hz);
* ``bluerov2_heavy``: 6 DOF, eight thrusters, at 100 Hz (period 10 ms; simulator at 200 Hz).

Each is measured quiet, and with 2 and 8 competing busy processes (``while True: pass``, normal policy) on
this machine, with both nodes at ``scheduling_priority: default`` and at ``elevated`` (SCHED_RR at
``scheduling_rt_priority``, 10 by default); and, for comparison, with 8 busy processes and both nodes at a
nice value instead (``--nice``, -10: this script renices every thread of the two processes). Every
configuration starts fresh nodes, waits for the law to run, starts the busy processes, and measures for
``--seconds`` from what the controller itself publishes:

* period: intervals between the stamps of consecutive ``wrench`` messages (published at every tick, stepped,
  held or neutral, stamped with the tick's time): p50 / p99 / max [ms];
* judged stale: the ticks of the window at which the controller did not step its law because its measurements
  were older than ``measurement_hold_s`` (hold) or ``measurement_timeout_s`` (neutral) — a ``wrench`` stamp
  with no ``estimates`` of the same stamp — as a fraction of the window's ticks; and the controller's own
  counters over the whole run (``control: hold`` and ``control: stale_measurements`` of the summary it logs
  at shutdown; the law steps it counts).

The probe (this process) runs under SCHED_RR at priority 1 (below the nodes) when the system permits, so that
it does not lose messages under load (a lost message would look like a long period); every child (nodes,
busy processes) is started under the normal policy (``chrt --other 0``), and each row gives the policy,
real-time priority and nice value its node threads and busy processes actually had, read from /proc, and the
law steps per second the controller reported on ``/diagnostics``. Ratios: each configuration's p99 period
over the quiet one's (the baseline). Target (elevated, 8 busy processes): p99 period within 10 % of the
period and no tick judged stale. Needs the colcon install space (``bash scripts/dev.sh`` or ``source
install/setup.bash``); the elevated rows need CAP_SYS_NICE (root):

    python bench/loop_under_load.py [--seconds 20] [--quick]
"""

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from marine_adaptive_control.cli.run_examples import executable  # noqa: E402
from marine_adaptive_control.ros.nodes._common import set_process_round_robin  # noqa: E402
from marine_adaptive_control.runs.settings import config_dir  # noqa: E402

#: (name, config, namespace, controller period [s], simulator publish rate [Hz]).
LOOPS = (("rov_speed", "rov_speed.yaml", "/rov", 0.1, 50.0),
         ("bluerov2_heavy", "offline/bluerov2_heavy.yaml", "/bluerov2", 0.01, 200.0))
BUSY = (2, 8)
#: Seconds to wait for the law's first steps after the nodes start (a loaded machine imports slowly).
START_TIMEOUT_S = 60.0
#: Seconds between starting the busy processes and the window.
WARMUP_S = 2.0
TARGET_P99_FRACTION = 0.10


def stats_ms(x):
    x = np.asarray(x, float) * 1e3
    if x.size == 0:
        return {"n": 0}
    return {"n": int(x.size), "p50_ms": float(np.percentile(x, 50)), "p99_ms": float(np.percentile(x, 99)),
            "max_ms": float(x.max()), "mean_ms": float(x.mean())}


def _stamp(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Probe:
    """A node in this process listening to the controller's wrench, estimates and /diagnostics."""

    def __init__(self, domain_id, ns):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id, args=[])
        self.node = rclpy.create_node("loop_under_load_probe", context=self.ctx, namespace=ns)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.ticks, self.steps, self.law_steps = [], [], []    # stamps [ns]; (receive time, steps) of diagnostics
        self.node.create_subscription(WrenchStamped, "wrench", lambda m: self.ticks.append(_stamp(m)), qos)
        self.node.create_subscription(JointState, "estimates", lambda m: self.steps.append(_stamp(m)), qos)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._diagnostics, qos)

    def _diagnostics(self, msg):
        for status in msg.status:
            if status.name.endswith("control loop"):
                values = {kv.key: kv.value for kv in status.values}
                if "steps" in values:
                    self.law_steps.append((time.monotonic(), int(values["steps"])))

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)

    def close(self):
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


def _summary_counts(log_text):
    """The controller's counters from the summary it logs at shutdown."""
    out = {"steps": None, "hold": 0, "stale_measurements": 0}
    m = re.search(r"control steps: (\d+); rejected: (.*)", log_text)
    if m:
        out["steps"] = int(m.group(1))
        for key in ("hold", "stale_measurements"):
            k = re.search(rf"control: {key} ×(\d+)", m.group(2))
            out[key] = int(k.group(1)) if k else 0
    return out


def _stop(procs):
    for p in procs:
        try:
            os.killpg(p.pid, signal.SIGINT)
        except ProcessLookupError:
            pass
    for p in procs:
        try:
            p.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


#: Children start under the normal policy whatever this process runs at (the probe's SCHED_RR would
#: otherwise be inherited: busy processes under SCHED_RR starve the machine).
NORMAL = ["chrt", "--other", "0"]


def _scheduling(pid):
    """(policy, real-time priority, nice) of each thread of ``pid``, as a sorted list of distinct values."""
    names = {0: "SCHED_OTHER", 1: "SCHED_FIFO", 2: "SCHED_RR"}
    seen = set()
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            fields = Path(f"/proc/{pid}/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        # fields after the command: state is index 0 = field 3; nice field 19, rt_priority 40, policy 41
        seen.add((names.get(int(fields[38]), fields[38]), int(fields[37]), int(fields[16])))
    return sorted(seen)


def _renice(pid, nice):
    """Every thread of process ``pid`` at ``nice`` (the comparison rows: a nice value instead of SCHED_RR)."""
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            os.setpriority(os.PRIO_PROCESS, int(tid), nice)
        except ProcessLookupError:
            pass


def measure(loop, busy, priority, seconds, domain_id, logdir, nice=-10, rt_priority=10):
    """One configuration: ``priority`` is ``default``, ``elevated`` (the nodes' own parameter: SCHED_RR at
    ``rt_priority``) or ``nice`` (the alternative: this script renices every thread of both nodes to ``nice``).
    """
    name, cfg, ns, period, publish_rate = loop
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    common = ["--ros-args", "--params-file", str(config_dir() / cfg), "-r", f"__ns:={ns}",
              "-p", f"scheduling_priority:={'elevated' if priority == 'elevated' else 'default'}",
              "-p", f"scheduling_rt_priority:={rt_priority}"]
    extra = {"simulator": ["-p", f"publish_rate_hz:={publish_rate}"],
             "controller": ["-p", "setpoint_source:=schedule"]}
    logs = {n: Path(logdir) / f"{name}-{busy}-{priority}-{n}.log" for n in ("simulator", "controller")}
    procs = []
    for n in ("simulator", "controller"):
        with open(logs[n], "w") as out:
            procs.append(subprocess.Popen(NORMAL + executable(n) + common + extra[n], stdout=out,
                                          stderr=subprocess.STDOUT, env=env, start_new_session=True))
    probe = Probe(domain_id, ns)
    hogs = []
    try:
        t0 = time.monotonic()
        while len(probe.steps) < 5 and time.monotonic() - t0 < START_TIMEOUT_S:
            probe.spin(0.1)
        if len(probe.steps) < 5:
            raise RuntimeError(f"{name}: the controller did not step within {START_TIMEOUT_S:g} s; see {logdir}")
        if priority == "nice":
            for p in procs:
                _renice(p.pid, nice)
        probe.spin(1.0)
        hogs = [subprocess.Popen(NORMAL + [sys.executable, "-c", "while True: pass"]) for _ in range(busy)]
        probe.spin(WARMUP_S)
        node_scheduling = {n: _scheduling(p.pid) for n, p in zip(("simulator", "controller"), procs)}
        hog_scheduling = sorted({x for h in hogs for x in _scheduling(h.pid)})
        n_ticks, n_diag = len(probe.ticks), len(probe.law_steps)
        t_start = time.monotonic()
        probe.spin(seconds)
        t_end = time.monotonic()
        ticks = probe.ticks[n_ticks:]
        probe.spin(0.5)     # the estimates of the window's last ticks (published just after their wrench)
        steps = set(probe.steps)
        diag = [(t, s) for t, s in probe.law_steps[n_diag:] if t_start <= t <= t_end]
    finally:
        for h in hogs:
            h.kill()
            h.wait()
        probe.close()
        _stop(procs)
    ticks = np.asarray(ticks, np.int64)
    not_stepped = int(sum(1 for t in ticks if int(t) not in steps))
    counters = _summary_counts(logs["controller"].read_text(errors="replace"))
    elevated = {n: ("scheduling_priority elevated: SCHED_RR" in logs[n].read_text(errors="replace"))
                for n in logs}
    period_stats = stats_ms(np.diff(ticks) * 1e-9)
    ticks_total = (counters["steps"] or 0) + counters["hold"] + counters["stale_measurements"]
    row = {
        "loop": name, "period_ms": period * 1e3, "busy_processes": busy, "priority": priority,
        "nodes_elevated": elevated, "node_threads_policy_rtprio_nice": node_scheduling,
        "busy_processes_policy_rtprio_nice": hog_scheduling,
        "period": period_stats,
        "window": {"ticks": int(ticks.size), "not_stepped": not_stepped,
                   "judged_stale_fraction": not_stepped / max(1, ticks.size),
                   "law_steps_per_s_on_diagnostics": ((diag[-1][1] - diag[0][1]) / (diag[-1][0] - diag[0][0])
                                                      if len(diag) >= 2 else None),
                   "intervals_over_110_percent": int(np.sum(np.diff(ticks) > 1.1 * period * 1e9)),
                   "intervals_under_90_percent": int(np.sum(np.diff(ticks) < 0.9 * period * 1e9))},
        "controller_counters_whole_run": dict(counters, judged_stale_fraction=(
            (counters["hold"] + counters["stale_measurements"]) / ticks_total if ticks_total else None)),
    }
    row["meets_target"] = bool(period_stats.get("n") and period_stats["p99_ms"] <= (1 + TARGET_P99_FRACTION)
                               * period * 1e3 and not_stepped == 0)
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="length of each measurement window [s] (20)")
    ap.add_argument("--quick", action="store_true", help="6 s windows (a smoke run, about 2 minutes)")
    ap.add_argument("--rt-priority", type=int, default=10, help="scheduling_rt_priority of the elevated rows (10)")
    ap.add_argument("--nice", type=int, default=-10, help="nice value of the comparison rows (-10)")
    ap.add_argument("--loops", nargs="+", choices=[loop[0] for loop in LOOPS], default=[loop[0] for loop in LOOPS])
    ap.add_argument("--domain-id", type=int, default=93)
    args = ap.parse_args(argv)
    seconds = 6.0 if args.quick else args.seconds
    try:
        set_process_round_robin(1)      # the probe, below the nodes: it must not lose messages under load
        probe_elevated = True
    except OSError:
        probe_elevated = False
    logdir = tempfile.mkdtemp(prefix="loop_under_load.")
    t0 = time.monotonic()
    rows = []
    for loop in (lp for lp in LOOPS if lp[0] in args.loops):
        for busy, priority in [(0, "default")] + [(b, p) for p in ("default", "elevated") for b in BUSY] + [
                (max(BUSY), "nice")]:
            rows.append(measure(loop, busy, priority, seconds, args.domain_id, logdir, args.nice, args.rt_priority))
    for r in rows:
        quiet = next(q for q in rows if q["loop"] == r["loop"] and q["busy_processes"] == 0)
        if quiet["period"].get("n") and r["period"].get("n"):
            r["p99_over_quiet"] = r["period"]["p99_ms"] / quiet["period"]["p99_ms"]
    target = {r["loop"]: r["meets_target"] for r in rows if r["priority"] == "elevated" and r["busy_processes"] == 8}
    print(json.dumps({"benchmark": "loop_under_load", "cpus": os.cpu_count(), "seconds_per_window": seconds,
                      "elevated_rt_priority": args.rt_priority, "comparison_nice": args.nice,
                      "probe_sched_rr_1": probe_elevated,
                      "load_average_at_end": os.getloadavg(), "wall_time_s": time.monotonic() - t0,
                      "logs": logdir,
                      "target": "elevated, 8 busy processes: p99 period within 10 % of the period, no tick judged "
                                "stale",
                      "meets_target": target, "results": rows}, indent=2))


if __name__ == "__main__":
    main()
