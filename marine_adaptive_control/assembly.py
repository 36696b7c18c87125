"""Assembly: the plant, the controller and the set-point schedule of a run, from its settings.

Every function takes :class:`~.settings.RunSettings` or the already resolved
:class:`~.vehicle_settings.VehicleSettings` (resolving once, then reusing, saves the work); the
vehicle-specific parts come from the registry (:mod:`.vehicles`). :func:`run` runs one closed loop.
Numpy only (no ROS).
"""

from __future__ import annotations

import numpy as np

from marine_sim.sensors import SensorError, make_suite, profile_channels

from .core.actuator_identifier import ActuatorIdentifier
from .core.controller import SampledController
from .core.estimation import ActuatorObserver, PositionObserver, ProductFilter, RateBiasModel, RateObserver
from .core.laws import CascadedLaw
from .core.protection import ActuatorLimits, GainDecay
from .core.reference import ReferenceModel, SetpointSchedule
from .core.runner import simulate
from .vehicle_settings import VehicleSettings, resolve

#: τ [s] of θ̂'s products by law mode: the 3 s lag destabilises heavy velocity-mode (ROV) runs, while the
#: ship's high-gain position-mode loop needed it for its variance (docs/notes/estimates-under-noise.md, "`typical`
#: sensors", measured). The position mode's is 1.5 s since the gain decay takes that variance and the [θ̂, filter] loop
#: is capped (THETA_FILTER_CAP): seed 0, ship `typical`, τ_θ 1 / 1.5 / 2 s all leave no run on a bound
#: (docs/notes/campaign-targets.md, "Runs on a bound")
ADAPTATION_FILTER_THETA_S = {"velocity": 0.5, "position": 1.5}
#: τ [s] of T̂'s product by law mode, with the [T̂, filter] loop capped (TIME_CONSTANT_FILTER_CAP): measured on
#: the wide campaign space's `typical` campaigns, the ROV is best at 1.5 s (0.75 s: more noise, 3 s: slower), the ship
#: at 3 s (1.5 s and 5 s both worse) (docs/notes/campaign-targets.md, "`typical` and `harsh`")
ADAPTATION_FILTER_T_S = {"velocity": 1.5, "position": 3.0}
#: power of T̂ in T̂̇ = −α T̂^power ũ r with real sensors (docs/notes/campaign-targets.md, "`typical` and `harsh`", fix 3):
#: 1, the relative gradient, with constant gains; 0.5 with the decreasing gain (GAIN_DECAY), which already takes the
#: variance 1 was for, while a fast actuator started low converges as αT^power (docs/notes/campaign-targets.md, "The
#: estimator's variance": seed 0, ship 78.0 → 84.5 %)
TIME_CONSTANT_RATE_POWER = 0.5
#: λτ bound of the [T̂, product-filter] loop: 1/4, critical damping of τs² + s + λ (docs/notes/campaign-targets.md,
#: "`typical` and `harsh`", fix 2)
TIME_CONSTANT_FILTER_CAP = 0.25
#: λτ_θ bound of the [θ̂, product-filter] loop (core/protection.theta_filter_loop_scale): 1/2, a damping ratio of
#: 1/√2 or more for τ_θs² + s + λ. Without it the ship's m̂, d̂ swing between their bounds after far starts
#: (docs/notes/campaign-targets.md, "Runs on a bound": seed 0, ship `typical`, λτ_θ caps 0.25 / 0.5 / 1 at τ_θ = 1.5 s
#: ...)
THETA_FILTER_CAP = 0.5
#: anti-windup with real sensors: θ̂ is *not* frozen while an actuator saturates. A far start above the truth makes
#: the command itself saturate the rudder in a limit cycle, which the freeze then keeps: θ̂ can never leave the
#: estimates that cause it (docs/notes/campaign-targets.md, "Runs on a bound": seed 0 ship run 36, `harsh`, locked at m̂
#: = 2.7 m for 600 s with the freeze). The ideal profile keeps the paper's freeze (``adaptation.freeze_on_saturation``).
FREEZE_THETA_ON_SATURATION = False
#: gain L of the actuator observer used with real sensors (1: raw feedback; docs/notes/estimates-under-noise.md). 0.5
#: since the feedback's window is aligned exactly (docs/notes/campaign-targets.md, "`typical` and `harsh`": campaigns
#: 0.15 / 0.3 / 0.5 / 0.75 / 1); 0.3 since T̂ adapts on the raw feedback (TIME_CONSTANT_FEEDBACK), so the observer only
#: smooths the command (docs/notes/campaign-targets.md, "Fast rudders": seed 0, ship 0.1 / 0.2 / 0.3 / 0.5 / 0.7: 93.5 /
#: 94.0 / 94.5 / 93.0 / 91.0 %)
ACTUATOR_OBSERVER_GAIN = 0.3
#: gain L of the rate observer (position mode) per sensor profile: the model's rate corrected toward the gyro,
#: which keeps its noise off a fast rudder's rate limit (docs/notes/estimates-under-noise.md, "Fast rudders behind a 5
#: deg/s rate limit": campaigns 0.1 / 0.2 / 0.3 / 0.5 / 0.7). A noisier gyro wants a lower gain (a Kalman gain falls
#: with the measurement noise): `harsh` (3× the noise)
#: 0.3, measured on the tuning stream (seed 0: 79.5 → 95.0 % within 10 % from 300 s; docs/notes/campaign-targets.md,
#: "Fast rudders"). A profile not listed uses the `typical` gain.
RATE_OBSERVER_GAIN = {"typical": 0.5, "harsh": 0.3}
#: gain L of the position complementary filter's linear components with real sensors (1: raw fix)
POSITION_OBSERVER_GAIN = 0.3
#: the heading (angular η) observer's gyro-bias Kalman filter with real sensors (docs/notes/estimates-under-noise.md,
#: "The ship's true heading error"): the fix's σ [rad], the gyro's σ per sample [rad/s] at its rate [Hz] (the ship's
#: `typical` compass and gyro, marine_sim.sensors.TYPICAL; `harsh` scales every σ alike, which leaves the steady-state
#: gains unchanged), the bias random walk [rad/s/√s] (the steady bias loop's τ ≈ 30 s at 10 Hz) and the bias prior σ
#: [rad/s] (4x the typical bias: the first convergence)
HEADING_FIX_SIGMA, GYRO_SIGMA, GYRO_RATE_HZ, GYRO_BIAS_WALK, GYRO_BIAS_PRIOR = 0.005, 0.002, 50.0, 9.5e-6, 0.002
#: the decreasing adaptation gain with real sensors, by law mode: γ = 1 for the first t₀ = 100 s of
#: adaptation, then 1/(1 + (t_a − t₀)/τ) with τ = 25 s, floored at 0.1 (reached at t_a = 325 s)
#: (core/protection.GainDecay). Chosen on the tuning stream (seed 0) of the wide campaign space's `typical` campaigns
#: over t₀ 30–150 s, τ 10–400 s, floor 0.03–0.2; judged on the held-out seed 7 (docs/notes/campaign-targets.md, "The
#: estimator's variance"). Re-chosen (was 100 s, 25 s, 0.1 for both) once T̂ adapts on the raw actuator feedback
#: (TIME_CONSTANT_FEEDBACK): its estimate converges sooner, so the variance can be taken sooner
#: (docs/notes/campaign-targets.md, "Fast rudders"). The position mode's t₀ re-chosen (was 60 s) once T̂ comes from the
#: actuator identifier (IDENTIFIER_*), which no longer waits on the decay: on the tuning seeds 0 / 1 / 2, t₀ 0–80 s, τ
#: 8–30 s, floor 0.05 / 0.1, t₀ = 30 s shortens the ship's `typical` median 2 % settling 83.4 / 83.0 / 80.4 → 70.3 /
#: 77.9 / 75.6 s with the same fractions and no run on a bound (docs/notes/campaign-targets.md, "T̂ from the actuator
#: channel")
GAIN_DECAY = {"velocity": GainDecay(40.0, 15.0, 0.05), "position": GainDecay(30.0, 15.0, 0.05)}
#: the position-mode decay of docs/notes/campaign-targets.md, "Fast rudders" to "A second held-out stream" (before the
#: identifier), for re-running those sections' law
SECTION_9_POSITION_DECAY = GainDecay(60.0, 15.0, 0.05)
#: which actuator feedback T̂'s error ũ is taken from with real sensors: "raw", the measured samples, not the
#: actuator observer's estimate, whose model half is computed with T̂ itself and so hides half of T̂'s error
#: from its own update (docs/notes/campaign-targets.md, "Fast rudders"; the command still uses the observer's estimate)
TIME_CONSTANT_FEEDBACK = "raw"
#: with real sensors, a one-DOF vehicle's adaptation takes the errors less their response to the actuator limits'
#: clipping (core/protection.saturation_error_step, Karason & Annaswamy's augmented error): without it T̂ reads
#: the saturation deficit as actuator lag, and a heavy ship started far above the truth stays in a limit cycle
#: between its rudder limits with T̂ on its bound (docs/notes/campaign-targets.md, "A second held-out stream"). Only
#: where T̂ is (22)/(36)'s, not the identifier's (docs/notes/campaign-targets.md, "T̂ from the actuator channel": with the
#: identifier the model's z_s alone sent fresh seed-10 ship run 199 onto its bounds; off, every tuning seed's figures
#: are the same and run 199 converges)
SATURATION_ERROR_MODEL = True
#: with real sensors, a one-DOF vehicle's T̂ comes from the actuator channel alone (core/actuator_identifier: recursive
#: least squares in ln T̂ on an output-error model of (3) with the servo's rate limit) in place of (22)/(36): the
#: forgetting factor λ (memory h/(1 − λ) = 100 s at 10 Hz), the prior variance of ln T (1: a factor e; the space's
#: starts are 0.25–4× the truth) and the largest step of ln T̂ per sample. Chosen on the tuning seeds 0 / 1 / 2
#: (docs/notes/campaign-targets.md, "T̂ from the actuator channel"); R is the profile's feedback variance
#: (:func:`actuator_noise_variance`)
IDENTIFIER_FORGETTING, IDENTIFIER_PRIOR_VARIANCE, IDENTIFIER_MAX_STEP = 0.999, 1.0, 0.05


