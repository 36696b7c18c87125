"""Analysis: the convergence figures of runs — what ``reproduce`` and the log report print.

Each example's registry entry names its summary kind (:data:`.example_registry.SUMMARY_KINDS`), and
:data:`SUMMARIES` holds the function of each:

* ``estimates``: :func:`summarize_log` reduces one :class:`~..core.runner.SampleLog` to settling times, final
  estimates and RMS errors; :func:`summarize` runs the adaptive law and the Remark 2/3 baseline and compares them;
* ``thrusters_and_pose``: :func:`summarize_pose_log` reduces one run to every T̂ against its T over time and the
  second half's position error e_p = ‖(x, y, z) − (x, y, z)_d‖ [m] and attitude error e_a = ‖wrap(Θ − Θ_d)‖
  [deg] (Θ = (φ, θ, ψ), η_d the reference model's output); :func:`summarize_thrusters_and_pose` runs the adaptive
  law, the known-parameter law and the vehicle's PID baseline and judges them against the vehicle's targets.

:func:`drift_run` is the parameter-drift experiment. Runs are assembled by :mod:`.assembly`. Numpy only.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace

import numpy as np

from ..core import actuator_health
from ..core.learning_status import LearningMonitorConfig, summarize_series
from ..core.model_fit import ModelFitConfig, fit_series
from ..core.reference import SetpointSchedule
from ..core.runner import rms, settling_time, simulate
from ..core.stability import gain_violations
from ..vehicles import get
from .assembly import estimator_config, make_controller, make_plant, run, settings_estimator
from .settings import RunSettings
from .vehicle_settings import resolve

TOLERANCES = (("5%", 0.05), ("2%", 0.02), ("1%", 0.01))


def summarize_log(settings: RunSettings, log) -> dict:
    """Convergence figures of one run (JSON-ready)."""
    r = resolve(settings)
    settings = r.settings
    truth = r.true_values
    t = log["t"]
    names = list(r.vehicle.estimate_names)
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
    err_true = true_tracking_error(r.vehicle.spec(), settings.mode, log)
    return {
        "completed": completed,
        "stable": completed and finite,
        "final_estimates": {nm: float(est[-1, j]) for j, nm in enumerate(names)},
        "settling_time_s": every,
        "settling_time_per_estimate_s": per_param,
        "rms_tracking_error": rms(err[half]),
        "rms_tracking_error_name": "eta_tilde" if settings.mode == "position" else "v_tilde",
        "rms_tracking_error_true": rms(err_true[half]),
        "rms_actuator_error": rms(log["u_tilde"][half]),
        "max_abs_u": float(np.max(np.abs(log["u"]))),
        "max_abs_u_c": float(np.max(np.abs(log["u_c"]))),
        "learning": learning_summary(settings, log),
        "model_fit": model_fit_summary(r, log),
        "actuator_health": actuator_health_summary(r, log),
    }


def health_config(resolved) -> actuator_health.ActuatorHealthConfig:
    """The actuator health monitor's configuration of a run: the plant's time constants (before any fault) are
    the commissioned ones.
    """
    v = resolved.vehicle
    return actuator_health.ActuatorHealthConfig(resolved.sample_time,
                                                tuple(resolved.true_values[k] for k in v.time_constant_names))


def health_monitor(resolved, ctrl=None) -> actuator_health.ActuatorHealthMonitor:
    """A health monitor for a run's vehicle (the rate limits of ``ctrl`` when given)."""
    spec = resolved.vehicle.spec()
    rate = None if ctrl is None else ctrl.limits.rate
    return actuator_health.ActuatorHealthMonitor(health_config(resolved), spec.regressor, spec.B, rate=rate)


def fault_onsets(settings, names) -> list:
    """``(t, actuator name, kind)`` of each scheduled actuator fault (``lag_step``, ``thrust_loss``)."""
    return [(e.start_s, names[e.target], e.kind) for e in settings.faults.events
            if e.kind in ("lag_step", "thrust_loss") and e.target < len(names)]


