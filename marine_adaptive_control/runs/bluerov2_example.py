"""The offline ``bluerov2_heavy`` example: 6-DOF position control (Theorem 2) of the BlueROV2 Heavy.

Plant: the von Benzon et al. 2022 model (:mod:`marine_sim.models.bluerov2_heavy`) with T200-class
thrusters (first-order lag, asymmetric magnitude limits, rate limit). Controller: the cascaded
adaptive law in position mode on the 20-parameter regressor, starting from the Wu 2018 "datasheet"
values; compared with the same law given the true parameters (``law: known``) and with a per-axis
PID of ArduSub's structure (:mod:`..core.pid_baseline`, gains in the ``pid`` group). Ideal sensors, or
a sensor profile (:func:`make_sensors`: ``reproduce --sensors typical``).

Why a module of its own: the vehicle is not in the registry (the ROS side carries a planar state, see
:mod:`marine_adaptive_control.vehicles.bluerov2_heavy`), and :class:`~.settings.RunSettings` accepts
registered vehicles only. This module reads the same kind of ROS 2 parameter file
(``config/offline/bluerov2_heavy.yaml``) with the same groups (``gains``, ``reference``, ``limits``,
``adaptation``; validated by the same field rules) and builds the core's objects directly. When a
6-DOF embedding lets the vehicle be registered, the file runs through the common path unchanged
(plus ``initial_pose``, the run's starting pose).

Figures of merit (:func:`summarize`), with η_d the reference model's output:

* position error e_p = ‖(x, y, z) − (x, y, z)_d‖ [m], attitude error e_a = ‖wrap(Θ − Θ_d)‖ [deg],
  Θ = (φ, θ, ψ); RMS over the second half of the run;
* ``T_hat_within_5pct_from_s``: the earliest time after which every T̂_i stays within 5 % of T_i.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from marine_sim.sensors import make_suite
from marine_vehicle_data import bluerov2_heavy as data

from ..core.controller import SampledController
from ..core.estimator_config import EstimatorConfig
from ..core.laws import CascadedLaw, Gains
from ..core.null_space_dither import DitheredController, DitheredLaw, SineDither, group_patterns
from ..core.pid_baseline import PerAxisPID, PIDGains
from ..core.protection import ActuatorLimits, ParameterBounds
from ..core.reference import ReferenceModel, SetpointSchedule
from ..core.runner import rms, settling_time, simulate
from ..core.stability import gain_violations
from ..vehicles import bluerov2_heavy as vehicle
from .assembly import estimator_config
from .settings import (
    LAWS,
    AdaptationSettings,
    GainSettings,
    LimitSettings,
    ReferenceSettings,
    SettingsError,
    _build,
    _check_fields,
    read_parameter_file,
)
from .vehicle_settings import broadcast

EXAMPLE = "bluerov2_heavy"
#: The BlueROV2 targets with ideal sensors.
TARGETS = {"T_hat_within_5pct_from_s": 120.0, "position_rms_m": 0.05, "attitude_rms_deg": 2.0}

_GROUPS = {"gains": GainSettings, "reference": ReferenceSettings, "limits": LimitSettings,
           "adaptation": AdaptationSettings}
_SCALARS = {"example": str, "vehicle": str, "mode": str, "law": str, "sample_rate_hz": float,
            "hold_compensation": bool, "duration_s": float, "substeps": int}


@dataclass(frozen=True)
class ExampleSettings:
    """The example's settings (shapes in brackets; lists already one value per DOF/actuator/parameter)."""

    law: str
    sample_rate_hz: float
    hold_compensation: bool
    duration_s: float
    substeps: int
    true_values: Mapping[str, float]
    initial_estimates: Mapping[str, float]
    gains: GainSettings
    reference: ReferenceSettings
    limits: LimitSettings
    adaptation: AdaptationSettings
    initial_pose: tuple            # η(0) (6,) [m, rad]
    pid: Mapping[str, tuple] = dataclasses.field(default_factory=dict)   # PID baseline gains, 6 per key

    @property
    def sample_time(self) -> float:
        return 1.0 / self.sample_rate_hz

    def replace(self, **kw) -> "ExampleSettings":
        return dataclasses.replace(self, **kw)


