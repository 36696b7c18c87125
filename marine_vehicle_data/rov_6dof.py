"""A 6-DOF ROV (a ~12 kg observation-class ROV; SI units) with eight thrusters (p = 8 > n = 6).

Four horizontal thrusters at (±h_x, ±h_y, 0) m, vectored at ``angle_deg`` from the x axis, and four
vertical ones at (±v_x, ±v_y, 0) m pushing +z (down, FRD) for a positive command.
"""

import math

from .schema import Thruster, VehicleData

#: Default layout [m, m, m, m, deg] (body FRD).
GEOMETRY = {"h_x": 0.2, "h_y": 0.15, "v_x": 0.12, "v_y": 0.22, "angle_deg": 45.0}

#: Corner order of both thruster groups: fore-starboard, fore-port, aft-starboard, aft-port.
CORNERS = (("fs", 1, 1), ("fp", 1, -1), ("as", -1, 1), ("ap", -1, -1))

ACTUATORS = tuple(f"h_{c}" for c, _, _ in CORNERS) + tuple(f"v_{c}" for c, _, _ in CORNERS)


def thrusters(h_x=0.2, h_y=0.15, v_x=0.12, v_y=0.22, angle_deg=45.0):
    """The eight thrusters for a layout (defaults: :data:`GEOMETRY`), in actuator order."""
    a = math.radians(angle_deg)
    horizontal = tuple(Thruster(f"h_{c}", (sx * h_x, sy * h_y, 0.0), (math.cos(a), -sx * sy * math.sin(a), 0.0))
                       for c, sx, sy in CORNERS)
    vertical = tuple(Thruster(f"v_{c}", (sx * v_x, sy * v_y, 0.0), (0.0, 0.0, 1.0)) for c, sx, sy in CORNERS)
    return horizontal + vertical


DATA = VehicleData(
    name="rov_6dof",
    dof_names=("surge", "sway", "heave", "roll", "pitch", "yaw"),
    actuator_names=ACTUATORS,
    parameter_names=("m1", "m2", "m3", "m4", "m5", "m6", "d1", "d2", "d3", "d4", "d5", "d6", "w_bg"),
    time_constant_names=tuple("T_" + k for k in ACTUATORS),
    true_values=dict({"m1": 17.0, "m2": 22.0, "m3": 27.0, "m4": 0.3, "m5": 0.4, "m6": 0.35,
                      "d1": 14.0, "d2": 16.0, "d3": 25.0, "d4": 1.5, "d5": 1.5, "d6": 1.2, "w_bg": 2.2},
                     **{"T_" + k: 0.15 for k in ACTUATORS}),
    thrusters=thrusters(),
)
