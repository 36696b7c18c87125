"""Damping forms and bias of the scalar kinds: Φ and Φ̇ against an independent oracle, the plants' forms, the
registry keys, and the batch core refusing a form it does not implement.
"""

import numpy as np
import pytest

from marine_adaptive_control import vehicles
from marine_adaptive_control.core.regressors import (
    DAMPING_FORMS,
    NomotoRegressor,
    RegressorFormError,
    RovSurgeRegressor,
)
from marine_sim.models import NomotoShipPlant, RovSurgePlant

pytestmark = pytest.mark.offline

#: Each term's force on the left of m v̇ + D(v)v + b = u, for (a, b, v): written out here, not from the regressor.
TERMS = {"m": lambda a, b, v: a, "d1": lambda a, b, v: b, "d": lambda a, b, v: b,
         "d0": lambda a, b, v: abs(v) * b, "b": lambda a, b, v: 1.0}


def _cases():
    for cls in (RovSurgeRegressor, NomotoRegressor):
        for damping in DAMPING_FORMS:
            for bias in (False, True):
                yield cls, damping, bias


@pytest.mark.parametrize("cls,damping,bias", list(_cases()))
def test_phi_is_the_written_out_model_and_phi_dot_its_time_derivative(cls, damping, bias):
    reg = cls(damping, bias)
    expected_names = {"linear": ("lin",), "quadratic": ("d0",), "linear_quadratic": ("lin", "d0")}[damping]
    lin = "d1" if cls is RovSurgeRegressor else "d"
    assert reg.names == ("m",) + tuple(lin if x == "lin" else x for x in expected_names) + (("b",) if bias else ())
    theta = np.array([3.0, 0.7, 1.9, -0.4][:reg.q])
    # a smooth trajectory through v = 0 (the |v| kink is crossed only at an instant)
    a_f, b_f, v_f = (lambda t: np.cos(t) + 0.3), (lambda t: np.sin(2 * t) - 0.2), (lambda t: 0.8 * np.sin(t) + 0.5)
    for t in (0.1, 1.3, 2.9):
        a, b, v = np.array([a_f(t)]), np.array([b_f(t)]), np.array([v_f(t)])
        oracle = sum(th * TERMS[name](a[0], b[0], v[0]) for th, name in zip(theta, reg.names))
        assert reg.phi(a, b, v, np.zeros(1)) @ theta == pytest.approx([oracle], rel=1e-14, abs=1e-14)
        eps = 1e-6
        fd = (reg.phi(np.array([a_f(t + eps)]), np.array([b_f(t + eps)]), np.array([v_f(t + eps)]), np.zeros(1))
              - reg.phi(np.array([a_f(t - eps)]), np.array([b_f(t - eps)]), np.array([v_f(t - eps)]), np.zeros(1))
              ) / (2 * eps)
        dot = reg.phi_dot(a, b, v, np.zeros(1), np.array([-np.sin(t)]), np.array([2 * np.cos(2 * t)]),
                          np.array([0.8 * np.cos(t)]), np.zeros(1))
        np.testing.assert_allclose(dot, fd, rtol=1e-7, atol=1e-8)
        assert reg.inertia(theta, v, np.zeros(1))[0, 0] == pytest.approx(theta[0])   # the bias is no inertia


def test_default_forms_are_the_papers():
    a, b, v = np.array([0.3]), np.array([-1.2]), np.array([-0.7])
    np.testing.assert_array_equal(RovSurgeRegressor().phi(a, b, v, v), [[0.3, 0.7 * -1.2]])
    np.testing.assert_array_equal(NomotoRegressor().phi(a, b, v, v), [[0.3, -1.2]])
    assert RovSurgeRegressor().names == ("m", "d0") and NomotoRegressor().names == ("m", "d")


def test_a_form_is_validated():
    with pytest.raises(RegressorFormError, match="damping must be one of"):
        RovSurgeRegressor("cubic")
    with pytest.raises(RegressorFormError, match="bias must be"):
        NomotoRegressor("linear", bias="yes")


