"""The type of a registry entry: :class:`Vehicle` (data, controller view, plant, frame embedding, defaults)
and its default limits (:class:`DefaultLimits`). The registry (:mod:`marine_adaptive_control.vehicles`)
imports every vehicle module, each of which builds its entry from these types.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping, Optional, Tuple

from marine_vehicle_data import VehicleData

from ..core.estimator_config import NO_OVERRIDES, EstimatorOverrides
from ..core.vehicles import VehicleSpec
from .frames import PlanarEmbedding


@dataclass(frozen=True)
class DefaultLimits:
    """A vehicle's default actuator limits and projection box; each tuple holds one value for all, or
    one per actuator (``u_min``, ``u_max``, ``rate_max``, ``T_min``, ``T_max``: p) or per parameter
    of θ (``theta_min``, ``theta_max``: q). The settings of the same names (``limits.*``,
    ``adaptation.*``) default to them; explicit settings win.

    Attributes:
        u_min, u_max: actuator command magnitude limits [actuator units].
        rate_max: actuator rate limits |u̇| [actuator units/s], > 0.
        theta_min, theta_max: projection box of θ̂ (the vehicle's default true values lie inside).
        T_min, T_max: projection box of each T̂ [s], 0 < T_min.
    """

    u_min: Tuple[float, ...]
    u_max: Tuple[float, ...]
    rate_max: Tuple[float, ...]
    theta_min: Tuple[float, ...]
    theta_max: Tuple[float, ...]
    T_min: Tuple[float, ...]
    T_max: Tuple[float, ...]

    #: Which settings group each field belongs to, and over which names it runs.
    GROUPS = {"u_min": ("limits", "actuator"), "u_max": ("limits", "actuator"), "rate_max": ("limits", "actuator"),
              "theta_min": ("adaptation", "parameter"), "theta_max": ("adaptation", "parameter"),
              "T_min": ("adaptation", "actuator"), "T_max": ("adaptation", "actuator")}

    def settings(self) -> dict:
        """The limits as nested settings: ``{"limits": {"u_min": [...], ...}, "adaptation": {"theta_min": ...}}``."""
        out = {"limits": {}, "adaptation": {}}
        for name, (group, _kind) in self.GROUPS.items():
            out[group][name] = [float(x) for x in getattr(self, name)]
        return out

    def check(self, data: VehicleData) -> None:
        """Raise ``ValueError`` unless every list has 1 or p/q finite-or-±inf values, lower < upper,
        ``rate_max`` > 0, 0 < ``T_min`` ≤ ``T_max``, and ``data``'s default true values lie in the box.
        """
        sizes = {"actuator": data.p, "parameter": len(data.parameter_names)}
        full = {}
        for name, (_group, kind) in self.GROUPS.items():
            vals = tuple(float(x) for x in getattr(self, name))
            if len(vals) not in (1, sizes[kind]) or any(math.isnan(x) for x in vals):
                raise ValueError(f"{data.name}: default limit {name} needs 1 or {sizes[kind]} numbers, got {vals}")
            full[name] = vals * sizes[kind] if len(vals) == 1 else vals
        theta = [data.true_values[k] for k in data.parameter_names]
        T = [data.true_values[k] for k in data.time_constant_names]
        if (any(lo >= hi for lo, hi in zip(full["u_min"], full["u_max"])) or min(full["rate_max"]) <= 0
                or min(full["T_min"]) <= 0
                or not all(lo <= x <= hi for lo, x, hi in zip(full["theta_min"], theta, full["theta_max"]))
                or not all(lo <= x <= hi for lo, x, hi in zip(full["T_min"], T, full["T_max"]))):
            raise ValueError(f"{data.name}: default limits need u_min < u_max, rate_max > 0, T_min > 0 and the "
                             f"default true values inside [theta_min, theta_max] and [T_min, T_max]")


@dataclass(frozen=True)
class Vehicle:
    """One registered vehicle.

    Attributes:
        data: the data plant and controller share (names, defaults, thrusters).
        spec: ``spec()`` → the controller's :class:`VehicleSpec` (Φ, J, B), built from ``data``.
        plant: ``plant(values, substeps=..., limits=...)`` → the simulated vehicle with the true
            parameters ``values`` (a full name → value map, see :attr:`true_values`).
        embedding: the vehicle's place in the horizontal plane for the ROS topics.
        default_setpoint: one set-point per DOF for the default settings (speed or heading units).
        description: one line for help texts.
        limits: the default actuator limits and projection box (:class:`DefaultLimits`).
        limits_from_datasheet: the default actuator limits are the real actuators' (a datasheet's), not
            a normalised bound: ``identify`` models the actuators' saturation at them.
        datasheet_estimates: published estimates of every parameter and time constant (name → value),
            where ``identify`` starts when the log gives none; None: start from the default true values.
        real_sensor_estimator: how its estimator with real sensors differs from the shared real-sensor preset
            (:class:`~marine_adaptive_control.core.estimator_config.EstimatorOverrides`; default none;
            :func:`~marine_adaptive_control.runs.assembly.estimator_config`).
    """

    data: VehicleData
    spec: Callable[[], VehicleSpec]
    plant: Callable[..., object]
    embedding: PlanarEmbedding
    default_setpoint: Tuple[float, ...]
    description: str
    limits: DefaultLimits
    limits_from_datasheet: bool = False
    datasheet_estimates: Optional[Mapping[str, float]] = None
    real_sensor_estimator: EstimatorOverrides = NO_OVERRIDES

    def __post_init__(self):
        if len(self.default_setpoint) != self.data.n or self.embedding.n != self.data.n:
            raise ValueError(f"{self.data.name}: default_setpoint and embedding need {self.data.n} DOF")
        if not isinstance(self.limits, DefaultLimits):
            raise ValueError(f"{self.data.name}: limits must be a DefaultLimits, got {self.limits!r}")
        if not isinstance(self.real_sensor_estimator, EstimatorOverrides):
            raise ValueError(f"{self.data.name}: real_sensor_estimator must be an EstimatorOverrides, "
                             f"got {self.real_sensor_estimator!r}")
        self.limits.check(self.data)
        names = set(self.data.parameter_names + self.data.time_constant_names)
        if self.datasheet_estimates is not None and set(self.datasheet_estimates) != names:
            raise ValueError(f"{self.data.name}: datasheet_estimates need exactly the names {sorted(names)}")

    @property
    def name(self) -> str:
        return self.data.name

    @property
    def dof_names(self) -> tuple:
        return self.data.dof_names

    @property
    def actuator_names(self) -> tuple:
        return self.data.actuator_names

    @property
    def parameter_names(self) -> tuple:
        return self.data.parameter_names

    @property
    def time_constant_names(self) -> tuple:
        return self.data.time_constant_names

    @property
    def estimate_names(self) -> tuple:
        """θ̂ then T̂ names, the order of the ``estimates`` topic and the summaries."""
        return self.data.parameter_names + self.data.time_constant_names

    @property
    def true_values(self) -> Mapping[str, float]:
        """Default true value of every parameter and time constant (read-only)."""
        return self.data.true_values

    @property
    def n(self) -> int:
        return self.data.n

    @property
    def p(self) -> int:
        return self.data.p

    @property
    def q(self) -> int:
        return len(self.data.parameter_names)
