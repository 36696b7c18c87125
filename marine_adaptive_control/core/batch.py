"""The batch core: N sampled closed loops of one scalar vehicle kind, stepped together in numpy.

Leading dimension N everywhere: run i has its own true plant, initial estimates θ̂₀, T̂₀, gains,
protections and reference-model parameters. One :meth:`BatchController.step` does for all N runs what
:meth:`~.controller.SampledController.step` does for one, and :func:`simulate_batch` is
:func:`~.runner.simulate` for N runs, so **run i of a batch produces the same floating-point numbers as
run i alone** (``test/test_batch.py`` checks it bit for bit against ``examples.run``). To that end every
line below performs the single-run law's operations in the same order; where the single-run law multiplies
by an exact 1 or adds an exact 0 (J = I, B = 1 for the scalar examples), the batch skips it, which changes
at most the sign of a zero. Two-term dot products Φθ̂ go through ``np.vecdot``, the same BLAS dot the
single-run ``Φ @ θ̂`` uses (it may fuse multiply-adds, so ``a*c + b*d`` would differ in the last bit).

Scope: the scalar examples (n = p = 1, q = 2): ROV surge (40) and the Nomoto ship (44), both modes
(Theorem 1 / Remark 2 in velocity mode, Theorem 2 / Remark 3 in position mode), with the zero-order-hold
correction, actuator limits, projection, anti-windup, dead zone and excitation gate of the single-run
controller. Shapes: (N,) per run, (N, 2) for θ̂.

Numpy only.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from . import batch_estimation as best
from .actuator_identifier import log_step_to_rate
from .controller import RATE_SATURATION_FRACTION, SampledController
from .estimation import ActuatorObserver, ModelAcceleration, PositionObserver, ProductFilter, RateObserver
from .estimator_config import PAPER, EstimatorConfig
from .kinematics import wrap_angle
from .laws import arc_lead, held_command
from .protection import (
    ActuatorLimits,
    filter_rate,
    filtered_loop_rate_scale,
    projected_step,
    saturation_error_step,
    time_constant_gain_weight,
    time_constant_rate_scale,
)
from .reference import ReferenceModel
from .runner import read_horizon

#: The scalar damping laws the batch core implements (a regressor's ``batch_damping``, :mod:`.regressors`):
#: ``quadratic`` d₀|v|v with Φ = [a, |v| b] (40), ``linear`` d v with Φ = [a, b] (44).
BATCH_DAMPING = ("quadratic", "linear")


def _refuse_damping(damping, what):
    if damping not in BATCH_DAMPING:
        raise ValueError(f"the batch core implements the scalar paper damping laws ({', '.join(BATCH_DAMPING)}), "
                         f"not {what}")


def batch_held_command(u, u_d_dot, u_tilde, coupling, T_hat, h, k_u, u_d_dot_prev, lead=None,
                       correction=None):
    """The zero-order-hold correction for N runs: the single-run :func:`~.laws.held_command`.

    With one actuator per run K_u is the scalar k_u of each run, so the exact-ZOH target of
    :func:`~.laws.held_command` is elementwise and is applied to the (N,) arrays as it is (``K_u_diag`` =
    k_u). Kept as its own function so that a change of the single-run discretisation that adds state or
    per-sample branching is mirrored here in one place; ``test/test_batch.py`` fails if the two ever differ.
    """
    return held_command(u, u_d_dot, u_tilde, coupling, T_hat, h, K_u_diag=k_u, u_d_dot_prev=u_d_dot_prev,
                        lead=lead, correction=correction)


def _regressor(damping, a, b, v, a_dot, b_dot, v_dot):
    """(Φ, Φ̇), each (N, 2), of (40) Φ = [a, |v| b] (``damping`` ``"quadratic"``) or (44) Φ = [a, b]
    (``"linear"``) (see :mod:`.regressors`).
    """
    if damping == "quadratic":
        av = np.abs(v)
        Phi = np.stack((a, av * b), axis=-1)
        Phi_dot = np.stack((a_dot, np.sign(v) * v_dot * b + av * b_dot), axis=-1)  # d/dt |v| b
    else:
        Phi = np.stack((a, b), axis=-1)
        Phi_dot = np.stack((a_dot, b_dot), axis=-1)
    return Phi, Phi_dot


#: The settings each run of a batch may have of its own (columns (N,) of the batch); the rest of the configuration
#: is shared.
PER_RUN_SETTINGS = {"freeze_on_saturation": True, "dead_zone": 0.0, "excitation_threshold": 0.0}


def _shared_config(c):
    """The configuration a single-run controller shares with the other runs of its batch (its per-run settings
    set to their defaults); refuses a controller whose built parts the batch does not mirror or that has run.
    """
    for obj, cls in ((c.adaptation_filter, ProductFilter), (c.acceleration, ModelAcceleration),
                     (c.actuator_observer, ActuatorObserver), (c.position_observer, PositionObserver),
                     (c.rate_observer, RateObserver)):
        if obj is not None and type(obj) is not cls:
            raise ValueError(f"the batch core mirrors {cls.__name__}, not {type(obj).__name__}")
    if c.adaptation_filter.state:
        raise ValueError("the controller's adaptation filter has already run")
    if c.rate_observer is not None and c.rate_observer.v_hat is not None:
        raise ValueError("the batch core mirrors a fresh RateObserver only")
    return replace(c.config, **PER_RUN_SETTINGS)


def _column(x, N):
    """A fresh (N,) float array of x (a number or N numbers)."""
    return np.broadcast_to(np.asarray(x, float), (N,)).copy()


class BatchController:
    """N sampled adaptive controllers of one scalar vehicle kind (see the module docstring).

    ``damping`` is the kind's damping law, one of :data:`BATCH_DAMPING` (its regressor's ``batch_damping``).

    Build it with :meth:`from_controllers` from N single-run :class:`~.controller.SampledController`
    objects, which validates each run's settings exactly as the single-run path does.

    After each :meth:`step`, ``saturated`` (N,) marks runs whose command was clipped or rate-limited
    (:meth:`~.protection.ActuatorLimits.apply`) and ``failed`` (N,) marks runs whose law produced a non-finite
    command or estimate in that sample (the single-run controller raises ``NonFiniteError`` there); their state
    is kept, and the caller ends those runs.
    """

    def __init__(self, damping, mode, *, adaptive, actuator_model, hold_time, reference: ReferenceModel,
                 k, k_u, gamma, alpha, lam, theta0, T0, limits: ActuatorLimits, theta_bounds, T_bounds,
                 freeze_on_saturation, dead_zone, excitation_threshold, angular, config: EstimatorConfig = PAPER,
                 adaptation_time=0.0, saturation_error=(0.0, 0.0)):
        _refuse_damping(damping, repr(damping))
        if mode not in ("velocity", "position"):
            raise ValueError(f"mode must be velocity or position, got {mode!r}")
        self.damping, self.mode = damping, mode
        self.adaptive, self.actuator_model = bool(adaptive), bool(actuator_model)
        self.hold_time = hold_time
        self.reference = reference
        self.h = reference.h
        self.N = N = reference.n
        self.k, self.k_u, self.alpha, self.lam = (np.asarray(x, float).reshape(N) for x in (k, k_u, alpha, lam))
        self.neg_gamma = -np.asarray(gamma, float).reshape(N, 2)      # diagonal of −Γ
        self.theta_hat = np.array(theta0, float).reshape(N, 2)
        self.T_hat = np.array(T0, float).reshape(N)
        self.limits = limits
        self.theta_lower, self.theta_upper = (np.asarray(b, float).reshape(N, 2) for b in theta_bounds)
        self.T_lower, self.T_upper = (np.asarray(b, float).reshape(N) for b in T_bounds)
        self.freeze = np.asarray(freeze_on_saturation, bool).reshape(N)
        if not isinstance(config, EstimatorConfig):
            raise ValueError(f"config must be an EstimatorConfig, got {config!r}")
        if config.sample_instant_feedback is not None or config.projected_feedforward:
            raise ValueError("the batch core does not mirror sample_instant_feedback or projected_feedforward")
        self.config = config           # the estimator every run shares (its per-run columns: freeze, dead zone, gate)
        self.rate_saturation = config.rate_saturation
        self._u_prev = None
        self.dead_zone = np.asarray(dead_zone, float).reshape(N)
        self.excitation_threshold = np.asarray(excitation_threshold, float).reshape(N)
        self.angular = bool(angular)
        self._gated = bool(np.any(self.excitation_threshold > 0.0))
        self._dead_zone_on = bool(np.any(self.dead_zone > 0.0))
        self._ref_bounds = reference.bounds()
        self._zeros = np.zeros(N)
        self._zeros2 = np.zeros((N, 2))
        self._zeros_bool = np.zeros(N, bool)
        self._started = False
        self._u_d_dot_prev = None
        self._ref_prev = None
        self.failed = np.zeros(N, bool)
        self.saturated = np.zeros(N, bool)
        self.last_reference = None
        # what the configuration switches on, built as SampledController builds it (single-run forms in .estimation)
        c, h = config, self.h
        self.adaptation_regressor = c.adaptation_regressor
        filt = c.product_filter(h)
        self.adaptation_filter = best.ProductFilter(filt.beta, filt.beta_theta)
        self.freeze_T = c.freeze_T_on_saturation
        self.actuator_observer = None if c.actuator_observer_gain is None else best.ActuatorObserver(
            c.actuator_observer_gain)
        po = c.position_observer
        self.position_observer = None if po is None else best.PositionObserver(
            po.gains(h), self.angular, None if po.heading is None else po.heading.model(h))
        self.time_constant_margin = c.time_constant_margin         # None: the plain Euler step
        self.time_constant_rate_power = c.time_constant_rate_power   # 0: the paper's α
        self.time_constant_filter_cap = c.time_constant_filter_cap   # None: off
        self.theta_filter_cap = c.theta_filter_cap                   # None: off
        self.gain_decay = c.gain_decay                               # None: off
        self.adaptation_time = _column(adaptation_time, N)         # t_a of the gain decay, per run
        self.adaptation_gain = None                               # γ (N,) of this sample, None: 1 (the paper)
        self.rate_observer = None if c.rate_observer_gain is None else best.RateObserver(c.rate_observer_gain)
        self.time_constant_feedback = c.time_constant_feedback    # "raw": T̂'s ũ measured
        self.saturation_error_model = c.saturation_error_model    # z_s, z_u per run
        self.saturation_error = (_column(saturation_error[0], N), _column(saturation_error[1], N))
        self.time_constant_identifier = None if c.identifier is None else c.identifier.identifier(h)
        self.identifier_state = None
        self._excited = np.ones(N, bool)                          # the last sample's gate (SampledController.excited)
        self.change_detector = c.change_detector if c.gain_decay is not None else None   # as SampledController
        self._change_means = None if self.change_detector is None else \
            self.change_detector.start(self.theta_hat.shape)
        self.changes_detected = np.zeros(N, dtype=np.int64)

    @classmethod
    def from_controllers(cls, controllers, theta0=None, T0=None):
        """Stack N single-run controllers (same vehicle kind, mode, law variant and sample time).

        ``theta0`` (N, 2) and ``T0`` (N,) replace the controllers' initial estimates (runs that share
        one controller object but start from their own estimates); the caller checks them against the
        projection box.
        """
        ctrls = list(controllers)
        if not ctrls:
            raise ValueError("a batch needs at least one controller")
        c0 = ctrls[0]
        law0 = c0.law
        kind = law0.vehicle.name
        damping = law0.vehicle.regressor.batch_damping
        _refuse_damping(damping, f"vehicle {kind!r} (its regressor's batch_damping is {damping!r})")
        key = (kind, law0.mode, law0.adaptive, law0.actuator_model, law0.hold_correction, law0.h, c0.h)
        for c in ctrls:
            if not isinstance(c, SampledController):
                raise TypeError("from_controllers takes SampledController objects")
            if (c.law.vehicle.name, c.law.mode, c.law.adaptive, c.law.actuator_model, c.law.hold_correction, c.law.h,
                c.h) != key \
                    or c.rate_saturation != c0.rate_saturation:
                raise ValueError("every run of a batch needs the same vehicle, mode, law variant and sample time")
            if np.count_nonzero(c.law.gains.Gamma - np.diag(np.diag(c.law.gains.Gamma))):
                raise ValueError("the batch core takes a diagonal Γ")
            if _shared_config(c) != _shared_config(c0):
                raise ValueError("every run of a batch needs the same estimator configuration (observers, filter, "
                                 "adaptation regressor, caps, gain decay, identifier, …; "
                                 f"only {sorted(PER_RUN_SETTINGS)} may differ)")
        if any(c.identifier_state is not None or c._identifier_variance is not None for c in ctrls):
            raise ValueError("every run of a batch needs its actuator identifier not yet started or restored "
                             "(restore_learning's P is not mirrored)")

        def col(f):
            return np.array([f(c) for c in ctrls], float)

        refs = [c.reference for c in ctrls]
        reference = ReferenceModel(len(ctrls), [r.omega[0] for r in refs], [r.zeta[0] for r in refs],
                                   [r.rate_limit[0] for r in refs], [r.lower[0] for r in refs],
                                   [r.upper[0] for r in refs], c0.h, angular=[bool(r.angular[0]) for r in refs])
        limits = ActuatorLimits(col(lambda c: c.limits.lower[0]), col(lambda c: c.limits.upper[0]),
                                col(lambda c: c.limits.rate[0]))
        batch = cls(damping, law0.mode, adaptive=law0.adaptive, actuator_model=law0.actuator_model,
                   hold_time=law0.h if law0.hold_correction else None,
                   reference=reference, k=col(lambda c: c.law.gains.K[0, 0]), k_u=col(lambda c: c.law.gains.K_u[0, 0]),
                   gamma=np.array([np.diag(c.law.gains.Gamma) for c in ctrls]),
                   alpha=col(lambda c: c.law.gains.alpha[0]), lam=col(lambda c: c.law.gains.lam),
                   theta0=np.array([c.theta_hat for c in ctrls]) if theta0 is None else theta0,
                   T0=col(lambda c: c.T_hat[0]) if T0 is None else T0, limits=limits,
                   theta_bounds=(np.array([c.bounds.theta_lower for c in ctrls]),
                                 np.array([c.bounds.theta_upper for c in ctrls])),
                   T_bounds=(col(lambda c: c.bounds.T_lower[0]), col(lambda c: c.bounds.T_upper[0])),
                   freeze_on_saturation=[c.freeze_on_saturation for c in ctrls],
                   dead_zone=col(lambda c: c.dead_zone), excitation_threshold=col(lambda c: c.excitation_threshold),
                   angular=bool(law0.vehicle.kinematics.angular[0]), config=_shared_config(c0),
                   adaptation_time=col(lambda c: c.adaptation_time),
                   saturation_error=(np.array([c.saturation_error[0][0] for c in ctrls]),
                                     np.array([c.saturation_error[1][0] for c in ctrls])))
        return batch

    # -- the law (laws.CascadedLaw.evaluate, elementwise) ---------------------------------------
    def _tau(self, eta, v, v_dot, ref):
        """(Φ, τ, τ̇, coupling, error, η̃, θ̂̇ (N, 2)) of (19)/(21) or (33)/(35) for every run."""
        th = self.theta_hat
        if self.mode == "velocity":
            v_d, v_d_dot, v_d_ddot = ref[0], ref[1], ref[2]
            v_t = v - v_d                                            # ṽ = v − v_d
            v_t_dot = v_dot - v_d_dot
            Phi, Phi_dot = _regressor(self.damping, v_d_dot, v_d, v, v_d_ddot, v_d_dot, v_dot)   # Φ(v̇_d, v_d, v)  (7)
            theta_dot = self.neg_gamma * (Phi * v_t[:, None]) if self.adaptive else self._zeros2   # (21)
            if self.adaptation_gain is not None and self.adaptive:
                theta_dot = self.adaptation_gain[:, None] * theta_dot   # Γ(t) = γΓ (21), as laws.CascadedLaw
            tau = np.vecdot(Phi, th) - self.k * v_t                  # Φθ̂ − K_v ṽ  (19)
            tau_dot = np.vecdot(Phi_dot, th) + np.vecdot(Phi, theta_dot) - self.k * v_t_dot
            return Phi, tau, tau_dot, v_t, v_t, self._zeros, theta_dot   # Bᵀṽ with B = 1  (20)
        eta_d, eta_d_dot, eta_d_ddot, eta_d_dddot = ref[0], ref[1], ref[2], ref[3]
        eta_dot, eta_ddot = v, v_dot                                 # (2) with J = I, J̇ = 0
        e = eta - eta_d                                              # η̃ = η − η_d
        if self.angular:
            e = wrap_angle(e)
        e_dot = eta_dot - eta_d_dot
        e_ddot = eta_ddot - eta_d_ddot
        eta_r_dot = eta_d_dot - self.lam * e                         # η̇_r = η̇_d − λη̃  (29)
        eta_r_ddot = eta_d_ddot - self.lam * e_dot
        eta_r_dddot = eta_d_dddot - self.lam * e_ddot
        s = eta_dot - eta_r_dot                                      # s = η̇ − η̇_r  (28)–(29)
        s_dot = eta_ddot - eta_r_ddot
        # v_r = J⁻¹η̇_r (31), v̇_r (32) and v̈_r with J = I
        Phi, Phi_dot = _regressor(self.damping, eta_r_ddot, eta_r_dot, v, eta_r_dddot, eta_r_ddot, v_dot)  # (30)
        theta_dot = self.neg_gamma * (Phi * s[:, None]) if self.adaptive else self._zeros2   # (35)
        if self.adaptation_gain is not None and self.adaptive:
            theta_dot = self.adaptation_gain[:, None] * theta_dot   # Γ(t) = γΓ (35), as laws.CascadedLaw
        tau = np.vecdot(Phi, th) - self.k * s                        # Φθ̂ − Jᵀ K_η s  (33)
        tau_dot = np.vecdot(Phi_dot, th) + np.vecdot(Phi, theta_dot) - self.k * s_dot
        return Phi, tau, tau_dot, s, s, e, theta_dot                 # Bᵀ J⁻¹ s  (34)

    def _reference_signal(self, ref):
        """(a, ȧ) (N,) of :meth:`.laws.CascadedLaw.reference_signal` with J = I."""
        if self.mode == "velocity":
            return ref[1], ref[2]
        return ref[2] + self.lam * ref[1], ref[3] + self.lam * ref[2]

    def _reference_correction(self, v, ref, ref_next, ref_prev, lead):
        """:meth:`.laws.CascadedLaw.reference_correction` for every run (B⁺ = 1, J = I)."""
        a0, ad0 = self._reference_signal(ref)
        a1, ad1 = self._reference_signal(ref_next)
        adm = ad0 if ref_prev is None else self._reference_signal(ref_prev)[1]
        step0, step1 = ad0 - adm, ad1 - ad0
        h = self.hold_time
        miss = (a1 - a0) - (h * ad0 + (0.5 * h) * step0)
        miss_rate = step1 - step0
        z = self._zeros
        G_miss = np.vecdot(_regressor(self.damping, a0, z, v, miss, z, z)[1], self.theta_hat)
        G_rate = np.vecdot(_regressor(self.damping, a0, z, v, miss_rate, z, z)[1], self.theta_hat)
        return G_miss - lead * G_rate

    def _inertia(self, v):
        """M̂ (N,) = Φ(1, 0, v)θ̂ − Φ(0, 0, v)θ̂ per run: :meth:`.regressors.Regressor.inertia` for one DOF."""
        z, one = self._zeros, np.ones_like(v)
        th = self.theta_hat
        base = np.vecdot(_regressor(self.damping, z, z, v, z, z, z)[0], th)
        return np.vecdot(_regressor(self.damping, one, z, v, z, z, z)[0], th) - base

    def _mean_acceleration_correction(self, eta, v, v_dot, ref, u_d_dot, lead):
        """:meth:`.laws.CascadedLaw.mean_acceleration_correction` for every run (B = B⁺ = 1)."""
        M = self._inertia(v)
        v_dot2 = v_dot + (lead * u_d_dot) / M
        u_d_dot2 = self._tau(eta, v, v_dot2, ref)[2]
        return self.hold_time * (u_d_dot2 - u_d_dot)

    def _law(self, eta, v, v_dot, u, ref, ref_next=None):
        """(u_c, u̇_d, ũ, error, η̃, θ̂̇ (N, 2), T̂̇) of Theorem 1/2 (or Remark 2/3) for every run."""
        T_hat = self.T_hat
        _, tau, tau_dot, coupling, error, eta_t, theta_dot = self._tau(eta, v, v_dot, ref)
        u_d, u_d_dot = tau, tau_dot                                  # B⁺ = 1: (19) / (33)
        u_tilde = u - u_d                                            # ũ = u − u_d
        lead = None
        if self.hold_time is not None and self.actuator_model:      # ũ from the arc-shifted target (laws)
            lead = arc_lead(T_hat, self.hold_time)
            u_tilde = u_tilde + lead * u_d_dot
        if not self.actuator_model:
            return u_d, u_d_dot, u_tilde, error, eta_t, theta_dot, self._zeros   # (24) / (38): u_c = u_d
        T_dot = -self.alpha * u_tilde * u_d_dot if self.adaptive else self._zeros   # (22) / (36)
        if self.adaptation_gain is not None and self.adaptive:
            T_dot = self.adaptation_gain * T_dot                     # α(t) = γα
        w = T_hat * u_d_dot - coupling - self.k_u * u_tilde          # drive of (20) / (34)
        if self.hold_time is None:
            u_c = u + w                                              # continuous law
        else:
            corr = self._mean_acceleration_correction(eta, v, v_dot, ref, u_d_dot, lead)
            if ref_next is not None:
                corr = corr + self._reference_correction(v, ref, ref_next, self._ref_prev, lead)
            u_c = batch_held_command(u, u_d_dot, u_tilde, coupling, T_hat, self.hold_time, self.k_u,
                                     self._u_d_dot_prev, lead, corr)    # zero-order hold, exact target
        return u_c, u_d_dot, u_tilde, error, eta_t, theta_dot, T_dot

    def _desired_rates(self, eta, u, ref, error, u_tilde, theta_dot, T_dot, u_d_dot):
        """θ̂̇, T̂̇ and T̂'s regressor on the desired trajectory: :func:`.estimation.desired_compensation_rates`."""
        if not self.adaptive:
            return theta_dot, T_dot, u_d_dot
        if self.mode == "velocity":                                  # estimation.desired_state
            eta_d, v_d, v_d_dot = self._zeros, ref[0], ref[1]
        else:                                                        # J = I, J̇ = 0
            eta_d, v_d, v_d_dot = ref[0], ref[1], ref[2]
        phi_d = best.regressor(self.damping, v_d_dot, v_d, v_d)        # Φ_d = Φ(v̇_d, v_d, v_d, η_d)
        f = self.adaptation_filter
        theta_dot = self.neg_gamma * (f("phi", phi_d) * f("e", error)[:, None])   # −Γ Φ_dᵀ e  (21)/(35)
        if self.adaptation_gain is not None:
            theta_dot = self.adaptation_gain[:, None] * theta_dot    # Γ(t) = γΓ
        if not self.actuator_model:
            return theta_dot, T_dot, u_d_dot
        u_d_dot_ff = self._tau(eta_d, v_d, v_d_dot, ref)[2]          # u̇_d at the desired state (B⁺ = 1)
        r = f("u_d_dot", u_d_dot_ff)
        T_dot = -self.alpha * f("u_tilde", u_tilde) * r              # (22)/(36), u̇_d → u̇_d,ff
        if self.adaptation_gain is not None:
            T_dot = self.adaptation_gain * T_dot                     # α(t) = γα
        return theta_dot, T_dot, r

    def _theta_filter_scale(self):
        """(N,) factors of θ̂'s rates: :func:`.protection.theta_filter_loop_scale` for one DOF (J = 1), per run."""
        fphi = self.adaptation_filter.state["phi"]
        gain = 1.0 if self.adaptation_gain is None else self.adaptation_gain
        lam = gain * np.sum((fphi * -self.neg_gamma) * fphi, axis=1) / self.k     # λ̂ = γ Σ_j Γ_jj φ_j² / k
        limit = self.theta_filter_cap * filter_rate(self.adaptation_filter.beta_theta, self.h)
        capped = (lam > limit) & (self.k > 0.0)
        return np.where(capped, limit / np.where(capped, lam, 1.0), 1.0)

    def model_acceleration(self, eta, v, u):
        """v̇̂ (N,) from the current θ̂ without an acceleration sensor (:func:`.batch_estimation.model_acceleration`)."""
        return best.model_acceleration(self.damping, self.theta_hat, v, u)

    # -- one sample (controller.SampledController.step) -----------------------------------------
    def step(self, eta, v, v_dot, u, setpoint):
        """One sample for every run; returns (u_c, error, η̃), each (N,). u_c is held until the next call.

        ``v_dot`` None (no acceleration sensor): the controller's model-based estimate from θ̂ (as
        :class:`~.controller.SampledController`).
        """
        with np.errstate(all="ignore"):
            return self._step(eta, v, v_dot, u, setpoint)

    def _step(self, eta, v, v_dot, u, setpoint):
        u_measured = u
        identify = self.time_constant_identifier is not None and self.adaptive and self.actuator_model
        if identify:                                 # the actuator model's innovation, as SampledController
            ident = self.time_constant_identifier
            if self.identifier_state is None:
                log_step, ident_state = self._zeros, ident.start(u_measured)
            else:
                log_step, ident_state = ident.update(self.identifier_state, u_measured, self.T_hat, ~self._excited)
        if self.actuator_observer is not None:       # model-predicted actuator state, corrected (.estimation)
            u = self.actuator_observer.correct(u)
        if self.position_observer is not None:       # position fix blended with the integrated velocity
            eta = self.position_observer.update(eta, v, self.h)
            v = self.position_observer.rate(v)       # v − b̂ (with its bias state)
        if self.rate_observer is not None:           # the model's rate, corrected (.estimation.RateObserver)
            v = self.rate_observer.update(self.damping, v, self.theta_hat, u, self.h)
        if v_dot is None:                            # no acceleration sensor: the model-based estimate
            v_dot = self.model_acceleration(eta, v, u)
        accel_ok = np.isfinite(v_dot)                # the single run raises NonFiniteError otherwise
        if not self._started:
            self.reference.reset(v if self.mode == "velocity" else eta)
            self._started = True
            self._u_d_dot_prev = None
            self._ref_prev = None
        ref = self.reference.outputs()
        self.last_reference = ref
        ref_next = self.reference.peek(setpoint) if self.hold_time is not None else None
        if self.gain_decay is not None:                              # Γ(t), α(t), as SampledController
            self.adaptation_gain = self.gain_decay.factor(self.adaptation_time)
        u_c, u_d_dot, u_tilde, error, eta_t, theta_dot, T_dot = self._law(eta, v, v_dot, u, ref, ref_next)
        T_regressor = u_d_dot                                        # T̂̇ = −α ũ r, (22)/(36)
        if self.adaptation_regressor == "desired":  # decorrelated from measurement noise
            u_tilde_T = u_tilde
            if self.time_constant_feedback == "raw" and self.actuator_observer is not None:
                u_tilde_T = u_tilde + (u_measured - u)               # T̂'s ũ from the measured u, as SampledController
            error_a = error
            if self.saturation_error_model and self.adaptive:      # as SampledController (protection)
                z_s, z_u = self.saturation_error
                error_a, u_tilde_T = error - z_s, u_tilde_T - z_u
            theta_dot, T_dot, T_regressor = self._desired_rates(eta, u, ref, error_a, u_tilde_T, theta_dot, T_dot,
                                                                u_d_dot)
            if self.theta_filter_cap is not None and self.adaptive and self.adaptation_filter.beta_theta < 1.0:
                theta_dot = self._theta_filter_scale()[:, None] * theta_dot   # as SampledController (protection)
        alpha = self.alpha if self.adaptation_gain is None else self.adaptation_gain * self.alpha
        if identify:                                 # T̂ from the actuator channel, in place of (22)/(36)
            T_dot = log_step_to_rate(self.T_hat, log_step, self.h)
        elif self.time_constant_rate_power and self.adaptive and self.actuator_model:
            # α g(T̂), as SampledController
            weight = time_constant_gain_weight(self.T_hat, self.time_constant_rate_power)
            T_dot = weight * T_dot
            alpha = alpha * weight
        if self.time_constant_filter_cap is not None and self.adaptive and self.actuator_model \
                and self.adaptation_filter.beta < 1.0 and not identify:
            f_scale = filtered_loop_rate_scale(T_regressor, alpha, self.k_u, self.adaptation_filter.beta, self.h,
                                               self.time_constant_filter_cap)   # as SampledController
            T_dot = f_scale * T_dot
            alpha = alpha * f_scale
        if self.time_constant_margin is not None and self.adaptive and self.actuator_model and not identify:
            # the sampled [ũ, T̃] loop kept inside its margin, as SampledController (protection)
            T_dot = time_constant_rate_scale(T_regressor, self.T_hat, alpha, self.k_u, self.h,
                                             self.time_constant_margin) * T_dot
        self._u_d_dot_prev = u_d_dot
        self._ref_prev = ref
        u_c_raw = u_c
        u_c, saturated = self.limits.apply(u_c, u, self.T_hat)
        if self.rate_saturation == "observed":     # as SampledController: rate saturation seen in the motion
            moved = self._zeros if self._u_prev is None else np.abs(u - self._u_prev)
            saturated = (u_c_raw != u_c) | (moved >= RATE_SATURATION_FRACTION * self.limits.rate * self.h)
        self._u_prev = u
        self.saturated = saturated
        if self.saturation_error_model:                              # z's response to Δ, as SampledController
            z_next = saturation_error_step(self.saturation_error[0], self.saturation_error[1], u_c - u_c_raw,
                                           self._inertia(v), self.k, self.k_u, self.T_hat, self.h)
        frozen = self.freeze & saturated                             # anti-windup
        gate = self._zeros_bool
        thr = self.excitation_threshold
        if self._gated:                                              # adapt only on an exciting reference
            rate_b, acc_b = self._ref_bounds
            level = np.maximum(np.abs(ref[1]) / rate_b, np.abs(ref[2]) / acc_b)
            gate = (thr > 0.0) & ~(level > thr)
        stop = frozen | gate                                         # θ̂ stops while saturated or not excited
        T_stop = stop if self.freeze_T else gate                     # T̂ keeps adapting while saturated
        if stop.any():
            theta_dot = np.where(stop[:, None], 0.0, theta_dot)
        if T_stop.any():
            T_dot = np.where(T_stop, 0.0, T_dot)
        dz = self.dead_zone
        if self._dead_zone_on:                                       # dead zone on the adaptation error
            norm = np.sqrt(error * error)
            scale = np.where(norm > 0.0, np.maximum(0.0, 1.0 - dz / norm), 0.0)
            on = dz > 0.0
            theta_dot = np.where(on[:, None], scale[:, None] * theta_dot, theta_dot)
            T_dot = np.where(on, scale * T_dot, T_dot)
        # Euler steps of (21)/(35) and (22)/(36), projected onto the admissible box
        theta_next, _ = projected_step(self.theta_hat, theta_dot, self.h, self.theta_lower, self.theta_upper)
        T_next, _ = projected_step(self.T_hat, T_dot, self.h, self.T_lower, self.T_upper)
        ok = np.isfinite(u_c) & np.isfinite(theta_next).all(axis=1) & np.isfinite(T_next) & accel_ok
        self.failed = ~ok
        if self.actuator_observer is not None:
            self.actuator_observer.predict(u_c, self.T_hat, self.h)
        if self.saturation_error_model:
            self.saturation_error = tuple(np.where(ok, zn, zo) for zn, zo in zip(z_next, self.saturation_error))
        if identify:                                 # one hold interval on under the command sent, as SampledController
            nxt = ident.predict(ident_state, u_c, self.T_hat, self.limits.rate, self.h)
            self.identifier_state = nxt if self.identifier_state is None else nxt.where(ok, self.identifier_state)
        fired = None
        if self.change_detector is not None and self.adaptive and self.actuator_model:   # as SampledController
            means, fired = self.change_detector.step(self._change_means, self.theta_hat, theta_next, self.h,
                                                     self.adaptation_gain,
                                                     self.change_detector.armed(self.adaptation_gain))
            fired = fired & ok
            self._change_means = tuple(np.where(ok[:, None], m, m0) for m, m0 in zip(means, self._change_means))
        self.theta_hat = np.where(ok[:, None], theta_next, self.theta_hat)
        self.T_hat = np.where(ok, T_next, self.T_hat)
        self.adaptation_time = self.adaptation_time + np.where(gate, 0.0, self.h)   # as SampledController
        if fired is not None and fired.any():                        # as SampledController._restart_learning
            self.adaptation_time = np.where(fired, 0.0, self.adaptation_time)
            self._change_means = tuple(np.where(fired[:, None], 0.0, m) for m in self._change_means)
            self.changes_detected = self.changes_detected + fired
            if self.identifier_state is not None:
                st = self.identifier_state
                self.identifier_state = replace(st, P=np.where(fired, self.time_constant_identifier.prior_variance,
                                                               st.P))
        self._excited = ~gate
        self.reference.advance(setpoint)
        return u_c, error, eta_t


