# Example 2 of Fossen & Fjellstad: adaptive autopilot for ship steering, Nomoto model (42)-(45), Theorem 2.
# A ROS 2 parameter file: `reproduce --config` reads it, and so do the ROS nodes (--params-file).
# Normalised ship: m = T1/K = 4, d = 1/K = 1 (T1 = 4 s, K = 1 1/s), rudder lag T = 1 s. Angles in rad.
/**:
  ros__parameters:
    example: ship_heading
    vehicle: nomoto_ship
    mode: position              # Theorem 2 (heading ψ is η, yaw rate r is v)
    law: theorem
    sample_rate_hz: 10.0        # the paper's 10 Hz
    hold_compensation: true     # zero-order-hold correction, see docs/theory/sampled-hold.md
    duration_s: 150.0
    substeps: 20
    seed: 0
    true_values: {m: 4.0, d: 1.0, T: 1.0}           # the paper's plant
    initial_estimates: {m: 2.0, d: 0.5, T: 0.4}     # half the truth; T at 40 %
    gains:
      # Chosen by `tune` (docs/notes/tuning.md: trial 42 of studies/tuning/ship_heading_shipped_study.json, rounded to
      # 4 digits; ideal + typical sensors on tuning plants of the wide campaign space, passing every shipping check,
      # the far start above the truth included). Before: K_η 1.6, K_u 1, Γ diag(8000, 1000), α 3200,
      # λ 0.24 (hand-searched); then trial 36 of ship_heading_gated_second_study.json, which failed the far start.
      k: [1.557]                # K_η, (33); inside the sampled bound K < M_min/(2h) = 2.5 (core/stability.py)
      k_u: [2.122]              # K_u, (34); K_u > K_η as (14) advises
      # Γ, α are large because heading signals are small in rad (|r| ≤ 0.087 rad/s, |δ| ≈ 0.1 rad):
      # the adaptation speed scales with Γ·|Φ|² and α·|u̇_d|².
      gamma: [12510.0, 699.1]   # Γ = diag(γ_m, γ_d), (35)
      alpha: [4819.0]           # α, (36)
      lam: 0.3623               # λ of s = η̃̇ + λη̃, (28), 1/s
    limits:                     # rudder: ±35 deg, 5 deg/s
      u_min: [-0.6108652]
      u_max: [0.6108652]
      rate_max: [0.0872665]
    adaptation:                 # projection box of the estimates, anti-windup
      theta_min: [0.5, 0.01]    # m ≥ 0.5 (the inertia bound of the live gain check, core/stability.py), d > 0
      theta_max: [100.0, 100.0]
      T_min: [0.05]
      T_max: [10.0]
      freeze_on_saturation: true
      excitation_threshold: 0.01  # adapt only while the reference moves (no drift on a constant set-point)
    reference:
      omega: 0.5                # rad/s
      zeta: 1.0
      rate_limit: [0.0872665]   # |ψ̇_d| ≤ 5 deg/s, |ψ̈_d| ≤ 0.024 rad/s² (1.35 deg/s²)
      lower: [-3.141592653589793]   # a heading set-point is an angle: [−π, π] (one outside is taken
      upper: [3.141592653589793]    # modulo 2π; the vehicle still turns the short way, on any turn)
      # heading set-points [rad]: 0 -> +20 deg -> 0 -> -20 deg, 10 s each, repeating every 40 s
      schedule_times: [0.0, 10.0, 20.0, 30.0]
      schedule_values: [0.0, 0.3490659, 0.0, -0.3490659]
      repeat_period: 40.0
