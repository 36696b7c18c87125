"""BlueROV2 Heavy (Blue Robotics): 6 DOF, eight T200 thrusters — the model of von Benzon et al. 2022.

Sources (every number below names one):

* [vB22] M. von Benzon, F. F. Sørensen, E. Uth, J. Jouffroy, J. Liniger, S. Pedersen, "An Open-Source
  Benchmark Simulator: Control of a BlueROV2 Underwater Robot", J. Mar. Sci. Eng. 10(12), 1898 (2022),
  Table A1 (mass, volume, inertia, added mass, damping, centres of gravity and buoyancy, g, ρ). The
  values were read from two public transcriptions of Table A1 that agree with each other and with
  ``/work/shared/reference/vehicles-and-sensors.md``: the Python re-implementation
  ``ViktorNfa/bluerov2_dynamics`` (``BlueROV2.py``, which cites [vB22]) and a MATLAB transcription
  ("BlueROV2 Heavy Configuration Specifications": g = 9.82 m/s², ρ = 1000 kg/m³, r_g = 0,
  r_b = (0, 0, −0.01) m).
* [vB22-sim] the thruster placement of [vB22]'s simulator as re-implemented in
  ``ViktorNfa/bluerov2_dynamics`` (``_define_thruster_placements``): horizontal thrusters at
  (±0.156, ±0.111, 0.085) m vectored at 45°, vertical ones at (±0.12, ±0.218, 0) m. (The simulator
  writes the positions as one corner rotated by 0, 5.05, 1.91 and π rad, which gives the mirrored
  corners to within 0.5 mm; the mirrored values are used here.) The same arms appear in the thruster
  configuration matrix of OsloMet-OceanLab/BlueROV2 ``BlueRov_m_script.m`` (0.1888 m yaw arm =
  (0.156 + 0.111)/√2, 0.218 m roll and 0.120 m pitch arms, 0.06 m = 0.085/√2 roll/pitch of the
  horizontal thrusters).
* [T200] Blue Robotics T200 thruster, published technical details at 16 V: about 5.1 kgf forward and
  4.1 kgf reverse (as recorded in the shared reference; the product page was not re-read here).
* [PX4-17032] PX4-Autopilot PR #17032: first-order UUV thruster model with time constant 0.05 s.
* [Wu18] C.-J. Wu, "6-DoF Modelling and Control of a Remotely Operated Vehicle", Flinders University
  (2018), as transcribed in OsloMet-OceanLab/BlueROV2 ``BlueRov_m_script.m``: the "datasheet" model a
  user starts from (:data:`WU2018_ESTIMATES`).

Frames: body FRD at the centre of gravity (r_g = 0 [vB22]); a thruster with command u [N] delivers
the force u · direction at its position. Positive command = the thruster's own forward (stronger)
direction; the limits :data:`U_MAX_N` / :data:`U_MIN_N` are asymmetric accordingly.

Parameters θ (in the regressor's order, see ``core/bluerov2_regressor.py``):

* ``m1 … m6``: total inertia per DOF, rigid body + added mass, M = diag(m1 … m6);
* ``dl1 … dl6``: linear damping, ``dq1 … dq6``: quadratic damping, D(v) = diag(dl + dq ∘ |v|);
* ``w_minus_b`` = W − B [N] and ``bg_w`` = z_g W − z_b B [N·m] (righting moment coefficient).
"""

import math

from .schema import Thruster, VehicleData

