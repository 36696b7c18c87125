"""BlueROV2 Heavy (von Benzon et al. 2022 model, eight T200 thrusters), registered for every entry point.

Data: :mod:`marine_vehicle_data.bluerov2_heavy` (every value cited there); plant:
:class:`marine_sim.models.bluerov2_heavy.BlueROV2HeavyPlant`; regressor:
:class:`~marine_adaptive_control.core.bluerov2_regressor.BlueROV2HeavyRegressor`; kinematics: zyx
Euler angles (:class:`~marine_adaptive_control.core.kinematics.Euler6DOF`); B (6 x 8) from the
thruster layout here, independently of the plant (``test/test_bluerov2_heavy.py`` compares them).

ROS: the full 6-DOF pose, twist and acceleration (:class:`~marine_adaptive_control.vehicles.frames.Spatial6`:
ENU position and FLU attitude quaternion in ``odom``, FLU body rates), so the simulator and controller
nodes run it; set-points on ``reference/pose`` / ``reference/twist`` (every DOF). Its example
(``reproduce --example bluerov2_heavy``, over ROS in the main job, ``campaign``) runs through the common
path (:mod:`marine_adaptive_control.runs.assembly`) with the data here: the real-sensor estimator and T̂
learning, the PID baseline it is compared with and its targets (the ``thrusters_and_pose`` summary,
:mod:`marine_adaptive_control.runs.analysis`). Its default actuator limits are the T200's datasheet
values and it has a published start (Wu 2018), which ``identify`` uses.
"""

from marine_sim.models.bluerov2_heavy import T200_LIMITS, BlueROV2HeavyPlant  # noqa: F401
from marine_vehicle_data import bluerov2_heavy as data

from ..core.bluerov2_regressor import BlueROV2HeavyRegressor
from ..core.estimator_config import EstimatorOverrides, PositionObserverConfig, SampleInstantFeedbackConfig
from ..core.kinematics import Euler6DOF
from ..core.protection import GainDecay
from ..core.vehicles import VehicleSpec, thruster_input_matrix
from .frames import Spatial6
from .vehicle import DefaultLimits, PIDBaseline, RealSensorAdaptation, Vehicle

DATA = data.DATA

#: T200 at 16 V: 5.1 kgf forward, 4.1 kgf reverse, 500 N/s (values and sources in marine_vehicle_data.bluerov2_heavy);
#: projection box: inertias > 0, damping ≥ 0, W − B and BG of either sign (as config/offline/bluerov2_heavy.yaml).
LIMITS = DefaultLimits(
    u_min=(data.U_MIN_N,), u_max=(data.U_MAX_N,), rate_max=(data.RATE_MAX_N_PER_S,),
    theta_min=(0.01,) * 6 + (0.0,) * 12 + (-20.0, -10.0), theta_max=(200.0,) * 6 + (1000.0,) * 12 + (20.0, 10.0),
    T_min=(0.01,), T_max=(1.0,))


#: τ [s] of the adaptation-product filter with real sensors: T̂'s products 3 s, as the ship's (the real-sensor
#: preset's position mode); θ̂'s unfiltered (0): any lag of the 3 s (or even 0.5 s) the 1-DOF examples use, inside
#: this vehicle's fast θ̂ loop (Γ up to 2·10⁵ at 100 Hz), makes θ̂ oscillate and the vehicle lose its attitude
#: (measured, noise-free multi-rate sensors, 20 s: attitude RMS 9.3° with 3 s, 4.1° with 0.5 s, 0.012° unfiltered;
#: docs/notes/bluerov2-heavy.md, "Typical sensors").
ADAPTATION_FILTER_S, ADAPTATION_FILTER_THETA_S = 3.0, 0.0
#: Time constants τ_i [s] of the position observer's correction toward each component's fix, x, y, z, φ, θ, ψ
#: (gain L_i = 1 − e^{−h/τ_i} per sample): the 1 Hz USBL fix is blended over 20 s of DVL dead reckoning,
#: the 20 Hz depth over 2 s, the 10 Hz AHRS over 4 s of gyro integration (the other examples' 0.3 per sample
#: passes the fixes' noise unfiltered at 100 Hz; measured 30 s runs: docs/notes/bluerov2-heavy.md, "Typical sensors").
POSITION_OBSERVER_TAU_S = (20.0, 20.0, 2.0, 4.0, 4.0, 4.0)

