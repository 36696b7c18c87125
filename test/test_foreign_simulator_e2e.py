"""End to end over DDS with a simulator that is not the package's: the controller's simulator contract
(docs/guides/simulator-contract.md) held by an outside simulator of an outside vessel.

``foreign_ship_sim.py`` (beside this file; no code of ``marine_sim`` or of the package) integrates a
frigate-class Nomoto ship — m = 150, d = 5.56 (K = 0.18 1/s, T₁ = 27 s), a rudder servo of 1 s, ±30°,
10°/s — none of the shipped examples, and publishes only ``odom`` (REP-103 ENU/FLU, frames ``odom`` /
``base_link``) and ``joint_states``: no ``accel``, no ``imu``. The controller is started from the install
space as ``ros2 run`` starts it, with a params file made from the shipped ``config/ship_heading.yaml``
by changing only what a user commissioning this ship states: the rough model (m̂ = 300, d̂ = 11.1,
T̂ = 3 s: × 2, × 2, × 3 the truth), the rudder's limits, a projection box around the rough model (÷ 10 …
× 10), and a loop and reference model at the vessel's time scale (below). A 10° heading step comes on
``reference/heading``. Once in wall-clock time, once in lockstep with the outside simulator's ``/clock``.

Loop and reference from the physics (not tuned on this test): K_η = 0.2 m̂ (s decays at K_η/m: 0.4 1/s
with the true m, 0.2 1/s with m̂), λ = 0.2 1/s, the reference model ω = 0.2 rad/s, ζ = 1, |ψ̇_d| ≤ 0.05
rad/s (the rudder then needs at most ~60 % of its ±30° with the rough m̂: offline 0.33 rad). The error
bound: the reference leaves (1 + ωt)e^{−ωt} of the step, 0.1 % at 45 s; the loop's slowest mode (λ) has
decayed by e^{−6} by then from at most the whole step 15 s after it; so from 40 s after the step on the
heading error must be below 10 % of the step — a margin of > 10 for the rough feed-forward (offline,
with these settings on the package's plant: 2.5 % at 40 s, 0.2 % at 60 s).

Cost: the wall-clock run takes ~45 s of wall time (the heading's own time scale), the lockstep run of
60 s simulated a few seconds; each with start-up.
"""

import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray  # noqa: E402
from test_nodes_e2e import domain_id, launcher, processes  # noqa: E402, F401  (fixtures)

from marine_adaptive_control.vehicles.frames import quaternion_to_yaw  # noqa: E402

pytestmark = pytest.mark.dds

SIM = Path(__file__).resolve().parent / "foreign_ship_sim.py"
#: The rudder: ±30° and 10°/s [rad, rad/s].
DELTA_MAX, RATE_MAX = 0.5236, 0.1745
#: The heading step [rad] (10°) and the largest error allowed from SETTLED_AFTER_S after it (module docstring).
STEP = math.radians(10.0)
ERROR_BOUND = 0.1 * STEP
SETTLED_AFTER_S = 40.0
#: Wall-clock run: time observed after the step [s]; lockstep run: simulated length [s].
WALL_RUN_S = 45.0
LOCKSTEP_RUN_S = 60.0
SAMPLE_RATE_HZ = 10.0
STARTUP_TIMEOUT_S = 30.0
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
DEEP = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)


def frigate_params(config_dir, path):
    """config/ship_heading.yaml with what a user states for this ship (module docstring), written to ``path``."""
    cfg = yaml.safe_load((config_dir / "ship_heading.yaml").read_text())
    p = cfg["/**"]["ros__parameters"]
    del p["true_values"]                                   # the controller does not know the ship
    m_rough, d_rough, t_rough = 300.0, 11.1, 3.0
    p["initial_estimates"] = {"m": m_rough, "d": d_rough, "T": t_rough}
    p["limits"] = {"u_min": [-DELTA_MAX], "u_max": [DELTA_MAX], "rate_max": [RATE_MAX]}
    p["adaptation"].update({"theta_min": [m_rough / 10, d_rough / 10], "theta_max": [m_rough * 10, d_rough * 10],
                            "T_min": [t_rough / 10], "T_max": [t_rough * 10]})
    p["gains"].update({"k": [0.2 * m_rough], "lam": 0.2})
    p["reference"].update({"omega": 0.2, "zeta": 1.0, "rate_limit": [0.05]})
    p["sample_rate_hz"] = SAMPLE_RATE_HZ
    path.write_text(yaml.safe_dump(cfg, allow_unicode=True))
    return path


