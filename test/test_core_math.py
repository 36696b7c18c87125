"""The mathematical properties the paper's proofs rely on, checked on the implementation."""

import math

import numpy as np
import pytest

from marine_adaptive_control.core import kinematics as kin
from marine_adaptive_control.core.linalg import expm, right_pinv, right_pinv_dot
from marine_adaptive_control.core.regressors import (
    NomotoRegressor,
    Rov6DOFRegressor,
    RovSurgeRegressor,
    Vessel3DOFRegressor,
)
from marine_adaptive_control.vehicles import make_vehicle, rov_6dof, vessel_3dof
from marine_sim.models import NomotoShipPlant, Rov6DOFPlant, RovSurgePlant, Vessel3DOFPlant

pytestmark = pytest.mark.offline

RNG = np.random.default_rng(20261213)


def plants():
    return [RovSurgePlant(4.0, 1.0, 1.0), NomotoShipPlant(4.0, 1.0, 1.0), Vessel3DOFPlant(), Rov6DOFPlant()]


@pytest.mark.parametrize("plant", plants(), ids=["rov", "ship", "vessel3dof", "rov6dof"])
def test_inertia_symmetric_positive_definite(plant):
    # Property 1: M = Mᵀ > 0
    assert np.array_equal(plant.M, plant.M.T)
    assert np.linalg.eigvalsh(plant.M).min() > 0.0


@pytest.mark.parametrize("plant", [Vessel3DOFPlant(), Rov6DOFPlant()], ids=["vessel3dof", "rov6dof"])
def test_coriolis_skew_symmetric(plant):
    # Property 2: xᵀ C(v) x = 0 for all v, x
    for _ in range(200):
        v, x = RNG.normal(size=plant.n) * 3, RNG.normal(size=plant.n) * 3
        C = plant.coriolis(v)
        assert abs(x @ C @ x) < 1e-12 * (1 + np.abs(C).max() * x @ x)
        assert np.allclose(C, -C.T)


@pytest.mark.parametrize("name", ["rov_surge", "nomoto_ship", "vessel_3dof", "rov_6dof"])
def test_right_pseudo_inverse(name):
    B = rov_6dof.spec().B if name == "rov_6dof" else make_vehicle(name).B   # rov_6dof: a model, unregistered
    Bp = right_pinv(B)
    assert np.allclose(B @ Bp, np.eye(B.shape[0]), atol=1e-12)            # B B⁺ = I
    assert np.allclose(Bp, np.linalg.pinv(B), atol=1e-12)                 # equals Moore–Penrose
    assert vessel_3dof.spec().p == 4 and vessel_3dof.spec().n == 3


def test_right_pinv_derivative_matches_finite_difference():
    B0, B1 = RNG.normal(size=(3, 5)), RNG.normal(size=(3, 5))
    eps = 1e-6
    num = (right_pinv(B0 + eps * B1) - right_pinv(B0 - eps * B1)) / (2 * eps)
    assert np.allclose(right_pinv_dot(B0, B1, right_pinv(B0)), num, atol=1e-6)


def random_eta6():
    e = RNG.normal(size=6)
    e[4] = RNG.uniform(-1.4, 1.4)  # pitch away from ±90°
    return e


@pytest.mark.parametrize("k", [kin.Euler6DOF(), kin.Planar3DOF(), kin.Identity(1)], ids=["6dof", "3dof", "1dof"])
def test_J_inverse_and_derivatives(k):
    n = k.n
    for _ in range(50):
        eta = random_eta6()[:n] if n != 3 else RNG.normal(size=3)
        eta_dot, eta_ddot = RNG.normal(size=n), RNG.normal(size=n)
        J = k.J(eta)
        assert np.allclose(J @ k.J_inv(eta), np.eye(n), atol=1e-10)       # J J⁻¹ = I
        # J̇ and J̈ along η(t) = η + η̇ t + η̈ t²/2, by central differences at t = 0
        eps = 1e-5

        def path(t, eta=eta, eta_dot=eta_dot, eta_ddot=eta_ddot):
            return eta + eta_dot * t + 0.5 * eta_ddot * t * t

        num_dot = (k.J(path(eps)) - k.J(path(-eps))) / (2 * eps)
        assert np.allclose(k.J_dot(eta, eta_dot), num_dot, atol=1e-7)
        num_ddot = (k.J(path(eps)) - 2 * J + k.J(path(-eps))) / eps ** 2
        assert np.allclose(k.J_ddot(eta, eta_dot, eta_ddot), num_ddot, atol=2e-4)


