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

Sampled hold (``sample_time``, ``hold_correction``): see :func:`held_command`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import validation
from .errors import GainError
from .linalg import expm, right_pinv, right_pinv_dot
from .protection import project_rate
from .vehicles import VehicleSpec

MODES = ("velocity", "position")


def held_command(u, u_d_dot, u_tilde, coupling, T_hat, h, K_u_diag=None, K_u=None, K_u_inv=None, u_d_dot_prev=None,
                 lead=None, correction=None):
    """The command to hold over [t_k, t_k + h) so the actuator ends the sample where the law takes it.

    The continuous law (20)/(34) is u_c = u + w with the drive w = T̂u̇_d − c − K_u ũ (c = Bᵀ(v)ṽ or
    Bᵀ(v)J⁻¹(η)s), which makes T u̇ = w: with T = T̂, ũ obeys T̂ ũ̇ = −K_u ũ − c while u_d moves on.
    Integrating that exactly over one sample (c and u̇_d held, E = exp(−diag(T̂)⁻¹K_u h)):

        ũ(t_k + h) = E ũ_k − (I − E) K_u⁻¹ c,      u*_{k+1} = u_d(t_k + h) + ũ(t_k + h),

    with u_d(t_k + h) predicted to second order from the last two samples (Adams–Bashforth on the
    feed-forward only): u_d,k + h (3u̇_d,k − u̇_d,k−1)/2. (A first-order prediction u_d,k + h u̇_d,k misses
    h²ü_d/2 per sample; the ũ loop integrates that into an O(h) bias: T̂ 2–6 % low, m̂ 0.7 % low.)

    The actuator (3) under a held u_c moves exactly u_{k+1} = â u_k + (1 − â) u_c (â = e^{−h/T̂}), so the
    command that reaches u*_{k+1} after one sample is

        u_c = u_k + (u*_{k+1} − u_k) / (1 − â)
            = u_k + [h u̇_d − (I − E)(ũ_k + K_u⁻¹ c)] / (1 − â).

    As h → 0 this is u_k + w (the continuous law). For T̂ = T the sampled ũ loop is ũ_{k+1} = E ũ_k +
    O(h²): stable for every K_u > 0 and every h/T, unlike a forward-Euler or Adams–Bashforth drive (the
    previous correction, unstable for K_u h/T ≥ 1). The fixed point of (22) stays T̂ = T: with T̂ ≠ T the
    actuator lands off by (r − 1)h u̇_d, r = (1 − e^{−h/T})/(1 − e^{−h/T̂}), which (22) drives to zero.
    Derivation, bound and measurements: ``docs/theory/sampled-hold.md``; bound: :mod:`.stability`.

    With ``lead`` (ℓ = κ(h/T̂)h, :func:`arc_lead`) the target is the arc-shifted u_d' = u_d − ℓu̇_d (ũ_k is
    then ũ' = u − u_d', see :meth:`CascadedLaw.evaluate`), whose predicted increment adds −ℓ(u̇_d,k − u̇_d,k−1).
    ``correction`` (p,) is added to the predicted increment: the reference model's exact next state in place
    of the extrapolation of the reference-driven part (:meth:`CascadedLaw.reference_correction`) and the
    arc's mean acceleration (:meth:`CascadedLaw.mean_acceleration_correction`).
    Derivations: ``docs/notes/campaign-targets.md``.

    Args (shape (p,) each, except h): u: measured actuator state u_k; u_d_dot: u̇_d,k; u_tilde: ũ_k;
    coupling: c; T_hat: T̂_k (> 0); h: sample time; K_u_diag: diagonal of K_u when it is diagonal,
    else K_u (p, p) and K_u_inv its inverse; u_d_dot_prev: u̇_d,k−1, None on the first sample; lead: ℓ or
    None; correction: or None.
    """
    T_hat = np.maximum(T_hat, MIN_TIME_CONSTANT)
    ff = h * u_d_dot                                          # predicted u_d(t_k + h) − u_d,k
    if u_d_dot_prev is not None:
        step = u_d_dot - u_d_dot_prev
        ff = ff + (0.5 * h) * step                            # AB2: h (3u̇_d,k − u̇_d,k−1)/2
        if lead is not None:
            ff = ff - lead * step                             # of the shifted target u_d − ℓu̇_d
    if correction is not None:
        ff = ff + correction
    if K_u_diag is not None:
        one_minus_E = -np.expm1(-h * K_u_diag / T_hat)
        move = ff - one_minus_E * (u_tilde + coupling / K_u_diag)
    else:
        one_minus_E = np.eye(len(u)) - expm(-h * K_u / T_hat[:, None])
        move = ff - one_minus_E @ (u_tilde + K_u_inv @ coupling)
    return u + move / -np.expm1(-h / T_hat)