def _per(values, kind, dotted):
    names = {"dof": data.DATA.dof_names, "actuator": data.DATA.actuator_names,
             "parameter": data.DATA.parameter_names}[kind]
    return broadcast(values, names, dotted)


def from_mapping(doc: dict) -> ExampleSettings:
    """Settings from the ``ros__parameters`` mapping of ``config/offline/bluerov2_heavy.yaml``.

    Raises:
        SettingsError: an unknown key, a value of the wrong type or range, a list of the wrong length,
            a vehicle or mode other than this example's; the message names the setting.
    """
    if not isinstance(doc, dict):
        raise SettingsError(f"settings: expected a mapping, got {doc!r}")
    known = set(_GROUPS) | set(_SCALARS) | {"true_values", "initial_estimates", "initial_pose", "pid"}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise SettingsError(f"{unknown[0]}: unknown setting of the {EXAMPLE} example; known: {sorted(known)}")
    if doc.get("vehicle", data.DATA.name) != data.DATA.name or doc.get("mode", "position") != "position":
        raise SettingsError(f"the {EXAMPLE} example runs vehicle {data.DATA.name} in position mode only")
    law = doc.get("law", "theorem")
    if law not in LAWS[:2]:
        raise SettingsError(f"law: {law!r} is not one of {list(LAWS[:2])}")
    groups = {}
    for key, cls in _GROUPS.items():
        obj = _build(cls, doc.get(key, {}), key + ".")
        _check_fields(obj, key + ".")
        groups[key] = obj
    names = set(data.DATA.true_values)
    maps = {}
    for key, default in (("true_values", data.DATA.true_values), ("initial_estimates", data.WU2018_ESTIMATES)):
        given = doc.get(key) or {}
        if not isinstance(given, dict):
            raise SettingsError(f"{key}: expected a mapping of name: value")
        for k, val in given.items():
            if k not in names:
                raise SettingsError(f"{key}.{k}: unknown for vehicle {data.DATA.name}; expected names {sorted(names)}")
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise SettingsError(f"{key}.{k}: expected a finite number, got {val!r}")
        maps[key] = dict(default, **{k: float(v) for k, v in given.items()})
        if any(maps[key][k] <= 0 for k in data.DATA.time_constant_names):
            raise SettingsError(f"{key}: every time constant must be > 0")
    pose = tuple(float(x) for x in doc.get("initial_pose", (0.0,) * 6))
    if len(pose) != 6 or not all(math.isfinite(x) for x in pose):
        raise SettingsError("initial_pose: expected 6 finite numbers (x, y, z [m], φ, θ, ψ [rad])")
    scal = {"sample_rate_hz": 50.0, "hold_compensation": True, "duration_s": 240.0, "substeps": 4}
    for k, typ in _SCALARS.items():
        if k in doc and k in scal:
            val = doc[k]
            ok = isinstance(val, bool) if typ is bool else (
                isinstance(val, (int, float) if typ is float else int) and not isinstance(val, bool))
            if not ok or (typ is not bool and not val > 0):
                what = "true or false" if typ is bool else f"a positive {'integer' if typ is int else 'number'}"
                raise SettingsError(f"{k}: expected {what}, got {val!r}")
            scal[k] = typ(val)
    ref = groups["reference"]
    if len(ref.schedule_values) != 6 * len(ref.schedule_times) or np.any(np.diff(ref.schedule_times) <= 0):
        raise SettingsError("reference.schedule_times must increase and schedule_values hold 6 values per time")
    return ExampleSettings(law=law, true_values=maps["true_values"], initial_estimates=maps["initial_estimates"],
                           initial_pose=pose, pid=_pid_settings(doc.get("pid", {})), **scal, **groups)


