"""Run settings resolved once for their vehicle: every list broadcast and length-checked, maps completed.

:class:`~.settings.RunSettings` holds what a file or the command line said (a list of one value means
"the same for all"); :func:`resolve` turns it, for the vehicle the settings name, into one frozen
:class:`VehicleSettings` with

* each per-DOF / per-actuator / per-parameter list broadcast to the registry's names (a clear
  :class:`~.settings.SettingsError` naming the setting and the expected names otherwise, see
  :data:`BROADCAST`);
* the complete true values (the vehicle's defaults overridden by the settings) and initial
  estimates (a missing one defaults to half its true value);
* the core's gain, limit and projection objects, validated (so a ``ros2 param set`` is checked
  without building a controller), and the set-point schedule as an (N, n) array;
* the one sample time, ``sample_time`` = 1 / ``sample_rate_hz`` [s].

Assembling plants and controllers (:mod:`.assembly`) and analysing runs (:mod:`.analysis`) start from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping, Optional, Tuple

import numpy as np

from ..core.excitation import ExcitationError, compile_program, parse_program
from ..core.laws import Gains
from ..core.protection import ActuatorLimits, ParameterBounds
from ..vehicles import Vehicle, get
from ..vehicles.vehicle import PID_GAIN_NAMES
from .settings import RunSettings, SettingsError, from_mapping

#: Which names each list setting runs over: ``dof`` (n), ``actuator`` (p) or ``parameter`` (q of θ).
BROADCAST = {
    "gains.k": "dof",
    "gains.k_u": "actuator",
    "gains.gamma": "parameter",
    "gains.alpha": "actuator",
    "reference.rate_limit": "dof",
    "reference.lower": "dof",
    "reference.upper": "dof",
    "limits.u_min": "actuator",
    "limits.u_max": "actuator",
    "limits.rate_max": "actuator",
    "adaptation.theta_min": "parameter",
    "adaptation.theta_max": "parameter",
    "adaptation.T_min": "actuator",
    "adaptation.T_max": "actuator",
}


def names_for(vehicle: Vehicle, kind: str) -> tuple:
    """The registry names a :data:`BROADCAST` kind runs over for ``vehicle``."""
    return {"dof": vehicle.dof_names, "actuator": vehicle.actuator_names,
            "parameter": vehicle.parameter_names}[kind]


def length_rule(vehicle: Vehicle, dotted: str) -> str:
    """The list-length rule of a setting for ``vehicle``, for parameter descriptors ('' if none)."""
    if dotted == "reference.schedule_values":
        return f"one per switch time and DOF ({', '.join(vehicle.dof_names)}), row-major"
    kind = BROADCAST.get(dotted)
    if kind is None:
        return ""
    names = names_for(vehicle, kind)
    return "1 value" if len(names) == 1 else f"1 value or {len(names)} ({', '.join(names)})"


#: How far beyond the vehicle's default projection box a simulated true value may go (a factor on the box's
#: largest magnitude per parameter, and on ``T_max`` for the time constants).
TRUTH_SPAN = 10.0


@dataclass(frozen=True)
class TruthRange:
    """The physical range of one true value: ``lo`` < x (``lo_open``) or ``lo`` ≤ x, and x ≤ ``hi``."""

    lo: float
    hi: float
    lo_open: bool
    what: str

    def contains(self, x: float) -> bool:
        return bool(np.isfinite(x)) and (x > self.lo if self.lo_open else x >= self.lo) and x <= self.hi

    def text(self) -> str:
        return f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}] ({self.what})"


def truth_ranges(vehicle: Vehicle) -> Mapping[str, TruthRange]:
    """The physical range of each true value of ``vehicle`` (the simulator's plant), from its default
    projection box (:class:`~..vehicles.DefaultLimits`, which holds the vehicle's default true values):
    a parameter whose box starts above 0 (an inertia; a damping the model needs) must be > 0, one whose
    box starts at 0 (a damping that may vanish) ≥ 0, one whose box spans both signs (an off-diagonal
    inertia, W − B, BG) may take either; each at most :data:`TRUTH_SPAN` times the box's largest
    magnitude. A time constant is > 0 and at most :data:`TRUTH_SPAN` × ``T_max``.
    """
    box = vehicle.limits

    def per(vals, n):
        vals = tuple(float(x) for x in vals)
        return vals * n if len(vals) == 1 else vals

    q, p = len(vehicle.parameter_names), len(vehicle.time_constant_names)
    out = {}
    for name, lo, hi in zip(vehicle.parameter_names, per(box.theta_min, q), per(box.theta_max, q)):
        cap = TRUTH_SPAN * max(abs(x) for x in (lo, hi) if np.isfinite(x)) if np.isfinite(lo) or np.isfinite(hi) \
            else 1e6
        if lo > 0:
            out[name] = TruthRange(0.0, cap, True, "positive")
        elif lo == 0:
            out[name] = TruthRange(0.0, cap, False, "non-negative")
        else:
            out[name] = TruthRange(-cap, cap, False, "either sign")
    for name, hi in zip(vehicle.time_constant_names, per(box.T_max, p)):
        out[name] = TruthRange(0.0, TRUTH_SPAN * hi, True, "a time constant [s]")
    return MappingProxyType(out)


def truth_problems(vehicle: Vehicle, true_values: Mapping[str, float]) -> list:
    """Reasons the true values (name → value) are not physical for ``vehicle`` (:func:`truth_ranges`)."""
    ranges = truth_ranges(vehicle)
    return [f"true_values.{k}: {float(v):g} is outside {ranges[k].text()}"
            for k, v in true_values.items() if k in ranges and not ranges[k].contains(float(v))]


def broadcast(values, names, dotted) -> Tuple[float, ...]:
    """``values`` (1 or len(names) numbers) as one value per name.

    Raises:
        SettingsError: any other length; the message names the setting and the expected names.
    """
    vals = tuple(float(x) for x in values)
    if len(vals) == 1:
        return vals * len(names)
    if len(vals) != len(names):
        expected = "1 value" if len(names) == 1 else f"1 or {len(names)} values"
        raise SettingsError(f"{dotted}: expected {expected}, got {len(vals)} (one per {', '.join(names)})")
    return vals


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class VehicleSettings:
    """:class:`RunSettings` resolved for their vehicle (see the module docstring). Shapes in brackets.

    Attributes:
        settings: the settings as given.
        vehicle: the registry entry.
        sample_time: h = 1 / sample_rate_hz [s], the controller's and the zero-order hold's period.
        true_values: every parameter and time constant of the plant, by name (read-only map).
        initial_estimates: θ̂(0) and T̂(0), by name (read-only map).
        per: every :data:`BROADCAST` setting, one value per name (dotted name → tuple).
        gains: the core's validated gains (K (n, n), K_u (p, p), Γ (q, q), α (p,), λ).
        limits: the actuator limits (p,) of the simulator and the controller.
        bounds: the projection box of θ̂ (q,) and T̂ (p,).
        schedule_times: set-point switch times [s] (N,): the settings' schedule, or the ones their
            ``reference.program`` compiles to (:mod:`..core.excitation`).
        schedule_values: set-points (N, n), read-only.
        pid_gains: the PID baseline's gains, ``k_p`` ``k_v`` ``k_i`` ``i_max`` → one value per DOF (the settings'
            ``pid.*``, else the vehicle's :attr:`~..vehicles.Vehicle.pid_baseline`); None: the vehicle has none.
        repeat_period: the schedule's repeat period [s]; None: it does not repeat.
    """

    settings: RunSettings
    vehicle: Vehicle
    sample_time: float
    true_values: Mapping[str, float]
    initial_estimates: Mapping[str, float]
    per: Mapping[str, Tuple[float, ...]]
    gains: Gains
    limits: ActuatorLimits
    bounds: ParameterBounds
    schedule_times: np.ndarray
    schedule_values: np.ndarray
    pid_gains: Optional[Mapping[str, Tuple[float, ...]]] = None
    repeat_period: Optional[float] = None

    @property
    def name(self) -> str:
        return self.vehicle.name

    def truth_vectors(self) -> tuple:
        """(θ (q,), T (p,)) of the true values, in the registry's order."""
        v = self.vehicle
        return (np.array([self.true_values[k] for k in v.parameter_names]),
                np.array([self.true_values[k] for k in v.time_constant_names]))

    def initial_vectors(self) -> tuple:
        """(θ̂(0) (q,), T̂(0) (p,)) in the registry's order."""
        v = self.vehicle
        return ([self.initial_estimates[k] for k in v.parameter_names],
                [self.initial_estimates[k] for k in v.time_constant_names])


def resolve(settings) -> VehicleSettings:
    """Resolve ``settings`` (a :class:`RunSettings`, or an already resolved :class:`VehicleSettings`).

    Raises:
        SettingsError: a list of the wrong length, a bad gain, limit or bound, an unregistered vehicle;
            the message names the setting.
    """
    if isinstance(settings, VehicleSettings):
        return settings
    try:
        veh = get(settings.vehicle)
    except ValueError as exc:
        raise SettingsError(f"vehicle: {exc}") from None
    truth = dict(veh.true_values)
    truth.update(settings.true_values)
    init = {k: settings.initial_estimates.get(k, 0.5 * truth[k]) for k in veh.estimate_names}
    for k in veh.time_constant_names:
        if init[k] <= 0:
            raise SettingsError(f"initial_estimates.{k}: a time constant must be > 0")
    per = {}
    for dotted, kind in BROADCAST.items():
        group, field = dotted.split(".")
        per[dotted] = broadcast(getattr(getattr(settings, group), field), names_for(veh, kind), dotted)
    n, p, q = veh.n, veh.p, veh.q
    g = settings.gains
    r = settings.reference
    try:
        gains = Gains.make(n, p, q, np.diag(per["gains.k"]), np.diag(per["gains.k_u"]),
                           np.diag(per["gains.gamma"]), list(per["gains.alpha"]), g.lam)
        limits = ActuatorLimits.make(p, list(per["limits.u_min"]), list(per["limits.u_max"]),
                                     list(per["limits.rate_max"]))
        bounds = ParameterBounds.make(q, p, list(per["adaptation.theta_min"]), list(per["adaptation.theta_max"]),
                                      list(per["adaptation.T_min"]), list(per["adaptation.T_max"]))
    except ValueError as exc:
        raise SettingsError(str(exc)) from None
    start = truth if settings.law == "known" else init          # θ̂(0), T̂(0) of the controller
    if not bounds.contains(np.array([start[k] for k in veh.parameter_names]),
                           np.array([start[k] for k in veh.time_constant_names])):
        which = "true values (law: known)" if settings.law == "known" else "initial estimates"
        box = ([(k, lo, hi, "theta") for k, lo, hi in zip(veh.parameter_names, bounds.theta_lower, bounds.theta_upper)]
               + [(k, lo, hi, "T") for k, lo, hi in zip(veh.time_constant_names, bounds.T_lower, bounds.T_upper)])
        outside = "; ".join(f"{k} = {start[k]:g} not in [{lo:g}, {hi:g}] (adaptation.{group}_min/max)"
                            for k, lo, hi, group in box if not lo <= start[k] <= hi)
        raise SettingsError(f"{which} lie outside the projection bounds adaptation.theta_min/max, T_min/max: "
                            f"{outside}")
    if any(lo > hi for lo, hi in zip(per["reference.lower"], per["reference.upper"])):
        raise SettingsError("reference: every lower clamp must be ≤ its upper clamp")
    try:
        program = parse_program(r.program)
        compiled = (None if program is None else
                    compile_program(program, veh.dof_names, per["reference.lower"], per["reference.upper"]))
    except ExcitationError as exc:
        raise SettingsError(f"reference.program: {exc}") from None
    if compiled is not None:
        times, values, repeat = compiled.as_arrays()
    else:
        times = np.array(r.schedule_times, float)
        if len(r.schedule_values) != n * len(times):
            raise SettingsError(f"reference.schedule_values: need {n} value(s) per switch time "
                                f"({n * len(times)} in all), got {len(r.schedule_values)}")
        if np.any(np.diff(times) <= 0):
            raise SettingsError("reference.schedule_times: must be strictly increasing")
        if r.repeat_period and r.repeat_period <= times[-1]:
            raise SettingsError("reference.repeat_period: must exceed the last switch time (or be 0: no repeat)")
        values = np.array(r.schedule_values, float).reshape(len(times), n)
        repeat = r.repeat_period or None
    pid = None
    given = {k: getattr(settings.pid, k) for k in PID_GAIN_NAMES if getattr(settings.pid, k)}
    if veh.pid_baseline is not None:
        pid = MappingProxyType({k: broadcast(given.get(k, veh.pid_baseline.gains[k]), veh.dof_names, f"pid.{k}")
                                for k in PID_GAIN_NAMES})
    elif given:
        raise SettingsError(f"pid.{next(iter(given))}: vehicle {veh.name} has no PID baseline")
    return VehicleSettings(settings=settings, vehicle=veh, sample_time=settings.sample_time,
                           true_values=MappingProxyType(truth), initial_estimates=MappingProxyType(init),
                           per=MappingProxyType(per), gains=gains, limits=limits, bounds=bounds,
                           schedule_times=_frozen(times), schedule_values=_frozen(values), pid_gains=pid,
                           repeat_period=repeat)


def default_settings(vehicle: str) -> RunSettings:
    """RunSettings defaults valid for ``vehicle``: the vehicle's default set-point as the schedule and its
    default actuator limits and projection box (:attr:`..vehicles.Vehicle.limits`).
    """
    veh = get(vehicle)
    return from_mapping({"vehicle": vehicle, "reference": {"schedule_values": list(veh.default_setpoint)}})
