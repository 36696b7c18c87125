"""Example 2 (42)–(45): Nomoto ship, m ψ̈ + d ψ̇ = δ with one rudder (B = 1), η = ψ, v = r.

The paper's plant: m = T₁/K = 4, d = 1/K = 1, rudder time constant T = 1.
"""

from .schema import VehicleData

#: Typical sensors of this vehicle (the ``typical`` profile of :mod:`marine_sim.sensors`; sources in
#: docs/guides/sensors.md): quantity → (rate_hz, σ, bias, source).
TYPICAL_SENSORS = {
    "eta": (10.0, 0.005, 0.0, "gyrocompass / GNSS compass heading: 0.1-1 deg at 1-10 Hz"),
    "v": (50.0, 0.002, 0.0005, "MEMS IMU yaw rate: 0.001-0.005 rad/s per sample, bias 0.0005 rad/s"),
    "u": (20.0, 0.002, 0.0, "rudder angle feedback: ~1 % of range at 10-50 Hz"),
}

DATA = VehicleData(
    name="nomoto_ship",
    dof_names=("yaw",),
    actuator_names=("rudder",),
    parameter_names=("m", "d"),
    time_constant_names=("T",),
    true_values={"m": 4.0, "d": 1.0, "T": 1.0},
    typical_sensors=TYPICAL_SENSORS,
)
