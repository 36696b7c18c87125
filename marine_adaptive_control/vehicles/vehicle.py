"""The type of a registry entry: :class:`Vehicle` (data, controller view, plant, frame embedding, defaults)
and its default limits (:class:`DefaultLimits`). The registry (:mod:`marine_adaptive_control.vehicles`)
imports every vehicle module, each of which builds its entry from these types.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping, Optional, Tuple

from marine_vehicle_data import VehicleData

from ..core.estimator_config import NO_OVERRIDES, EstimatorOverrides
from ..core.null_space_dither import SineDither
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


#: The gains of a per-axis PID baseline (:class:`~..core.pid_baseline.PIDGains`), in this order.
PID_GAIN_NAMES = ("k_p", "k_v", "k_i", "i_max")


@dataclass(frozen=True)
class PIDBaseline:
    """A per-axis PID baseline the vehicle's examples are compared with (:class:`~..core.pid_baseline.PerAxisPID`).

    Attributes:
        gains: its default gains, :data:`PID_GAIN_NAMES` → one value per DOF (the settings' ``pid.*`` replace them).
        inertia_names: the parameters whose initial estimates scale its acceleration targets, one per DOF.
    """

    gains: Mapping[str, Tuple[float, ...]]
    inertia_names: Tuple[str, ...]


@dataclass(frozen=True)
class RealSensorAdaptation:
    """What the vehicle's adaptive law changes with real sensors besides its estimator
    (:attr:`Vehicle.real_sensor_estimator`): applied by :func:`~marine_adaptive_control.runs.assembly.run` to an
    adaptive run with a sensor suite.

    Attributes:
        inertia_floor: the projection's lower bound of the ``inertia_names`` parameters as this fraction of their
            initial estimates (None: the settings' bounds).
        alpha: α of every actuator (None: the settings').
        dither_amplitude_n, dither_frequency_hz: a sine dither per group of ``thruster_groups`` added to u_d in
            B's null space (:class:`~marine_adaptive_control.core.null_space_dither.DitheredLaw`; amplitude 0: none).
        thruster_groups: the actuator index groups whose null-space pattern of B carries the dither.
        inertia_names: the parameters ``inertia_floor`` bounds.
    """

    inertia_floor: Optional[float]
    alpha: Optional[float]
    dither_amplitude_n: Tuple[float, ...]
    dither_frequency_hz: Tuple[float, ...]
    thruster_groups: Tuple[Tuple[int, ...], ...] = ()
    inertia_names: Tuple[str, ...] = ()

    def dither(self):
        """The :class:`~marine_adaptive_control.core.null_space_dither.SineDither`, or None (no amplitude)."""
        if not any(self.dither_amplitude_n):
            return None
        return SineDither(self.dither_amplitude_n, self.dither_frequency_hz)

    def summary(self) -> dict:
        """Its values for a run's summary (α, dither, inertia floor)."""
        return {"inertia_floor": self.inertia_floor, "alpha": self.alpha,
                "dither_amplitude_n": self.dither_amplitude_n, "dither_frequency_hz": self.dither_frequency_hz}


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
        real_sensor_adaptation: what its adaptive law changes with real sensors besides the estimator
            (:class:`RealSensorAdaptation`), or None: nothing.
        pid_baseline: the per-axis PID baseline its examples are compared with (:class:`PIDBaseline`; the
            ``thrusters_and_pose`` summary), or None.
        targets: the figures of merit its examples are judged against, by sensor kind (``ideal``; ``real``: any
            other profile), figure → bound (the ``thrusters_and_pose`` summary); empty: none.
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
    real_sensor_adaptation: Optional[RealSensorAdaptation] = None
    pid_baseline: Optional[PIDBaseline] = None
    targets: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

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
        pid = self.pid_baseline
        if pid is not None and (set(pid.gains) != set(PID_GAIN_NAMES) or len(pid.inertia_names) != self.data.n
                                or any(len(v) != self.data.n for v in pid.gains.values())):
            raise ValueError(f"{self.data.name}: pid_baseline needs {PID_GAIN_NAMES} and inertia_names, "
                             f"{self.data.n} values each")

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