#: The PID baseline's gains (:class:`~..core.pid_baseline.PIDGains`), 1 or 6 values each (x, y, z, φ, θ, ψ).
PID_KEYS = ("k_p", "k_v", "k_i", "i_max")
#: ArduSub's ratios, scaled per axis to a 45° phase margin (docs/notes/bluerov2-heavy.md, "PID baseline"):
#: K_p = ArduSub's PSC_POSXY_P 1, PSC_POSZ_P 3, ATC_ANG_*_P 6 [1/s]; K_v = c_i k_v0, K_i = c_i² k_i0 with
#: (k_v0, k_i0) = (4, 2) xy, (8, 1) z, (8, 5) roll/pitch, (7, 0.7) yaw, and c_i the largest scale keeping 45°
#: of phase margin in loop i against the 50 ms thruster lag and the half-sample hold delay at 100 Hz.
PID_DEFAULTS = {"k_p": (1.0, 1.0, 3.0, 6.0, 6.0, 6.0), "k_v": (15.25, 15.25, 21.02, 17.41, 17.41, 21.11),
                "k_i": (29.09, 29.09, 6.90, 23.69, 23.69, 6.37), "i_max": (1.0,) * 6}


def _pid_settings(doc) -> dict:
    if not isinstance(doc, dict):
        raise SettingsError(f"pid: expected a mapping of {list(PID_KEYS)}")
    unknown = sorted(set(doc) - set(PID_KEYS))
    if unknown:
        raise SettingsError(f"pid.{unknown[0]}: unknown; known: {list(PID_KEYS)}")
    out = {}
    for k in PID_KEYS:
        vals = doc.get(k, PID_DEFAULTS[k])
        vals = list(vals) if isinstance(vals, (list, tuple)) else [vals]
        ok = len(vals) in (1, 6) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                        and math.isfinite(x) and (x >= 0 if k == "k_i" else x > 0) for x in vals)
        if not ok:
            raise SettingsError(f"pid.{k}: expected 1 or 6 numbers {'≥' if k == 'k_i' else '>'} 0, got {vals!r}")
        out[k] = tuple(float(x) for x in vals) * (6 if len(vals) == 1 else 1)
    return out


def load(path) -> ExampleSettings:
    """Read ``config/offline/bluerov2_heavy.yaml`` (a ROS 2 parameter file) or a plain mapping."""
    doc = read_parameter_file(path)
    try:
        return from_mapping(doc)
    except SettingsError as exc:
        raise SettingsError(f"{path}: {exc}") from None


# -- assembly ------------------------------------------------------------------------------------

def actuator_limits(s: ExampleSettings) -> ActuatorLimits:
    lim = s.limits
    return ActuatorLimits.make(data.DATA.p, list(_per(lim.u_min, "actuator", "limits.u_min")),
                               list(_per(lim.u_max, "actuator", "limits.u_max")),
                               list(_per(lim.rate_max, "actuator", "limits.rate_max")))


def make_plant(s: ExampleSettings):
    """The von Benzon plant with the settings' true values and physical limits."""
    return vehicle.plant(dict(s.true_values), substeps=s.substeps, limits=actuator_limits(s))


def settings_estimator(s: ExampleSettings) -> EstimatorConfig:
    """The paper's law with the settings' estimator switches (``adaptation.*``) and u̇_d from the projected θ̂̇
    (docs/notes/bluerov2-heavy.md, "Why T̂ left the band").
    """
    a = s.adaptation
    return EstimatorConfig(freeze_on_saturation=bool(a.freeze_on_saturation), dead_zone=a.dead_zone,
                           excitation_threshold=a.excitation_threshold, projected_feedforward=True)


