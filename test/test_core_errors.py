"""Bad input to the core raises a clear, specific exception (and never returns NaN)."""

import math

import numpy as np
import pytest

from marine_adaptive_control.core.controller import SampledController
from marine_adaptive_control.core.errors import CoreError, GainError, NonFiniteError, RankError, ShapeError
from marine_adaptive_control.core.kinematics import Planar3DOF
from marine_adaptive_control.core.laws import CascadedLaw, Gains
from marine_adaptive_control.core.reference import ReferenceModel, SetpointSchedule
from marine_adaptive_control.core.regressors import Vessel3DOFRegressor
from marine_adaptive_control.core.vehicles import VehicleSpec
from marine_adaptive_control.runs.settings import SettingsError, from_mapping
from marine_adaptive_control.vehicles import make_vehicle
from marine_sim.models import PlantParameterError, RovSurgePlant

pytestmark = pytest.mark.offline


def rov_law(**kw):
    veh = make_vehicle("rov_surge")
    kw.setdefault("mode", "velocity")
    return CascadedLaw(veh, Gains.make(1, 1, 2, 1.0, 2.0, np.eye(2), 1.0), **kw)


GOOD = dict(theta_hat=[4.0, 1.0], T_hat=[1.0], eta=[0.0], v=[1.0], v_dot=[0.0], u=[1.0],
            ref=([1.0], [0.0], [0.0]))


def call(law, **changes):
    a = dict(GOOD, **changes)
    return law.evaluate(a["theta_hat"], a["T_hat"], a["eta"], a["v"], a["v_dot"], a["u"], a["ref"])


def test_good_input_gives_finite_command():
    out = call(rov_law(sample_time=0.1))
    assert np.all(np.isfinite(out.u_c))


