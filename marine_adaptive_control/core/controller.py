"""The sampled adaptive controller: reference model + law + estimate integration at a fixed rate.

One :meth:`SampledController.step` per sample k (t_k = k h):

1. the reference model gives (x_d, ẋ_d, ẍ_d, x⃛_d) at t_k;
2. the law (:class:`~.laws.CascadedLaw`) gives u_c(t_k) from the estimates at t_k;
3. the estimates advance over the hold interval, θ̂_{k+1} = θ̂_k + h θ̂̇_k, T̂_{k+1} = T̂_k + h T̂̇_k
   (forward Euler of (21)–(22) or (35)–(36));
4. the reference model advances toward the set-point.

u_c(t_k) is then held by the caller for one sample (zero-order hold).

Optional protections (:mod:`.protection`): the command is clipped to the actuator limits, adaptation is
frozen while an actuator saturates, and the estimates are projected onto a box. The estimator's switches
(regressors, filters, observers, identifier, gain decay, caps, freezes, …) are one frozen
:class:`~.estimator_config.EstimatorConfig` given to the constructor. With the defaults (no limits, unbounded
θ̂, T̂ ≥ 1e-3, :data:`~.estimator_config.PAPER`) the controller is exactly the paper's sampled law.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from . import validation
from .actuator_identifier import log_step_to_rate
from .errors import GainError, NonFiniteError
from .estimation import (
    ActuatorObserver,
    ModelAcceleration,
    PositionObserver,
    RateObserver,
    desired_compensation_rates,
    fill_unmeasured,
)
from .estimator_config import PAPER, EstimatorConfig
from .feedback_samples import SampleInstantAdaptation
from .laws import CascadedLaw, LawOutput
from .protection import (
    ActuatorLimits,
    ParameterBounds,
    dead_zone_scale,
    excitation_level,
    filtered_loop_rate_scale,
    protect,
    saturation_error_step,
    theta_filter_loop_scale,
    time_constant_gain_weight,
    time_constant_rate_scale,
)
from .reference import ReferenceModel

RATE_SATURATION_FRACTION = 0.9   #: |Δu| ≥ this × ṙ_max h counts as moving at the rate limit
#: Largest adaptation time t_a a resumed controller accepts [s]: ten years of adapting, more than a vehicle's
#: service life (t_a grows only while the excitation gate lets adaptation through, and is kept across resumes).
MAX_ADAPTATION_TIME_S = 10 * 365.25 * 86400.0


def _number(x, name) -> float:
    """``x`` as a float if it is a number (not a bool, a string or a container); GainError else."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise GainError(f"{name}: expected numbers, got {repr(x)[:80]}")
    return float(x)