def true_values(settings) -> dict:
    """True plant parameters: the vehicle's defaults overridden by the settings."""
    return dict(resolve(settings).true_values)


def initial_estimates(settings) -> dict:
    """Initial θ̂, T̂: the settings' values; a missing one defaults to half the true value."""
    return dict(resolve(settings).initial_estimates)


def actuator_limits(settings) -> ActuatorLimits:
    """The actuator magnitude and rate limits (enforced by the plant, respected by the controller)."""
    return resolve(settings).limits


def make_plant(settings, values=None):
    """The simulated vehicle with its true parameters (or ``values``) and physical actuator limits."""
    r = resolve(settings)
    values = dict(r.true_values) if values is None else values
    return r.vehicle.plant(values, substeps=r.settings.substeps, limits=r.limits)


def make_controller(settings, law_name=None) -> SampledController:
    """The sampled controller for ``settings`` (``law_name`` overrides ``settings.law``)."""
    r = resolve(settings)
    s = r.settings
    veh = r.vehicle.spec()
    law_name = law_name or s.law
    law = CascadedLaw(veh, r.gains, mode=s.mode, adaptive=(law_name != "known"),
                      actuator_model=(law_name != "negligible_actuator"),
                      sample_time=r.sample_time, hold_correction=s.hold_compensation)
    ref = ReferenceModel(veh.n, s.reference.omega, s.reference.zeta, list(r.per["reference.rate_limit"]),
                         list(r.per["reference.lower"]), list(r.per["reference.upper"]), r.sample_time,
                         angular=veh.kinematics.angular if s.mode == "position" else None)
    theta0, T0 = r.truth_vectors() if law_name == "known" else r.initial_vectors()
    theta0, T0 = [float(x) for x in theta0], [float(x) for x in T0]
    a = s.adaptation
    return SampledController(law, ref, theta0, T0, limits=r.limits, bounds=r.bounds,
                             freeze_on_saturation=a.freeze_on_saturation, dead_zone=a.dead_zone,
                             excitation_threshold=a.excitation_threshold,
                             projected_feedforward=a.projected_feedforward)