#: Smallest T̂ [s] the hold correction divides by (the projection keeps T̂ far above it).
MIN_TIME_CONSTANT = 1e-9

#: Below this h/T̂ :func:`arc_lead` uses its series x/12 − x³/720 (the closed form cancels there).
ARC_SERIES_BELOW = 1e-3


def arc_lead(T_hat, h):
    """ℓ = κ(x) h, κ(x) = coth(x/2)/2 − 1/x, x = h/T̂: how far the held actuator's force leads its chord.

    Under a held command the first-order actuator (3) moves along an exponential arc, not along the
    straight line u_d follows: for a step Δ = u_{k+1} − u_k its mean over the sample is u_k + (1/2 + κ)Δ,
    κ ≈ x/12 (0.0083 at h/T = 0.1, 0.082 at h/T = 1). An actuator that lands on u_d at every sample
    therefore gives the vehicle u_d(t + κh) on average: a force lead of κh u̇_d, which the vehicle loop
    sees as a model error (θ̂ and, through the coupling c, T̂ absorb it: docs/notes/campaign-targets.md). Targeting
    u_d − ℓu̇_d instead gives the vehicle the mean of u_d over each sample. Shape of T_hat; 0 ≤ κ < 1/2.
    """
    x = h / np.maximum(T_hat, MIN_TIME_CONSTANT)
    small = x < ARC_SERIES_BELOW
    xs = np.where(small, 1.0, x)
    kappa = np.where(small, x / 12.0 - x ** 3 / 720.0, 0.5 / np.tanh(0.5 * xs) - 1.0 / xs)
    return kappa * h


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


@dataclass(frozen=True, slots=True)
class LawOutput:
    """Everything one evaluation of the law produces (arrays; shapes in brackets). Immutable: the
    protections (:mod:`.protection`) return a new one (``dataclasses.replace``), never edit it.

    u_c (p): commanded actuator input;  u_d (p), u_d_dot (p): desired actuator state and its rate;
    drive (p): w = u_c − u of the continuous law (before the hold correction), zeros in the Remarks;
    u_tilde (p): ũ = u − u_d;  error (n): ṽ (velocity mode) or s (position mode);
    eta_tilde (n): η̃ (position mode, else zeros);  theta_dot (q), T_dot (p): adaptation rates.
    """

    u_c: np.ndarray
    drive: np.ndarray
    u_d: np.ndarray
    u_d_dot: np.ndarray
    u_tilde: np.ndarray
    error: np.ndarray
    eta_tilde: np.ndarray
    theta_dot: np.ndarray
    T_dot: np.ndarray


