"""A 3-DOF surface vessel (a ~2 m, 30 kg survey boat; SI units) with four thrusters (p = 4 > n = 3).

Two aft main thrusters at (x, y) = (−0.8, ∓0.4) m pushing along x (port one at y = −0.4), a bow
tunnel thruster at x = +0.8 m and a stern one at x = −0.6 m pushing along y (starboard).
"""

from .schema import Thruster, VehicleData

#: Default layout: main thrusters' x and |y|, tunnel thrusters' x [m] (body FRD).
GEOMETRY = {"main_x": -0.8, "main_y": 0.4, "bow_x": 0.8, "stern_x": -0.6}


def thrusters(main_x=-0.8, main_y=0.4, bow_x=0.8, stern_x=-0.6):
    """The four thrusters for a layout (defaults: :data:`GEOMETRY`), in actuator order."""
    ahead, starboard = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
    return (Thruster("main_port", (main_x, -main_y, 0.0), ahead),
            Thruster("main_starboard", (main_x, main_y, 0.0), ahead),
            Thruster("tunnel_bow", (bow_x, 0.0, 0.0), starboard),
            Thruster("tunnel_stern", (stern_x, 0.0, 0.0), starboard))


DATA = VehicleData(
    name="vessel_3dof",
    dof_names=("surge", "sway", "yaw"),
    actuator_names=("main_port", "main_starboard", "tunnel_bow", "tunnel_stern"),
    parameter_names=("m11", "m22", "m23", "m33", "d11", "d22", "d33"),
    time_constant_names=("T_main_port", "T_main_starboard", "T_tunnel_bow", "T_tunnel_stern"),
    true_values={"m11": 30.0, "m22": 40.0, "m23": 2.0, "m33": 8.0,
                 "d11": 10.0, "d22": 20.0, "d33": 5.0,
                 "T_main_port": 0.5, "T_main_starboard": 0.5, "T_tunnel_bow": 0.3, "T_tunnel_stern": 0.3},
    thrusters=thrusters(),
)
