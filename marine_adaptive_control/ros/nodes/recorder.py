r"""``recorder`` node: writes the topics of a run into ONE ROS 2 MCAP file (what ``ros2 bag record`` does).

    ros2 run marine_adaptive_control recorder --ros-args --params-file config/rov_speed.yaml \
        -p output:=run.mcap [-r __ns:=/rov] [-p use_sim_time:=true]

What is recorded (parameter ``topics``; empty = the default set): every topic the package's nodes
publish in the node's namespace -- ``odom``, ``accel``, ``joint_states``, ``u_c``, ``estimates``,
``controller_state``,
``reference/speed``, ``reference/heading``, ``reference/yaw_rate`` -- and ``/clock`` when
``use_sim_time`` is true. An entry may carry its type, ``name:pkg/msg/Type``; otherwise the type is
taken from the graph (``get_topic_names_and_types``). The graph is polled every
``discovery_period_s``, so topics whose publishers appear late are picked up; a topic is subscribed
once at least one publisher of it is known.

QoS: each topic is subscribed *raw* (the CDR bytes go to the file untouched) with a profile
compatible with every publisher known at that moment (rosbag2's rule): reliable if all of them are
reliable, else best effort; transient-local if all of them are transient-local (so the latched
sample of a set-point publisher started earlier is captured), else volatile; keep-last with depth
``queue_depth`` (default 1000, so bursts are queued, not dropped). The publishers' offered profiles
(``get_publishers_info_by_topic``) are stored as the channel's ``offered_qos_profiles``.

Times: log_time = receive time on the node clock (simulated time under ``use_sim_time``);
publish_time = the message's ``header.stamp`` when its type starts with a ``std_msgs/Header``,
else log_time.

The file: ``output`` (default ``run_<UTC timestamp>.mcap``), written as ``<output>.part`` by
:class:`~marine_adaptive_control.logs.mcap_io.Ros2McapWriter`, flushed and fsynced every
``flush_period_s`` (default 0.1 s: a crash loses at most about one control period; run
``recover`` on the ``.part`` file), finished and renamed on SIGINT/SIGTERM after draining what the
subscriptions still hold (at most ``drain_timeout_s``). A metadata record
``marine_adaptive_control.run`` describes the run (vehicle, mode, law, true parameters, gains,
initial estimates, the full settings as JSON, package version, config file), taken from the same
RunSettings parameters (``--params-file``) as the other nodes. A write error (full disk) is logged
once and the recorder keeps running and counting, without affecting any other node.

At exit the messages received, written and dropped per topic are logged. Exit status: 0, 1 when the
file could not be created or a write error happened (the ``.part`` file is then left for ``recover``),
2 for invalid parameters.
"""

from __future__ import annotations

import datetime
import importlib
import json
import signal
import struct
import sys
import threading
import time
from pathlib import Path

import rclpy
import rclpy.executors
from rclpy.clock import Clock as RclpyClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from ... import __version__
from ...logs.mcap_io import McapWriterError, Ros2McapWriter, schema_text
from ...logs.mcap_io.msgdefs import full_name
from ...runs import examples
from ...runs.settings import SettingsError, to_mapping
from ..ros_params import SettingsParameters, declare_extra

#: Topics recorded by default (relative to the node's namespace), with their types.
DEFAULT_TOPICS = {
    "odom": "nav_msgs/msg/Odometry",
    "accel": "geometry_msgs/msg/AccelStamped",
    "joint_states": "sensor_msgs/msg/JointState",
    "u_c": "std_msgs/msg/Float64MultiArray",
    "estimates": "sensor_msgs/msg/JointState",
    "controller_state": "sensor_msgs/msg/JointState",
    "reference/speed": "std_msgs/msg/Float64",
    "reference/heading": "std_msgs/msg/Float64",
    "reference/yaw_rate": "std_msgs/msg/Float64",
    "reference/pose": "geometry_msgs/msg/PoseStamped",
    "reference/twist": "geometry_msgs/msg/TwistStamped",
    "wrench": "geometry_msgs/msg/WrenchStamped",
    "imu": "sensor_msgs/msg/Imu",
    "ground_truth": "nav_msgs/msg/Odometry",
    "fault_events": "diagnostic_msgs/msg/DiagnosticArray",     # the simulator's scheduled faults (when each began)
}
CLOCK_TOPIC = ("/clock", "rosgraph_msgs/msg/Clock")
#: Name of the run-description metadata record.
RUN_METADATA_NAME = "marine_adaptive_control.run"
_STAMP = struct.Struct("<iI")   # builtin_interfaces/Time after the 4-byte CDR encapsulation header


