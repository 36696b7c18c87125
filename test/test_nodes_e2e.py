"""End to end over real DDS: ``simulator`` and ``controller`` as separate processes, probed with rclpy.

The nodes are started the way ``ros2 run marine_adaptive_control <exe>`` starts them: the executable
``<prefix>/lib/marine_adaptive_control/<exe>`` for the package prefix the ament index gives
(``install/setup.bash`` sourced, as ``bash scripts/dev.sh test`` does). Without an install space the
tests are skipped (failed under dev.sh), unless ``MARINE_ADAPTIVE_CONTROL_E2E_FROM_SOURCE=1`` allows
``python -m marine_adaptive_control.ros.nodes.<exe>`` from the source tree instead.

Each test has its own ROS_DOMAIN_ID and localhost-only discovery; every process is stopped (SIGINT,
then SIGKILL) in the fixture's teardown, whatever the outcome.
"""

import math
import os
import signal
import sys
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray  # noqa: E402

from marine_adaptive_control.vehicles.frames import compass_deg_to_yaw_enu, quaternion_to_yaw  # noqa: E402

pytestmark = pytest.mark.dds

PKG = "marine_adaptive_control"
REPO_ROOT = Path(__file__).resolve().parent.parent
UNDER_DEV_SH = os.environ.get("MARINE_ADAPTIVE_CONTROL_DEV_ENV") == "1"
FROM_SOURCE = os.environ.get("MARINE_ADAPTIVE_CONTROL_E2E_FROM_SOURCE") == "1"

#: Time allowed for a process to exit after SIGINT before it is killed [s].
STOP_TIMEOUT_S = 5.0
#: Time allowed from start until the controller's first u_c arrives [s] (imports + discovery).
STARTUP_TIMEOUT_S = 20.0
#: Time allowed for the surge speed to come within SPEED_TOL of a new set-point [s]; offline, the
#: ROV example from rest reaches 90 % of a 1 m/s step in about 8 s.
FOLLOW_TIMEOUT_S = 15.0
SPEED_TOL = 0.15           # relative


def _unavailable(reason):
    if UNDER_DEV_SH:
        pytest.fail(f"{reason} (running under scripts/dev.sh, so this is an error)")
    pytest.skip(f"{reason}; run `bash scripts/dev.sh test` (or set MARINE_ADAPTIVE_CONTROL_E2E_FROM_SOURCE=1)")


@pytest.fixture(scope="module")
def launcher():
    """(command for an executable, path of a config file), found as ``ros2 run`` would."""
    try:
        from ament_index_python.packages import get_package_prefix, get_package_share_directory
        prefix = Path(get_package_prefix(PKG))
        share = Path(get_package_share_directory(PKG))
    except (ImportError, OSError, LookupError, ValueError) as exc:   # PackageNotFoundError is a KeyError
        if FROM_SOURCE:
            return (lambda exe: [sys.executable, "-m", f"{PKG}.ros.nodes.{exe}"]), REPO_ROOT / "config"
        _unavailable(f"the ament index does not know {PKG} ({type(exc).__name__}: {exc})")
    missing = [exe for exe in ("simulator", "controller") if not (prefix / "lib" / PKG / exe).is_file()]
    if missing:
        if FROM_SOURCE:
            return (lambda exe: [sys.executable, "-m", f"{PKG}.ros.nodes.{exe}"]), REPO_ROOT / "config"
        _unavailable(f"{missing} not installed under {prefix}/lib/{PKG} (rebuild: bash scripts/dev.sh build)")
    return (lambda exe: [str(prefix / "lib" / PKG / exe)]), share / "config"


@pytest.fixture
def domain_id():
    """A ROS_DOMAIN_ID in 1..101 of this test alone (also under pytest-xdist; see ros_processes)."""
    return new_domain_id()


from ros_processes import Processes, new_domain_id  # noqa: E402


