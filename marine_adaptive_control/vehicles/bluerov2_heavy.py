"""BlueROV2 Heavy (von Benzon et al. 2022 model, eight T200 thrusters): a model, not (yet) registered.

Data: :mod:`marine_vehicle_data.bluerov2_heavy` (every value cited there); plant:
:class:`marine_sim.models.bluerov2_heavy.BlueROV2HeavyPlant`; regressor:
:class:`~marine_adaptive_control.core.bluerov2_regressor.BlueROV2HeavyRegressor`; kinematics: zyx
Euler angles (:class:`~marine_adaptive_control.core.kinematics.Euler6DOF`); B (6 x 8) from the
thruster layout here, independently of the plant (``test/test_bluerov2_heavy.py`` compares them).

Not in :data:`~marine_adaptive_control.vehicles.REGISTRY`, for the reason ``rov_6dof`` is not: the ROS
side carries a planar state (:class:`~marine_adaptive_control.frames.PlanarState`), and heave, roll
and pitch need a 6-DOF pose/twist embedding (issue 10's ``reference/pose`` and ``reference/twist``).
Offline it runs through :mod:`marine_adaptive_control.bluerov2_example` (``reproduce --example
bluerov2_heavy``).
"""

from marine_sim.models.bluerov2_heavy import T200_LIMITS, BlueROV2HeavyPlant  # noqa: F401
from marine_vehicle_data import bluerov2_heavy as data

from ..core.bluerov2_regressor import BlueROV2HeavyRegressor
from ..core.kinematics import Euler6DOF
from ..core.vehicles import VehicleSpec, thruster_input_matrix

DATA = data.DATA


def spec() -> VehicleSpec:
    """Φ of the BlueROV2 Heavy, J(η) with zyx Euler angles, and B (6 x 8) = [f; r × f] per thruster."""
    t = DATA.thrusters
    B = thruster_input_matrix([x.position for x in t], [x.direction for x in t], DATA.dof_names)
    return VehicleSpec(DATA.name, BlueROV2HeavyRegressor(), Euler6DOF(), B,
                       DATA.dof_names, DATA.actuator_names, DATA.time_constant_names)


def plant(values, **kw):
    """The von Benzon plant with true values ``values`` (a name → value map); ``kw``: ``substeps``, ``limits``."""
    return BlueROV2HeavyPlant(**kw, **values)
