"""marine_adaptive_control.logs.mcap_io: ROS 2 MCAP writing, reading, crash recovery, write errors.

Files are checked with the independent readers (``mcap.reader.make_reader`` plus
``mcap_ros2.decoder.DecoderFactory``, and rclpy's ``deserialize_message``), never only with the
module's own reader. Every loop over messages also asserts its count, so an empty file fails.
"""

import errno
import io
import os
import random
import shutil
import signal
import struct
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from marine_adaptive_control.logs.mcap_io import (
    RECOVERY_METADATA_NAME,
    McapDecodeError,
    McapReadError,
    McapRecoverError,
    McapWriterError,
    QosProfileError,
    ReadReport,
    Ros2McapWriter,
    decode,
    qos_profiles_yaml,
    read_messages,
    read_summary,
    recover,
    schema_text,
)
from marine_adaptive_control.logs.mcap_io.qos import QOS_KEYS
from marine_adaptive_control.logs.mcap_io.scan import MAGIC, Scanner

pytestmark = pytest.mark.offline

REPO_ROOT = Path(__file__).resolve().parent.parent
INFINITE = {"sec": 9223372036, "nsec": 854775807}
T0 = 1_700_000_000 * 10**9      # log time of the first message, ns
STEP = 10_000_000                # 100 Hz, ns
PERIOD_S = 0.1                   # flush period used throughout, s

McapROS2DecoderFactory = pytest.importorskip("mcap_ros2.decoder").DecoderFactory


def float64_cdr(value):
    """std_msgs/msg/Float64 as CDR: encapsulation header (little-endian CDR) + 8-byte double."""
    return b"\x00\x01\x00\x00" + struct.pack("<d", value)


def file_messages(path_or_bytes):
    """(topic, log, publish, data) in file order, by the independent mcap reader."""
    stream = (io.BytesIO(path_or_bytes) if isinstance(path_or_bytes, bytes)
              else open(path_or_bytes, "rb"))
    with stream:
        reader = make_reader(stream)
        return [(c.topic, m.log_time, m.publish_time, m.data)
                for _, c, m in reader.iter_messages(log_time_order=False)]


