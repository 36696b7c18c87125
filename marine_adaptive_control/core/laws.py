"""The control and adaptation laws of Fossen & Fjellstad, evaluated at one instant.

:class:`CascadedLaw` computes, from the measurements and the reference, the commanded actuator input u_c
together with the adaptation rates θ̂̇, T̂̇ — a pure function of its arguments (no state), so the same code
serves the continuous-time proofs' checks and the sampled controller.

Modes (``mode``) and variants (``adaptive``, ``actuator_model``):

=========  ========  ==============  =========================================
mode       adaptive  actuator_model  law
=========  ========  ==============  =========================================
velocity   False     True            Lemma 1, (11)–(12)
velocity   False     False           Remark 1, (16)
velocity   True      True            Theorem 1, (19)–(22)
velocity   True      False           Remark 2, (24) with (21)
position   False     True            Theorem 2 with known θ, T (no adaptation)
position   True      True            Theorem 2, (28)–(36)
position   True      False           Remark 3, (38) with (35)
=========  ========  ==============  =========================================

u̇_d is computed as the paper requires: by differentiating (19) or (33) along the trajectory, using the
measured acceleration v̇, the reference's next derivative (v̈_d or η⃛_d) and the adaptation rate θ̂̇.

Sampled hold (``sample_time``): see :func:`held_command`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import validation
from .linalg import right_pinv, right_pinv_dot
from .vehicles import VehicleSpec

MODES = ("velocity", "position")


def hold_gain(T_hat: np.ndarray, h: float) -> np.ndarray:
    """φ(T̂) = (T̂/h)(1 − e^{−h/T̂}): mean fraction of a held drive a first-order actuator receives.

    With u_c held over [t_k, t_k + h), (3) gives u_c − u(t) = (u_c − u_k) e^{−(t−t_k)/T}, whose mean over
    the interval is (u_c − u_k) φ(T). T̂ below h/2 is treated as h/2 so the correction stays bounded
    (φ ≥ 0.43). See :func:`held_command`.
    """
    T = np.maximum(T_hat, 0.5 * h)
    return (T / h) * -np.expm1(-h / T)


def held_command(u, w, w_prev, T_hat, h):
    """The command to hold over [t_k, t_k + h) so the actuator gets the drive the continuous law asks for.

    The continuous law (20)/(34) is u_c = u + w with the drive w = T̂u̇_d − Bᵀ(·) − K_u ũ, which makes
    T u̇ = u_c − u = w at every instant. Sampled at t_k and held, a plain implementation u_c = u_k + w_k
    is wrong twice over, each time by half a sample:

    1. *relaxation*: while u_c is held, u moves toward it, so the mean drive is only φ(T) w_k ≈
       (1 − h/2T) w_k — as if u were read half a sample late. (22) then settles where T̂ φ(T) = T,
       i.e. T̂ ≈ T + h/2 (+5 % for h = 0.1 s, T = 1 s). Dividing by φ(T̂) removes it: exact once T̂ = T.
    2. *hold delay*: a held w_k stands for w(t) over the whole interval, i.e. for w(t_k + h/2) on
       average; using w_k delays the drive (and every feedback in it) by h/2, leaving O(h) biases in
       m̂ and T̂ that grow with the adaptation gains. The drive is therefore extrapolated to the interval's
       mid-point from the last two samples (second-order Adams–Bashforth): w_mid = w_k + (w_k − w_{k−1})/2.

    Together: u_c = u_k + w_mid / φ(T̂). Both corrections use only past samples, so the loop stays causal;
    the remaining bias is O(h²) (measured ≈ 0.1 % for the paper's examples at 10 Hz).

    Args (shape (p,) each, except h): u: measured actuator state u_k; w: drive w_k; w_prev: w_{k−1}, or
    None on the first sample (no extrapolation); T_hat: T̂_k; h: sample time.
    """
    w_mid = w if w_prev is None else 1.5 * w - 0.5 * w_prev
    return u + w_mid / hold_gain(T_hat, h)


@dataclass(frozen=True)
class Gains:
    """Controller gains, validated against the paper's sign conditions.

    Attributes:
        K: K_v (velocity mode, ≥ 0, (12)/(19)) or K_η (position mode, ≥ 0, (33)); shape (n, n).
        K_u: actuator error gain, > 0 ((11)/(20)/(34)); shape (p, p).
        Gamma: parameter adaptation gain Γ = Γᵀ > 0 ((21)/(35)); shape (q, q).
        alpha: time-constant adaptation gains α_i > 0 ((22)/(36)); shape (p,).
        lam: λ > 0 of s = η̃̇ + λη̃ ((28)); position mode only.
    """

    K: np.ndarray
    K_u: np.ndarray
    Gamma: np.ndarray
    alpha: np.ndarray
    lam: float = 1.0

    @classmethod
    def make(cls, n, p, q, K, K_u, Gamma, alpha, lam=1.0):
        """Build from scalars, diagonals or full matrices, checking every condition once."""
        return cls(
            K=validation.gain_matrix(K, n, "K", strict=False),
            K_u=validation.gain_matrix(K_u, p, "K_u", strict=True),
            Gamma=validation.gain_matrix(Gamma, q, "Gamma", strict=True),
            alpha=validation.positive_vector(alpha, p, "alpha"),
            lam=validation.positive_scalar(lam, "lambda"),
        )


class LawOutput:
    """Everything one evaluation of the law produces (arrays; shapes in brackets).

    u_c (p): commanded actuator input;  u_d (p), u_d_dot (p): desired actuator state and its rate;
    drive (p): w = u_c − u of the continuous law (before the hold correction), zeros in the Remarks;
    u_tilde (p): ũ = u − u_d;  error (n): ṽ (velocity mode) or s (position mode);
    eta_tilde (n): η̃ (position mode, else zeros);  theta_dot (q), T_dot (p): adaptation rates.
    """

    __slots__ = ("u_c", "drive", "u_d", "u_d_dot", "u_tilde", "error", "eta_tilde", "theta_dot", "T_dot")

    def __init__(self, **kw):
        for k in self.__slots__:
            setattr(self, k, kw[k])


class CascadedLaw:
    """The cascaded (adaptive) control law for one vehicle.

    Args:
        vehicle: known vehicle data (Φ, J, B).
        gains: :class:`Gains`.
        mode: ``"velocity"`` (Theorem 1 family) or ``"position"`` (Theorem 2 family).
        adaptive: adapt θ̂ and T̂ ((21)–(22)/(35)–(36)); False uses them as known values.
        actuator_model: True designs through the actuator lag (3); False is the negligible-actuator
            variant (Remarks 1–3): u_c = u_d.
        sample_time: h of the zero-order hold the law is corrected for (see :func:`held_command`), or None
            for the plain continuous-time law (also what a naive sampled implementation does).
    """

    def __init__(self, vehicle: VehicleSpec, gains: Gains, mode="velocity", adaptive=True,
                 actuator_model=True, sample_time=None):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.vehicle = vehicle
        self.gains = gains
        self.mode = mode
        self.adaptive = bool(adaptive)
        self.actuator_model = bool(actuator_model)
        self.h = None if sample_time is None else validation.positive_scalar(sample_time, "sample_time")
        n, p, q = vehicle.n, vehicle.p, vehicle.regressor.q
        for name, arr, shape in (("K", gains.K, (n, n)), ("K_u", gains.K_u, (p, p)),
                                 ("Gamma", gains.Gamma, (q, q)), ("alpha", gains.alpha, (p,))):
            if np.shape(arr) != shape:
                raise validation.ShapeError(f"gain {name}: expected shape {shape}, got {np.shape(arr)}")
        self._zq = np.zeros(q)
        self._zp = np.zeros(p)

    # -- checks ---------------------------------------------------------------------------------
    def check_inputs(self, theta_hat, T_hat, eta, v, v_dot, u, ref):
        """Validate shapes and finiteness of every input (the hot path skips this when told)."""
        veh = self.vehicle
        n, p, q = veh.n, veh.p, veh.regressor.q
        out = [validation.vector(theta_hat, q, "theta_hat"), validation.vector(T_hat, p, "T_hat"),
               validation.vector(eta, n, "eta"), validation.vector(v, n, "v"),
               validation.vector(v_dot, n, "v_dot"), validation.vector(u, p, "u")]
        need = 3 if self.mode == "velocity" else 4
        if len(ref) < need:
            raise validation.ShapeError(f"reference: {self.mode} mode needs {need} derivatives, got {len(ref)}")
        out.append(tuple(validation.vector(r, n, f"reference[{i}]") for i, r in enumerate(ref[:need])))
        return out

    # -- the law --------------------------------------------------------------------------------
    def evaluate(self, theta_hat, T_hat, eta, v, v_dot, u, ref, *, drive_prev=None, checked=False) -> LawOutput:
        """Evaluate the law. ``ref`` = (v_d, v̇_d, v̈_d) or (η_d, η̇_d, η̈_d, η⃛_d), each shape (n,).

        ``drive_prev`` is the previous sample's ``drive`` (sampled law only, see :func:`held_command`).
        """
        if not checked:
            theta_hat, T_hat, eta, v, v_dot, u, ref = self.check_inputs(theta_hat, T_hat, eta, v, v_dot, u, ref)
        veh, g = self.vehicle, self.gains
        B = veh.input_matrix(v)
        B_dot = veh.input_matrix_dot(v, v_dot)
        if B_dot is None:  # constant B: cached B⁺, Ḃ⁺ = 0
            Bp, Bp_dot = veh.input_matrix_pinv(v), None
        else:
            Bp = right_pinv(B)
            Bp_dot = right_pinv_dot(B, B_dot, Bp)
        if self.mode == "velocity":
            tau, tau_dot, coupling, error, eta_t, theta_dot = self._velocity(theta_hat, eta, v, v_dot, ref, B)
        else:
            tau, tau_dot, coupling, error, eta_t, theta_dot = self._position(theta_hat, eta, v, v_dot, ref, B)
        u_d = Bp @ tau                                       # (12) / (19) / (33)
        u_d_dot = Bp @ tau_dot                               # d/dt of (19) / (33)
        if Bp_dot is not None:
            u_d_dot = u_d_dot + Bp_dot @ tau
        u_tilde = u - u_d                                    # ũ = u − u_d
        if not self.actuator_model:
            u_c = u_d                                        # (16) / (24) / (38): u = u_c
            T_dot = w = self._zp
        else:
            # T̂̇_i = −α_i ũ_i u̇_di  (22) / (36) (the text's û_di reads u̇_di, see the reading notes)
            T_dot = -g.alpha * u_tilde * u_d_dot if self.adaptive else self._zp
            # drive w = T̂ u̇_d − Bᵀ(v)ṽ − K_u ũ, so that u_c = u + w  (11) / (20) / (34)
            w = T_hat * u_d_dot - coupling - g.K_u @ u_tilde
            if self.h is None:
                u_c = u + w                                  # continuous law
            else:
                u_c = held_command(u, w, drive_prev, T_hat, self.h)   # zero-order-hold correction
        return LawOutput(u_c=u_c, drive=w, u_d=u_d, u_d_dot=u_d_dot, u_tilde=u_tilde, error=error, eta_tilde=eta_t,
                         theta_dot=theta_dot, T_dot=T_dot)

    def _velocity(self, theta_hat, eta, v, v_dot, ref, B):
        veh, g = self.vehicle, self.gains
        v_d, v_d_dot, v_d_ddot = ref[0], ref[1], ref[2]
        v_t = v - v_d                                        # ṽ = v − v_d
        v_t_dot = v_dot - v_d_dot
        eta_dot = veh.kinematics.J(eta) @ v                  # (2)
        Phi = veh.regressor.phi(v_d_dot, v_d, v, eta)        # Φ(v̇_d, v_d, v, η)  (7)
        Phi_dot = veh.regressor.phi_dot(v_d_dot, v_d, v, eta, v_d_ddot, v_d_dot, v_dot, eta_dot)
        theta_dot = -g.Gamma @ (Phi.T @ v_t) if self.adaptive else self._zq   # (21)
        tau = Phi @ theta_hat - g.K @ v_t                    # Φθ̂ − K_v ṽ  (19)
        tau_dot = Phi_dot @ theta_hat + Phi @ theta_dot - g.K @ v_t_dot
        coupling = B.T @ v_t                                 # Bᵀ(v)ṽ  (20)
        return tau, tau_dot, coupling, v_t, np.zeros_like(v), theta_dot

    def _position(self, theta_hat, eta, v, v_dot, ref, B):
        veh, g = self.vehicle, self.gains
        kin, lam = veh.kinematics, g.lam
        eta_d, eta_d_dot, eta_d_ddot, eta_d_dddot = ref[0], ref[1], ref[2], ref[3]
        J = kin.J(eta)
        J_inv = kin.J_inv(eta)
        eta_dot = J @ v                                      # (2)
        J_dot = kin.J_dot(eta, eta_dot)
        eta_ddot = J_dot @ v + J @ v_dot                     # d/dt (2)
        J_ddot = kin.J_ddot(eta, eta_dot, eta_ddot)
        e = kin.position_error(eta, eta_d)                   # η̃ = η − η_d
        e_dot = eta_dot - eta_d_dot
        e_ddot = eta_ddot - eta_d_ddot
        eta_r_dot = eta_d_dot - lam * e                      # η̇_r = η̇_d − λη̃  (29)
        eta_r_ddot = eta_d_ddot - lam * e_dot
        eta_r_dddot = eta_d_dddot - lam * e_ddot
        s = eta_dot - eta_r_dot                              # s = η̇ − η̇_r  (28)–(29)
        s_dot = eta_ddot - eta_r_ddot
        v_r = J_inv @ eta_r_dot                              # (31)
        a_r = eta_r_ddot - J_dot @ v_r
        v_r_dot = J_inv @ a_r                                # (32), with J̇ J⁻¹ η̇_r = J̇ v_r
        J_inv_dot = -J_inv @ J_dot @ J_inv                   # d/dt J⁻¹
        v_r_ddot = J_inv_dot @ a_r + J_inv @ (eta_r_dddot - J_ddot @ v_r - J_dot @ v_r_dot)  # d/dt (32)
        Phi = veh.regressor.phi(v_r_dot, v_r, v, eta)        # Φ(v̇_r, v_r, v, η)  (30)
        Phi_dot = veh.regressor.phi_dot(v_r_dot, v_r, v, eta, v_r_ddot, v_r_dot, v_dot, eta_dot)
        Js = J_inv @ s                                       # J⁻¹(η)s
        theta_dot = -g.Gamma @ (Phi.T @ Js) if self.adaptive else self._zq   # (35)
        Ks = g.K @ s
        tau = Phi @ theta_hat - J.T @ Ks                     # Φθ̂ − Jᵀ K_η s  (33)
        tau_dot = Phi_dot @ theta_hat + Phi @ theta_dot - J_dot.T @ Ks - J.T @ (g.K @ s_dot)
        coupling = B.T @ Js                                  # Bᵀ(v)J⁻¹(η)s  (34)
        return tau, tau_dot, coupling, s, e, theta_dot
