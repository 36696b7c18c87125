"""Example 2 (42)–(45): Nomoto ship, m ψ̈ + d ψ̇ = δ with one rudder (B = 1), η = ψ, v = r.

The paper's plant: m = T₁/K = 4, d = 1/K = 1, rudder time constant T = 1.
"""

from .schema import VehicleData

DATA = VehicleData(
    name="nomoto_ship",
    dof_names=("yaw",),
    actuator_names=("rudder",),
    parameter_names=("m", "d"),
    time_constant_names=("T",),
    true_values={"m": 4.0, "d": 1.0, "T": 1.0},
)
