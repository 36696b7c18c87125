"""Typed, validated run settings — one source for config files, the command line and ROS parameters.

Every setting is a field of a frozen dataclass with metadata (description, unit, range). The YAML files
in ``config/`` are ROS 2 parameter files (``/**: ros__parameters: ...``); nested keys become dotted ROS
parameter names (``gains.k_u``). :func:`parameter_table` lists them with their descriptors, from which the
ROS nodes declare their parameters.

Per-vehicle values (true parameters, initial estimates) are maps keyed by the paper's names (``m``,
``d0``, ``T`` for the ROV; ``m``, ``d``, ``T`` for the ship), which the vehicle registry
(:mod:`..vehicles`) defines. :func:`~.vehicle_settings.resolve` turns the settings into one frozen,
per-vehicle object (lists broadcast and length-checked against the registry's names).

Time: the settings give the controller rate ``sample_rate_hz`` [Hz]; the one name of its period is
``sample_time`` [s] (= 1 / sample_rate_hz), here and in the resolved settings.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from marine_sim.faults import SPEC_SYNTAX, FaultError, FaultSchedule, parse_schedule

from ..core.excitation import SYNTAX as EXCITATION_SYNTAX
from ..core.excitation import ExcitationError, parse_program
from ..vehicles import KEYS as VEHICLES
from ..vehicles import get as get_vehicle
from .package_data import data_dir

LAWS = ("theorem", "known", "negligible_actuator")
MODES = ("velocity", "position")


class SettingsError(ValueError):
    """A setting is missing, of the wrong type or out of range; the message names it."""


def _f(default, description, unit="", lo=None, hi=None, **kw):
    return field(default=default, metadata={"description": description, "unit": unit, "range": (lo, hi), **kw})


def _l(default, description, unit="", lo=None, hi=None):
    return field(default_factory=lambda: tuple(default),
                 metadata={"description": description, "unit": unit, "range": (lo, hi)})


@dataclass(frozen=True)
class GainSettings:
    """Gains; each list holds the diagonal (one value, or one per DOF / actuator / parameter)."""

    k: tuple = _l([1.0], "K_v (velocity mode, (19)) or K_η (position mode, (33)) diagonal, ≥ 0", "", 0.0, 1e6)
    k_u: tuple = _l([2.0], "K_u diagonal of (20)/(34), > 0", "", 1e-9, 1e6)
    gamma: tuple = _l([10.0], "Γ diagonal of (21)/(35), > 0", "", 1e-9, 1e9)
    alpha: tuple = _l([1.0], "α_i of (22)/(36), > 0", "", 1e-9, 1e9)
    lam: float = _f(1.0, "λ of s = η̃̇ + λη̃ (28), position mode", "1/s", 1e-6, 1e3)


@dataclass(frozen=True)
class ReferenceSettings:
    """Reference model and set-point schedule (see :mod:`..core.reference`)."""

    omega: float = _f(1.0, "natural frequency ω of the 3rd-order reference model", "rad/s", 1e-3, 1e3)
    zeta: float = _f(1.0, "relative damping ζ of the reference model (≥ 1)", "", 1.0, 10.0)
    rate_limit: tuple = _l([0.5], "largest set-point rate per DOF (m/s² for speed, rad/s for heading)", "", 1e-9, 1e6)
    lower: tuple = _l([-math.inf], "set-point lower clamp per DOF", "")
    upper: tuple = _l([math.inf], "set-point upper clamp per DOF", "")
    schedule_times: tuple = _l([0.0], "set-point switch times of the offline schedule", "s", 0.0, None)
    schedule_values: tuple = _l([1.0], "set-points, one per switch time and DOF (row-major)", "")
    repeat_period: float = _f(0.0, "period after which the schedule repeats (0: no repeat)", "s", 0.0, None)
    program: str = _f("", f"excitation program replacing schedule_times/values/repeat_period: {EXCITATION_SYNTAX} "
                      "(empty: the schedule; see the guide Your own vehicle, 'Excitation programs')", "",
                      omit_empty=True)

    @property
    def excitation(self):
        """The typed program (:mod:`..core.excitation`), or None when the schedule is given instead."""
        return parse_program(self.program)


@dataclass(frozen=True)
class LimitSettings:
    """Actuator magnitude and rate limits (one value, or one per actuator); the simulator enforces them
    physically and the controller clips its command to them (``core/protection.py``).

    ``LimitSettings()`` is unlimited; a parameter file that leaves a limit out gets the vehicle's
    default (:func:`from_mapping`, the registry's :class:`~..vehicles.DefaultLimits`).
    """

    u_min: tuple = _l([-math.inf], "actuator command lower limit", "actuator units")
    u_max: tuple = _l([math.inf], "actuator command upper limit", "actuator units")
    rate_max: tuple = _l([math.inf], "actuator rate limit |u̇|", "actuator units/s", 1e-12, None)


@dataclass(frozen=True)
class AdaptationSettings:
    """Projection box of the estimates and anti-windup (``core/protection.py``).

    ``AdaptationSettings()`` has no box for θ̂ and T̂ ≥ 1e-3; a parameter file that leaves a bound out
    gets the vehicle's default (:func:`from_mapping`, the registry's :class:`~..vehicles.DefaultLimits`).
    """

    theta_min: tuple = _l([-math.inf], "lower bounds of θ̂ (one value, or one per parameter)", "")
    theta_max: tuple = _l([math.inf], "upper bounds of θ̂", "")
    T_min: tuple = _l([1e-3], "lower bound of each T̂ (> 0)", "s", 1e-9, None)
    T_max: tuple = _l([math.inf], "upper bound of each T̂", "s", 1e-9, None)
    freeze_on_saturation: bool = _f(True, "freeze adaptation while an actuator saturates (anti-windup; with "
                                          "typical/harsh sensors the 1-DOF examples do not freeze θ̂, "
                                          "docs/notes/campaign-targets.md, 'Runs on a bound')", "")
    excitation_threshold: float = _f(0.0, "adapt only while the desired trajectory moves faster than this "
                                     "fraction of its rate/acceleration bounds (0: always adapt)", "", 0.0, 1.0)
    dead_zone: float = _f(0.0, "dead zone ε on the adaptation error ‖ṽ‖ or ‖J⁻¹s‖ (0: off)", "m/s or rad/s", 0.0, 1e6)
    projected_feedforward: bool = _f(False, "compute the feed-forward u̇_d with the projected θ̂̇ (the rate θ̂ moves "
                                     "at on a bound; on for bluerov2_heavy, docs/notes/bluerov2-heavy.md)", "")
    actuator_feedback_sigma: float = _f(0.0, "σ per sample of the actuator feedback, for T̂'s identifier with "
                                        "typical/harsh sensors (one-DOF vehicles; 0: the sensor profile's; "
                                        "docs/notes/campaign-targets.md, 'T̂ from the actuator channel')",
                                        "actuator units", 0.0, 1e6)
    vehicle_time_s: float = _f(0.0, "the vehicle's own time constant τ_v (m/d, linearised at the nominal speed): "
                               "with typical/harsh sensors the decreasing adaptation gain's delay and time are "
                               "stretched by τ_v over the shipped example's when longer (0: as shipped; "
                               "docs/notes/bias-on-slow-vessels.md)", "s", 0.0, 1e6)


@dataclass(frozen=True)
class NoiseSettings:
    """White measurement noise (standard deviations; 0 = off), drawn with ``seed``."""

    v: float = _f(0.0, "velocity measurement noise σ", "m/s or rad/s", 0.0, 1e3)
    v_dot: float = _f(0.0, "acceleration measurement noise σ", "m/s² or rad/s²", 0.0, 1e3)
    eta: float = _f(0.0, "position/heading measurement noise σ", "m or rad", 0.0, 1e3)
    u: float = _f(0.0, "actuator state measurement noise σ", "", 0.0, 1e3)


def _o(description, unit="", lo=None, hi=None, lo_open=False):
    """A list setting only some vehicles take: empty (unset) by default, and then left out of the settings'
    mapping (:func:`to_mapping`) and parameter table.
    """
    return field(default=(), metadata={"description": description, "unit": unit, "range": (lo, hi),
                                       "lo_open": lo_open, "optional": True})


@dataclass(frozen=True)
class PIDSettings:
    """Gains of the per-axis PID baseline (:mod:`..core.pid_baseline`) of a vehicle that has one
    (:attr:`..vehicles.Vehicle.pid_baseline`): one value, or one per DOF; unset: the vehicle's.
    """

    k_p: tuple = _o("PID baseline: position / attitude gain K_p (> 0)", "1/s", 0.0, 1e6, lo_open=True)
    k_v: tuple = _o("PID baseline: velocity / rate proportional gain K_v (> 0)", "1/s", 0.0, 1e6, lo_open=True)
    k_i: tuple = _o("PID baseline: velocity / rate integral gain K_i (≥ 0)", "1/s²", 0.0, 1e6)
    i_max: tuple = _o("PID baseline: bound of the velocity-error integral (> 0)", "m or rad", 0.0, 1e6,
                      lo_open=True)


def split_fault_specs(text: str) -> list:
    """The spec strings of a ``faults.schedule`` text (``;``-separated; blanks ignored)."""
    return [x.strip() for x in text.split(";") if x.strip()]


@dataclass(frozen=True)
class FaultSettings:
    """Faults scheduled on the simulated vehicle and its sensors (``marine_sim.faults``, docs/guides/faults.md).

    One text, so that it is one ROS string parameter: spec strings separated by ``;``, each validated when the
    settings are made (:func:`marine_sim.faults.parse_fault`).
    """

    schedule: str = _f("", f"faults, ';'-separated, each {SPEC_SYNTAX} (empty: none)", "")

    @property
    def events(self) -> FaultSchedule:
        """The typed schedule (:class:`marine_sim.faults.FaultSchedule`)."""
        return parse_schedule(split_fault_specs(self.schedule))


@dataclass(frozen=True)
class RunSettings:
    """Everything that defines one run of an example."""

    example: str = _f("rov_speed", "example name", "")
    vehicle: str = _f("rov_surge", "vehicle: a registered key, or a scalar kind's damping form "
                      "<kind>:<linear|quadratic|linear_quadratic>[+bias] (see the guide Your own vehicle)", "",
                      choices=VEHICLES)
    mode: str = _f("velocity", "velocity (Theorem 1) or position (Theorem 2) control", "", choices=MODES)
    law: str = _f("theorem", "theorem (adaptive, with actuator), known (Lemma 1 / known θ, T) or "
                  "negligible_actuator (Remarks 2-3)", "", choices=LAWS)
    sample_rate_hz: float = _f(10.0, "controller rate", "Hz", 0.1, 1e4)
    hold_compensation: bool = _f(True, "correct the law for the zero-order hold (see laws.held_command)", "")
    duration_s: float = _f(150.0, "run length", "s", 0.0, 1e7)
    substeps: int = _f(20, "RK4 steps per sample in the plant", "", 1, 100000)
    seed: int = _f(0, "random seed (measurement noise)", "", 0, 2 ** 31 - 1)
    initial_pose: tuple = _o("η(0), the run's starting pose, one value per DOF (unset: at rest at the origin; "
                             "offline runs only, the ROS simulator starts at η = 0)", "m or rad")
    true_values: dict = field(default_factory=dict, metadata={"description": "true plant parameters", "unit": ""})
    initial_estimates: dict = field(default_factory=dict,
                                    metadata={"description": "initial θ̂ and T̂", "unit": ""})
    gains: GainSettings = field(default_factory=GainSettings)
    reference: ReferenceSettings = field(default_factory=ReferenceSettings)
    limits: LimitSettings = field(default_factory=LimitSettings)
    adaptation: AdaptationSettings = field(default_factory=AdaptationSettings)
    noise: NoiseSettings = field(default_factory=NoiseSettings)
    pid: PIDSettings = field(default_factory=PIDSettings)
    faults: FaultSettings = field(default_factory=FaultSettings)

    def __post_init__(self):
        _check_fields(self, "")
        try:
            parse_schedule(split_fault_specs(self.faults.schedule))
        except FaultError as exc:
            raise SettingsError(f"faults.schedule: {exc}") from None
        veh = get_vehicle(self.vehicle)
        names = set(veh.parameter_names) | set(veh.time_constant_names)
        for key in ("true_values", "initial_estimates"):
            given = getattr(self, key)
            for name, val in given.items():
                if name not in names:
                    raise SettingsError(f"{key}.{name}: unknown for vehicle {self.vehicle}; "
                                        f"expected names {sorted(names)}")
                if not isinstance(val, (int, float)) or isinstance(val, bool) or not math.isfinite(val):
                    raise SettingsError(f"{key}.{name}: expected a finite number, got {val!r}")
            object.__setattr__(self, key, {k: float(v) for k, v in given.items()})
        for name in veh.time_constant_names:
            for key in ("true_values", "initial_estimates"):
                if name in getattr(self, key) and getattr(self, key)[name] <= 0:
                    raise SettingsError(f"{key}.{name}: a time constant must be > 0")
        ref = self.reference
        n = veh.n
        if self.initial_pose and len(self.initial_pose) != n:
            raise SettingsError(f"initial_pose: expected {n} values (one per {', '.join(veh.dof_names)}), "
                                f"got {len(self.initial_pose)}")
        try:
            program = parse_program(ref.program)
        except ExcitationError as exc:
            raise SettingsError(f"reference.program: {exc}") from None
        if program is not None:
            if len(ref.schedule_times) > 1 or ref.repeat_period:
                raise SettingsError("reference.program replaces reference.schedule_times/schedule_values/"
                                    "repeat_period: give the program or a schedule, not both")
        elif len(ref.schedule_values) != n * len(ref.schedule_times):
            raise SettingsError(f"reference.schedule_values: need {n} value(s) per switch time "
                                f"({n * len(ref.schedule_times)} in all), got {len(ref.schedule_values)}")

    @property
    def sample_time(self) -> float:
        """The controller's sample period h = 1 / sample_rate_hz [s]."""
        return 1.0 / self.sample_rate_hz

    def replace(self, **changes) -> "RunSettings":
        return dataclasses.replace(self, **changes)


