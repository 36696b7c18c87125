"""Controller-supervision findings (docs/notes/controller-supervision.md) against the running nodes over real DDS
(simulator and controller as processes).

Each test reproduces one finding of an adversarial review as the user did it (ROV example, config/rov_speed.yaml)
and checks the documented behaviour that replaced it. Fixtures and helpers come from
test_nodes_e2e.py (own ROS_DOMAIN_ID per test, every process stopped at teardown).
"""

import math
import signal
import sys
import time

import pytest

rclpy = pytest.importorskip("rclpy")
import test_nodes_e2e as e2e  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rcl_interfaces.msg import Log  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from test_nodes_e2e import assert_follows, start_pair, wait_for_commands  # noqa: E402

pytestmark = pytest.mark.dds

# the end-to-end fixtures (a test's own domain, its processes, the probe), shared with test_nodes_e2e
launcher, domain_id, processes, probe = e2e.launcher, e2e.domain_id, e2e.processes, e2e.probe

#: A second process publishing odom, accel and joint_states next to the simulator (docs/notes/controller-supervision.md,
#: "A second state source"): argv = rate [Hz], "stamped" (current stamps) or "zero" (all-zero stamps), and
#: optionally "sim_frames" (the simulator's own frame ids; else empty ones). Surge 3 m/s, actuator 0.
SECOND_SOURCE = r"""
import signal, sys, time
import rclpy
from rclpy.signals import SignalHandlerOptions
from builtin_interfaces.msg import Time
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
rate, stamped = float(sys.argv[1]), sys.argv[2] == 'stamped'
world, body = ('odom', 'base_link') if sys.argv[3:] == ['sim_frames'] else ('', '')
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
stop = []
signal.signal(signal.SIGINT, lambda *_: stop.append(True))   # SIGINT ends the loop, then a clean leave
node = rclpy.create_node('second_source')
pubs = [node.create_publisher(t, n, 10) for t, n in ((Odometry, 'odom'), (AccelStamped, 'accel'),
                                                      (JointState, 'joint_states'))]
next_t = time.monotonic()
try:
    while rclpy.ok() and not stop:
        stamp = node.get_clock().now().to_msg() if stamped else Time()
        o = Odometry()
        o.header.stamp = stamp
        o.header.frame_id, o.child_frame_id = world, body
        o.pose.pose.orientation.w = 1.0
        o.twist.twist.linear.x = 3.0
        a = AccelStamped()
        a.header.stamp = stamp
        a.header.frame_id = body
        j = JointState(name=['propeller'], position=[0.0])
        j.header.stamp = stamp
        j.header.frame_id = body
        for p, m in zip(pubs, (o, a, j)):
            p.publish(m)
        next_t += 1.0 / rate
        time.sleep(max(0.0, next_t - time.monotonic()))
finally:
    node.destroy_node()
    rclpy.try_shutdown()
"""


#: Half the ROV's actuator limit (10): every observed window, stalled or not, stays below it (the bug: ±10).
HALF_LIMIT = 5.0


def measurement_pauses(probe):
    """Subscribe to ``controller_state`` (published on every law step, not while the controller holds,
    with the age of the odom it used); returns ``pause(t0)``: the longest the controller went without
    stepping on fresh measurements in the window from t0 (for ``observe_unstalled``'s ``pauses``).
    """
    states = []
    probe.node.create_subscription(JointState, "controller_state", lambda m: states.append(
        (time.monotonic(), m.position[list(m.name).index("state_age_s")])), 100)

    def pause(t0):
        window = [(t, age) for t, age in states if t >= t0]
        return max(e2e.longest_gap([t for t, _ in window]), max((a for _, a in window), default=math.inf))

    return pause