def make_controller(s: ExampleSettings, law_name=None, dither=None, config: EstimatorConfig | None = None,
                    sensors=None) -> SampledController:
    """The sampled position-mode controller; ``law_name`` ``known`` starts (and stays) at the truth.

    ``dither``: a z(t) (:class:`~..core.null_space_dither.SineDither`, one entry per thruster group of
    :data:`THRUSTER_GROUPS`) added to u_d in B's null space (:class:`~..core.null_space_dither.DitheredLaw`),
    or None. ``config``: the estimator (default :func:`settings_estimator`); ``sensors``: the run's sensor suite
    (for T̂'s update on the raw feedback samples).
    """
    law_name = law_name or s.law
    spec = vehicle.spec()
    n, p, q = spec.n, spec.p, spec.regressor.q
    g, a, r = s.gains, s.adaptation, s.reference
    try:
        gains = Gains.make(n, p, q, np.diag(_per(g.k, "dof", "gains.k")), np.diag(_per(g.k_u, "actuator", "gains.k_u")),
                           np.diag(_per(g.gamma, "parameter", "gains.gamma")),
                           list(_per(g.alpha, "actuator", "gains.alpha")), g.lam)
        bounds = ParameterBounds.make(q, p, list(_per(a.theta_min, "parameter", "adaptation.theta_min")),
                                      list(_per(a.theta_max, "parameter", "adaptation.theta_max")),
                                      list(_per(a.T_min, "actuator", "adaptation.T_min")),
                                      list(_per(a.T_max, "actuator", "adaptation.T_max")))
    except ValueError as exc:
        raise SettingsError(str(exc)) from None
    law = CascadedLaw(spec, gains, mode="position", adaptive=(law_name != "known"),
                      sample_time=s.sample_time, hold_correction=s.hold_compensation)
    ref = ReferenceModel(n, r.omega, r.zeta, list(_per(r.rate_limit, "dof", "reference.rate_limit")),
                         list(_per(r.lower, "dof", "reference.lower")), list(_per(r.upper, "dof", "reference.upper")),
                         s.sample_time, angular=spec.kinematics.angular)
    start = s.true_values if law_name == "known" else s.initial_estimates
    theta0 = [start[k] for k in data.DATA.parameter_names]
    T0 = [start[k] for k in data.DATA.time_constant_names]
    cls = SampledController
    if dither is not None:
        law = DitheredLaw(law, group_patterns(spec.input_matrix(np.zeros(n)), THRUSTER_GROUPS), dither)
        cls = DitheredController
    ctrl = cls(law, ref, theta0, T0, limits=actuator_limits(s), bounds=bounds,
               config=settings_estimator(s) if config is None else config, sensors=sensors)
    ctrl.reset_reference(np.array(s.initial_pose))
    return ctrl


def make_pid(s: ExampleSettings) -> PerAxisPID:
    """The ArduSub-structured per-axis PID baseline (:mod:`..core.pid_baseline`) on the same reference model,
    its acceleration targets scaled by the datasheet (initial-estimate) inertias m1 … m6.
    """
    adaptive = make_controller(s)         # the same reference model, limits and estimates' start
    g = s.pid or _pid_settings({})
    gains = PIDGains.make(6, g["k_p"], g["k_v"], g["k_i"], g["i_max"])
    start = s.initial_estimates
    theta0 = [start[k] for k in data.DATA.parameter_names]
    pid = PerAxisPID(vehicle.spec(), adaptive.reference, gains, theta0[:6], limits=actuator_limits(s),
                     theta_hat=theta0, T_hat=[start[k] for k in data.DATA.time_constant_names])
    pid.reset_reference(np.array(s.initial_pose))
    return pid


def make_schedule(s: ExampleSettings) -> SetpointSchedule:
    r = s.reference
    return SetpointSchedule(np.array(r.schedule_times), np.array(r.schedule_values).reshape(-1, 6),
                            r.repeat_period or None)


@dataclass(frozen=True)
class RealSensorAdaptation:
    """What the adaptive law changes with real sensors besides its estimator (which is the vehicle's real-sensor
    estimator, ``vehicles.bluerov2_heavy.REAL_SENSOR_ESTIMATOR``; docs/notes/bluerov2-heavy.md, "Typical sensors").

    alpha: α [s/N²] of every thruster (None: the config's); dither_amplitude_n, dither_frequency_hz: the null-space
    dither per thruster group of :data:`THRUSTER_GROUPS` (amplitude 0: none), which T̂'s sample-instant update
    locks in on; inertia_floor: the projection's lower bound of m1 … m6 as this fraction of their initial
    (datasheet) estimates (None: the config's bounds).
    """

    inertia_floor: float | None = 0.5
    alpha: float | None = 1e-5
    dither_amplitude_n: tuple = (7.0, 7.0)
    dither_frequency_hz: tuple = (3.0, 3.75)

    def dither(self):
        """The :class:`~..core.null_space_dither.SineDither`, or None (no amplitude)."""
        if not any(self.dither_amplitude_n):
            return None
        return SineDither(self.dither_amplitude_n, self.dither_frequency_hz)


