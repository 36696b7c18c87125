"""Recorder, recover and replay over real DDS, each node a separate process found through the ament index.

(i)   simulator + controller (simulated-time lockstep) + recorder; SIGINT the recorder: the file is a
      complete, indexed ROS 2 MCAP (checked with the independent ``mcap`` reader and ``mcap_ros2``
      decoder) holding exactly the messages a subscriber in the test process received, and the run
      metadata;
(ii)  SIGKILL the recorder at seeded random moments (wall-clock run), ``recover`` the ``.part``: a
      valid file losing at most about one control period (0.1 s) before the kill;
(iii) ``replay`` the log of (i) into a fresh domain: a subscriber gets every recorded topic with the
      same count, order and bytes;
(iv)  ``replay --report`` of the log of (i): summary.json and PNGs, equal to the offline closed loop.

Each test group has its own ROS_DOMAIN_ID (1..101, from ``ros_processes.new_domain_id``) and localhost-only
discovery; every process is stopped (SIGINT, then SIGKILL) in the fixtures' teardown.
"""

import json
import os
import random
import signal
import subprocess
import time
from collections import defaultdict
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
import yaml  # noqa: E402
from geometry_msgs.msg import AccelStamped, WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray  # noqa: E402

from marine_adaptive_control.logs.mcap_io import McapIoError, read_summary, schema_text  # noqa: E402
from marine_adaptive_control.logs.mcap_io.qos import QOS_KEYS  # noqa: E402

pytestmark = pytest.mark.dds

PKG = "marine_adaptive_control"
REPO_ROOT = Path(__file__).resolve().parent.parent
UNDER_DEV_SH = os.environ.get("MARINE_ADAPTIVE_CONTROL_DEV_ENV") == "1"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
STOP_TIMEOUT_S = 10.0                 # what ros2 launch allows before SIGKILL
LOCKSTEP_DURATION_S = 40.0            # simulated seconds of the recorded run
CONTROL_PERIOD_S = 0.1
#: Allowance on top of one control period for the skew between the probe's and the recorder's
#: receive times and for timer jitter [s].
KILL_SLACK_S = 0.03

STREAMS = {"/odom": Odometry, "/accel": AccelStamped, "/joint_states": JointState,
           "/u_c": Float64MultiArray, "/estimates": JointState, "/controller_state": JointState,
           "/wrench": WrenchStamped}
ALL_TOPICS = dict(STREAMS, **{"/clock": Clock, "/reference/speed": Float64})


def _unavailable(reason):
    if UNDER_DEV_SH:
        pytest.fail(f"{reason} (running under scripts/dev.sh, so this is an error)")
    pytest.skip(f"{reason}; run `bash scripts/dev.sh test -k recorder`")


def executable(name):
    """``<prefix>/lib/<pkg>/<name>`` for the prefix the ament index gives, as ``ros2 run`` finds it."""
    try:
        from ament_index_python.packages import get_package_prefix
        path = Path(get_package_prefix(PKG)) / "lib" / PKG / name
    except (ImportError, LookupError, ValueError, OSError) as exc:
        _unavailable(f"the ament index does not know {PKG} ({exc!r})")
    if not path.is_file():
        _unavailable(f"{path} is not installed (bash scripts/dev.sh build)")
    return [str(path)]


def config_file(name="rov_speed.yaml"):
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(PKG)) / "config" / name

from ros_processes import Processes, new_domain_id  # noqa: E402


def ros_env(domain_id):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                PYTHONUNBUFFERED="1")


