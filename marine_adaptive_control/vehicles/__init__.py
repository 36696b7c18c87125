"""The vehicle registry: one module per vehicle, one line per vehicle in :data:`REGISTRY`.

A registered vehicle (:class:`Vehicle`) brings together everything the package knows of it:

* its shared data (:mod:`marine_vehicle_data`): names of DOFs, actuators, parameters and time
  constants, default true values, thruster layout;
* the controller's view (:class:`~marine_adaptive_control.core.vehicles.VehicleSpec`: Φ, J, B), with B
  computed here from the data, independently of the plant;
* the plant (:mod:`marine_sim.models`), which computes its own M, C, D, g and thrust mapping;
* the frame embedding of its (η, v, v̇) in the ROS topics (:mod:`marine_adaptive_control.vehicles.frames`);
* the default set-point of the default settings (one value per DOF);
* its default limits (:class:`DefaultLimits`): the actuators' magnitude and rate limits and the
  projection box of θ̂ and T̂, which the settings take for any of them a parameter file, the command
  line or a node's parameters leave out (:func:`~marine_adaptive_control.runs.settings.from_mapping`,
  :func:`~marine_adaptive_control.runs.vehicle_settings.default_settings`).

Every entry point (``reproduce``, the simulator, controller, reference publisher and recorder nodes,
``replay --report``) looks vehicles up here; the ``vehicle`` setting offers exactly the registered
keys, and ``test/test_vehicle_registry.py`` runs each of them through every entry point. How to add
one: ``docs/guides/adding-a-vehicle.md``.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from ..core.regressors import DAMPING_FORMS
from ..core.vehicles import VehicleSpec
from . import bluerov2_heavy, damping_forms, nomoto_ship, rov_surge, vessel_3dof
from .frames import (
    PLANAR_OF_6,
    PlanarState,
    Spatial6,
    SpatialState,
    body_flu_to_frd,
    body_frd_to_flu,
    pose6_enu_to_ned,
    pose6_ned_to_enu,
    pose_enu_to_ned,
    pose_ned_to_enu,
    quaternion_to_yaw,
)
from .vehicle import DefaultLimits, Vehicle

__all__ = ["FORMS", "FORM_KEYS", "KEYS", "NAMES", "REGISTRY", "DefaultLimits", "UnknownVehicleError", "Vehicle",
           "VehicleFrames", "get", "make_vehicle"]


class UnknownVehicleError(ValueError):
    """A vehicle key that is not registered; the message lists the registered keys."""


#: The registered vehicles, by key: one line per vehicle.
REGISTRY: Mapping[str, Vehicle] = {
    rov_surge.VEHICLE.name: rov_surge.VEHICLE,
    nomoto_ship.VEHICLE.name: nomoto_ship.VEHICLE,
    vessel_3dof.VEHICLE.name: vessel_3dof.VEHICLE,
    bluerov2_heavy.VEHICLE.name: bluerov2_heavy.VEHICLE,
}

#: Registered vehicle keys, sorted.
NAMES = tuple(sorted(REGISTRY))

#: The scalar kinds' other damping forms (:mod:`.damping_forms`), by key (``rov_surge:linear+bias``, ...).
FORMS: Mapping[str, Vehicle] = {
    damping_forms.form_key(veh, damping, bias): damping_forms.formed(veh, damping, bias)
    for veh in REGISTRY.values() if damping_forms.has_forms(veh) for damping in DAMPING_FORMS for bias in (False, True)
    if damping_forms.form_key(veh, damping, bias) != veh.name}

#: Their keys, sorted; with :data:`NAMES` the ``vehicle`` setting's choices (:data:`KEYS`).
FORM_KEYS = tuple(sorted(FORMS))
KEYS = NAMES + FORM_KEYS


def get(name: str) -> Vehicle:
    """The registered :class:`Vehicle` of a key.

    Raises:
        UnknownVehicleError: the key is not registered.
    """
    if isinstance(name, str):
        if name in REGISTRY:
            return REGISTRY[name]
        if name in FORMS:
            return FORMS[name]
    raise UnknownVehicleError(f"unknown vehicle {name!r}; choose one of {list(NAMES)}, or a damping form of a "
                              f"scalar kind: {list(FORM_KEYS)}") from None


def make_vehicle(name: str) -> VehicleSpec:
    """The controller's :class:`VehicleSpec` of a registered vehicle (a clear error for an unknown key)."""
    return get(name).spec()


