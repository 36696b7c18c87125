"""The cascaded adaptive law with the nonlinear actuator model (46): thrusters whose gain depends on direction.

The paper's conclusion extends (3) to u̇ + f(u) = G(u)u_c (46) with f, G linear in unknown parameters.
For a T200-class thruster (more thrust per unit command forward than reverse) each actuator is

    T_i u̇_i + u_i = κ_i = k_i⁺ χ_i⁺ + k_i⁻ χ_i⁻                                              (55)

i.e. (46) with f_i(u) = u_i / T_i and G_i = k_i^± / T_i, linear in (T_i, k_i⁺, k_i⁻). The gain regressor
χ = (χ⁺, χ⁻) picks the forward gain k⁺ or the reverse gain k⁻ by a *branch rule* (56):

* ``"command"`` (default): by the sign of the command, χ⁺ = max(u_c, 0), χ⁻ = min(u_c, 0) — a static
  asymmetric thrust map followed by a first-order lag (Hammerstein model);
* ``"state"``: by the sign of the actuator state, χ⁺ = u_c·[u ≥ 0], χ⁻ = u_c·[u < 0] — (46) literally, G(u).

With k⁺ = k⁻ = 1 both are the paper's (3). The law (docs/theory/nonlinear-actuator.md, (55)–(66)) keeps the vehicle
part of Theorems 1–2 — u_d, u̇_d of (19)/(33), θ̂̇ of (21)/(35), from :class:`~.laws.CascadedLaw` — and replaces
the actuator part: the paper's command (20)/(34) becomes the *thrust demand* ν (59), which is inverted through
the estimated gains, u_c = κ̂⁻¹(ν) (60), and k̂⁺, k̂⁻ get update laws (62) next to T̂'s unchanged (22)/(36).
Along the closed loop V̇ = −ṽᵀ(K_v + D)ṽ − ũᵀK_uũ (64) (position mode: (65)).

Sampled form (``sample_time``, ``hold_correction``): the thrust demand ν becomes the zero-order-hold
command of :func:`~.laws.held_command` (the κ to hold over the sample so that the lag (55) lands where the
law takes it), inverted by (60) as before. For the ``"command"`` rule this is exact: κ = k^±χ(u_c) is
constant over the hold, so with k̂ = k the actuator ends the sample exactly where the paper's sampled
(3) would (docs/theory/nonlinear-actuator.md, "Sampled form"). For the ``"state"`` rule the branch of u_k is kept for
the whole sample (exact unless u crosses zero inside it). The actuator parameter vector is stacked
ϑ̂ = (T̂ (p), k̂⁺ (p), k̂⁻ (p)), shape (3p,); :func:`~.runner.simulate_continuous` integrates it as its
``T_hat`` (the output's ``T_dot`` is ϑ̂̇, shape (3p,)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import validation
from .laws import CascadedLaw, Gains
from .vehicles import VehicleSpec

#: How the forward/reverse branch of (55) is chosen (56): by the sign of u_c, or of u.
BRANCH_RULES = ("command", "state")


def gain_regressor(u_c, u, branch):
    """(χ⁺, χ⁻) of (56), each shape (p,): the gain regressor, κ = k⁺χ⁺ + k⁻χ⁻ (55)."""
    if branch == "command":
        return np.maximum(u_c, 0.0), np.minimum(u_c, 0.0)                 # (56), sign of u_c
    forward = u >= 0.0
    return np.where(forward, u_c, 0.0), np.where(forward, 0.0, u_c)       # (56), sign of u


def invert_gain(nu, u, k_f, k_r, branch):
    """The command u_c with κ̂(u_c) = k̂⁺χ⁺(u_c) + k̂⁻χ⁻(u_c) = ν (60); shapes (p,), k̂ > 0.

    ``"command"``: κ̂ is strictly increasing in u_c and sign(κ̂(u_c)) = sign(u_c), so the only solution has
    the sign of ν: u_c = max(ν, 0)/k̂⁺ + min(ν, 0)/k̂⁻. ``"state"``: the branch is fixed by u, u_c = ν/k̂^{±}.
    """
    if branch == "command":
        return np.maximum(nu, 0.0) / k_f + np.minimum(nu, 0.0) / k_r       # (60), branch sign(u_c) = sign(ν)
    return nu / np.where(u >= 0.0, k_f, k_r)                              # (60), branch sign(u)


def project_rate(k_hat, k_dot, k_min):
    """Projection (66): no decrease of k̂ at or below k_min (keeps κ̂ invertible; V̇ ≤ (64) when k ≥ k_min)."""
    return np.where((k_hat <= k_min) & (k_dot < 0.0), 0.0, k_dot)


@dataclass(frozen=True)
class ActuatorGains:
    """Adaptation gains of the thruster gains, validated (docs/theory/nonlinear-actuator.md (58), (62), (66)).

    Attributes:
        beta_forward: β_i⁺ > 0, shape (p,).
        beta_reverse: β_i⁻ > 0, shape (p,).
        k_min: floor k_min > 0 of the projection (66), in the gains' units: a known lower bound of every true
            gain (e.g. half the datasheet value). No default: the command (60) divides by k̂ ≥ k_min, so a
            floor far below the true gains allows commands far above the needed ones while k̂ is wrong.
    """

    beta_forward: np.ndarray
    beta_reverse: np.ndarray
    k_min: float

    @classmethod
    def make(cls, p, beta_forward, beta_reverse=None, *, k_min):
        """From scalars or (p,) vectors; ``beta_reverse`` defaults to ``beta_forward``."""
        bf = validation.positive_vector(beta_forward, p, "beta_forward")
        br = bf.copy() if beta_reverse is None else validation.positive_vector(beta_reverse, p, "beta_reverse")
        return cls(bf, br, validation.positive_scalar(k_min, "k_min"))


@dataclass(frozen=True)
class NonlinearLawOutput:
    """One evaluation of :class:`NonlinearActuatorLaw` (arrays; shapes in brackets).

    u_c (p): command (60);  nu (p): thrust demand ν (59);  u_d, u_d_dot, u_tilde (p): as in (19)/(33);
    error (n): ṽ or s;  eta_tilde (n): η̃ (position mode, else zeros);  theta_dot (q): (21)/(35);
    T_dot (3p): ϑ̂̇ = (T̂̇ (22)/(36), k̂̇⁺, k̂̇⁻ (62) after (66));  chi_forward, chi_reverse (p): χ± (56).
    """

    u_c: np.ndarray
    nu: np.ndarray
    u_d: np.ndarray
    u_d_dot: np.ndarray
    u_tilde: np.ndarray
    error: np.ndarray
    eta_tilde: np.ndarray
    theta_dot: np.ndarray
    T_dot: np.ndarray
    chi_forward: np.ndarray
    chi_reverse: np.ndarray


class NonlinearActuatorLaw:
    """Theorem 1/2 with the direction-dependent thruster gains (55), continuous time.

    Args:
        vehicle: known vehicle data (Φ, J, B).
        gains: :class:`~.laws.Gains` of the vehicle part and of T̂ (K, K_u, Γ, α, λ).
        actuator_gains: :class:`ActuatorGains` (β⁺, β⁻, k_min).
        mode: ``"velocity"`` (Theorem 1 family) or ``"position"`` (Theorem 2 family).
        branch: branch rule of (56), ``"command"`` or ``"state"``.
        adapt_gains: adapt k̂⁺, k̂⁻ by (62); False uses them as known (then k̂̇ = 0).
        sample_time: h [s] of the zero-order hold (None: continuous time).
        hold_correction: ν from :func:`~.laws.held_command` (needs ``sample_time``; module docstring).
    """

    def __init__(self, vehicle: VehicleSpec, gains: Gains, actuator_gains: ActuatorGains, mode="velocity",
                 branch="command", adapt_gains=True, sample_time=None, hold_correction=False):
        if branch not in BRANCH_RULES:
            raise ValueError(f"branch must be one of {BRANCH_RULES}, got {branch!r}")
        p = vehicle.p
        for name, arr in (("beta_forward", actuator_gains.beta_forward),
                          ("beta_reverse", actuator_gains.beta_reverse)):
            if np.shape(arr) != (p,):
                raise validation.ShapeError(f"{name}: expected shape ({p},), got {np.shape(arr)}")
        self.vehicle_law = CascadedLaw(vehicle, gains, mode=mode, adaptive=True, actuator_model=True,
                                       sample_time=sample_time, hold_correction=hold_correction)
        self.h = self.vehicle_law.h                      # None: the continuous-time law (read by the runner)
        self.hold_correction = self.vehicle_law.hold_correction
        self.vehicle = vehicle
        self.gains = gains
        self.actuator_gains = actuator_gains
        self.mode = mode
        self.branch = branch
        self.adapt_gains = bool(adapt_gains)
        self._zp = np.zeros(p)

    @property
    def actuator_parameter_size(self) -> int:
        """Length 3p of ϑ̂ = (T̂, k̂⁺, k̂⁻)."""
        return 3 * self.vehicle.p

    def split(self, act_hat):
        """(T̂, k̂⁺, k̂⁻), each (p,), from ϑ̂ (3p,)."""
        p = self.vehicle.p
        return act_hat[:p], act_hat[p:2 * p], act_hat[2 * p:]

    def evaluate(self, theta_hat, act_hat, eta, v, v_dot, u, ref, *, checked=False,
                 u_d_dot_prev=None) -> NonlinearLawOutput:
        """Evaluate the law. ``act_hat`` = ϑ̂ (3p,); the other arguments as :meth:`.CascadedLaw.evaluate`
        (``u_d_dot_prev``: the previous sample's u̇_d, for the hold correction).

        k̂± below k_min (possible only from outside, e.g. a coarse integration step) are inverted as k_min,
        so u_c stays finite.
        """
        if not checked:
            act_hat = validation.vector(act_hat, self.actuator_parameter_size, "actuator parameters")
        T_hat, k_f, k_r = self.split(act_hat)
        ag = self.actuator_gains
        # vehicle part and T̂ of Theorem 1/2: u_d (19)/(33), u̇_d, θ̂̇ (21)/(35), T̂̇ (22)/(36)
        out = self.vehicle_law.evaluate(theta_hat, T_hat, eta, v, v_dot, u, ref, checked=checked,
                                        u_d_dot_prev=u_d_dot_prev)
        u = np.asarray(u, float)
        nu = out.u_c                 # ν = u + T̂u̇_d − Bᵀ(v)ṽ − K_uũ  (59) = (20); position: Bᵀ(v)J⁻¹(η)s (34)
        #                              (sampled: the held command of (59), laws.held_command)
        u_c = invert_gain(nu, u, np.maximum(k_f, ag.k_min), np.maximum(k_r, ag.k_min), self.branch)   # (60)
        chi_f, chi_r = gain_regressor(u_c, u, self.branch)                    # (56) at the applied u_c
        if self.adapt_gains:
            k_f_dot = project_rate(k_f, ag.beta_forward * out.u_tilde * chi_f, ag.k_min)   # (62), (66)
            k_r_dot = project_rate(k_r, ag.beta_reverse * out.u_tilde * chi_r, ag.k_min)   # (62), (66)
        else:
            k_f_dot = k_r_dot = self._zp
        act_dot = np.concatenate((out.T_dot, k_f_dot, k_r_dot))               # ϑ̂̇: (22)/(36), (62)
        return NonlinearLawOutput(u_c=u_c, nu=nu, u_d=out.u_d, u_d_dot=out.u_d_dot, u_tilde=out.u_tilde,
                                  error=out.error, eta_tilde=out.eta_tilde, theta_dot=out.theta_dot,
                                  T_dot=act_dot, chi_forward=chi_f, chi_reverse=chi_r)
