"""The vehicle registry: one module per vehicle, one line per vehicle in :data:`REGISTRY`.

A registered vehicle (:class:`Vehicle`) brings together everything the package knows of it:

* its shared data (:mod:`marine_vehicle_data`): names of DOFs, actuators, parameters and time
  constants, default true values, thruster layout;
* the controller's view (:class:`~marine_adaptive_control.core.vehicles.VehicleSpec`: Φ, J, B), with B
  computed here from the data, independently of the plant;
* the plant (:mod:`marine_sim.models`), which computes its own M, C, D, g and thrust mapping;
* the frame embedding of its (η, v, v̇) in the ROS topics (:mod:`marine_adaptive_control.frames`);
* the default set-point of the default settings (one value per DOF).

Every entry point (``reproduce``, the simulator, controller, reference publisher and recorder nodes,
``replay --report``) looks vehicles up here; the ``vehicle`` setting offers exactly the registered
keys, and ``test/test_vehicle_registry.py`` runs each of them through every entry point. How to add
one: ``docs/adding_a_vehicle.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Tuple

from marine_vehicle_data import VehicleData

from ..core.vehicles import VehicleSpec
from ..frames import PlanarEmbedding


class UnknownVehicleError(ValueError):
    """A vehicle key that is not registered; the message lists the registered keys."""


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
    """

    data: VehicleData
    spec: Callable[[], VehicleSpec]
    plant: Callable[..., object]
    embedding: PlanarEmbedding
    default_setpoint: Tuple[float, ...]
    description: str

    def __post_init__(self):
        if len(self.default_setpoint) != self.data.n or self.embedding.n != self.data.n:
            raise ValueError(f"{self.data.name}: default_setpoint and embedding need {self.data.n} DOF")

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


from . import bluerov2_heavy, nomoto_ship, rov_surge, vessel_3dof  # noqa: E402  (the modules use Vehicle)

#: The registered vehicles, by key: one line per vehicle.
REGISTRY: Mapping[str, Vehicle] = {
    rov_surge.VEHICLE.name: rov_surge.VEHICLE,
    nomoto_ship.VEHICLE.name: nomoto_ship.VEHICLE,
    vessel_3dof.VEHICLE.name: vessel_3dof.VEHICLE,
    bluerov2_heavy.VEHICLE.name: bluerov2_heavy.VEHICLE,
}

#: Registered vehicle keys, sorted (the ``vehicle`` setting's choices).
NAMES = tuple(sorted(REGISTRY))


def get(name: str) -> Vehicle:
    """The registered :class:`Vehicle` of a key.

    Raises:
        UnknownVehicleError: the key is not registered.
    """
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise UnknownVehicleError(f"unknown vehicle {name!r}; choose one of {list(NAMES)}") from None


def make_vehicle(name: str) -> VehicleSpec:
    """The controller's :class:`VehicleSpec` of a registered vehicle (a clear error for an unknown key)."""
    return get(name).spec()
