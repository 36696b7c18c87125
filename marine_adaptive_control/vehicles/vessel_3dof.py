"""A 3-DOF surface vessel with four thrusters (``config/vessel_velocity.yaml``, ``vessel_position.yaml``)."""

from marine_sim.models import Vessel3DOFPlant
from marine_vehicle_data import vessel_3dof as data

from ..core.kinematics import Planar3DOF
from ..core.regressors import Vessel3DOFRegressor
from ..core.vehicles import VehicleSpec, thruster_input_matrix
from .frames import Planar3
from .vehicle import DefaultLimits, Vehicle

DATA = data.DATA

#: Thrusters: ±20 N, 40 N/s; projection box of θ = (m11, m22, m23, m33, d11, d22, d33) (m23 may be negative).
LIMITS = DefaultLimits(u_min=(-20.0,), u_max=(20.0,), rate_max=(40.0,),
                       theta_min=(0.1, 0.1, -100.0, 0.01, 0.01, 0.01, 0.01),
                       theta_max=(1000.0, 1000.0, 100.0, 1000.0, 1000.0, 1000.0, 1000.0),
                       T_min=(0.02,), T_max=(5.0,))


def spec(geometry=None) -> VehicleSpec:
    """Φ of the vessel, J = R_z(ψ), and B (3 x 4) from the thruster layout (``geometry``: see
    :data:`marine_vehicle_data.vessel_3dof.GEOMETRY`).
    """
    thrusters = data.thrusters(**dict(data.GEOMETRY, **(geometry or {})))
    B = thruster_input_matrix([t.position for t in thrusters], [t.direction for t in thrusters], DATA.dof_names)
    return VehicleSpec(DATA.name, Vessel3DOFRegressor(), Planar3DOF(), B,
                       DATA.dof_names, DATA.actuator_names, DATA.time_constant_names)


def plant(values, **kw):
    """The vessel plant; ``kw``: ``substeps``, ``limits``, ``geometry``."""
    return Vessel3DOFPlant(**kw, **values)


VEHICLE = Vehicle(DATA, spec, plant, Planar3(), default_setpoint=(1.0, 1.0, 1.0),
                  description="3-DOF surface vessel, four thrusters", limits=LIMITS)