class CascadedLaw:
    """The cascaded (adaptive) control law for one vehicle.

    Args:
        vehicle: known vehicle data (Φ, J, B).
        gains: :class:`Gains`.
        mode: ``"velocity"`` (Theorem 1 family) or ``"position"`` (Theorem 2 family).
        adaptive: adapt θ̂ and T̂ ((21)–(22)/(35)–(36)); False uses them as known values.
        actuator_model: True designs through the actuator lag (3); False is the negligible-actuator
            variant (Remarks 1–3): u_c = u_d.
        sample_time: h [s] of the zero-order hold the law runs under (None: a continuous-time law).
        hold_correction: correct the command for the hold (:func:`held_command`; needs ``sample_time``).
            False is the plain continuous-time law u_c = u + w, also what a naive sampled
            implementation does.
    """

    def __init__(self, vehicle: VehicleSpec, gains: Gains, mode="velocity", adaptive=True,
                 actuator_model=True, sample_time=None, hold_correction=False):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.vehicle = vehicle
        self.mode = mode
        self.adaptive = bool(adaptive)
        self.actuator_model = bool(actuator_model)
        self.h = None if sample_time is None else validation.positive_scalar(sample_time, "sample_time")
        self.hold_correction = bool(hold_correction)
        if self.hold_correction and self.h is None:
            raise GainError("hold_correction needs the sample_time it corrects for")
        self._zq = np.zeros(vehicle.regressor.q)
        self._zp = np.zeros(vehicle.p)
        self.gains = gains
        # γ > 0 multiplying Γ in (21)/(35) and α in (22)/(36), so that u̇_d's Φθ̂̇ is the rate θ̂ moves at:
        # 1 is the paper; the controller's decreasing gain sets it per sample (.protection.GainDecay)
        self.adaptation_gain = 1.0

    @property
    def gains(self) -> Gains:
        return self._gains

    @gains.setter
    def gains(self, gains: Gains):
        """Install new gains (also while running): shapes checked, the hold correction's K_u data recomputed."""
        veh = self.vehicle
        n, p, q = veh.n, veh.p, veh.regressor.q
        for name, arr, shape in (("K", gains.K, (n, n)), ("K_u", gains.K_u, (p, p)),
                                 ("Gamma", gains.Gamma, (q, q)), ("alpha", gains.alpha, (p,))):
            if np.shape(arr) != shape:
                raise validation.ShapeError(f"gain {name}: expected shape {shape}, got {np.shape(arr)}")
        K_u = gains.K_u
        diagonal = not np.any(K_u - np.diag(np.diag(K_u)))
        self._hold_gain = ({"K_u_diag": np.diag(K_u).copy()} if diagonal
                           else {"K_u": K_u, "K_u_inv": np.linalg.inv(K_u)})
        self._gains = gains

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
    def evaluate(self, theta_hat, T_hat, eta, v, v_dot, u, ref, *, u_d_dot_prev=None, checked=False,
                 theta_bounds=None, ref_next=None, ref_prev=None) -> LawOutput:
        """Evaluate the law. ``ref`` = (v_d, v̇_d, v̈_d) or (η_d, η̇_d, η̈_d, η⃛_d), each shape (n,).

        ``u_d_dot_prev`` is the previous sample's ``u_d_dot`` (hold correction only, see :func:`held_command`).
        With the hold correction ũ is measured from the arc-shifted target, ũ = u − (u_d − ℓu̇_d)
        (:func:`arc_lead`; ℓ → 0 as h → 0, and the continuous law is unchanged); ``ref_next`` (the reference's
        outputs at t_k + h) and ``ref_prev`` (at t_k − h, None on the first sample) let the held command take
        the reference-driven part of u_d(t_k + h) from the reference model instead of extrapolating it
        (:meth:`reference_correction`).
        ``theta_bounds`` (lower (q,), upper (q,)): the projection box θ̂ is kept in; the rate θ̂̇ of (21)/(35)
        is projected (:func:`~.protection.project_rate`) *before* it enters u̇_d (the Φθ̂̇ term of the
        derivative of (19)/(33)), so that u̇_d is the rate of the u_d the projected estimates give. Without
        it, an estimate resting on a bound keeps contributing Φθ̂̇ to u̇_d while θ̂ does not move: the
        feed-forward T̂u̇_d and the T̂ update (22)/(36) then see a u̇_d that u_d does not have
        (docs/notes/bluerov2-heavy.md, "Why T̂ left the band").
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
            static = None
            tau, tau_dot, coupling, error, eta_t, theta_dot = self._velocity(theta_hat, eta, v, v_dot, ref, B,
                                                                             theta_bounds)
        else:
            static = self._position_static(theta_hat, eta, v, ref, B, theta_bounds)   # kept for the hold's v̇ + δa
            tau_dot = self._position_rate(static, theta_hat, eta, v, v_dot, ref)
            tau, coupling, error, eta_t, theta_dot = (static[k] for k in ("tau", "coupling", "s", "e", "theta_dot"))
        u_d = Bp @ tau                                       # (12) / (19) / (33)
        u_d_dot = Bp @ tau_dot                               # d/dt of (19) / (33)
        if Bp_dot is not None:
            u_d_dot = u_d_dot + Bp_dot @ tau
        u_tilde = u - u_d                                    # ũ = u − u_d
        lead = None
        if self.hold_correction and self.actuator_model:    # sampled: ũ from the arc-shifted target u_d − ℓu̇_d
            lead = arc_lead(T_hat, self.h)
            u_tilde = u_tilde + lead * u_d_dot
        if not self.actuator_model:
            u_c = u_d                                        # (16) / (24) / (38): u = u_c
            T_dot = w = self._zp
        else:
            # T̂̇_i = −α_i ũ_i u̇_di  (22) / (36) (the text's û_di reads u̇_di, see the reading notes)
            T_dot = -g.alpha * u_tilde * u_d_dot if self.adaptive else self._zp
            if self.adaptation_gain != 1.0 and self.adaptive:
                T_dot = self.adaptation_gain * T_dot          # α(t) = γα in (22)/(36)
            # drive w = T̂ u̇_d − Bᵀ(v)ṽ − K_u ũ, so that u_c = u + w  (11) / (20) / (34)
            w = T_hat * u_d_dot - coupling - g.K_u @ u_tilde
            if not self.hold_correction:
                u_c = u + w                                  # continuous law
            else:                                            # zero-order-hold correction of (20)/(34)
                M = self.vehicle.regressor.inertia(theta_hat, v, eta)   # M̂ = ∂(Φθ̂)/∂a, for both corrections
                corr = self.mean_acceleration_correction(theta_hat, eta, v, v_dot, ref, B, Bp, tau, u_d_dot, lead,
                                                         theta_bounds, static=static, M=M)
                if ref_next is not None:
                    corr = corr + self.reference_correction(theta_hat, eta, v, ref, ref_next, ref_prev, Bp, lead, M=M)
                u_c = held_command(u, u_d_dot, u_tilde, coupling, T_hat, self.h, u_d_dot_prev=u_d_dot_prev,
                                   lead=lead, correction=corr, **self._hold_gain)
        return LawOutput(u_c=u_c, drive=w, u_d=u_d, u_d_dot=u_d_dot, u_tilde=u_tilde, error=error, eta_tilde=eta_t,
                         theta_dot=theta_dot, T_dot=T_dot)

    def mean_acceleration_correction(self, theta_hat, eta, v, v_dot, ref, B, Bp, tau, u_d_dot, lead,
                                     theta_bounds=None, static=None, M=None):
        """The held command's correction (p,) for the vehicle's mean acceleration over the sample.

        u̇_d holds the measured v̇ (through K_v ṽ̇ or K_η ṡ, λη̃̈ and Φ̇), an instantaneous value at t_k. The
        AB2 increment extrapolates those instants linearly, but over the sample the vehicle is driven by the
        actuator's arc, whose mean exceeds its chord by κΔ = ℓ × (its rate): the vehicle's mean acceleration
        over the sample is v̇ + δa, δa = M̂⁻¹B ℓu̇_d (M̂ = ∂(Φθ̂)/∂a, as :class:`~.estimation.ModelAcceleration`).
        Without it the predicted increment misses h(∂u̇_d/∂v̇)δa, a fraction ≈ K ℓ/M of h u̇_d (0.4 % at
        h/T = 1 in both examples), which the actuator loop turns into a T̂ bias of −0.5 to −0.9 %
        (docs/notes/campaign-targets.md). Returns h [u̇_d(v̇ + δa) − u̇_d(v̇)] (u̇_d is affine in v̇). ``static``: the
        position-mode law's v̇-free quantities at this sample (:meth:`_position_static`, as :meth:`evaluate`
        passes them), so only the v̇-dependent part is evaluated again; None: all of it. ``M``: M̂ at this
        sample when the caller has it (None: computed here).
        """
        veh = self.vehicle
        if M is None:
            M = veh.regressor.inertia(theta_hat, v, eta)   # M̂ = ∂(Φθ̂)/∂a
        v_dot2 = v_dot + np.linalg.solve(M, B @ (lead * u_d_dot))
        B_dot = veh.input_matrix_dot(v, v_dot2)
        if static is not None and self.mode == "position":
            tau_dot2 = self._position_rate(static, theta_hat, eta, v, v_dot2, ref)
        else:
            part = self._velocity if self.mode == "velocity" else self._position
            tau_dot2 = part(theta_hat, eta, v, v_dot2, ref, B, theta_bounds)[1]
        u_d_dot2 = Bp @ tau_dot2
        if B_dot is not None:
            u_d_dot2 = u_d_dot2 + right_pinv_dot(B, B_dot, Bp) @ tau
        return self.h * (u_d_dot2 - u_d_dot)

    def reference_signal(self, ref, J_inv=None):
        """(a, ȧ), each (n,): the reference's part of Φ's acceleration argument and its rate, at frozen state.

        Velocity mode a = v̇_d (19); position mode a = J⁻¹(η̈_d + λη̇_d), the reference's part of
        v̇_r = J⁻¹(η̈_r − J̇v_r) with η̈_r = η̈_d − λ(η̇ − η̇_d) (29), (32).
        """
        if self.mode == "velocity":
            return ref[1], ref[2]
        lam = self.gains.lam
        return J_inv @ (ref[2] + lam * ref[1]), J_inv @ (ref[3] + lam * ref[2])

    def reference_correction(self, theta_hat, eta, v, ref, ref_next, ref_prev, Bp, lead, M=None):
        """The held command's correction (p,) for the reference-driven part of u_d(t_k + h).

        u_d holds the reference through the inertia term B⁺Φ(a, ·)θ̂, linear in a (every regressor here):
        B⁺(∂Φ/∂a)θ̂ a, with ∂Φ/∂a read off Φ̇ (:meth:`~.regressors.Regressor.phi_dot` with only ȧ nonzero).
        :func:`held_command` extrapolates u_d(t_k + h) from u̇_d,k and u̇_d,k−1 (AB2), which is exact to O(h³)
        only where u_d is smooth; the reference model's rate limiter has corners (ṙ jumps at a sample
        instant, so η_d⁗ and v_d⃛ jump), where the extrapolation misses O(h²) (position mode) or O(h³)
        (velocity mode) of u_d's increment and the ũ loop passes the spike on to T̂ (22)/(36). The reference
        model's next state is known exactly, so that part is replaced by its true value:

            corr = G [a_{k+1} − a_k − h(3ȧ_k − ȧ_{k−1})/2] − ℓ G [(ȧ_{k+1} − ȧ_k) − (ȧ_k − ȧ_{k−1})],

        G = B⁺(∂Φ/∂a)θ̂ at the current state (first sample: ȧ_{k−1} = ȧ_k, i.e. Euler, as the command).
        docs/notes/campaign-targets.md. ``M``: M̂ at this sample when the caller has it (used for a closed-form inertia).
        """
        J_inv = None if self.mode == "velocity" else self.vehicle.kinematics.J_inv(eta)
        a0, ad0 = self.reference_signal(ref, J_inv)
        a1, ad1 = self.reference_signal(ref_next, J_inv)
        adm = ad0 if ref_prev is None else self.reference_signal(ref_prev, J_inv)[1]
        step0, step1 = ad0 - adm, ad1 - ad0
        h = self.h
        miss = (a1 - a0) - (h * ad0 + (0.5 * h) * step0)     # exact increment − its AB2 extrapolation
        miss_rate = step1 - step0                            # and of the shifted target's ℓu̇_d
        reg = self.vehicle.regressor
        if reg.closed_form_inertia:                          # (∂Φ/∂a)θ̂ = M̂, given explicitly by the regressor
            if M is None:
                M = reg.inertia(theta_hat, v, eta)
            G_miss, G_rate = Bp @ (M @ miss), Bp @ (M @ miss_rate)
        else:
            z = np.zeros_like(v)
            G_miss = Bp @ (reg.phi_dot(a0, z, v, eta, miss, z, z, z) @ theta_hat)
            G_rate = Bp @ (reg.phi_dot(a0, z, v, eta, miss_rate, z, z, z) @ theta_hat)
        return G_miss - lead * G_rate

    def _velocity(self, theta_hat, eta, v, v_dot, ref, B, theta_bounds=None):
        veh, g = self.vehicle, self.gains
        v_d, v_d_dot, v_d_ddot = ref[0], ref[1], ref[2]
        v_t = v - v_d                                        # ṽ = v − v_d
        v_t_dot = v_dot - v_d_dot
        eta_dot = veh.kinematics.J(eta) @ v                  # (2)
        Phi = veh.regressor.phi(v_d_dot, v_d, v, eta)        # Φ(v̇_d, v_d, v, η)  (7)
        Phi_dot = veh.regressor.phi_dot(v_d_dot, v_d, v, eta, v_d_ddot, v_d_dot, v_dot, eta_dot)
        theta_dot = -g.Gamma @ (Phi.T @ v_t) if self.adaptive else self._zq   # (21)
        if self.adaptation_gain != 1.0 and self.adaptive:
            theta_dot = self.adaptation_gain * theta_dot    # Γ(t) = γΓ in (21)
        if theta_bounds is not None and self.adaptive:       # the rate θ̂ actually moves at (projection)
            theta_dot = project_rate(theta_hat, theta_dot, *theta_bounds)
        tau = Phi @ theta_hat - g.K @ v_t                    # Φθ̂ − K_v ṽ  (19)
        tau_dot = Phi_dot @ theta_hat + Phi @ theta_dot - g.K @ v_t_dot
        coupling = B.T @ v_t                                 # Bᵀ(v)ṽ  (20)
        return tau, tau_dot, coupling, v_t, np.zeros_like(v), theta_dot

    def _position(self, theta_hat, eta, v, v_dot, ref, B, theta_bounds=None):
        st = self._position_static(theta_hat, eta, v, ref, B, theta_bounds)
        tau_dot = self._position_rate(st, theta_hat, eta, v, v_dot, ref)
        return st["tau"], tau_dot, st["coupling"], st["s"], st["e"], st["theta_dot"]

    def _position_static(self, theta_hat, eta, v, ref, B, theta_bounds=None):
        """The position-mode quantities that do not depend on v̇ (kept for a second v̇, as the hold's
        :meth:`mean_acceleration_correction` needs: the same operations, so the same numbers).
        """
        veh, g = self.vehicle, self.gains
        kin, lam = veh.kinematics, g.lam
        eta_d, eta_d_dot, eta_d_ddot = ref[0], ref[1], ref[2]
        J = kin.J(eta)
        J_inv = kin.J_inv(eta)
        eta_dot = J @ v                                      # (2)
        J_dot = kin.J_dot(eta, eta_dot)
        e = kin.position_error(eta, eta_d)                   # η̃ = η − η_d
        e_dot = eta_dot - eta_d_dot
        eta_r_dot = eta_d_dot - lam * e                      # η̇_r = η̇_d − λη̃  (29)
        eta_r_ddot = eta_d_ddot - lam * e_dot
        s = eta_dot - eta_r_dot                              # s = η̇ − η̇_r  (28)–(29)
        v_r = J_inv @ eta_r_dot                              # (31)
        a_r = eta_r_ddot - J_dot @ v_r
        v_r_dot = J_inv @ a_r                                # (32), with J̇ J⁻¹ η̇_r = J̇ v_r
        J_inv_dot = -J_inv @ J_dot @ J_inv                   # d/dt J⁻¹
        Phi = veh.regressor.phi(v_r_dot, v_r, v, eta)        # Φ(v̇_r, v_r, v, η)  (30)
        Js = J_inv @ s                                       # J⁻¹(η)s
        theta_dot = -g.Gamma @ (Phi.T @ Js) if self.adaptive else self._zq   # (35)
        if self.adaptation_gain != 1.0 and self.adaptive:
            theta_dot = self.adaptation_gain * theta_dot    # Γ(t) = γΓ in (35)
        if theta_bounds is not None and self.adaptive:       # the rate θ̂ actually moves at (projection)
            theta_dot = project_rate(theta_hat, theta_dot, *theta_bounds)
        Ks = g.K @ s
        tau = Phi @ theta_hat - J.T @ Ks                     # Φθ̂ − Jᵀ K_η s  (33)
        coupling = B.T @ Js                                  # Bᵀ(v)J⁻¹(η)s  (34)
        return dict(J=J, J_inv=J_inv, eta_dot=eta_dot, J_dot=J_dot, e=e, eta_r_ddot=eta_r_ddot, s=s, v_r=v_r,
                    a_r=a_r, v_r_dot=v_r_dot, J_inv_dot=J_inv_dot, Phi=Phi, theta_dot=theta_dot, Ks=Ks, tau=tau,
                    coupling=coupling)

    def _position_rate(self, st, theta_hat, eta, v, v_dot, ref):
        """τ̇, the derivative of (33), from :meth:`_position_static`'s quantities and v̇."""
        veh, g = self.vehicle, self.gains
        kin, lam = veh.kinematics, g.lam
        eta_d_ddot, eta_d_dddot = ref[2], ref[3]
        J, J_inv, eta_dot, J_dot = st["J"], st["J_inv"], st["eta_dot"], st["J_dot"]
        v_r, v_r_dot, Phi, theta_dot, Ks = st["v_r"], st["v_r_dot"], st["Phi"], st["theta_dot"], st["Ks"]
        a_r, J_inv_dot, eta_r_ddot = st["a_r"], st["J_inv_dot"], st["eta_r_ddot"]
        eta_ddot = J_dot @ v + J @ v_dot                     # d/dt (2)
        first = st.get("rate_at")
        if first is None:
            J_ddot = kin.J_ddot(eta, eta_dot, eta_ddot)
            st["rate_at"] = (eta_ddot, J_ddot)               # kept for the hold's second v̇ (below)
        else:   # J̈ is affine in η̈: J̈(η̈) = J̈(η̈₀) + J̇(η, η̈ − η̈₀), J̇(η, w) = Σ_i ∂J/∂η_i w_i (exact)
            J_ddot = first[1] + kin.J_dot(eta, eta_ddot - first[0])
        e_ddot = eta_ddot - eta_d_ddot
        eta_r_dddot = eta_d_dddot - lam * e_ddot
        s_dot = eta_ddot - eta_r_ddot
        v_r_ddot = J_inv_dot @ a_r + J_inv @ (eta_r_dddot - J_ddot @ v_r - J_dot @ v_r_dot)  # d/dt (32)
        Phi_dot = veh.regressor.phi_dot(v_r_dot, v_r, v, eta, v_r_ddot, v_r_dot, v_dot, eta_dot)
        tau_dot = Phi_dot @ theta_hat + Phi @ theta_dot - J_dot.T @ Ks - J.T @ (g.K @ s_dot)
        return tau_dot