def set_speed(probe, value):
    """Publish a surge set-point on a latched (reliable, transient-local) publisher kept for the test, so a
    loaded machine cannot lose it (a ``ros2 topic pub --once`` publisher may go before delivery).
    """
    pub = getattr(probe, "speed_pub", None)
    if pub is None:
        pub = probe.speed_pub = probe.node.create_publisher(Float64, "reference/speed", QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    pub.publish(Float64(data=float(value)))
    probe.spin_for(0.1)


def commands_since(probe, t0):
    return [m.data[0] for t, m in probe.commands if t >= t0]


#: The second source's surge speed [m/s] (SECOND_SOURCE): three times the set-point the test holds.
ATTACK_SURGE = 3.0
#: Law steps judged while each second source publishes (and its messages are being rejected).
STEPS_UNDER_ATTACK = 40
#: Time allowed for those steps and rejections [s]: a bound on waiting for events, not a judged duration.
ATTACK_TIMEOUT_S = 60.0
#: Time the second source is given to exit on SIGINT before it is killed [s].
STOP_ATTACKER_S = 20.0
#: Time allowed for the graph to lose the second source [s]: a killed process leaves its DDS participant
#: until the participant's lease runs out (20 s by default in Fast DDS).
GRAPH_TIMEOUT_S = 40.0


def law_steps(probe):
    """Subscribe to ``controller_state`` (one message per law step); returns the list it fills with
    (arrival time, surge speed the step used), the speed read back as x_d + error (ṽ = v − v_d).
    """
    steps = []

    def on_state(m):
        values = dict(zip(m.name, m.position))
        (x_d,) = (v for k, v in values.items() if k.startswith("x_d/"))
        (error,) = (v for k, v in values.items() if k.startswith("error/"))
        steps.append((time.monotonic(), x_d + error))

    probe.node.create_subscription(JointState, "controller_state", on_state, 100)
    return steps


def source_rejections(probe):
    """Subscribe to ``/diagnostics``; returns (arrays, count): the arrays received, and ``count(key)``, the
    controller's own count of measurements rejected as ``key`` (e.g. ``odom: wrong_frame``) in the newest
    one, with the arrival time of that array (0, 0.0 before any).
    """
    arrays = []
    probe.node.create_subscription(DiagnosticArray, "/diagnostics",
                                   lambda m: arrays.append((time.monotonic(), m)), 10)

    def count(key):
        for t, array in reversed(arrays):
            for status in array.status:
                if status.name.endswith("measurement sources"):
                    values = {kv.key: kv.value for kv in status.values}
                    return int(values.get(f"rejected {key}", 0)), t
        return 0, 0.0

    return arrays, count


def steps_under_attack(probe, steps, rejected, reason, before):
    """The surge speeds of the STEPS_UNDER_ATTACK law steps from the first report of ``reason``
    rejections above ``before``, once a later report shows more of them (so the second source's messages
    arrived all along those steps). Waits for events, at most ATTACK_TIMEOUT_S each.
    """
    assert probe.spin_until(lambda: rejected(reason)[0] > before, ATTACK_TIMEOUT_S), f"no {reason} rejection reported"
    first, t_first = rejected(reason)

    def done():
        times = [t for t, _ in steps if t >= t_first]
        count, t_count = rejected(reason)
        return len(times) >= STEPS_UNDER_ATTACK and t_count > times[STEPS_UNDER_ATTACK - 1] and count > first

    assert probe.spin_until(done, ATTACK_TIMEOUT_S), \
        f"{len([t for t, _ in steps if t >= t_first])} law steps, {rejected(reason)[0] - first} more " \
        f"{reason} rejections"
    return [v for t, v in steps if t >= t_first][:STEPS_UNDER_ATTACK]


def test_second_state_source_is_rejected_counted_and_reported(processes, launcher, probe):
    """A second process publishes odom, accel and joint_states next to the simulator, surge 3 m/s: at
    200 Hz with current stamps and empty frame ids, then at 50 Hz with all-zero stamps. Before: u_c swung
    −10…+10, nothing logged. Now: its messages are rejected (by frame id / as unstamped) and counted while
    the law goes on stepping on the simulator's alone; logged, the second publisher on /diagnostics at ERROR. Under
    the permissive ``multiple_publishers: warn``: the shipped default answers a second publisher with neutral
    (test_second_state_source_with_the_simulators_frame_ids_gets_neutral_under_the_defaults).

    Judged by what the machine's load cannot change: the controller's own rejection counters, and the
    state each law step used (``controller_state``), never the attacker's 3 m/s. Not by a band of u_c
    over a wall-clock window: under load (CI, a second participant's start-up) the simulator paused
    0.3 s, its actuator watchdog went neutral, and u_c then rightly recovered the lost speed, up to 1.74
    against an undisturbed band of 1.03 … 1.04, though no attacker message had reached the law.
    """
    diags, rejected = source_rejections(probe)
    steps = law_steps(probe)
    _, ctl = start_pair(processes, launcher, controller_args=("-p", "multiple_publishers:=warn"))
    wait_for_commands(probe, processes)
    set_speed(probe, 1.0)
    assert_follows(probe, 1.0)
    for tag, rate, stamps, reason in (("fast", "200", "stamped", "odom: wrong_frame"),
                                      ("unstamped", "50", "zero", "odom: unstamped")):
        before, _ = rejected(reason)
        attacker = processes.start(f"second_source_{tag}", [sys.executable, "-c", SECOND_SOURCE, rate, stamps])
        assert probe.spin_until(lambda: probe.node.count_publishers("odom") >= 2, 20.0), "no second source"
        t_attack = time.monotonic()
        window = steps_under_attack(probe, steps, rejected, reason, before)
        # every step on the simulator's state (near the 1 m/s set-point), none on the attacker's 3 m/s
        assert all(abs(v - 1.0) < abs(v - ATTACK_SURGE) for v in window), \
            f"{tag}: a law step used the second source's state: surge {max(window):.3f} m/s"
        assert all(abs(u) < HALF_LIMIT for u in commands_since(probe, t_attack)), \
            f"{tag}: u_c reached half the actuator limit (the bug: −10 … +10)"
        # the second source is the test's tool, not what is judged: its exit code says nothing about the nodes
        # (under load it once outlived the 5 s SIGINT grace: -9), the rejection counts above show it ran
        processes.stop(attacker, timeout=STOP_ATTACKER_S)
        assert probe.spin_until(lambda: probe.node.count_publishers("odom") == 1, GRAPH_TIMEOUT_S), \
            f"{tag}: the second source is still on odom"
    errors = [s for _, a in diags for s in a.status
              if s.name.endswith("measurement sources") and s.level == b"\x02"]
    assert errors, "no ERROR diagnostic about the second publisher"
    assert "more than one publisher on odom, accel, joint_states" in errors[-1].message
    values = {kv.key: kv.value for kv in errors[-1].values}
    assert values["odom publishers"] == "2"
    assert processes.stop(ctl) == 0
    out = processes.output("controller")
    for reason in ("odom: wrong_frame", "accel: wrong_frame", "joint_states: wrong_frame", "odom: unstamped",
                   "accel: unstamped", "joint_states: unstamped", "odom: extra_publishers"):
        assert reason in out, (reason, out[-2000:])
    assert "/second_source" in out and "Traceback" not in out


def test_second_state_source_with_the_simulators_frame_ids_gets_neutral_under_the_defaults(processes, launcher,
                                                                                        probe):
    """A second source indistinguishable per message (the simulator's frame ids, current stamps, 200 Hz,
    surge 3 m/s) under the shipped defaults. Before: it steered u_c over −10…+10 (only a warning). Now:
    the controller commands neutral while it runs and says why; judged by the controller's own counters
    and log, and by the commands after its first detection.
    """
    rosout = []
    probe.node.create_subscription(Log, "/rosout", lambda m: rosout.append((time.monotonic(), m)),
                                   QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    _, ctl = start_pair(processes, launcher)
    wait_for_commands(probe, processes)
    set_speed(probe, 1.0)
    assert_follows(probe, 1.0)
    attacker = processes.start("second_source_sim_frames", [sys.executable, "-c", SECOND_SOURCE, "200", "stamped",
                                                            "sim_frames"])

    def detected():
        return next((t for t, m in rosout if m.name == "controller" and "more than one source" in m.msg), None)

    assert probe.spin_until(lambda: detected() is not None, 20.0), "the controller never said why"
    t_detect = detected()
    probe.spin_for(3.0)
    during = commands_since(probe, t_detect + 0.2)     # what was in flight when it logged has arrived
    t_stop = time.monotonic()
    assert processes.stop(attacker) == 0
    assert len(during) >= 10 and all(u == 0.0 for u in during), \
        f"the second source steered u_c: {min(during):.3f} … {max(during):.3f}"
    assert probe.spin_until(lambda: any(t > t_stop and m.name == "controller" and "one source of the state again"
                                        in m.msg for t, m in rosout), 20.0), "the command never came back"
    probe.spin_for(1.0)
    assert any(u != 0.0 for u in commands_since(probe, time.monotonic() - 0.5))
    assert processes.stop(ctl) == 0
    out = processes.output("controller")
    assert "control: contested" in out and "odom: second_writer" in out and "Traceback" not in out, out[-2000:]


def set_parameter(probe, name, value, node="/controller"):
    """``ros2 param set NODE NAME VALUE``: returns (successful, reason)."""
    client = probe.node.create_client(SetParameters, f"{node}/set_parameters")
    assert probe.spin_until(client.service_is_ready, 10.0), f"{node}/set_parameters not available"
    future = client.call_async(SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))
    assert probe.spin_until(future.done, 10.0), "no answer"
    probe.node.destroy_client(client)
    result = future.result().results[0]
    return result.successful, result.reason


def test_clock_switch_is_refused_and_commands_go_on(processes, launcher, probe):
    """``ros2 param set /controller use_sim_time true`` on a wall-clock run without /clock.
    Before: accepted, then no u_c at all. Now: refused with the reason; 10 Hz commands go on. Also
    parameters that cannot change while running are read-only.
    """
    start_pair(processes, launcher)
    wait_for_commands(probe, processes)
    ok, reason = set_parameter(probe, "use_sim_time", True)
    assert not ok and "use_sim_time is fixed at start" in reason, reason
    ok, reason = set_parameter(probe, "use_sim_time", True, node="/simulator")
    assert not ok and "use_sim_time is fixed at start" in reason, reason
    for name, value in (("sample_rate_hz", 20.0), ("measurement_timeout_s", 5.0), ("odom_frame_id", "map"),
                        ("multiple_publishers", "neutral")):
        ok, reason = set_parameter(probe, name, value)
        assert not ok and "read-only" in reason, (name, reason)
    t0 = time.monotonic()
    probe.spin_for(2.0)
    after = commands_since(probe, t0)
    assert len(after) >= 15 and all(math.isfinite(u) for u in after)


def test_setpoint_flood_logging_is_rate_limited(processes, launcher, probe):
    """Set-points at ~1 kHz, every one a change. Before: one INFO line each (2852 in 10 s on
    /rosout). Now: at most one set-point line per second.
    """
    lines = []
    probe.node.create_subscription(Log, "/rosout", lambda m: lines.append((time.monotonic(), m)),
                                   QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    start_pair(processes, launcher)
    wait_for_commands(probe, processes)
    pub = probe.node.create_publisher(Float64, "reference/speed", 10)
    assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 10.0)
    probe.spin_for(1.0)
    t0 = time.monotonic()
    sent, duration, least = 0, 8.0, 2000
    while time.monotonic() < t0 + duration or sent < least:   # both: a load that slows the sender lengthens it
        pub.publish(Float64(data=0.8 + 0.2 * (sent % 2)))
        sent += 1
        probe.executor.spin_once(timeout_sec=0.0)
        time.sleep(0.0008)
    t1 = time.monotonic()
    probe.spin_for(1.0)
    duration = t1 - t0
    ours = [m for t, m in lines if t0 <= t <= t1 + 1.0 and m.name == "controller"]
    setpoint_lines = [m for m in ours if "set-point" in m.msg]
    assert 1 <= len(setpoint_lines) <= duration + 3, \
        f"{len(setpoint_lines)} set-point lines for {sent} changes in {duration:.1f} s"
    assert len(ours) <= 2 * duration + 5, [m.msg for m in ours]


def test_state_file_directory_is_refused_without_a_stray_tmp(processes, launcher, tmp_path):
    """``state_file:=<a directory>``. Before: a stray ``<dir>.tmp`` every second. Now: the node
    stops at start with the reason (exit code 2), and nothing is written.
    """
    command, config_dir = launcher
    target = tmp_path / "state_dir"
    target.mkdir()
    before = set(tmp_path.iterdir())
    proc = processes.start("controller", command("controller") + [
        "--ros-args", "--params-file", str(config_dir / "rov_speed.yaml"), "-p", f"state_file:={target}"])
    assert proc.wait(timeout=30) == 2
    out = processes.output("controller")
    assert f"invalid parameters: state_file: '{target}' is a directory" in out and "Traceback" not in out, out
    assert set(tmp_path.iterdir()) - {tmp_path / "controller.log"} == before
    assert list(target.iterdir()) == []


def test_after_the_simulator_dies_the_command_is_held_not_extrapolated(processes, launcher, probe):
    """SIGKILL the simulator during a transient. Before: the law ran on the last data for the
    whole timeout, extrapolating u_c (2.39 → 2.91). Now: once the newest measurement is older than
    measurement_hold_s (0.25 s) the last command is held unchanged; after measurement_timeout_s
    (1 s here, to give the hold a wide window) the command is neutral.

    The hold is seen only if the controller's 10 Hz timer runs in the second after the kill. Twice in
    about 40 local runs it did not (one command, then a first tick that already found the data older
    than the timeout: straight to neutral, correctly, with no hold to judge). Such a window — a pause
    > STALL_GAP_S in the u_c stream in the 1.2 s after the kill — is observed again with a restarted
    simulator (at most STALL_RETRIES times), as ``observe_unstalled`` does for the other windows.

    The learning status on /diagnostics says the same: θ̂ adapting while the law steps on the transient, then
    ``stale_input`` (the law not stepped).
    """
    diags, _ = source_rejections(probe)
    command, config_dir = launcher
    args = ["--ros-args", "--params-file", str(config_dir / "rov_speed.yaml")]
    ctl = None
    gaps = []
    for attempt in range(e2e.STALL_RETRIES):
        sim = processes.start(f"simulator_{attempt}", command("simulator") + args)
        if ctl is None:
            ctl = processes.start("controller", command("controller") + args + ["-p", "measurement_timeout_s:=1.0"])
        if attempt == 0:
            wait_for_commands(probe, processes)
        else:    # the controller went neutral; with fresh data (and the latched 2 m/s) its law steps again
            t_start = time.monotonic()
            assert probe.spin_until(lambda t0=t_start: any(t > t0 and m.data[0] != 0.0 for t, m in probe.commands),
                                    e2e.STARTUP_TIMEOUT_S), "no law step on the restarted simulator's data"
        set_speed(probe, 1.0)
        assert_follows(probe, 1.0)
        set_speed(probe, 2.0)
        probe.spin_for(1.0)                                   # the reference model is moving: u_c changes
        before = [m.data[0] for t, m in probe.commands if t >= time.monotonic() - 1.0]
        assert max(before) - min(before) > 0.05, "no transient when the simulator died"
        t_kill = time.monotonic()
        processes.stop(sim, sig=signal.SIGKILL)
        probe.spin_for(2.5)
        arrivals = [t_kill] + [t for t, _ in probe.commands if t_kill < t <= t_kill + 1.2]
        gaps.append(e2e.longest_gap(arrivals))
        if gaps[-1] <= e2e.STALL_GAP_S:
            break
    assert gaps[-1] <= e2e.STALL_GAP_S, f"the u_c stream paused after every kill (longest pauses {gaps} s)"
    # judged on the command sequence alone (robust to when each process saw the last measurement):
    # [law steps …] then a plateau of one held non-zero value, then zeros
    after = [m.data[0] for t, m in probe.commands if t > t_kill]
    assert 0.0 in after, after
    z = after.index(0.0)
    assert all(u == 0.0 for u in after[z:]), f"commands after going neutral: {after[z:]}"
    plateau = [u for u in after[:z] if u == after[z - 1]]
    assert after[z - len(plateau):z] == plateau, f"the held value is not one run: {after[:z]}"
    # the hold lasts from measurement_hold_s (0.25 s) to measurement_timeout_s (1 s): ~7 samples
    assert len(plateau) >= 5 and plateau[0] != 0.0, f"not held: {after[:z]}"
    assert z - len(plateau) <= 6, f"{z - len(plateau)} law steps after the simulator died: {after[:z]}"
    assert processes.stop(ctl) == 0
    out = processes.output("controller")
    assert "control: hold" in out and "control: stale_measurements" in out and "Traceback" not in out
    learning = [(t, {kv.key: kv.value for kv in st.values}) for t, a in diags for st in a.status
                if st.name.endswith(": learning θ̂")]
    assert any(t < t_kill and float(v["fraction adapting"]) > 0.0 for t, v in learning), learning[-5:]
    assert any(t > t_kill + 1.2 and v["status"] == "stale_input" for t, v in learning), learning[-5:]


def test_destabilising_live_gains_are_refused_with_the_reason(processes, launcher, probe):
    """``ros2 param set /controller gains.k_u "[20.0]"`` (15, 50) and ``gains.gamma`` 1e6.
    Before: "Set parameter successful" and u_c cycling over −10…+10. Now: refused with the bound's
    reason; a gain within the bound is applied; u_c stays in its band.
    """
    measurement_pause = measurement_pauses(probe)
    _, ctl = start_pair(processes, launcher)
    wait_for_commands(probe, processes)
    set_speed(probe, 1.0)
    assert_follows(probe, 1.0)
    t0, _ = e2e.observe_unstalled(probe, 2.0, pauses=measurement_pause)    # the band of an undisturbed window
    normal = commands_since(probe, t0)
    lo, hi = min(normal), max(normal)
    for name, value, what in (("gains.k_u", [20.0], "K_u"), ("gains.k_u", [15.0], "K_u"),
                              ("gains.k_u", [50.0], "K_u"), ("gains.gamma", [1e6], "Gamma")):
        ok, reason = set_parameter(probe, name, value)
        assert not ok, f"{name} = {value} accepted"
        assert reason.startswith("refused by the sampled loop's stability bound: " + what), reason
    ok, reason = set_parameter(probe, "gains.k_u", [4.0])           # within the bound (K_u < 4.36)
    assert ok, reason
    t1, gaps = e2e.observe_unstalled(probe, 4.0, pauses=measurement_pause)   # a stalled window: observed again
    assert gaps[-1] <= e2e.STALL_GAP_S, f"the u_c stream paused in every window ({gaps} s)"
    after = commands_since(probe, t1)
    settled = commands_since(probe, t1 + 1.0)                       # after the gain step's own transient
    assert len(after) >= 30 and all(lo - 0.3 <= u <= hi + 0.3 for u in after), (lo, hi, min(after), max(after))
    assert all(lo - 0.1 <= u <= hi + 0.1 for u in settled), (lo, hi, min(settled), max(settled))
    assert processes.stop(ctl) == 0
    assert "applied gains.k_u" in processes.output("controller")
