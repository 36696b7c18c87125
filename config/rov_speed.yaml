# Example 1 of Fossen & Fjellstad: adaptive speed control of an ROV, (39)-(41), Theorem 1.
# A ROS 2 parameter file: `reproduce --config` reads it, and so do the ROS nodes (--params-file).
# Units are the paper's normalised ones: speed in m/s, u = n|n| (normalised thrust).
/**:
  ros__parameters:
    example: rov_speed
    vehicle: rov_surge
    mode: velocity              # Theorem 1
    law: theorem
    sample_rate_hz: 10.0        # the paper's 10 Hz
    hold_compensation: true     # zero-order-hold correction, see docs/theory/sampled-hold.md
    duration_s: 150.0
    substeps: 20                # RK4 steps of the plant per sample (5 ms)
    seed: 0
    true_values: {m: 4.0, d0: 1.0, T: 1.0}          # the paper's plant
    initial_estimates: {m: 2.0, d0: 0.5, T: 0.4}    # half the truth; T at 40 %
    gains:
      # Chosen by `tune` (docs/notes/tuning.md: trial 65 of studies/tuning/rov_speed_shipped_study.json, rounded to
      # 4 digits; ideal + typical sensors on tuning plants of the wide campaign space, passing the shipping checks).
      # Before: K_v 2, K_u 3, Γ diag(40, 2), α 8 (hand-searched).
      k: [2.316]                # K_v, (19)
      k_u: [3.388]              # K_u, (20); K_u > K_v as (14) advises
      gamma: [24.35, 2.097]     # Γ = diag(γ_m, γ_d0), (21)
      alpha: [7.025]            # α, (22)
    limits:                     # propeller, u = n|n| (normalised)
      u_min: [-10.0]            # the default plant needs |u| ≤ 2.3, the heavier test plants ≤ 7.5
      u_max: [10.0]
      rate_max: [10.0]          # per second
    adaptation:                 # projection box of the estimates, anti-windup
      theta_min: [0.5, 0.01]    # m ≥ 0.5 (the inertia bound of the live gain check, core/stability.py), d0 > 0
      theta_max: [100.0, 100.0]
      T_min: [0.05]
      T_max: [10.0]
      freeze_on_saturation: true
      excitation_threshold: 0.01  # adapt only while the reference moves (no drift on a constant set-point)
    reference:
      omega: 1.0                # rad/s
      zeta: 1.0
      rate_limit: [0.5]         # |v̇_d| ≤ 0.5 m/s², |v̈_d| ≤ 0.27 m/s³
      lower: [0.0]              # speed set-points clamped to [0, 2] m/s
      upper: [2.0]
      # surge speed set-points [m/s]: 0.3 -> 1.2 -> 0.6 -> 1.5, 5 s each, repeating every 20 s
      schedule_times: [0.0, 5.0, 10.0, 15.0]
      schedule_values: [0.3, 1.2, 0.6, 1.5]
      repeat_period: 20.0
