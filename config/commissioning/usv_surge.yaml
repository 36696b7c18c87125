# A small USV's surge (Otter class, Fossen's PythonVehicleSimulator vehicles/otter.py: 55 kg + 25 kg payload with
# added mass, 85.5 kg in surge; propeller time constant 0.1 s; thrust −133 … 239 N). Its real damping is linear
# (77.6 N s/m), which the rov_surge kind (quadratic d₀|v|v) cannot fit: here d₀ = 77.6 N s²/m² matches the drag
# at 1 m/s (commissioning takes the plain kinds; the rov_surge:linear damping form fits this hull, see
# docs/notes/damping-forms.md). The rate limit is assumed (full range in 0.5 s).
name: usv_surge
vehicle: rov_surge
parameters:
  m: {value: 85.5, factor: 3.0}       # kg, with added mass
  d0: {value: 77.6, factor: 3.0}      # N s²/m²
actuator:
  u_min: -133.0                       # N (reverse)
  u_max: 239.0                        # N
  rate_max: 744.0                     # N/s (assumed)
  time_constant: {value: 0.1, factor: 3.0}   # propeller lag [s]
sensors:
  eta: {rate_hz: 8.0, sigma: 0.0}     # not used by the speed law
  v: {rate_hz: 8.0, sigma: 0.01}      # DVL / GNSS speed [m/s]
  v_dot: {rate_hz: 100.0, sigma: 0.05}   # IMU [m/s²]
  u: {rate_hz: 20.0, sigma: 2.4}      # thrust from RPM feedback, 1 % of range [N]
sample_rate_hz: 20.0
setpoints: {lower: 0.0, upper: 2.0}   # m/s
nominal_speed: 1.0
