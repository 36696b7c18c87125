"""The paper's simulation examples (and the multi-DOF vehicle) built from :class:`~.settings.RunSettings`.

:func:`build` turns settings into (plant, controller, schedule); :func:`run` runs one closed loop;
:func:`summarize` computes the convergence figures the ``reproduce`` command reports. Numpy only.
"""

from __future__ import annotations

import math

import numpy as np

from marine_sim.models import ROV_6DOF_DEFAULTS, VESSEL_3DOF_DEFAULTS, NomotoShipPlant, Rov6DOFPlant, RovSurgePlant, Vessel3DOFPlant
from .core.controller import SampledController
from .core.laws import CascadedLaw, Gains
from .core.protection import ActuatorLimits, ParameterBounds
from .core.reference import ReferenceModel, SetpointSchedule
from .core.runner import rms, settling_time, simulate
from .core.vehicles import make_vehicle
from .settings import RunSettings, SettingsError

#: Paper defaults of the true plants (m = 4, d = 1, T = 1).
PLANT_DEFAULTS = {
    "rov_surge": {"m": 4.0, "d0": 1.0, "T": 1.0},
    "nomoto_ship": {"m": 4.0, "d": 1.0, "T": 1.0},
    "vessel_3dof": VESSEL_3DOF_DEFAULTS,
    "rov_6dof": ROV_6DOF_DEFAULTS,
}
TOLERANCES = (("5%", 0.05), ("2%", 0.02), ("1%", 0.01))


def true_values(settings: RunSettings) -> dict:
    """True plant parameters: the paper's (or the vessel's) defaults overridden by the settings."""
    base = dict(PLANT_DEFAULTS[settings.vehicle])
    base.update(settings.true_values)
    return base


def actuator_limits(settings: RunSettings) -> ActuatorLimits:
    p = make_vehicle(settings.vehicle).p
    lim = settings.limits
    return ActuatorLimits.make(p, _per(lim.u_min, p, "limits.u_min"), _per(lim.u_max, p, "limits.u_max"),
                               _per(lim.rate_max, p, "limits.rate_max"))


def make_plant(settings: RunSettings, values=None):
    """The simulated vehicle with its true parameters and physical actuator limits."""
    values = true_values(settings) if values is None else values
    kw = {"substeps": settings.substeps, "limits": actuator_limits(settings)}
    if settings.vehicle == "rov_surge":
        return RovSurgePlant(values["m"], values["d0"], values["T"], **kw)
    if settings.vehicle == "nomoto_ship":
        return NomotoShipPlant(values["m"], values["d"], values["T"], **kw)
    if settings.vehicle == "vessel_3dof":
        return Vessel3DOFPlant(**kw, **values)
    return Rov6DOFPlant(**kw, **values)


def _per(values, k, name):
    vals = list(values)
    if len(vals) == 1:
        return vals * k
    if len(vals) != k:
        raise SettingsError(f"{name}: expected 1 or {k} values, got {len(vals)}")
    return vals