def actuator_health_summary(resolved, log):
    """The actuator health monitor run over the log (:mod:`..core.actuator_health`), with the detection time of
    each scheduled actuator fault and the false alarms before the first; None for a log without (u_c, u, η, v).

    The log holds the plant's true η, v and u (not the measurements), and no σ of ln T̂: offline, the monitor's
    channels see the vehicle without sensor noise (the on-line monitor of the controller node, and
    ``health_run``, see the measurements).
    """
    try:
        fields = [np.asarray(log[k], float) for k in ("u_c", "u", "eta", "v", "theta_hat", "T_hat")]
    except KeyError:
        return None
    names = list(resolved.vehicle.actuator_names)
    mon = health_monitor(resolved)
    for row in zip(*fields):
        mon.update(*row)
    out = mon.summary(names)
    onsets = fault_onsets(resolved.settings, names)
    out["detections"] = actuator_health.detection_times(out, onsets)
    out["false_alarms"] = actuator_health.false_alarms(out, onsets)
    out["signals"] = "logged plant state (no sensor noise)"
    return out


def health_run(settings, sensors=None) -> tuple:
    """One run with the actuator health monitor fed on line, each step, what the controller read (the measured
    u, η, v), the command it sent, θ̂, T̂ and the identifier's variance of ln T̂. Returns (the monitor's summary
    with ``detections`` and ``false_alarms``, the log).
    """
    r = resolve(settings)
    names = list(r.vehicle.actuator_names)
    box = {}

    def hook(ctrl):
        mon = box["monitor"] = health_monitor(r, ctrl)
        step = ctrl.step

        def observed(eta, v, v_dot, u, sp):
            theta, T = ctrl.theta_hat.copy(), ctrl.T_hat.copy()
            out = step(eta, v, v_dot, u, sp)
            P = None if ctrl.identifier_state is None else ctrl.identifier_state.P
            mon.update(out.u_c, u, eta, v, theta, T, P)
            return out
        ctrl.step = observed

    log = run(settings, sensors=sensors, controller_hook=hook)
    out = box["monitor"].summary(names)
    onsets = fault_onsets(r.settings, names)
    out["detections"] = actuator_health.detection_times(out, onsets)
    out["false_alarms"] = actuator_health.false_alarms(out, onsets)
    out["signals"] = f"measured ({sensors or 'ideal'} sensors)"
    return out, log


def model_fit_window(duration_s: float, sample_time: float) -> float:
    """The model-fit window of a run: a quarter of it, between 10 samples and 60 s (:mod:`..core.model_fit`)."""
    return max(10.0 * sample_time, min(ModelFitConfig.window_s, duration_s / 4.0))


def model_fit_summary(resolved, log):
    """How much of the actuator force the vehicle's kind leaves unexplained: :func:`~..core.model_fit.fit_series`
    of the log's (η, v, v̇, u) and θ̂, or None for a log without them. A recorded log whose ``v_dot_recorded`` is
    not true at every sample (no accel sample there: its v̇ is a placeholder) has v̇ from the central difference
    of v.
    """
    try:
        fields = [log[k] for k in ("t", "eta", "v", "v_dot", "u", "theta_hat")]
    except KeyError:
        return None
    if not len(fields[0]):
        return None
    try:
        recorded = bool(np.all(log["v_dot_recorded"]))   # a recorded log short of accel samples: v̇ from v
    except KeyError:
        recorded = True
    if not recorded and len(fields[0]) > 1:
        fields[3] = np.gradient(np.asarray(fields[2], float), np.asarray(fields[0], float), axis=0)
    spec = resolved.vehicle.spec()
    config = ModelFitConfig(window_s=model_fit_window(resolved.settings.duration_s, resolved.sample_time))
    return fit_series(spec.regressor, spec.B, *fields[:5], theta_hat=fields[5], config=config)


def learning_summary(settings: RunSettings, log):
    """Whether the run learned: :func:`~..core.learning_status.summarize_series` of the log's per-step status codes
    (``learning``, ``reference_moving``), or None for a log without them.
    """
    try:
        codes, moving = log["learning"], log["reference_moving"]
    except KeyError:
        return None
    return summarize_series(codes, moving, LearningMonitorConfig(settings.sample_time), t=log["t"])


