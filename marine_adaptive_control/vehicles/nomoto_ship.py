"""Example 2 (42)–(45): Nomoto ship, one rudder, η = ψ, Theorem 2 (``config/ship_heading.yaml``)."""

import numpy as np

from marine_sim.models import NomotoShipPlant
from marine_vehicle_data.nomoto_ship import DATA

from ..core.kinematics import Identity
from ..core.regressors import NomotoRegressor
from ..core.vehicles import VehicleSpec
from .frames import YawOnly
from .vehicle import DefaultLimits, Vehicle

#: Rudder: ±35° (0.6108652 rad), 5°/s (0.0872665 rad/s); m ≥ 0.5 (the inertia bound of the live gain check,
#: core/stability.py), d > 0.
LIMITS = DefaultLimits(u_min=(-0.6108652,), u_max=(0.6108652,), rate_max=(0.0872665,),
                       theta_min=(0.5, 0.01), theta_max=(100.0, 100.0), T_min=(0.05,), T_max=(10.0,))


def spec() -> VehicleSpec:
    """Φ of (45), J = 1 on an angle (η = ψ is wrapped), B = 1 (the rudder moment)."""
    return VehicleSpec(DATA.name, NomotoRegressor(), Identity(1, angular=[True]), np.eye(1),
                       DATA.dof_names, DATA.actuator_names, DATA.time_constant_names)


def plant(values, **kw):
    """The lagged plant (44)–(45); ``kw``: ``substeps``, ``limits``."""
    if "d0" in values or "b" in values or "d" not in values:   # a damping form's terms (.damping_forms)
        return NomotoShipPlant(values["m"], values.get("d", 0.0), values["T"], d0=values.get("d0", 0.0),
                               b=values.get("b", 0.0), **kw)
    return NomotoShipPlant(values["m"], values["d"], values["T"], **kw)


VEHICLE = Vehicle(DATA, spec, plant, YawOnly(), default_setpoint=(1.0,),
                  description="Nomoto ship heading, one rudder (Example 2)", limits=LIMITS)