#: How the BlueROV2's real-sensor estimator differs from the shared real-sensor preset (docs/notes/bluerov2-heavy.md,
#: "Typical sensors"): its product filter and position observer above; no rate observer (measured on the ship only,
#: the BlueROV2 keeps its gyro rates); its settings' anti-windup freeze (the real-sensor change was measured on the
#: ship and the ROV; its θ̂ is unfiltered, so the θ̂ filter cap does not act either). With the adaptive law: T̂'s
#: update (36) on the raw thruster-feedback samples at their own instants, its regressor the null-space dither's rate
#: (lock-in, unfiltered; on the aligned, observed û instead, whose model error makes T̂ = T unstable), the actuator
#: observer's L = 0.05, and its own decreasing gain (t₀ 100 s, τ 25 s, floor 0.1, which took seed 1's "every T̂
#: within 5 %" from 371 s to 105 s; the scalar examples' was re-chosen for their raw-feedback T̂ update, which the
#: BlueROV2's sample-instant update already is); with the known law constant gains.
REAL_SENSOR_ESTIMATOR = EstimatorOverrides(
    always={"filter_T_s": ADAPTATION_FILTER_S, "filter_theta_s": ADAPTATION_FILTER_THETA_S, "rate_observer_gain": None,
            "position_observer": PositionObserverConfig(time_constants_s=POSITION_OBSERVER_TAU_S), "gain_decay": None},
    adaptive={"gain_decay": GainDecay(100.0, 25.0, 0.1), "actuator_observer_gain": 0.05,
              "sample_instant_feedback": SampleInstantFeedbackConfig(filter_s=0.0, lock_in=True)},
    from_settings=("freeze_on_saturation",))


#: The thruster groups whose null-space pattern of B carries the dither: horizontal 1–4 (all forward),
#: vertical 5–8 ((+, −, −, +)); :func:`~marine_adaptive_control.core.null_space_dither.group_patterns`.
THRUSTER_GROUPS = ((0, 1, 2, 3), (4, 5, 6, 7))
#: The shipped real-sensor T̂ learning besides the estimator: α = 10⁻⁵ s/N², a 7 N dither at 3 / 3.75 Hz
#: (horizontal / vertical group) as the sample-instant update's only regressor (lock-in), m1 … m6 ≥ half the
#: datasheet's; why these: docs/notes/bluerov2-heavy.md, "Typical sensors".
REAL_SENSOR_ADAPTATION = RealSensorAdaptation(inertia_floor=0.5, alpha=1e-5, dither_amplitude_n=(7.0, 7.0),
                                              dither_frequency_hz=(3.0, 3.75), thruster_groups=THRUSTER_GROUPS,
                                              inertia_names=DATA.parameter_names[:6])

#: The per-axis PID baseline's gains (x, y, z, φ, θ, ψ): ArduSub's ratios, scaled per axis to a 45° phase margin
#: (docs/notes/bluerov2-heavy.md, "PID baseline"): K_p = ArduSub's PSC_POSXY_P 1, PSC_POSZ_P 3, ATC_ANG_*_P 6 [1/s];
#: K_v = c_i k_v0, K_i = c_i² k_i0 with (k_v0, k_i0) = (4, 2) xy, (8, 1) z, (8, 5) roll/pitch, (7, 0.7) yaw, and c_i
#: the largest scale keeping 45° of phase margin in loop i against the 50 ms thruster lag and the half-sample
#: hold delay at 100 Hz. Its acceleration targets are scaled by the datasheet (initial-estimate) inertias m1 … m6.
PID_DEFAULTS = {"k_p": (1.0, 1.0, 3.0, 6.0, 6.0, 6.0), "k_v": (15.25, 15.25, 21.02, 17.41, 17.41, 21.11),
                "k_i": (29.09, 29.09, 6.90, 23.69, 23.69, 6.37), "i_max": (1.0,) * 6}
PID_BASELINE = PIDBaseline(PID_DEFAULTS, inertia_names=DATA.parameter_names[:6])

#: The targets of its example (the ``thrusters_and_pose`` summary): with ideal sensors every T̂ within 5 % from
#: 120 s on and the second half's RMS errors; with real sensors every T̂ within 5 % from 300 s on (errors reported).
TARGETS = {"ideal": {"T_hat_within_5pct_from_s": 120.0, "position_rms_m": 0.05, "attitude_rms_deg": 2.0},
           "real": {"T_hat_within_5pct_from_s": 300.0}}


def spec() -> VehicleSpec:
    """Φ of the BlueROV2 Heavy, J(η) with zyx Euler angles, and B (6 x 8) = [f; r × f] per thruster."""
    t = DATA.thrusters
    B = thruster_input_matrix([x.position for x in t], [x.direction for x in t], DATA.dof_names)
    return VehicleSpec(DATA.name, BlueROV2HeavyRegressor(), Euler6DOF(), B,
                       DATA.dof_names, DATA.actuator_names, DATA.time_constant_names)


def plant(values, **kw):
    """The von Benzon plant with true values ``values`` (a name → value map); ``kw``: ``substeps``, ``limits``."""
    return BlueROV2HeavyPlant(**kw, **values)


VEHICLE = Vehicle(DATA, spec, plant, Spatial6(), default_setpoint=(0.2, 0.0, 0.0, 0.0, 0.0, 0.0),
                  description="BlueROV2 Heavy, 6 DOF, eight T200 thrusters (von Benzon et al. 2022)", limits=LIMITS,
                  limits_from_datasheet=True, datasheet_estimates=data.WU2018_ESTIMATES,
                  real_sensor_estimator=REAL_SENSOR_ESTIMATOR, real_sensor_adaptation=REAL_SENSOR_ADAPTATION,
                  pid_baseline=PID_BASELINE, targets=TARGETS)
