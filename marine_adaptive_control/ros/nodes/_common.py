"""Pieces the nodes share: the Jazzy ``main`` shape, QoS profiles, message checks, reject counters."""

from __future__ import annotations

import errno
import math
import os
import sys
import time

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ...core.supervisor import RejectCounts
from ...runs.settings import SettingsError

#: Measurements (odom, accel, joint_states) and commands: reliable, volatile, a short queue. The
#: controller subscribes to measurements best-effort (see :data:`MEASUREMENT_SUB_QOS`).
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)

#: Measurement subscriptions: best effort matches both reliable and best-effort publishers (a real
#: vehicle's drivers often publish best effort); only the newest sample is used anyway.
MEASUREMENT_SUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                                 reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)

#: Lockstep topics (the simulator's state and /clock, the controller's outputs and its subscriptions):
#: reliable and deep. The loop itself has one sample in flight, but an observer (the recorder) is not
#: in the loop: a reliable keep-last writer repairs only what its history still holds, so a recorder
#: starved of CPU, falling behind by more than the depth, loses samples for good. Measured with depth 10
#: on the simulator's topics and 100 on the controller's: runs of steps lost in 3 of 18 record_example
#: runs at load average 30 on 2 cores; a 150 s BlueROV2 run at 100 Hz at load 20 recorded 14886 / 14959
#: of 15001 odom / u_c. 1000 samples (100 s of a 10 Hz run, 10 s of a 100 Hz one) cover such stalls.
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)

#: Lockstep: wall time to wait, once a node's side of the discovery is complete, before the first
#: lockstep message [s]: the other side (the remote reader learning of this node's writers) is a
#: separate announcement, and a volatile reader misses what is published before it has matched.
LOCKSTEP_SETTLE_S = 0.5

#: Set-point subscriptions come in pairs (see controller.py): a reliable *volatile* one, compatible with
#: every reliable publisher (volatile, like ``ros2 topic pub``'s default, or transient-local), and a
#: reliable *transient-local* one, which alone receives the latched sample of a transient-local
#: publisher that published before the controller started (a volatile reader never gets history;
#: a transient-local reader does not match a volatile writer). Depth 1: only the newest set-point counts.
REFERENCE_SUB_QOS_VOLATILE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                        reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.VOLATILE)
REFERENCE_SUB_QOS_LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                       reliability=ReliabilityPolicy.RELIABLE,
                                       durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Seconds between repeated warnings about rejected messages (per topic and reason).
WARN_THROTTLE_S = 2.0

#: Largest accepted deviation of a quaternion's norm from 1.
QUATERNION_NORM_TOL = 1e-3


def all_finite(values) -> bool:
    return all(math.isfinite(x) for x in values)


class RejectCounter:
    """Counts rejected messages by ``topic: reason`` and warns at most every :data:`WARN_THROTTLE_S` per key.

    The counting and throttling are :class:`~marine_adaptive_control.core.supervisor.RejectCounts`;
    this adds the logger. (rclpy's own ``throttle_duration_sec`` throttles per call site, which would
    let one reason hide another.)
    """

    def __init__(self, logger):
        self.logger = logger
        self._counts = RejectCounts(WARN_THROTTLE_S)

    @property
    def counts(self):
        return self._counts.counts

    def reject(self, topic: str, reason: str, detail: str = "") -> None:
        key = f"{topic}: {reason}"
        if self._counts.reject(key, time.monotonic()):
            self.logger.warning(f"rejected on {key} ({self.counts[key]} so far){': ' + detail if detail else ''}")

    def summary(self) -> str:
        return self._counts.summary()


def fix_use_sim_time(node) -> None:
    """Refuse any later change of ``use_sim_time`` (with the reason), instead of switching clocks live.

    Switching a running node from wall time to ``/clock`` (or back) moves its clock by decades under
    the measurement stamps, the timeouts and the timers: every message is then rejected as badly
    stamped and, without ``/clock``, the timers never fire again — a silent stop. The clock is chosen
    at start (``-p use_sim_time:=true``); a ``ros2 param set`` of it is refused.
    """
    start = bool(node.get_parameter("use_sim_time").value)

    def on_set(params):
        for p in params:
            if p.name == "use_sim_time" and p.value != start:
                return SetParametersResult(
                    successful=False, reason=f"use_sim_time is fixed at start ({str(start).lower()}): switching "
                    "the clock of a running node would stop its commands; restart it with -p use_sim_time:=...")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


#: ``scheduling_priority``'s choices: ``default`` leaves the process as it was started; ``elevated`` puts every
#: thread of the node's process under the real-time round-robin policy at ``scheduling_rt_priority``
#: (docs/guides/running-over-ros.md, "Scheduling priority").
SCHEDULING_PRIORITIES = ("default", "elevated")
#: ``scheduling_rt_priority``'s default and range: low real-time priorities, below the kernel's own threaded
#: interrupt handlers (50), so a node never delays the interrupts its own messages arrive by.
ELEVATED_RT_PRIORITY, MAX_RT_PRIORITY = 10, 49