def assert_valid_ros2_mcap(path):
    """The file has a summary with statistics, and every message decodes with mcap_ros2."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[McapROS2DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        n = sum(1 for _ in reader.iter_decoded_messages())
    assert n == summary.statistics.message_count
    return summary


# --- QoS YAML --------------------------------------------------------------------------------

def test_qos_yaml_from_dicts_has_all_nine_keys_as_a_list():
    shared = {"durability": "transient_local", "depth": 1}
    text = qos_profiles_yaml([shared, shared, {"reliability": "best_effort", "depth": 5,
                                               "deadline": {"sec": 1, "nsec": 500}}])
    assert "&" not in text and "*" not in text  # no PyYAML anchors/aliases for reused dicts
    items = yaml.safe_load(text)
    assert isinstance(items, list) and len(items) == 3
    for item in items:
        assert list(item) == list(QOS_KEYS)
    assert items[0] == {
        "history": "keep_last", "depth": 1, "reliability": "reliable",
        "durability": "transient_local", "deadline": INFINITE, "lifespan": INFINITE,
        "liveliness": "automatic", "liveliness_lease_duration": INFINITE,
        "avoid_ros_namespace_conventions": False,
    }
    assert items[2]["reliability"] == "best_effort" and items[2]["depth"] == 5
    assert items[2]["deadline"] == {"sec": 1, "nsec": 500}
    assert yaml.safe_load(qos_profiles_yaml({"depth": 3}))[0]["depth"] == 3  # a single dict
    assert yaml.safe_load(qos_profiles_yaml([])) == []


def test_qos_yaml_from_rclpy_profiles():
    qos = pytest.importorskip("rclpy.qos")
    from rclpy.duration import Duration, Infinite
    profile = qos.QoSProfile(
        depth=7, reliability=qos.ReliabilityPolicy.BEST_EFFORT,
        durability=qos.DurabilityPolicy.TRANSIENT_LOCAL, deadline=Duration(seconds=1.25),
        lifespan=Infinite, liveliness=qos.LivelinessPolicy.MANUAL_BY_TOPIC)
    [item] = yaml.safe_load(qos_profiles_yaml([profile]))
    assert item == {
        "history": "keep_last", "depth": 7, "reliability": "best_effort",
        "durability": "transient_local", "deadline": {"sec": 1, "nsec": 250_000_000},
        "lifespan": INFINITE, "liveliness": "manual_by_topic",
        "liveliness_lease_duration": {"sec": 0, "nsec": 0},
        "avoid_ros_namespace_conventions": False,
    }
    [sensor] = yaml.safe_load(qos_profiles_yaml(qos.qos_profile_sensor_data))
    assert sensor["reliability"] == "best_effort" and sensor["depth"] == 5


@pytest.mark.parametrize("bad", [{"reliabilty": "reliable"}, {"history": "keep_some"},
                                 {"depth": -1}, {"deadline": {"sec": 1}}, "keep_last", 42])
def test_qos_yaml_rejects_bad_profiles(bad):
    with pytest.raises(QosProfileError):
        qos_profiles_yaml(bad)


# --- a real recording ------------------------------------------------------------------------

@dataclass
class Recording:
    path: Path
    sent: dict          # topic -> [(log_ns, publish_ns, ros message)]
    types: dict         # topic -> 'pkg/msg/Type'
    message_classes: dict


def make_messages(rng, i):
    """One message of every published type for step i (real rclpy message objects)."""
    from geometry_msgs.msg import AccelStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

    t = T0 + i * STEP
    sec, nsec = divmod(t, 10**9)
    odom = Odometry()
    odom.header.stamp.sec, odom.header.stamp.nanosec = sec, nsec
    odom.header.frame_id, odom.child_frame_id = "odom", "base_link"
    odom.pose.pose.position.x, odom.pose.pose.position.y = rng.normal(size=2)
    odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = np.sin(0.1 * i), np.cos(0.1 * i)
    odom.pose.covariance = rng.normal(size=36)            # numpy float64[36]
    odom.twist.twist.linear.x, odom.twist.twist.angular.z = rng.normal(size=2)
    odom.twist.covariance = np.diag(rng.uniform(size=6)).ravel()
    accel = AccelStamped()
    accel.header.stamp.sec, accel.header.stamp.nanosec = sec, nsec
    accel.header.frame_id = "base_link"
    accel.accel.linear.x, accel.accel.angular.z = rng.normal(size=2)
    joints = JointState(name=["thruster_port", "thruster_stbd", "tunnel"],
                        position=rng.normal(size=3).tolist(),
                        velocity=rng.normal(size=3).tolist(), effort=[])
    joints.header.stamp.sec, joints.header.stamp.nanosec = sec, nsec
    theta = Float64MultiArray(data=rng.normal(size=6).tolist())
    theta.layout.dim = [MultiArrayDimension(label="theta", size=6, stride=6)]
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = sec, nsec
    return {
        "/odom": odom, "/accel": accel, "/thrusters/joint_states": joints,
        "/adaptation/theta_hat": theta, "/lyapunov": Float64(data=float(rng.normal())),
        "/clock": clock,
    }


TYPES = {
    "/odom": "nav_msgs/msg/Odometry", "/accel": "geometry_msgs/msg/AccelStamped",
    "/thrusters/joint_states": "sensor_msgs/msg/JointState",
    "/adaptation/theta_hat": "std_msgs/msg/Float64MultiArray",
    "/lyapunov": "std_msgs/msg/Float64", "/clock": "rosgraph_msgs/msg/Clock",
}
N_STEPS = 25


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    pytest.importorskip("rclpy")
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message

    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    rng = np.random.default_rng(7)
    sent = {topic: [] for topic in TYPES}
    with Ros2McapWriter(path, flush_period_s=PERIOD_S, chunk_size=4096) as writer:
        for topic, type_name in TYPES.items():
            if topic == "/clock":
                qos = [QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)]
            elif topic == "/adaptation/theta_hat":
                qos = [QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)]
            else:
                qos = [{"depth": 10}]
            writer.add_channel(topic, type_name, qos)
        writer.add_metadata("run", {"vehicle": "supply_ship", "theta_true": "[1.0, 2.0]"})
        for i in range(N_STEPS):
            for topic, msg in make_messages(rng, i).items():
                log = T0 + i * STEP + 1000
                pub = log - 500 if topic != "/clock" else log
                assert writer.write(topic, serialize_message(msg), log, pub) is True
                sent[topic].append((log, pub, msg))
        assert writer.messages_written == {t: N_STEPS for t in TYPES}
    classes = {t: type(v[0][2]) for t, v in sent.items()}
    return Recording(path=path, sent=sent, types=dict(TYPES), message_classes=classes)


def assert_same_fields(ros_msg, decoded, where="msg"):
    """Every field of an rclpy message equals the same field of an mcap_ros2-decoded object."""
    for name in ros_msg.get_fields_and_field_types():
        a, b = getattr(ros_msg, name), getattr(decoded, name)
        if hasattr(a, "get_fields_and_field_types"):
            assert_same_fields(a, b, f"{where}.{name}")
        elif isinstance(a, (list, tuple, np.ndarray)) or type(a).__name__ == "array":
            a = list(a)
            assert len(a) == len(b), f"{where}.{name}"
            for k, (x, y) in enumerate(zip(a, b)):
                if hasattr(x, "get_fields_and_field_types"):
                    assert_same_fields(x, y, f"{where}.{name}[{k}]")
                else:
                    assert x == y, f"{where}.{name}[{k}]"
        else:
            assert a == b, f"{where}.{name}: {a!r} != {b!r}"


def test_header_summary_and_statistics(recording):
    with open(recording.path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2"
    assert header.library.startswith("marine_adaptive_control ")
    assert summary is not None and summary.statistics is not None
    stats = summary.statistics
    assert stats.message_count == N_STEPS * len(TYPES) > 0
    assert stats.chunk_count >= 2 and len(summary.chunk_indexes) == stats.chunk_count
    assert stats.message_start_time == T0 + 1000
    by_topic = {ch.topic: ch for ch in summary.channels.values()}
    assert set(by_topic) == set(TYPES)
    for topic, ch in by_topic.items():
        assert stats.channel_message_counts[ch.id] == N_STEPS > 0
        assert ch.message_encoding == "cdr"
        schema = summary.schemas[ch.schema_id]
        assert schema.name == TYPES[topic] and "/msg/" in schema.name
        assert schema.encoding == "ros2msg"
        assert schema.data.decode() == schema_text(TYPES[topic])
    assert len(summary.schemas) == len(set(TYPES.values()))  # one schema per type


def test_channel_qos_metadata_parses_as_rosbag2_expects(recording):
    with open(recording.path, "rb") as f:
        summary = make_reader(f).get_summary()
    profiles = {}
    for ch in summary.channels.values():
        text = ch.metadata["offered_qos_profiles"]
        assert "&" not in text
        items = yaml.safe_load(text)
        assert isinstance(items, list) and len(items) == 1
        assert all(set(item) == set(QOS_KEYS) for item in items)
        profiles[ch.topic] = items[0]
    assert profiles["/clock"]["reliability"] == "best_effort"
    assert profiles["/adaptation/theta_hat"]["durability"] == "transient_local"
    assert profiles["/odom"] == {
        "history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
        "deadline": INFINITE, "lifespan": INFINITE, "liveliness": "automatic",
        "liveliness_lease_duration": INFINITE, "avoid_ros_namespace_conventions": False}


def test_metadata_record_is_present(recording):
    with open(recording.path, "rb") as f:
        records = list(make_reader(f).iter_metadata())
    assert [(m.name, m.metadata) for m in records] == [
        ("run", {"vehicle": "supply_ship", "theta_true": "[1.0, 2.0]"})]


def test_independent_decoder_gets_every_field_back(recording):
    counts = {t: 0 for t in TYPES}
    with open(recording.path, "rb") as f:
        reader = make_reader(f, decoder_factories=[McapROS2DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            log, pub, original = recording.sent[channel.topic][counts[channel.topic]]
            assert (message.log_time, message.publish_time) == (log, pub)
            assert schema.name == TYPES[channel.topic]
            assert_same_fields(original, decoded, channel.topic)
            counts[channel.topic] += 1
    assert counts == {t: N_STEPS for t in TYPES}


def test_rclpy_deserializes_what_was_written(recording):
    from rclpy.serialization import deserialize_message
    n = 0
    for topic, log, _pub, data in file_messages(recording.path.read_bytes()):
        k = (log - T0 - 1000) // STEP
        original = recording.sent[topic][k][2]
        assert deserialize_message(data, recording.message_classes[topic]) == original
        n += 1
    assert n == N_STEPS * len(TYPES)


def test_own_reader_and_summary(recording):
    messages = list(read_messages(recording.path))
    assert len(messages) == N_STEPS * len(TYPES)
    assert [m[2] for m in messages] == sorted(m[2] for m in messages)
    assert {(m[0], m[1]) for m in messages} == set(TYPES.items())
    only = list(read_messages(recording.path, topics="/lyapunov"))
    assert len(only) == N_STEPS and {m[0] for m in only} == {"/lyapunov"}
    summary = read_summary(recording.path)
    assert summary.from_index and summary.profile == "ros2"
    assert summary.message_count == N_STEPS * len(TYPES)
    assert {t: c.message_count for t, c in summary.channels.items()} == {t: N_STEPS for t in TYPES}
    assert summary.channels["/odom"].type_name == "nav_msgs/msg/Odometry"
    assert summary.channels["/clock"].qos_profiles()[0]["reliability"] == "best_effort"
    assert summary.metadata_dict("run")["vehicle"] == "supply_ship"


def test_decode_helper_matches_rclpy(recording):
    from rclpy.serialization import serialize_message
    odom = recording.sent["/odom"][3][2]
    decoded = decode("nav_msgs/msg/Odometry", serialize_message(odom))
    assert_same_fields(odom, decoded)
    assert list(decoded.pose.covariance) == list(odom.pose.covariance)
    with pytest.raises(McapDecodeError):
        decode("nav_msgs/msg/Odometry", b"\x00\x01\x00\x00\x01")


def test_module_imports_and_records_without_rclpy(tmp_path):
    code = (
        "import sys; sys.modules['rclpy'] = None\n"
        "import struct\n"
        "from marine_adaptive_control.logs.mcap_io import Ros2McapWriter, read_messages\n"
        f"p = {str(tmp_path / 'x.mcap')!r}\n"
        "with Ros2McapWriter(p) as w:\n"
        "    w.add_channel('/v', 'std_msgs/msg/Float64', [{}])\n"
        "    w.write('/v', b'\\x00\\x01\\x00\\x00' + struct.pack('<d', 1.0), 5)\n"
        "assert len(list(read_messages(p))) == 1\n"
        "bad = [m for m in sys.modules if m.startswith(('rclpy', 'mcap_ros2', 'std_msgs'))\n"
        "       and sys.modules[m] is not None]\n"
        "assert not bad, bad\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO_ROOT)] + sys.path))
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=REPO_ROOT, env=env, timeout=60)
    assert result.returncode == 0, result.stderr


# --- writer behaviour ------------------------------------------------------------------------

def test_part_file_until_close_then_rename_and_close_twice(tmp_path):
    path = tmp_path / "a.mcap"
    writer = Ros2McapWriter(path)
    part = tmp_path / "a.mcap.part"
    assert writer.part_path == part and part.exists() and not path.exists()
    assert part.stat().st_size > 0  # the header is on disk at once
    writer.add_channel("/v", "std_msgs/msg/Float64", [{}])
    assert writer.write("/v", float64_cdr(1.0), T0)
    assert not path.exists()
    assert writer.close() == path
    assert path.exists() and not part.exists()
    assert writer.close() == path  # second close is a no-op
    assert writer.write("/v", float64_cdr(2.0), T0 + 1) is False  # late callback: dropped
    assert writer.dropped == 1 and writer.error is None
    assert len(file_messages(path)) == 1
    with pytest.raises(FileExistsError):
        Ros2McapWriter(path)
    Ros2McapWriter(path, overwrite=True).close()
    assert file_messages(path) == []


def test_writer_rejects_misuse(tmp_path):
    with Ros2McapWriter(tmp_path / "b.mcap") as writer:
        cid = writer.add_channel("/v", "std_msgs/msg/Float64", [{}])
        assert writer.add_channel("/v", "std_msgs/Float64", [{}]) == cid
        with pytest.raises(McapWriterError):
            writer.add_channel("/v", "nav_msgs/msg/Odometry", [{}])
        with pytest.raises(McapWriterError):
            writer.write("/nope", float64_cdr(0), 0)
        with pytest.raises(McapWriterError):
            writer.write(cid, "not bytes", 0)
        with pytest.raises(McapWriterError):
            writer.write(cid, float64_cdr(0), -1)
        with pytest.raises(McapWriterError):
            writer.write(cid, float64_cdr(0), 1.5)
        with pytest.raises(McapWriterError):
            writer.add_metadata("m", {"k": 1})
        assert writer.write(cid, memoryview(float64_cdr(0)), np.int64(5))
    assert [m[1] for m in file_messages(tmp_path / "b.mcap")] == [5]


def test_concurrent_writers_from_threads(tmp_path):
    path = tmp_path / "threads.mcap"
    n_threads, n_each = 4, 200
    with Ros2McapWriter(path, flush_period_s=0.01) as writer:
        for k in range(n_threads):
            writer.add_channel(f"/t{k}", "std_msgs/msg/Float64", [{}])

        def work(k):
            for i in range(n_each):
                assert writer.write(f"/t{k}", float64_cdr(i), T0 + i * STEP)

        threads = [threading.Thread(target=work, args=(k,)) for k in range(n_threads)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    summary = assert_valid_ros2_mcap(path)
    assert summary.statistics.message_count == n_threads * n_each
    per_topic = {}
    for topic, _, _, data in file_messages(path):
        per_topic.setdefault(topic, []).append(struct.unpack("<d", data[4:])[0])
    assert per_topic == {f"/t{k}": [float(i) for i in range(n_each)] for k in range(n_threads)}


def test_out_of_order_log_times_are_read_back_in_order(tmp_path):
    path = tmp_path / "order.mcap"
    times = [50, 10, 40, 20, 30]
    with Ros2McapWriter(path, flush_period_s=None) as writer:
        writer.add_channel("/v", "std_msgs/msg/Float64", [{}])
        for t in times:
            writer.write("/v", float64_cdr(t), t)
    assert [m[2] for m in read_messages(path)] == sorted(times)
    assert [m[2] for m in read_messages(path, tolerant=True)] == sorted(times)


# --- crashes -------------------------------------------------------------------------------

def test_copies_of_the_part_file_recover_all_but_the_last_flush_period(tmp_path):
    """Simulate SIGKILL by copying the .part file mid-recording, without closing."""
    from rclpy.serialization import serialize_message
    rng = np.random.default_rng(3)
    path = tmp_path / "live.mcap"
    snapshots = sorted(random.Random(11).sample(range(5, 3 * 120), 8)) + [3 * 120 - 1]
    written = []
    recovered_counts = []
    with Ros2McapWriter(path, flush_period_s=PERIOD_S) as writer:
        for topic in ("/odom", "/thrusters/joint_states", "/lyapunov"):
            writer.add_channel(topic, TYPES[topic], [{}])
        k = 0
        for i in range(120):
            messages = make_messages(rng, i)
            for topic in ("/odom", "/thrusters/joint_states", "/lyapunov"):
                data = serialize_message(messages[topic])
                writer.write(topic, data, T0 + i * STEP)
                written.append((topic, T0 + i * STEP, T0 + i * STEP, data))
                if k in snapshots:
                    crash = tmp_path / f"crash{k}.mcap"
                    shutil.copy(writer.part_path, crash)
                    with pytest.raises(McapReadError):  # an unfinished file is not readable as is
                        list(read_messages(crash))
                    report = recover(crash, tmp_path / f"fixed{k}.mcap")
                    got = file_messages(tmp_path / f"fixed{k}.mcap")
                    assert_valid_ros2_mcap(tmp_path / f"fixed{k}.mcap")
                    assert got == written[:len(got)]  # an exact prefix, nothing altered
                    lost = written[len(got):]
                    # Lost: only messages logged within one flush period before the kill.
                    assert all(t > written[-1][1] - PERIOD_S * 1e9 for _, t, _, _ in lost)
                    assert len(lost) <= 3 * round(PERIOD_S * 1e9 / STEP)
                    assert report.messages_total == len(got) and not report.complete
                    assert report.stopped_at is not None and report.reason
                    recovered_counts.append(len(got))
                k += 1
    assert len(recovered_counts) == len(snapshots) and max(recovered_counts) > 300


CHILD = r"""
import struct, sys, time
from marine_adaptive_control.logs.mcap_io import Ros2McapWriter
w = Ros2McapWriter(sys.argv[1], flush_period_s=float(sys.argv[3]))
w.add_channel('/value', 'std_msgs/msg/Float64', [{'durability': 'transient_local'}])
w.add_metadata('run', {'trial': sys.argv[4]})
for i in range(int(sys.argv[2])):
    w.write('/value', b'\x00\x01\x00\x00' + struct.pack('<d', float(i)), 10**18 + i * 10_000_000)
    print(i, flush=True)
    time.sleep(0.001)