def _check_fields(obj, prefix):
    for f in dataclasses.fields(obj):
        name = prefix + f.name
        val = getattr(obj, f.name)
        meta = f.metadata
        factory = f.default_factory if f.default_factory is not dataclasses.MISSING else None
        expected = factory() if factory is not None else f.default
        if dataclasses.is_dataclass(expected):
            if not dataclasses.is_dataclass(val):
                raise SettingsError(f"{name}: expected a group of settings, got {val!r}")
            _check_fields(val, name + ".")
            continue
        if isinstance(expected, dict):
            if not isinstance(val, dict):
                raise SettingsError(f"{name}: expected a mapping of name: value, got {val!r}")
            continue
        if isinstance(val, dict) or dataclasses.is_dataclass(val):
            raise SettingsError(f"{name}: expected a single value, got a mapping")
        ftype = type(expected)
        if ftype is tuple:
            if isinstance(val, (int, float)) and not isinstance(val, bool):
                val = (val,)
            if meta.get("optional") and isinstance(val, (list, tuple)) and not val:
                object.__setattr__(obj, f.name, ())
                continue
            if not isinstance(val, (list, tuple)) or not val:
                raise SettingsError(f"{name}: expected a non-empty list of numbers, got {val!r}")
            try:
                val = tuple(float(x) for x in val)
            except (TypeError, ValueError):
                raise SettingsError(f"{name}: expected numbers, got {val!r}") from None
            items = val
        elif ftype is bool:
            if not isinstance(val, bool):
                raise SettingsError(f"{name}: expected true or false, got {val!r}")
            items = ()
        elif ftype is int:
            if isinstance(val, bool) or not isinstance(val, int):
                if isinstance(val, float) and val.is_integer():
                    val = int(val)
                else:
                    raise SettingsError(f"{name}: expected an integer, got {val!r}")
            items = (val,)
        elif ftype is float:
            if isinstance(val, bool) or not isinstance(val, (int, float)):
                raise SettingsError(f"{name}: expected a number, got {val!r}")
            val = float(val)
            items = (val,)
        else:  # str
            if not isinstance(val, str):
                raise SettingsError(f"{name}: expected a string, got {val!r}")
            if "choices" in meta and val not in meta["choices"]:
                raise SettingsError(f"{name}: {val!r} is not one of {list(meta['choices'])}")
            items = ()
        lo, hi = meta.get("range", (None, None))
        for x in items:
            if isinstance(x, float) and math.isnan(x):
                raise SettingsError(f"{name}: NaN is not allowed")
            if lo is not None and meta.get("lo_open") and x <= lo:
                raise SettingsError(f"{name}: {x:g} must be > {lo:g}")
            if lo is not None and x < lo:
                raise SettingsError(f"{name}: {x:g} is below the minimum {lo:g}")
            if hi is not None and x > hi:
                raise SettingsError(f"{name}: {x:g} is above the maximum {hi:g}")
        object.__setattr__(obj, f.name, val)


