"""Example 1 (39)–(41): ROV surge speed, m v̇ + d₀|v|v = u with one propeller (u = n|n|, B = 1).

The paper's plant: m = 4, d₀ = 1, T = 1 (normalised units).
"""

from .schema import VehicleData

DATA = VehicleData(
    name="rov_surge",
    dof_names=("surge",),
    actuator_names=("propeller",),
    parameter_names=("m", "d0"),
    time_constant_names=("T",),
    true_values={"m": 4.0, "d0": 1.0, "T": 1.0},
)
