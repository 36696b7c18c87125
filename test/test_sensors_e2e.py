"""End to end over DDS with real sensors (issue 9, "Over ROS"): the ``simulator`` publishes each sensor of
the ``typical`` profile at its own rate (odom, imu, joint_states; no ``accel`` topic), the ``controller``
reads them with ``sensors: typical``, both in simulated-time lockstep as separate processes.

The strongest check: in lockstep the DDS run *is* the offline run of ``examples.run(settings,
sensors="typical")`` — the same sensor noise (drawn per sample index from the seed), the same sampling
instants, the same windowed reads and alignment — so the estimates must equal the offline ones bit for
bit (ROV; the ship's heading travels as a quaternion, whose round trip changes it by ~1e-16 rad, so
there the estimates are compared to 1e-9 relative). And the offline run converges: every estimate
within 5 % of the truth from 90 s on.

Cost: two lockstep runs of 100 s simulated (1001 control steps; the ROV's 100 Hz IMU makes ~13
messages per step). Each costs several seconds of CPU in the two node processes and the offline
reference run; this is the one test that shows the node path equals the offline one under real
sensors, so it runs both examples.
"""

import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from test_nodes_e2e import REPO_ROOT, domain_id, launcher, processes  # noqa: E402, F401  (fixtures)

#: Simulated length of each run [s] (the configs' 150 s shortened; the offline run is within 5 % by then).
DURATION_S = 100.0
#: From when every estimate must be within 5 % of the truth [s].
CONVERGED_FROM_S = 80.0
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

    def spin_until(self, condition, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end and not condition():
            self.executor.spin_once(timeout_sec=0.02)
        return condition()

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.mark.parametrize("config", ["rov_speed", "ship_heading"])
def test_typical_sensors_over_dds_equal_the_offline_run_and_converge(processes, launcher, domain_id,  # noqa: F811
                                                                     monkeypatch, config):
    from marine_adaptive_control import examples
    from marine_adaptive_control.settings import load_yaml

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    command, config_dir = launcher
    args = ["--ros-args", "--params-file", str(config_dir / f"{config}.yaml"), "-p", "lockstep:=true",
            "-p", "sensors:=typical", "-p", f"duration_s:={DURATION_S}"]
    probe = EstimatesProbe(domain_id)
    try:
        processes.start("simulator", command("simulator") + args)
        ctl = processes.start("controller", command("controller") + args + [
            "-p", "use_sim_time:=true", "-p", "setpoint_source:=schedule", "-p", "lockstep_wait_subscribers:=1"])
        done = probe.spin_until(lambda: "lockstep run finished" in processes.output("simulator")
                                or ctl.poll() is not None, RUN_TIMEOUT_S)
        assert ctl.poll() is None, processes.output("controller")[-3000:]
        assert done, processes.output("simulator")[-2000:]
        steps = int(round(DURATION_S * 10))
        assert probe.spin_until(lambda: len(probe.got) >= steps + 1, 10.0), f"{len(probe.got)} estimates"
        assert processes.stop(ctl) == 0
    finally:
        probe.close()
    out = processes.output("simulator")
    assert "on accel" not in out, out[-2000:]                         # no acceleration topic
    assert ("v_dot on imu" in out) == (config == "rov_speed"), out[-2000:]   # the ship has no v̇ sensor

    settings = load_yaml(REPO_ROOT / "config" / f"{config}.yaml").replace(duration_s=DURATION_S)
    log = examples.run(settings, sensors="typical")
    offline = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1)
    online = np.array([v for _, v in probe.got])
    assert [s for s, _ in probe.got] == [k * 10 ** 8 for k in range(steps + 1)]      # t_k = k · 0.1 s, each once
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