def test_euler_rotation_is_orthonormal_and_composes_zyx():
    for _ in range(20):
        phi, theta, psi = RNG.uniform(-3, 3), RNG.uniform(-1.5, 1.5), RNG.uniform(-3, 3)
        R = kin.Euler6DOF.rotation(phi, theta, psi)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and abs(np.linalg.det(R) - 1) < 1e-12

        def Rx(a):
            return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

        def Ry(a):
            return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

        def Rz(a):
            return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

        assert np.allclose(R, Rz(psi) @ Ry(theta) @ Rx(phi), atol=1e-12)


def test_planar_is_the_yaw_block_of_6dof():
    k6, k3 = kin.Euler6DOF(), kin.Planar3DOF()
    psi = 0.7
    J6 = k6.J(np.array([1, 2, 3, 0, 0, psi]))
    J3 = k3.J(np.array([1, 2, psi]))
    idx = [0, 1, 5]
    assert np.allclose(J6[np.ix_(idx, idx)], J3)


@pytest.mark.parametrize("theta_deg", [90.0, -90.0, 89.9, -89.8])
def test_euler_singularity_raises(theta_deg):
    k = kin.Euler6DOF()
    eta = np.array([0, 0, 0, 0.1, math.radians(theta_deg), 0.2])
    for call in (lambda: k.J(eta), lambda: k.J_inv(eta), lambda: k.J_dot(eta, np.ones(6))):
        with pytest.raises(kin.SingularityError, match="±90"):
            call()
    assert isinstance(kin.SingularityError("x"), ArithmeticError)
    k.J(np.array([0, 0, 0, 0.1, math.radians(89.0), 0.2]))  # outside the 0.5° margin: fine


@pytest.mark.parametrize("plant,reg", [
    (RovSurgePlant(4.0, 1.0, 1.0), RovSurgeRegressor()),
    (NomotoShipPlant(4.0, 1.0, 1.0), NomotoRegressor()),
    (Vessel3DOFPlant(), Vessel3DOFRegressor()),
    (Rov6DOFPlant(), Rov6DOFRegressor()),
], ids=["rov", "ship", "vessel3dof", "rov6dof"])
def test_regressor_reproduces_plant_dynamics(plant, reg):
    """Φ(v̇, v, v, η) θ = M v̇ + C(v)v + D(v)v + g(η), with the plant's own, separately written M, C, D."""
    veh_names = reg.names
    theta = np.array([plant.true_parameters[k] for k in veh_names])
    for _ in range(100):
        v, a, eta = RNG.normal(size=reg.n) * 2, RNG.normal(size=reg.n), RNG.normal(size=reg.n)
        lhs = reg.phi(a, v, v, eta) @ theta
        rhs = plant.M @ a + plant.forces(eta, v)
        assert np.allclose(lhs, rhs, atol=1e-12)


@pytest.mark.parametrize("reg", [RovSurgeRegressor(), NomotoRegressor(), Vessel3DOFRegressor(), Rov6DOFRegressor()],
                         ids=["rov", "ship", "vessel3dof", "rov6dof"])
