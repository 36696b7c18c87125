"""BlueROV2 Heavy: plant (marine_sim) and controller spec (core) agree, and both match the published model.

Plant and spec compute B, M, C, D, g independently from :mod:`marine_vehicle_data.bluerov2_heavy`
(test_vehicle_data_agreement.py style); a wrong B, a wrong parameter or a wrong Φ̇ must be caught. The
layout is also checked against a published thruster configuration matrix (OsloMet-OceanLab/BlueROV2
``BlueRov_m_script.m``: horizontal columns), and the plant's physics against closed forms.
"""

import math

import numpy as np
import pytest

from marine_adaptive_control.core.bluerov2_regressor import BlueROV2HeavyRegressor
from marine_adaptive_control.vehicles import NAMES, bluerov2_heavy
from marine_sim.models.bluerov2_heavy import T200_LIMITS, BlueROV2HeavyPlant
from marine_vehicle_data import ALL
from marine_vehicle_data import bluerov2_heavy as data

pytestmark = pytest.mark.offline

RNG = np.random.default_rng(20261216)
THETA = np.array([data.DATA.true_values[k] for k in data.DATA.parameter_names])


def agree(spec, plant, theta, trials=100):
    """Φ(v̇, v, v, η) θ − B u equals M v̇ + C v + D v + g − B_plant u for random states and inputs."""
    for _ in range(trials):
        v, a, eta = RNG.normal(size=6) * 0.5, RNG.normal(size=6), RNG.normal(size=6) * 0.5
        u = RNG.normal(size=8) * 20
        lhs = spec.regressor.phi(a, v, v, eta) @ theta - spec.B @ u
        rhs = plant.M @ a + plant.forces(eta, v) - plant.B @ u
        if not np.allclose(lhs, rhs, rtol=0.0, atol=1e-10):
            return False
    return True


def test_names_sizes_and_defaults():
    spec, plant = bluerov2_heavy.spec(), bluerov2_heavy.plant(dict(data.DATA.true_values))
    assert spec.name == data.DATA.name and ALL[data.DATA.name] is data.DATA
    assert spec.parameter_names == data.DATA.parameter_names == BlueROV2HeavyRegressor.names
    assert (spec.n, spec.p, spec.regressor.q) == (plant.n, plant.p, 20) == (6, 8, 20)
    assert plant.true_parameters == dict(data.DATA.true_values)
    assert np.array_equal(plant.T, [0.05] * 8)
    # Table A1 values where they are set: m + X_u̇ = 13.5 + 6.36, I_z + N_ṙ = 0.37 + 0.222, etc.
    assert np.allclose(np.diag(plant.M), [19.86, 20.62, 32.18, 0.449, 0.365, 0.592], atol=1e-12)
    assert math.isclose(data.TRUE_THETA["w_minus_b"], 13.5 * 9.82 - 1000 * 9.82 * 0.0134)
    assert math.isclose(data.TRUE_THETA["bg_w"], 0.01 * 1000 * 9.82 * 0.0134)


def test_registered_for_the_ros_nodes():
    assert data.DATA.name in NAMES          # the 6-DOF ROS state: frames.Spatial6 (see the vehicle module)


def test_input_matrices_agree_and_match_the_published_layout():
    spec, plant = bluerov2_heavy.spec(), BlueROV2HeavyPlant()
    assert np.allclose(spec.B, plant.B, rtol=0.0, atol=1e-15)
    s = math.sqrt(0.5)
    B = spec.B
    # Horizontal thrusters (columns 1–4) against OsloMet's tau_k: X, Y, K, M, N.
    assert np.allclose(B[0, :4], [s, s, -s, -s]) and np.allclose(B[1, :4], [-s, s, -s, s])
    assert np.allclose(B[3, :4], [0.06, -0.06, 0.06, -0.06], atol=2e-4)
    assert np.allclose(B[4, :4], [0.06, 0.06, -0.06, -0.06], atol=2e-4)
    assert np.allclose(B[5, :4], [-0.1888, 0.1888, 0.1888, -0.1888], atol=1e-4)
    # Vertical thrusters push up (−Z) with roll arm 0.218 m and pitch arm 0.12 m; no X, Y, N.
    assert np.allclose(B[2, 4:], -1.0) and np.allclose(B[[0, 1, 5], 4:], 0.0)
    assert np.allclose(B[3, 4:], [-0.218, 0.218, -0.218, 0.218]) and np.allclose(B[4, 4:], [0.12, 0.12, -0.12, -0.12])
    assert np.linalg.matrix_rank(B) == 6


def test_the_check_catches_a_wrong_input_matrix():
    spec, plant = bluerov2_heavy.spec(), BlueROV2HeavyPlant()
    assert agree(spec, plant, THETA)
    plant.B = plant.B.copy()
    plant.B[5, 2] = -plant.B[5, 2]            # aft-starboard thruster's yaw moment with the wrong sign
    assert not agree(spec, plant, THETA)


