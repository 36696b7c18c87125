# 3-DOF surface vessel (surge, sway, yaw) with four thrusters (p = 4 > n = 3), position mode (Theorem 2):
# θ = (m11, m22, m23, m33, d11, d22, d33). Gains from a seeded random search (see docs/notes/tuning.md).
# dynamic positioning through a sequence of poses. η = (x north, y east, ψ) in NED, SI units.
/**:
  ros__parameters:
    example: vessel_position
    vehicle: vessel_3dof
    mode: position
    law: theorem
    sample_rate_hz: 10.0
    hold_compensation: true
    duration_s: 300.0
    substeps: 10
    seed: 0
    true_values: {m11: 30.0, m22: 40.0, m23: 2.0, m33: 8.0, d11: 10.0, d22: 20.0, d33: 5.0,
                  T_main_port: 0.5, T_main_starboard: 0.5, T_tunnel_bow: 0.3, T_tunnel_stern: 0.3}
    initial_estimates: {m11: 15.0, m22: 20.0, m23: 1.0, m33: 4.0, d11: 5.0, d22: 10.0, d33: 2.5,
                        T_main_port: 0.2, T_main_starboard: 0.2, T_tunnel_bow: 0.12, T_tunnel_stern: 0.12}
    gains:
      k: [11.0, 33.0, 6.0]                                  # K_η (x, y, ψ)
      k_u: [0.66, 0.66, 0.66, 0.66]                         # K_u per thruster
      gamma: [780.0, 574.0, 123.0, 2060.0, 24.0, 96.0, 863.0]   # Γ in the order of θ
      alpha: [0.33, 0.33, 0.27, 0.27]                       # α per thruster
      lam: 1.5                                              # λ, 1/s
    limits:                     # thrusters: ±20 N, 40 N/s
      u_min: [-20.0]
      u_max: [20.0]
      rate_max: [40.0]
    adaptation:                 # projection box; m23 may be negative
      theta_min: [0.1, 0.1, -100.0, 0.01, 0.01, 0.01, 0.01]
      theta_max: [1000.0, 1000.0, 100.0, 1000.0, 1000.0, 1000.0, 1000.0]
      T_min: [0.02]
      T_max: [5.0]
      freeze_on_saturation: true
      excitation_threshold: 0.01  # adapt only while the reference moves (no drift on a constant set-point)
    reference:
      omega: 1.0
      zeta: 1.0
      rate_limit: [0.5, 0.3, 0.15]        # m/s, m/s, rad/s
      lower: [-50.0, -50.0, -3.141592653589793]   # x, y [m] within 50 m of the origin; ψ an angle in [−π, π]
      upper: [50.0, 50.0, 3.141592653589793]      # (taken modulo 2π; the vessel still turns the short way)
      schedule_times: [0.0, 8.0, 16.0, 24.0]
      schedule_values: [3.0, 0.0, 0.5,
                        3.0, 2.0, -0.3,
                        0.0, 2.0, 0.4,
                        0.0, 0.0, -0.4]
      repeat_period: 32.0