w.close()
print('closed', flush=True)
"""


@pytest.mark.slow
def test_sigkill_at_seeded_random_times_loses_at_most_one_flush_period(tmp_path):
    rng = random.Random(20261213)
    per_period = round(PERIOD_S * 1e9 / STEP)  # messages per flush period of log time
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO_ROOT)] + sys.path))
    for trial in range(12):
        kill_at = rng.randint(3, 300)
        path = tmp_path / f"kill{trial}.mcap"
        child = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(path), "1000", str(PERIOD_S), str(trial)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
        watchdog = threading.Timer(60, child.kill)
        watchdog.start()
        try:
            last = -1
            while last < kill_at:
                line = child.stdout.readline()
                assert line, f"child ended early: {child.stderr.read()}"
                last = int(line)
            os.kill(child.pid, signal.SIGKILL)
            child.wait()
        finally:
            watchdog.cancel()
            child.stdout.close()
            child.stderr.close()
        assert child.returncode == -signal.SIGKILL
        part = path.with_name(path.name + ".part")
        assert part.exists() and not path.exists()
        fixed = tmp_path / f"fixed{trial}.mcap"
        report = recover(part, fixed)
        summary = assert_valid_ros2_mcap(fixed)
        values = [struct.unpack("<d", m[3][4:])[0] for m in file_messages(fixed)]
        assert values == [float(i) for i in range(len(values))], trial  # exact prefix
        assert len(values) >= kill_at + 1 - per_period, (trial, kill_at, len(values))
        assert report.messages_per_topic == {"/value": len(values)}
        assert summary.statistics.message_count == len(values)
        with open(fixed, "rb") as f:
            names = [m.name for m in make_reader(f).iter_metadata()]
        assert names == ["run", RECOVERY_METADATA_NAME]


# --- truncation, damage, garbage -----------------------------------------------------------

def small_file(compression, chunk_size=200, n=12):
    """A finished file in memory: two topics, metadata in the middle. Returns (bytes, messages)."""
    buf = io.BytesIO()
    writer = Ros2McapWriter(buf, compression=compression, chunk_size=chunk_size,
                            flush_period_s=None, fsync=False)
    writer.add_channel("/a", "std_msgs/msg/Float64", [{}])
    writer.add_channel("/b", "std_msgs/msg/Float64", [{"depth": 1}])
    sent = []
    for i in range(n):
        for topic in ("/a", "/b"):
            data = float64_cdr(i + (0.5 if topic == "/b" else 0))
            writer.write(topic, data, T0 + i * STEP)
            sent.append((topic, T0 + i * STEP, T0 + i * STEP, data))
        if i == n // 2:
            writer.add_metadata("mid", {"i": str(i)})
    writer.close()
    return buf.getvalue(), sent


def scan(data):
    scanner = Scanner(io.BytesIO(data))
    got = []
    for rec in scanner.records():
        if type(rec).__name__ == "Message":
            ch = scanner.channels[rec.channel_id]
            got.append((ch.topic, rec.log_time, rec.publish_time, rec.data))
    return got, scanner.report


@pytest.mark.slow
@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_cut_at_every_offset(compression, tmp_path):
    data, sent = small_file(compression)
    assert len(sent) == 24 and file_messages(data) == sent
    previous = 0
    for cut in range(len(data) + 1):
        if cut < len(MAGIC):
            with pytest.raises(McapRecoverError):
                scan(data[:cut])
            continue
        got, report = scan(data[:cut])
        assert got == sent[:len(got)], cut          # an exact prefix
        assert len(got) >= previous, cut             # more bytes never give fewer messages
        previous = len(got)
        assert report.complete == (cut == len(data)), (cut, report.problems)
        if cut < len(data):
            assert report.problems
        if report.data_section_complete:
            assert len(got) == len(sent)
        if cut % 61 == 0 or cut == len(data):
            src, dst = tmp_path / f"cut{cut}.mcap", tmp_path / f"cut{cut}.fixed.mcap"
            src.write_bytes(data[:cut])
            rec_report = recover(src, dst)
            assert file_messages(dst) == got and rec_report.messages_total == len(got)
            assert_valid_ros2_mcap(dst)
            tolerant = ReadReport()
            gen = list(read_messages(src, tolerant=True, report=tolerant))
            assert len(gen) == len(got) and tolerant.messages_total == len(got)
    assert previous == len(sent)


@pytest.mark.slow
@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_flipped_bytes_are_always_noticed_and_never_crash(compression, tmp_path):
    data, sent = small_file(compression, n=6)  # every byte of it is flipped once
    original = set(sent)
    rng = random.Random(5)
    for pos in range(len(data)):
        damaged = bytearray(data)
        damaged[pos] ^= rng.randrange(1, 256)
        damaged = bytes(damaged)
        if pos < len(MAGIC):
            with pytest.raises(McapRecoverError):
                scan(damaged)
            continue
        got, report = scan(damaged)
        # Every byte of a finished file is under some CRC: a flip is always reported.
        assert not report.complete and report.problems, pos
        altered = [m for m in got if m not in original]
        assert len(altered) <= report.unverified_messages, (pos, report.problems)
        if pos % 97 == 0:
            src, dst = tmp_path / f"flip{pos}.mcap", tmp_path / f"flip{pos}.fixed.mcap"
            src.write_bytes(damaged)
            # Unverified messages are kept by default (their bytes may be wrong) ...
            assert recover(src, dst).messages_total == len(got)
            assert file_messages(dst) == got
            # ... and without them, what is left is all verified and decodes.
            strict = recover(src, dst, keep_unverified=False)
            assert strict.messages_total == len(got) - report.unverified_messages
            assert_valid_ros2_mcap(dst)
            summary = read_summary(src, tolerant=True)  # the index, if intact, else a scan
            assert summary.message_count == (len(sent) if summary.from_index else len(got))


def test_damaged_chunk_is_salvaged_and_reported(tmp_path):
    # Big chunks: the metadata record's flush splits the messages into two chunks.
    data, sent = small_file("none", chunk_size=10_000)
    got, report = scan(data)
    assert got == sent and report.complete
    # Flip one byte inside the last message's payload: CRC fails, messages are salvaged.
    pos = data.rfind(sent[-1][3]) + 6
    damaged = data[:pos] + bytes([data[pos] ^ 0x40]) + data[pos + 1:]
    got, report = scan(damaged)
    assert len(got) == len(sent) and got[:-1] == sent[:-1] and got[-1] != sent[-1]
    [damage] = report.damaged_chunks
    assert "CRC" in damage.problem
    in_chunk = damage.messages_expected  # from the message index records after the chunk
    assert 0 < in_chunk < len(sent)
    assert report.unverified_messages == damage.messages_salvaged == in_chunk
    assert damage.messages_lost == 0
    src = tmp_path / "crc.mcap"
    src.write_bytes(damaged)
    strict = recover(src, tmp_path / "strict.mcap", keep_unverified=False)
    assert file_messages(tmp_path / "strict.mcap") == sent[:len(sent) - in_chunk]
    assert strict.messages_known_lost == in_chunk  # Statistics in the summary give the total


def chunk_layout(data):
    """[(chunk offset, chunk record length, message count)] by mcap's own reader."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk
    out = []
    for ci in make_reader(io.BytesIO(data)).get_summary().chunk_indexes:
        stream = io.BytesIO(data)
        stream.seek(ci.chunk_start_offset + 9)
        chunk = Chunk.read(ReadDataStream(stream))
        n = sum(isinstance(r, Message) for r in breakup_chunk(chunk))
        out.append((ci.chunk_start_offset, ci.chunk_length, n))
    return out