def test_regressor_time_derivative(reg):
    n = reg.n
    for _ in range(50):
        a, b, v, eta = (RNG.normal(size=n) + 0.5 for _ in range(4))
        ad, bd, vd, ed = (RNG.normal(size=n) for _ in range(4))
        eps = 1e-6

        def at(t, a=a, ad=ad, b=b, bd=bd, v=v, vd=vd, eta=eta, ed=ed):
            return reg.phi(a + ad * t, b + bd * t, v + vd * t, eta + ed * t)

        num = (at(eps) - at(-eps)) / (2 * eps)
        assert np.allclose(reg.phi_dot(a, b, v, eta, ad, bd, vd, ed), num, atol=1e-6)


def test_expm_matches_series_and_inverse():
    A = RNG.normal(size=(5, 5)) * 3
    E = expm(A)
    assert np.allclose(E @ expm(-A), np.eye(5), atol=1e-9)
    D = np.diag([0.1, -2.0, 3.0])
    assert np.allclose(expm(D), np.diag(np.exp([0.1, -2.0, 3.0])), rtol=1e-13)


def test_plant_integration_is_exact_for_the_linear_ship():
    """Nomoto ship + rudder lag is linear: RK4 over one held sample matches the matrix exponential."""
    m, d, T, h = 4.0, 1.0, 1.0, 0.1
    plant = NomotoShipPlant(m, d, T)  # default 20 RK4 steps per sample
    # x = [ψ, r, δ, δ_c]; δ_c constant over the hold
    A = np.array([[0, 1, 0, 0], [0, -d / m, 1 / m, 0], [0, 0, -1 / T, 1 / T], [0, 0, 0, 0]], float)
    E = expm(A * h)
    x = np.array([0.3, -0.05, 0.02])
    for uc in (0.1, -0.3, 0.0):
        exact = (E @ np.append(x, uc))[:3]
        x_rk4 = plant.propagate(x, [uc], h)
        assert np.allclose(x_rk4, exact, rtol=0, atol=1e-12)
        x = exact


@pytest.mark.parametrize("plant_cls,substeps,tol", [
    (lambda s: RovSurgePlant(4.0, 1.0, 1.0, substeps=s), 20, 1e-10),   # as in config/rov_speed.yaml
    (lambda s: Vessel3DOFPlant(substeps=s), 10, 1e-8),                 # as in config/vessel_*.yaml
], ids=["rov", "vessel3dof"])
def test_plant_integration_converged(plant_cls, substeps, tol):
    """The shipped RK4 step counts agree with 2000 steps per 0.1 s (nonlinear plants)."""
    coarse, fine = plant_cls(substeps), plant_cls(2000)
    x = coarse.initial_state(v0=np.full(coarse.n, 1.2), u0=np.linspace(0.5, 2.0, coarse.p))
    for k in range(10):
        uc = np.full(coarse.p, 3.0 * np.sin(k))
        a, b = coarse.propagate(x, uc, 0.1), fine.propagate(x, uc, 0.1)
        assert np.abs(a - b).max() < tol
        x = b


@pytest.mark.parametrize("limits,tau", [(None, 0.0), ((-1.0, 1.0, 0.5), 0.0), ((-1.0, 1.0, 0.5), 0.3)],
                         ids=["plain", "limits", "limits+disturbance"])
def test_scalar_fast_path_equals_vector_rk4(limits, tau):
    """The float-only RK4 of the 1-DOF plants is the same scheme as the generic vector RK4."""
    from marine_adaptive_control.core.protection import ActuatorLimits
    from marine_sim.models.plants import VehiclePlant
    lim = None if limits is None else ActuatorLimits.make(1, *limits)
    p = RovSurgePlant(4.0, 1.0, 1.0, limits=lim)
    p.set_disturbance([tau])
    x = np.array([0.0, 0.7, 0.4])
    for uc in (1.3, -2.0, 0.6):
        a = p.propagate(x, [uc], 0.1)
        b = VehiclePlant.propagate(p, x, np.array([uc]), 0.1)
        assert np.allclose(a, b, rtol=0, atol=1e-14)
        x = b