class SampledController:
    """Args:
        law: the control law; its ``sample_time`` (when set) must equal the reference model's.
        reference: reference model with one channel per DOF.
        theta0: initial θ̂ (q,).
        T0: initial T̂ (p,), each > 0.
        limits: :class:`~.protection.ActuatorLimits` the command is clipped to (default: none).
        bounds: :class:`~.protection.ParameterBounds` for projection (default: T̂ ≥ 1e-3 only).
        config: the estimator's configuration (:class:`~.estimator_config.EstimatorConfig`: the adaptation
            regressor, product filter, observers, identifier, gain decay, caps, freezes, dead zone, excitation
            gate, …; default :data:`~.estimator_config.PAPER`, the paper's law). The controller builds its
            filters and observers from it here; a configuration is not changed on a built controller (its
            settings are read-only attributes of the same names).
        sensors: the run's sensor suite, for a configuration whose T̂ update reads the raw feedback samples
            (``sample_instant_feedback``; duck-typed, :class:`~.feedback_samples.SampleInstantAdaptation`).

    The dead zone scales θ̂̇, T̂̇ by max(0, 1 − ε/‖e‖), e = ṽ (velocity mode) or J⁻¹(η)s (position mode), so
    errors a bounded disturbance can sustain (‖e‖ ≤ ε) do not make the estimates drift; the excitation gate
    adapts only while max_i max(|ẋ_d,i| / ρ_i, |ẍ_d,i| / a_i) > κ with ρ, a the reference model's rate and
    second-derivative bounds. The ``"predicted"`` rate-saturation test locks a too small T̂: it then flags
    nearly every sample, freezing the adaptation that would raise T̂ (docs/notes/estimates-under-noise.md).

    After each step, ``saturated`` (p,), ``magnitude_saturated`` (p,: the command clipped to a magnitude limit;
    the rest of ``saturated`` is the rate limit) and ``adaptation_frozen`` tell what the protections did
    (:mod:`.learning_status` reads them).
    ``step(..., v_dot=None, ...)`` (no acceleration sensor) uses ``acceleration.estimate`` instead
    (:class:`~.estimation.ModelAcceleration` by default).
    """

    def __init__(self, law: CascadedLaw, reference: ReferenceModel, theta0, T0, *, limits=None, bounds=None,
                 config: EstimatorConfig = PAPER, sensors=None):
        veh = law.vehicle
        if reference.n != veh.n:
            raise validation.ShapeError(f"reference has {reference.n} channels, vehicle {veh.n} DOF")
        if law.h is not None and abs(law.h - reference.h) > 1e-12:
            raise validation.ShapeError("law and reference model must share one sample time")
        if not isinstance(config, EstimatorConfig):
            raise GainError(f"config must be an EstimatorConfig, got {config!r}")
        config.check_vehicle(veh.n, veh.p)
        self.law = law
        self.reference = reference
        self.h = reference.h
        self.theta_hat = validation.vector(theta0, veh.regressor.q, "initial theta_hat")
        self.T_hat = validation.positive_vector(T0, veh.p, "initial T_hat")
        self.limits = ActuatorLimits.make(veh.p) if limits is None else limits
        self.bounds = ParameterBounds.make(veh.regressor.q, veh.p) if bounds is None else bounds
        if not self.bounds.contains(self.theta_hat, self.T_hat):
            raise GainError("initial estimates lie outside the projection bounds")
        self._config = config
        self._ref_bounds = reference.bounds()
        self.adaptation_scale = 1.0
        self.excited = True
        self.saturated = np.zeros(veh.p, bool)
        self.magnitude_saturated = np.zeros(veh.p, bool)
        self.adaptation_frozen = False
        self._started = False
        self._u_d_dot_prev = None
        self._ref_prev = None
        self.last_reference = None
        self.acceleration = ModelAcceleration(veh)   # used when step() gets v_dot=None
        c = config
        # what the configuration builds (docs/notes/estimates-under-noise.md): the product filter (τ 0: off), the
        # actuator observer (replaces the raw u feedback), the position observer (the raw η fix), the rate observer
        # (the measured v), a T̂ update of its own (raw feedback at its own instants, .feedback_samples) and the
        # actuator identifier (T̂ from the actuator channel alone, .actuator_identifier)
        self._adaptation_filter = c.product_filter(self.h)
        self._actuator_observer = None if c.actuator_observer_gain is None else \
            ActuatorObserver(c.actuator_observer_gain)
        self._position_observer = None
        if c.position_observer is not None:
            po = c.position_observer
            angular = np.asarray(veh.kinematics.angular, bool)
            if po.heading is None:
                self._position_observer = PositionObserver(veh.kinematics, po.gains(self.h))
            else:
                self._position_observer = PositionObserver(veh.kinematics, po.gains(self.h), po.heading.model(self.h),
                                                           None if angular.all() else angular)
        self._rate_observer = None if c.rate_observer_gain is None else RateObserver(c.rate_observer_gain)
        self._time_constant_update = None
        if c.sample_instant_feedback is not None:
            if sensors is None:
                raise GainError("sample_instant_feedback reads the raw feedback samples: give the run's sensors")
            sf = c.sample_instant_feedback
            offsets = getattr(law, "offsets", None)
            lock = (lambda t: offsets(t)[1]) if sf.lock_in and offsets is not None else None
            self._time_constant_update = SampleInstantAdaptation(sensors, self.h, veh.n, veh.p, sf.filter_s,
                                                                 regressor=lock)
        self._time_constant_identifier = None if c.identifier is None else c.identifier.identifier(self.h)
        self._u_prev = None
        self.adaptation_time = 0.0       # t_a of the gain decay
        self.saturation_error = (np.zeros(veh.n), np.zeros(veh.p))   # (z_s, z_u) of the saturation error model
        self.identifier_state = None     # the actuator identifier's state, None until the first sample
        self._identifier_restart = False
        self._identifier_variance = None   # P restored by restore_learning, used when the identifier starts
        # the change detector (.change_detector): acts on the gain decay's t_a, so only with one
        self._change_detector = c.change_detector if c.gain_decay is not None else None
        self._change_means = None if self._change_detector is None else \
            self._change_detector.start(self.theta_hat.shape)
        self.change_detected = False       # the last sample restarted the gain decay
        self.changes_detected = 0

    @property
    def config(self) -> EstimatorConfig:
        """The estimator's configuration (fixed at construction)."""
        return self._config

    adaptation_filter = property(lambda self: self._adaptation_filter, doc="the adaptation-product filter")
    actuator_observer = property(lambda self: self._actuator_observer, doc="the actuator observer, or None")
    position_observer = property(lambda self: self._position_observer, doc="the position observer, or None")
    rate_observer = property(lambda self: self._rate_observer, doc="the rate observer, or None")
    time_constant_update = property(lambda self: self._time_constant_update,
                                    doc="the T̂ update of its own (raw feedback samples), or None")
    time_constant_identifier = property(lambda self: self._time_constant_identifier,
                                        doc="the actuator identifier (T̂ from the actuator channel), or None")

    def learning_state(self) -> dict:
        """How far the estimator has got, beyond θ̂ and T̂ (for a saved state, :mod:`..logs.estimates_store`): the gain
        decay's adaptation time t_a and, once the actuator identifier runs, its variance P of ln T̂ per actuator.
        """
        out = {"adaptation_time_s": float(self.adaptation_time)}
        if self.identifier_state is not None:
            out["log_T_variance"] = [float(x) for x in self.identifier_state.P]
        return out

    def restore_learning(self, learning: dict) -> None:
        """Resume from :meth:`learning_state` (before the first step): t_a, and P for the identifier's start.

        Every value is checked before any is applied (a refused state changes nothing), against what this
        controller could have reached: t_a in [0, :data:`MAX_ADAPTATION_TIME_S`]; P one value per actuator, at
        most the identifier's prior (P never grows past it) and at least the smallest variance the identifier
        reaches in t_a of adapting (:meth:`~.actuator_identifier.ActuatorIdentifier.variance_floor`; the
        identifier learns only in the samples that count towards t_a). Raises :class:`~.errors.GainError` with
        the reason.
        """
        t = self.adaptation_time
        if "adaptation_time_s" in learning:
            t = _number(learning["adaptation_time_s"], "adaptation_time_s")
            if not (np.isfinite(t) and 0.0 <= t <= MAX_ADAPTATION_TIME_S):
                raise GainError(f"adaptation_time_s must be finite, ≥ 0 and ≤ {MAX_ADAPTATION_TIME_S:.4g} s "
                                f"(ten years), got {t!r}")
        P = None
        if "log_T_variance" in learning:
            p = self.law.vehicle.p
            raw = learning["log_T_variance"]
            if not isinstance(raw, (list, tuple, np.ndarray)) or len(raw) != p:
                raise GainError(f"log_T_variance must be a list of {p} values (one per actuator), got "
                                f"{repr(raw)[:80]}")
            P = np.array([_number(x, "log_T_variance") for x in raw], float)
            if not np.all(np.isfinite(P) & (P > 0.0)):
                raise GainError(f"log_T_variance must be {p} finite values > 0, got {P.tolist()}")
            ident = self.time_constant_identifier
            if ident is not None:
                lo = ident.variance_floor(t / self.h + 2.0, self.limits.upper - self.limits.lower)
                if np.any(P > ident.prior_variance) or np.any(P < lo):
                    raise GainError(f"log_T_variance {P.tolist()} out of range: at most the identifier's prior "
                                    f"{ident.prior_variance:g}, at least what {t:.4g} s of adapting can reach "
                                    f"({', '.join(f'{x:.3g}' for x in lo)})")
        self.adaptation_time = t
        if P is not None:
            self._identifier_variance = P

    def _restart_learning(self):
        """The vehicle changed (.change_detector): Γ(t), α(t) of (21)/(35), (22)/(36) whole again (t_a = 0 of the gain
        decay), the actuator identifier's variance of ln T̂ at its prior, the detector's means at 0.
        """
        self.adaptation_time = 0.0
        self._change_means = self._change_detector.start(self.theta_hat.shape)
        self.changes_detected += 1
        if self.identifier_state is not None:
            prior = np.full_like(self.identifier_state.P, self.time_constant_identifier.prior_variance)
            self.identifier_state = replace(self.identifier_state, P=prior)

    def _theta_bounds(self):
        """The θ̂ box for :meth:`~.laws.CascadedLaw.evaluate` (``projected_feedforward`` on and a finite
        side), else None.
        """
        b = self.bounds
        if self.projected_feedforward and (np.isfinite(b.theta_lower).any() or np.isfinite(b.theta_upper).any()):
            return b.theta_lower, b.theta_upper
        return None

    def reset_reference(self, x0):
        """Start the desired trajectory at rest at ``x0`` (the current v or η); the saturation error model's
        z restarts at 0 with it (the errors it explained belong to the old trajectory), and on a resume the
        actuator identifier's model restarts at the next measurement (its variance is kept).
        """
        self.reference.reset(x0)
        self.saturation_error = (np.zeros_like(self.saturation_error[0]), np.zeros_like(self.saturation_error[1]))
        self._identifier_restart = self._started   # a resume: the actuator model restarts at the next measurement
        self._started = True
        self._u_d_dot_prev = None
        self._ref_prev = None

    def step(self, eta, v, v_dot, u, setpoint) -> LawOutput:
        """One sample: returns the law's output; u_c is to be held until the next call.

        Raises a :class:`~.errors.CoreError` (and changes no state) for non-finite or wrongly shaped
        input, or when finite but extreme input would make the command or the estimates non-finite: a
        returned u_c is always finite and within the actuator limits.
        """
        with np.errstate(all="ignore"):   # overflow is detected explicitly below
            return self._step(eta, v, v_dot, u, setpoint)

    def _step(self, eta, v, v_dot, u, setpoint) -> LawOutput:
        law = self.law
        n, p = law.vehicle.n, law.vehicle.p
        eta = validation.vector(eta, n, "eta")
        v = validation.vector(v, n, "v")
        u = validation.vector(u, p, "u")
        u_measured = u
        identify = self.time_constant_identifier is not None and law.adaptive and law.actuator_model
        if identify:   # this sample's innovation of the actuator model (committed with the step)
            ident = self.time_constant_identifier
            if self.identifier_state is None:
                log_step, ident_state = np.zeros(p), ident.start(u_measured, self._identifier_variance)
            else:     # a sample after the gate was closed restarts the model (not excited: no information)
                log_step, ident_state = ident.update(self.identifier_state, u_measured, self.T_hat,
                                                     np.full(p, self._identifier_restart or not self.excited))
        if self.actuator_observer is not None:   # model-predicted actuator state, corrected (.estimation)
            u = self.actuator_observer.correct(u)
        if self.position_observer is not None:   # position fix blended with the integrated velocity
            eta = self.position_observer.update(eta, v, self.h)
            v = self.position_observer.rate(v)  # v − b̂: the rate bias removed (with its bias state)
        if self.rate_observer is not None:     # the model's rate, corrected toward the sensor
                                               # (docs/notes/estimates-under-noise.md, "Fast rudders behind a 5 deg/s
                                               # rate limit")
            v = self.rate_observer.update(v, self.theta_hat, eta, u, self.acceleration, self.h)
        if v_dot is None:    # no acceleration sensor: the controller's own estimate (.estimation)
            v_dot = self.acceleration.estimate(self.theta_hat, eta, v, u)
        elif _partly_measured(v_dot, n):   # NaN = no sensor (marine_sim.sensors); anything else: validation's
            v_dot = fill_unmeasured(v_dot, self.acceleration.estimate(self.theta_hat, eta, v, u))
        v_dot = validation.vector(v_dot, n, "v_dot")
        setpoint = validation.vector(setpoint, n, "setpoint")
        if not self._started:
            self.reset_reference(v if law.mode == "velocity" else eta)
        ref = self.reference.outputs()
        ref_state = self.reference.z.copy()
        self.last_reference = ref
        ref_next = self.reference.peek(setpoint) if law.hold_correction else None   # exact, for the hold
        if self.gain_decay is not None:
            # Γ(t) = γ(t_a)Γ, α(t) = γ(t_a)α in the law (.protection.GainDecay, docs/notes/campaign-targets.md, "The
            # estimator's variance")
            law.adaptation_gain = float(self.gain_decay.factor(self.adaptation_time))
        out = law.evaluate(self.theta_hat, self.T_hat, eta, v, v_dot, u, ref, u_d_dot_prev=self._u_d_dot_prev,
                           checked=True, theta_bounds=self._theta_bounds(), ref_next=ref_next,
                           ref_prev=self._ref_prev)
        T_regressor = out.u_d_dot                                   # T̂̇ = −α ũ r, (22)/(36)
        if self.adaptation_regressor == "desired":                  # decorrelated from measurement noise
            u_tilde_T = None
            if self.time_constant_feedback == "raw" and self.actuator_observer is not None:
                # ũ of T̂'s update from the measured u: the observer's estimate is half T̂'s own model, which
                # would hide half of T̂'s error from (22)/(36) (docs/notes/campaign-targets.md, "Fast rudders")
                u_tilde_T = out.u_tilde + (u_measured - u)
            adapt_on = out
            if self.config.saturation_error_model and law.adaptive:
                # the errors less the part the actuator limits made (.protection.saturation_error_step)
                z_s, z_u = self.saturation_error
                adapt_on = replace(out, error=out.error - z_s, u_tilde=out.u_tilde - z_u)
                if u_tilde_T is not None:
                    u_tilde_T = u_tilde_T - z_u
            theta_dot, T_dot, T_regressor = desired_compensation_rates(law, self.theta_hat, self.T_hat, eta, u,
                                                                       ref, adapt_on, self.adaptation_filter,
                                                                       u_tilde=u_tilde_T)
            if self.theta_filter_cap is not None and law.adaptive and self.adaptation_filter.beta_theta < 1.0:
                # the [θ̂, product-filter] loop kept at ζ ≥ 1/√2 (.protection, docs/notes/campaign-targets.md, "Runs on a
                # bound")
                K_body = law.gains.K
                if law.mode == "position":
                    J = law.vehicle.kinematics.J(eta)
                    K_body = J.T @ K_body @ J
                theta_dot = theta_filter_loop_scale(self.adaptation_filter.state["phi"], law.gains.Gamma, K_body,
                                                    law.adaptation_gain, self.adaptation_filter.beta_theta, self.h,
                                                    self.theta_filter_cap) * theta_dot
            out = replace(out, theta_dot=theta_dot, T_dot=T_dot)
        alpha = law.gains.alpha if law.adaptation_gain == 1.0 else law.adaptation_gain * law.gains.alpha
        if identify:
            # T̂ from the actuator channel (.actuator_identifier), in place of (22)/(36): ln T̂ moves by the step
            out = replace(out, T_dot=log_step_to_rate(self.T_hat, log_step, self.h))
        elif self.time_constant_update is not None and law.adaptive and law.actuator_model:
            # a vehicle's own T̂ update (e.g. on the raw feedback samples, .feedback_samples); replaces the
            # weight and the filter cap below, which act on the law's own T̂̇
            T_dot, T_regressor = self.time_constant_update.rates(u, out, T_regressor, alpha)
            out = replace(out, T_dot=T_dot)
        else:
            if self.time_constant_rate_power and law.adaptive and law.actuator_model:
                # T̂̇ = −α g(T̂) ũ r, g = T̂^power (.protection; same Lyapunov cancellation, docs/notes/campaign-targets.md,
                # "`typical` and `harsh`")
                weight = time_constant_gain_weight(self.T_hat, self.time_constant_rate_power)
                out = replace(out, T_dot=weight * out.T_dot)
                alpha = alpha * weight
            if self.time_constant_filter_cap is not None and law.adaptive and law.actuator_model \
                    and self.adaptation_filter.beta < 1.0:
                # the [T̂, product-filter] loop kept slower than its filter (.protection, docs/notes/campaign-targets.md,
                # "`typical` and `harsh`")
                f_scale = filtered_loop_rate_scale(T_regressor, alpha, np.diag(law.gains.K_u),
                                                   self.adaptation_filter.beta, self.h, self.time_constant_filter_cap)
                out = replace(out, T_dot=f_scale * out.T_dot)
                alpha = alpha * f_scale
        if self.time_constant_margin is not None and law.adaptive and law.actuator_model and not identify:
            # keep the sampled [ũ, T̃] loop inside its stability margin (.protection,
            # docs/notes/estimates-under-noise.md, "The `ideal` campaign's failing runs")
            T_scale = time_constant_rate_scale(T_regressor, self.T_hat, alpha, np.diag(law.gains.K_u),
                                               self.h, self.time_constant_margin)
            if np.any(T_scale != 1.0):
                out = replace(out, T_dot=T_scale * out.T_dot)
        moved = None
        if self.rate_saturation == "observed":     # rate saturation seen in the actuator's motion, not via T̂
            moved = (np.zeros(p) if self._u_prev is None else np.abs(u - self._u_prev)) \
                >= RATE_SATURATION_FRACTION * self.limits.rate * self.h
        scale = 1.0
        if self.excitation_threshold > 0.0:                         # adapt only on an exciting reference
            self.excited = excitation_level(ref, *self._ref_bounds) > self.excitation_threshold
            if not self.excited:
                scale = 0.0
        if self.dead_zone > 0.0:                                    # dead zone on the adaptation error
            e = out.error if law.mode == "velocity" else law.vehicle.kinematics.J_inv(eta) @ out.error
            self.adaptation_scale = dead_zone_scale(e, self.dead_zone)
            scale *= self.adaptation_scale
        u_c_law = out.u_c
        # limits, anti-windup, projected Euler steps of (21)/(35) and (22)/(36): a new, protected output
        prot = protect(out, u, self.theta_hat, self.T_hat, self.h, self.limits, self.bounds,
                       freeze_on_saturation=self.freeze_on_saturation, scale=scale, rate_moved=moved,
                       freeze_T=self.freeze_T_on_saturation)
        out, theta_next, T_next = prot.output, prot.theta_next, prot.T_next
        if not (np.all(np.isfinite(out.u_c)) and np.all(np.isfinite(theta_next)) and np.all(np.isfinite(T_next))):
            # finite inputs so large that the law overflowed: refuse the sample, keep the state
            self.reference.z[:] = ref_state
            raise NonFiniteError("the law produced a non-finite command or estimate from these inputs; "
                                 "sample refused, state kept")
        self.saturated, self.adaptation_frozen = prot.saturated, prot.frozen
        self.magnitude_saturated = out.u_c != u_c_law   # clipped to a magnitude limit (saturated & ~this: the rate)
        if self.config.saturation_error_model:
            # z's response to Δ = u_c,sent − u_c (.protection.saturation_error_step), M̂ = ∂(Φθ̂)/∂a
            M_hat = law.vehicle.regressor.inertia(self.theta_hat, v, eta)[0, 0]
            self.saturation_error = saturation_error_step(
                self.saturation_error[0], self.saturation_error[1], out.u_c - u_c_law, M_hat,
                law.gains.K[0, 0], law.gains.K_u[0, 0], self.T_hat[0], self.h)
        if identify:   # the model one hold interval on under the command sent
            self.identifier_state = ident.predict(ident_state, out.u_c, self.T_hat, self.limits.rate, self.h)
            self._identifier_restart = False
        self._u_d_dot_prev = out.u_d_dot
        self._ref_prev = ref
        self._u_prev = u
        if self.actuator_observer is not None:
            self.actuator_observer.predict(out.u_c, self.T_hat, self.h)
        fired = False
        if self._change_detector is not None and law.adaptive and law.actuator_model:
            # the estimates pushed as after a change of the vehicle (.change_detector); not for the law that
            # neglects the actuator (Remarks 2-3), whose estimates are pushed for good by what it neglects
            self._change_means, fired = self._change_detector.step(
                self._change_means, self.theta_hat, theta_next, self.h, law.adaptation_gain,
                bool(self._change_detector.armed(law.adaptation_gain)))
        self.theta_hat, self.T_hat = theta_next, T_next
        if self.excited:
            self.adaptation_time += self.h        # t_a of the gain decay: time the gate let adaptation through
        self.change_detected = bool(fired)
        if fired:
            self._restart_learning()
        self.reference.advance(setpoint)
        return out


#: The configuration's settings a controller exposes as read-only attributes of the same names.
CONFIG_SETTINGS = ("adaptation_regressor", "freeze_on_saturation", "freeze_T_on_saturation", "dead_zone",
                   "excitation_threshold", "projected_feedforward", "rate_saturation", "time_constant_margin",
                   "time_constant_rate_power", "time_constant_filter_cap", "theta_filter_cap", "gain_decay",
                   "time_constant_feedback", "saturation_error_model")


def _setting(name):
    return property(lambda self: getattr(self._config, name),
                    doc=f"the configuration's ``{name}`` (read-only: :class:`~.estimator_config.EstimatorConfig`)")


for _name in CONFIG_SETTINGS:
    setattr(SampledController, _name, _setting(_name))
del _name

def _partly_measured(v_dot, n: int) -> bool:
    """True for a v̇ of n numbers with NaN where no sensor measures (a wrong size, a non-number or ±inf
    is left to :mod:`.validation`, which refuses it with its reason).
    """
    try:
        arr = np.asarray(v_dot, float)
    except (TypeError, ValueError):
        return False
    return arr.shape == (n,) and bool(np.isnan(arr).any())