def test_plants_take_the_forms_and_the_paper_form_is_unchanged():
    x = np.array([0.0, 0.6, 1.5])
    base = RovSurgePlant(4.0, 1.0, 1.0)
    assert base.true_parameters == {"m": 4.0, "d0": 1.0, "T": 1.0}
    lin = RovSurgePlant(85.5, 0.0, 0.1, d1=77.6, b=-5.0)
    assert lin.accel_scalar(0.0, 0.6, 100.0) == pytest.approx((100.0 - 77.6 * 0.6 + 5.0) / 85.5)
    assert lin.acceleration(np.zeros(1), np.array([0.6]), np.array([100.0]))[0] == pytest.approx(
        lin.accel_scalar(0.0, 0.6, 100.0))
    # the float and the vector integrations agree for a form with extra terms too
    from marine_sim.models.plants import VehiclePlant
    np.testing.assert_allclose(lin.propagate(x, 50.0, 0.1), VehiclePlant.propagate(lin, x, 50.0, 0.1), rtol=1e-12)
    ship = NomotoShipPlant(4.0, 1.0, 1.0, d0=0.5, b=0.1)
    assert ship.accel_scalar(0.0, -0.4, 0.2) == pytest.approx((0.2 + 0.4 + 0.5 * 0.16 - 0.1) / 4.0)


def test_registry_form_keys_carry_names_truth_box_and_plant():
    veh = vehicles.get("rov_surge:linear+bias")
    assert veh.parameter_names == ("m", "d1", "b") == veh.spec().regressor.names
    assert veh.spec().name == veh.name == "rov_surge:linear+bias"
    plant = veh.plant(dict(veh.true_values, d1=77.6, b=-3.0, m=85.5))
    assert plant.d1 == 77.6 and plant.b == -3.0 and plant.d0 == 0.0
    assert vehicles.get("nomoto_ship:linear_quadratic").parameter_names == ("m", "d", "d0")
    assert "rov_surge:quadratic" not in vehicles.KEYS         # the kind's own form is its plain key
    with pytest.raises(vehicles.UnknownVehicleError, match="damping form"):
        vehicles.get("rov_surge:cubic")


def test_batch_core_refuses_a_form_it_does_not_implement():
    from marine_adaptive_control.core.batch import BatchController
    from marine_adaptive_control.runs.assembly import make_controller
    from marine_adaptive_control.runs.vehicle_settings import default_settings, resolve
    ctrl = make_controller(resolve(default_settings("rov_surge:linear")))
    with pytest.raises(ValueError, match="batch core implements"):
        BatchController.from_controllers([ctrl, ctrl])


def test_campaign_refuses_a_damping_form_with_the_reason(capsys, tmp_path):
    from marine_adaptive_control.cli import campaign
    with pytest.raises(SystemExit) as exc:
        campaign.main(["--example", "rov_speed", "--runs", "2", "--duration", "5", "--set", "vehicle=rov_surge:linear",
                       "--out", str(tmp_path / "c")])
    assert exc.value.code == 2
    assert "the batch core implements the paper's damping forms only" in capsys.readouterr().err


def test_true_value_ranges_follow_the_form():
    from marine_adaptive_control.runs.vehicle_settings import truth_ranges
    both = truth_ranges(vehicles.get("rov_surge:linear_quadratic+bias"))
    assert both["d1"].contains(0.0) and both["d0"].contains(0.0) and both["b"].contains(-5.0)
    assert not both["m"].contains(0.0)
    only = truth_ranges(vehicles.get("rov_surge:linear"))
    assert not only["d1"].contains(0.0) and only["d1"].contains(77.6)


def test_the_batch_core_reads_the_damping_law_from_the_regressor():
    """The batch core and its plant take the law from the regressor's data, not from the vehicle's key."""
    from marine_adaptive_control.core.batch import BATCH_DAMPING
    from marine_adaptive_control.runs.batch_runs import BATCH_VEHICLES
    assert RovSurgeRegressor().batch_damping == "quadratic" and NomotoRegressor().batch_damping == "linear"
    assert RovSurgeRegressor("linear").batch_damping is None          # a form the batch core does not run
    assert NomotoRegressor(bias=True).batch_damping is None
    assert set(BATCH_DAMPING) == {"quadratic", "linear"}
    assert BATCH_VEHICLES == ("rov_surge", "nomoto_ship")                # in registry order, as before
    assert set(BATCH_VEHICLES) == {k for k in vehicles.KEYS if vehicles.make_vehicle(k).regressor.batch_damping}
    assert vehicles.make_vehicle("vessel_3dof").regressor.batch_damping is None