def true_tracking_error(vehicle, mode, log) -> np.ndarray:
    """Tracking error (N, n) of the plant's true state (η − η_d or v − v_d).

    ``error`` in the log is the controller's, computed from the measurements.
    """
    if mode == "position":
        kin = vehicle.kinematics
        return np.array([kin.position_error(e, d) for e, d in zip(log["eta"], log["x_d"])]).reshape(len(log["eta"]), -1)
    return log["v"] - log["x_d"]


def reference_bounds(settings: RunSettings) -> dict:
    """The guaranteed bounds of the desired trajectory (see :mod:`..core.reference`)."""
    r = resolve(settings)
    ctrl = make_controller(r)
    rate, acc = ctrl.reference.bounds()
    vals = r.schedule_values
    lo = np.maximum(vals.min(axis=0), r.per["reference.lower"])
    hi = np.minimum(vals.max(axis=0), r.per["reference.upper"])
    return {"setpoint_min": lo.tolist(), "setpoint_max": hi.tolist(),
            "max_rate": rate.tolist(), "max_second_derivative": acc.tolist()}


def summarize(settings: RunSettings, progress=None, sensors=None) -> tuple:
    """Run the adaptive law and the Remark 2/3 baseline under the same sensors.

    ``sensors`` is a profile name (see :func:`.assembly.make_sensors`) or a suite. Returns (summary
    dict, adaptive log, baseline log).
    """
    resolved = resolve(settings)
    settings = resolved.settings
    log = run(resolved, progress=progress, sensors=sensors)
    base_log = run(resolved, law_name="negligible_actuator", sensors=sensors)
    main = summarize_log(resolved, log)
    base = summarize_log(resolved, base_log)
    ratio = (base["rms_tracking_error"] / main["rms_tracking_error"]
             if main["rms_tracking_error"] > 0 and math.isfinite(base["rms_tracking_error"]) else None)
    ratio_true = (base["rms_tracking_error_true"] / main["rms_tracking_error_true"]
                  if main["rms_tracking_error_true"] > 0 and math.isfinite(base["rms_tracking_error_true"])
                  else None)
    summary = {
        "example": settings.example,
        "vehicle": settings.vehicle,
        "sensors": sensors if isinstance(sensors, str) else getattr(sensors, "name", "ideal"),
        "mode": settings.mode,
        "true_values": dict(resolved.true_values),
        "initial_estimates": dict(resolved.initial_estimates),
        **main,
        "reference_bounds": reference_bounds(resolved),
        "baseline": {
            "law": "negligible_actuator (Remark 2)" if settings.mode == "velocity" else
                   "negligible_actuator (Remark 3)",
            "stable": base["stable"],
            "rms_tracking_error": base["rms_tracking_error"],
            "rms_tracking_error_true": base["rms_tracking_error_true"],
            "rms_actuator_error": base["rms_actuator_error"],
            "final_estimates": base["final_estimates"],
            "rms_tracking_error_ratio_baseline_over_adaptive": ratio,
            "rms_tracking_error_true_ratio_baseline_over_adaptive": ratio_true,
        },
    }
    return summary, log, base_log


def drift_run(settings: RunSettings, *, protected: bool = True, duration_s: float = 3600.0,
              setpoint=None, disturbance_amplitude=None, disturbance_period_s: float = 25.0):
    """Parameter-drift experiment: a constant (not exciting) set-point and a bounded disturbance.

    τ_ext(t) = A (0.5 + sin(2πt/P) + 0.5 sin(2πt/(0.292 P))) on every DOF, |τ_ext| ≤ 2A. With
    ``protected=False`` the limits, projection and excitation gate are removed (the paper's plain
    law), the control case. Returns the :class:`~..core.runner.SampleLog`.
    """
    s = settings.replace(duration_s=duration_s)
    if not protected:
        s = s.replace(limits=type(s.limits)(), adaptation=type(s.adaptation)())
    n = get(s.vehicle).n
    if setpoint is None:
        setpoint = np.asarray(resolve(s).schedule_values).max(axis=0) * 0.75
    if disturbance_amplitude is None:   # a tenth of the force that holds the set-point, roughly
        disturbance_amplitude = 0.1 * float(np.max(np.abs(make_controller(s).law.vehicle.B).sum(axis=1)))
    amp = float(disturbance_amplitude)
    w1, w2 = 2 * math.pi / disturbance_period_s, 2 * math.pi / (0.292 * disturbance_period_s)

    def tau(t):
        return np.full(n, amp * (0.5 + math.sin(w1 * t) + 0.5 * math.sin(w2 * t)))

    return simulate(make_plant(s), make_controller(s), SetpointSchedule([0.0], [np.asarray(setpoint, float)]),
                    duration_s, disturbance=tau)