def test_intact_summary_lets_the_scan_resume_after_a_broken_frame():
    data, sent = small_file("none")
    layout = chunk_layout(data)
    offset, _, n_lost = layout[3]
    assert n_lost > 0
    # A damaged length field: the frame points far past the end of the file.
    damaged = bytearray(data)
    damaged[offset + 1:offset + 9] = struct.pack("<Q", 2**40)
    got, report = scan(bytes(damaged))
    assert any("resumed at byte" in p for p in report.problems)
    assert len(got) == len(sent) - n_lost and set(got) <= set(sent)
    assert report.messages_known_lost == n_lost  # Statistics of the intact summary
    assert report.stopped_at is None and report.reason == "footer reached"


def test_lost_channel_definitions_are_taken_from_an_intact_summary():
    data, sent = small_file("none")
    first_offset, first_len, n_first = chunk_layout(data)[0]
    # Wipe the first chunk (which holds every schema and channel record) with zeros.
    damaged = bytearray(data)
    damaged[first_offset + 9:first_offset + first_len] = bytes(first_len - 9)
    got, report = scan(bytes(damaged))
    assert any("taken from the summary section" in p for p in report.problems)
    assert got == sent[n_first:]
    assert report.orphan_messages == 0


def test_tolerant_reading_of_a_crashed_file(tmp_path):
    data, sent = small_file("none")
    cut = len(data) // 2  # in the middle of the data section
    path = tmp_path / "crashed.mcap.part"
    path.write_bytes(data[:cut])
    with pytest.raises(McapReadError):
        list(read_messages(path))
    with pytest.raises(McapReadError):
        read_summary(path)
    report = ReadReport()
    gen = read_messages(path, tolerant=True, report=report)
    got = []
    while True:
        try:
            got.append(next(gen))
        except StopIteration as stop:
            assert stop.value is report
            break
    assert 0 < len(got) < len(sent)
    assert [(m[0], m[2], m[3], m[4]) for m in got] == sorted(sent[:len(got)], key=lambda m: m[1])
    assert all(m[1] == "std_msgs/msg/Float64" for m in got)
    assert not report.complete and report.stopped_at is not None and report.problems
    summary = read_summary(path, tolerant=True)
    assert not summary.from_index and summary.message_count == len(got)
    assert set(summary.channels) == {"/a", "/b"} and summary.report.problems


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(prefix=st.sampled_from(["none", "magic", "valid"]), junk=st.binary(max_size=3000),
       keep=st.integers(min_value=0, max_value=4000))
