"""The types of a vehicle's shared data: :class:`VehicleData` and its :class:`Thruster` entries.

Standard library only; the vehicle modules of :mod:`marine_vehicle_data` each define one ``DATA`` of these types.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping, Optional, Tuple


@dataclass(frozen=True)
class Thruster:
    """One thruster: a unit command gives the force ``direction`` [N per unit command] at ``position`` [m].

    Attributes:
        name: actuator name (a joint name on the ROS side).
        position: (x, y, z) in the body frame FRD [m].
        direction: (f_x, f_y, f_z), the force of a unit command in the body frame FRD.
    """

    name: str
    position: Tuple[float, float, float]
    direction: Tuple[float, float, float]


@dataclass(frozen=True)
class VehicleData:
    """What plant and controller must agree on for one vehicle.

    Attributes:
        name: vehicle key (``rov_surge``, ...).
        dof_names: the n DOF of v, in order (e.g. ``("surge", "sway", "yaw")``).
        actuator_names: the p actuators, in the order of u and u_c.
        parameter_names: the q entries of θ, in the regressor's order (the paper's names).
        time_constant_names: the p actuator time constants, in actuator order.
        true_values: default true value of every parameter and time constant (name → value, SI or
            the paper's normalised units), read-only.
        thrusters: the thruster layout when the input matrix follows from geometry (None when B is
            given by the model, as for the 1-DOF examples where B = 1).
        typical_sensors: the vehicle's ``typical`` sensor profile (:data:`marine_sim.sensors.TYPICAL`, sources in
            docs/guides/sensors.md), read-only: measured quantity (``eta``, ``v``, ``v_dot``, ``u``) → (rate_hz,
            σ, bias, source), or a list of (components, rate_hz, σ, bias, source) for a quantity measured in
            parts; a quantity left out is not measured. None: the vehicle has no typical profile (``ideal``
            only).
    """

    name: str
    dof_names: Tuple[str, ...]
    actuator_names: Tuple[str, ...]
    parameter_names: Tuple[str, ...]
    time_constant_names: Tuple[str, ...]
    true_values: Mapping[str, float]
    thrusters: Optional[Tuple[Thruster, ...]] = None
    typical_sensors: Optional[Mapping[str, object]] = None

    def __post_init__(self):
        object.__setattr__(self, "true_values", MappingProxyType(dict(self.true_values)))
        if self.typical_sensors is not None:
            object.__setattr__(self, "typical_sensors", MappingProxyType(dict(self.typical_sensors)))
        names = self.parameter_names + self.time_constant_names
        if set(names) != set(self.true_values) or len(set(names)) != len(names):
            raise ValueError(f"{self.name}: true_values must name each parameter and time constant once")
        if len(self.time_constant_names) != len(self.actuator_names):
            raise ValueError(f"{self.name}: one time constant per actuator")
        if self.thrusters is not None and tuple(t.name for t in self.thrusters) != self.actuator_names:
            raise ValueError(f"{self.name}: thrusters must be the actuators, in order")

    @property
    def n(self) -> int:
        return len(self.dof_names)

    @property
    def p(self) -> int:
        return len(self.actuator_names)