def make_schedule(settings) -> SetpointSchedule:
    """The offline set-point schedule (also what ``reference_publisher`` publishes)."""
    r = resolve(settings)
    return SetpointSchedule(r.schedule_times, r.schedule_values, r.settings.reference.repeat_period or None)


def make_sensors(settings, profile: str):
    """The sensor suite of a named profile (``ideal``/``typical``/``harsh``) for the settings' vehicle.

    ``ideal`` gives None (the paper's exact measurements, and the ``noise.*`` settings if any).
    """
    if profile in (None, "ideal"):
        return None
    s = resolve(settings).settings
    return make_suite(s.vehicle, profile, seed=s.seed)


def use_real_sensors(ctrl: SampledController, mode: str, profile: str = "typical",
                     actuator_sigma: float = 0.0) -> SampledController:
    """Configure ``ctrl`` for a non-ideal sensor profile, as :func:`run` does (and the controller node).

    Real sensors: adapt on regressors of the desired trajectory, uncorrelated with the noise, through
    the product filter; the actuator observer and (position mode) the position and rate observers replace
    the raw feedback (docs/notes/estimates-under-noise.md; the rate observer: "Fast rudders behind a 5 deg/s rate
    limit"). T̂ adapts by the weighted gradient T̂̇ = −α T̂^power ũ r with the [T̂, filter] loop kept critically damped or
    slower (``time_constant_rate_power``, ``time_constant_filter_cap``; docs/notes/campaign-targets.md, "`typical` and
    `harsh`") on the raw actuator feedback (``time_constant_feedback``, docs/notes/campaign-targets.md, "Fast rudders"),
    and Γ, α fall after the first 40 s / 60 s of adaptation (``gain_decay``, :data:`GAIN_DECAY`;
    docs/notes/campaign-targets.md, "The estimator's variance"). θ̂'s [θ̂, filter] loop is kept at a damping ratio of 1/√2
    or more (``theta_filter_cap``) and θ̂ is not frozen while saturated (``freeze_on_saturation``;
    docs/notes/campaign-targets.md, "Runs on a bound"); a one-DOF vehicle's adaptation takes the errors less the part
    the actuator limits made (``saturation_error_model``; docs/notes/campaign-targets.md, "A second held-out stream")
    unless its T̂ comes from the actuator channel alone (``time_constant_identifier``, in place of the T̂ update above,
    when the profile measures the actuator with noise; docs/notes/campaign-targets.md, "T̂ from the actuator channel").
    ``profile`` (the sensor profile's name) picks the rate observer's gain (:data:`RATE_OBSERVER_GAIN`) and the
    identifier's R, unless ``actuator_sigma`` > 0 (``adaptation.actuator_feedback_sigma``: the real feedback's σ per
    sample) gives it. The ideal profile keeps the paper's law exactly (not called).
    """
    ctrl.adaptation_regressor = "desired"
    ctrl.adaptation_filter = ProductFilter(ctrl.h, ADAPTATION_FILTER_T_S[mode], ADAPTATION_FILTER_THETA_S[mode])
    ctrl.freeze_on_saturation = FREEZE_THETA_ON_SATURATION
    ctrl.freeze_T_on_saturation = False
    ctrl.theta_filter_cap = THETA_FILTER_CAP
    ctrl.time_constant_rate_power = TIME_CONSTANT_RATE_POWER
    ctrl.time_constant_filter_cap = TIME_CONSTANT_FILTER_CAP
    ctrl.gain_decay = GAIN_DECAY[mode]
    ctrl.time_constant_feedback = TIME_CONSTANT_FEEDBACK
    veh = ctrl.law.vehicle
    if veh.n == 1 and veh.p == 1 and IDENTIFIER_FORGETTING is not None:
        R = actuator_noise_variance(veh.name, profile, ctrl.h, actuator_sigma)
        if R is not None:
            ctrl.time_constant_identifier = ActuatorIdentifier(R, IDENTIFIER_FORGETTING, IDENTIFIER_PRIOR_VARIANCE,
                                                               IDENTIFIER_MAX_STEP)
    # the saturation error model with (22)/(36) only: it was for T̂ reading the clipped command's deficit as lag,
    # which the identifier's T̂ does not read; its z_s half alone is the inconsistent one
    # (docs/notes/campaign-targets.md, "A second held-out stream" and "T̂ from the actuator channel")
    ctrl.saturation_error_model = (SATURATION_ERROR_MODEL and veh.n == 1 and veh.p == 1
                                   and ctrl.time_constant_identifier is None)
    if ACTUATOR_OBSERVER_GAIN < 1.0:
        ctrl.actuator_observer = ActuatorObserver(ACTUATOR_OBSERVER_GAIN)
    if mode == "position":
        ctrl.position_observer = heading_bias_observer(ctrl.law.vehicle.kinematics, ctrl.h)
        # the gyro's noise kept off the rudder (docs/notes/estimates-under-noise.md, "Fast rudders behind a 5 deg/s rate
        # limit"), its gain by profile (docs/notes/campaign-targets.md, "Fast rudders")
        ctrl.rate_observer = RateObserver(RATE_OBSERVER_GAIN.get(profile, RATE_OBSERVER_GAIN["typical"]))
    return ctrl