def test_garbage_never_crashes_the_scanner(prefix, junk, keep):
    if prefix == "none":
        data = junk
    elif prefix == "magic":
        data = MAGIC + junk
    else:
        data = small_file("zstd", n=10)[0][:keep] + junk
    try:
        got, report = scan(data)
    except McapRecoverError:
        assert not data.startswith(MAGIC)
        return
    assert data.startswith(MAGIC)
    assert report.messages_total == len(got)


def test_nothing_readable_raises_the_one_clear_error(tmp_path):
    empty, noise, missing = tmp_path / "empty", tmp_path / "noise", tmp_path / "missing"
    empty.write_bytes(b"")
    noise.write_bytes(os.urandom(5000))
    for src in (empty, noise, missing):
        with pytest.raises(McapRecoverError):
            recover(src, tmp_path / "out.mcap")
        with pytest.raises(McapRecoverError):
            list(read_messages(src, tolerant=True))
    assert not (tmp_path / "out.mcap").exists() and not (tmp_path / "out.mcap.part").exists()
    magic_only = tmp_path / "magic"
    magic_only.write_bytes(MAGIC)
    report = recover(magic_only, tmp_path / "out.mcap")
    assert report.messages_total == 0 and report.problems
    with open(tmp_path / "out.mcap", "rb") as f:
        assert make_reader(f).get_summary() is not None