def simulate_batch(plant, controller: BatchController, schedule, duration: float, truth, *,
                   tolerances=(0.05, 0.02, 0.01), diverge_at: float = 1e6, noise=None, sensors=None,
                   align: bool = True, bound_after_s: float = 60.0) -> dict:
    """Run N sampled closed loops for ``duration`` seconds: :func:`~.runner.simulate` for a batch.

    Args:
        plant: a batch plant with ``measure() -> (η, v, v̇, u)`` and ``propagate(u_c, h)`` on (N,) arrays
            and ``reset_runs(mask)`` (``marine_sim.models.batch_plants.BatchScalarPlant``).
        controller: the :class:`BatchController`.
        schedule: t → set-point (1,) shared by every run (e.g. :class:`~.reference.SetpointSchedule`).
        duration: run length [s]; ``round(duration / h) + 1`` samples, as the single-run loop.
        truth: true values (N, 3) of (θ₁, θ₂, T), for the settling times.
        tolerances: relative tolerances of the settling times.
        diverge_at: a run ends (unstable) when |state| exceeds this, as in the single-run loop.
        noise: optional white measurement noise ``(keys, sigma, z)``: ``keys`` a tuple of measured
            quantities among ``"eta", "v", "v_dot", "u"``, ``sigma`` their σ (len(keys),) and ``z`` standard
            normal draws (samples, len(keys), N); sample k adds σ_j z[k, j] to quantity j (the single-run
            loop's ``rng.normal(0, σ)`` per sample and quantity, in that order, when z comes from the run's
            generator, see :func:`marine_adaptive_control.runs.batch_runs.run_batch`).
        sensors: optional batch sensor suite (``marine_sim.batch_sensors.BatchSensorSuite``) instead of
            ``noise``: the single-run loop's ``sensors`` (:func:`~.runner.simulate`) for N runs. Every hold
            interval is split at the sensor instants, where the plant is measured and sampled; each read
            is predicted to the read instant by its age (``align``, :func:`.batch_estimation.align_to_now`);
            a quantity the suite does not measure reaches the controller as None (v̇: its model estimate).
        align: with ``sensors``, as :func:`~.runner.simulate`'s ``align``.
        bound_after_s: ``bound_time_s`` counts from this time on.

    Returns a dict of per-run arrays: ``final`` (N, 3) the estimates at the last sample (for a run that
    ended early, at its last sample); ``settled`` (N, len(tolerances)) the earliest time after which every
    estimate stays within the tolerance (:func:`~.runner.settling_time` of the worst estimate; NaN for
    never or unstable); ``rms_tracking_error`` (N,) the RMS of ṽ = v − v_d (velocity mode) or
    η̃ = η − η_d (position mode) of the **true** plant state over the second half (NaN if unstable);
    ``rms_tracking_error_measured`` (N,) the same RMS of the controller's own error from the measurements
    (ṽ, or η̃ of the observed η; NaN if unstable), which equals the true one without noise or sensors;
    ``bound_time_s`` (N,) the time from ``bound_after_s`` on during which some estimate sat on a projection
    bound, in total, and ``bound_longest_s`` (N,) its longest unbroken stretch; ``saturated_fraction`` (N,)
    the fraction of samples with a clipped or rate-limited command;
    ``stable`` (N,) bool; ``samples`` (N,) samples run.
    """
    h = controller.h
    N = controller.N
    steps = int(round(duration / h))
    truth = np.asarray(truth, float).reshape(N, 3)
    thresholds = np.stack([tol * np.abs(truth) for tol in tolerances])      # (tolerances, N, 3)
    last_bad = np.full((len(tolerances), N), -1, dtype=np.int64)
    t_end = steps * h
    k_half = next(k for k in range(steps + 1) if k * h >= t_end / 2.0)   # the single loop's t ≥ t[-1]/2
    err = np.empty((N, steps + 1 - k_half))
    err_meas = np.empty((N, steps + 1 - k_half))
    final = np.full((N, 3), np.nan)
    samples = np.full(N, steps + 1, dtype=np.int64)
    alive = np.ones(N, bool)
    on_bound = np.zeros(N, dtype=np.int64)
    stay, longest = np.zeros(N, dtype=np.int64), np.zeros(N, dtype=np.int64)   # samples on a bound in a row
    saturated = np.zeros(N, dtype=np.int64)
    lower = np.concatenate((controller.theta_lower, controller.T_lower[:, None]), axis=1)
    upper = np.concatenate((controller.theta_upper, controller.T_upper[:, None]), axis=1)
    velocity = controller.mode == "velocity"
    angular = controller.angular
    sp_prev, sp_arr = None, None
    if sensors is not None and noise is not None:
        raise ValueError("give either sensors or noise, not both")
    ahead = read_horizon(sensors, h) if sensors is not None else 0
    u_c = None
    set_time = getattr(plant, "set_time", None)               # scheduled faults, as the single-run loop
    with np.errstate(all="ignore"):
        for k in range(steps + 1):
            if set_time is not None:
                set_time(k * h)
            eta, v, v_dot, u = plant.measure()                  # the true state
            eta_m, v_m, v_dot_m, u_m = eta, v, v_dot, u
            if sensors is not None:
                t = k * h
                if k == 0:
                    _take_samples(sensors, -1.0, 0.0, [0.0], plant, controller._zeros)
                eta_m, v_m, v_dot_m, u_m = sensors.read(t, eta, v, v_dot, u)
                if align:                                       # held / delayed samples predicted to t
                    eta_m, v_m, v_dot_m, u_m = best.align_to_now(controller, eta_m, v_m, v_dot_m, u_m,
                                                                 sensors.ages(t), u_c, sensors.window_ages(t))
            elif noise is not None:
                meas = {"eta": eta, "v": v, "v_dot": v_dot, "u": u}
                for j, key in enumerate(noise[0]):
                    meas[key] = meas[key] + noise[1][j] * noise[2][k, j]
                eta_m, v_m, v_dot_m, u_m = meas["eta"], meas["v"], meas["v_dot"], meas["u"]
            sp = np.asarray(schedule(k * h), float).reshape(-1)
            if sp_prev is None or not np.array_equal(sp, sp_prev):
                sp_prev, sp_arr = sp, np.full(N, sp[0])
            est = np.concatenate((controller.theta_hat, controller.T_hat[:, None]), axis=1)   # θ̂_k, T̂_k
            u_c, error_m, eta_t_m = controller.step(eta_m, v_m, v_dot_m, u_m, sp_arr)
            saturated += controller.saturated & alive & ~controller.failed   # a refused sample is not counted
            if k * h >= bound_after_s:
                on = ((est <= lower) | (est >= upper)).any(axis=1) & alive
                on_bound += on
                stay = np.where(on, stay + 1, 0)
                longest = np.maximum(longest, stay)
            dev = np.abs(est - truth)
            last_bad[(dev > thresholds).any(axis=2)] = k      # per tolerance: some estimate outside it
            if k >= k_half:
                x_d = controller.last_reference[0]
                e = v - x_d if velocity else (wrap_angle(eta - x_d) if angular else eta - x_d)
                err[:, k - k_half] = e
                err_meas[:, k - k_half] = error_m if velocity else eta_t_m
            ended = controller.failed & alive                  # the single-run controller raises here
            if ended.any():
                final[ended], samples[ended] = est[ended], k
                alive &= ~ended
            if k == steps:
                final[alive] = est[alive]
                break
            if sensors is None:
                plant.propagate(u_c, h)
            else:
                _take_samples(sensors, k * h, k * h + h, [(k + 1 + j) * h for j in range(ahead)], plant, u_c)
            bad = ~((np.abs(plant.eta) <= diverge_at) & (np.abs(plant.v) <= diverge_at)
                    & (np.abs(plant.u) <= diverge_at))       # non-finite or beyond diverge_at
            if bad.any():
                ended = bad & alive
                final[ended], samples[ended] = est[ended], k + 1
                alive &= ~bad
                plant.reset_runs(bad)                          # park it (its numbers are no longer used)
    settled = np.where(last_bad == steps, np.nan, (last_bad + 1) * h).T
    settled[~alive] = np.nan
    rms = np.sqrt(np.mean(err * err, axis=1))
    rms[~alive] = np.nan
    rms_meas = np.sqrt(np.mean(err_meas * err_meas, axis=1))
    rms_meas[~alive] = np.nan
    return {"final": final, "settled": settled, "rms_tracking_error": rms, "rms_tracking_error_measured": rms_meas,
            "stable": alive.copy(),
            "samples": samples, "bound_time_s": on_bound * h, "bound_longest_s": longest * h,
            "saturated_fraction": saturated / samples}


def _take_samples(sensors, t0, t1, reads, plant, u_c):
    """:func:`~.runner.take_samples` for a batch plant: integrate every run from t0 to t1 (u_c held),
    stopping at each sensor instant in (t0, t1] (the same instants for every run) to sample it.
    """
    t = max(t0, 0.0)
    for s, due in sensors.needed_instants(t0, t1, reads):
        if s > t + 1e-12:
            plant.propagate(u_c, s - t)
            t = s
        meas = dict(zip(("eta", "v", "v_dot", "u"), plant.measure()))
        for q, i in due.items():
            sensors.sample(q, i, meas[q])
    if t1 > t + 1e-12:
        plant.propagate(u_c, t1 - t)
