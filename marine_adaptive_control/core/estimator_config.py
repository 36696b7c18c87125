"""The estimator's configuration: every switch of :class:`~.controller.SampledController` in one frozen value.

:class:`EstimatorConfig` says which adaptation law runs and which protections and observers surround it; the
controller takes it in its constructor and builds its filters, observers and identifier from it (nothing is
switched on a built controller). :data:`PAPER` is the paper's sampled law exactly as written (the defaults);
the real-sensor preset (:data:`REAL_SENSOR_BY_MODE` for the settings that depend on the law mode only, the
rest decided per vehicle and sensor profile by ``assembly.estimator_config``) is what the examples run with a
non-ideal sensor profile, and :class:`EstimatorOverrides` is how a vehicle's own real-sensor estimator differs
from it (data beside the vehicle, ``marine_adaptive_control/vehicles``). Vary a configuration with
:func:`dataclasses.replace`; every value is validated when it is made (:class:`~.errors.GainError`).

Numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from types import MappingProxyType
from typing import Mapping

import numpy as np

from .actuator_identifier import ActuatorIdentifier
from .change_detector import ChangeDetector
from .errors import GainError
from .estimation import ProductFilter, RateBiasModel
from .protection import TIME_CONSTANT_LOOP_MARGIN, GainDecay

ADAPTATION_REGRESSORS = ("measured", "desired")
RATE_SATURATION_TESTS = ("predicted", "observed")
TIME_CONSTANT_FEEDBACKS = ("observed", "raw")


def _finite(x, name, *, low=None, strict=False, high=None):
    """``x`` as a float, finite and within the given bounds, else a GainError naming ``name``."""
    if isinstance(x, bool) or not isinstance(x, (int, float, np.floating, np.integer)):
        raise GainError(f"{name} must be a number, got {x!r}")
    x = float(x)
    ok = math.isfinite(x) and (low is None or (x > low if strict else x >= low)) and (high is None or x <= high)
    if not ok:
        bound = [] if low is None else [f"{'>' if strict else '≥'} {low:g}"]
        bound += [] if high is None else [f"≤ {high:g}"]
        raise GainError(f"{name} must be finite{' and ' + ' and '.join(bound) if bound else ''}, got {x!r}")
    return x


def _gain(x, name):
    """An observer gain L in (0, 1]."""
    return _finite(x, name, low=0.0, strict=True, high=1.0)


def _bool(x, name):
    if not isinstance(x, (bool, np.bool_)):
        raise GainError(f"{name} must be true or false, got {x!r}")


def _choice(x, choices, name):
    if x not in choices:
        raise GainError(f"{name} must be one of {choices}, got {x!r}")


@dataclass(frozen=True)
class HeadingBiasConfig:
    """The Kalman filter of (η, b) for the angular components of the position observer: a compass-like fix and
    a biased gyro (:class:`~.estimation.RateBiasModel`, docs/notes/estimates-under-noise.md, "The ship's true heading
    error").

    fix_sigma: σ of the fix [rad]; gyro_sigma: σ of the gyro per sample [rad/s] at ``gyro_rate_hz`` [Hz] (both
    from the vehicle's sensor profile); bias_walk: the bias random walk [rad/s/√s] (how fast b̂ keeps
    following); bias_prior: the prior σ of the bias [rad/s] (how fast b̂ first converges).
    """

    fix_sigma: float
    gyro_sigma: float
    gyro_rate_hz: float
    bias_walk: float
    bias_prior: float

    def __post_init__(self):
        _finite(self.fix_sigma, "heading.fix_sigma", low=0.0, strict=True)
        _finite(self.gyro_sigma, "heading.gyro_sigma", low=0.0)
        _finite(self.gyro_rate_hz, "heading.gyro_rate_hz", low=0.0, strict=True)
        _finite(self.bias_walk, "heading.bias_walk", low=0.0)
        _finite(self.bias_prior, "heading.bias_prior", low=0.0, strict=True)

    def model(self, h: float) -> RateBiasModel:
        """The noise model per control sample h: the gyro's σ averaged over the samples of one h, the walk's
        step σ over h.
        """
        return RateBiasModel(self.fix_sigma, self.gyro_sigma / np.sqrt(max(self.gyro_rate_hz * h, 1.0)),
                             self.bias_walk * np.sqrt(h), self.bias_prior)


@dataclass(frozen=True)
class PositionObserverConfig:
    """The position observer (:class:`~.estimation.PositionObserver`) that replaces the raw η fix.

    gain: L per sample of the components without a bias state (one value, or one per η component); or
    time_constants_s: τ_i [s] per η component, L_i = 1 − e^{−h/τ_i} (exactly one of the two);
    heading: the angular components' Kalman filter of (η, b) (None: the constant gain there too).
    """

    gain: float | tuple | None = None
    time_constants_s: tuple | None = None
    heading: HeadingBiasConfig | None = None

    def __post_init__(self):
        if (self.gain is None) == (self.time_constants_s is None):
            raise GainError("position observer: give exactly one of gain and time_constants_s")
        if self.gain is not None:
            for g in np.atleast_1d(self.gain):
                _gain(g, "position_observer.gain")
        else:
            if not isinstance(self.time_constants_s, tuple) or not self.time_constants_s:
                raise GainError(f"position_observer.time_constants_s must be a tuple, got {self.time_constants_s!r}")
            for t in self.time_constants_s:
                _finite(t, "position_observer.time_constants_s", low=0.0, strict=True)
        if self.heading is not None and not isinstance(self.heading, HeadingBiasConfig):
            raise GainError(f"position_observer.heading must be a HeadingBiasConfig, got {self.heading!r}")

    def gains(self, h: float):
        """L (a float or an array per component) at sample time h."""
        if self.gain is not None:
            return self.gain
        return -np.expm1(-h / np.array(self.time_constants_s))


@dataclass(frozen=True)
class IdentifierConfig:
    """The actuator identifier that gives T̂ from the actuator channel alone in place of (22)/(36)
    (:class:`~.actuator_identifier.ActuatorIdentifier`): its forgetting factor λ, the prior variance of ln T,
    the largest step of ln T̂ per sample, and the actuator feedback's σ per sample at its rate [Hz] (R is σ²
    over the samples one controller sample averages).
    """

    forgetting: float
    prior_variance: float
    max_step: float
    feedback_sigma: float
    feedback_rate_hz: float

    def __post_init__(self):
        _finite(self.feedback_sigma, "identifier.feedback_sigma", low=0.0, strict=True)
        _finite(self.feedback_rate_hz, "identifier.feedback_rate_hz", low=0.0, strict=True)
        self.identifier(0.1)   # λ, prior and step are ActuatorIdentifier's to check

    def noise_variance(self, h: float) -> float:
        """R: σ² over the feedback samples a controller at sample time h averages (``SensorSuite.average_s`` = h)."""
        return self.feedback_sigma * self.feedback_sigma / max(1, int(np.floor(self.feedback_rate_hz * h + 1e-9)))

    def identifier(self, h: float) -> ActuatorIdentifier:
        return ActuatorIdentifier(self.noise_variance(h), self.forgetting, self.prior_variance, self.max_step)


@dataclass(frozen=True)
class SampleInstantFeedbackConfig:
    """T̂'s update (36) on the raw actuator-feedback samples at their own instants
    (:class:`~.feedback_samples.SampleInstantAdaptation`, the BlueROV2's): τ [s] of its factors' low-pass (0:
    none) and whether its regressor is a dithered law's own excitation rate (lock-in; a law without a dither
    uses the law's regressor).
    """

    filter_s: float = 0.0
    lock_in: bool = True

    def __post_init__(self):
        _finite(self.filter_s, "sample_instant_feedback.filter_s", low=0.0)
        _bool(self.lock_in, "sample_instant_feedback.lock_in")


@dataclass(frozen=True)
class EstimatorConfig:
    """Every switch of the estimator (module doc); the defaults are the paper's sampled law (:data:`PAPER`).

    Attributes:
        adaptation_regressor: ``"measured"`` (the paper: Φ and u̇_d of the measured state in (21)–(22),
            (35)–(36)) or ``"desired"``: regressors of the desired trajectory, uncorrelated with the measurement
            noise (:func:`~.estimation.desired_compensation_rates`).
        filter_T_s, filter_theta_s: τ [s] of the adaptation-product filter of T̂'s and of θ̂'s products
            (:class:`~.estimation.ProductFilter`; 0: off; ``filter_theta_s`` None: as T̂'s).
        freeze_on_saturation: stop θ̂'s adaptation in samples where an actuator saturates (anti-windup);
        freeze_T_on_saturation: T̂'s too.
        dead_zone: ε ≥ 0 of the dead zone on the adaptation error (0: off).
        excitation_threshold: κ ≥ 0: adapt only while the desired trajectory moves (0: off).
        projected_feedforward: u̇_d with the projected θ̂̇ (the rate θ̂ moves at on a bound of the box).
        rate_saturation: ``"observed"`` (the actuator moved ≥ 0.9 ṙ_max h in the last sample) or
            ``"predicted"`` (|u_c − u| > ṙ_max T̂): how the anti-windup detects rate saturation.
        time_constant_margin: κ of the sampled time-constant loop's margin (None: the plain Euler step).
        time_constant_rate_power: power of T̂ weighting α in (22)/(36) (0: the paper's law).
        time_constant_filter_cap: cap of λτ of the [T̂, product-filter] loop (None: off).
        theta_filter_cap: cap of λτ_θ of the [θ̂, product-filter] loop (None: off).
        gain_decay: the decreasing adaptation gain (:class:`~.protection.GainDecay`; None: constant Γ, α).
        time_constant_feedback: which actuator feedback T̂'s error ũ is taken from with an actuator observer:
            ``"observed"`` (its estimate, as the command) or ``"raw"`` (the measured samples).
        saturation_error_model: the adaptation takes the errors less the part the actuator limits made
            (:func:`~.protection.saturation_error_step`; one-DOF vehicles only).
        identifier: T̂ from the actuator channel alone (:class:`IdentifierConfig`; None: (22)/(36)).
        actuator_observer_gain: L of the actuator observer that replaces the raw u feedback (None: off).
        position_observer: the observer that replaces the raw η fix (:class:`PositionObserverConfig`; None: off).
        rate_observer_gain: L of the rate observer that replaces the measured v (None: off).
        sample_instant_feedback: T̂'s update on the raw feedback samples at their instants
            (:class:`SampleInstantFeedbackConfig`; None: off; needs the run's sensor suite).
        change_detector: restarts the gain decay (and the identifier's variance) when the estimates are pushed as
            after a change of the vehicle (:class:`~.change_detector.ChangeDetector`; None: off; acts only with
            ``gain_decay``).
    """

    adaptation_regressor: str = "measured"
    filter_T_s: float = 0.0
    filter_theta_s: float | None = None
    freeze_on_saturation: bool = True
    freeze_T_on_saturation: bool = True
    dead_zone: float = 0.0
    excitation_threshold: float = 0.0
    projected_feedforward: bool = False
    rate_saturation: str = "observed"
    time_constant_margin: float | None = TIME_CONSTANT_LOOP_MARGIN
    time_constant_rate_power: float = 0.0
    time_constant_filter_cap: float | None = None
    theta_filter_cap: float | None = None
    gain_decay: GainDecay | None = None
    time_constant_feedback: str = "observed"
    saturation_error_model: bool = False
    identifier: IdentifierConfig | None = None
    actuator_observer_gain: float | None = None
    position_observer: PositionObserverConfig | None = None
    rate_observer_gain: float | None = None
    sample_instant_feedback: SampleInstantFeedbackConfig | None = None
    change_detector: ChangeDetector | None = None

    def __post_init__(self):
        _choice(self.adaptation_regressor, ADAPTATION_REGRESSORS, "adaptation_regressor")
        _choice(self.rate_saturation, RATE_SATURATION_TESTS, "rate_saturation")
        _choice(self.time_constant_feedback, TIME_CONSTANT_FEEDBACKS, "time_constant_feedback")
        def number(name, **bounds):   # validated and stored as a float (equal configs compare equal)
            object.__setattr__(self, name, _finite(getattr(self, name), name, **bounds))

        for name in ("filter_T_s", "dead_zone", "excitation_threshold", "time_constant_rate_power"):
            number(name, low=0.0)
        if self.filter_theta_s is not None:
            number("filter_theta_s", low=0.0)
        for name in ("freeze_on_saturation", "freeze_T_on_saturation", "projected_feedforward",
                     "saturation_error_model"):
            _bool(getattr(self, name), name)
            object.__setattr__(self, name, bool(getattr(self, name)))
        for name in ("time_constant_margin", "time_constant_filter_cap", "theta_filter_cap"):
            if getattr(self, name) is not None:
                number(name, low=0.0, strict=True)
        for name in ("actuator_observer_gain", "rate_observer_gain"):
            if getattr(self, name) is not None:
                number(name, low=0.0, strict=True, high=1.0)
        for name, cls in (("gain_decay", GainDecay), ("identifier", IdentifierConfig),
                          ("position_observer", PositionObserverConfig),
                          ("sample_instant_feedback", SampleInstantFeedbackConfig),
                          ("change_detector", ChangeDetector)):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), cls):
                raise GainError(f"{name} must be a {cls.__name__} or None, got {getattr(self, name)!r}")
        if self.identifier is not None and self.saturation_error_model:
            raise GainError("the saturation error model is for T̂ by (22)/(36), not with the actuator identifier")

    def product_filter(self, h: float) -> ProductFilter:
        """A fresh adaptation-product filter at sample time h."""
        return ProductFilter(h, self.filter_T_s, self.filter_theta_s)

    def check_vehicle(self, n: int, p: int) -> None:
        """Refuse what the vehicle (n DOF, p actuators) cannot run: the saturation error model off one DOF."""
        if self.saturation_error_model and (n != 1 or p != 1):
            raise GainError(f"the saturation error model is for one-DOF vehicles (n = p = 1), not n = {n}, p = {p}")


#: The paper's sampled law exactly as written: measured regressors, no filter, observer or identifier, the
#: anti-windup freeze, constant gains (with the sampled time-constant loop's margin of docs/theory/sampled-hold.md).
PAPER = EstimatorConfig()

_FIELDS = frozenset(f.name for f in fields(EstimatorConfig))


def _frozen_mapping(m, name) -> Mapping:
    m = MappingProxyType(dict(m))
    unknown = sorted(set(m) - _FIELDS)
    if unknown:
        raise GainError(f"{name}: not estimator settings: {unknown}; known: {sorted(_FIELDS)}")
    return m


@dataclass(frozen=True)
class EstimatorOverrides:
    """How one vehicle's real-sensor estimator differs from the shared real-sensor preset (data beside the
    vehicle, its ``Vehicle.real_sensor_estimator``).

    always: settings replaced for every law; adaptive: replaced in addition when the law adapts (not the
    known-parameter law); from_settings: settings the run settings keep (``adaptation.*``, e.g.
    ``freeze_on_saturation``) where the preset would replace them.
    """

    always: Mapping = field(default_factory=dict)
    adaptive: Mapping = field(default_factory=dict)
    from_settings: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "always", _frozen_mapping(self.always, "overrides.always"))
        object.__setattr__(self, "adaptive", _frozen_mapping(self.adaptive, "overrides.adaptive"))
        unknown = sorted(set(self.from_settings) - _FIELDS)
        if unknown:
            raise GainError(f"overrides.from_settings: not estimator settings: {unknown}")

    def __hash__(self):
        return hash((tuple(sorted(self.always.items(), key=str)), tuple(sorted(self.adaptive.items(), key=str)),
                     self.from_settings))

    def apply(self, config: EstimatorConfig, settings_config: EstimatorConfig, adaptive: bool) -> EstimatorConfig:
        """``config`` (the preset) with these overrides; ``settings_config``: the run settings' values."""
        changes = dict(self.always)
        if adaptive:
            changes.update(self.adaptive)
        changes.update({k: getattr(settings_config, k) for k in self.from_settings})
        return replace(config, **changes) if changes else config


#: No vehicle-specific change of the real-sensor preset.
NO_OVERRIDES = EstimatorOverrides()


# -- the real-sensor preset --------------------------------------------------------------------------------

#: The real-sensor preset's change detector (:class:`~.change_detector.ChangeDetector`; why these values: the preset's
#: notes below).
CHANGE_DETECTOR = ChangeDetector(short_s=10.0, long_s=100.0, threshold=0.015, ratio=3.0, arm_gain=0.2)


@dataclass(frozen=True)
class RealSensorPreset:
    """The real-sensor preset's data; ``assembly.estimator_config`` makes a vehicle's configuration from it (the
    per-vehicle and per-profile decisions) and the vehicle's own :class:`EstimatorOverrides`.

    common: settings every vehicle and mode shares (field → value); by_mode: settings per law mode; the rate
    observer's gain by sensor profile (``default_profile``'s for a profile not listed); the position observer's
    gain of the components without a bias state; the heading observer's bias random walk [rad/s/√s] and its prior σ
    as a multiple of the profile's gyro bias; the actuator identifier's forgetting factor, prior variance of ln T
    and largest step of ln T̂ per sample; the change detector of a one-DOF vehicle (None: none).
    """

    common: Mapping
    by_mode: Mapping
    rate_observer_gain_by_profile: Mapping
    default_profile: str
    position_observer_gain: float
    heading_bias_walk: float
    heading_bias_prior_factor: float
    identifier_forgetting: float
    identifier_prior_variance: float
    identifier_max_step: float
    gain_decay_vehicle_time_s: Mapping | None = None
    change_detector: ChangeDetector | None = None

    def __post_init__(self):
        if self.change_detector is not None and not isinstance(self.change_detector, ChangeDetector):
            raise GainError(f"preset.change_detector must be a ChangeDetector or None, got {self.change_detector!r}")
        object.__setattr__(self, "common", _frozen_mapping(self.common, "preset.common"))
        modes = {m: _frozen_mapping(v, f"preset.by_mode[{m!r}]") for m, v in dict(self.by_mode).items()}
        if set(modes) != {"velocity", "position"}:
            raise GainError(f"preset.by_mode needs the modes velocity and position, got {sorted(modes)}")
        object.__setattr__(self, "by_mode", MappingProxyType(modes))
        gains = MappingProxyType({k: _gain(v, f"preset.rate_observer_gain_by_profile[{k!r}]")
                                  for k, v in dict(self.rate_observer_gain_by_profile).items()})
        if self.default_profile not in gains:
            raise GainError(f"preset.default_profile {self.default_profile!r} has no rate observer gain")
        object.__setattr__(self, "rate_observer_gain_by_profile", gains)
        _gain(self.position_observer_gain, "preset.position_observer_gain")
        _finite(self.heading_bias_walk, "preset.heading_bias_walk", low=0.0)
        _finite(self.heading_bias_prior_factor, "preset.heading_bias_prior_factor", low=0.0, strict=True)
        ActuatorIdentifier(1.0, self.identifier_forgetting, self.identifier_prior_variance, self.identifier_max_step)
        if self.gain_decay_vehicle_time_s is not None:
            times = MappingProxyType({m: _finite(t, f"preset.gain_decay_vehicle_time_s[{m!r}]", low=0.0, strict=True)
                                      for m, t in dict(self.gain_decay_vehicle_time_s).items()})
            if set(times) != set(modes):
                raise GainError(f"preset.gain_decay_vehicle_time_s needs the modes {sorted(modes)}, "
                                f"got {sorted(times)}")
            object.__setattr__(self, "gain_decay_vehicle_time_s", times)
        for mode in modes:                        # every mode's settings make a valid configuration
            self.for_mode(PAPER, mode)

    def for_mode(self, base: EstimatorConfig, mode: str) -> EstimatorConfig:
        """``base`` with the common and ``mode``'s settings."""
        if mode not in self.by_mode:
            raise GainError(f"mode must be one of {tuple(self.by_mode)}, got {mode!r}")
        return replace(base, **self.common, **self.by_mode[mode])

    def gain_decay_for_vehicle(self, config: EstimatorConfig, mode: str, vehicle_time_s: float) -> EstimatorConfig:
        """``config`` with its gain decay on the time axis of a vehicle whose own time constant is
        ``vehicle_time_s`` [s] (τ_v = m/d, linearised at the nominal speed; 0: the decay as chosen, in seconds).

        The decay's t₀ and τ were chosen on the shipped example of ``mode``, whose τ_v is
        ``gain_decay_vehicle_time_s[mode]``; a vehicle k times slower converges k times later, so t₀ and τ are
        stretched by max(1, τ_v / τ_v,example) (:meth:`~.protection.GainDecay.scaled`; never shortened: a decay
        later than needed costs variance, one too early freezes the estimates where the transient left them,
        docs/notes/bias-on-slow-vessels.md, "Mechanism").
        """
        _finite(vehicle_time_s, "vehicle_time_s", low=0.0)
        if vehicle_time_s == 0.0 or config.gain_decay is None or self.gain_decay_vehicle_time_s is None:
            return config
        factor = max(1.0, vehicle_time_s / self.gain_decay_vehicle_time_s[mode])
        return config if factor == 1.0 else replace(config, gain_decay=config.gain_decay.scaled(factor))

    def rate_observer_gain(self, profile: str) -> float:
        g = self.rate_observer_gain_by_profile
        return g.get(profile, g[self.default_profile])


#: The real-sensor preset (why each value: measured on the campaigns of docs/notes/campaign-targets.md and
#: docs/notes/estimates-under-noise.md):
#:
#: * adapt on regressors of the desired trajectory, uncorrelated with the noise, through the product filter
#:   (estimates-under-noise.md, "Noise enters both factors"); T̂ keeps adapting while saturated, so a too small T̂
#:   whose command keeps the actuator saturated is not locked there (estimates-under-noise.md, "The ship from m̂");
#: * θ̂ is *not* frozen while an actuator saturates: a far start above the truth makes the command itself saturate
#:   the rudder in a limit cycle, which the freeze then keeps (campaign-targets.md, "Runs on a bound": seed 0 ship
#:   run 36, ``harsh``, locked at m̂ = 2.7 m for 600 s with the freeze). The ideal profile keeps the paper's freeze;
#: * λτ_θ of the [θ̂, product-filter] loop capped at 1/2, a damping ratio of 1/√2 or more for τ_θs² + s + λ
#:   (campaign-targets.md, "Runs on a bound": without it the ship's m̂, d̂ swing between their bounds after far
#:   starts); λτ of the [T̂, product-filter] loop at 1/4, critical damping of τs² + s + λ (campaign-targets.md,
#:   "`typical` and `harsh`");
#: * T̂̇ = −α T̂^0.5 ũ r: 1, the relative gradient, with constant gains; 0.5 with the decreasing gain, which
#:   already takes the variance 1 was for, while a fast actuator started low converges as αT^power
#:   (campaign-targets.md, "The estimator's variance": seed 0, ship 78.0 → 84.5 %);
#: * T̂'s error ũ from the raw actuator feedback, not the actuator observer's estimate, whose model half is
#:   computed with T̂ itself and so hides half of T̂'s error from its own update (campaign-targets.md, "Fast
#:   rudders"; the command still uses the observer's estimate);
#: * the actuator observer's gain L = 0.3: 0.5 since the feedback's window is aligned exactly; 0.3 since T̂ adapts
#:   on the raw feedback, so the observer only smooths the command (campaign-targets.md, "Fast rudders": seed 0,
#:   ship 0.1 / 0.2 / 0.3 / 0.5 / 0.7: 93.5 / 94.0 / 94.5 / 93.0 / 91.0 %);
#: * by mode, τ [s] of T̂'s product: the ROV is best at 1.5 s (0.75 s: more noise, 3 s: slower), the ship at 3 s
#:   (1.5 s and 5 s both worse) (campaign-targets.md, "`typical` and `harsh`"); of θ̂'s: the 3 s lag destabilises
#:   heavy velocity-mode (ROV) runs (estimates-under-noise.md, "`typical` sensors"); the position mode's is 1.5 s
#:   since the gain decay takes that variance and the [θ̂, filter] loop is capped (seed 0, ship ``typical``, τ_θ
#:   1 / 1.5 / 2 s all leave no run on a bound: campaign-targets.md, "Runs on a bound");
#: * by mode, the decreasing adaptation gain (:class:`~.protection.GainDecay`): γ = 1 for the first t₀ of
#:   adaptation, then 1/(1 + (t_a − t₀)/τ), floored. Chosen on the tuning stream over t₀ 30–150 s, τ 10–400 s,
#:   floor 0.03–0.2, judged on held-out seed 7 (campaign-targets.md, "The estimator's variance"), re-chosen once T̂
#:   adapts on the raw feedback ("Fast rudders"); the position mode's t₀ re-chosen (was 60 s:
#:   :data:`GRADIENT_T_DECAY`) once T̂ comes from the actuator identifier, which no longer waits on the decay: on the
#:   tuning seeds 0 / 1 / 2 t₀ = 30 s shortens the ship's ``typical`` median 2 % settling 83.4 / 83.0 / 80.4 →
#:   70.3 / 77.9 / 75.6 s with the same fractions and no run on a bound (campaign-targets.md, "T̂ from the actuator
#:   channel"). Those seconds are the shipped examples' (τ_v = m/d: the paper ship's 4 s; the paper ROV's m/(2d₀v̄)
#:   = 2.2 s at its mean set-point v̄ = 0.9 m/s): a run given its vehicle's own τ_v (``adaptation.vehicle_time_s``)
#:   stretches them by τ_v/τ_v,example when that is > 1 (:meth:`RealSensorPreset.gain_decay_for_vehicle`; on a
#:   27 s ship the 30 s decay froze m̂ 25 % off, docs/notes/bias-on-slow-vessels.md);
#: * the rate observer's L (position mode) by sensor profile: the model's rate corrected toward the gyro, which
#:   keeps its noise off a fast rudder's rate limit (estimates-under-noise.md, "Fast rudders behind a 5 deg/s rate
#:   limit": 0.1 / 0.2 / 0.3 / 0.5 / 0.7). A noisier gyro wants a lower gain (a Kalman gain falls with the
#:   measurement noise): ``harsh`` (3× the noise) 0.3 (seed 0: 79.5 → 95.0 % within 10 % from 300 s;
#:   campaign-targets.md, "Fast rudders"). A profile not listed uses the ``typical`` gain;
#: * the position observer's L = 0.3 for the linear components (1: the raw fix); the heading observer's bias walk
#:   (the steady bias loop's τ ≈ 30 s at 10 Hz) and its prior σ 4× the gyro's bias (the first convergence), the
#:   fix's and the gyro's σ from the vehicle's ``typical`` sensor profile (``harsh`` scales every σ alike;
#:   estimates-under-noise.md, "The ship's true heading error");
#: * no change detector yet (``change_detector=None``): :data:`CHANGE_DETECTOR` (one-DOF vehicles, the full adaptive
#:   law) restarts the gain decay when the estimates are pushed as after a change of the vehicle, but over the wide
#:   seed-7 ``harsh`` campaigns it fires in fault-free far-start runs (ROV 10 % from 300 s 1.0 → 0.915, ship 0.975
#:   → 0.755; docs/notes/faults.md, "The change detector"), so it is opt-in (``replace(config,
#:   change_detector=CHANGE_DETECTOR)``) until it is silent there. Its values: a 10 s mean of the relative drive
#:   above 0.015 /s and 3× its 100 s mean, armed once γ ≤ 0.2 (t_a ≥ t₀ + 4τ). Chosen on
#:   the examples' runs of docs/notes/faults.md, "The change detector": silent over 600 s fault-free ``typical`` and
#:   ``harsh`` runs of both (0.01 /s fired once in each ``harsh`` run), and after a mass step ×1.3 / ×0.7 at
#:   150 s the ROV's ``typical`` estimates are back within 10 % in 19.9 / 19.6 s instead of 113.5 / 153.5 s;
#: * the actuator identifier of a one-DOF vehicle whose profile measures the actuator with noise: λ (memory
#:   h/(1 − λ) = 100 s at 10 Hz), the prior variance of ln T (1: a factor e; the campaigns' starts are 0.25–4× the
#:   truth), the largest step of ln T̂; chosen on the tuning seeds 0 / 1 / 2 (campaign-targets.md, "T̂ from the
#:   actuator channel"). With it the saturation error model is off: it was for T̂ reading the clipped command's
#:   deficit as lag, which the identifier's T̂ does not read, and its z_s half alone sent fresh seed-10 ship run 199
#:   onto its bounds.
REAL_SENSORS = RealSensorPreset(
    common={"adaptation_regressor": "desired", "freeze_on_saturation": False, "freeze_T_on_saturation": False,
            "theta_filter_cap": 0.5, "time_constant_rate_power": 0.5, "time_constant_filter_cap": 0.25,
            "time_constant_feedback": "raw", "actuator_observer_gain": 0.3},
    by_mode={"velocity": {"filter_T_s": 1.5, "filter_theta_s": 0.5, "gain_decay": GainDecay(40.0, 15.0, 0.05)},
             "position": {"filter_T_s": 3.0, "filter_theta_s": 1.5, "gain_decay": GainDecay(30.0, 15.0, 0.05)}},
    rate_observer_gain_by_profile={"typical": 0.5, "harsh": 0.3}, default_profile="typical",
    position_observer_gain=0.3, heading_bias_walk=9.5e-6, heading_bias_prior_factor=4.0,
    identifier_forgetting=0.999, identifier_prior_variance=1.0, identifier_max_step=0.05,
    gain_decay_vehicle_time_s={"velocity": 2.2, "position": 4.0},
    change_detector=None)

#: The position mode's decay of T̂ by the gradient law (22)/(36) with the saturation error model, before the
#: actuator identifier (campaign-targets.md, "Fast rudders" to "A second held-out stream"): for re-running that law
#: (:func:`gradient_time_constant_law`).
GRADIENT_T_DECAY = GainDecay(60.0, 15.0, 0.05)


def gradient_time_constant_law(config: EstimatorConfig, mode: str) -> EstimatorConfig:
    """A real-sensor ``config`` with the law before the actuator identifier: T̂ by the gradient law (22)/(36) with
    its protections, the saturation error model on where the preset gave a one-DOF vehicle either (the identifier
    or the model: a multi-DOF ``config`` has neither and keeps it off), and in position mode the gain decay from
    60 s (:data:`GRADIENT_T_DECAY`).
    """
    one_dof = config.identifier is not None or config.saturation_error_model
    return replace(config, identifier=None, saturation_error_model=one_dof,
                   gain_decay=GRADIENT_T_DECAY if mode == "position" else config.gain_decay)