def message_class(type_name: str):
    """The rclpy message class of ``pkg/msg/Type``."""
    pkg, _, name = full_name(type_name).partition("/msg/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def header_first(type_name: str) -> bool:
    """True when the type's first field is a ``std_msgs/Header`` (from its ``msg_defs`` text)."""
    try:
        text = schema_text(type_name)
    except Exception:  # noqa: BLE001 - an unknown type simply has no header stamp to use
        return False
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        return line.split()[0] in ("Header", "std_msgs/Header", "std_msgs/msg/Header")
    return False


def header_stamp_ns(cdr: bytes):
    """``header.stamp`` in ns of a CDR message whose first field is a Header, or None."""
    if len(cdr) < 12 or cdr[1] not in (0, 1):
        return None
    fmt = _STAMP if cdr[1] == 1 else struct.Struct(">iI")   # 0x0001 little endian, 0x0000 big endian
    sec, nsec = fmt.unpack_from(cdr, 4)
    if sec < 0 or nsec >= 1_000_000_000:
        return None
    return sec * 1_000_000_000 + nsec


def subscription_qos(endpoints, depth: int) -> QoSProfile:
    """A profile matching every publisher in ``endpoints`` (rosbag2's adaptation rule)."""
    profiles = [e.qos_profile for e in endpoints]
    reliable = bool(profiles) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = bool(profiles) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def check_output(output: str) -> str:
    """``output`` if it can name the recording, else SettingsError with the reason (empty, a directory,
    no such directory). Whether the file can really be created is up to the exclusive open.
    """
    text = str(output).strip()
    if not text or text in (".", "..") or text.endswith("/"):
        raise SettingsError(f"output: {output!r} names no file; give a file name such as run.mcap")
    path = Path(text)
    if path.is_dir():
        raise SettingsError(f"output: {output!r} is a directory; give a file name such as {path / 'run.mcap'}")
    parent = path.parent
    if not parent.is_dir():
        raise SettingsError(f"output: {output!r}: " + (f"{parent} is not a directory" if parent.exists()
                                                       else f"no directory {parent}"))
    return text


class RecorderNode(Node):
    NODE_NAME = "recorder"

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.params = SettingsParameters(self)
        stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%d_%H%M%S")
        self.output = declare_extra(self, "output", f"run_{stamp}.mcap", "MCAP file to write (written as "
                                    "<output>.part until the recorder stops)")
        topics = declare_extra(self, "topics", [""], "topics to record, each 'name' or 'name:pkg/msg/Type'; "
                               "empty: the package's topics in this namespace (+ /clock under use_sim_time)")
        self.flush_period_s = float(declare_extra(
            self, "flush_period_s", 0.1, "flush + fsync period; bounds what a crash can lose", "s", 0.0, 60.0))
        self.discovery_period_s = float(declare_extra(
            self, "discovery_period_s", 0.2, "period of the graph poll that picks up new topics", "s", 0.01, 60.0))
        self.queue_depth = int(declare_extra(
            self, "queue_depth", 1000, "keep-last depth of each subscription", "", 1, 100000))
        self.drain_timeout_s = float(declare_extra(
            self, "drain_timeout_s", 2.0, "on SIGINT/SIGTERM, longest time spent taking what the "
            "subscriptions still hold before the file is finished", "s", 0.0, 8.0))
        self.config_file = declare_extra(self, "config_file", "", "settings file named in the run metadata")
        self.setpoint_source = declare_extra(
            self, "setpoint_source", "unknown", "the controller's setpoint_source, stored in the run metadata "
            "for the offline report", choices=("unknown", "topics", "schedule"))
        self.lockstep = bool(declare_extra(self, "lockstep", False, "the run uses simulated-time lockstep "
                                           "(stored in the run metadata)"))
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self.wanted = self._wanted_topics([t for t in topics if t])   # absolute name → type or None
        # in lockstep the flush period is wall time only: a crash still loses at most flush_period_s of
        # wall time, and the fast simulated-time loop is not slowed by an fsync every 0.1 s of log time
        self.writer = Ros2McapWriter(check_output(self.output), flush_period_s=self.flush_period_s,
                                     flush_on_log_time=not self.lockstep)
        self.received = {}      # topic → messages received
        self._subs = {}         # topic → subscription
        self._header = {}       # topic → its type has a header stamp
        self._warned = set()
        self._write_error_reported = False
        self._write_metadata()
        steady = RclpyClock(clock_type=ClockType.STEADY_TIME)   # not /clock: a paused sim must not stop them
        self.create_timer(self.discovery_period_s, self._discover, clock=steady)
        if self.flush_period_s > 0:
            self.create_timer(self.flush_period_s, self._flush, clock=steady)   # also when nothing arrives
        self.get_logger().info(f"recording {sorted(self.wanted)} to {self.writer.part_path} "
                               f"(flush every {self.flush_period_s:g} s)")
        self._discover()

    # -- set-up ---------------------------------------------------------------------------------
    def _wanted_topics(self, entries):
        if not entries:
            wanted = {self.resolve_topic_name(name): t for name, t in DEFAULT_TOPICS.items()}
            if self.use_sim_time:
                wanted[CLOCK_TOPIC[0]] = CLOCK_TOPIC[1]
            return wanted
        wanted = {}
        for entry in entries:
            name, _, type_name = entry.partition(":")
            try:
                wanted[self.resolve_topic_name(name.strip())] = full_name(type_name.strip()) if type_name else None
            except Exception as exc:  # noqa: BLE001 - rclpy raises several kinds for a bad name
                raise SettingsError(f"topics: bad entry {entry!r}: {exc}") from None
        return wanted

    def run_metadata(self) -> dict:
        s = self.params.settings
        return {
            "example": s.example,
            "vehicle": s.vehicle,
            "mode": s.mode,
            "law": s.law,
            "sample_rate_hz": repr(s.sample_rate_hz),
            "true_values": json.dumps(examples.true_values(s)),
            "initial_estimates": json.dumps(examples.initial_estimates(s)),
            "gains": json.dumps(to_mapping(s.gains)),
            "settings": json.dumps(to_mapping(s)),
            "package_version": __version__,
            "config_file": self.config_file,
            "use_sim_time": "true" if self.use_sim_time else "false",
            "lockstep": "true" if self.lockstep else "false",
            "setpoint_source": self.setpoint_source,
            "namespace": self.get_namespace(),
            "recorder_started_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(),
        }

    def _write_metadata(self):
        self.writer.add_metadata(RUN_METADATA_NAME, self.run_metadata())

    # -- discovery ------------------------------------------------------------------------------
    def _discover(self):
        graph = dict(self.get_topic_names_and_types())
        for topic, wanted_type in self.wanted.items():
            if topic in self._subs:
                continue
            endpoints = self.get_publishers_info_by_topic(topic)
            if not endpoints:
                continue   # no publisher yet (or only subscribers): look again later
            types = [full_name(t) for t in graph.get(topic, [])] or [full_name(e.topic_type) for e in endpoints]
            type_name = wanted_type or types[0]
            if wanted_type and wanted_type not in types:
                self._warn_once(topic, f"{topic}: publishers offer {types}, not {wanted_type}; not recorded")
                continue
            if len(set(types)) > 1:
                self._warn_once(topic + "#types", f"{topic} has several types {types}; recording {type_name}")
            mine = [e for e in endpoints if full_name(e.topic_type) == type_name]
            try:
                cls = message_class(type_name)
                channel = self.writer.add_channel(topic, type_name, mine)
            except Exception as exc:  # noqa: BLE001 - unknown type / no definition: skip the topic, say why
                self._warn_once(topic, f"{topic} [{type_name}] cannot be recorded: {exc}")
                continue
            self._header[topic] = header_first(type_name)
            qos = subscription_qos(mine, self.queue_depth)
            self.received[topic] = 0
            self._subs[topic] = self.create_subscription(cls, topic, self._callback(topic, channel), qos, raw=True)
            self.get_logger().info(
                f"recording {topic} [{type_name}] from {len(mine)} publisher(s): "
                f"{qos.reliability.name.lower()}, {qos.durability.name.lower()}, depth {qos.depth}")

    def _warn_once(self, key, text):
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    # -- data -------------------------------------------------------------------------------------
    def _callback(self, topic, channel):
        use_header = self._header[topic]

        def callback(cdr):
            log_ns = self.get_clock().now().nanoseconds
            pub_ns = header_stamp_ns(cdr) if use_header else None
            self.received[topic] += 1
            if not self.writer.write(channel, cdr, log_ns, log_ns if pub_ns is None else pub_ns):
                self._report_write_error()

        return callback

    def _flush(self):
        if not self.writer.failed and not self.writer.closed:
            self.writer.flush()
        self._report_write_error()

    def _report_write_error(self):
        if self.writer.failed and not self._write_error_reported:
            self._write_error_reported = True
            self.get_logger().error(f"writing {self.writer.part_path} failed ({self.writer.error!r}); messages "
                                    "are now counted and dropped; run `recover` on the .part file")

    # -- end --------------------------------------------------------------------------------------
    def finish(self):
        """Close the file (summary, indexes, rename); returns its path."""
        return self.writer.close()

    def summary(self) -> str:
        written = self.writer.messages_written
        lines = [f"{t}: received {n}, written {written.get(t, 0)}" for t, n in sorted(self.received.items())]
        missing = sorted(set(self.wanted) - set(self._subs))
        total = sum(self.received.values())
        text = (f"recorded {total} messages on {len(self._subs)} topics, dropped {self.writer.dropped}"
                + ("".join(f"\n  {line}" for line in lines)))
        if missing:
            text += f"\n  never published: {', '.join(missing)}"
        if self.writer.error is not None:
            text += f"\n  write error: {self.writer.error!r}"
        return text


def main(args=None):
    """Spin until SIGINT/SIGTERM, drain the subscriptions, finish the file (well within 10 s)."""
    stop = threading.Event()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl's RCLError for unparsable --ros-args (e.g. `-p output:=`)
        print(f"[recorder] invalid ROS arguments: {exc}", file=sys.stderr, flush=True)
        return 2
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    code = 0
    try:
        node = RecorderNode()
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
        # Take what the subscriptions already hold; stop after a few idle rounds or the timeout.
        deadline = time.monotonic() + node.drain_timeout_s
        idle = 0
        while idle < 3 and time.monotonic() < deadline and rclpy.ok():
            before = sum(node.received.values())
            executor.spin_once(timeout_sec=0.02)
            idle = idle + 1 if sum(node.received.values()) == before else 0
    except SettingsError as exc:
        print(f"[recorder] invalid parameters: {exc}", file=sys.stderr, flush=True)
        code = 2
    except (OSError, McapWriterError) as exc:   # the output cannot be created (exists, unwritable, ...)
        print(f"[recorder] cannot record: {exc}", file=sys.stderr, flush=True)
        code = 1
    finally:
        if node is not None:
            path = node.finish()
            print(f"[recorder] {node.summary()}\n[recorder] file: {path}", file=sys.stderr, flush=True)
            if node.writer.failed:
                code = 1
            node.destroy_node()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    raise SystemExit(main())
