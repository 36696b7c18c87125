"""Example 1 (39)–(41): ROV surge speed, one propeller (u = n|n|), Theorem 1 (``config/rov_speed.yaml``)."""

import numpy as np

from marine_sim.models import RovSurgePlant
from marine_vehicle_data.rov_surge import DATA

from ..core.kinematics import Identity
from ..core.regressors import RovSurgeRegressor
from ..core.vehicles import VehicleSpec
from .frames import SurgeTrack
from .vehicle import DefaultLimits, Vehicle

#: Propeller, u = n|n| (normalised): |u| ≤ 10, |u̇| ≤ 10 /s (the default plant needs |u| ≤ 2.3, the heavier
#: test plants ≤ 7.5); m ≥ 0.5 (the inertia bound of the live gain check, core/stability.py), d0 > 0.
LIMITS = DefaultLimits(u_min=(-10.0,), u_max=(10.0,), rate_max=(10.0,),
                       theta_min=(0.5, 0.01), theta_max=(100.0, 100.0), T_min=(0.05,), T_max=(10.0,))


def spec() -> VehicleSpec:
    """Φ of (41), J = 1, B = 1 (the propeller drives surge directly)."""
    return VehicleSpec(DATA.name, RovSurgeRegressor(), Identity(1), np.eye(1),
                       DATA.dof_names, DATA.actuator_names, DATA.time_constant_names)


def plant(values, **kw):
    """The lagged plant (40)–(41), with the linear damping ``d1`` and bias ``b`` of a damping form if ``values`` has
    them (:mod:`.damping_forms`); ``kw``: ``substeps``, ``limits``.
    """
    if "d1" in values or "b" in values or "d0" not in values:
        return RovSurgePlant(values["m"], values.get("d0", 0.0), values["T"], d1=values.get("d1", 0.0),
                             b=values.get("b", 0.0), **kw)
    return RovSurgePlant(values["m"], values["d0"], values["T"], **kw)


VEHICLE = Vehicle(DATA, spec, plant, SurgeTrack(), default_setpoint=(1.0,),
                  description="ROV surge speed, one propeller (Example 1)", limits=LIMITS)
