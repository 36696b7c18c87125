"""Robust-adaptation protections around the paper's laws: actuator limits, projection, anti-windup.

The paper's laws assume unlimited actuators and say nothing of parameter drift. A controller on a
vessel needs both (Ioannou & Sun, *Robust Adaptive Control*; see docs):

* :class:`ActuatorLimits`: magnitude [lower, upper] and rate limits of each actuator. The command u_c is
  clipped to the magnitude limits; an actuator counts as *saturated* in a sample when the unclipped
  command is outside them, or when reaching it would need |u̇| = |u_c − u|/T̂ above the rate limit.
* :class:`ParameterBounds`: a box for θ̂ and for each T̂ (T_min > 0). Projection: a rate pushing an
  estimate out through an active bound is zeroed, and the Euler step is clipped into the box. For a
  diagonal Γ and diagonal α this keeps θ̃ᵀΓ⁻¹θ̃ + Σ t̃ᵢ²/αᵢ from growing when the truth lies in the box
  (the Lyapunov argument of Theorems 1–2 is preserved).
* Anti-windup: while any actuator saturates, adaptation is frozen — the saturated actuator does not
  deliver the drive the law assumes, so the tracking errors stop carrying information about θ and T.
* Dead zone and excitation gate (:func:`dead_zone_scale`, :func:`excitation_level`): scale factors of
  the adaptation rates.
* Sampled time-constant loop (:func:`time_constant_rate_scale`): the Euler step of (22)/(36) is scaled
  down where its loop gain h²αu̇_d²/T̂ would leave the sampled [ũ, T̃] loop's stability margin
  (a normalised gradient that acts only there; docs/notes/estimates-under-noise.md, "The `ideal` campaign's failing
  runs").
* Decreasing adaptation gain (:class:`GainDecay`): with real sensors Γ and α are multiplied by a factor
  γ(t_a) ∈ [γ_min, 1] falling with the time spent adapting after a first convergence period, so the
  estimates' noise-driven variance (∝ gain) falls as they average more data (docs/notes/campaign-targets.md, "The
  estimator's variance").

:func:`protect` applies all of them to one :class:`~.laws.LawOutput` and returns a new one (the law's
output is immutable): a pure function of its arguments.

Shapes: (p,) for actuator quantities, (q,) for θ.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from .errors import GainError, NonFiniteError, ShapeError


def _vec(x, n, name, allow_inf=True):
    a = np.array(x, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    a = a.reshape(-1)
    if a.shape != (n,):
        raise ShapeError(f"{name}: expected {n} values, got {a.size}")
    if np.any(np.isnan(a)) or (not allow_inf and not np.all(np.isfinite(a))):
        raise NonFiniteError(f"{name}: NaN{'' if allow_inf else ' or infinity'} in {a.tolist()}")
    return a


@dataclass(frozen=True)
class ActuatorLimits:
    """Magnitude and rate limits of p actuators (±inf for none)."""

    lower: np.ndarray
    upper: np.ndarray
    rate: np.ndarray

    @classmethod
    def make(cls, p, lower=-np.inf, upper=np.inf, rate=np.inf):
        lo, hi, r = _vec(lower, p, "limits.u_min"), _vec(upper, p, "limits.u_max"), _vec(rate, p, "limits.rate_max")
        if np.any(lo >= hi):
            raise GainError(f"limits: need u_min < u_max, got {lo.tolist()} and {hi.tolist()}")
        if np.any(r <= 0):
            raise GainError(f"limits.rate_max must be > 0, got {r.tolist()}")
        return cls(lo, hi, r)

    @property
    def unlimited(self) -> bool:
        return bool(np.all(np.isinf(self.lower)) and np.all(np.isinf(self.upper)) and np.all(np.isinf(self.rate)))

    def apply(self, u_c, u, T_hat):
        """(clipped command, saturated mask) for the unclipped command ``u_c``, actuator state ``u``."""
        clipped = np.minimum(np.maximum(u_c, self.lower), self.upper)
        saturated = (u_c != clipped) | (np.abs(clipped - u) > self.rate * T_hat)
        return clipped, saturated


@dataclass(frozen=True)
class ParameterBounds:
    """Box of admissible estimates: θ̂ ∈ [theta_lower, theta_upper], T̂ ∈ [T_lower, T_upper]."""

    theta_lower: np.ndarray
    theta_upper: np.ndarray
    T_lower: np.ndarray
    T_upper: np.ndarray

    @classmethod
    def make(cls, q, p, theta_lower=-np.inf, theta_upper=np.inf, T_lower=1e-3, T_upper=np.inf):
        tl, tu = _vec(theta_lower, q, "projection.theta_min"), _vec(theta_upper, q, "projection.theta_max")
        Tl, Tu = _vec(T_lower, p, "projection.T_min"), _vec(T_upper, p, "projection.T_max")
        if np.any(tl >= tu) or np.any(Tl >= Tu):
            raise GainError("projection: every lower bound must be below its upper bound")
        if np.any(Tl <= 0) or not np.all(np.isfinite(Tl)):
            raise GainError(f"projection.T_min must be finite and > 0 (a time constant), got {Tl.tolist()}")
        return cls(tl, tu, Tl, Tu)

    def contains(self, theta, T) -> bool:
        return bool(np.all(theta >= self.theta_lower) and np.all(theta <= self.theta_upper)
                    and np.all(T >= self.T_lower) and np.all(T <= self.T_upper))


def project_rate(x, rate, lower, upper):
    """Zero the components of ``rate`` that push ``x`` outward through an active bound."""
    out = (x <= lower) & (rate < 0) | (x >= upper) & (rate > 0)
    return np.where(out, 0.0, rate)


def projected_step(x, rate, h, lower, upper):
    """Euler step x + h·rate with projection onto [lower, upper] (returns the new x and the used rate)."""
    r = project_rate(x, rate, lower, upper)
    return np.minimum(np.maximum(x + h * r, lower), upper), r


def dead_zone_scale(e, eps: float) -> float:
    """max(0, 1 − ε/‖e‖) (0 for e = 0): the factor of a continuous dead zone of width ε on the error e."""
    norm = float(np.sqrt(e @ e))
    return max(0.0, 1.0 - eps / norm) if norm > 0.0 else 0.0


#: κ of :func:`time_constant_rate_scale`: the loop gain is kept ≤ κ times the bound 1 − e^{−K_u h/T̂}
TIME_CONSTANT_LOOP_MARGIN = 0.5


def time_constant_rate_scale(regressor, T_hat, alpha, K_u_diag, h, margin=TIME_CONSTANT_LOOP_MARGIN):
    """Factors (p,) ≤ 1 of the T̂ rates that keep the sampled [ũ, T̃] loop inside its stability margin.

    One Euler step of (22)/(36), T̂̇ = −α ũ r (r: the regressor, u̇_d or its desired-trajectory form),
    closes with the actuator loop the sampled map of characteristic polynomial
    z² − (1 + E)z + E + g,  g = h²α r²/T,  E = e^{−K_u h/T}  (docs/theory/sampled-hold.md, "The stability bound"),
    stable iff g < 1 − E. A heavy vehicle with a fast actuator (large |u̇_d|, small T) exceeds it at the peaks of
    |u̇_d| and T̂ oscillates around T by percents (docs/notes/estimates-under-noise.md, "The `ideal` campaign's failing
    runs"). The factor min(1, κ(1 − Ê)/ĝ), with T̂ for the unknown T, keeps the effective gain ≤ κ(1 − Ê): a normalised
    gradient acting only where the loop would be near or past its bound (1 elsewhere, so the law is unchanged there).

    Args: regressor r (p,), T_hat (p,), alpha (p,), K_u_diag (p,) the diagonal of K_u, h [s]; margin κ.
    """
    T_hat = np.asarray(T_hat, float)
    g = h * h * np.asarray(alpha, float) * np.square(regressor) / T_hat
    cap = -margin * np.expm1(-np.asarray(K_u_diag, float) * h / T_hat)
    return np.where(g > cap, cap / np.where(g > cap, g, 1.0), 1.0)


def time_constant_gain_weight(T_hat, power: float) -> np.ndarray:
    """g(T̂) = (T̂ / 1 s)^power (p,): a positive weight of α in T̂̇ = −α g(T̂) ũ r, (22)/(36) scaled.

    Any g > 0 keeps the Lyapunov cancellation of (22)/(36): with V_T = ∫_T^T̂ (x − T)/(α g(x)) dx ≥ 0 (zero
    only at T̂ = T) in place of T̃²/(2α), V̇_T = (T̂ − T)/(α g) · T̂̇ = −T̃ ũ r, the term the paper's T̃²/(2α)
    gives. power = 0 is the paper's law; power = 1 the relative gradient (V_T = (T̂ − T − T ln(T̂/T))/α);
    power = 2 makes the stationary *relative* variance of T̂ under white noise independent of T
    (var(T̂) ∝ α g(T), docs/notes/campaign-targets.md, "`typical` and `harsh`", fix 3).
    """
    return np.power(np.asarray(T_hat, float), power)


def filter_rate(beta, h) -> float:
    """1/τ [1/s] of a :class:`~.estimation.ProductFilter` factor β = 1 − e^{−h/τ} (β = 1, no filter: ∞)."""
    return -np.log1p(-beta) / h if beta < 1.0 else np.inf


def filtered_loop_rate_scale(regressor, alpha, K_u_diag, beta, h, cap):
    """Factors (p,) ≤ 1 of the T̂ rates that keep the [T̂, product-filter] loop's rate below cap/τ.

    With T̂'s product filtered (:class:`~.estimation.ProductFilter`, β = 1 − e^{−h/τ}), the quasi-static
    actuator loop ũ ≈ T̃ r/K_u makes T̂'s error obey T̃̇ ≈ −λ F[T̃], λ = α r²/K_u, F the filter: the
    characteristic polynomial τs² + s + λ, a lag inside the adaptation loop that rings for λτ > 1/4 and,
    with the actuator's lag T/K_u and the sampling, goes unstable for λτ ≫ 1 (docs/notes/campaign-targets.md, "`typical`
    and `harsh`", fix 2). The factor min(1, cap/(λτ)) is a normalised gradient bounding λτ by ``cap``; 1 where the loop
    is slower (the rate is unchanged there). β = 1 (no filter): 1.

    Args: regressor r (p,) (the filtered one), alpha (p,) (the effective α, weights included), K_u_diag (p,),
    beta the filter's β of T̂'s product, h [s], cap > 0.
    """
    inv_tau = filter_rate(beta, h)
    lam = np.asarray(alpha, float) * np.square(regressor) / np.asarray(K_u_diag, float)
    limit = cap * inv_tau
    return np.where(lam > limit, limit / np.where(lam > limit, lam, 1.0), 1.0)


def theta_filter_loop_scale(phi, Gamma, K_body, gain, beta_theta, h, cap) -> float:
    """Factor ≤ 1 of θ̂'s rates that keeps the [θ̂, product-filter] loop's rate below cap/τ_θ.

    With θ̂'s products filtered (:class:`~.estimation.ProductFilter`, β_θ = 1 − e^{−h/τ_θ}) and the tracking
    loop quasi-static, (K_b + D)e ≈ Φθ̃ (e = ṽ or J⁻¹s, K_b = K_v or JᵀK_ηJ, D ≥ 0 the damping), θ̂'s error obeys
    θ̃̇ ≈ −γΓF[Φ]ᵀ(K_b + D)⁻¹F[Φ]θ̃: along its fastest direction τ_θs² + s + λ, λ ≤ λ̂ = γ tr(K_b⁻¹F[Φ]ΓF[Φ]ᵀ)
    (D dropped: a bound that needs no damping estimate; exact for one DOF without damping). The factor
    min(1, c/(λ̂τ_θ)) is a normalised gradient bounding λτ_θ ≤ c: c = 1/2 keeps that loop's damping ratio
    ζ = 1/(2√(λτ_θ)) at 1/√2 or more (docs/notes/campaign-targets.md, "Runs on a bound"); T̂'s cap
    (:func:`filtered_loop_rate_scale`) is the same bound at c = 1/4, ζ = 1. 1 where the loop is slower (the rates are
    unchanged), for β_θ = 1, and for a K_b that is not positive definite (K = 0: only the damping bounds the loop, and
    it is not estimated here).

    Args: phi (n, q) the filtered regressor F[Φ_d], Gamma (q, q), K_body (n, n), gain γ (the decay's factor, 1
    without it), beta_theta, h [s], cap > 0. The batch mirror (:mod:`.batch`) computes the one-DOF λ̂ alike.
    """
    if not beta_theta < 1.0:
        return 1.0
    phi = np.asarray(phi, float)
    G = np.asarray(Gamma, float)
    diagonal = not np.count_nonzero(G - np.diag(np.diag(G)))
    weighted = phi * np.diag(G) if diagonal else phi @ G        # F[Φ]Γ
    K_body = np.asarray(K_body, float)
    if phi.shape[0] == 1:                                       # one DOF: λ̂ = γ Σ_j Γ_jj φ_j² / k (the batch's)
        if not K_body[0, 0] > 0.0:
            return 1.0
        lam = gain * float(np.sum(weighted[0] * phi[0])) / float(K_body[0, 0])
    else:
        try:
            np.linalg.cholesky(K_body)
        except np.linalg.LinAlgError:
            return 1.0
        lam = gain * float(np.trace(np.linalg.solve(K_body, weighted @ phi.T)))
    limit = cap * filter_rate(beta_theta, h)
    return limit / lam if lam > limit else 1.0


@dataclass(frozen=True)
class GainDecay:
    """A decreasing adaptation gain: Γ(t) = γ(t_a)Γ, α(t) = γ(t_a)α in (21)/(35), (22)/(36), with

        γ(t_a) = max(γ_min, 1 / (1 + max(0, t_a − t₀)/τ)),

    t_a the time spent adapting (samples the excitation gate let through), t₀ = ``delay_s``, τ =
    ``time_s``, γ_min = ``floor``. A stochastic-approximation gain (the estimate's noise-driven variance
    ∝ γ) floored so the estimator keeps tracking slow changes. The paper's Lyapunov function with Γ(t),
    α(t) in place of Γ, α gains one term, V̇ = (paper's V̇) + (d/dt γ⁻¹)·V_θ with V_θ = ½θ̃ᵀΓ⁻¹θ̃ + V_T ≥ 0
    bounded on the projection box, whose integral over all time is at most (1/γ_min − 1)·max V_θ: V stays
    bounded and the tracking errors still converge (docs/notes/campaign-targets.md, "The estimator's variance").
    """
    delay_s: float
    time_s: float
    floor: float

    def __post_init__(self):
        if not (np.isfinite(self.delay_s) and self.delay_s >= 0.0):
            raise GainError(f"GainDecay.delay_s must be finite and ≥ 0, got {self.delay_s!r}")
        if not (np.isfinite(self.time_s) and self.time_s > 0.0):
            raise GainError(f"GainDecay.time_s must be finite and > 0, got {self.time_s!r}")
        if not (0.0 < self.floor <= 1.0):
            raise GainError(f"GainDecay.floor must be in (0, 1], got {self.floor!r}")

    def factor(self, t_adapt):
        """γ(t_a): a float for a float, an array for an array (the batch core's runs)."""
        return np.maximum(self.floor, 1.0 / (1.0 + np.maximum(0.0, np.asarray(t_adapt, float) - self.delay_s)
                                             / self.time_s))

    def scaled(self, factor: float) -> "GainDecay":
        """The same decay on a time axis stretched by ``factor`` > 0: t₀ and τ × factor, the floor unchanged (a
        vehicle whose own time scale is ``factor`` times that of the one the decay was chosen on converges that
        much later; docs/notes/bias-on-slow-vessels.md, "Mechanism").
        """
        if not (np.isfinite(factor) and factor > 0.0):
            raise GainError(f"GainDecay time factor must be finite and > 0, got {factor!r}")
        return GainDecay(self.delay_s * factor, self.time_s * factor, self.floor)

    def inverse_rate(self, t_adapt):
        """d(1/γ)/dt_a: 1/τ while γ falls (t₀ < t_a and γ > γ_min), else 0 (the extra term of V̇)."""
        t = np.asarray(t_adapt, float)
        falling = (t > self.delay_s) & (1.0 + (t - self.delay_s) / self.time_s < 1.0 / self.floor)
        return np.where(falling, 1.0 / self.time_s, 0.0)


def saturation_error_step(z_s, z_u, delta, M_hat, K, K_u, T_hat, h):
    """One sample of the saturation error model: the part of the errors the actuator limits made.

    When a limit clips the command, u_c,sent = u_c + Δ, the actuator follows the clipped command and the
    error equations of the cascade (one DOF, B = 1, J = 1; Theorems 1–2: M ṡ = −K s + ũ + Φθ̃ (D dropped),
    T ũ̇ = T̃ u̇_d − K_u ũ − s of (20)/(34)) gain the input Δ. Their response to Δ alone, with the estimates
    in place of the truth,

        M̂ ż_s = −K z_s + z_u,        T̂ ż_u = −K_u z_u − z_s + Δ,

    is the error the limits made, not a parameter error: the adaptation laws (21)/(35), (22)/(36) then
    take s − z_s and ũ − z_u (Karason & Annaswamy's augmented error for adaptive control with input
    constraints, IEEE TAC 1994). Without saturation Δ = 0 and z decays to 0, so the paper's laws and their
    Lyapunov identities are unchanged. Semi-implicit (backward) Euler: stable for every h > 0, and
    rational, so the single run and the batch core give the same bits. Elementwise: floats for the single
    controller, (N,) arrays for the batch. Returns (z_s, z_u) at the next sample (docs/notes/campaign-targets.md, "A
    second held-out stream").
    """
    a = h / T_hat
    z_u_next = (z_u + a * (delta - z_s)) / (1.0 + K_u * a)
    b = h / M_hat
    z_s_next = (z_s + b * z_u_next) / (1.0 + K * b)
    return z_s_next, z_u_next


def excitation_level(ref, rate_bound, acc_bound) -> float:
    """max_i max(|ẋ_d,i|/ρ_i, |ẍ_d,i|/a_i): how much the desired trajectory ``ref`` moves (0: at rest)."""
    return max(float(np.max(np.abs(ref[1]) / rate_bound)), float(np.max(np.abs(ref[2]) / acc_bound)))


class Protected(NamedTuple):
    """What :func:`protect` returns: the protected output and the next estimates."""

    output: object          # LawOutput with the clipped u_c and the rates actually used
    theta_next: np.ndarray  # θ̂_{k+1} (q,)
    T_next: np.ndarray      # T̂_{k+1} (p,)
    saturated: np.ndarray   # (p,) bool
    frozen: bool            # adaptation frozen by the anti-windup


def protect(out, u, theta_hat, T_hat, h, limits: ActuatorLimits, bounds: ParameterBounds, *,
            freeze_on_saturation=True, scale=1.0, rate_moved=None, freeze_T=True) -> Protected:
    """Apply the limits, anti-windup, rate scaling and projection to the law's output ``out``.

    ``scale`` ∈ [0, 1] multiplies the adaptation rates (excitation gate, dead zone). The Euler steps of
    (21)/(35) and (22)/(36) are projected onto ``bounds``. ``out`` is not modified.

    ``rate_moved`` (p,) bool, when given, replaces the predicted rate-saturation test |u_c − u| > ṙ_max T̂
    of :meth:`ActuatorLimits.apply` by the observed one (the actuator moved at its rate limit; a too-small
    T̂ cannot then lock the adaptation, docs/notes/estimates-under-noise.md, "The ship from m̂ = 10"). ``freeze_T`` False
    lets T̂ adapt while saturated (θ̂ still frozen).
    """
    u_c, saturated = limits.apply(out.u_c, u, T_hat)
    if rate_moved is not None:
        saturated = (out.u_c != u_c) | rate_moved
    frozen = bool(freeze_on_saturation) and bool(saturated.any())
    theta_scale = 0.0 if frozen else scale              # anti-windup: no learning while saturated
    T_scale = 0.0 if frozen and freeze_T else scale
    theta_dot, T_dot = out.theta_dot, out.T_dot
    if theta_scale != 1.0:
        theta_dot = theta_scale * theta_dot
    if T_scale != 1.0:
        T_dot = T_scale * T_dot
    theta_next, theta_dot = projected_step(theta_hat, theta_dot, h, bounds.theta_lower, bounds.theta_upper)
    T_next, T_dot = projected_step(T_hat, T_dot, h, bounds.T_lower, bounds.T_upper)
    return Protected(replace(out, u_c=u_c, theta_dot=theta_dot, T_dot=T_dot), theta_next, T_next, saturated,
                     frozen)
