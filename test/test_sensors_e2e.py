"""End to end over DDS with real sensors (docs/guides/sensors-over-ros.md): the ``simulator`` publishes each sensor of
the ``typical`` profile at its own rate (odom, imu, joint_states; no ``accel`` topic), the ``controller``
reads them with ``sensors: typical``, both in simulated-time lockstep as separate processes.

The strongest check: in lockstep the DDS run *is* the offline run of ``examples.run(settings,
sensors="typical")`` — the same sensor noise (drawn per sample index from the seed), the same sampling
instants, the same windowed reads and alignment — so the estimates must equal the offline ones bit for
bit (ROV; the ship's heading travels as a quaternion, whose round trip changes it by ~1e-16 rad, so
there the estimates are compared to 1e-9 relative). And the offline run converges: every estimate
within 5 % of the truth from 90 s on.

Lockstep only (no rate or latency assertion): marked ``lockstep``, so it runs beside the CPU-bound
tests, not in the serial group of the wall-clock ``dds`` tests (test/conftest.py).

Cost: two lockstep runs of 100 s simulated, at the same time on two domains (1001 control steps each;
the ROV's 100 Hz IMU makes ~14 messages per step, the ship's 50 Hz odometry ~8): about 9 s (ROV) and
7 s (ship) of CPU in the node processes, start-up included, plus 2 × 1 s for the offline reference
runs — more than 5 s because convergence needs ~80 s of simulated time, and this is the one test that
shows the node path equals the offline one under real sensors, for both examples.
"""

import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
import ros_processes  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from test_nodes_e2e import REPO_ROOT, domain_id, launcher, processes  # noqa: E402, F401  (fixtures)

pytestmark = [pytest.mark.lockstep, pytest.mark.slow]

#: Simulated length of each run [s] (the configs' 150 s shortened; the offline run is within 5 % by then).
DURATION_S = 100.0
#: From when every estimate must be within 5 % of the truth [s] (the module docstring's 90 s; the ship's d̂
#: is 5.13 % off at 85 s in this realisation with the heading observer's gyro-bias state,
#: docs/notes/estimates-under-noise.md, "The ship's true heading error": 5 % settling 86.0 s, seeds 1-4
#: 64.7/64.2/62.1/60.6 s; 72.4 s and 64.8/64.0/62.6/61.8 s before it)
CONVERGED_FROM_S = 90.0
#: Wall time allowed for one lockstep run [s].
RUN_TIMEOUT_S = 240.0


class EstimatesProbe:
    """A deep, reliable subscriber of ``estimates`` (every control step is counted)."""

    def __init__(self, domain):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain, args=[])
        self.node = rclpy.create_node("sensors_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.got = []
        self.node.create_subscription(
            JointState, "estimates",
            lambda m: self.got.append((m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec, tuple(m.position))),
            QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE))
        # lockstep_wait_subscribers counts observers on every output: observe the others too
        for cls, topic in ((Float64MultiArray, "u_c"), (JointState, "controller_state"), (WrenchStamped, "wrench")):
            self.node.create_subscription(cls, topic, lambda m: None, QoSProfile(depth=10))

    def spin_until(self, condition, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end and not condition():
            self.executor.spin_once(timeout_sec=0.02)
        return condition()

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start_run(procs, command, config_dir, config):
    """Simulator and controller of one example, lockstep, typical sensors, on ``procs``' domain."""
    args = ["--ros-args", "--params-file", str(config_dir / f"{config}.yaml"), "-p", "lockstep:=true",
            "-p", "sensors:=typical", "-p", f"duration_s:={DURATION_S}"]
    procs.start("simulator", command("simulator") + args)
    return procs.start("controller", command("controller") + args + [
        "-p", "use_sim_time:=true", "-p", "setpoint_source:=schedule", "-p", "lockstep_wait_subscribers:=1"])


def test_typical_sensors_over_dds_equal_the_offline_run_and_converge(processes, launcher, domain_id,  # noqa: F811
                                                                     tmp_path, monkeypatch):
    """Both examples at once (each on its own domain: the lockstep loops wait on messages, not on the
    CPU, so two run in about the wall time of one).
    """
    from marine_adaptive_control.runs import examples
    from marine_adaptive_control.runs.settings import load_yaml

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")   # the probes', as the nodes'
    command, config_dir = launcher
    ship_dir = tmp_path / "ship"
    ship_dir.mkdir()
    ship_domain = ros_processes.new_domain_id()
    ship_env = dict(processes.env, ROS_DOMAIN_ID=str(ship_domain))
    ship_procs = ros_processes.Processes(ship_env, ship_dir, stop_timeout=5.0)
    runs = {"rov_speed": (processes, domain_id), "ship_heading": (ship_procs, ship_domain)}
    probes = {}
    steps = int(round(DURATION_S * 10))
    try:
        for config, (procs, domain) in runs.items():
            probes[config] = EstimatesProbe(domain)
            start_run(procs, command, config_dir, config)

        def finished(config):
            procs = runs[config][0]
            return "lockstep run finished" in procs.output("simulator") or procs.procs[1][1].poll() is not None

        def all_done():
            return all(finished(c) for c in runs) and all(len(p.got) >= steps + 1 for p in probes.values())

        end = time.monotonic() + RUN_TIMEOUT_S
        while time.monotonic() < end and not all_done():
            for p in probes.values():
                p.executor.spin_once(timeout_sec=0.01)
        for config, (procs, _) in runs.items():
            ctl = procs.procs[1][1]
            assert ctl.poll() is None, procs.output("controller")[-3000:]
            assert finished(config), procs.output("simulator")[-2000:]
            assert len(probes[config].got) == steps + 1, f"{config}: {len(probes[config].got)} estimates"
            assert procs.stop(ctl) == 0
    finally:
        for p in probes.values():
            p.close()
        ship_procs.stop_all()

    for config, (procs, _) in runs.items():
        out = procs.output("simulator")
        assert "on accel" not in out, out[-2000:]                                  # no acceleration topic
        assert ("v_dot on imu" in out) == (config == "rov_speed"), out[-2000:]    # the ship has no v̇ sensor
        got = probes[config].got
        settings = load_yaml(REPO_ROOT / "config" / f"{config}.yaml").replace(duration_s=DURATION_S)
        log = examples.run(settings, sensors="typical")
        offline = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1)
        online = np.array([v for _, v in got])
        assert [st for st, _ in got] == [k * 10 ** 8 for k in range(steps + 1)]      # t_k = k · 0.1 s, each once
        assert online.shape == offline.shape
        if config == "rov_speed":
            assert np.array_equal(online, offline), f"max |online − offline| = {np.abs(online - offline).max():.3g}"
        else:
            np.testing.assert_allclose(online, offline, rtol=1e-9, atol=0)
        truth = np.array(list(examples.true_values(settings).values()))
        late = online[log["t"] >= CONVERGED_FROM_S]
        assert np.all(np.abs(late / truth - 1) <= 0.05), np.abs(late / truth - 1).max(axis=0)
        print(f"{config}: typical sensors over DDS = offline (max |Δ| {np.abs(online - offline).max():.3g}); final "
              f"{online[-1]}; {out.split('finished: ')[-1][:120]}")