@pytest.mark.parametrize("name", ["m2", "dl3", "dq1", "dq6", "w_minus_b", "bg_w"])
def test_the_check_catches_a_wrong_parameter_value(name):
    spec, plant = bluerov2_heavy.spec(), BlueROV2HeavyPlant()
    theta = THETA.copy()
    theta[data.DATA.parameter_names.index(name)] *= 1.1
    assert not agree(spec, plant, theta)


def test_dynamics_agree_for_other_parameter_values():
    """A plant built from other values (masses, damping, restoring) still matches Φ θ for those values."""
    spec = bluerov2_heavy.spec()
    for _ in range(5):
        values = {k: v * RNG.uniform(0.5, 2.0) for k, v in data.DATA.true_values.items()}
        values["dl2"] = RNG.uniform(0.0, 10.0)
        theta = np.array([values[k] for k in data.DATA.parameter_names])
        assert agree(spec, BlueROV2HeavyPlant(**values), theta, trials=20)


def test_plant_forces_equal_the_matrix_form():
    plant = BlueROV2HeavyPlant()
    for _ in range(50):
        v, eta = RNG.normal(size=6), RNG.normal(size=6)
        C = plant.coriolis(v)
        assert np.allclose(C, -C.T, atol=1e-14)                    # Property 2
        assert np.allclose(plant.forces(eta, v), C @ v + plant.damping(v) @ v + plant.restoring(eta), atol=1e-12)


def test_phi_dot_is_the_time_derivative_of_phi():
    reg = BlueROV2HeavyRegressor()
    w = np.arange(1, 7)

    def path(t):   # (a, b, v, η) along a smooth trajectory
        return (np.sin(0.7 * w * t), np.cos(0.5 * w * t), np.sin(0.3 * t + w), 0.4 * np.cos(0.2 * w * t + 1))

    for t in (0.3, 1.7, 4.1):
        e = 1e-6
        num = (reg.phi(*path(t + e)) - reg.phi(*path(t - e))) / (2 * e)
        d = [(x2 - x1) / (2 * e) for x1, x2 in zip(path(t - e), path(t + e))]
        assert np.allclose(reg.phi_dot(*path(t), *d), num, atol=1e-7)


def test_kinematics_agree():
    spec, plant = bluerov2_heavy.spec(), BlueROV2HeavyPlant()
    for _ in range(50):
        eta = RNG.uniform(-1.2, 1.2, size=6)
        assert np.allclose(plant.kinematics.J(eta), spec.kinematics.J(eta), rtol=0.0, atol=1e-14)


def test_restoring_forces_right_the_vehicle_and_net_weight_sinks_it():
    plant = BlueROV2HeavyPlant()
    at_rest = np.zeros(6)
    a = plant.acceleration(np.array([0, 0, 0, 0.2, 0, 0.0]), at_rest, np.zeros(8))
    assert a[3] < 0 and math.isclose(a[3], -data.TRUE_THETA["bg_w"] * math.sin(0.2) / plant.M[3, 3])
    a = plant.acceleration(np.zeros(6), at_rest, np.zeros(8))
    assert math.isclose(a[2], data.TRUE_THETA["w_minus_b"] / plant.M[2, 2])   # W > B: sinks (z down)


def test_thrusters_lag_and_asymmetric_limits():
    plant = BlueROV2HeavyPlant(substeps=50, limits=T200_LIMITS)
    x = plant.initial_state()
    # Small step (rate limit not binding): u(T) = (1 − e⁻¹) u_c.
    u1 = plant.propagate(x, np.full(8, 5.0), 0.05)[12:]
    assert np.allclose(u1, 5.0 * (1 - math.exp(-1.0)), rtol=1e-6)
    # Large commands settle at the T200 limits: 5.1 kgf forward, 4.1 kgf reverse.
    up = down = x
    for _ in range(40):
        up, down = plant.propagate(up, np.full(8, 1e3), 0.05), plant.propagate(down, np.full(8, -1e3), 0.05)
    assert np.allclose(up[12:], 5.1 * 9.80665, rtol=1e-6) and np.allclose(down[12:], -4.1 * 9.80665, rtol=1e-6)
    # The rate limit binds on a large step: after 20 ms at most 500 N/s · 0.02 s = 10 N.
    assert np.all(plant.propagate(x, np.full(8, 1e3), 0.02)[12:] <= 10.0 + 1e-9)


def test_explicit_inertia_is_the_regressors_derivative_in_the_acceleration():
    """BlueROV2HeavyRegressor.inertia (diag(m̂1 … m̂6), used by the hold's mean-acceleration correction) equals
    the generic ∂(Φ(a, 0, v, η)θ)/∂a of the Regressor base class at random states and estimates.
    """
    from marine_adaptive_control.core.regressors import Regressor
    reg = BlueROV2HeavyRegressor()
    rng = np.random.default_rng(3)
    for _ in range(5):
        theta = rng.uniform(0.5, 60.0, reg.q)
        v, eta = rng.normal(size=6), rng.normal(scale=0.5, size=6)
        generic = Regressor.inertia(reg, theta, v, eta)
        np.testing.assert_allclose(reg.inertia(theta, v, eta), generic, rtol=1e-12, atol=1e-12)
        assert np.count_nonzero(generic - np.diag(np.diag(generic))) == 0
