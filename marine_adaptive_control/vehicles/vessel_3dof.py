"""A 3-DOF surface vessel with four thrusters (``config/vessel_velocity.yaml``, ``vessel_position.yaml``)."""

from marine_sim.models import Vessel3DOFPlant
from marine_vehicle_data import vessel_3dof as data

from ..core.kinematics import Planar3DOF
from ..core.regressors import Vessel3DOFRegressor
from ..core.vehicles import VehicleSpec, thruster_input_matrix
from ..frames import Planar3
from . import Vehicle

DATA = data.DATA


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
                  description="3-DOF surface vessel, four thrusters")