class Probe:
    """A node in the test process: raw subscriptions on the given topics, (receive time, bytes) per topic."""

    def __init__(self, domain_id, topics):
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, args=[])
        self.node = rclpy.create_node("test_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.got = defaultdict(list)
        self.subs = {}
        for topic, cls in topics.items():
            latched = topic.startswith("/reference/")
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10 if latched else 20000,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            self.subs[topic] = self.node.create_subscription(
                cls, topic, lambda data, t=topic: self.got[t].append((time.time_ns(), bytes(data))), qos, raw=True)

    def spin_until(self, condition, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return condition()

    def spin_for(self, seconds):
        self.spin_until(lambda: False, seconds)

    def subscribed_by(self, topic, node_name):
        return any(i.node_name == node_name for i in self.node.get_subscriptions_info_by_topic(topic))

    def bytes_of(self, topic):
        return [b for _, b in self.got[topic]]

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def read_with_independent_reader(path):
    """(header, summary, {topic: [bytes]}, {topic: decoded count}, metadata) via mcap + mcap_ros2 only."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header, summary = reader.get_header(), reader.get_summary()
        data, decoded = defaultdict(list), defaultdict(int)
        for _schema, channel, message, ros_msg in reader.iter_decoded_messages(log_time_order=True):
            data[channel.topic].append(message.data)
            decoded[channel.topic] += ros_msg is not None
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return header, summary, data, decoded, metadata


# -- (i) a recorded lockstep run -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory):
    """Record one simulated-time run of the ROV example; everything the tests of (i), (iii), (iv) need."""
    tmp = tmp_path_factory.mktemp("recorded_run")
    domain = new_domain_id()
    procs = Processes(ros_env(domain), tmp, stop_timeout=STOP_TIMEOUT_S)
    probe = Probe(domain, ALL_TOPICS)
    try:
        cfg = config_file()
        duration = ["-p", f"duration_s:={LOCKSTEP_DURATION_S}"]
        # A latched set-point published before the recorder exists: it must be captured (transient local).
        latched = probe.node.create_publisher(Float64, "/reference/speed", QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        latched.publish(Float64(data=0.8))
        out = tmp / "run.mcap"
        rec = procs.start("recorder", executable("recorder") + [
            "--ros-args", "--params-file", str(cfg), *duration, "-p", f"output:={out}", "-p", "use_sim_time:=true",
            "-p", "lockstep:=true", "-p", "setpoint_source:=schedule", "-p", f"config_file:={cfg}"])
        assert probe.spin_until(lambda: probe.subscribed_by("/reference/speed", "recorder"), 30), \
            procs.output("recorder")
        # The simulator re-sends its first state until it is answered; it waits for the controller plus two
        # observers (the recorder and this probe) on every state topic first, so both see the same sends
        # (once in CI the recorder had 404 odom messages and the probe 403: the first went out after the
        # recorder had matched and before the probe had).
        sim = procs.start("simulator", executable("simulator") + [
            "--ros-args", "--params-file", str(cfg), *duration, "-p", "lockstep:=true",
            "-p", "lockstep_wait_subscribers:=2"])
        assert probe.spin_until(lambda: all(probe.subscribed_by(t, "recorder") for t in
                                            ("/odom", "/accel", "/joint_states", "/clock")), 30), \
            procs.output("recorder") + procs.output("simulator")
        probe.spin_for(0.3)
        t0 = time.monotonic()
        ctl = procs.start("controller", executable("controller") + [
            "--ros-args", "--params-file", str(cfg), *duration, "-p", "lockstep:=true", "-p", "use_sim_time:=true",
            "-p", "setpoint_source:=schedule", "-p", "lockstep_wait_subscribers:=2"])
        done = probe.spin_until(lambda: "lockstep run finished" in procs.output("simulator"), 120)
        assert done, procs.output("simulator")[-3000:] + procs.output("controller")[-3000:]
        run_wall = time.monotonic() - t0
        # This process may still be taking the last messages from its queues: wait for the full count.
        steps = int(round(LOCKSTEP_DURATION_S * 10)) + 1
        probe.spin_until(lambda: all(len(probe.got[t]) >= steps for t in ("/estimates", "/u_c")), 20.0)
        probe.spin_for(1.0)   # the last messages in flight
        assert procs.stop(ctl) == 0 and procs.stop(sim) == 0
        probe.spin_for(0.3)
        t_int = time.monotonic()
        code = procs.stop(rec)
        stop_s = time.monotonic() - t_int
        yield {"path": out, "probe": {t: probe.bytes_of(t) for t in ALL_TOPICS}, "recorder_exit": code,
               "stop_s": stop_s, "recorder_output": procs.output("recorder"), "run_wall_s": run_wall,
               "config": cfg, "domain": domain}
    finally:
        procs.stop_all()
        probe.close()


def test_graceful_stop_gives_a_complete_indexed_file_with_zero_loss(recorded_run):
    run = recorded_run
    path = run["path"]
    print(f"recorded run: {run['run_wall_s']:.1f} s wall; recorder stopped {run['stop_s']:.2f} s after SIGINT")
    assert run["recorder_exit"] == 0, run["recorder_output"][-3000:]
    assert run["stop_s"] < STOP_TIMEOUT_S
    assert path.is_file() and not Path(str(path) + ".part").exists()
    header, summary, data, decoded, metadata = read_with_independent_reader(path)

    assert header.profile == "ros2"
    assert summary is not None and summary.statistics is not None
    assert summary.chunk_indexes and summary.statistics.chunk_count == len(summary.chunk_indexes)
    names = {s.name for s in summary.schemas.values()}
    assert {"nav_msgs/msg/Odometry", "geometry_msgs/msg/AccelStamped", "sensor_msgs/msg/JointState",
            "std_msgs/msg/Float64MultiArray", "std_msgs/msg/Float64", "rosgraph_msgs/msg/Clock",
            "geometry_msgs/msg/WrenchStamped"} == names
    for schema in summary.schemas.values():
        assert schema.encoding == "ros2msg"
        assert schema.data.decode() == schema_text(schema.name)
    topics = {c.topic: c for c in summary.channels.values()}
    assert set(topics) == set(ALL_TOPICS), sorted(topics)
    for topic, channel in topics.items():
        assert channel.message_encoding == "cdr"
        profiles = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert isinstance(profiles, list) and len(profiles) == 1, (topic, profiles)
        assert list(profiles[0]) == list(QOS_KEYS)
        assert profiles[0]["reliability"] == "reliable"
        assert profiles[0]["durability"] == ("transient_local" if topic == "/reference/speed" else "volatile")

    counts = {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
    steps = int(round(LOCKSTEP_DURATION_S * 10)) + 1
    assert counts["/estimates"] == steps and counts["/u_c"] == steps
    assert counts["/reference/speed"] == 1
    for topic in ALL_TOPICS:
        # Zero loss: the same messages, in the same order, as the independent subscriber received.
        assert counts[topic] == len(run["probe"][topic]) == len(data[topic]) == decoded[topic], topic
        assert data[topic] == run["probe"][topic], topic
    assert summary.statistics.message_count == sum(counts.values())

    meta = metadata["marine_adaptive_control.run"]
    assert meta["vehicle"] == "rov_surge" and meta["mode"] == "velocity"
    assert json.loads(meta["true_values"]) == {"m": 4.0, "d0": 1.0, "T": 1.0}
    assert json.loads(meta["initial_estimates"]) == {"m": 2.0, "d0": 0.5, "T": 0.4}
    from marine_adaptive_control.runs.settings import load_yaml

    assert json.loads(meta["gains"])["k_u"] == list(load_yaml(run["config"]).gains.k_u)     # the config's
    assert meta["package_version"] and meta["config_file"] == str(run["config"])
    assert "received" in run["recorder_output"] and "dropped 0" in run["recorder_output"]


# -- (iii) replay into a fresh domain ---------------------------------------------------------------------

def test_replay_reproduces_count_order_and_content(recorded_run, tmp_path):
    _, _, data, _, _ = read_with_independent_reader(recorded_run["path"])
    domain = new_domain_id()
    while domain == recorded_run["domain"]:
        domain = new_domain_id()
    procs = Processes(ros_env(domain), tmp_path, stop_timeout=STOP_TIMEOUT_S)
    probe = Probe(domain, ALL_TOPICS)
    try:
        t0 = time.monotonic()
        rep = procs.start("replay", executable("replay") + [
            str(recorded_run["path"]), "--rate", "10", "--wait-for-subscribers", "1", "--delay", "0.5"])
        finished = probe.spin_until(lambda: rep.poll() is not None, 120)
        # replay waits for the acknowledgements of this process's DDS readers; the Python side may
        # still be taking the last messages from their queues
        probe.spin_until(lambda: all(len(probe.got[t]) >= len(data[t]) for t in ALL_TOPICS), 20.0)
        probe.spin_for(0.5)
        assert finished and rep.returncode == 0, procs.output("replay")[-3000:]
        print(f"replay at 10x: {time.monotonic() - t0:.1f} s wall")
        for topic in ALL_TOPICS:
            got = probe.bytes_of(topic)
            missing = [i for i, b in enumerate(data[topic]) if b not in set(got)][:10]
            assert len(got) == len(data[topic]), (topic, len(got), len(data[topic]), "first missing", missing)
            assert got == data[topic], f"{topic}: order or content differs"
        assert "transient_local" in procs.output("replay")   # the latched topic stays latched
    finally:
        procs.stop_all()
        probe.close()


# -- (iv) offline report of the recorded run -----------------------------------------------------------------

def test_offline_report_of_the_recorded_run_matches_the_offline_loop(recorded_run, tmp_path):
    import numpy as np

    from marine_adaptive_control.runs import examples
    from marine_adaptive_control.runs.settings import load_yaml

    r = subprocess.run(executable("replay") + [str(recorded_run["path"]), "--report", str(tmp_path)],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    for name in ("states", "estimates", "baseline"):
        assert (tmp_path / f"{name}.png").read_bytes()[:8] == PNG_MAGIC
    settings = load_yaml(recorded_run["config"]).replace(duration_s=LOCKSTEP_DURATION_S)
    log = examples.run(settings)
    want = examples.summarize_log(settings, log)
    assert summary["completed"] and summary["stable"] and summary["log"]["complete"]
    assert summary["samples"] == len(log["t"])
    # Lockstep is the offline loop over DDS: the estimates recorded are the offline ones, bit for bit.
    assert summary["final_estimates"] == want["final_estimates"]
    assert summary["settling_time_s"] == want["settling_time_s"]
    # the desired trajectory and errors come from the recorded controller_state, not a recomputation
    assert summary["controller_recomputation"]["source"] == "recorded controller_state"
    # ... and so do the learning statuses: the codes the node published are the offline loop's
    assert summary["learning"] == want["learning"]
    assert np.isclose(summary["rms_tracking_error"], want["rms_tracking_error"], rtol=1e-9)


# -- (ii) SIGKILL and recover ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def wall_clock_loop(tmp_path_factory):
    """Simulator + controller in wall-clock mode, and a probe recording what they publish."""
    tmp = tmp_path_factory.mktemp("wall_clock_loop")
    domain = new_domain_id()
    procs = Processes(ros_env(domain), tmp, stop_timeout=STOP_TIMEOUT_S)
    probe = Probe(domain, STREAMS)
    try:
        cfg = config_file()
        procs.start("simulator", executable("simulator") + ["--ros-args", "--params-file", str(cfg)])
        procs.start("controller", executable("controller") + ["--ros-args", "--params-file", str(cfg)])
        assert probe.spin_until(lambda: probe.got["/u_c"] and probe.got["/odom"], 30), \
            procs.output("simulator") + procs.output("controller")
        yield procs, probe, tmp
    finally:
        procs.stop_all()
        probe.close()


@pytest.mark.parametrize("trials, seed", [(3, 11), (10, 12)], ids=["quick-3-trials", "full-10-trials"])
def test_sigkill_then_recover_loses_at_most_one_control_period(wall_clock_loop, trials, seed):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    procs, probe, tmp = wall_clock_loop
    rng = random.Random(seed)
    losses = []
    for trial in range(trials):
        out = tmp / f"kill_{seed}_{trial}.mcap"
        # A unique node name: the endpoints of a SIGKILLed recorder stay in the graph until their lease ends.
        name = f"recorder_{seed}_{trial}"
        rec = procs.start(name, executable("recorder") + [
            "--ros-args", "--params-file", str(config_file()), "-p", f"output:={out}", "-r", f"__node:={name}"])
        assert probe.spin_until(lambda name=name: all(probe.subscribed_by(t, name) for t in STREAMS), 30), \
            procs.output(name)
        part = Path(str(out) + ".part")

        def recording_everything(part=part):   # DDS matching can lag the graph by seconds here: wait for data
            try:
                channels = read_summary(part, tolerant=True).channels
            except McapIoError:
                return False
            return all(t in channels and channels[t].message_count > 0 for t in STREAMS)

        assert probe.spin_until(recording_everything, 30), procs.output(name)
        probe.spin_for(1.0 + rng.uniform(0.0, 2.0))      # seeded random moment
        kill_ns = time.time_ns()
        os.killpg(rec.pid, signal.SIGKILL)
        rec.wait()
        probe.spin_for(0.2)
        assert part.is_file() and not out.exists()
        r = subprocess.run(executable("recover") + [str(part)], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stdout + r.stderr
        assert out.is_file()
        with open(out, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            assert reader.get_header().profile == "ros2" and summary.statistics.message_count > 0
            recovered = defaultdict(list)
            for _s, channel, message, decoded in reader.iter_decoded_messages():
                assert decoded is not None
                recovered[channel.topic].append((message.log_time, message.data))
            assert "marine_adaptive_control.run" in {m.name for m in reader.iter_metadata()}
        trial_loss = 0.0
        for topic in STREAMS:
            assert recovered[topic], f"trial {trial}: nothing recovered on {topic}"
            have = {d for _, d in recovered[topic]}
            first_ns = min(t for t, _ in recovered[topic])
            # Every message the probe got from 0.2 s after the recording started until one control
            # period before the kill must be in the repaired file.
            window = [(t, b) for t, b in probe.got[topic] if first_ns + 2e8 <= t <= kill_ns - 1e9 * (
                CONTROL_PERIOD_S + KILL_SLACK_S)]
            missing = [t for t, b in window if b not in have]
            assert window, f"trial {trial} {topic}: no message to compare"
            assert not missing, \
                f"trial {trial} {topic}: {len(missing)} lost, from {(kill_ns - missing[0]) / 1e9:.3f} s before the kill"
            lost = [t for t, b in probe.got[topic] if first_ns + 2e8 <= t <= kill_ns and b not in have]
            if lost:   # how far before the kill the data lost by it starts
                trial_loss = max(trial_loss, (kill_ns - min(lost)) / 1e9)
        losses.append(trial_loss)
        if trial > 0:
            continue
        # The repaired file is usable by the package's own tools too.
        rep = subprocess.run(executable("replay") + [str(out), "--report", str(tmp / f"report_{seed}_{trial}"),
                                                     "--no-plots"], capture_output=True, text=True, timeout=120)
        assert rep.returncode == 0 and "Traceback" not in rep.stderr, rep.stderr
    print(f"SIGKILL trials (seed {seed}): data lost before the kill, per trial: "
          + ", ".join(f"{x * 1000:.0f} ms" for x in losses))


def test_replay_topic_filter_start_offset_rate_and_clock(recorded_run, tmp_path):
    _, _, data, _, _ = read_with_independent_reader(recorded_run["path"])
    from mcap.reader import make_reader
    with open(recorded_run["path"], "rb") as f:
        times = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages(log_time_order=True)]
    first = times[0][1]
    start_s = 25.0
    want = [d for topic, t, d in times if topic == "/u_c" and t >= first + start_s * 1e9]
    domain = new_domain_id()
    while domain == recorded_run["domain"]:
        domain = new_domain_id()
    procs = Processes(ros_env(domain), tmp_path, stop_timeout=STOP_TIMEOUT_S)
    probe = Probe(domain, {"/u_c": Float64MultiArray, "/clock": Clock, "/odom": Odometry})
    try:
        t0 = time.monotonic()
        rep = procs.start("replay", executable("replay") + [
            str(recorded_run["path"]), "--topics", "/u_c", "/clock", "--start", str(start_s), "--rate", "5",
            "--clock", "50", "--wait-for-subscribers", "1"])
        assert probe.spin_until(lambda: rep.poll() is not None, 60) and rep.returncode == 0, procs.output("replay")
        wall = time.monotonic() - t0
        # acknowledged by this process's DDS reader; wait until the Python side has taken them all
        probe.spin_until(lambda: len(probe.got["/u_c"]) >= len(want), 20.0)
        probe.spin_for(0.3)
        got = probe.bytes_of("/u_c")
        assert got == want, (len(got), len(want), procs.output("replay")[-2000:])
        assert not probe.got["/odom"]
        clocks = [Clock_from(b) for b in probe.bytes_of("/clock")]
        # /clock comes from the player (the recorded /clock is not replayed with --clock): 50 Hz of wall
        # time, log time advancing 5x as fast, from the start offset on.
        span = (LOCKSTEP_DURATION_S - start_s) / 5
        assert 0.5 * 50 * span <= len(clocks) <= 50 * (span + 2), (len(clocks), span)
        assert clocks == sorted(clocks) and clocks[0] >= first + start_s * 1e9 - 1
        assert wall >= span, (wall, span)
    finally:
        procs.stop_all()
        probe.close()


def Clock_from(cdr):
    from rclpy.serialization import deserialize_message
    c = deserialize_message(cdr, Clock).clock
    return c.sec * 10 ** 9 + c.nanosec


#: Commands the controller must go on sending after the recorder failed, and the time allowed for them [s].
COMMANDS_AFTER = 20
COMMANDS_TIMEOUT_S = 30.0


def test_write_error_in_the_recorder_does_not_disturb_control(wall_clock_loop):
    """A recorder whose file cannot grow (RLIMIT_FSIZE: EFBIG, as a full disk gives ENOSPC) keeps running,
    says so, and the controller goes on commanding; the .part left behind is recoverable.
    """
    import resource

    procs, probe, tmp = wall_clock_loop
    out = tmp / "full_disk.mcap"
    name = "recorder_full_disk"

    def limit_file_size():
        resource.setrlimit(resource.RLIMIT_FSIZE, (12_000, 12_000))

    rec = procs.start(name, executable("recorder") + [
        "--ros-args", "--params-file", str(config_file()), "-p", f"output:={out}", "-r", f"__node:={name}"],
        preexec_fn=limit_file_size)
    assert probe.spin_until(lambda: "failed" in procs.output(name), 30), procs.output(name)
    # the controller goes on commanding (a count of commands after the failure; the 10 Hz period itself
    # is measured by bench/dds_loop.py, which also runs a recorder)
    failed_at = time.time()
    assert probe.spin_until(lambda: sum(1 for t, _ in probe.got["/u_c"] if t * 1e-9 >= failed_at) >= COMMANDS_AFTER,
                            COMMANDS_TIMEOUT_S), "the controller stopped commanding while the recorder fails"
    assert rec.poll() is None, "the recorder died on a write error"
    assert procs.stop(rec) == 1
    text = procs.output(name)
    assert "write error" in text and "Traceback" not in text, text
    part = Path(str(out) + ".part")
    r = subprocess.run(executable("recover") + [str(part)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and out.is_file(), r.stdout + r.stderr


def test_replay_ros_mode_on_truncated_and_corrupted_logs(recorded_run, tmp_path):
    blob = recorded_run["path"].read_bytes()
    domain = new_domain_id()
    env = ros_env(domain)
    cases = {"cut_8": blob[:8], "cut_third": blob[: len(blob) // 3], "cut_last_byte": blob[:-1],
             "garbage": b"\x00" * 4096}
    flipped = bytearray(blob)
    rng = random.Random(5)
    for _ in range(30):
        flipped[rng.randrange(len(blob))] ^= 0xFF
    cases["flipped"] = bytes(flipped)
    for name, data in cases.items():
        p = tmp_path / f"{name}.mcap"
        p.write_bytes(data)
        r = subprocess.run(executable("replay") + [str(p), "--rate", "1000", "--ack-timeout", "0.5"], env=env,
                           capture_output=True, text=True, timeout=60)
        assert r.returncode in (0, 1, 2) and "Traceback" not in r.stderr, (name, r.stderr[-2000:])
        assert "damaged or incomplete" in r.stderr or "nothing readable" in r.stderr, (name, r.stderr[-2000:])


def test_replay_skips_a_message_the_middleware_refuses_and_plays_the_rest(tmp_path):
    """A damaged log can hold bytes that are no valid sample of their topic's type: here a std_msgs/Float64
    (a bounded type) payload longer than the type allows, which Fast DDS refuses to write
    ("cannot publish data"). Seen once in CI on the bit-flipped log above. Replay skips it, says so, and
    plays every other message in order (a subscriber gets them all).
    """
    from rclpy.serialization import serialize_message

    from marine_adaptive_control.logs.mcap_io import Ros2McapWriter

    path = tmp_path / "refused.mcap"
    qos = [{"reliability": "reliable", "durability": "volatile", "history": "keep_last", "depth": 10}]
    with Ros2McapWriter(path, flush_period_s=None, fsync=False) as w:
        w.add_channel("/speed_under_test", "std_msgs/msg/Float64", qos)
        for k in range(5):
            data = serialize_message(Float64(data=float(k)))
            w.write("/speed_under_test", data + b"\x00" * 96 if k == 2 else data, (k + 1) * 10 ** 8)
    domain = new_domain_id()
    probe = Probe(domain, {"/speed_under_test": Float64})
    try:
        proc = subprocess.Popen(executable("replay") + [str(path), "--wait-for-subscribers", "1",
                                                        "--ack-timeout", "2"],
                                env=ros_env(domain), stderr=subprocess.PIPE, text=True)
        probe.spin_until(lambda: len(probe.got["/speed_under_test"]) >= 4 or proc.poll() is not None, 30)
        _, err = proc.communicate(timeout=30)
        probe.spin_for(0.3)
        got = [rclpy.serialization.deserialize_message(b, Float64).data
               for _t, b in probe.got["/speed_under_test"]]
    finally:
        probe.close()
    assert proc.returncode == 0 and "Traceback" not in err, err[-2000:]
    assert "/speed_under_test: skipped 1 message(s) the middleware refused" in err, err[-2000:]
    assert "published 4 messages" in err, err[-2000:]
    assert got == [0.0, 1.0, 3.0, 4.0], got


def test_recorder_helpers():
    from rclpy.qos import QoSProfile
    from rclpy.serialization import serialize_message

    from marine_adaptive_control.ros.nodes.recorder import header_first, header_stamp_ns, subscription_qos

    odom = Odometry()
    odom.header.stamp.sec, odom.header.stamp.nanosec = 12, 345
    assert header_stamp_ns(serialize_message(odom)) == 12 * 10 ** 9 + 345
    assert header_first("nav_msgs/msg/Odometry") and header_first("sensor_msgs/msg/JointState")
    assert not header_first("std_msgs/msg/Float64MultiArray") and not header_first("rosgraph_msgs/msg/Clock")

    class Endpoint:
        def __init__(self, reliability, durability):
            self.qos_profile = QoSProfile(depth=1, reliability=reliability, durability=durability)

    R, B = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
    T, V = DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE
    q = subscription_qos([Endpoint(R, T)], 1000)
    assert (q.reliability, q.durability, q.depth) == (R, T, 1000)
    q = subscription_qos([Endpoint(R, T), Endpoint(R, V)], 50)
    assert (q.reliability, q.durability) == (R, V)
    q = subscription_qos([Endpoint(B, V), Endpoint(R, V)], 50)
    assert (q.reliability, q.durability) == (B, V)


def test_replay_qos_keeps_matching_policies_and_a_deep_repair_window():
    """Replay keeps the recorded reliability and durability (what matching depends on); volatile topics get
    at least REPLAY_MIN_DEPTH of history so a lagging reliable reader can be repaired at --rate 10, while a
    latched topic keeps its recorded depth (a late joiner gets the whole history).
    """
    from rclpy.qos import HistoryPolicy

    from marine_adaptive_control.ros.nodes.replay import REPLAY_MIN_DEPTH, qos_from_profiles

    assert REPLAY_MIN_DEPTH >= 1000
    q = qos_from_profiles([{"reliability": "reliable", "durability": "volatile", "history": "keep_last", "depth": 10}])
    assert (q.reliability, q.durability, q.history, q.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, HistoryPolicy.KEEP_LAST, REPLAY_MIN_DEPTH)
    q = qos_from_profiles([{"reliability": "best_effort", "durability": "volatile", "depth": 5000}])
    assert (q.reliability, q.depth) == (ReliabilityPolicy.BEST_EFFORT, 5000)
    q = qos_from_profiles([{"reliability": "reliable", "durability": "transient_local", "depth": 1}])
    assert (q.durability, q.depth) == (DurabilityPolicy.TRANSIENT_LOCAL, 1)
    q = qos_from_profiles([])
    assert (q.reliability, q.durability, q.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, REPLAY_MIN_DEPTH)
