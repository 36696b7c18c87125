"""T̂ from the actuator's own response: recursive least squares on an output-error model of (3).

The actuator of the paper, T u̇ = u_c − u (3), is a system whose input (the command u_c the controller
sends) is known exactly and whose output (the actuator feedback) is measured. Its time constant can
therefore be identified from that channel alone, without the vehicle, its parameters, the tracking
errors or the disturbances. This module does so; with real sensors it replaces the Lyapunov update
(22)/(36) of T̂ (``SampledController.time_constant_identifier``, docs/notes/campaign-targets.md, "T̂ from the actuator
channel", which gives the measured reasons).

**The model** (output error, with the servo's rate limit ṙ of the plant): over one hold interval h with
u_c held, from û, e₀ = u_c − û,

* |e₀| ≤ ṙT̂ (linear): û⁺ = u_c − e₀ E, E = e^{−h/T̂};
* |e₀| − ṙT̂ ≥ ṙh (the whole interval at the rate limit): û⁺ = û + sign(e₀) ṙh, which carries no
  information about T;
* otherwise (the rate limit, then the exponential for the rest τ = h − |e₀|/ṙ + T̂ of the interval):
  û⁺ = u_c − sign(e₀) ṙT̂ e^{−τ/T̂}.

û is *simulated* from the commands, not corrected by the measurement (an output-error model): its
sensitivity ψ = ∂û/∂T̂, propagated through the same three cases, contains no measurement noise, so the
product of ψ with the innovation e = u_meas − û is unbiased at T̂ = T (an equation-error form with the
measured u in the regressor is biased by the noise it shares with e). Without the rate limit in the model
the fast rudders of the wide campaign space (T ≈ 0.1 s; ṙT ≈ 0.5 deg) spend part of most intervals at the limit
and T̂ is biased 4–7 % high (measured, docs/notes/campaign-targets.md, "T̂ from the actuator channel").

**The estimator** (recursive least squares in φ = ln T̂, per actuator):

    K = Pψ_φ / (R + ψ_φ² P),   Δφ = clip(K e, ±Δφ_max),   P ← min(P_max, (P − Kψ_φ P)/λ),   ψ_φ = T̂ ψ

with R the feedback's noise variance (its σ² over the samples a controller sample averages), λ the
forgetting factor (memory h/(1 − λ)), P_max the prior variance of ln T (1: a factor e) and Δφ_max the
largest change of ln T̂ per sample. In ln T̂ the estimate stays positive and its steps are relative (T
spans 0.1–3 s and the starts 0.25–4× the truth); a linear-T form overshoots a far start to the lower
bound within seconds and then creeps back (measured). The step bound keeps the first samples, when P is
at the prior and the linearisation poor, from throwing T̂ onto a bound under `harsh` noise.

A sample is skipped (û restarts at the measurement, ψ at 0, P kept) after a sample the caller marks
(``skip``): the excitation gate closed, as for the paper's law, so the estimate does not random-walk on a
constant set-point.

Every function is elementwise on arrays of one shape: (p,) for a single run, (N,) for the batch core,
which therefore gives the single run's bits. Numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import GainError


@dataclass(frozen=True)
class ActuatorIdentifier:
    """The estimator's settings (module doc); its state is an :class:`IdentifierState`.

    Attributes:
        noise_variance: R > 0, the variance of the actuator feedback the controller reads (its σ² divided by
            the number of samples one controller sample averages).
        forgetting: λ in (0, 1].
        prior_variance: P_max > 0, the prior (and largest) variance of ln T̂.
        max_step: Δφ_max > 0, the largest change of ln T̂ per sample.
    """

    noise_variance: float
    forgetting: float = 0.999
    prior_variance: float = 1.0
    max_step: float = 0.05

    def __post_init__(self):
        if not (np.isfinite(self.noise_variance) and self.noise_variance > 0.0):
            raise GainError(f"ActuatorIdentifier.noise_variance must be finite and > 0, got {self.noise_variance!r}")
        if not (0.0 < self.forgetting <= 1.0):
            raise GainError(f"ActuatorIdentifier.forgetting must be in (0, 1], got {self.forgetting!r}")
        if not (np.isfinite(self.prior_variance) and self.prior_variance > 0.0):
            raise GainError(f"ActuatorIdentifier.prior_variance must be finite and > 0, got {self.prior_variance!r}")
        if not (np.isfinite(self.max_step) and self.max_step > 0.0):
            raise GainError(f"ActuatorIdentifier.max_step must be finite and > 0, got {self.max_step!r}")

    def start(self, u_measured, variance=None) -> IdentifierState:
        """The state at the first sample: û at the measurement, ψ = 0, P at the prior, or at ``variance`` (a
        resumed controller's saved P, capped at the prior).
        """
        u = np.array(u_measured, float)
        P = np.full_like(u, self.prior_variance) if variance is None else \
            np.minimum(self.prior_variance, np.broadcast_to(np.asarray(variance, float), u.shape)).copy()
        return IdentifierState(u, np.zeros_like(u), P)

    def variance_floor(self, samples, input_range):
        """The smallest P of ln T̂ the estimator can reach in ``samples`` informative (not skipped) samples, with
        commands spanning ``input_range`` (u_max − u_min per actuator; inf: no floor, 0 is returned): the lower
        bound of a saved variance (``SampledController.restore_learning``).

        A sample adds at most ψ_φ²/R to the information 1/P, which the forgetting factor multiplies by λ:
        1/P_k ≤ 1/P_max + I λ(1 − λᵏ)/(1 − λ) (λ = 1: 1/P_max + k I), I = ψ_max²/R. ψ_φ sums the
        past intervals' e₀ x e^{−x} (x = h/T̂, or the exponential part of a rate-limited interval over T̂) with
        the factor e^{−x} per interval, so |ψ_φ| ≤ max |e₀| ≤ the input range ((1 + x) e^{−x} ≤ 1); ψ_max is
        twice that, a margin for T̂'s own steps and a measured actuator beyond the limits (measured: |ψ_φ| at
        most 4 % of the range over 300 s runs of the ship and the ROV, typical and harsh).
        """
        psi_max = 2.0 * np.asarray(input_range, float)
        with np.errstate(over="ignore", invalid="ignore"):
            info = psi_max * psi_max / self.noise_variance
            lam, k = self.forgetting, float(samples)
            gain = k if lam == 1.0 else lam * -np.expm1(k * np.log(lam)) / (1.0 - lam)
            floor = 1.0 / (1.0 / self.prior_variance + info * gain)
        return np.where(np.isfinite(psi_max), floor, 0.0)

    def update(self, state: IdentifierState, u_measured, T_hat, skip):
        """(Δφ, state): the change of ln T̂ from this sample's innovation, and the state after it.

        ``skip`` (bool array): restart û at the measurement and ψ at 0, keep P, Δφ = 0.
        """
        u_model = np.where(skip, u_measured, state.u_model)
        psi = np.where(skip, 0.0, state.psi)
        e = u_measured - u_model                                   # innovation of the output-error model
        psi_log = psi * T_hat                                      # ∂û/∂ln T̂
        P = state.P
        K = P * psi_log / (self.noise_variance + psi_log * psi_log * P)
        step = np.clip(K * e, -self.max_step, self.max_step)
        P_next = np.where(skip, P, np.minimum(self.prior_variance, (P - K * psi_log * P) / self.forgetting))
        return step, IdentifierState(u_model, psi, P_next)

    @staticmethod
    def predict(state: IdentifierState, u_c, T_hat, rate, h) -> IdentifierState:
        """û and ψ one hold interval on, under the command u_c (after the limits) and the rate limit ``rate``."""
        u_model = state.u_model
        e0 = u_c - u_model
        a0 = np.abs(e0)
        sign = np.sign(e0)
        E = np.exp(-h / T_hat)
        linear = a0 <= rate * T_hat                                # never at the rate limit
        ramp = (a0 - rate * T_hat) >= rate * h                     # at the rate limit the whole interval
        r = np.where(np.isfinite(rate), rate, 1.0)                 # (no limit: only the linear case is used)
        c = h - a0 / r
        E_mix = np.exp(-np.where(linear | ramp, 0.0, c + T_hat) / T_hat)   # e^{−τ/T̂}, τ the exponential part
        ramp_end = u_model + sign * r * h
        u_next = np.where(linear, u_c - e0 * E, np.where(ramp, ramp_end, u_c - sign * r * T_hat * E_mix))
        dT = np.where(linear, -e0 * E * h / (T_hat * T_hat),
                      np.where(ramp, 0.0, -sign * r * E_mix * (1.0 + c / T_hat)))
        du = np.where(linear, E, np.where(ramp, 1.0, E_mix))
        return IdentifierState(u_next, du * state.psi + dT, state.P)


@dataclass(frozen=True)
class IdentifierState:
    """û (the output-error model's actuator state), ψ = ∂û/∂T̂ and P, the variance of ln T̂; arrays of one shape."""

    u_model: np.ndarray
    psi: np.ndarray
    P: np.ndarray

    def where(self, keep, other: IdentifierState) -> IdentifierState:
        """This state where ``keep``, else ``other`` (the batch core's refused samples)."""
        return IdentifierState(*(np.where(keep, a, b) for a, b in
                                 zip((self.u_model, self.psi, self.P), (other.u_model, other.psi, other.P))))


def log_step_to_rate(T_hat, step, h):
    """T̂̇ over one sample for a change ``step`` of ln T̂: T̂ (e^{step} − 1)/h."""
    return T_hat * np.expm1(step) / h
