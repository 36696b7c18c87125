# BlueROV2 Heavy (6 DOF, eight T200 thrusters), position mode (Theorem 2), offline only
# (`reproduce --example bluerov2_heavy`; the vehicle is not registered for the ROS nodes yet, hence config/offline/:
# the launch files offer config/*.yaml only).
# Plant: von Benzon et al. 2022 (true_values default to marine_vehicle_data/bluerov2_heavy.py).
# Initial estimates: the Wu 2018 BlueROV2 "datasheet" values (same module, WU2018_ESTIMATES), written out.
# θ = (m1..m6 total inertia, dl1..dl6 linear damping, dq1..dq6 quadratic damping, w_minus_b = W − B [N],
#      bg_w = z_g W − z_b B [N·m]). η = (x north, y east, z down [m], φ, θ, ψ [rad]) in NED, SI units.
# Gains tuned by hand: ~20 runs of 100–240 s varying Γ (scaled per parameter group), α, K_η, λ, ω and the
# waypoint pattern; chosen for stable estimates and tracking (docs/notes/bluerov2-heavy.md: what it reaches).
/**:
  ros__parameters:
    example: bluerov2_heavy
    vehicle: bluerov2_heavy
    mode: position
    law: theorem
    sample_rate_hz: 100.0         # 10 ms: the 50 ms thruster lag needs h ≪ T (core.stability bounds on K_u, α)
    hold_compensation: true
    duration_s: 240.0
    substeps: 2                   # RK4 steps of 5 ms per sample
    initial_pose: [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]   # 1 m deep, level, heading north
    initial_estimates: {m1: 17.0, m2: 24.2, m3: 26.07, m4: 0.28, m5: 0.28, m6: 0.28,
                        dl1: 4.03, dl2: 6.22, dl3: 5.18, dl4: 0.07, dl5: 0.07, dl6: 0.07,
                        dq1: 18.18, dq2: 21.66, dq3: 36.99, dq4: 1.55, dq5: 1.55, dq6: 1.55,
                        w_minus_b: -2.0, bg_w: 2.256,
                        T_thruster1: 0.1, T_thruster2: 0.1, T_thruster3: 0.1, T_thruster4: 0.1,
                        T_thruster5: 0.1, T_thruster6: 0.1, T_thruster7: 0.1, T_thruster8: 0.1}
    gains:
      k: [2.0]                    # K_η, all six DOF
      k_u: [2.0]                  # K_u per thruster (K_u h / T = 0.4)
      gamma: [30000.0, 30000.0, 30000.0, 300.0, 300.0, 300.0,      # m1..m6
              30000.0, 30000.0, 30000.0, 300.0, 300.0, 300.0,      # dl1..dl6
              200000.0, 200000.0, 200000.0, 2000.0, 2000.0, 2000.0,  # dq1..dq6
              500.0, 500.0]                                        # w_minus_b, bg_w
                                  # (3x these: T̂ runs to its bounds)
      alpha: [0.07, 0.07, 0.07, 0.07, 0.2, 0.2, 0.2, 0.2]   # α per thruster, horizontal 1–4, vertical 5–8:
                                  # small where the legs' coupling Bᵀ J⁻ᵀ s biases T̂ (docs/notes/bluerov2-heavy.md, "Why T̂ left the band")
      lam: 2.0                    # λ, 1/s
    limits:                       # T200 at 16 V: 5.1 kgf forward, 4.1 kgf reverse; 500 N/s (see the data module)
      u_min: [-40.207]
      u_max: [50.014]
      rate_max: [500.0]
    adaptation:                   # projection box: inertias > 0, damping ≥ 0, W − B and BG of either sign
      theta_min: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                  0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -20.0, -10.0]
      theta_max: [200.0, 200.0, 200.0, 200.0, 200.0, 200.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0,
                  1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 20.0, 10.0]
      T_min: [0.01]
      T_max: [1.0]
      freeze_on_saturation: true
      projected_feedforward: true # u̇_d from the projected θ̂̇ (docs/notes/bluerov2-heavy.md, "Why T̂ left the band")
    reference:                    # a pilot's waypoints (depth and heading changes), within 0.72 m/s
      omega: 1.0
      zeta: 1.0
      rate_limit: [0.4, 0.4, 0.3, 0.3, 0.3, 0.4]   # m/s (x, y, z), rad/s (φ, θ, ψ)
      # Set-point box (NED η; a set-point outside it is refused with the reason): x, y within 100 m of the
      # start (initial_pose: the origin), z (down) from the surface to the Heavy's rated depth of 100 m;
      # roll and pitch within ±45° (level is its passive trim; J(η) is singular at ±90° pitch); ψ an angle
      # in [−π, π] (taken modulo 2π; the vehicle still turns the short way).
      lower: [-100.0, -100.0, 0.0, -0.7853981633974483, -0.7853981633974483, -3.141592653589793]
      upper: [100.0, 100.0, 100.0, 0.7853981633974483, 0.7853981633974483, 3.141592653589793]
      schedule_times: [0.0, 5.0, 20.0, 35.0, 50.0, 65.0, 80.0]
      schedule_values: [0.0, 0.0, 1.0, 0.0, 0.0, 0.0,         # hold 1 m deep, heading north
                        3.0, 0.0, 1.0, 0.0, 0.0, 0.0,         # 3 m north
                        3.0, 0.0, 2.0, 0.0, 0.0, 1.5708,      # dive to 2 m, turning east (90°)
                        3.0, 3.0, 2.0, 0.0, 0.0, 1.5708,      # 3 m east
                        3.0, 3.0, 1.5, 0.0, 0.0, 3.14159,     # up to 1.5 m, turning south (180°)
                        0.0, 3.0, 1.5, 0.0, 0.0, -1.5708,     # 3 m south (sideways), turning west
                        0.0, 0.0, 1.0, 0.0, 0.0, 0.0]         # back to the start, up to 1 m, north
      repeat_period: 95.0
    pid:                          # the per-axis PID baseline (ArduSub structure; docs/notes/bluerov2-heavy.md "PID baseline")
      k_p: [1.0, 1.0, 3.0, 6.0, 6.0, 6.0]          # PSC_POSXY_P, PSC_POSZ_P, ATC_ANG_*_P [1/s]
      k_v: [15.25, 15.25, 21.02, 17.41, 17.41, 21.11]   # velocity / rate P [1/s]: 45° phase margin per loop
      k_i: [29.09, 29.09, 6.90, 23.69, 23.69, 6.37]     # velocity / rate I [1/s²] (ArduSub's P:I ratios)
      i_max: [1.0]                # bound of the velocity-error integral [m/s·s, rad/s·s]
