"""Vehicle *data* shared by the plant (:mod:`marine_sim`) and the controller (:mod:`marine_adaptive_control`).

Neither side owns these numbers, so neither imports the other: the plant builds its own M, C, D, g and
thrust mapping from them, the controller its own regressor Φ and input matrix B, and
``test/test_vehicle_data_agreement.py`` checks that the two agree. Standard library only (no numpy
needed): names, default parameter values and thruster geometry, nothing computed.

Frames: body positions and thrust directions are in the body frame FRD (x forward, y starboard,
z down), in metres; a thruster with command u delivers the force u · direction at its position.

One module per vehicle, each defining ``DATA`` (a :class:`VehicleData`); :data:`ALL` maps the vehicle
key to it.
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
    """

    name: str
    dof_names: Tuple[str, ...]
    actuator_names: Tuple[str, ...]
    parameter_names: Tuple[str, ...]
    time_constant_names: Tuple[str, ...]
    true_values: Mapping[str, float]
    thrusters: Optional[Tuple[Thruster, ...]] = None

    def __post_init__(self):
        object.__setattr__(self, "true_values", MappingProxyType(dict(self.true_values)))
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


from . import bluerov2_heavy, nomoto_ship, rov_6dof, rov_surge, vessel_3dof  # noqa: E402  (the modules use the classes above)

#: Every vehicle's data by key.
ALL = MappingProxyType({m.DATA.name: m.DATA for m in (rov_surge, nomoto_ship, vessel_3dof, rov_6dof,
                                                                 bluerov2_heavy)})
