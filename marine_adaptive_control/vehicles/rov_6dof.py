"""A 6-DOF ROV with eight thrusters and Euler-angle kinematics: a model, not a registered vehicle.

The controller's spec and the plant exist and are tested offline (regressor against plant, Lyapunov
function, B against the plant's thrust mapping). The ROS side has the 6-DOF embedding it would need
(:class:`~marine_adaptive_control.vehicles.frames.Spatial6`, as ``bluerov2_heavy`` uses); it is not in
:data:`~marine_adaptive_control.vehicles.REGISTRY` only to keep the registry test's time
(``docs/guides/adding-a-vehicle.md``).
"""

from marine_sim.models import Rov6DOFPlant
from marine_vehicle_data import rov_6dof as data

from ..core.kinematics import Euler6DOF
from ..core.regressors import Rov6DOFRegressor
from ..core.vehicles import VehicleSpec, thruster_input_matrix

DATA = data.DATA


def spec(geometry=None) -> VehicleSpec:
    """Φ of the 6-DOF ROV, J(η) with zyx Euler angles, and B (6 x 8) from the thruster layout."""
    thrusters = data.thrusters(**dict(data.GEOMETRY, **(geometry or {})))
    B = thruster_input_matrix([t.position for t in thrusters], [t.direction for t in thrusters], DATA.dof_names)
    return VehicleSpec(DATA.name, Rov6DOFRegressor(), Euler6DOF(), B,
                       DATA.dof_names, DATA.actuator_names, DATA.time_constant_names)


def plant(values, **kw):
    """The 6-DOF plant; ``kw``: ``substeps``, ``limits``, ``geometry``."""
    return Rov6DOFPlant(**kw, **values)