# --- write errors --------------------------------------------------------------------------

class FullDisk(io.BufferedIOBase):
    """A stream that accepts ``capacity`` bytes, then fails like a full disk (ENOSPC)."""

    def __init__(self, capacity, fail_flush=False):
        self.data = bytearray()
        self.capacity = capacity
        self.fail_flush = fail_flush

    def writable(self):
        return True

    def write(self, b):
        room = self.capacity - len(self.data)
        if len(b) > room:
            self.data += bytes(b[:max(room, 0)])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.data += bytes(b)
        return len(b)

    def tell(self):
        return len(self.data)

    def flush(self):
        if self.fail_flush and len(self.data) > 200:
            raise OSError(errno.EIO, os.strerror(errno.EIO))


def test_full_disk_never_raises_out_of_write(tmp_path):
    disk = FullDisk(capacity=6000)
    writer = Ros2McapWriter(disk, flush_period_s=PERIOD_S, chunk_size=512)
    writer.add_channel("/v", "std_msgs/msg/Float64", [{}])
    results = [writer.write("/v", float64_cdr(i), T0 + i * STEP) for i in range(1000)]
    assert isinstance(writer.error, OSError) and writer.error.errno == errno.ENOSPC
    assert writer.failed and results[0] and not results[-1]
    assert writer.dropped > 0
    assert sum(writer.messages_written.values()) + writer.dropped == 1000
    assert writer.add_metadata("late", {"a": "b"}) is False
    assert writer.flush() is False
    assert writer.close() is None and writer.close() is None
    src = tmp_path / "full.mcap"
    src.write_bytes(bytes(disk.data))
    report = recover(src, tmp_path / "full.fixed.mcap")
    fixed = file_messages(tmp_path / "full.fixed.mcap")
    values = [struct.unpack("<d", m[3][4:])[0] for m in fixed]
    assert values == [float(i) for i in range(len(values))]
    assert len(values) >= sum(writer.messages_written.values()) > 0
    assert report.messages_total == len(values)


