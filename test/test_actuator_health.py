"""The actuator health monitor (core/actuator_health.py): constructed actuator signals (a healthy lag, a lag three
times slower than T̂, a dead actuator, a thruster whose force is gone) give the right status at the right sample;
a closed-loop failure is detected within its target and a fault-free typical run raises nothing.
"""

import numpy as np
import pytest

from marine_adaptive_control.core import actuator_health as ah

pytestmark = pytest.mark.offline

H, T = 0.1, 1.0


class _Scalar:
    """Φ(v̇, v, v, η) = [v̇, v]: m v̇ + d v = b u with θ = (m, d)."""

    def phi(self, v_dot, v, _v, _eta):
        return np.array([[float(v_dot[0]), float(v[0])]])


def _drive(monitor, steps, T_true=T, dead_from=None, force_gain=1.0, force_from=None, T_hat=T, noise=0.0,
           seed=0):
    """Feed a first-order actuator (true T) driven by a square-wave command and a vehicle m v̇ + d v = g b u
    (m = 2, d = 1, b = 1) whose thrust is g from ``force_from``; returns the step of each status change.
    """
    rng = np.random.default_rng(seed)
    u, v = 0.0, 0.0
    theta = np.array([2.0, 1.0])
    changes = []
    for k in range(steps):
        t = k * H
        u_c = 1.0 if (t // 4.0) % 2 == 0 else -1.0
        u_m = u + noise * rng.normal()
        got = monitor.update([u_c], [u_m], [0.0], [v], theta, [T_hat])
        changes += [(k, s) for _, s in got]
        if dead_from is None or k < dead_from:
            u = u_c + (u - u_c) * np.exp(-H / T_true)
        g = force_gain if force_from is not None and k >= force_from else 1.0
        v = g * u + (v - g * u) * np.exp(-H / 2.0)   # m v̇ + d v = g u, u held over the step
    return changes


def _monitor(**kw):
    return ah.ActuatorHealthMonitor(ah.ActuatorHealthConfig(H, (T,), settle_s=0.0, **kw), _Scalar(), [[1.0]])


def test_a_healthy_lag_stays_ok():
    mon = _monitor()
    assert _drive(mon, 1200, noise=0.005) == []
    a = mon.actuator(0)
    assert a["status"] == "ok" and abs(a["following_gain"] - 1.0) < 0.05 and abs(a["effectiveness"] - 1.0) < 0.1


def test_a_three_times_slower_lag_is_degraded_after_its_persistence():
    mon = _monitor()
    changes = _drive(mon, 400, T_true=3.0 * T)
    # the window fills (3 samples) and the gain ~1/3 persists for degraded_persist_s = 50 samples
    assert changes and changes[0][1] == "degraded"
    assert 45 <= changes[0][0] <= 60
    assert abs(mon.actuator(0)["following_gain"] - 1.0 / 3.0) < 0.1
    assert all(s != "failed" for _, s in changes)


def test_a_dead_actuator_fails_within_its_persistence():
    mon = _monitor()
    changes = _drive(mon, 300, dead_from=100)
    assert changes[0][1] == "failed"
    # judged from the first dead step on; failed_persist_s = 10 samples (+ the window's turnover)
    assert 100 < changes[0][0] <= 100 + 10 + 20
    assert mon.actuator(0)["following_gain"] < 0.2


def test_a_thruster_without_force_fails_while_its_state_follows():
    mon = _monitor()
    changes = _drive(mon, 300, force_from=100, force_gain=0.0)
    assert changes and changes[0][1] == "failed" and 100 < changes[0][0] <= 100 + 10 + 25
    a = mon.actuator(0)
    assert abs(a["following_gain"] - 1.0) < 0.05 and a["effectiveness"] < 0.2
    assert "no force" in a["reason"]


def test_degraded_is_not_judged_before_the_estimates_settle():
    mon = ah.ActuatorHealthMonitor(ah.ActuatorHealthConfig(H, (T,), settle_s=100.0), _Scalar(), [[1.0]])
    changes = _drive(mon, 1200, T_true=3.0 * T)
    assert changes and changes[0][1] == "degraded" and 1000 <= changes[0][0] <= 1000 + 55


def test_T_hat_above_twice_the_commissioned_with_a_small_sigma_is_degraded():
    mon = _monitor()
    for _k in range(60):
        mon.update([0.0], [0.0], [0.0], [0.0], [2.0, 1.0], [2.5 * T], [0.01])
    assert mon.actuator(0)["status"] == "degraded"
    unsure = _monitor()
    for _k in range(60):
        unsure.update([0.0], [0.0], [0.0], [0.0], [2.0, 1.0], [2.5 * T], [1.0])
    assert unsure.actuator(0)["status"] == "ok"


def test_a_still_actuator_is_not_judged():
    mon = _monitor()
    for _k in range(300):
        mon.update([0.0], [0.0], [0.0], [0.0], [2.0, 1.0], [T])
    assert mon.actuator(0)["status"] == "ok" and mon.changes == []


def test_diagnostics_levels():
    mon = _monitor()
    _drive(mon, 300, dead_from=100)
    (what, level, message, values), = ah.diagnostics(mon, ["thruster"])
    assert what == "actuator thruster" and level == ah.LEVEL_ERROR and message.startswith("failed")
    assert values["T_hat [s]"] == "1" and values["status"] == "failed"


def test_config_is_validated():
    with pytest.raises(ValueError):
        ah.ActuatorHealthConfig(H, (T,), failed_gain=0.7, degraded_gain=0.6)
    with pytest.raises(ValueError):
        ah.ActuatorHealthConfig(H, (0.0,))


@pytest.mark.slow(seconds=30)
@pytest.mark.parametrize("spec,target", [("thrust_loss:t=100,actuator=0,loss=1", 5.0),
                                         ("lag_step:t=100,actuator=0,factor=3", 60.0)])
def test_closed_loop_fault_detected_within_target(spec, target):
    from marine_adaptive_control.runs.analysis import health_run
    from marine_adaptive_control.runs.example_registry import EXAMPLES
    from marine_adaptive_control.runs.overrides import apply_faults
    from marine_adaptive_control.runs.settings import from_mapping, load_yaml, to_mapping

    data = to_mapping(load_yaml(EXAMPLES["rov_speed"].config_path()))
    apply_faults(data, [spec])
    data["duration_s"] = 200.0
    summary, _ = health_run(from_mapping(data), sensors="typical")
    (d,) = summary["detections"]
    assert summary["false_alarms"] == 0
    assert d["detected_after_s"] is not None and d["detected_after_s"] <= target


@pytest.mark.slow(seconds=30)
def test_fault_free_typical_run_raises_nothing():
    from marine_adaptive_control.runs.analysis import health_run
    from marine_adaptive_control.runs.example_registry import EXAMPLES
    from marine_adaptive_control.runs.settings import from_mapping, load_yaml, to_mapping

    data = to_mapping(load_yaml(EXAMPLES["ship_heading"].config_path()))
    data["duration_s"] = 300.0
    summary, _ = health_run(from_mapping(data), sensors="typical")
    assert summary["changes"] == [] and summary["false_alarms"] == 0


def test_an_over_actuated_vehicle_judges_no_force_per_actuator():
    mon = ah.ActuatorHealthMonitor(ah.ActuatorHealthConfig(H, (T, T), settle_s=0.0), _Scalar(), [[1.0, 1.0]])
    assert not mon.force_attributable
    for k in range(200):
        u = np.array([np.sin(0.3 * k), np.cos(0.2 * k)])
        mon.update(u, u, [0.0], [0.0], [2.0, 1.0], [T, T])   # the vehicle never moves: no force felt at all
    assert [mon.actuator(j)["status"] for j in range(2)] == ["ok", "ok"]
    assert ah.ActuatorHealthMonitor(ah.ActuatorHealthConfig(H, (T,)), _Scalar(), [[1.0]]).force_attributable
