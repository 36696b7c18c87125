# A frigate-class ship in Nomoto form (Fossen's MSS / PythonVehicleSimulator frigate: K = 0.18 1/s, T = 27 s,
# i.e. m = T/K = 150, d = 1/K = 5.56), described roughly as a new user would: m and d twice the truth,
# the rudder servo 3 s (truth 1 s), each known only within a factor 3. Input of `commission`
# (docs/guides/your-own-vehicle.md).
name: frigate
vehicle: nomoto_ship
parameters:
  m: {value: 300.0, factor: 3.0}      # T1/K [s²] per rad of rudder
  d: {value: 11.1, factor: 3.0}       # 1/K [s]
actuator:
  u_min: -0.5236                      # rudder ±30 deg [rad]
  u_max: 0.5236
  rate_max: 0.1745                    # 10 deg/s [rad/s]
  time_constant: {value: 3.0, factor: 3.0}   # rudder servo [s]
sensors:                              # the package's typical ship figures (docs/guides/sensors.md)
  eta: {rate_hz: 10.0, sigma: 0.005}  # gyrocompass heading [rad]
  v: {rate_hz: 50.0, sigma: 0.002, bias: 0.0005}   # IMU yaw rate [rad/s]
  u: {rate_hz: 20.0, sigma: 0.002}    # rudder angle feedback [rad]
sample_rate_hz: 10.0
setpoints: {lower: -3.141592653589793, upper: 3.141592653589793, step: 0.3490659}   # heading steps ±20 deg