G = 9.82                      #: gravity [m/s²]                                  [vB22] Table A1
RHO = 1000.0                  #: water density [kg/m³]                            [vB22] Table A1
MASS = 13.5                   #: dry mass [kg]                                    [vB22] Table A1
VOLUME = 0.0134               #: displaced volume [m³]                            [vB22] Table A1
INERTIA = (0.26, 0.23, 0.37)  #: (I_x, I_y, I_z) [kg·m²]                          [vB22] Table A1
ADDED_MASS = (6.36, 7.12, 18.68, 0.189, 0.135, 0.222)   #: |X_u̇ … N_ṙ| [kg, kg·m²]  [vB22] Table A1
LINEAR_DAMPING = (13.7, 0.0, 33.0, 0.0, 0.8, 0.0)      #: |X_u … N_r|               [vB22] Table A1
QUADRATIC_DAMPING = (141.0, 217.0, 190.0, 1.19, 0.47, 1.5)  #: |X_u|u| … N_r|r||    [vB22] Table A1
R_G = (0.0, 0.0, 0.0)         #: centre of gravity, body FRD [m]                  [vB22] Table A1
R_B = (0.0, 0.0, -0.01)       #: centre of buoyancy, body FRD [m] (1 cm above CG) [vB22] Table A1

WEIGHT = MASS * G             #: W = m g = 132.57 N
BUOYANCY = RHO * G * VOLUME   #: B = ρ g ∇ = 131.59 N (with ρ = 1000: W slightly exceeds B)

KGF = 9.80665                 #: N per kgf
U_MAX_N = 5.1 * KGF           #: forward thrust limit [N] (≈ 50.0 N)              [T200] at 16 V
U_MIN_N = -4.1 * KGF          #: reverse thrust limit [N] (≈ −40.2 N)             [T200] at 16 V
TIME_CONSTANT_S = 0.05        #: first-order thruster lag T [s]                   [PX4-17032]
#: Thrust rate limit |u̇| [N/s]: a modelling choice (no published figure found). The lag's own rate
#: |u_c − u|/T exceeds it only for command steps above 500 N/s · 0.05 s = 25 N; a full
#: reverse-to-forward swing (90 N) then takes 0.18 s.
RATE_MAX_N_PER_S = 500.0

#: Horizontal thruster corner (x, y, z) [m], vectored at 45° [vB22-sim].
H_CORNER = (0.156, 0.111, 0.085)
#: Vertical thruster corner (x, y, z) [m] [vB22-sim].
V_CORNER = (0.12, 0.218, 0.0)

_S = math.sqrt(0.5)

#: Thrusters T1 … T8 in [vB22-sim]'s order: T1–T4 horizontal (fore-starboard, fore-port, aft-starboard,
#: aft-port), T5–T8 vertical (same corners), vertical ones pushing up (−z in FRD) for a positive command.
THRUSTERS = (
    Thruster("thruster1", (H_CORNER[0], H_CORNER[1], H_CORNER[2]), (_S, -_S, 0.0)),
    Thruster("thruster2", (H_CORNER[0], -H_CORNER[1], H_CORNER[2]), (_S, _S, 0.0)),
    Thruster("thruster3", (-H_CORNER[0], H_CORNER[1], H_CORNER[2]), (-_S, -_S, 0.0)),
    Thruster("thruster4", (-H_CORNER[0], -H_CORNER[1], H_CORNER[2]), (-_S, _S, 0.0)),
    Thruster("thruster5", (V_CORNER[0], V_CORNER[1], 0.0), (0.0, 0.0, -1.0)),
    Thruster("thruster6", (V_CORNER[0], -V_CORNER[1], 0.0), (0.0, 0.0, -1.0)),
    Thruster("thruster7", (-V_CORNER[0], V_CORNER[1], 0.0), (0.0, 0.0, -1.0)),
    Thruster("thruster8", (-V_CORNER[0], -V_CORNER[1], 0.0), (0.0, 0.0, -1.0)),
)

ACTUATORS = tuple(t.name for t in THRUSTERS)
TIME_CONSTANTS = tuple("T_" + k for k in ACTUATORS)
PARAMETERS = (tuple(f"m{i}" for i in range(1, 7)) + tuple(f"dl{i}" for i in range(1, 7))
              + tuple(f"dq{i}" for i in range(1, 7)) + ("w_minus_b", "bg_w"))

_RIGID = (MASS, MASS, MASS) + INERTIA