class VehicleFrames:
    """Converts a core vehicle's (η, v, v̇) (NED/FRD) to and from :class:`~.frames.PlanarState` or, for a
    6-DOF vehicle (:class:`~.frames.Spatial6`), :class:`~.frames.SpatialState` (ENU/FLU).

    Args:
        vehicle: a registered vehicle key (``rov_surge``, ``nomoto_ship``, ``vessel_3dof``; see the
            :mod:`~.frames` docstring), whose registry entry names the embedding.

    Raises:
        ValueError: the vehicle is not registered (the message lists the registered ones).
    """

    def __init__(self, vehicle: str):
        self.vehicle = vehicle
        self.embedding = get(vehicle).embedding
        self.spatial = isinstance(self.embedding, Spatial6)

    def to_ros(self, eta, v, v_dot):
        """Core (η, v, v̇) → ROS planar state (or :class:`~.frames.SpatialState` for a 6-DOF vehicle)."""
        eta, v, v_dot = (np.asarray(a, float).reshape(-1) for a in (eta, v, v_dot))
        if self.spatial:
            return SpatialState(pose6_ned_to_enu(eta), body_frd_to_flu(v), body_frd_to_flu(v_dot))
        eta3, nu3, nu3_dot = self.embedding.to_planar(eta, v, v_dot)
        return PlanarState(pose_ned_to_enu(eta3), body_frd_to_flu(nu3), body_frd_to_flu(nu3_dot))

    def from_ros(self, pose, twist, accel):
        """ROS pose, twist, accel → core (η, v, v̇).

        Planar vehicles: pose (x, y, yaw), twist (v_x, v_y, ω_z), accel (a_x, a_y, α_z), or the full
        ROS layouts of :class:`~.frames.SpatialState` (7, 6, 6), of which they take the planar part (yaw of the
        quaternion, v_x, v_y, ω_z). 6-DOF vehicles: the full layouts only. Headings come back in
        [−π, π) (the quaternion has no turn count); the core wraps heading errors, so this is what the
        controller needs.

        Raises:
            ValueError: a 6-DOF vehicle given a planar state.
        """
        pose, twist, accel = (np.asarray(a, float).reshape(-1) for a in (pose, twist, accel))
        if self.spatial:
            if pose.shape != (7,) or twist.shape != (6,) or accel.shape != (6,):
                raise ValueError(f"{self.vehicle}: expected pose (7,), twist (6,), accel (6,), got "
                                 f"{pose.shape}, {twist.shape}, {accel.shape}")
            return pose6_enu_to_ned(pose), body_flu_to_frd(twist), body_flu_to_frd(accel)
        if pose.shape == (7,):
            pose = np.array([pose[0], pose[1], quaternion_to_yaw(pose[3:])])
        twist, accel = (a[PLANAR_OF_6] if a.shape == (6,) else a for a in (twist, accel))
        eta3 = pose_enu_to_ned(pose)
        nu3 = body_flu_to_frd(np.asarray(twist, float).reshape(3))
        nu3_dot = body_flu_to_frd(np.asarray(accel, float).reshape(3))
        return self.embedding.from_planar(eta3, nu3, nu3_dot)

    def pose_setpoint(self, eta6) -> np.ndarray:
        """The η set-point (n,) of a full NED pose η6 (:func:`~.frames.pose_ned_from_ros`)."""
        eta6 = np.asarray(eta6, float).reshape(6)
        if self.spatial:
            return eta6
        zeros = np.zeros(3)
        return self.embedding.from_planar(eta6[PLANAR_OF_6], zeros, zeros)[0]

    def twist_setpoint(self, nu6) -> np.ndarray:
        """The v set-point (n,) of an FRD body velocity ν6 = (u, v, w, p, q, r) (:func:`.frames.twist_frd_from_ros`)."""
        nu6 = np.asarray(nu6, float).reshape(6)
        if self.spatial:
            return nu6
        zeros = np.zeros(3)
        return self.embedding.from_planar(zeros, nu6[PLANAR_OF_6], zeros)[1]

    def wrench_to_ros(self, tau):
        """(force (3,), torque (3,)) in FLU of a core generalised force τ (n,) in FRD (see module docs)."""
        tau = np.asarray(tau, float).reshape(self.embedding.n)
        if self.spatial:
            flu = body_frd_to_flu(tau)
            return flu[:3], flu[3:]
        zeros = np.zeros(self.embedding.n)
        x, y, n = body_frd_to_flu(self.embedding.to_planar(zeros, tau, zeros)[1])
        return np.array([x, y, 0.0]), np.array([0.0, 0.0, n])