#: The thruster groups whose null-space pattern of B carries the dither: horizontal 1–4 (all forward),
#: vertical 5–8 ((+, −, −, +)); :func:`~..core.null_space_dither.group_patterns`.
THRUSTER_GROUPS = ((0, 1, 2, 3), (4, 5, 6, 7))
#: The shipped real-sensor T̂ learning besides the estimator: α = 10⁻⁵ s/N², a 7 N dither at 3 / 3.75 Hz
#: (horizontal / vertical group) as the sample-instant update's only regressor (lock-in), m1 … m6 ≥ half the
#: datasheet's; why these: docs/notes/bluerov2-heavy.md, "Typical sensors".
REAL_SENSOR_ADAPTATION = RealSensorAdaptation()


def make_sensors(s: ExampleSettings, profile="ideal", seed=0):
    """The sensor suite of ``profile`` (None for ``ideal``: the exact state at every sample; docs/guides/sensors.md,
    "BlueROV2 Heavy"), its reader averaging over one sample as :func:`.assembly.run` sets it.
    """
    if profile in (None, "ideal"):
        return None
    suite = make_suite(data.DATA.name, profile, seed=seed)
    suite.average_s = s.sample_time
    return suite


def run(s: ExampleSettings, law_name=None, progress=None, sensors="ideal", seed=0, real=REAL_SENSOR_ADAPTATION,
        estimator=None):
    """One closed loop from ``initial_pose`` at rest; the :class:`~..core.runner.SampleLog`.

    ``law_name``: ``theorem`` (adaptive), ``known`` (true parameters) or ``pid`` (the baseline).
    ``sensors``: a profile name (:func:`make_sensors`, noise drawn from ``seed``) or a sensor suite: the
    adaptive and known laws then run the vehicle's real-sensor estimator (:func:`.assembly.estimator_config`: the
    other examples' real-sensor preset with this vehicle's overrides, ``vehicles.bluerov2_heavy``), the adaptive law
    with ``real``'s α, dither and inertia floor (:class:`RealSensorAdaptation`); the PID on the held samples as they
    come. ``estimator``: an :class:`~..core.estimator_config.EstimatorConfig` in place of that estimator, or a
    function of it returning one. The log's η, v are the plant's true state (judged on the truth).
    """
    plant = make_plant(s)
    x0 = plant.initial_state(eta0=s.initial_pose)
    suite = make_sensors(s, sensors, seed) if sensors is None or isinstance(sensors, str) else sensors
    if suite is not None and hasattr(suite, "reset"):   # a suite given: a new run repeats its noise
        suite.reset()
    adaptive = suite is not None and law_name != "pid" and (law_name or s.law) != "known"
    config = None
    if law_name != "pid":
        config = settings_estimator(s)
        if suite is not None:
            config = estimator_config(data.DATA.name, "position", base=config, adaptive=adaptive)
        if callable(estimator):
            config = estimator(config)
        elif estimator is not None:
            config = estimator
    if law_name == "pid":
        ctrl = make_pid(s)
    elif adaptive:    # real sensors: α and the null-space dither of the T̂ update on raw samples
        if real.alpha is not None:
            s = s.replace(gains=dataclasses.replace(s.gains, alpha=(real.alpha,)))
        if real.inertia_floor is not None:
            floor = list(_per(s.adaptation.theta_min, "parameter", "adaptation.theta_min"))
            for i, k in enumerate(data.DATA.parameter_names[:6]):
                floor[i] = max(floor[i], real.inertia_floor * s.initial_estimates[k])
            s = s.replace(adaptation=dataclasses.replace(s.adaptation, theta_min=tuple(floor)))
        ctrl = make_controller(s, law_name, dither=real.dither(), config=config, sensors=suite)
    else:
        ctrl = make_controller(s, law_name, config=config, sensors=suite)
    # the PID reads the held samples as they come (ArduSub has no model to advance them with)
    return simulate(plant, ctrl, make_schedule(s), s.duration_s, x0=x0, progress=progress, sensors=suite,
                    align=law_name != "pid")


# -- analysis ------------------------------------------------------------------------------------

def errors(log):
    """(t (N,), position error (N,) [m], attitude error (N,) [deg]) against the reference η_d."""
    eta, eta_d = np.asarray(log["eta"]), np.asarray(log["x_d"])
    pos = np.linalg.norm(eta[:, :3] - eta_d[:, :3], axis=1)
    att = np.degrees(np.linalg.norm((eta[:, 3:] - eta_d[:, 3:] + math.pi) % (2 * math.pi) - math.pi, axis=1))
    return np.asarray(log["t"]), pos, att


