"""``replay``: play a recorded MCAP log back into ROS 2, or turn it into figures and a JSON summary offline.

    ros2 run marine_adaptive_control replay run.mcap [--rate 2] [--start 10] [--topics /odom /u_c]
                                                     [--loop] [--clock [HZ]]
    ros2 run marine_adaptive_control replay run.mcap --report out/run      # offline, no ROS needed

ROS mode republishes the recorded CDR bytes unchanged, in log-time order, at the recorded timing
divided by ``--rate``, from ``--start`` seconds after the log's first message (of any topic, whatever
``--topics`` selects), on the recorded (absolute)
topic names. Each topic's publisher takes the QoS recorded in its channel's ``offered_qos_profiles``:
reliable if any recorded publisher was reliable, transient-local if any was (so a latched set-point
stays latched for late subscribers), keep-last with the largest recorded depth but at least
:data:`REPLAY_MIN_DEPTH` on volatile topics; a channel without QoS metadata gets reliable/volatile.
Why the floor: the depth is not part of QoS matching (it changes no compatibility), but it is the
writer's repair window. Played at ``--rate 10``, a 100 Hz stream is 1000 messages/s; a subscriber
process that is descheduled for a moment drops samples in the transport, and a reliable writer can
resend only what its history still holds — with the recorded depth of 10 that is 10 ms, and a run
lost one message of 401 that way under load. Latched (transient-local) topics keep their recorded
depth, because a late subscriber receives the whole history. ``--clock [HZ]`` publishes
``/clock`` from the log time (default 40 Hz) for ``use_sim_time`` nodes; a recorded ``/clock``
channel is then not republished. ``--wait-for-subscribers N`` holds the start until every publisher
has N subscribers (at most ``--wait-timeout`` s); at the end the publishers wait for reliable
subscribers to acknowledge everything.

Into live nodes: a command or state topic (``u_c``, ``odom``, ``accel``, ``imu``, ``joint_states``, the
gz-sim ``…/cmd_thrust``, a recorded ``/clock``) is not republished while a live controller or simulator
of this package runs on the graph (any namespace): recorded commands would drive a live simulator, and
recorded states a live controller. Replay looks at the graph for up to :data:`GRAPH_SETTLE_S` first
(discovery), names what it refused and why, and plays the other topics; ``--into-live-nodes`` plays
them anyway.

Offline mode (``--report OUT_DIR``) runs :func:`marine_adaptive_control.logs.log_report.write_report`:
``summary.json``, ``states.png``, ``estimates.png``, ``baseline.png``, as ``reproduce`` writes them.

Both modes read tolerantly: a truncated, crashed (``.part``) or corrupted log is used as far as it is
intact, and what was lost is printed. In ROS mode a message the middleware refuses to send (damaged
bytes that are not a valid sample of the type, such as a payload longer than a bounded type allows) is
skipped, and the count per topic is printed at the end. Exit status: 0 done, 1 nothing usable to report on / ROS error,
2 the file is unreadable (no MCAP data at all) or bad arguments.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading
import time
from pathlib import Path

from ...logs.log_report import LogReportError, write_report
from ...logs.mcap_io import (
    TOOL_MEMORY_LIMIT_BYTES,
    McapIoError,
    McapLimitError,
    ReadReport,
    read_messages,
    read_summary,
)
from ...logs.mcap_io.msgdefs import full_name
from ...runs.plotting import PlotsUnavailable, require_matplotlib
from ...runs.settings import SettingsError, load_yaml
from ..ros_bridge import stamp_msg

DEFAULT_CLOCK_HZ = 40.0
CLOCK_TOPIC = "/clock"
#: Last name components of the topics a live node of this package acts on: the commands a simulator (or
#: gz-sim) takes and the states (and clock) a controller takes.
GUARDED_TOPIC_NAMES = ("u_c", "odom", "accel", "imu", "joint_states", "cmd_thrust", "clock")
#: The package's nodes that act on those topics (their ``NODE_NAME``): a controller and a simulator.
LIVE_NODE_NAMES = ("controller", "simulator")
#: Longest look at the graph for live nodes before the first message [s] (discovery of a running graph). A live
#: node discovered only later is still caught: :class:`LiveNodeGuard` looks again before every guarded message.
GRAPH_SETTLE_S = 2.0


def _say(text):
    print(f"[replay] {text}", file=sys.stderr, flush=True)


def load(path, max_bytes=TOOL_MEMORY_LIMIT_BYTES):
    """(messages, channel summaries, read report) of a log, read tolerantly (at most ``max_bytes``
    of messages in memory: McapLimitError beyond).
    """
    report = ReadReport()
    messages = list(read_messages(path, tolerant=True, report=report, max_bytes=max_bytes))
    channels = read_summary(path, tolerant=True).channels
    return messages, channels, report


def log_problem(path):
    """Why ``path`` cannot be a log (missing, a directory, not a regular file), else None."""
    p = Path(path)
    if p.is_dir():
        return f"nothing readable: {path} is a directory, not an MCAP file"
    if not p.exists():
        return f"nothing readable: {path} does not exist"
    if not p.is_file():
        return f"nothing readable: {path} is not a regular file"
    return None


def describe_losses(report: ReadReport) -> str:
    if report.complete:
        return f"{report.path}: complete, {report.messages_total} messages"
    return "the log is damaged or incomplete; replaying what is intact:\n" + report.describe()


#: Smallest keep-last depth of a republished volatile topic (see the module docstring).
REPLAY_MIN_DEPTH = 1000


def qos_from_profiles(profiles):
    """An rclpy QoSProfile for republishing a topic with the recorded offered profiles (list of dicts)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if not profiles:
        return QoSProfile(depth=REPLAY_MIN_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    reliable = any(str(p.get("reliability")) == "reliable" for p in profiles)
    latched = any(str(p.get("durability")) == "transient_local" for p in profiles)
    depths = [int(p.get("depth", 10) or 10) for p in profiles if isinstance(p.get("depth", 10), int)]
    keep_all = any(str(p.get("history")) == "keep_all" for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=max(depths or [10]) if latched else max(depths + [REPLAY_MIN_DEPTH]),
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def guarded(topic: str) -> bool:
    """A command or state topic (see :data:`GUARDED_TOPIC_NAMES`)."""
    return topic.rstrip("/").rsplit("/", 1)[-1] in GUARDED_TOPIC_NAMES


def live_nodes(names_and_namespaces) -> list:
    """The fully qualified names of this package's live controllers and simulators among ``(name, namespace)``."""
    return sorted(f"{ns.rstrip('/')}/{name}" for name, ns in names_and_namespaces if name in LIVE_NODE_NAMES)


def _find_live_nodes(node, stop) -> list:
    """Live controllers and simulators on the graph, looked for during at most :data:`GRAPH_SETTLE_S`."""
    deadline = time.monotonic() + GRAPH_SETTLE_S
    while True:
        found = live_nodes(node.get_node_names_and_namespaces())
        if found or stop.is_set() or time.monotonic() >= deadline:
            return found
        time.sleep(0.05)


class LiveNodeGuard:
    """Looks at the graph again before each message of a command or state topic is published (unless
    ``--into-live-nodes``): under load, discovery of a live controller or simulator can take longer than the
    first look (:data:`GRAPH_SETTLE_S`; a fresh-clone test run saw the simulator only once it had subscribed).

    A message is published only when every subscriber matched to its topic belongs to a known node that is not a
    live controller or simulator of this package: a subscriber whose node is not known yet (its name not yet
    discovered) is waited for up to :data:`GRAPH_SETTLE_S`, and refused if it stays unknown. From the first
    refusal, every guarded topic is refused for the rest of the replay, and that is said once.
    """

    def __init__(self, node, pubs, enabled: bool, stop=None):
        self.node, self.pubs, self.stop = node, pubs, stop
        self.topics = {t for t in pubs if guarded(t)} if enabled else set()
        self.refused = set()

    def _subscribers(self, topic):
        """(names of the nodes subscribed to ``topic``, whether all its matched subscribers are known)."""
        infos = self.node.get_subscriptions_info_by_topic(topic)
        named = [(i.node_name, i.node_namespace) for i in infos if not i.node_name.startswith("_NODE_NAME_UNKNOWN")]
        return named, len(named) == len(infos) and len(infos) >= self.pubs[topic].get_subscription_count()

    def blocks(self, topic) -> bool:
        """Whether a message on ``topic`` must not be published (a live node of this package runs)."""
        if topic not in self.topics:
            return False
        if topic in self.refused:
            return True
        deadline = time.monotonic() + GRAPH_SETTLE_S
        while True:
            named, known = self._subscribers(topic)
            live = live_nodes(self.node.get_node_names_and_namespaces()) or live_nodes(named)
            if live or known or time.monotonic() >= deadline or (self.stop is not None and self.stop.is_set()):
                break
            time.sleep(0.02)
        if not live and known:
            return False
        why = (f"live nodes of this package run on the graph ({', '.join(live)}), found during the replay" if live
               else f"{topic} has subscribers whose nodes are still unknown after {GRAPH_SETTLE_S:g} s")
        _say(f"refused {', '.join(sorted(self.topics - self.refused))}: {why}; recorded commands or states would "
             "drive them (--into-live-nodes replays them anyway)")
        self.refused |= self.topics
        return True


def _message_class(type_name):
    pkg, _, name = full_name(type_name).partition("/msg/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def play(args) -> int:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.signals import SignalHandlerOptions

    problem = log_problem(args.log)
    if problem is not None:
        _say(problem)
        return 2
    try:
        messages, channels, report = load(args.log, args.max_bytes)
    except McapLimitError as exc:
        _say(f"not replayed: {exc} (--max-memory-mb)")
        return 1
    except McapIoError as exc:
        _say(f"nothing readable in {args.log}: {exc}")
        return 2
    _say(describe_losses(report))
    if not messages:
        _say("no messages to replay")
        return 1
    first = messages[0][2]          # --start counts from the start of the log, whatever the filter
    start_ns = first + int(round(args.start * 1e9))
    if args.topics:
        wanted = set(args.topics)
        messages = [m for m in messages if m[0] in wanted]
    if args.clock is not None:
        messages = [m for m in messages if m[0] != CLOCK_TOPIC]
    if not messages:
        _say(f"no messages to replay on {args.topics}")
        return 1
    messages = [m for m in messages if m[2] >= start_ns]
    if not messages:
        _say(f"no messages after --start {args.start:g} s")
        return 1

    stop = threading.Event()
    rclpy.init(args=args.ros_args, signal_handler_options=SignalHandlerOptions.NO)
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    node = rclpy.create_node("replay")
    code = 0
    try:
        topics = sorted({m[0] for m in messages})
        if any(guarded(t) for t in topics) and not args.into_live_nodes:
            _say(f"looking for live controllers or simulators on the graph (at most {GRAPH_SETTLE_S:g} s)")
            live = _find_live_nodes(node, stop)
            refused = [t for t in topics if guarded(t)] if live else []
            if refused:
                _say(f"refused {', '.join(refused)}: live nodes of this package run on the graph "
                     f"({', '.join(live)}), and recorded commands or states would drive them "
                     "(--into-live-nodes replays them anyway)")
                messages = [m for m in messages if m[0] not in refused]
                if not messages:
                    _say("nothing left to replay")
                    return 1
        pubs = {}
        for topic in sorted({m[0] for m in messages}):
            ch = channels.get(topic)
            type_name = ch.type_name if ch is not None else next(m[1] for m in messages if m[0] == topic)
            try:
                profiles = ch.qos_profiles() if ch is not None else []
            except Exception as exc:  # noqa: BLE001 - damaged QoS text: default QoS, say so
                _say(f"{topic}: unreadable offered_qos_profiles ({exc}); using reliable/volatile/{REPLAY_MIN_DEPTH}")
                profiles = []
            try:
                qos = qos_from_profiles(profiles if isinstance(profiles, list) else [])
                pubs[topic] = node.create_publisher(_message_class(type_name), topic, qos)
            except Exception as exc:  # noqa: BLE001 - unknown type or bad name: skip that topic
                _say(f"{topic} [{type_name}] cannot be republished: {exc}")
                continue
            _say(f"{topic} [{type_name}]: {qos.reliability.name.lower()}, {qos.durability.name.lower()}, "
                 f"depth {qos.depth}")
        messages = [m for m in messages if m[0] in pubs]
        clock_pub = None
        if args.clock is not None:
            from rclpy.qos import QoSProfile
            from rosgraph_msgs.msg import Clock
            clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=10))
        if args.wait_for_subscribers > 0:
            waited = dict(pubs, **({CLOCK_TOPIC: clock_pub} if clock_pub is not None else {}))
            deadline = time.monotonic() + args.wait_timeout
            while not stop.is_set() and time.monotonic() < deadline and not all(
                    p.get_subscription_count() >= args.wait_for_subscribers for p in waited.values()):
                time.sleep(0.02)
            short = [t for t, p in waited.items() if p.get_subscription_count() < args.wait_for_subscribers]
            if short:
                _say(f"starting although fewer than {args.wait_for_subscribers} subscribers on {short}")
        if args.delay > 0:
            stop.wait(args.delay)
        published = 0
        refused: dict = {}
        guard = LiveNodeGuard(node, pubs, enabled=not args.into_live_nodes, stop=stop)
        while not stop.is_set():
            published += _play_once(messages, pubs, clock_pub, start_ns, args, stop, refused, guard)
            if not args.loop:
                break
        for p in pubs.values():
            p.wait_for_all_acked(Duration(seconds=args.ack_timeout))
        _say(f"published {published} messages on {len(pubs)} topics"
             + (" (interrupted)" if stop.is_set() else ""))
        for topic, (n, first) in sorted(refused.items()):
            _say(f"{topic}: skipped {n} message(s) the middleware refused (first: {first})")
    finally:
        node.destroy_node()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        rclpy.try_shutdown()
    return code


def _play_once(messages, pubs, clock_pub, start_ns, args, stop, refused, guard=None) -> int:
    """Publish ``messages`` once at their recorded timing; the number published.

    A message the middleware refuses is skipped and counted in ``refused`` (topic -> [count, first
    error]): a damaged log can hand over bytes that are not a valid sample of the topic's type, e.g. a
    payload longer than a bounded type's largest (Fast DDS's write returns false: "cannot publish
    data"). The rest of the log is still played.
    """
    from rosgraph_msgs.msg import Clock


    wall0 = time.monotonic()
    clock_period = 1.0 / args.clock if args.clock else None
    next_clock = wall0

    def publish_clock(now):
        ns = start_ns + int((now - wall0) * args.rate * 1e9)
        clock_pub.publish(Clock(clock=stamp_msg(ns)))

    count = 0
    for topic, _type, log_ns, _pub, data in messages:
        due = wall0 + (log_ns - start_ns) * 1e-9 / args.rate
        while True:
            now = time.monotonic()
            if clock_pub is not None and now >= next_clock:
                publish_clock(now)
                next_clock += clock_period
            if now >= due or stop.is_set():
                break
            wake = due if clock_pub is None else min(due, next_clock)
            time.sleep(max(0.0, min(wake - now, 0.05)))
        if stop.is_set():
            break
        if guard is not None and guard.blocks(topic):
            continue
        try:
            pubs[topic].publish(data)
        except Exception as exc:  # noqa: BLE001 - rclpy's RCLError: bytes the middleware will not send
            refused.setdefault(topic, [0, str(exc).split(", at ")[0]])[0] += 1
            continue
        count += 1
    return count


def report(args) -> int:
    try:
        settings = load_yaml(args.config) if args.config else None
    except SettingsError as exc:
        _say(f"error: {exc}")
        return 2
    problem = log_problem(args.log)
    if problem is None and Path(args.report).exists() and not Path(args.report).is_dir():
        problem = f"--report {args.report} is a file, not a directory"
    if problem is not None:
        _say(problem)
        return 2
    if not args.no_plots:
        try:
            require_matplotlib()
        except PlotsUnavailable as exc:
            _say(f"error: {exc}")
            return 2
    try:   # before the log is read: an output folder that cannot be made fails at once
        Path(args.report).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _say(f"cannot write the report to {args.report}: {exc}")
        return 1
    try:
        summary = write_report(args.log, args.report, settings=settings, plots=not args.no_plots,
                               namespace=args.namespace, max_bytes=args.max_bytes)
    except LogReportError as exc:
        _say(f"no report: {exc}")
        return 2 if "nothing readable" in str(exc) else 1
    except OSError as exc:
        _say(f"cannot write the report to {args.report}: {exc}")
        return 1
    log = summary["log"]
    if not log["complete"]:
        _say("the log is damaged or incomplete; the report uses what is intact:")
        _say(f"  {log['reason']}; {log['bytes_unread']} bytes unread; messages per topic "
             f"{log['messages_per_topic']}; known lost: {log['messages_known_lost']}")
    for note in log["notes"]:
        _say(f"  note: {note}")
    fe = summary["final_estimates"]
    _say(f"{summary['samples']} control samples; final estimates "
         + ", ".join(f"{k}={v:.4f}" if v is not None else f"{k}=?" for k, v in fe.items()))
    print(Path(args.report) / "summary.json")
    return 0


def build_parser():
    """The argument parser of this command (also used to generate docs/reference/cli.md)."""
    parser = argparse.ArgumentParser(prog="replay", description=__doc__.splitlines()[0])
    parser.add_argument("log", help="MCAP file (.mcap, or a crashed .mcap.part)")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    parser.add_argument("--start", type=float, default=0.0, help="skip the first START seconds of log time")
    parser.add_argument("--topics", nargs="+", help="only these (absolute) topics")
    parser.add_argument("--loop", action="store_true", help="play again and again until Ctrl-C")
    parser.add_argument("--into-live-nodes", action="store_true",
                        help="also replay command and state topics (u_c, odom, accel, imu, joint_states, cmd_thrust, "
                             "/clock) while a controller or simulator of this package runs on the graph (refused "
                             "otherwise)")
    parser.add_argument("--clock", type=float, nargs="?", const=DEFAULT_CLOCK_HZ, metavar="HZ",
                        help=f"publish /clock from the log time at HZ (default {DEFAULT_CLOCK_HZ:g})")
    parser.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                        help="wait until every publisher has N subscribers before starting")
    parser.add_argument("--wait-timeout", type=float, default=10.0, help="longest wait for subscribers [s]")
    parser.add_argument("--delay", type=float, default=0.0, help="wait DELAY s before the first message")
    parser.add_argument("--ack-timeout", type=float, default=5.0,
                        help="at the end, longest wait for reliable subscribers to acknowledge [s]")
    parser.add_argument("--report", metavar="OUT_DIR", help="offline: write summary.json and PNGs to OUT_DIR")
    parser.add_argument("--config", help="--report: settings file when the log has no run metadata")
    parser.add_argument("--namespace", help="--report: the run's namespace (default: from the run metadata)")
    parser.add_argument("--no-plots", action="store_true", help="--report: summary.json only")
    parser.add_argument("--max-memory-mb", type=float, default=TOOL_MEMORY_LIMIT_BYTES / 2**20, metavar="MB",
                        help="most message data held in memory; a larger log is refused "
                             f"(default {TOOL_MEMORY_LIMIT_BYTES / 2**20:g})")
    return parser


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        argv, ros_args = argv[:i], argv[i:]
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.max_memory_mb > 0:
        parser.error("--max-memory-mb must be > 0")
    args.max_bytes = int(args.max_memory_mb * 2**20)
    if not args.rate > 0:
        parser.error("--rate must be > 0")
    if args.clock is not None and not args.clock > 0:
        parser.error("--clock HZ must be > 0")
    if args.start < 0:
        parser.error("--start must be >= 0")
    args.ros_args = ["replay"] + ros_args
    if args.report:
        return report(args)
    return play(args)


if __name__ == "__main__":
    sys.exit(main())
