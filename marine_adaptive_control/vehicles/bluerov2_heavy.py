"""BlueROV2 Heavy (von Benzon et al. 2022 model, eight T200 thrusters), registered for every entry point.

Data: :mod:`marine_vehicle_data.bluerov2_heavy` (every value cited there); plant:
:class:`marine_sim.models.bluerov2_heavy.BlueROV2HeavyPlant`; regressor:
:class:`~marine_adaptive_control.core.bluerov2_regressor.BlueROV2HeavyRegressor`; kinematics: zyx
Euler angles (:class:`~marine_adaptive_control.core.kinematics.Euler6DOF`); B (6 x 8) from the
thruster layout here, independently of the plant (``test/test_bluerov2_heavy.py`` compares them).

ROS: the full 6-DOF pose, twist and acceleration (:class:`~marine_adaptive_control.frames.Spatial6`:
ENU position and FLU attitude quaternion in ``odom``, FLU body rates), so the simulator and controller
nodes run it; set-points on ``reference/pose`` / ``reference/twist`` (every DOF). The paper-style
example is :mod:`marine_adaptive_control.bluerov2_example` (``reproduce --example bluerov2_heavy``;
over ROS in the main job, ``run_examples``). Its default actuator limits are the T200's datasheet
values and it has a published start (Wu 2018), which ``identify`` uses.
"""

from marine_sim.models.bluerov2_heavy import T200_LIMITS, BlueROV2HeavyPlant  # noqa: F401
from marine_vehicle_data import bluerov2_heavy as data

from ..core.bluerov2_regressor import BlueROV2HeavyRegressor
from ..core.kinematics import Euler6DOF
from ..core.vehicles import VehicleSpec, thruster_input_matrix
from ..frames import Spatial6
from .vehicle import DefaultLimits, Vehicle

DATA = data.DATA

#: T200 at 16 V: 5.1 kgf forward, 4.1 kgf reverse, 500 N/s (values and sources in marine_vehicle_data.bluerov2_heavy);
#: projection box: inertias > 0, damping ≥ 0, W − B and BG of either sign (as config/offline/bluerov2_heavy.yaml).
LIMITS = DefaultLimits(
    u_min=(data.U_MIN_N,), u_max=(data.U_MAX_N,), rate_max=(data.RATE_MAX_N_PER_S,),
    theta_min=(0.01,) * 6 + (0.0,) * 12 + (-20.0, -10.0), theta_max=(200.0,) * 6 + (1000.0,) * 12 + (20.0, 10.0),
    T_min=(0.01,), T_max=(1.0,))


def spec() -> VehicleSpec:
    """Φ of the BlueROV2 Heavy, J(η) with zyx Euler angles, and B (6 x 8) = [f; r × f] per thruster."""
    t = DATA.thrusters
    B = thruster_input_matrix([x.position for x in t], [x.direction for x in t], DATA.dof_names)
    return VehicleSpec(DATA.name, BlueROV2HeavyRegressor(), Euler6DOF(), B,
                       DATA.dof_names, DATA.actuator_names, DATA.time_constant_names)


def plant(values, **kw):
    """The von Benzon plant with true values ``values`` (a name → value map); ``kw``: ``substeps``, ``limits``."""
    return BlueROV2HeavyPlant(**kw, **values)


VEHICLE = Vehicle(DATA, spec, plant, Spatial6(), default_setpoint=(0.2, 0.0, 0.0, 0.0, 0.0, 0.0),
                  description="BlueROV2 Heavy, 6 DOF, eight T200 thrusters (von Benzon et al. 2022)", limits=LIMITS,
                  limits_from_datasheet=True, datasheet_estimates=data.WU2018_ESTIMATES)
