"""A slow vessel under real sensors: the decreasing adaptation gain on the vehicle's own time axis
(docs/notes/bias-on-slow-vessels.md).

Mechanism: the real-sensor estimator's gain decay (``core.protection.GainDecay``, t₀ = 30 s, τ = 15 s, floor
0.05 in position mode) was chosen on the shipped ship, whose own time constant m/d is 4 s. A frigate-class ship
(m = 150, d = 5.56: m/d = 27 s) with the hand-scaled gains needs several hundred seconds at full gain to converge
(ideal sensors: every estimate within 5 % from ≈ 480 s), so the decay reaches its floor while m̂ is still on
its way down from the rough start m̂ = 300 and freezes it there — with or without noise. Stretching the
decay's t₀ and τ by the vehicle's τ_v over the example's (``adaptation.vehicle_time_s``) removes it.
"""

import dataclasses

import numpy as np
import pytest

from marine_adaptive_control.core.estimator_config import REAL_SENSORS
from marine_adaptive_control.core.protection import GainDecay
from marine_adaptive_control.runs import assembly
from marine_adaptive_control.runs.batch_runs import run_batch
from marine_adaptive_control.runs.settings import config_dir, load_yaml

pytestmark = [pytest.mark.offline, pytest.mark.slow(seconds=90)]

TRUTH = np.array([150.0, 5.56, 1.0])        # m, d (K = 0.18 1/s, T = 27 s), rudder servo T [s]
SHIP_TIME_S = TRUTH[0] / TRUTH[1]           # τ_v = m/d = 27 s


def slow_ship(duration_s: float, vehicle_time_s: float = 0.0):
    """The frigate-class ship on the package's Nomoto plant from config/ship_heading.yaml: K_η × 13, Γ × 2400
    / × 86, α × 21, λ = 0.2, the box × 10, its rudder (±30 deg, 10 deg/s), a reference slowed to the vessel
    (ω 0.05 rad/s, |ψ̇_d| ≤ 0.02 rad/s) and ±20 deg steps 150 s apart.
    """
    s = load_yaml(config_dir() / "ship_heading.yaml")
    g, a, ref, lim = s.gains, s.adaptation, s.reference, s.limits
    return dataclasses.replace(
        s, duration_s=float(duration_s), true_values={"m": 150.0, "d": 5.56, "T": 1.0},
        initial_estimates={"m": 300.0, "d": 11.1, "T": 3.0},
        gains=dataclasses.replace(g, k=(g.k[0] * 13,), gamma=(g.gamma[0] * 2400, g.gamma[1] * 86),
                                  alpha=(g.alpha[0] * 21,), lam=0.2),
        limits=dataclasses.replace(lim, u_min=(-0.5236,), u_max=(0.5236,), rate_max=(0.17453,)),
        adaptation=dataclasses.replace(a, theta_max=tuple(10 * x for x in a.theta_max), T_max=(10 * a.T_max[0],),
                                       vehicle_time_s=float(vehicle_time_s)),
        reference=dataclasses.replace(ref, omega=0.05, rate_limit=(0.02,),
                                      schedule_times=(0.0, 10.0, 160.0, 310.0, 460.0),
                                      schedule_values=(0.0, 0.3490659, 0.0, -0.3490659, 0.0), repeat_period=600.0))


def final_errors(settings_list):
    out = run_batch(settings_list, sensors="typical")
    return out["final"] / TRUTH - 1.0


def test_scaled_decay_is_the_same_decay_on_a_stretched_time_axis():
    d = GainDecay(30.0, 15.0, 0.05)
    t = np.linspace(0.0, 600.0, 61)
    assert np.array_equal(d.scaled(6.75).factor(6.75 * t), d.factor(t))
    assert d.scaled(6.75) == GainDecay(30.0 * 6.75, 15.0 * 6.75, 0.05)
    assert d.scaled(1.0) == d


def test_the_vehicle_time_stretches_the_decay_only_when_slower_than_the_example():
    base = assembly.estimator_config("nomoto_ship", "position")
    assert base.gain_decay == GainDecay(30.0, 15.0, 0.05)
    for faster_or_same in (0.0, 0.5, 4.0):      # off, a faster vehicle, the shipped ship's own m/d
        assert assembly.estimator_config("nomoto_ship", "position", vehicle_time_s=faster_or_same) == base
    slow = assembly.estimator_config("nomoto_ship", "position", vehicle_time_s=SHIP_TIME_S)
    assert slow.gain_decay == GainDecay(30.0, 15.0, 0.05).scaled(SHIP_TIME_S / 4.0)
    assert dataclasses.replace(slow, gain_decay=base.gain_decay) == base     # nothing else changes
    rov = assembly.estimator_config("rov_surge", "velocity", vehicle_time_s=22.0)
    assert rov.gain_decay == REAL_SENSORS.by_mode["velocity"]["gain_decay"].scaled(10.0)


def test_the_shipped_decay_freezes_a_slow_ships_inertia_far_from_the_truth():
    # before: the decay in the shipped example's seconds; m̂ is frozen > 5 % off (≈ +25 %) on every seed
    err = final_errors([dataclasses.replace(slow_ship(600.0), seed=k) for k in range(2)])
    assert np.all(err[:, 0] > 0.05)


def test_on_the_vehicles_time_axis_a_slow_ship_learns_its_inertia_under_typical_sensors():
    err = final_errors([dataclasses.replace(slow_ship(1200.0, SHIP_TIME_S), seed=k) for k in range(5)])
    assert np.all(np.abs(err).mean(axis=0) <= 0.03), err