# -- the thrusters_and_pose summary ---------------------------------------------------------------------------

def pose_errors(log):
    """(t (N,), position error (N,) [m], attitude error (N,) [deg]) of a 6-DOF run against the reference η_d."""
    eta, eta_d = np.asarray(log["eta"]), np.asarray(log["x_d"])
    pos = np.linalg.norm(eta[:, :3] - eta_d[:, :3], axis=1)
    att = np.degrees(np.linalg.norm((eta[:, 3:] - eta_d[:, 3:] + math.pi) % (2 * math.pi) - math.pi, axis=1))
    return np.asarray(log["t"]), pos, att


#: The instants from which :func:`summarize_pose_log` reports each T̂'s largest error (the two targets' times).
T_HAT_ERROR_FROM_S = (120.0, 300.0)


def _time_constant_errors(t, T_hat, T_true) -> dict:
    """|T̂/T − 1| [%] per actuator: at the end, and the largest from each of :data:`T_HAT_ERROR_FROM_S` on."""
    err = 100.0 * np.abs(T_hat / np.asarray(T_true) - 1.0)
    out = {"final": [float(x) for x in err[-1]]}
    for t0 in T_HAT_ERROR_FROM_S:
        if t[-1] >= t0:
            out[f"max_from_{t0:g}_s"] = [float(x) for x in err[t >= t0].max(axis=0)]
    return out


def summarize_pose_log(settings, log) -> dict:
    """The ``thrusters_and_pose`` figures of merit of one run (see the module docstring)."""
    r = resolve(settings)
    truth = r.true_values
    t, pos, att = pose_errors(log)
    half = t >= 0.5 * t[-1]
    tn, pn = list(r.vehicle.time_constant_names), list(r.vehicle.parameter_names)
    T_hat, theta_hat = np.asarray(log["T_hat"]), np.asarray(log["theta_hat"])
    settle = {k: settling_time(t, T_hat[:, i], truth[k], 0.05) for i, k in enumerate(tn)}
    every = None if any(v is None for v in settle.values()) else max(settle.values())
    return {
        "completed": bool(abs(t[-1] - r.settings.duration_s) < 1e-6),
        "position_rms_m": rms(pos[half]), "attitude_rms_deg": rms(att[half]),
        "position_max_m": float(pos[half].max()), "attitude_max_deg": float(att[half].max()),
        "T_hat_settling_5pct_s": settle, "T_hat_within_5pct_from_s": every,
        "T_hat_error_pct": _time_constant_errors(t, T_hat, [truth[k] for k in tn]),
        "final_estimates": dict(zip(pn + tn, [float(x) for x in np.concatenate((theta_hat[-1], T_hat[-1]))])),
        "max_thrust_N": float(np.abs(np.asarray(log["u"])).max()),
        "thrust_rms_N": rms(np.asarray(log["u"])[half]),       # every thruster, 2nd half (the dither's cost)
    }


def pose_targets(vehicle, sensors) -> dict:
    """The vehicle's targets (:attr:`~..vehicles.Vehicle.targets`) for sensor profile ``sensors``."""
    return vehicle.targets["ideal" if sensors in (None, "ideal") else "real"]