# -- YAML / dotted-name conversion ---------------------------------------------------------------

def from_mapping(data: dict) -> RunSettings:
    """Settings from a nested mapping (the ``ros__parameters`` of a config file); unknown keys are errors.

    An actuator limit or projection bound (``limits.*``, ``adaptation.theta_min`` ... ``T_max``) the
    mapping leaves out is the named vehicle's default (:attr:`..vehicles.Vehicle.limits`).
    """
    return _build(RunSettings, with_vehicle_limits(data or {}), "")


def with_vehicle_limits(data):
    """``data`` with the vehicle's default limits (:class:`..vehicles.DefaultLimits`) under what it gives.

    The vehicle is ``data["vehicle"]`` (else the default one). ``data`` is returned as it is when it is
    not a mapping or names no registered vehicle, and a group that is not a mapping is left as given:
    the settings' own checks then name the error.
    """
    if not isinstance(data, dict):
        return data
    try:
        veh = get_vehicle(data.get("vehicle", RunSettings.__dataclass_fields__["vehicle"].default))
    except ValueError:
        return data
    out = dict(data)
    for group, defaults in veh.limits.settings().items():
        given = out.get(group, {})
        if isinstance(given, dict):
            out[group] = {**defaults, **given}
    return out


def _build(cls, data, prefix):
    if not isinstance(data, dict):
        raise SettingsError(f"{prefix.rstrip('.') or 'settings'}: expected a mapping, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, val in data.items():
        if key not in fields:
            raise SettingsError(f"{prefix}{key}: unknown setting; known: {sorted(fields)}")
        f = fields[key]
        sub = f.default_factory() if f.default_factory is not dataclasses.MISSING else None
        if dataclasses.is_dataclass(sub):
            kwargs[key] = _build(type(sub), val, prefix + key + ".")
        elif isinstance(sub, dict):
            if not isinstance(val, dict):
                raise SettingsError(f"{prefix}{key}: expected a mapping of name: value")
            kwargs[key] = dict(val)
        else:
            kwargs[key] = val
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise SettingsError(str(exc)) from None


def unset(f, val) -> bool:
    """Whether field ``f`` holds ``val`` unset: an optional setting left empty, or a group of only those."""
    if dataclasses.is_dataclass(val):
        fields = dataclasses.fields(val)
        return bool(fields) and all(unset(g, getattr(val, g.name)) for g in fields)
    return bool(f.metadata.get("optional")) and val == ()


def to_mapping(settings) -> dict:
    """The nested mapping of a settings object (inverse of :func:`from_mapping`); unset optional settings
    (:func:`unset`: the ones only some vehicles take) are left out, and so is a ``faults`` group with no fault and
    an empty ``reference.program``, so that the mapping (and the campaign hashes made from it,
    ``campaigns/campaign_draws.py``) of a fault-free run on a schedule is what it was before faults and programs.
    """
    out = {}
    for f in dataclasses.fields(settings):
        val = getattr(settings, f.name)
        if (unset(f, val) or (isinstance(val, FaultSettings) and val == FaultSettings())
                or (f.metadata.get("omit_empty") and val == "")):
            continue
        if dataclasses.is_dataclass(val):
            out[f.name] = to_mapping(val)
        elif isinstance(val, tuple):
            out[f.name] = list(val)
        elif isinstance(val, dict):
            out[f.name] = dict(val)
        else:
            out[f.name] = val
    return out


def config_dir() -> Path:
    """The package's ``config/`` (the shipped parameter files): the colcon share directory, else the
    pip-installed package's copy, else the source tree's (:func:`.package_data.data_dir`).
    """
    return data_dir("config")


def read_parameter_file(path):
    """The mapping of a ROS 2 parameter file (``<node or /**>: ros__parameters: {...}``) or a plain YAML
    mapping, as loaded; :class:`SettingsError` when it cannot be read or parsed.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise SettingsError(f"cannot read config {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise SettingsError(f"{path}: not valid YAML: {exc}") from None
    if isinstance(doc, dict) and len(doc) == 1:
        (only,) = doc.values()
        if isinstance(only, dict) and "ros__parameters" in only:
            doc = only["ros__parameters"]
    return doc


def load_yaml(path) -> RunSettings:
    """Read a ROS 2 parameter file (``<node or /**>: ros__parameters: {...}``) or a plain mapping."""
    doc = read_parameter_file(path)
    try:
        return from_mapping(doc)
    except SettingsError as exc:
        raise SettingsError(f"{path}: {exc}") from None


def parameter_table(settings: RunSettings) -> list:
    """Flat list of ``(dotted_name, value, description, unit, (lo, hi), choices)`` for ROS declarations."""
    rows = []

    def walk(obj, prefix):
        for f in dataclasses.fields(obj):
            val = getattr(obj, f.name)
            name = prefix + f.name
            if unset(f, val):
                continue
            meta = f.metadata
            if dataclasses.is_dataclass(val):
                walk(val, name + ".")
            elif isinstance(val, dict):
                for k, v in val.items():
                    rows.append((f"{name}.{k}", v, f"{meta.get('description', '')}: {k}", "", (None, None), None))
            else:
                rows.append((name, list(val) if isinstance(val, tuple) else val, meta.get("description", ""),
                             meta.get("unit", ""), meta.get("range", (None, None)), meta.get("choices")))
    walk(settings, "")
    return rows