#: The instants from which :func:`summarize_log` reports each T̂'s largest error (the two targets' times).
T_HAT_ERROR_FROM_S = (120.0, 300.0)


def _time_constant_errors(t, T_hat, T_true) -> dict:
    """|T̂/T − 1| [%] per thruster: at the end, and the largest from each of :data:`T_HAT_ERROR_FROM_S` on."""
    err = 100.0 * np.abs(T_hat / np.asarray(T_true) - 1.0)
    out = {"final": [float(x) for x in err[-1]]}
    for t0 in T_HAT_ERROR_FROM_S:
        if t[-1] >= t0:
            out[f"max_from_{t0:g}_s"] = [float(x) for x in err[t >= t0].max(axis=0)]
    return out


def summarize_log(s: ExampleSettings, log) -> dict:
    """Figures of merit of one run (see the module docstring)."""
    t, pos, att = errors(log)
    half = t >= 0.5 * t[-1]
    tn, pn = data.DATA.time_constant_names, data.DATA.parameter_names
    T_hat, theta_hat = np.asarray(log["T_hat"]), np.asarray(log["theta_hat"])
    settle = {k: settling_time(t, T_hat[:, i], s.true_values[k], 0.05) for i, k in enumerate(tn)}
    every = None if any(v is None for v in settle.values()) else max(settle.values())
    return {
        "completed": bool(abs(t[-1] - s.duration_s) < 1e-6),
        "position_rms_m": rms(pos[half]), "attitude_rms_deg": rms(att[half]),
        "position_max_m": float(pos[half].max()), "attitude_max_deg": float(att[half].max()),
        "T_hat_settling_5pct_s": settle, "T_hat_within_5pct_from_s": every,
        "T_hat_error_pct": _time_constant_errors(t, T_hat, [s.true_values[k] for k in tn]),
        "final_estimates": dict(zip(pn + tn, [float(x) for x in np.concatenate((theta_hat[-1], T_hat[-1]))])),
        "max_thrust_N": float(np.abs(np.asarray(log["u"])).max()),
        "thrust_rms_N": rms(np.asarray(log["u"])[half]),       # every thruster, 2nd half (the dither's cost)
    }


#: The BlueROV2 targets with typical sensors (every T̂ within 5 % from 300 s on; errors reported).
TARGETS_TYPICAL = {"T_hat_within_5pct_from_s": 300.0}