def actuator_noise_variance(vehicle: str, profile: str, h: float, sigma: float = 0.0):
    """R of the actuator identifier: the variance of the actuator feedback a controller at sample time h reads
    under sensor profile ``profile`` (σ² over the samples one read averages, ``SensorSuite.average_s`` = h), or
    None when the profile does not measure the actuator with noise (``ideal``, an unknown vehicle). ``sigma`` > 0
    replaces the profile's σ per sample (a real feedback's; the profile still gives the rate).
    """
    try:
        chans = [c for c in profile_channels(vehicle, profile) if c.quantity == "u" and c.rate_hz is not None]
    except SensorError:
        return None
    if len(chans) != 1 or chans[0].components is not None:
        return None
    if not sigma > 0.0:
        sigma = float(np.max(np.atleast_1d(chans[0].sigma)))
    if not sigma > 0.0:
        return None
    return sigma * sigma / max(1, int(np.floor(chans[0].rate_hz * h + 1e-9)))


def heading_bias_observer(kinematics, h) -> PositionObserver:
    """The position observer of a real-sensor profile: the angular components (heading, from a compass and
    a biased gyro) are the Kalman filter of (η, b) of :data:`HEADING_FIX_SIGMA` …, the linear ones the
    constant gain :data:`POSITION_OBSERVER_GAIN` (docs/notes/estimates-under-noise.md, "The ship's true heading error").
    """
    model = RateBiasModel(HEADING_FIX_SIGMA, GYRO_SIGMA / np.sqrt(max(GYRO_RATE_HZ * h, 1.0)),
                          GYRO_BIAS_WALK * np.sqrt(h), GYRO_BIAS_PRIOR)
    angular = np.asarray(kinematics.angular, bool)
    return PositionObserver(kinematics, POSITION_OBSERVER_GAIN, model, None if angular.all() else angular)


