"""Plant and controller agree on every vehicle, each having computed its own B, M, C, D, g from the data.

The plant (:mod:`marine_sim.models`) and the controller's spec (:mod:`marine_adaptive_control.vehicles`)
read the same numbers from :mod:`marine_vehicle_data` and compute independently: the plant its thrust
mapping component by component and its dynamics written out, the controller B = [f; r × f] and the
regressor Φ. Here they must agree — and a wrong B on either side must be caught.
"""

import numpy as np
import pytest

import marine_vehicle_data
from marine_adaptive_control.vehicles import REGISTRY, rov_6dof
from marine_sim.models import Rov6DOFPlant
from marine_sim.models.thrust import thrust_matrix

pytestmark = pytest.mark.offline

RNG = np.random.default_rng(20261216)

#: Every vehicle with a spec and a plant: the registered ones and the unregistered 6-DOF model.
MODELS = {**{k: (v.spec, v.plant, v.data) for k, v in REGISTRY.items()},
          "rov_6dof": (rov_6dof.spec, rov_6dof.plant, rov_6dof.DATA)}


def build(name):
    spec_fn, plant_fn, data = MODELS[name]
    return spec_fn(), plant_fn(dict(data.true_values)), data


def agree(spec, plant, theta, trials=100):
    """Φ(v̇, v, v, η) θ − B u equals M v̇ + C v + D v + g − B_plant u for random states and inputs."""
    for _ in range(trials):
        v, a, eta = RNG.normal(size=spec.n) * 2, RNG.normal(size=spec.n), RNG.normal(size=spec.n) * 0.5
        u = RNG.normal(size=spec.p)
        lhs = spec.regressor.phi(a, v, v, eta) @ theta - spec.B @ u
        rhs = plant.M @ a + plant.forces(eta, v) - plant.B @ u
        if not np.allclose(lhs, rhs, atol=1e-11):
            return False
    return True


@pytest.mark.parametrize("name", sorted(MODELS))
def test_names_and_sizes_agree(name):
    spec, plant, data = build(name)
    assert spec.name == data.name
    assert spec.dof_names == data.dof_names and spec.actuator_names == data.actuator_names
    assert spec.parameter_names == data.parameter_names
    assert spec.time_constant_names == data.time_constant_names
    assert (plant.n, plant.p) == (spec.n, spec.p)
    assert plant.true_parameters == dict(data.true_values)
    assert np.array_equal(plant.T, [data.true_values[k] for k in data.time_constant_names])


@pytest.mark.parametrize("name", sorted(MODELS))
def test_input_matrices_agree(name):
    spec, plant, _ = build(name)
    assert spec.B.shape == plant.B.shape
    assert np.allclose(spec.B, plant.B, rtol=0.0, atol=1e-15)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_dynamics_agree_with_the_regressor(name):
    spec, plant, data = build(name)
    theta = np.array([data.true_values[k] for k in data.parameter_names])
    assert agree(spec, plant, theta)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_kinematics_agree(name):
    """The plant's own J(η) (marine_sim) equals the controller's (core), away from pitch ±90°."""
    spec, plant, _ = build(name)
    for _ in range(50):
        eta = RNG.uniform(-1.2, 1.2, size=spec.n)
        assert np.allclose(plant.kinematics.J(eta), spec.kinematics.J(eta), rtol=0.0, atol=1e-14)


def test_the_check_catches_a_wrong_input_matrix():
    spec, plant, data = build("vessel_3dof")
    theta = np.array([data.true_values[k] for k in data.parameter_names])
    plant.B = plant.B.copy()
    plant.B[2, 0] = -plant.B[2, 0]            # port main thruster's yaw moment with the wrong sign
    assert not agree(spec, plant, theta)
    assert not np.allclose(spec.B, plant.B)


def test_the_check_catches_a_wrong_parameter_value():
    spec, plant, data = build("rov_surge")
    theta = np.array([data.true_values[k] for k in data.parameter_names]) * np.array([1.0, 1.1])
    assert not agree(spec, plant, theta)


def test_a_moved_thruster_moves_both_sides():
    geometry = {"h_x": 0.3, "angle_deg": 30.0}
    spec, plant = rov_6dof.spec(geometry), Rov6DOFPlant(geometry=geometry)
    assert np.allclose(spec.B, plant.B, atol=1e-15)
    assert not np.allclose(spec.B, rov_6dof.spec().B)


def test_plant_thrust_mapping_by_hand():
    # One thruster at (1, 2, 3) pushing along (0, 0, 1): X, Y, Z = 0, 0, 1; K = y·1 = 2, M = −x·1 = −1, N = 0.
    t = marine_vehicle_data.Thruster("t", (1.0, 2.0, 3.0), (0.0, 0.0, 1.0))
    assert thrust_matrix([t], ("surge", "sway", "heave", "roll", "pitch", "yaw")).ravel().tolist() == \
        [0.0, 0.0, 1.0, 2.0, -1.0, 0.0]


def test_data_package_refuses_inconsistent_data():
    with pytest.raises(ValueError, match="true_values"):
        marine_vehicle_data.VehicleData("x", ("surge",), ("a",), ("m",), ("T",), {"m": 1.0})
    with pytest.raises(ValueError, match="thrusters"):
        marine_vehicle_data.VehicleData("x", ("surge",), ("a",), ("m",), ("T",), {"m": 1.0, "T": 1.0},
                                        thrusters=(marine_vehicle_data.Thruster("b", (0, 0, 0), (1, 0, 0)),))
