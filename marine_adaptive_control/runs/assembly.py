"""Assembly: the plant, the controller and the set-point schedule of a run, from its settings.

Every function takes :class:`~.settings.RunSettings` or the already resolved
:class:`~.vehicle_settings.VehicleSettings` (resolving once, then reusing, saves the work); the
vehicle-specific parts come from the registry (:mod:`..vehicles`). :func:`run` runs one closed loop.
Numpy only (no ROS).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from marine_sim.sensors import SensorError, make_suite, profile_channels

from ..core.controller import SampledController
from ..core.estimator_config import (
    PAPER,
    REAL_SENSORS,
    EstimatorConfig,
    HeadingBiasConfig,
    IdentifierConfig,
    PositionObserverConfig,
    RealSensorPreset,
)
from ..core.laws import CascadedLaw
from ..core.null_space_dither import DitheredController, DitheredLaw, group_patterns
from ..core.pid_baseline import PerAxisPID, PIDGains
from ..core.protection import ActuatorLimits
from ..core.reference import ReferenceModel, SetpointSchedule
from ..core.runner import simulate
from ..vehicles import get as get_vehicle
from .settings import SettingsError
from .vehicle_settings import VehicleSettings, resolve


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
    faults = r.settings.faults.events
    kw = {"faults": faults} if faults else {}          # a plant with scheduled faults (marine_sim.faults)
    return r.vehicle.plant(values, substeps=r.settings.substeps, limits=r.limits, **kw)


def make_controller(settings, law_name=None, config: EstimatorConfig | None = None, sensors=None,
                    dither=None) -> SampledController:
    """The sampled controller for ``settings`` (``law_name`` overrides ``settings.law``), its estimator configured
    by ``config`` (default: the paper's law with the settings' ``adaptation.*`` switches, :func:`settings_estimator`;
    a sensor profile's: :func:`estimator_config`); ``sensors``: the run's sensor suite, for a configuration whose
    T̂ update reads the raw feedback samples. ``dither``: a z(t) (:class:`~..core.null_space_dither.SineDither`, one
    entry per actuator group of the vehicle's :attr:`~..vehicles.RealSensorAdaptation.thruster_groups`) added to u_d
    in B's null space (:class:`~..core.null_space_dither.DitheredLaw`), or None. The desired trajectory starts at
    rest at the settings' ``initial_pose`` when they give one.
    """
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
    cls = SampledController
    if dither is not None:
        groups = r.vehicle.real_sensor_adaptation.thruster_groups
        law = DitheredLaw(law, group_patterns(veh.input_matrix(np.zeros(veh.n)), groups), dither)
        cls = DitheredController
    ctrl = cls(law, ref, theta0, T0, limits=r.limits, bounds=r.bounds,
               config=settings_estimator(r) if config is None else config, sensors=sensors)
    if s.initial_pose:
        ctrl.reset_reference(np.array(s.initial_pose))
    return ctrl


def make_pid(settings) -> PerAxisPID:
    """The vehicle's per-axis PID baseline (:attr:`~..vehicles.Vehicle.pid_baseline`, gains ``pid.*``) on the
    adaptive controller's reference model, its acceleration targets scaled by the initial estimates of the
    baseline's inertias; it adapts nothing (its θ̂, T̂ stay at the initial estimates).

    Raises:
        SettingsError: the vehicle has no PID baseline.
    """
    r = resolve(settings)
    if r.pid_gains is None:
        raise SettingsError(f"vehicle {r.name} has no PID baseline")
    adaptive = make_controller(r)         # the same reference model, limits and estimates' start
    g = r.pid_gains
    gains = PIDGains.make(r.vehicle.n, g["k_p"], g["k_v"], g["k_i"], g["i_max"])
    theta0, T0 = r.initial_vectors()
    inertia = [r.initial_estimates[k] for k in r.vehicle.pid_baseline.inertia_names]
    pid = PerAxisPID(r.vehicle.spec(), adaptive.reference, gains, inertia, limits=r.limits,
                     theta_hat=theta0, T_hat=T0)
    if r.settings.initial_pose:
        pid.reset_reference(np.array(r.settings.initial_pose))
    return pid


def real_sensor_settings(settings, adaptation=None):
    """(settings, dither) of an adaptive run with a sensor suite: the vehicle's real-sensor T̂ learning
    (:attr:`~..vehicles.Vehicle.real_sensor_adaptation`, or ``adaptation`` in its place: its α, its inertias'
    projection floor) applied to ``settings``, and its null-space dither (None: none); ``settings`` unchanged when
    the vehicle has none.
    """
    r = resolve(settings)
    real = r.vehicle.real_sensor_adaptation if adaptation is None else adaptation
    if real is None:
        return r, None
    s = r.settings
    if real.alpha is not None:
        s = s.replace(gains=replace(s.gains, alpha=(real.alpha,)))
    if real.inertia_floor is not None:
        floor = list(r.per["adaptation.theta_min"])
        names = list(r.vehicle.parameter_names)
        for k in real.inertia_names:
            i = names.index(k)
            floor[i] = max(floor[i], real.inertia_floor * r.initial_estimates[k])
        s = s.replace(adaptation=replace(s.adaptation, theta_min=tuple(floor)))
    return resolve(s), real.dither()


def settings_estimator(settings, projected_feedforward=None) -> EstimatorConfig:
    """The paper's law (:data:`~..core.estimator_config.PAPER`) with the settings' estimator switches
    (``adaptation.freeze_on_saturation``, ``dead_zone``, ``excitation_threshold``, ``projected_feedforward``;
    ``projected_feedforward`` given: that value instead of the settings').
    """
    a = settings.adaptation if hasattr(settings, "adaptation") else resolve(settings).settings.adaptation
    return EstimatorConfig(freeze_on_saturation=bool(a.freeze_on_saturation), dead_zone=a.dead_zone,
                           excitation_threshold=a.excitation_threshold,
                           projected_feedforward=bool(a.projected_feedforward if projected_feedforward is None
                                                      else projected_feedforward))


#: The settings (``adaptation.*``) a sensor profile's estimator can replace, by configuration field.
SETTINGS_FIELDS = {"freeze_on_saturation": "adaptation.freeze_on_saturation", "dead_zone": "adaptation.dead_zone",
                   "excitation_threshold": "adaptation.excitation_threshold",
                   "projected_feedforward": "adaptation.projected_feedforward"}


def estimator_config(vehicle: str, mode: str, profile: str = "typical", actuator_sigma: float = 0.0, *,
                     base: EstimatorConfig = PAPER, adaptive: bool = True,
                     preset: RealSensorPreset = REAL_SENSORS, vehicle_time_s: float = 0.0) -> EstimatorConfig:
    """The estimator of a run with a non-ideal sensor profile (``typical``, ``harsh``, or a custom suite's name) on
    the registered ``vehicle`` in law ``mode``: the real-sensor ``preset``
    (:data:`..core.estimator_config.REAL_SENSORS`,
    why each value there) over ``base`` (the settings' switches, :func:`settings_estimator`), with the vehicle's own
    overrides (``Vehicle.real_sensor_estimator``, data in its module; ``adaptive``: the law adapts, not the
    known-parameter law). The ideal profile keeps the paper's law exactly (:func:`run_estimator`).

    Per vehicle kind: a one-DOF vehicle (n = p = 1) whose profile measures the actuator with noise takes T̂ from
    the actuator channel alone (the identifier, R from the profile's feedback σ and rate, or from
    ``actuator_sigma`` > 0: a real feedback's σ per sample, ``adaptation.actuator_feedback_sigma``); one without it
    adapts on the errors less the part the actuator limits made (the saturation error model). Position mode: the
    position observer, its angular components (if any) the Kalman filter of (η, b) whose noise figures are the
    vehicle's ``typical`` profile's (:func:`heading_bias_config`), and the rate observer, its gain by profile.
    ``vehicle_time_s`` > 0 (the vehicle's own τ_v, ``adaptation.vehicle_time_s``): the gain decay on that vehicle's
    time axis (:meth:`~..core.estimator_config.RealSensorPreset.gain_decay_for_vehicle`).
    """
    veh = get_vehicle(vehicle)
    overrides = veh.real_sensor_estimator
    config = preset.for_mode(base, mode)
    changes = {}
    if veh.data.n == 1 and veh.data.p == 1:
        ident = identifier_config(vehicle, profile, actuator_sigma, preset)
        changes.update(identifier=ident, saturation_error_model=ident is None, change_detector=preset.change_detector)
    if mode == "position":
        if "position_observer" not in overrides.always:   # (its figures are the vehicle's profile's)
            angular = bool(np.any(veh.spec().kinematics.angular))   # a heading to filter with a gyro bias
            changes["position_observer"] = PositionObserverConfig(
                preset.position_observer_gain, heading=heading_bias_config(vehicle, preset) if angular else None)
        changes["rate_observer_gain"] = preset.rate_observer_gain(profile)
    config = overrides.apply(replace(config, **changes), base, adaptive)
    return preset.gain_decay_for_vehicle(config, mode, vehicle_time_s)


def run_estimator(settings, profile=None, law_name=None, real_sensors=False) -> EstimatorConfig:
    """The estimator :func:`run` (and the controller node) configures for ``settings`` under sensor profile
    ``profile`` (None or ``ideal``: :func:`settings_estimator`, the paper's law, unless ``real_sensors``: a sensor
    suite of that name is read; else :func:`estimator_config`).
    """
    r = resolve(settings)
    s = r.settings
    base = settings_estimator(s)
    if profile in (None, "ideal") and not real_sensors:
        return base
    return estimator_config(s.vehicle, s.mode, profile, s.adaptation.actuator_feedback_sigma, base=base,
                            adaptive=(law_name or s.law) != "known", vehicle_time_s=s.adaptation.vehicle_time_s)


def overridden_settings(base: EstimatorConfig, config: EstimatorConfig, profile: str) -> list:
    """One line per setting (``adaptation.*``, :data:`SETTINGS_FIELDS`) whose value ``base`` (the settings') has and
    ``config`` (the run's estimator) replaces, e.g. ``adaptation.freeze_on_saturation`` under ``typical``: what a
    run reports instead of ignoring it silently.
    """
    out = []
    for name, setting in SETTINGS_FIELDS.items():
        given, used = getattr(base, name), getattr(config, name)
        if given != used:
            out.append(f"{setting} = {_show(given)} is replaced by {_show(used)}: the {profile!r} sensor profile's "
                       f"estimator sets it")
    return out


def _show(x):
    return str(x).lower() if isinstance(x, bool) else f"{x!r}"


def identifier_config(vehicle: str, profile: str, sigma: float = 0.0, preset: RealSensorPreset = REAL_SENSORS):
    """The actuator identifier of a one-DOF vehicle under sensor profile ``profile``
    (:class:`~..core.estimator_config.IdentifierConfig`, R from the actuator feedback's σ per sample and rate), or
    None when the profile does not measure the actuator with noise (``ideal``, an unknown profile or vehicle).
    ``sigma`` > 0 replaces the profile's σ per sample (a real feedback's; the profile still gives the rate).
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
    return IdentifierConfig(preset.identifier_forgetting, preset.identifier_prior_variance,
                            preset.identifier_max_step, sigma, chans[0].rate_hz)


def heading_bias_config(vehicle: str, preset: RealSensorPreset = REAL_SENSORS) -> HeadingBiasConfig:
    """The heading observer's noise figures from the vehicle's ``typical`` sensor profile: the fix's σ (its η
    channel), the gyro's σ per sample, its rate and bias (its v channel; the prior σ is the preset's
    ``heading_bias_prior_factor`` × the bias, the walk the preset's). ``harsh`` scales every σ and bias alike;
    the observer keeps the ``typical`` figures (docs/notes/estimates-under-noise.md, "The ship's true heading error").
    Raises :class:`~marine_sim.sensors.SensorError` for a vehicle whose profile does not measure η and v whole.
    """
    chans = {c.quantity: c for c in profile_channels(vehicle, "typical") if c.components is None}
    if "eta" not in chans or "v" not in chans or chans["v"].rate_hz is None:
        raise SensorError(f"{vehicle}: the heading observer needs the typical profile's whole η and v channels "
                          "(a vehicle measured in parts sets its own position observer)")
    fix, gyro = chans["eta"], chans["v"]
    return HeadingBiasConfig(float(np.max(fix.sigma)), float(np.max(gyro.sigma)), float(gyro.rate_hz),
                             preset.heading_bias_walk, preset.heading_bias_prior_factor * float(np.max(gyro.bias)))


def make_schedule(settings) -> SetpointSchedule:
    """The offline set-point schedule (also what ``reference_publisher`` publishes)."""
    r = resolve(settings)
    return SetpointSchedule(r.schedule_times, r.schedule_values, r.repeat_period)


def make_sensors(settings, profile: str):
    """The sensor suite of a named profile (``ideal``/``typical``/``harsh``) for the settings' vehicle.

    ``ideal`` gives None (the paper's exact measurements, and the ``noise.*`` settings if any).
    """
    if profile in (None, "ideal"):
        return None
    s = resolve(settings).settings
    return make_suite(s.vehicle, profile, seed=s.seed, faults=s.faults.events)


def run(settings, law_name=None, progress=None, sensors=None, controller_hook=None, schedule=None,
        disturbance=None, estimator=None, adaptation=None):
    """Run one closed loop; returns the :class:`~..core.runner.SampleLog`.

    ``law_name``: the settings' law by default; ``known``, ``negligible_actuator``, or ``pid``: the vehicle's PID
    baseline (:func:`make_pid`). The plant starts at rest at the settings' ``initial_pose`` when they give one.

    ``schedule`` replaces the settings' set-point schedule (t → set-point (n,)); ``disturbance`` is an
    optional t → τ_ext (n,) on the plant (:func:`~..core.runner.simulate`), e.g. for a drift experiment
    under a sensor profile (``bench/drift_sensors.py``).

    ``sensors``: a profile name (see :func:`make_sensors`) or a sensor suite; None or ``"ideal"`` keeps
    the ``noise.*`` white-noise settings (all zero in the shipped configs) and the paper's law. With a
    suite the controller runs the real-sensor estimator of the suite's profile (:func:`run_estimator`), an
    adaptive law the vehicle's real-sensor T̂ learning (:func:`real_sensor_settings`); the PID baseline reads
    the held samples as they come (it has no model to advance them with).

    ``estimator``: an :class:`~..core.estimator_config.EstimatorConfig` in place of that one, or a function of it
    returning one (e.g. ``lambda c: dataclasses.replace(c, gain_decay=None)``); ``adaptation``: a
    :class:`~..vehicles.RealSensorAdaptation` in place of the vehicle's.

    ``controller_hook``: optional callable given the controller just before the loop starts (e.g. to observe its
    steps, :mod:`.sensor_runs`); its configuration is fixed (read-only).
    """
    r = resolve(settings)
    s = r.settings
    plant = make_plant(r)
    x0 = plant.initial_state(eta0=s.initial_pose) if s.initial_pose else None
    schedule = make_schedule(r) if schedule is None else schedule
    suite = make_sensors(r, sensors) if sensors is None or isinstance(sensors, str) else sensors
    if suite is None and s.faults.events.of_kind("sensor_dropout"):
        raise SettingsError("faults.schedule: a sensor_dropout needs a sensor profile with sampled sensors "
                            "(typical or harsh); the ideal profile measures continuously")
    if suite is not None:
        if hasattr(suite, "reset"):
            suite.reset()
        if hasattr(suite, "average_s"):   # the controller uses every sample of a faster sensor
            suite.average_s = r.sample_time
    if law_name == "pid":
        ctrl = make_pid(r)
    else:
        config = settings_estimator(s) if suite is None else \
            run_estimator(r, getattr(suite, "name", "typical"), law_name, real_sensors=True)
        if callable(estimator):
            config = estimator(config)
        elif estimator is not None:
            config = estimator
        adapted, dither = r, None
        if suite is not None and (law_name or s.law) != "known":
            adapted, dither = real_sensor_settings(r, adaptation)
        ctrl = make_controller(adapted, law_name, config=config, sensors=suite, dither=dither)
    if controller_hook is not None:
        controller_hook(ctrl)
    if suite is not None:
        return simulate(plant, ctrl, schedule, s.duration_s, x0=x0, sensors=suite, progress=progress,
                        disturbance=disturbance, align=law_name != "pid")
    noise = {k: getattr(s.noise, k) for k in ("v", "v_dot", "eta", "u")}
    rng = np.random.default_rng(s.seed)
    return simulate(plant, ctrl, schedule, s.duration_s, x0=x0, noise_std=noise, rng=rng, progress=progress,
                    disturbance=disturbance)


__all__ = ["VehicleSettings", "actuator_limits", "estimator_config", "initial_estimates", "make_controller",
           "make_pid", "make_plant", "make_schedule", "make_sensors", "overridden_settings", "real_sensor_settings",
           "resolve", "run", "run_estimator", "settings_estimator", "true_values"]
