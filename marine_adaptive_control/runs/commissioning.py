"""Commissioning a vehicle from a rough model: a vehicle description (YAML) → a controller parameter file.

:func:`load_description` reads and validates a description once into a frozen :class:`VehicleDescription`
(clear :class:`DescriptionError` messages naming the key); :func:`commission` derives the design
(:func:`..core.commissioning.derive`, rules in ``docs/theory/commissioning.md``) and returns the run
settings (:class:`~.settings.RunSettings`, validated by :func:`~.vehicle_settings.resolve`) with the design;
:func:`params_text` writes them as a ROS 2 parameter file in the layout of ``config/ship_heading.yaml``, with
comments stating the derivation's numbers. ``reproduce --config``, ``campaign --config`` and the controller
node (``--params-file``) read that file.

A description (units: the vessel's own, angles in rad)::

    name: frigate
    vehicle: nomoto_ship            # a kind of KINDS
    parameters:                     # rough values and the factor f each may be off by
      m: {value: 300.0, factor: 3.0}
      d: {value: 11.1, factor: 3.0}
    actuator:
      u_min: -0.5236                # rad (rudder) or N (thrust)
      u_max: 0.5236
      rate_max: 0.1745              # per second
      time_constant: {value: 3.0, factor: 3.0}
    sensors: typical                # a profile name, or per quantity {rate_hz, sigma[, bias]}
    sample_rate_hz: 10.0
    setpoints: {lower: -3.1416, upper: 3.1416, step: 0.349}   # ship: heading step; ROV: speed range
    bandwidth: 0.1                  # optional, rad/s
    nominal_speed: 1.0              # ROV only, optional: the speed τ_v is linearised at
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import yaml

from marine_sim.sensors import PROFILE_NAMES, QUANTITIES, Channel, SensorError, SensorSuite, profile_channels

from ..core.commissioning import COMMAND_FRACTION, CommissioningError, Design, Rough, RoughModel, derive
from ..core.excitation import format_number
from ..vehicles import get as get_vehicle
from .example_registry import EXAMPLES
from .settings import RunSettings, SettingsError, from_mapping
from .vehicle_settings import resolve, truth_problems


class DescriptionError(ValueError):
    """A vehicle description is malformed; the message names the key."""


@dataclass(frozen=True)
class Kind:
    """How a registered vehicle kind is commissioned: its law mode, the registered example of the kind (the
    file's ``example``, which ``campaign --example`` must match), the damping parameter and its form, the
    inertia parameter, whether the set-point is an angle, and the set-point keys the description needs.
    A new damping form is a new entry here (and a branch in :func:`..core.commissioning.derive`).
    """

    mode: str
    example: str
    inertia: str
    damping: str
    damping_form: str
    angular: bool
    setpoint_keys: tuple
    units: str


#: The vehicle kinds commissioning covers, by vehicle key: the registry's examples that declare how
#: (:attr:`.example_registry.Example.commissioning`; scalar kinds with their existing regressors).
KINDS = MappingProxyType({e.vehicle: Kind(e.mode, e.name, **dataclasses.asdict(e.commissioning))
                          for e in EXAMPLES.values() if e.commissioning is not None})

TOP_KEYS = ("name", "vehicle", "parameters", "actuator", "sensors", "sample_rate_hz", "setpoints", "bandwidth",
            "nominal_speed", "duration_s")


@dataclass(frozen=True)
class VehicleDescription:
    """A validated vehicle description (see the module docstring)."""

    name: str
    vehicle: str
    parameters: Mapping[str, Rough]
    time_constant: Rough
    u_min: float
    u_max: float
    rate_max: float
    sensors: tuple                 # of marine_sim.sensors.Channel
    sensors_profile: str           # the profile name, or "custom"
    sample_rate_hz: float
    lower: float
    upper: float
    step: float = 0.0
    bandwidth: float | None = None
    nominal_speed: float | None = None
    duration_s: float | None = None
    source: str = field(default="", compare=False)

    @property
    def kind(self) -> Kind:
        return KINDS[self.vehicle]

    def rough_model(self) -> RoughModel:
        k = self.kind
        return RoughModel(mode=k.mode, inertia=self.parameters[k.inertia], damping=self.parameters[k.damping],
                          time_constant=self.time_constant, u_min=self.u_min, u_max=self.u_max,
                          rate_max=self.rate_max, sample_time=1.0 / self.sample_rate_hz, lower=self.lower,
                          upper=self.upper, step=self.step, nominal_speed=self.nominal_speed,
                          bandwidth=self.bandwidth, angular=k.angular)

    def sensor_suite(self, seed: int = 0, name: str = "typical"):
        """The described sensors as a :class:`marine_sim.sensors.SensorSuite` (None: ideal sensors)."""
        if self.sensors_profile == "ideal":
            return None
        return SensorSuite(list(self.sensors), seed=seed, name=name)

    def actuator_sigma(self) -> float:
        """σ per sample of the actuator feedback (0: none described)."""
        for c in self.sensors:
            if c.quantity == "u":
                return float(max(c.sigma) if isinstance(c.sigma, (list, tuple)) else c.sigma)
        return 0.0


def _number(data, key, where, positive=False, optional=False):
    if key not in data or data[key] is None:
        if optional:
            return None
        raise DescriptionError(f"{where}{key}: missing")
    x = data[key]
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise DescriptionError(f"{where}{key}: expected a finite number, got {x!r}")
    if positive and not x > 0:
        raise DescriptionError(f"{where}{key}: must be > 0, got {x!r}")
    return float(x)


def _mapping(x, where):
    if not isinstance(x, dict):
        raise DescriptionError(f"{where}: expected a mapping, got {x!r}")
    return x


def _rough(x, where) -> Rough:
    x = _mapping(x, where)
    unknown = set(x) - {"value", "factor"}
    if unknown:
        raise DescriptionError(f"{where}: unknown keys {sorted(unknown)}; expected value, factor")
    value = _number(x, "value", where + ".", positive=True)
    factor = _number(x, "factor", where + ".", positive=True)
    if factor < 1.0:
        raise DescriptionError(f"{where}.factor: the truth lies in [value/f, value·f], so f ≥ 1; got {factor:g}")
    return Rough(value, factor)


def _sensors(x, vehicle, where="sensors"):
    if x is None:
        x = "ideal"
    if isinstance(x, str):
        if x not in PROFILE_NAMES:
            raise DescriptionError(f"{where}: {x!r} is not a profile ({', '.join(PROFILE_NAMES)}) nor a mapping")
        try:
            return tuple(profile_channels(vehicle, x)), x
        except SensorError as exc:
            raise DescriptionError(f"{where}: {exc}") from None
    x = _mapping(x, where)
    chans = []
    for q, spec in x.items():
        if q not in QUANTITIES:
            raise DescriptionError(f"{where}.{q}: unknown quantity; expected some of {list(QUANTITIES)}")
        spec = _mapping(spec, f"{where}.{q}")
        unknown = set(spec) - {"rate_hz", "sigma", "bias"}
        if unknown:
            raise DescriptionError(f"{where}.{q}: unknown keys {sorted(unknown)}; expected rate_hz, sigma, bias")
        rate = _number(spec, "rate_hz", f"{where}.{q}.", positive=True)
        sigma = _number(spec, "sigma", f"{where}.{q}.")
        if sigma < 0:
            raise DescriptionError(f"{where}.{q}.sigma: must be ≥ 0, got {sigma:g}")
        bias = _number(spec, "bias", f"{where}.{q}.", optional=True) or 0.0
        chans.append(Channel(q, rate, sigma, bias, 0.0, f"described: {rate:g} Hz, σ {sigma:g}"))
    missing = {"eta", "v", "u"} - {c.quantity for c in chans}
    if missing:
        raise DescriptionError(f"{where}: the controller needs {sorted(missing)} measured (η, v and the actuator "
                               "feedback u; v_dot is optional)")
    return tuple(chans), "custom"


def description_from_mapping(data, source: str = "") -> VehicleDescription:
    """Validate a description mapping once (see the module docstring)."""
    data = _mapping(data, "description")
    unknown = set(data) - set(TOP_KEYS)
    if unknown:
        raise DescriptionError(f"{sorted(unknown)[0]}: unknown key; known: {list(TOP_KEYS)}")
    vehicle = data.get("vehicle")
    if vehicle not in KINDS:
        try:
            get_vehicle(vehicle)
            why = "commissioning covers the scalar kinds only"
        except (ValueError, TypeError):
            why = "not a registered vehicle"
        raise DescriptionError(f"vehicle: {vehicle!r}: {why}; choose one of {sorted(KINDS)}")
    kind = KINDS[vehicle]
    name = data.get("name", vehicle)
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-" for c in name):
        raise DescriptionError(f"name: expected a word (letters, digits, _ or -), got {name!r}")
    veh = get_vehicle(vehicle)
    params = _mapping(data.get("parameters"), "parameters")
    expected = set(veh.parameter_names)
    if set(params) != expected:
        raise DescriptionError(f"parameters: {vehicle} needs exactly {sorted(expected)}, got {sorted(params)}")
    rough = {k: _rough(params[k], f"parameters.{k}") for k in veh.parameter_names}
    act = _mapping(data.get("actuator"), "actuator")
    unknown = set(act) - {"u_min", "u_max", "rate_max", "time_constant"}
    if unknown:
        raise DescriptionError(f"actuator: unknown keys {sorted(unknown)}; expected u_min, u_max, rate_max, "
                               "time_constant")
    u_min, u_max = _number(act, "u_min", "actuator."), _number(act, "u_max", "actuator.")
    if not u_min < 0 < u_max:
        raise DescriptionError(f"actuator: need u_min < 0 < u_max (both directions), got [{u_min:g}, {u_max:g}]")
    rate_max = _number(act, "rate_max", "actuator.", positive=True)
    T = _rough(act.get("time_constant"), "actuator.time_constant")
    chans, profile = _sensors(data.get("sensors"), vehicle)
    rate_hz = _number(data, "sample_rate_hz", "", positive=True)
    sp = _mapping(data.get("setpoints"), "setpoints")
    allowed = {"lower", "upper", *kind.setpoint_keys}
    unknown = set(sp) - allowed
    if unknown:
        raise DescriptionError(f"setpoints: unknown keys {sorted(unknown)}; {vehicle} takes {sorted(allowed)}")
    default_lo, default_hi = (-math.pi, math.pi) if kind.angular else (None, None)
    lower = _number(sp, "lower", "setpoints.", optional=default_lo is not None)
    upper = _number(sp, "upper", "setpoints.", optional=default_hi is not None)
    lower = default_lo if lower is None else lower
    upper = default_hi if upper is None else upper
    if not lower < upper:
        raise DescriptionError(f"setpoints: need lower < upper, got [{lower:g}, {upper:g}]")
    if not kind.angular and lower < 0:
        raise DescriptionError(f"setpoints.lower: a speed range starts at ≥ 0, got {lower:g}")
    step = _number(sp, "step", "setpoints.", positive=True) if "step" in kind.setpoint_keys else 0.0
    if step and not (lower <= -step and step <= upper):
        raise DescriptionError(f"setpoints.step: ±{step:g} lies outside [{lower:g}, {upper:g}]")
    bandwidth = _number(data, "bandwidth", "", positive=True, optional=True)
    nominal = _number(data, "nominal_speed", "", positive=True, optional=True)
    if nominal is not None and kind.mode != "velocity":
        raise DescriptionError("nominal_speed: only for a speed-controlled kind (rov_surge)")
    duration = _number(data, "duration_s", "", positive=True, optional=True)
    return VehicleDescription(name=name, vehicle=vehicle, parameters=MappingProxyType(rough), time_constant=T,
                              u_min=u_min, u_max=u_max, rate_max=rate_max, sensors=chans, sensors_profile=profile,
                              sample_rate_hz=rate_hz, lower=lower, upper=upper, step=step, bandwidth=bandwidth,
                              nominal_speed=nominal, duration_s=duration, source=source)


def load_description(path) -> VehicleDescription:
    """Read and validate a description file; :class:`DescriptionError` names the file and the key."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise DescriptionError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except yaml.YAMLError as exc:
        raise DescriptionError(f"{path}: not YAML ({str(exc).splitlines()[0]})") from None
    try:
        return description_from_mapping(data, source=str(path))
    except DescriptionError as exc:
        raise DescriptionError(f"{path}: {exc}") from None


@dataclass(frozen=True)
class Commissioned:
    """What :func:`commission` returns: the description, the design and the run settings."""

    description: VehicleDescription
    design: Design
    settings: RunSettings

    def summary(self) -> dict:
        d = self.design
        return {"name": self.description.name, "vehicle": self.description.vehicle,
                "tau_v_s": d.tau_v, "bandwidth_rad_s": d.bandwidth, "k": d.k, "k_u": d.k_u, "lam": d.lam,
                "gamma": list(d.gamma), "alpha": d.alpha, "reference_omega": d.omega_ref,
                "reference_rate_limit": d.rate_limit, "worst_command": d.worst_command,
                "worst_command_rate": d.worst_rate, "command_fraction": COMMAND_FRACTION,
                "theta_min": list(d.theta_min), "theta_max": list(d.theta_max), "T_min": d.T_min, "T_max": d.T_max,
                "schedule_values": list(d.schedule_values), "schedule_times": list(d.schedule_times),
                "repeat_period_s": d.repeat_period, "duration_s": self.settings.duration_s,
                "adaptation_time_s": d.adaptation_time, "notes": list(d.notes)}


def commission(desc: VehicleDescription) -> Commissioned:
    """The commissioned settings of ``desc``. Raises :class:`CommissioningError` when no design fits."""
    design = derive(desc.rough_model())
    k = desc.kind
    veh = get_vehicle(desc.vehicle)
    rough = {n: desc.parameters[n].value for n in veh.parameter_names}
    rough.update({veh.time_constant_names[0]: desc.time_constant.value})
    lower, upper = desc.lower, design.setpoint_upper
    data = {
        "example": k.example, "vehicle": desc.vehicle, "mode": k.mode, "law": "theorem",
        "sample_rate_hz": desc.sample_rate_hz, "hold_compensation": True,
        "duration_s": float(desc.duration_s or design.duration_s), "substeps": 20, "seed": 0,
        "true_values": dict(rough), "initial_estimates": dict(rough),
        "gains": {"k": [_r(design.k)], "k_u": [_r(design.k_u)], "gamma": [_r(g) for g in design.gamma],
                  "alpha": [_r(design.alpha)], "lam": _r(design.lam)},
        "limits": {"u_min": [desc.u_min], "u_max": [desc.u_max], "rate_max": [desc.rate_max]},
        "adaptation": {"theta_min": [_r(x) for x in design.theta_min], "theta_max": [_r(x) for x in design.theta_max],
                       "T_min": [_r(design.T_min)], "T_max": [_r(design.T_max)], "freeze_on_saturation": True,
                       "excitation_threshold": design.excitation_threshold,
                       "actuator_feedback_sigma": desc.actuator_sigma(),
                       "vehicle_time_s": _r(design.tau_v)},
        "reference": {"omega": _r(design.omega_ref), "zeta": 1.0, "rate_limit": [_r(design.rate_limit)],
                      "lower": [_r(lower)], "upper": [_r(upper)], "program": program_text(design)},
    }
    problems = truth_problems(veh, rough)     # the nodes validate true_values (the rough model here) by this
    if problems:
        raise CommissioningError("the rough model is outside the range the nodes accept as true values: "
                                 + "; ".join(problems))
    try:
        settings = from_mapping(data)
        resolve(settings)
    except SettingsError as exc:   # a rule produced a value the settings refuse: say which
        raise CommissioningError(f"the derived settings are refused: {exc}") from None
    return Commissioned(desc, design, settings)


def program_text(design) -> str:
    """The excitation program of ``design`` as ``reference.program`` (:mod:`..core.excitation`): its levels (the
    heading steps +A, 0, −A, 0 of a ship, the speed steps of a speed kind), each held for the designed segment,
    repeating; it compiles to the design's switch times, set-points (rounded as the file writes them) and period.
    """
    dwells = {b - a for a, b in zip(design.schedule_times, design.schedule_times[1:] + (design.repeat_period,))}
    if len(dwells) != 1 or design.schedule_times[0] != 0.0:
        raise CommissioningError(f"the designed program is not equally spaced steps from t = 0: "
                                 f"{design.schedule_times}, period {design.repeat_period:g}")
    levels = "/".join(format_number(_r(v)) for v in design.schedule_values)
    return f"steps:levels={levels},dwell={format_number(dwells.pop())},repeat=true"


def _r(x: float) -> float:
    """Rounded to 6 significant digits (the file is read by people)."""
    return float(f"{x:.6g}")


def _float(x: float) -> str:
    """``x`` to six significant digits, always spelt as a YAML float (a ROS parameter's type is what it is spelt as:
    ``10`` is an integer, ``1e-05`` a string).
    """
    text = f"{x:.6g}"
    if text in ("inf", "-inf", "nan"):
        return {"inf": ".inf", "-inf": "-.inf", "nan": ".nan"}[text]
    mantissa, _, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + ("e" + exponent if exponent else "")


def params_text(c: Commissioned) -> str:
    """The ROS 2 parameter file of ``c`` (layout of ``config/ship_heading.yaml``), with the derivation's numbers."""
    s, d, desc = c.settings, c.design, c.description
    k = desc.kind
    veh = get_vehicle(desc.vehicle)
    p = lambda xs: "[" + ", ".join(_float(x) for x in xs) + "]"   # noqa: E731
    f = _float
    rough = ", ".join(f"{n}: {desc.parameters[n].value:g} (× {desc.parameters[n].factor:g})"
                      for n in veh.parameter_names)
    lines = [
        f"# {desc.name}: commissioned by `commission` from {desc.source or 'a description'} (rules: "
        "docs/theory/commissioning.md).",
        f"# Kind {desc.vehicle} ({k.mode} mode, {k.damping_form} damping); units: {k.units}.",
        f"# Rough model {rough}, T: {desc.time_constant.value:g} s (× {desc.time_constant.factor:g}).",
        f"# τ_v = m/d = {d.tau_v:.4g} s (d linearised: {d.damping_linear:.4g}); ω_b = {d.bandwidth:.4g} rad/s; "
        f"adaptation time τ_a = {d.adaptation_time:.4g} s.",
        "# true_values are the rough model (reproduce's plant unless --true); initial estimates the same.",
        "/**:",
        "  ros__parameters:",
        f"    example: {k.example}            # the example of this kind (campaign --example {k.example})",
        f"    vehicle: {desc.vehicle}",
        f"    mode: {k.mode}",
        "    law: theorem",
        f"    sample_rate_hz: {f(desc.sample_rate_hz)}",
        "    hold_compensation: true",
        f"    duration_s: {f(s.duration_s)}        # {d.duration_s / d.tau_v:.0f} τ_v, whole program periods",
        "    substeps: 20",
        "    seed: 0",
        "    true_values: {" + ", ".join(f"{n}: {f(v)}" for n, v in s.true_values.items()) + "}",
        "    initial_estimates: {" + ", ".join(f"{n}: {f(v)}" for n, v in s.initial_estimates.items()) + "}",
        "    gains:",
        f"      k: {p(s.gains.k)}            # {'K_η, (33)' if k.mode == 'position' else 'K_v, (19)'}: "
        f"m ω_b − d (error rate ω_b)",
        f"      k_u: {p(s.gains.k_u)}          # K_u, {'(34)' if k.mode == 'position' else '(20)'}: actuator loop "
        f"K_u/T ≥ {d.k_u / desc.time_constant.high:.4g} rad/s at the slowest T",
        f"      gamma: {p(s.gains.gamma)}   # Γ, {'(35)' if k.mode == 'position' else '(21)'}: slowest adaptation "
        f"mode τ_a; RMS Φ of the program {p(d.regressor_rms)}",
        f"      alpha: {p(s.gains.alpha)}       # α, {'(36)' if k.mode == 'position' else '(22)'}: RMS u̇_d of the "
        "lightest vehicle in the box "
        f"along the program {d.drive_rate_rms:.4g}",
        f"      lam: {f(s.gains.lam)}          # λ of (28), ω_b/2" if k.mode == "position" else
        f"      lam: {f(s.gains.lam)}          # unused in velocity mode",
        f"    limits:                     # the vessel's own units; worst-case need {d.worst_command:.4g} "
        f"(|u|) and {d.worst_rate:.4g} (|u̇|) ≤ {COMMAND_FRACTION:g} × these",
        f"      u_min: {p(s.limits.u_min)}",
        f"      u_max: {p(s.limits.u_max)}",
        f"      rate_max: {p(s.limits.rate_max)}",
        "    adaptation:                 # box: the stated uncertainty widened × 1.5 on each side",
        f"      theta_min: {p(s.adaptation.theta_min)}",
        f"      theta_max: {p(s.adaptation.theta_max)}",
        f"      T_min: {p(s.adaptation.T_min)}",
        f"      T_max: {p(s.adaptation.T_max)}",
        "      freeze_on_saturation: true",
        f"      excitation_threshold: {f(s.adaptation.excitation_threshold)}  # adapt while the reference moves "
        f"(gate open {100 * d.excitation_duty:.0f} % of the program)",
        f"      actuator_feedback_sigma: {f(s.adaptation.actuator_feedback_sigma)}  # the described actuator "
        "feedback σ",
        f"      vehicle_time_s: {f(s.adaptation.vehicle_time_s)}  # τ_v = m/d of the rough model: the real-sensor "
        "gain decay's clock (docs/notes/bias-on-slow-vessels.md)",
        "    reference:",
        f"      omega: {f(s.reference.omega)}",
        "      zeta: 1.0",
        f"      rate_limit: {p(s.reference.rate_limit)}   # |ẍ_d| ≤ {d.accel_bound:.4g}, |x⃛_d| ≤ {d.jerk_bound:.4g}",
        f"      lower: {p(s.reference.lower)}",
        f"      upper: {p(s.reference.upper)}" + ("" if k.angular else
                                                 "   # the top speed the thrust holds for the worst damping"),
        "      # excitation program: " + ("heading steps +A, 0, −A, 0" if k.mode == "position" else "speed steps")
        + f", each held {d.repeat_period / len(d.schedule_times):g} s, repeating (the guide Your own vehicle, "
        "'Excitation programs')",
        f'      program: "{s.reference.program}"',
    ]
    return "\n".join(lines) + "\n"


__all__ = ["KINDS", "Commissioned", "CommissioningError", "DescriptionError", "Kind", "VehicleDescription",
           "commission", "description_from_mapping", "load_description", "params_text"]