def _thread_ids():
    """The ids of every thread of this process (Linux: /proc/self/task), else [0] (the calling thread)."""
    try:
        return sorted(int(t) for t in os.listdir("/proc/self/task"))
    except OSError:
        return [0]


def _policy_name(policy: int) -> str:
    names = {os.SCHED_OTHER: "SCHED_OTHER", os.SCHED_RR: "SCHED_RR", os.SCHED_FIFO: "SCHED_FIFO"}
    return names.get(policy, f"policy {policy}")


def set_process_round_robin(priority: int) -> dict:
    """Put every thread of this process under ``SCHED_RR`` at ``priority``; threads started later inherit it
    from their creator. On Linux a scheduling policy belongs to a thread, not to the process, so the threads
    rclpy and the DDS middleware have already started (its receive and event threads) are set one by one.

    Returns ``{"threads": count set, "previous": the calling thread's policy before (a name)}``. Raises
    :class:`PermissionError` when the system refuses (a real-time policy needs CAP_SYS_NICE, or an RLIMIT_RTPRIO
    that allows the priority); the threads already set are then put back, so a refusal changes nothing.
    """
    done = []
    previous = _policy_name(os.sched_getscheduler(0))
    try:
        for tid in _thread_ids():
            try:
                before = (os.sched_getscheduler(tid), os.sched_getparam(tid))
                os.sched_setscheduler(tid, os.SCHED_RR, os.sched_param(int(priority)))
            except ProcessLookupError:      # the thread ended in between
                continue
            done.append((tid, before))
    except OSError as exc:
        for tid, (policy, param) in done:
            try:
                os.sched_setscheduler(tid, policy, param)
            except OSError:
                pass
        if exc.errno in (errno.EPERM, errno.EACCES):
            raise PermissionError(exc.errno, exc.strerror) from None
        raise
    return {"threads": len(done), "previous": previous}


def apply_scheduling_priority(node, priority: str, rt_priority: int) -> bool:
    """The ``scheduling_priority`` / ``scheduling_rt_priority`` parameters at start: ``elevated`` puts the
    process's threads under ``SCHED_RR`` at ``rt_priority`` (:func:`set_process_round_robin`) and says what it got
    in one line; a refusal is one warning and the node runs on at the priority it was started with. Returns True
    when elevated.
    """
    if priority != "elevated":
        return False
    log = node.get_logger()
    try:
        got = set_process_round_robin(rt_priority)
    except OSError as exc:
        log.warning(f"scheduling_priority elevated: the system refused SCHED_RR priority {rt_priority} "
                    f"({exc.strerror or exc}; it needs CAP_SYS_NICE, e.g. root, or an RLIMIT_RTPRIO of at least "
                    f"{rt_priority}); running at the priority the process was started with "
                    f"({_policy_name(os.sched_getscheduler(0))}, nice {os.getpriority(os.PRIO_PROCESS, 0)})")
        return False
    log.info(f"scheduling_priority elevated: {_policy_name(os.sched_getscheduler(0))} priority "
             f"{os.sched_getparam(0).sched_priority} (was {got['previous']}) on {got['threads']} thread(s)")
    return True


#: how long a take_message error waits for a signal's context shutdown to finish before it counts as real [s]
SHUTDOWN_RACE_WAIT_S = 1.0


def _shutdown_under_way(exc: RuntimeError, wait_s: float = SHUTDOWN_RACE_WAIT_S) -> bool:
    """True when the context is shut down, or is shut down within ``wait_s`` after rclpy's take_message
    failed to convert a message (the SIGINT race of :func:`run_node`); False for any other error.
    """
    if not rclpy.ok():
        return True
    if "Unable to convert call argument" not in str(exc):
        return False
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        time.sleep(0.01)
        if not rclpy.ok():
            return True
    return False


def run_node(factory, args=None) -> int:
    """Jazzy's node ``main``: init with ``args``, spin, shut down cleanly on Ctrl-C or external shutdown.

    Returns the process exit code: 0, or 2 when the parameters are invalid (the reason is logged).
    """
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError as exc:
        # A SIGINT that shuts the context down while the executor is taking a message makes rclpy's
        # take_message raise "Unable to convert call argument" (seen at the end of a 1 kHz flood, and once in
        # a CI run at a plain Ctrl-C, raised before the signal's shutdown had finished): that is the shutdown
        # the signal asked for. A context that stays up is a real error.
        if not _shutdown_under_way(exc):
            raise
    except SystemExit as exc:   # a node ending its own run (e.g. the simulator's exit_when_done)
        code = exc.code if isinstance(exc.code, int) else 0
    except SettingsError as exc:
        rclpy.logging.get_logger(getattr(factory, "NODE_NAME", "marine_adaptive_control")).fatal(
            f"invalid parameters: {exc}")
        code = 2
    finally:
        if node is not None:
            summary = node.summary() if hasattr(node, "summary") else ""
            if summary:
                if rclpy.ok():
                    node.get_logger().info(summary)
                else:   # the context is shut down (Ctrl-C): rosout is gone, write to stderr
                    print(f"[{node.get_name()}] {summary}", file=sys.stderr, flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