def test_eio_on_flush_is_recorded(tmp_path):
    writer = Ros2McapWriter(FullDisk(capacity=10**9, fail_flush=True), flush_period_s=0)
    writer.add_channel("/v", "std_msgs/msg/Float64", [{}])
    assert [writer.write("/v", float64_cdr(i), i) for i in range(5)][-1] is False
    assert writer.error.errno == errno.EIO and writer.dropped >= 1
    writer.close()


FSIZE_CHILD = r"""
import errno, resource, signal, struct, sys
from marine_adaptive_control.logs.mcap_io import Ros2McapWriter
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)       # get EFBIG instead of being killed
resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
w = Ros2McapWriter(sys.argv[1], flush_period_s=0.05)
w.add_channel('/v', 'std_msgs/msg/Float64', [{}])
ok = sum(w.write('/v', b'\x00\x01\x00\x00' + struct.pack('<d', i), i * 10_000_000)
         for i in range(5000))
result = w.close()
assert w.error is not None and w.error.errno == errno.EFBIG, w.error
assert str(result).endswith('.part'), result
print(ok, w.dropped, sum(w.messages_written.values()))
"""


def test_real_file_size_limit_is_survived_and_recoverable(tmp_path):
    path = tmp_path / "limited.mcap"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO_ROOT)] + sys.path))
    result = subprocess.run([sys.executable, "-c", FSIZE_CHILD, str(path)], capture_output=True,
                            text=True, env=env, timeout=120, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    ok, dropped, kept = map(int, result.stdout.split())
    assert 0 < kept <= ok < 5000 and dropped == 5000 - kept
    assert not path.exists()
    report = recover(path.with_name("limited.mcap.part"), tmp_path / "limited.fixed.mcap")
    assert report.messages_total >= kept
    assert_valid_ros2_mcap(tmp_path / "limited.fixed.mcap")


def test_command_line_info_and_recover(tmp_path, capsys):
    from marine_adaptive_control.logs.mcap_io.__main__ import main
    data, sent = small_file("zstd")
    (tmp_path / "ok.mcap").write_bytes(data)
    (tmp_path / "cut.mcap").write_bytes(data[:len(data) // 2])
    assert main(["info", str(tmp_path / "ok.mcap")]) == 0
    assert f"{len(sent)} messages" in capsys.readouterr().out
    assert main(["info", str(tmp_path / "cut.mcap")]) == 1
    assert "error:" in capsys.readouterr().err
    assert main(["info", "--tolerant", str(tmp_path / "cut.mcap")]) == 0
    assert "rebuilt by a tolerant scan" in capsys.readouterr().out
    assert main(["recover", str(tmp_path / "cut.mcap"), str(tmp_path / "fixed.mcap")]) == 0
    assert "INCOMPLETE" in capsys.readouterr().out
    assert_valid_ros2_mcap(tmp_path / "fixed.mcap")


def test_recover_part_file_onto_its_final_name(tmp_path):
    """recover(X.mcap.part, X.mcap), the usual repair of a crashed recording, keeps the input intact."""
    from mcap.reader import make_reader

    from marine_adaptive_control.logs.mcap_io import Ros2McapWriter, recover

    final = tmp_path / "run.mcap"
    w = Ros2McapWriter(final, flush_period_s=0.0)
    ch = w.add_channel("/x", "std_msgs/msg/Float64", [{}])
    for i in range(50):
        w.write(ch, b"\x00\x01\x00\x00" + struct.pack("<d", float(i)), i * 1000)
    w.flush()
    part = final.with_name("run.mcap.part")
    assert part.exists() and not final.exists()       # a crash now: no close()
    rep = recover(part, final)
    assert sum(rep.messages_per_topic.values()) == 50
    with open(final, "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == 50