def wrap(angle):
    return (angle + math.pi) % (2 * math.pi) - math.pi


class Probe:
    """The test's node: the heading set-point (latched), and every output of the controller."""

    def __init__(self, domain):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain, args=[])
        self.node = rclpy.create_node("foreign_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.commands, self.estimates, self.headings, self.diagnostics = [], [], [], []
        sub = self.node.create_subscription
        sub(Float64MultiArray, "u_c", lambda m: self.commands.append((time.monotonic(), list(m.data))), DEEP)
        sub(JointState, "estimates", lambda m: self.estimates.append(
            (m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec, list(m.name), list(m.position))), DEEP)
        sub(JointState, "controller_state", lambda m: None, DEEP)
        sub(WrenchStamped, "wrench", lambda m: None, DEEP)
        sub(JointState, "joint_states", lambda m: None, DEEP)
        sub(Odometry, "odom", self._on_odom, DEEP)
        sub(DiagnosticArray, "/diagnostics", lambda m: self.diagnostics.extend(m.status), 50)
        self.heading = self.node.create_publisher(Float64, "reference/heading", LATCHED)

    def _on_odom(self, m):
        q = m.pose.pose.orientation
        self.headings.append((time.monotonic(), m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec,
                              quaternion_to_yaw((q.x, q.y, q.z, q.w))))

    def spin_until(self, condition, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end and not condition():
            self.executor.spin_once(timeout_sec=0.02)
        return condition()

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def controller_statuses(probe):
    """The controller's /diagnostics statuses: (name, level, message, {key: value})."""
    out = []
    for s in probe.diagnostics:
        if "controller" in s.name:
            level = s.level if isinstance(s.level, int) else ord(s.level)
            out.append((s.name, level, s.message, {kv.key: kv.value for kv in s.values}))
    return out


def check_outputs(probe, setpoint):
    """What both runs assert: commands finite within the rudder's limits, estimates finite and named, the
    heading settled on the set-point, and /diagnostics without an error or a missing topic.
    """
    commands = np.array([c for _, c in probe.commands])
    assert commands.shape[1] == 1 and np.all(np.isfinite(commands)), commands[:5]
    assert np.all(np.abs(commands) <= DELTA_MAX + 1e-12), f"max |u_c| = {np.abs(commands).max()}"
    names = {tuple(n) for _, n, _ in probe.estimates}
    assert names == {("m", "d", "T")}, names
    values = np.array([v for _, _, v in probe.estimates])
    assert np.all(np.isfinite(values)) and np.all(values > 0), values[-1]
    statuses = controller_statuses(probe)
    assert statuses, "no /diagnostics from the controller"
    errors = [s for s in statuses if s[1] >= 2]
    assert not errors, errors
    sources = [s for s in statuses if s[0].endswith("measurement sources")]
    assert sources and sources[-1][1] == 0, sources[-1:]             # OK: no rejections, one source per topic
    assert not any(k.startswith(("accel", "imu")) for k in sources[-1][3]), sources[-1]   # never asked for
    loop = [s for s in statuses if s[0].endswith("control loop")]
    assert loop and loop[-1][2] == "fresh", loop[-1:]
    return values


def heading_errors(probe, since_ns, clock):
    """(time after the step [s], heading error [rad]) of the odom messages after ``since_ns`` (``clock``: the
    index of the time base in a heading sample: 0 wall clock (monotonic, s), 1 the message stamp (ns)).
    """
    goal = math.pi / 2 - STEP         # ENU yaw of compass 10° from north
    out = []
    for sample in probe.headings:
        t = sample[clock] * (1e-9 if clock == 1 else 1.0)
        if t >= since_ns:
            out.append((t - since_ns, wrap(goal - sample[2])))
    return np.array(out)


def check_settled(err):
    assert len(err) > 10
    assert abs(err[0, 1]) > 0.8 * STEP, err[:3]                          # the step was taken from rest
    late = err[err[:, 0] >= SETTLED_AFTER_S]
    assert len(late) > 5, err[-3:]
    assert np.max(np.abs(late[:, 1])) <= ERROR_BOUND, f"max |e| from {SETTLED_AFTER_S} s: {np.abs(late[:, 1]).max()}"
    mid = err[np.argmin(np.abs(err[:, 0] - SETTLED_AFTER_S / 2))]
    assert abs(mid[1]) < abs(err[0, 1]), (err[0], mid)                   # the error shrinks on the way


def test_wall_clock_outside_simulator_without_acceleration(processes, launcher, domain_id, tmp_path):  # noqa: F811
    command, config_dir = launcher
    params = frigate_params(config_dir, tmp_path / "frigate.yaml")
    probe = Probe(domain_id)
    try:
        processes.start("foreign_sim", [sys.executable, str(SIM), "--rate", "20"])
        ctl = processes.start("controller", command("controller") + ["--ros-args", "--params-file", str(params)])
        assert probe.spin_until(lambda: len(probe.commands) >= 5, STARTUP_TIMEOUT_S), processes.output("controller")
        probe.heading.publish(Float64(data=math.pi / 2 - STEP))
        t_step = time.monotonic()
        probe.commands.clear()
        probe.spin_until(lambda: False, WALL_RUN_S)
        rate = len(probe.commands) / WALL_RUN_S
        assert ctl.poll() is None, processes.output("controller")[-3000:]
        # 10 Hz timer; a busy shared machine delays ticks (rclpy does not catch up), none come early
        assert 7.0 <= rate <= 10.5, f"{rate:.2f} u_c per second"
        check_outputs(probe, math.pi / 2 - STEP)
        check_settled(heading_errors(probe, t_step, 0))
        assert processes.stop(ctl) == 0
    finally:
        probe.close()
    out = processes.output("controller")
    assert "accel" not in out and "imu" not in out, out[-3000:]      # nothing said about absent topics


@pytest.mark.parametrize("sensors, rates", [
    ("ideal", []),
    # the ship's typical profile has a 10 Hz compass, a 50 Hz gyro and 20 Hz rudder feedback; this ship's
    # odometry comes at 25 Hz (pose and twist together) and its rudder feedback at 5 Hz
    ("typical", ["--odom-rate", "25", "--joints-rate", "5"]),
])
def test_lockstep_on_the_outside_simulators_clock(processes, launcher, domain_id, tmp_path, sensors,  # noqa: F811
                                                  rates):
    """Lockstep: the outside simulator's /clock and samples; with a sensor profile at rates that are not the
    profile's, the controller steps on the streams' own periods and says so (log, /diagnostics).
    """
    command, config_dir = launcher
    params = frigate_params(config_dir, tmp_path / "frigate.yaml")
    steps = int(round(LOCKSTEP_RUN_S * SAMPLE_RATE_HZ))
    probe = Probe(domain_id)
    try:
        probe.heading.publish(Float64(data=math.pi / 2 - STEP))      # latched: there before the first step
        sim = processes.start("foreign_sim", [sys.executable, str(SIM), "--lockstep", "--period",
                                              str(1 / SAMPLE_RATE_HZ), "--duration", str(LOCKSTEP_RUN_S),
                                              "--observers", "1"] + rates)
        ctl = processes.start("controller", command("controller") + [
            "--ros-args", "--params-file", str(params), "-p", "lockstep:=true", "-p", "use_sim_time:=true",
            "-p", "lockstep_wait_subscribers:=1", "-p", f"sensors:={sensors}"])
        assert probe.spin_until(lambda: sim.poll() is not None and len(probe.commands) >= steps + 1, 120.0), \
            processes.output("foreign_sim")[-2000:] + processes.output("controller")[-3000:]
        assert sim.returncode == 0 and "lockstep done" in processes.output("foreign_sim")
        probe.spin_until(lambda: False, 2.5)          # /diagnostics (1 Hz, steady clock) after the run
        assert ctl.poll() is None, processes.output("controller")[-3000:]
        assert len(probe.commands) == steps + 1                          # one answer per state
        stamps = [s for s, _, _ in probe.estimates]
        assert stamps == [round(k * 1e9 / SAMPLE_RATE_HZ) for k in range(steps + 1)]   # t_k = k h, none missed
        check_outputs(probe, math.pi / 2 - STEP)
        check_settled(heading_errors(probe, 0, 1))
        sources = [s for s in controller_statuses(probe) if s[0].endswith("measurement sources")][-1][3]
        assert processes.stop(ctl) == 0
    finally:
        probe.close()
    out = processes.output("controller")
    assert "accel" not in out and "imu" not in out, out[-3000:]
    off_profile = {k: v for k, v in sources.items() if k.endswith(" samples")}
    if sensors == "ideal":
        assert not off_profile, off_profile
    else:   # every stream off the profile's instants or rates, reported once each (log) and on /diagnostics
        assert set(off_profile) == {"eta samples", "v samples", "u samples"}, sources
        assert all("stepped on the stream's own period" in v for v in off_profile.values()), off_profile
        for q in ("eta", "v", "u"):
            assert out.count(f"lockstep: {q} samples: ") == 1, out[-3000:]