def run(settings, law_name=None, progress=None, sensors=None, controller_hook=None, schedule=None,
        disturbance=None):
    """Run one closed loop; returns the :class:`~.core.runner.SampleLog`.

    ``schedule`` replaces the settings' set-point schedule (t → set-point (n,)); ``disturbance`` is an
    optional t → τ_ext (n,) on the plant (:func:`~.core.runner.simulate`), e.g. for a drift experiment
    under a sensor profile (``bench/drift_sensors.py``).

    ``controller_hook``: optional callable given the fully configured controller just before the loop
    starts (e.g. to observe its steps, :mod:`.sensor_runs`); it must not change the controller's numbers.

    ``sensors``: a profile name (see :func:`make_sensors`) or a sensor suite; None or ``"ideal"`` keeps
    the ``noise.*`` white-noise settings (all zero in the shipped configs) and the paper's law. With a
    suite the controller adapts on desired-trajectory regressors (``adaptation_regressor="desired"``).
    """
    r = resolve(settings)
    s = r.settings
    plant = make_plant(r)
    ctrl = make_controller(r, law_name)
    schedule = make_schedule(r) if schedule is None else schedule
    suite = make_sensors(r, sensors) if sensors is None or isinstance(sensors, str) else sensors
    if suite is not None:
        if hasattr(suite, "reset"):
            suite.reset()
        if hasattr(suite, "average_s"):   # the controller uses every sample of a faster sensor
            suite.average_s = ctrl.h
        use_real_sensors(ctrl, s.mode, getattr(suite, "name", "typical"), s.adaptation.actuator_feedback_sigma)
        if controller_hook is not None:
            controller_hook(ctrl)
        return simulate(plant, ctrl, schedule, s.duration_s, sensors=suite, progress=progress,
                        disturbance=disturbance)
    noise = {k: getattr(s.noise, k) for k in ("v", "v_dot", "eta", "u")}
    rng = np.random.default_rng(s.seed)
    if controller_hook is not None:
        controller_hook(ctrl)
    return simulate(plant, ctrl, schedule, s.duration_s, noise_std=noise, rng=rng, progress=progress,
                    disturbance=disturbance)


__all__ = ["VehicleSettings", "actuator_limits", "initial_estimates", "make_controller", "make_plant",
           "make_schedule", "make_sensors", "resolve", "run", "true_values", "use_real_sensors"]