def summarize_thrusters_and_pose(settings, progress=None, sensors="ideal") -> tuple:
    """(summary, adaptive log, known-parameter log, PID log): the three runs of ``settings`` (noise from its
    ``seed``) under sensor profile ``sensors``, their ratios and the vehicle's targets.
    """
    r = resolve(settings)
    s = r.settings
    log = run(r, "theorem", progress=progress, sensors=sensors)
    known_log = run(r, "known", sensors=sensors)
    pid_log = run(r, "pid", sensors=sensors)
    a, k, pid = summarize_pose_log(r, log), summarize_pose_log(r, known_log), summarize_pose_log(r, pid_log)
    figs = ("position_rms_m", "attitude_rms_deg")
    ratio = {m: (a[m] / k[m] if k[m] > 0 else None) for m in figs}
    ratio_pid = {m: (pid[m] / a[m] if a[m] > 0 else None) for m in figs}
    ideal = sensors in (None, "ideal")
    targets = pose_targets(r.vehicle, sensors)
    when_target = targets["T_hat_within_5pct_from_s"]
    # judged (else None: too short) on a run twice that long (ideal), or 100 s longer (real sensors)
    long_enough = s.duration_s >= (2 * when_target if ideal else when_target + 100.0)
    when = a["T_hat_within_5pct_from_s"]
    met = {"T_hat_within_5pct_from_s": (when is not None and when <= when_target) if long_enough else None}
    met.update({m: a[m] <= targets[m] for m in ("position_rms_m", "attitude_rms_deg") if m in targets})
    # The sampled loop's bounds (core.stability) for the gains, with the largest |u̇_d| the run met: the
    # time-constant adaptation is unstable while h²α|u̇_d|²/T ≥ 1 − e^{−K_u h/T} (the T̂ spikes).
    drive = np.abs(np.diff(np.asarray(log["u_d"]), axis=0)).max(axis=0) / r.sample_time
    real = None if ideal else r.vehicle.real_sensor_adaptation
    judged = r if real is None or real.alpha is None else \
        resolve(s.replace(gains=replace(s.gains, alpha=(real.alpha,))))   # the adaptive run's α with real sensors
    b = judged.bounds
    checks = gain_violations(judged.gains, r.sample_time, b.T_lower, b.T_upper,
                             hold_correction=s.hold_compensation, drive_rate_max=drive)
    summary = {"example": s.example, "vehicle": s.vehicle, "mode": s.mode, "sensors": sensors or "ideal",
               "seed": s.seed,
               "max_drive_rate_N_per_s": [float(x) for x in drive], "sampled_loop_violations": checks,
               "true_values": dict(r.true_values), "initial_estimates": dict(r.initial_estimates),
               "adaptive": a, "known": k, "ratio_adaptive_over_known": ratio,
               "pid": {m: pid[m] for m in figs + ("position_max_m", "attitude_max_deg", "max_thrust_N", "thrust_rms_N",
                                               "completed")},
               "pid_gains": dict(r.pid_gains), "ratio_pid_over_adaptive": ratio_pid,
               "targets": targets, "targets_met": met,
               "real_sensor_adaptation": None if real is None else _real_sensor_summary(r, real),
               "learning": learning_summary(r, log)}    # the adaptive run's (docs/guides/learning-status.md)
    return summary, log, known_log, pid_log


def _real_sensor_summary(r, real) -> dict:
    """How the adaptive run learnt T̂ with real sensors: ``real``'s α, dither and inertia floor, and its estimator's
    T̂ update on the raw samples (raw_feedback, lock_in, t_filter_s), actuator observer gain and gain decay.
    """
    c = estimator_config(r.name, r.settings.mode, base=settings_estimator(r), adaptive=True)
    raw = c.sample_instant_feedback
    return {**real.summary(), "raw_feedback": raw is not None, "lock_in": raw is not None and raw.lock_in,
            "t_filter_s": 0.0 if raw is None else raw.filter_s, "observer_gain": c.actuator_observer_gain,
            "gain_decay": None if c.gain_decay is None else dataclasses.asdict(c.gain_decay)}


#: The summary function of each summary kind (:data:`.example_registry.SUMMARY_KINDS`):
#: ``(settings, progress, sensors) → (summary, adaptive log, the comparison runs' logs ...)``.
SUMMARIES = {"estimates": summarize, "thrusters_and_pose": summarize_thrusters_and_pose}
