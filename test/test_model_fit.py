"""The model fit says when a vehicle does not fit its kind: a linear-damping USV hull (Otter class, Fossen's
PythonVehicleSimulator: 85.5 kg with added mass, 77.6 N s/m, propeller lag 0.1 s, thrust −133 … 239 N) under the
quadratic rov_surge kind leaves over a tenth of its thrust unexplained and its best θ swings between windows; the
linear form on the same hull fits, and the adaptive law converges to it; the shipped examples fit.
"""

from pathlib import Path

import numpy as np
import pytest

from marine_adaptive_control.core.model_fit import (
    DOES_NOT_FIT,
    FITS,
    NOT_EXCITED,
    ModelFitConfig,
    ModelFitMonitor,
    fit_series,
    residual,
    rows,
)
from marine_adaptive_control.core.regressors import RovSurgeRegressor
from marine_adaptive_control.core.runner import simulate
from marine_adaptive_control.runs.analysis import model_fit_summary, summarize_log
from marine_adaptive_control.runs.assembly import make_controller, make_schedule, run
from marine_adaptive_control.runs.commissioning import commission, load_description
from marine_adaptive_control.runs.settings import from_mapping, load_yaml, to_mapping
from marine_adaptive_control.runs.vehicle_settings import resolve
from marine_sim.models import NomotoShipPlant, RovSurgePlant

pytestmark = pytest.mark.offline

REPO = Path(__file__).resolve().parents[1]
USV = {"m": 85.5, "d1": 77.6, "T": 0.1}


def _usv_run(vehicle):
    """The commissioned USV settings (config/commissioning/usv_surge.yaml) with ``vehicle``'s regressor, from a
    start twice the mass and half the damping, on the linear-damping hull; (resolved settings, log).
    """
    base = to_mapping(commission(load_description(REPO / "config" / "commissioning" / "usv_surge.yaml")).settings)
    damping = "d1" if "linear" in vehicle else "d0"
    base.update(vehicle=vehicle, true_values={"m": USV["m"], damping: USV["d1"], "T": USV["T"]},
                initial_estimates={"m": 2 * USV["m"], damping: USV["d1"] / 2, "T": 2 * USV["T"]})
    r = resolve(from_mapping(base))
    assert r.limits.lower[0] == -133.0 and r.limits.upper[0] == 239.0      # the vessel's own units [N]
    plant = RovSurgePlant(USV["m"], 0.0, USV["T"], d1=USV["d1"], limits=r.limits)
    return r, simulate(plant, make_controller(r), make_schedule(r), r.settings.duration_s)


def test_quadratic_kind_on_a_linear_damping_hull_does_not_fit_and_its_best_theta_swings():
    r, log = _usv_run("rov_surge")
    fit = model_fit_summary(r, log)
    assert fit["status"] == DOES_NOT_FIT
    assert 0.20 < fit["best_residual"] < 0.35                       # measured 0.27
    assert fit["windows"]["judged"] >= 3
    assert fit["theta_swing"]["d0"] > 0.3                           # measured 0.74: d0* 129 … 227
    est = log["theta_hat"][log["t"] >= 8.0]
    assert np.ptp(est[:, 0]) > 0.5 * USV["m"]                       # and m̂ swings (measured 24 … 206)


def test_linear_form_on_the_same_hull_fits_and_converges_within_five_percent():
    r, log = _usv_run("rov_surge:linear")
    fit = model_fit_summary(r, log)
    assert fit["status"] == FITS and fit["best_residual"] < 1e-6
    assert fit["best_theta"] == pytest.approx({"m": USV["m"], "d1": USV["d1"]}, rel=1e-9)
    assert fit["theta_swing"]["m"] < 1e-6 and fit["theta_swing"]["d1"] < 1e-6
    final = dict(zip(("m", "d1"), log["theta_hat"][-1])) | {"T": log["T_hat"][-1, 0]}
    assert final == pytest.approx(USV, rel=0.05)
    assert summarize_log(r, log)["model_fit"]["status"] == FITS


@pytest.mark.parametrize("config", ["rov_speed.yaml", "ship_heading.yaml", "vessel_velocity.yaml"])
def test_shipped_examples_fit_their_kind(config):
    s = load_yaml(REPO / "config" / config)
    fit = summarize_log(s, run(s))["model_fit"]
    assert fit["status"] == FITS and fit["best_residual"] < 1e-9
    assert fit["residual_estimate"] < ModelFitConfig.threshold
    assert fit["windows"]["judged"] >= 3


def _open_loop(plant, n=400, h=0.1, seed=1):
    rng = np.random.default_rng(seed)
    x, out = plant.initial_state(), []
    for k in range(n):
        u_c = 3.0 * np.sin(0.05 * k) + rng.normal(0.0, 0.5)
        eta, v, v_dot, u = plant.measure(x)
        out.append((k * h, eta, v, v_dot, u))
        x = plant.propagate(x, [u_c], h)
    return [np.array(a) for a in zip(*out)]