def summarize(s: ExampleSettings, progress=None, sensors="ideal", seed=0) -> tuple:
    """(summary, adaptive log, known-parameter log, PID log): the three runs, their ratios and the targets."""
    log = run(s, "theorem", progress=progress, sensors=sensors, seed=seed)
    known_log = run(s, "known", sensors=sensors, seed=seed)
    pid_log = run(s, "pid", sensors=sensors, seed=seed)
    a, k, pid = summarize_log(s, log), summarize_log(s, known_log), summarize_log(s, pid_log)
    figs = ("position_rms_m", "attitude_rms_deg")
    ratio = {m: (a[m] / k[m] if k[m] > 0 else None) for m in figs}
    ratio_pid = {m: (pid[m] / a[m] if a[m] > 0 else None) for m in figs}
    targets = TARGETS if sensors in (None, "ideal") else TARGETS_TYPICAL
    when_target = targets["T_hat_within_5pct_from_s"]
    # judged (else None: too short) on a run twice that long (ideal), or 100 s longer (typical: 400 s)
    long_enough = s.duration_s >= (2 * when_target if targets is TARGETS else when_target + 100.0)
    when = a["T_hat_within_5pct_from_s"]
    met = {"T_hat_within_5pct_from_s": (when is not None and when <= when_target) if long_enough else None}
    met.update({m: a[m] <= targets[m] for m in ("position_rms_m", "attitude_rms_deg") if m in targets})
    # The sampled loop's bounds (core.stability) for the gains, with the largest |u̇_d| the run met: the
    # time-constant adaptation is unstable while h²α|u̇_d|²/T ≥ 1 − e^{−K_u h/T} (the T̂ spikes).
    drive = np.abs(np.diff(np.asarray(log["u_d"]), axis=0)).max(axis=0) / s.sample_time
    real = None if sensors in (None, "ideal") else REAL_SENSOR_ADAPTATION
    if real is not None and real.alpha is not None:      # the adaptive run's α with real sensors
        ctrl = make_controller(s.replace(gains=dataclasses.replace(s.gains, alpha=(real.alpha,))))
    else:
        ctrl = make_controller(s)
    b = ctrl.bounds
    checks = gain_violations(ctrl.law.gains, s.sample_time, b.T_lower, b.T_upper,
                             hold_correction=s.hold_compensation, drive_rate_max=drive)
    summary = {"example": EXAMPLE, "vehicle": data.DATA.name, "mode": "position", "sensors": sensors or "ideal",
               "seed": seed,
               "max_drive_rate_N_per_s": [float(x) for x in drive], "sampled_loop_violations": checks,
               "true_values": dict(s.true_values), "initial_estimates": dict(s.initial_estimates),
               "adaptive": a, "known": k, "ratio_adaptive_over_known": ratio,
               "pid": {m: pid[m] for m in figs + ("position_max_m", "attitude_max_deg", "max_thrust_N", "thrust_rms_N",
                                               "completed")},
               "pid_gains": dict(s.pid or _pid_settings({})), "ratio_pid_over_adaptive": ratio_pid,
               "targets": targets, "targets_met": met,
               "real_sensor_adaptation": None if real is None else _real_sensor_summary(s, real)}
    return summary, log, known_log, pid_log


def _real_sensor_summary(s: ExampleSettings, real: RealSensorAdaptation) -> dict:
    """How the adaptive run learnt T̂ with real sensors: ``real``'s α, dither and inertia floor, and its estimator's
    T̂ update on the raw samples (raw_feedback, lock_in, t_filter_s), actuator observer gain and gain decay.
    """
    c = estimator_config(data.DATA.name, "position", base=settings_estimator(s), adaptive=True)
    raw = c.sample_instant_feedback
    return {**dataclasses.asdict(real), "raw_feedback": raw is not None, "lock_in": raw is not None and raw.lock_in,
            "t_filter_s": 0.0 if raw is None else raw.filter_s, "observer_gain": c.actuator_observer_gain,
            "gain_decay": None if c.gain_decay is None else dataclasses.asdict(c.gain_decay)}


def plot(log, known_log, s: ExampleSettings, out_dir: Path, pid_log=None, label="adaptive (Theorem 2), Wu 2018 start",
         title_suffix="") -> dict:
    """Two PNG figures: T̂ / T per thruster; position and attitude errors of the laws given (``known_log``,
    ``pid_log``: None leaves that run out; ``label``: the adaptive run's legend).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(log["t"])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for i, k in enumerate(data.DATA.time_constant_names):
        ax.plot(t, np.asarray(log["T_hat"])[:, i] / s.true_values[k], label=f"{k}̂ / {k}")
    ax.axhspan(0.95, 1.05, color="g", alpha=0.12, label="±5 %")
    ax.set_ylim(0.0, 2.5)
    ax.set(xlabel="time [s]", ylabel="T̂ / T", title="BlueROV2 Heavy: thruster time-constant estimates" + title_suffix)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    paths = {"estimates": out_dir / "estimates.png", "errors": out_dir / "errors.png"}
    fig.savefig(paths["estimates"], dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    runs = [(log, label)]
    if known_log is not None:
        runs.append((known_log, "known parameters"))
    if pid_log is not None:
        runs.append((pid_log, "per-axis PID (ArduSub structure)"))
    for lg, label in runs:
        tt, pos, att = errors(lg)
        axes[0].plot(tt, pos, label=label)
        axes[1].plot(tt, att, label=label)
    axes[0].set(ylabel="position error [m]", yscale="log", title="BlueROV2 Heavy: tracking errors" + title_suffix)
    axes[1].set(ylabel="attitude error [deg]", yscale="log", xlabel="time [s]")
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(paths["errors"], dpi=110)
    plt.close(fig)
    return {k: str(v) for k, v in paths.items()}