@pytest.mark.parametrize("field", ["theta_hat", "T_hat", "eta", "v", "v_dot", "u"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_are_refused(field, bad):
    value = list(GOOD[field])
    value[0] = bad
    with pytest.raises(NonFiniteError, match=field):
        call(rov_law(), **{field: value})


def test_non_finite_reference_is_refused():
    with pytest.raises(NonFiniteError, match=r"reference\[1\]"):
        call(rov_law(), ref=([1.0], [math.nan], [0.0]))


@pytest.mark.parametrize("field,value", [("v", [1.0, 2.0]), ("theta_hat", [1.0]), ("u", [[1.0]]),
                                         ("eta", "abc"), ("T_hat", [])])
def test_wrong_shapes_are_refused(field, value):
    with pytest.raises(ShapeError, match=field):
        call(rov_law(), **{field: value})


def test_short_reference_is_refused():
    with pytest.raises(ShapeError, match="derivatives"):
        call(rov_law(), ref=([1.0], [0.0]))


def test_rank_deficient_input_matrix():
    B = np.array([[1.0, 1.0, 0.0, 0.0], [2.0, 2.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    with pytest.raises(RankError, match="full row rank"):
        VehicleSpec("bad", Vessel3DOFRegressor(), Planar3DOF(), B, ("u", "v", "r"), tuple("abcd"), tuple("ABCD"))
    with pytest.raises(RankError, match="at least as many actuators"):
        VehicleSpec("bad", Vessel3DOFRegressor(), Planar3DOF(), np.eye(3)[:, :2], ("u", "v", "r"), ("a", "b"),
                    ("A", "B"))
    assert issubclass(RankError, ValueError) and issubclass(RankError, CoreError)


@pytest.mark.parametrize("kw,match", [
    (dict(K_u=0.0), "K_u"), (dict(K_u=-1.0), "K_u"), (dict(Gamma=np.diag([1.0, 0.0])), "Gamma"),
    (dict(Gamma=np.array([[1.0, 2.0], [0.0, 1.0]])), "symmetric"), (dict(alpha=0.0), "alpha"),
    (dict(K=-0.1), "K"), (dict(lam=0.0), "lambda"), (dict(alpha=math.nan), "alpha"),
])
def test_bad_gains(kw, match):
    args = dict(K=1.0, K_u=2.0, Gamma=np.eye(2), alpha=1.0, lam=1.0)
    args.update(kw)
    with pytest.raises((GainError, NonFiniteError), match=match):
        Gains.make(1, 1, 2, **args)


def test_zero_outer_gain_is_allowed():
    Gains.make(1, 1, 2, K=0.0, K_u=1.0, Gamma=np.eye(2), alpha=1.0)  # K_v ≥ 0 in (12)/(19)


def test_bad_time_constants_and_sample_time():
    with pytest.raises(PlantParameterError, match="T"):
        RovSurgePlant(4.0, 1.0, 0.0)
    with pytest.raises(GainError, match="sample_time"):
        rov_law(sample_time=0.0)
    law = rov_law(sample_time=0.1)
    ref = ReferenceModel(1, 1.0, 1.0, 0.5, -np.inf, np.inf, 0.1)
    with pytest.raises(GainError, match="T_hat"):
        SampledController(law, ref, [4.0, 1.0], [-0.5])
    with pytest.raises(ValueError, match="mode"):
        rov_law(mode="speed")


def test_reference_model_bad_settings():
    with pytest.raises(GainError, match="zeta"):
        ReferenceModel(1, 1.0, 0.5, 0.5, -1, 1, 0.1)
    with pytest.raises(GainError, match="omega"):
        ReferenceModel(1, 0.0, 1.0, 0.5, -1, 1, 0.1)
    with pytest.raises(ShapeError, match="lower"):
        ReferenceModel(1, 1.0, 1.0, 0.5, 2, 1, 0.1)
    with pytest.raises(ShapeError, match="increasing"):
        SetpointSchedule([0.0, 0.0], [1.0, 2.0])
    with pytest.raises(NonFiniteError):
        SetpointSchedule([0.0, 1.0], [1.0, math.nan])


def test_sampled_controller_refuses_bad_measurements_without_changing_state():
    law = rov_law(sample_time=0.1)
    c = SampledController(law, ReferenceModel(1, 1.0, 1.0, 0.5, -np.inf, np.inf, 0.1), [2.0, 0.5], [0.4])
    c.step([0.0], [0.5], [0.0], [0.0], [1.0])
    before = (c.theta_hat.copy(), c.T_hat.copy(), c.reference.z.copy())
    for bad in ([math.nan], [math.inf]):
        with pytest.raises(NonFiniteError):
            c.step([0.0], bad, [0.0], [0.0], [1.0])
        with pytest.raises(NonFiniteError):
            c.step([0.0], [0.5], [0.0], [0.0], bad)
    assert np.array_equal(before[0], c.theta_hat) and np.array_equal(before[1], c.T_hat)
    assert np.array_equal(before[2], c.reference.z)


@pytest.mark.parametrize("data,match", [
    ({"vehicle": "submarine"}, "vehicle"),
    ({"sample_rate_hz": -1.0}, "sample_rate_hz"),
    ({"sample_rate_hz": "fast"}, "sample_rate_hz"),
    ({"gains": {"k_u": [0.0]}}, "gains.k_u"),
    ({"gains": {"speed": 1}}, "gains.speed"),
    ({"true_values": {"mass": 4.0}}, "true_values.mass"),
    ({"true_values": {"T": -1.0}}, "time constant"),
    ({"initial_estimates": {"m": math.nan}}, "initial_estimates.m"),
    ({"reference": {"schedule_times": [0.0, 1.0], "schedule_values": [1.0]}}, "schedule_values"),
    ({"hold_compensation": "yes"}, "hold_compensation"),
    ({"colour": "red"}, "colour"),
])
def test_settings_errors_name_the_setting(data, match):
    with pytest.raises(SettingsError, match=match):
        from_mapping(data)
