"""Example 1 (39)–(41): ROV surge speed, m v̇ + d₀|v|v = u with one propeller (u = n|n|, B = 1).

The paper's plant: m = 4, d₀ = 1, T = 1 (normalised units).
"""

from .schema import VehicleData

#: Typical sensors of this vehicle (the ``typical`` profile of :mod:`marine_sim.sensors`; sources in
#: docs/guides/sensors.md): quantity → (rate_hz, σ, bias, source).
TYPICAL_SENSORS = {
    "eta": (8.0, 0.0, 0.0, "DVL-integrated position at 8 Hz; not used by the velocity-mode law"),
    "v": (8.0, 0.01, 0.0, "DVL surge velocity: single-ping noise 0.5-1 cm/s at 5-8 Hz"),
    "v_dot": (100.0, 0.05, 0.0, "MEMS IMU linear acceleration: noise 0.02-0.05 m/s^2 at 100 Hz"),
    "u": (20.0, 0.02, 0.0, "thruster RPM feedback: ~1 % of range at 10-50 Hz"),
}

DATA = VehicleData(
    name="rov_surge",
    dof_names=("surge",),
    actuator_names=("propeller",),
    parameter_names=("m", "d0"),
    time_constant_names=("T",),
    true_values={"m": 4.0, "d0": 1.0, "T": 1.0},
    typical_sensors=TYPICAL_SENSORS,
)