def make_controller(settings: RunSettings, law_name=None) -> SampledController:
    """The sampled controller for ``settings`` (``law_name`` overrides ``settings.law``)."""
    veh = make_vehicle(settings.vehicle)
    n, p, q = veh.n, veh.p, veh.regressor.q
    g = settings.gains
    law_name = law_name or settings.law
    gains = Gains.make(n, p, q, np.diag(_per(g.k, n, "gains.k")), np.diag(_per(g.k_u, p, "gains.k_u")),
                       np.diag(_per(g.gamma, q, "gains.gamma")), _per(g.alpha, p, "gains.alpha"), g.lam)
    truth = true_values(settings)
    law = CascadedLaw(veh, gains, mode=settings.mode, adaptive=(law_name != "known"),
                      actuator_model=(law_name != "negligible_actuator"),
                      sample_time=settings.sample_time, hold_correction=settings.hold_compensation)
    r = settings.reference
    ref = ReferenceModel(n, r.omega, r.zeta, _per(r.rate_limit, n, "reference.rate_limit"),
                         _per(r.lower, n, "reference.lower"), _per(r.upper, n, "reference.upper"),
                         settings.sample_time, angular=veh.kinematics.angular if settings.mode == "position" else None)
    if law_name == "known":
        theta0 = [truth[k] for k in veh.parameter_names]
        T0 = [truth[k] for k in veh.time_constant_names]
    else:
        init = initial_estimates(settings)
        theta0 = [init[k] for k in veh.parameter_names]
        T0 = [init[k] for k in veh.time_constant_names]
    a = settings.adaptation
    bounds = ParameterBounds.make(q, p, _per(a.theta_min, q, "adaptation.theta_min"),
                                  _per(a.theta_max, q, "adaptation.theta_max"),
                                  _per(a.T_min, p, "adaptation.T_min"), _per(a.T_max, p, "adaptation.T_max"))
    return SampledController(law, ref, theta0, T0, limits=actuator_limits(settings), bounds=bounds,
                             freeze_on_saturation=a.freeze_on_saturation, dead_zone=a.dead_zone,
                             excitation_threshold=a.excitation_threshold)


def initial_estimates(settings: RunSettings) -> dict:
    """Initial θ̂, T̂: the settings' values; a missing one defaults to half the true value."""
    veh = make_vehicle(settings.vehicle)
    truth = true_values(settings)
    return {k: settings.initial_estimates.get(k, 0.5 * truth[k])
            for k in veh.parameter_names + veh.time_constant_names}


def make_schedule(settings: RunSettings) -> SetpointSchedule:
    r = settings.reference
    n = make_vehicle(settings.vehicle).n
    vals = np.array(r.schedule_values, float).reshape(len(r.schedule_times), n)
    return SetpointSchedule(r.schedule_times, vals, r.repeat_period or None)


def run(settings: RunSettings, law_name=None, progress=None):
    """Run one closed loop; returns the :class:`~.core.runner.SampleLog`."""
    plant = make_plant(settings)
    ctrl = make_controller(settings, law_name)
    noise = {k: getattr(settings.noise, k) for k in ("v", "v_dot", "eta", "u")}
    rng = np.random.default_rng(settings.seed)
    return simulate(plant, ctrl, make_schedule(settings), settings.duration_s, noise_std=noise, rng=rng,
                    progress=progress)


def summarize_log(settings: RunSettings, log) -> dict:
    """Convergence figures of one run (JSON-ready)."""
    veh = make_vehicle(settings.vehicle)
    truth = true_values(settings)
    t = log["t"]
    names = list(veh.parameter_names) + list(veh.time_constant_names)
    est = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1)
    finite = bool(np.all(np.isfinite(est))) and bool(np.all(np.isfinite(log["u_c"])))
    completed = bool(len(t)) and bool(abs(t[-1] - settings.duration_s) < 0.5 * settings.sample_time)
    per_param = {}
    for j, name in enumerate(names):
        per_param[name] = {label: settling_time(t, est[:, j], truth[name], tol) for label, tol in TOLERANCES}
    every = {}
    for label, _ in TOLERANCES:
        times = [per_param[nm][label] for nm in names]
        every[label] = None if any(x is None for x in times) else max(times)
    half = t >= t[-1] / 2.0
    err = log["eta_tilde"] if settings.mode == "position" else log["error"]
    return {
        "completed": completed,
        "stable": completed and finite,
        "final_estimates": {nm: float(est[-1, j]) for j, nm in enumerate(names)},
        "settling_time_s": every,
        "settling_time_per_estimate_s": per_param,
        "rms_tracking_error": rms(err[half]),
        "rms_tracking_error_name": "eta_tilde" if settings.mode == "position" else "v_tilde",
        "rms_actuator_error": rms(log["u_tilde"][half]),
        "max_abs_u": float(np.max(np.abs(log["u"]))),
        "max_abs_u_c": float(np.max(np.abs(log["u_c"]))),
    }