def test_bias_form_recovers_a_constant_force_the_plain_form_cannot():
    t, eta, v, v_dot, u = _open_loop(RovSurgePlant(4.0, 1.0, 1.0, b=-0.8))
    cfg = ModelFitConfig(window_s=10.0)
    with_bias = fit_series(RovSurgeRegressor("quadratic", bias=True), np.eye(1), t, eta, v, v_dot, u, config=cfg)
    assert with_bias["best_theta"] == pytest.approx({"m": 4.0, "d0": 1.0, "b": -0.8}, rel=1e-9)
    plain = fit_series(RovSurgeRegressor(), np.eye(1), t, eta, v, v_dot, u, config=cfg)
    assert plain["status"] == DOES_NOT_FIT and plain["best_residual"] > 0.1


def test_monitor_over_one_window_is_the_series_fit_and_at_rest_is_not_excited():
    t, eta, v, v_dot, u = _open_loop(RovSurgePlant(4.0, 0.0, 1.0, d1=2.0))
    reg, theta = RovSurgeRegressor(), np.array([3.0, 1.5])
    mon = ModelFitMonitor(reg, np.eye(1), 0.1, ModelFitConfig(window_s=40.0))
    for k in range(len(t)):
        mon.update(eta[k], v[k], v_dot[k], u[k], theta)
    mon.update(eta[0], v[0], None, u[0], theta)                    # a tick without v̇ is skipped
    s = mon.summary()
    P, tau = rows(reg, np.eye(1), eta, v, v_dot, u)
    series = fit_series(reg, np.eye(1), t, eta, v, v_dot, u, config=ModelFitConfig(window_s=40.0))
    assert s["samples"] == 400 and s["best_residual"] == pytest.approx(series["best_residual"], rel=1e-9)
    assert s["residual_estimate"] == pytest.approx(residual(P, tau, theta), rel=1e-12)
    assert s["status"] == DOES_NOT_FIT                                # quadratic kind, linear plant
    rest = ModelFitMonitor(reg, np.eye(1), 0.1)
    for _ in range(5):
        rest.update([0.0], [0.0], [0.0], [0.0], theta)
    assert rest.summary()["status"] == NOT_EXCITED
    with pytest.raises(ValueError):
        ModelFitConfig(threshold=1.5)


def test_diagnostics_warn_when_the_vehicle_does_not_fit_and_a_missing_accel_uses_the_difference_of_v():
    from marine_adaptive_control.core.model_fit import diagnostics
    from marine_adaptive_control.core.supervisor import LEVEL_OK, LEVEL_WARN
    t, eta, v, v_dot, u = _open_loop(RovSurgePlant(4.0, 0.0, 1.0, d1=2.0))
    for reg, level in ((RovSurgeRegressor(), LEVEL_WARN), (RovSurgeRegressor("linear"), LEVEL_OK)):
        mon = ModelFitMonitor(reg, np.eye(1), 0.1)
        for k in range(len(t)):
            mon.update(eta[k], v[k], None, u[k], [4.0, 2.0])      # no acceleration sample
        (what, lev, message, values), = diagnostics(mon)
        assert what == "model fit" and lev == level, message
        assert values["samples"] == str(len(t) - 1)
    assert float(values["best residual"]) < 0.02                   # the difference of v, not the model's v̇


def _ship_run(vehicle, gamma_b=1.0):
    """The shipped ship_heading settings with ``vehicle``'s regressor on a Nomoto ship with a constant rudder
    offset b = 0.1 (m ṙ + d r + b = δ), from half the truth; a bias form gets b̂(0) = 0, box ±1, Γ_b = ``gamma_b``.
    """
    m = to_mapping(load_yaml(REPO / "config" / "ship_heading.yaml"))
    bias = vehicle.endswith("+bias")
    m["vehicle"] = vehicle
    m["true_values"] = {"m": 4.0, "d": 1.0, "T": 1.0, **({"b": 0.1} if bias else {})}
    m["initial_estimates"] = {"m": 2.0, "d": 0.5, "T": 0.5, **({"b": 0.0} if bias else {})}
    if bias:
        m["adaptation"] = dict(m["adaptation"], theta_min=list(m["adaptation"]["theta_min"]) + [-1.0],
                               theta_max=list(m["adaptation"]["theta_max"]) + [1.0])
        m["gains"] = dict(m["gains"], gamma=list(m["gains"]["gamma"]) + [gamma_b])
    r = resolve(from_mapping(m))
    log = simulate(NomotoShipPlant(4.0, 1.0, 1.0, b=0.1, limits=r.limits), make_controller(r), make_schedule(r),
                   r.settings.duration_s)
    return r, log


def test_a_rudder_offset_does_not_fit_the_plain_nomoto_kind_and_the_bias_form_learns_it():
    r, log = _ship_run("nomoto_ship")
    fit = model_fit_summary(r, log)
    assert fit["status"] == DOES_NOT_FIT and fit["best_residual"] > 0.5       # measured 0.88
    assert abs(log["theta_hat"][-1, 0] - 4.0) > 1.0                          # m̂ driven off (measured 10.8)
    r, log = _ship_run("nomoto_ship:linear+bias")
    fit = model_fit_summary(r, log)
    assert fit["status"] == FITS and fit["best_residual"] < 1e-9
    final = dict(zip(("m", "d", "b"), log["theta_hat"][-1])) | {"T": log["T_hat"][-1, 0]}
    assert final == pytest.approx({"m": 4.0, "d": 1.0, "b": 0.1, "T": 1.0}, rel=0.05)   # measured within 0.1 %