def _theta(rigid, added, lin, quad, w_minus_b, bg_w):
    return dict({f"m{i + 1}": rigid[i] + added[i] for i in range(6)},
                **{f"dl{i + 1}": lin[i] for i in range(6)}, **{f"dq{i + 1}": quad[i] for i in range(6)},
                w_minus_b=w_minus_b, bg_w=bg_w)


#: θ of [vB22]: W − B = 0.98 N; z_g W − z_b B = 0.01 m · B = 1.316 N·m.
TRUE_THETA = _theta(_RIGID, ADDED_MASS, LINEAR_DAMPING, QUADRATIC_DAMPING, WEIGHT - BUOYANCY,
                    R_G[2] * WEIGHT - R_B[2] * BUOYANCY)

#: The same θ from [Wu18] (standard BlueROV2, m = 11.5 kg, W/B = 112.8/114.8 N, I = 0.16 kg·m² each,
#: r_g = (0, 0, 0.02) m, r_b = 0), and T̂ = 0.1 s (no datasheet gives the lag; twice [PX4-17032]'s):
#: the initial estimates of the ``bluerov2_heavy`` example.
WU2018_ESTIMATES = dict(
    _theta((11.5, 11.5, 11.5, 0.16, 0.16, 0.16), (5.5, 12.7, 14.57, 0.12, 0.12, 0.12),
           (4.03, 6.22, 5.18, 0.07, 0.07, 0.07), (18.18, 21.66, 36.99, 1.55, 1.55, 1.55),
           112.8 - 114.8, 0.02 * 112.8),
    **{k: 0.1 for k in TIME_CONSTANTS})

#: Typical sensors of this vehicle (the ``typical`` profile of :mod:`marine_sim.sensors`; sources in
#: docs/guides/sensors.md): η, v and v̇ measured in parts (``Channel.components``) by the sensors a BlueROV2 Heavy
#: carries; entries (components, rate_hz, σ, bias, source). v̇: the linear half only, from the accelerometer
#: (nothing measures angular acceleration; the controller estimates that half, docs/guides/sensors.md).
TYPICAL_SENSORS = {
    "eta": [((0, 1), 1.0, 0.2, 0.0, "USBL position fix (x, y): 0.1-1 m noise at 0.5-2 Hz"),
            ((2,), 20.0, 0.01, 0.0, "pressure depth sensor (z): about 1 cm noise at 10-50 Hz"),
            ((3, 4, 5), 10.0, (0.0017, 0.0017, 0.0087), 0.0, "AHRS attitude (roll, pitch, heading): "
             "0.1-1 deg noise at 1-10 Hz (0.1 deg roll/pitch, 0.5 deg heading)")],
    "v": [((0, 1, 2), 5.0, 0.01, 0.0, "DVL body velocity (u, v, w): 0.5-1 cm/s single-ping noise at 5-8 Hz"),
          ((3, 4, 5), 100.0, 0.002, 0.0005,
           "MEMS IMU angular rate (p, q, r): 0.001-0.005 rad/s per sample at 100 Hz, bias 0.0005 rad/s")],
    "v_dot": [((0, 1, 2), 100.0, 0.05, 0.0, "MEMS IMU linear acceleration (u̇, v̇, ẇ): 0.02-0.05 m/s^2 at "
               "50-200 Hz, the specific force with gravity (AHRS attitude) and ω × v (gyro, DVL) removed")],
    "u": (20.0, 0.9, 0.0, "thruster feedback (ESC RPM telemetry as thrust): ~1 % of the T200's 90 N range "
          "at 10-50 Hz (the stock Basic ESC has none)"),
}

DATA = VehicleData(
    name="bluerov2_heavy",
    dof_names=("surge", "sway", "heave", "roll", "pitch", "yaw"),
    actuator_names=ACTUATORS,
    parameter_names=PARAMETERS,
    time_constant_names=TIME_CONSTANTS,
    true_values=dict(TRUE_THETA, **{k: TIME_CONSTANT_S for k in TIME_CONSTANTS}),
    thrusters=THRUSTERS,
    typical_sensors=TYPICAL_SENSORS,
)