@pytest.fixture
def processes(domain_id, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    procs = Processes(env, tmp_path, stop_timeout=STOP_TIMEOUT_S)
    yield procs
    procs.stop_all()
    for name, _, _ in procs.procs:   # shown by pytest when the test failed
        print(f"----- {name} output (domain {domain_id}) -----\n{procs.output(name)[-4000:]}")


class Probe:
    """An rclpy node in the test process, on the test's domain, recording u_c, estimates and odom."""

    def __init__(self, domain_id, namespace=""):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, args=[])
        self.node = rclpy.create_node("e2e_probe", context=self.context, namespace=namespace)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.commands, self.estimates, self.speeds, self.yaws = [], [], [], []
        self.node.create_subscription(Float64MultiArray, "u_c",
                                      lambda m: self.commands.append((time.monotonic(), m)), 50)
        self.node.create_subscription(JointState, "estimates",
                                      lambda m: self.estimates.append((time.monotonic(), m)), 50)
        self.node.create_subscription(Odometry, "odom", self._on_odom, 50)
        self.joints = []
        self.node.create_subscription(JointState, "joint_states",
                                      lambda m: self.joints.append((time.monotonic(), m)), 50)

    def _on_odom(self, m):
        now = time.monotonic()
        self.speeds.append((now, m.twist.twist.linear.x))
        q = m.pose.pose.orientation
        self.yaws.append((now, quaternion_to_yaw((q.x, q.y, q.z, q.w)), m.twist.twist.angular.z))

    def spin_until(self, condition, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return condition()

    def spin_for(self, seconds):
        self.spin_until(lambda: False, seconds)

    def publish_once_default_qos(self, topic, value):
        """What ``ros2 topic pub --once TOPIC std_msgs/msg/Float64 "{data: V}"`` does: default QoS
        (reliable, volatile), wait for a matching subscription, publish once, linger, exit. It lingers until
        the subscriber acknowledged the sample: a volatile writer destroyed a fixed 0.1 s after publishing lost
        the set-point once in a full-suite run, when the subscriber's side of the match was not complete yet.
        """
        pub = self.node.create_publisher(Float64, topic, 10)
        assert self.spin_until(lambda: pub.get_subscription_count() >= 1, 10.0), f"nobody subscribes to {topic}"
        pub.publish(Float64(data=float(value)))
        assert pub.wait_for_all_acked(Duration(seconds=10.0)), f"{topic}: the sample was not acknowledged in 10 s"
        self.spin_for(0.1)
        self.node.destroy_publisher(pub)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def probe(domain_id, monkeypatch, request):
    """The probe; a test marked ``@pytest.mark.parametrize('namespace', [...])`` gets it in that namespace."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    p = Probe(domain_id, getattr(request, "param", ""))
    yield p
    p.close()


def start_pair(processes, launcher, config="rov_speed.yaml", controller=True, namespace=None, controller_args=()):
    command, config_dir = launcher
    args = ["--ros-args", "--params-file", str(config_dir / config)]
    if namespace:
        args += ["-r", f"__ns:={namespace}"]
    sim = processes.start("simulator", command("simulator") + args)
    ctl = processes.start("controller", command("controller") + args + list(controller_args)) if controller else None
    return sim, ctl


def wait_for_commands(probe, processes, count=1):
    ok = probe.spin_until(lambda: len(probe.commands) >= count and probe.estimates and probe.yaws,
                          STARTUP_TIMEOUT_S)
    for name, proc, _ in processes.procs:
        assert proc.poll() is None, f"{name} exited with {proc.returncode}:\n{processes.output(name)[-3000:]}"
    assert ok, "no u_c from the controller"


def recent_speed(probe, window=1.0):
    now = time.monotonic()
    vals = [v for t, v in probe.speeds if t >= now - window]
    return sum(vals) / len(vals) if vals else math.nan


#: A pause longer than this in the probe's 10 Hz u_c stream marks an observation window the machine stalled in
#: (CI: 0.3 s without u_c or measurements on a 2-core VM; the simulator's watchdog went neutral and the
#: controller then recovered the lost speed). Such a window says nothing about the nodes, so
#: :func:`observe_unstalled` observes again, at most STALL_RETRIES more times; a node that pauses by itself
#: pauses in every window and still fails.
STALL_GAP_S = 0.25
STALL_RETRIES = 3


def longest_gap(times):
    return max((b - a for a, b in zip(times, times[1:])), default=math.inf)


def observe_unstalled(probe, seconds, arrivals=None, now=time.monotonic, pauses=None, lead_s=0.0):
    """Spin ``seconds``; again (at most STALL_RETRIES times) while the window had a u_c pause > STALL_GAP_S.

    ``arrivals()`` gives the arrival times [s, on the clock ``now``] seen so far (default: the probe's u_c,
    monotonic). ``pauses(t0)``, if given, is another pause [s] in the window from ``t0`` (e.g. the longest
    the controller went without a measurement: a stalled *simulator* leaves the u_c stream regular — the
    controller holds its command — but the plant's watchdog goes neutral). Returns (t_start, gaps): the
    last window's start and every window's longest pause; the caller asserts ``gaps[-1] <= STALL_GAP_S``
    (with the gaps in its message) before judging the window. ``lead_s`` > 0 also counts the pauses in the
    ``lead_s`` seconds before each window: the transient of a stall just before a window (the plant's
    watchdog neutral, then the lost speed recovered) lasts into it.
    """
    arrivals = arrivals or (lambda: [t for t, _ in probe.commands])
    gaps = []
    for _ in range(STALL_RETRIES + 1):
        t0 = now()
        probe.spin_for(seconds)
        since = t0 - lead_s
        gap = longest_gap([t for t in arrivals() if t >= since])
        gaps.append(max(gap, pauses(since)) if pauses is not None else gap)
        if gaps[-1] <= STALL_GAP_S:
            break
    return t0, gaps


def assert_follows(probe, setpoint):
    def close():
        return abs(recent_speed(probe) - setpoint) <= SPEED_TOL * setpoint
    assert probe.spin_until(close, FOLLOW_TIMEOUT_S), \
        f"surge speed {recent_speed(probe):.3f} m/s did not reach the set-point {setpoint} m/s"
    assert max(v for _, v in probe.speeds) <= (1.0 + 2 * SPEED_TOL) * setpoint, "overshoot"


#: Law steps the flood lasts for, at least (FLOOD_TIMEOUT_S at most) [s].
FLOOD_STEPS = 40
FLOOD_TIMEOUT_S = 60.0
#: Commands and estimates the stream tests wait for (a count of events, not a duration).
STREAM_COUNT = 25
#: Time allowed for STREAM_COUNT more commands [s]: a bound on waiting, not a judged rate.
STREAM_TIMEOUT_S = 30.0


@pytest.mark.parametrize("probe", ["/rov"], indirect=True)
def test_command_and_estimate_streams(processes, launcher, probe):
    """Both nodes in namespace /rov (as ``-r __ns:=/rov`` puts them); the probe listens on /rov/*.

    What the streams carry, not how fast: the 10 Hz period (and its state-to-command latency, quiet and
    beside two busy processes) is measured by bench/dds_loop.py.
    """
    start_pair(processes, launcher, namespace="/rov")
    wait_for_commands(probe, processes)
    first = len(probe.commands)
    assert probe.spin_until(lambda: len(probe.commands) >= first + STREAM_COUNT
                            and len(probe.estimates) >= STREAM_COUNT, STREAM_TIMEOUT_S), \
        f"{len(probe.commands) - first} commands, {len(probe.estimates)} estimates"
    for _, msg in probe.commands:
        assert msg.layout.dim[0].label == "propeller" and len(msg.data) == 1
        assert all(math.isfinite(x) for x in msg.data)
    names = {tuple(m.name) for _, m in probe.estimates}
    assert names == {("m", "d0", "T")}
    stamps_ns = [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec for _, m in probe.estimates]
    assert all(b > a for a, b in zip(stamps_ns, stamps_ns[1:])), "estimate stamps must increase"
    # the initial estimates of config/rov_speed.yaml, and finite all along
    assert list(probe.estimates[0][1].position) == pytest.approx([2.0, 0.5, 0.4], rel=0.05)
    assert all(math.isfinite(x) for _, m in probe.estimates for x in m.position)


def test_default_qos_setpoint_once_is_followed_bad_input_rejected_stale_input_neutral(processes, launcher, probe):
    _, ctl = start_pair(processes, launcher)
    wait_for_commands(probe, processes)
    probe.publish_once_default_qos("reference/speed", 1.0)
    assert_follows(probe, 1.0)
    # bad input: a NaN set-point and a NaN / wrong-sized command straight to the simulator
    probe.publish_once_default_qos("reference/speed", float("nan"))
    cmd_pub = probe.node.create_publisher(Float64MultiArray, "u_c", 10)
    probe.spin_until(lambda: cmd_pub.get_subscription_count() >= 2, 5.0)   # the simulator and the probe
    cmd_pub.publish(Float64MultiArray(data=[float("nan")]))
    cmd_pub.publish(Float64MultiArray(data=[1.0, 2.0]))
    n = len(probe.commands)
    probe.spin_for(2.0)
    assert len(probe.commands) >= n + 15, "the controller stopped publishing"
    assert all(math.isfinite(x) for _, m in probe.commands for x in m.data if m.layout.dim), "NaN command"
    assert abs(recent_speed(probe) - 1.0) <= SPEED_TOL, "bad input disturbed the loop"
    sim = processes.procs[0][1]
    assert processes.stop(sim) == 0
    out = processes.output("simulator")
    assert "u_c: non_finite ×1" in out and "u_c: wrong_size ×1" in out, out[-2000:]
    # measurements stop: after measurement_timeout_s (0.5 s) the controller commands zeros
    probe.spin_for(1.5)
    last = [m.data[0] for t, m in probe.commands if m.layout.dim and t >= time.monotonic() - 0.5]
    assert last and all(x == 0.0 for x in last), f"commands after the simulator stopped: {last}"
    assert processes.stop(ctl) == 0
    out = processes.output("controller")
    assert "reference/speed: non_finite ×1" in out, out[-2000:]
    assert "control: stale_measurements" in out and "Traceback" not in out, out[-2000:]


def test_transient_local_setpoint_published_before_controller(processes, launcher, probe):
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = probe.node.create_publisher(Float64, "reference/speed", latched)
    pub.publish(Float64(data=0.8))           # nobody listens yet: only the publisher's history keeps it
    start_pair(processes, launcher, controller=False)
    probe.spin_for(1.0)
    command, config_dir = launcher
    processes.start("controller", command("controller") + ["--ros-args", "--params-file",
                                                            str(config_dir / "rov_speed.yaml")])
    wait_for_commands(probe, processes)
    assert_follows(probe, 0.8)
    assert pub.get_subscription_count() == 2   # both of the controller's subscriptions matched it


def test_ship_heading_setpoint_turns_to_starboard(processes, launcher, probe):
    """Position mode (Theorem 2): a compass heading of 20° (ENU yaw 70°) from north makes the ship turn
    to starboard — ENU yaw decreasing from 90°, negative FLU yaw rate — and approach the set-point.
    """
    start_pair(processes, launcher, config="ship_heading.yaml")
    wait_for_commands(probe, processes)
    assert probe.commands[-1][1].layout.dim[0].label == "rudder"
    assert {tuple(m.name) for _, m in probe.estimates} == {("m", "d", "T")}
    start_yaw = probe.yaws[-1][1]
    assert start_yaw == pytest.approx(math.pi / 2, abs=1e-6)        # heading north
    target = float(compass_deg_to_yaw_enu(20.0))
    probe.publish_once_default_qos("reference/heading", target)
    # offline, the ship covers half of a 20° step in about 7.5 s
    halfway = start_yaw + 0.5 * (target - start_yaw)
    assert probe.spin_until(lambda: probe.yaws[-1][1] <= halfway, FOLLOW_TIMEOUT_S), \
        f"yaw {probe.yaws[-1][1]:.3f} rad did not pass {halfway:.3f} rad"
    assert max(y for _, y, _ in probe.yaws) <= start_yaw + 1e-3, "turned to port"
    assert min(wz for _, _, wz in probe.yaws) < -0.01, "no starboard (negative FLU z) yaw rate"
    assert min(y for _, y, _ in probe.yaws) >= target - 0.05, "overshoot"


def _console_script_names():
    import ast
    tree = ast.parse((REPO_ROOT / "setup.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "CONSOLE_SCRIPTS" for t in node.targets):
            return {spec.split("=")[0].strip() for spec in ast.literal_eval(node.value)}
    raise AssertionError("no CONSOLE_SCRIPTS in setup.py")


def _is_config(name):
    """``config/<name>.yaml`` exists (False for a string that cannot be a file name, e.g. a docstring)."""
    try:
        return (REPO_ROOT / "config" / f"{name}.yaml").is_file()
    except OSError:   # ENAMETOOLONG: Path.is_file() raises it on Python < 3.14
        return False


@pytest.mark.parametrize("path", sorted((REPO_ROOT / "launch").glob("*.launch.py")), ids=lambda p: p.name)
def test_launch_file_uses_installed_entry_points(path):
    """launch/ files do not run here (no launch_ros from PyPI): check what can be checked statically."""
    import ast
    tree = ast.parse(path.read_text(encoding="utf-8"))
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description" for n in tree.body)
    consts = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)]
    executables = [kw.value.value for n in ast.walk(tree) if isinstance(n, ast.Call)
                   for kw in n.keywords if kw.arg == "executable"]
    assert set(executables) <= _console_script_names()
    examples = {c for c in consts if _is_config(c)}
    includes = [c for c in consts if c.endswith(".launch.py")]
    assert executables or includes, "starts nothing"
    assert examples, "names no config/<example>.yaml"
    for inc in includes:
        assert (REPO_ROOT / "launch" / inc).is_file(), inc


def run_lockstep(processes, launcher, probe, tag, config="rov_speed.yaml", expected=None, extra=()):
    """One simulated-time run; returns the estimate stream as a list of (stamp_ns, values).

    ``expected``: the number of estimates the run publishes; the probe spins until it has taken them
    (at most 20 s): the simulator reports the end when the last u_c arrives, while this process may
    still be taking estimates from its queue (under load, 47 of 1501 were still queued 0.3 s later).
    """
    command, config_dir = launcher
    base = ["--ros-args", "--params-file", str(config_dir / config), "-p", "lockstep:=true", *extra]
    got = []
    deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    sub = probe.node.create_subscription(
        JointState, "estimates",
        lambda m: got.append((m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec, tuple(m.position))), deep)
    # lockstep_wait_subscribers counts observers on every output: the probe observes all three
    others = [probe.node.create_subscription(JointState, "controller_state", lambda m: None, deep),
              probe.node.create_subscription(Float64MultiArray, "u_c", lambda m: None, deep),
              probe.node.create_subscription(WrenchStamped, "wrench", lambda m: None, deep)]
    sim = processes.start(f"simulator_{tag}", command("simulator") + base)
    ctl = processes.start(f"controller_{tag}", command("controller") + base +
                          ["-p", "use_sim_time:=true", "-p", "setpoint_source:=schedule",
                           "-p", "lockstep_wait_subscribers:=1"])
    t0 = time.monotonic()
    done = probe.spin_until(lambda: "lockstep run finished" in processes.output(f"simulator_{tag}"), 60.0)
    assert done, processes.output(f"simulator_{tag}")[-2000:]
    if expected is not None:
        probe.spin_until(lambda: len(got) >= expected, 20.0)
    probe.spin_for(0.3)   # anything beyond the expected count would show up here
    wall = time.monotonic() - t0
    assert processes.stop(ctl) == 0 and processes.stop(sim) == 0
    for s in [sub, *others]:
        probe.node.destroy_subscription(s)
    return got, wall


def test_lockstep_simulated_time_is_deterministic_and_matches_offline(processes, launcher, probe):
    """Simulated time: the same settings give the same estimates, bit for bit, run after run, and the
    estimates of the offline closed loop (examples.run) for the same settings.
    """
    import numpy as np

    from marine_adaptive_control.runs import examples
    from marine_adaptive_control.runs.settings import load_yaml

    settings = load_yaml(REPO_ROOT / "config" / "rov_speed.yaml")
    steps = int(round(settings.duration_s / settings.sample_time))
    first, wall = run_lockstep(processes, launcher, probe, "a", expected=steps + 1)
    second, _ = run_lockstep(processes, launcher, probe, "b", expected=steps + 1)
    assert len(first) == steps + 1, f"{len(first)} estimates, expected {steps + 1}"
    assert [s for s, _ in first] == [k * 10 ** 8 for k in range(steps + 1)]      # t_k = k · 0.1 s
    assert first == second, "two runs of the same settings differ"
    log = examples.run(settings)
    offline = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1)
    online = np.array([v for _, v in first])
    assert online.shape == offline.shape
    assert np.array_equal(online, offline), f"max |online − offline| = {np.abs(online - offline).max():.3g}"
    out = processes.output("simulator_a")
    speedup = float(out.split("wall time (")[1].split("x real time")[0])
    print(f"lockstep: {settings.duration_s:g} s simulated, {speedup:.1f}x real time inside the loop, "
          f"{wall:.1f} s wall from start to finish")


def test_lockstep_with_a_scheduled_fault_matches_offline_and_publishes_its_onset(processes, launcher, probe):
    """A fault on faults.schedule: the lockstep run is the offline run with that fault, bit for bit, and the
    simulator publishes the onset and end on fault_events, stamped with the simulated instant they took effect.
    """
    import numpy as np
    from diagnostic_msgs.msg import DiagnosticArray

    from marine_adaptive_control.runs import examples
    from marine_adaptive_control.runs.settings import FaultSettings, load_yaml

    spec = "thrust_loss:t=20.05,duration=30,loss=0.5"
    events = []
    sub = probe.node.create_subscription(
        DiagnosticArray, "fault_events",
        lambda m: events.append((m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec, m.status[0].message)),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    settings = load_yaml(REPO_ROOT / "config" / "rov_speed.yaml").replace(faults=FaultSettings(spec))
    steps = int(round(settings.duration_s / settings.sample_time))
    got, _ = run_lockstep(processes, launcher, probe, "fault", expected=steps + 1,
                          extra=("-p", f"faults.schedule:={spec}"))
    probe.node.destroy_subscription(sub)
    log = examples.run(settings)
    offline = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1)
    assert np.array_equal(np.array([v for _, v in got]), offline)
    assert not np.array_equal(offline, np.concatenate(
        [examples.run(settings.replace(faults=FaultSettings()))[k] for k in ("theta_hat", "T_hat")], axis=1))
    assert events == [(20_100_000_000, "began: thrust_loss:t=20.05,duration=30,loss=0.5,actuator=0"),
                      (50_100_000_000, "ended: thrust_loss:t=20.05,duration=30,loss=0.5,actuator=0")]


@pytest.mark.parametrize("exe, override, reason", [
    ("controller", "gains.gamma:=[1.0,2.0,3.0]", "gains.gamma: expected 1 or 2 values, got 3"),
    ("simulator", "duration_s:=10", "duration_s: expected a float"),
])
def test_invalid_parameter_stops_the_node_with_the_reason(processes, launcher, exe, override, reason):
    command, config_dir = launcher
    proc = processes.start(exe, command(exe) + ["--ros-args", "--params-file", str(config_dir / "rov_speed.yaml"),
                                                "-p", override])
    assert proc.wait(timeout=30) == 2
    out = processes.output(exe)
    assert "invalid parameters: " + reason in out and "Traceback" not in out, out


def test_simulator_watchdog_neutralises_actuators_when_the_controller_dies(processes, launcher, probe):
    """SIGKILL the controller: within 0.5 s the simulator commands neutral (u relaxes toward 0).

    Judged only on a window in which the simulator itself ran: once in 3 fresh-clone CI runs its
    joint-state stream was not seen for longer than the watchdog's 0.3 s right after the kill (a machine
    stall, as ``observe_unstalled`` handles elsewhere). A window with a pause > STALL_GAP_S in the joint
    states in the 1 s after the last command is observed again with a restarted controller (at most
    STALL_RETRIES times).
    """
    command, config_dir = launcher
    processes.start("simulator", command("simulator") + ["--ros-args", "--params-file",
                                                        str(config_dir / "rov_speed.yaml")])
    # latched (reliable, transient-local): each (re)started controller gets it, and no dead reader of a
    # killed controller has to acknowledge it
    speed = probe.node.create_publisher(Float64, "reference/speed", QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    speed.publish(Float64(data=1.0))
    gaps = []
    for attempt in range(STALL_RETRIES):
        ctl = processes.start(f"controller_{attempt}", command("controller") + [
            "--ros-args", "--params-file", str(config_dir / "rov_speed.yaml")])
        t_start = time.monotonic()
        assert probe.spin_until(lambda t0=t_start: any(t > t0 for t, _ in probe.commands), STARTUP_TIMEOUT_S), \
            "no u_c from the controller"
        assert_follows(probe, 1.0)
        os.killpg(ctl.pid, signal.SIGKILL)
        ctl.wait()
        last_cmd = probe.commands[-1][0]
        probe.spin_for(1.5)
        gaps.append(longest_gap([last_cmd] + [t for t, _ in probe.joints if last_cmd < t <= last_cmd + 1.0]))
        if gaps[-1] <= STALL_GAP_S:
            break
    assert gaps[-1] <= STALL_GAP_S, f"the simulator's joint states paused after every kill ({gaps} s)"
    # T u̇ + u = u_c: with u_c = 0 the actuator rate is −u/T (T = 1 s); before the trip it is ≈ 0
    after = [(t, m.position[0], m.velocity[0]) for t, m in probe.joints if t > last_cmd + 0.5]
    assert after, "no joint states after the kill"
    t0, u0, du0 = after[0]
    assert u0 > 0.5 and abs(du0 + u0 / 1.0) < 0.1 * u0, (u0, du0)
    assert "actuator watchdog" in processes.output("simulator")


def test_restarted_controller_resumes_from_saved_estimates(processes, launcher, probe, tmp_path):
    command, config_dir = launcher
    state = tmp_path / "estimates.json"
    args = ["--ros-args", "--params-file", str(config_dir / "rov_speed.yaml"), "-p", f"state_file:={state}",
            "-p", "resume:=true"]
    processes.start("simulator", command("simulator") + args[:3])
    ctl = processes.start("controller", command("controller") + args)
    wait_for_commands(probe, processes)
    probe.publish_once_default_qos("reference/speed", 1.2)
    assert probe.spin_until(lambda: state.exists(), 10.0)
    probe.spin_for(8.0)
    processes.stop(ctl)
    import json
    saved_file = json.loads(state.read_text())
    saved = saved_file["estimates"]
    assert saved["m"] != 2.0                       # it learnt something
    assert saved_file["learning"]["adaptation_time_s"] > 0.0    # and how far it had got (estimates_store)
    # The old controller's last estimates may still be in this process's queue: the new controller's
    # first message is the first one stamped after the old one stopped (once, under load, the first
    # message taken after the restart was an in-flight one of the old controller).
    stopped_ns = time.time_ns()

    def new_ones():
        return [m for _, m in probe.estimates if m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec > stopped_ns]

    processes.start("controller2", command("controller") + args)
    assert probe.spin_until(lambda: new_ones(), STARTUP_TIMEOUT_S)
    msg = new_ones()[0]
    first = dict(zip(msg.name, msg.position))
    assert first == pytest.approx(saved, rel=1e-12, abs=1e-12)
    assert "resume: estimates from" in processes.output("controller2")
    assert "resume: learning state" in processes.output("controller2")


def test_stale_measurements_then_resume_without_command_jump(processes, launcher, probe):
    """Stop the simulator: zeros within one period; restart it: the command ramps at the rate limit."""
    command, config_dir = launcher
    sim, _ = start_pair(processes, launcher, config="ship_heading.yaml")
    wait_for_commands(probe, processes)
    probe.publish_once_default_qos("reference/heading", compass_deg_to_yaw_enu(20.0))
    probe.spin_for(6.0)
    assert max(abs(m.data[0]) for _, m in probe.commands[-20:]) > 0.01
    processes.stop(sim)
    probe.spin_for(1.5)
    assert all(m.data[0] == 0.0 for _, m in probe.commands[-5:]), "not neutral while stale"
    n = len(probe.commands)
    processes.start("simulator2", command("simulator") + ["--ros-args", "--params-file",
                                                          str(config_dir / "ship_heading.yaml")])
    assert probe.spin_until(lambda: any(m.data[0] != 0.0 for _, m in probe.commands[n:]), STARTUP_TIMEOUT_S)
    probe.spin_for(3.0)
    rate_step = 0.0872665 * 0.1                  # limits.rate_max of ship_heading.yaml times h
    values = [m.data[0] for _, m in probe.commands[n - 1:]]
    first = next(i for i, u in enumerate(values) if u != 0.0)
    values = values[first - 1:]                  # from the last neutral command on
    steps = [abs(b - a) for a, b in zip(values, values[1:])]
    # No jump on resume: the first command after the stale spell is within one rate-limited step of the
    # neutral one (the supervisor ramps while the law asks for more; core/supervisor's unit tests check
    # the ramp itself). Only the first step is bounded by rate_max * h: the reference model restarts
    # from the measured state, and after that the law's own actuator-rate protection (relative to the
    # measured rudder, |u_c - u| <= rate_max * T_hat) is in charge; under load one of its steps was
    # 1.017 * rate_step, which the former whole-window assertion wrongly counted as a ramp step.
    assert steps[0] <= rate_step + 1e-12, values[:5]
    assert all(math.isfinite(u) and abs(u) <= 0.6108652 for u in values)   # finite, within limits.u_max


def test_flood_of_malformed_messages_never_reaches_the_law(processes, launcher, probe):
    """Garbage at ~200 Hz on every topic the controller subscribes to, over DDS, for at least 5 s and until
    FLOOD_STEPS law steps were taken during it: each of them on the simulator's state (finite, near the
    set-point; the garbage carries NaN, ±inf and 1e9), the commands finite, the speed held. Judged on the
    law steps (``controller_state``), not on the command period under the flood (that is a benchmark's:
    bench/dds_loop.py measures the period). The probe is then a second publisher on the state topics, which the
    shipped default answers with neutral (see test_hardening_e2e.py); this test is about the malformed messages, so
    it runs the permissive mode.
    """
    from geometry_msgs.msg import AccelStamped

    steps = []
    probe.node.create_subscription(JointState, "controller_state", lambda m: steps.append(
        (time.monotonic(), dict(zip(m.name, m.position)))), 100)
    start_pair(processes, launcher, controller_args=("-p", "multiple_publishers:=warn"))
    wait_for_commands(probe, processes)
    probe.publish_once_default_qos("reference/speed", 1.0)
    assert_follows(probe, 1.0)
    node = probe.node
    pubs = {
        "odom": node.create_publisher(Odometry, "odom", 10),
        "accel": node.create_publisher(AccelStamped, "accel", 10),
        "joint_states": node.create_publisher(JointState, "joint_states", 10),
        "reference/speed": node.create_publisher(Float64, "reference/speed", 10),
        "reference/heading": node.create_publisher(Float64, "reference/heading", 10),
    }
    probe.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 5.0)
    nan, inf = float("nan"), float("inf")
    bad_odom = Odometry()
    bad_odom.twist.twist.linear.x = nan
    huge_odom = Odometry()
    huge_odom.pose.pose.orientation.w = 1.0
    huge_odom.twist.twist.linear.x = 1e9
    skew_odom = Odometry()
    skew_odom.pose.pose.orientation.w = 0.3          # not a unit quaternion
    bad_accel = AccelStamped()
    bad_accel.accel.linear.x = inf
    bad_joints = [JointState(name=["propeller"], position=[nan]), JointState(name=["propeller"], position=[]),
                  JointState(name=["x"], position=[1.0])]
    garbage = [(pubs["odom"], bad_odom), (pubs["odom"], huge_odom), (pubs["odom"], skew_odom),
               (pubs["accel"], bad_accel)] + [(pubs["joint_states"], j) for j in bad_joints] + \
              [(pubs["reference/speed"], Float64(data=nan)), (pubs["reference/heading"], Float64(data=inf))]
    t_flood = time.monotonic()
    end = t_flood + 5.0

    def flooding():
        return time.monotonic() < end or (sum(1 for t, _ in steps if t >= t_flood) < FLOOD_STEPS
                                          and time.monotonic() < t_flood + FLOOD_TIMEOUT_S)

    i = 0
    while flooding():
        pub, msg = garbage[i % len(garbage)]
        pub.publish(msg)
        i += 1
        probe.executor.spin_once(timeout_sec=0.0005)
    flood_end = time.monotonic()
    probe.spin_for(1.5)      # the probe hears its own garbage on odom too: judge the speed after the flood
    assert i > 500, f"only {i} malformed messages sent"
    during = [values for t, values in steps if t_flood <= t <= flood_end]
    assert len(during) >= FLOOD_STEPS, f"{len(during)} law steps in {flood_end - t_flood:.1f} s of flood"
    for values in during:   # each step on the simulator's state: finite, the surge speed near the set-point
        assert all(math.isfinite(x) for x in values.values()), values
        v = values["x_d/surge"] + values["error/surge"]
        assert abs(v - 1.0) < 1.0, f"a law step used a surge speed of {v:g} m/s"
    assert all(math.isfinite(x) for _, m in probe.commands for x in m.data)
    assert abs(recent_speed(probe) - 1.0) <= SPEED_TOL, "the flood disturbed the loop"
    ctl = processes.procs[1][1]
    assert processes.stop(ctl) == 0
    out = processes.output("controller")
    for reason in ("odom: non_finite", "odom: out_of_range", "odom: bad_quaternion", "accel: non_finite",
                   "joint_states: non_finite", "joint_states: wrong_size", "joint_states: missing_joint",
                   "reference/speed: non_finite"):
        assert reason in out, (reason, out[-1500:])