def reference_bounds(settings: RunSettings) -> dict:
    """The guaranteed bounds of the desired trajectory (see :mod:`.core.reference`)."""
    ctrl = make_controller(settings)
    rate, acc = ctrl.reference.bounds()
    r = settings.reference
    vals = np.array(r.schedule_values, float).reshape(len(r.schedule_times), -1)
    lo = np.maximum(vals.min(axis=0), _per(r.lower, vals.shape[1], "reference.lower"))
    hi = np.minimum(vals.max(axis=0), _per(r.upper, vals.shape[1], "reference.upper"))
    return {"setpoint_min": lo.tolist(), "setpoint_max": hi.tolist(),
            "max_rate": rate.tolist(), "max_second_derivative": acc.tolist()}


def summarize(settings: RunSettings, progress=None) -> tuple:
    """Run the adaptive law and the Remark 2/3 baseline; returns (summary dict, adaptive log, baseline log)."""
    log = run(settings, progress=progress)
    base_log = run(settings, law_name="negligible_actuator")
    main = summarize_log(settings, log)
    base = summarize_log(settings, base_log)
    ratio = (base["rms_tracking_error"] / main["rms_tracking_error"]
             if main["rms_tracking_error"] > 0 and math.isfinite(base["rms_tracking_error"]) else None)
    summary = {
        "example": settings.example,
        "vehicle": settings.vehicle,
        "mode": settings.mode,
        "true_values": true_values(settings),
        "initial_estimates": initial_estimates(settings),
        **main,
        "reference_bounds": reference_bounds(settings),
        "baseline": {
            "law": "negligible_actuator (Remark 2)" if settings.mode == "velocity" else
                   "negligible_actuator (Remark 3)",
            "stable": base["stable"],
            "rms_tracking_error": base["rms_tracking_error"],
            "rms_actuator_error": base["rms_actuator_error"],
            "final_estimates": base["final_estimates"],
            "rms_tracking_error_ratio_baseline_over_adaptive": ratio,
        },
    }
    return summary, log, base_log


def drift_run(settings: RunSettings, *, protected: bool = True, duration_s: float = 3600.0,
              setpoint=None, disturbance_amplitude=None, disturbance_period_s: float = 25.0):
    """Parameter-drift experiment: a constant (not exciting) set-point and a bounded disturbance.

    τ_ext(t) = A (0.5 + sin(2πt/P) + 0.5 sin(2πt/(0.292 P))) on every DOF, |τ_ext| ≤ 2A. With
    ``protected=False`` the limits, projection and excitation gate are removed (the paper's plain
    law), the control case. Returns the :class:`~.core.runner.SampleLog`.
    """
    from .core.reference import SetpointSchedule

    s = settings.replace(duration_s=duration_s)
    if not protected:
        s = s.replace(limits=type(s.limits)(), adaptation=type(s.adaptation)())
    n = make_vehicle(s.vehicle).n
    if setpoint is None:
        setpoint = np.array(s.reference.schedule_values, float).reshape(-1, n).max(axis=0) * 0.75
    if disturbance_amplitude is None:   # a tenth of the force that holds the set-point, roughly
        disturbance_amplitude = 0.1 * float(np.max(np.abs(make_controller(s).law.vehicle.B).sum(axis=1)))
    amp = float(disturbance_amplitude)
    w1, w2 = 2 * math.pi / disturbance_period_s, 2 * math.pi / (0.292 * disturbance_period_s)

    def tau(t):
        return np.full(n, amp * (0.5 + math.sin(w1 * t) + 0.5 * math.sin(w2 * t)))

    return simulate(make_plant(s), make_controller(s), SetpointSchedule([0.0], [np.asarray(setpoint, float)]),
                    duration_s, disturbance=tau)
