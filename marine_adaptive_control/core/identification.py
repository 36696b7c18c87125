"""Identification from a recorded run: the adaptive law's parameter updates driven by measured signals,
with no control in the loop.

The controller adapts θ̂ with θ̂̇ = −Γ Φᵀ e ((21)/(35); e = ṽ or J⁻¹s, a tracking error) and T̂ with
T̂̇ = −α ũ u̇_d ((22)/(36)). Over a log there is no reference to track, so the same laws are driven by
the *equation errors* of the two models the controller rests on, evaluated on the recorded samples:

    vehicle (1), (7):   ε_k = Φ(v̇_k, v_k, v_k, η_k) θ̂ − B(v_k) u_k                  (n,)
    actuator (3):       δ_k = T̂ (u_{k+1} − u_k)/h − (u_c,k − (u_k + u_{k+1})/2)     (p,)

(the actuator error is (3) integrated over one held sample with the trapezoidal rule: with u_c held,
u_{k+1} = e^{−h/T}u_k + (1 − e^{−h/T})u_c,k, so its zero is T̂ = h(1/ρ − 1/2), ρ = 1 − e^{−h/T}, i.e.
T(1 + h²/(12T²) + …), 0.3 % high for h/T = 0.2; the reported T̂ inverts that map exactly,
:func:`exact_time_constant`), and the update laws are those of the controller in their
least-squares form — Γ and α replaced by the covariance of the data seen so far:

    θ̂_{k+1} = θ̂_k − P_k Φ_kᵀ (I + Φ_k P_k Φ_kᵀ)⁻¹ ε_k,   P_{k+1} = (P_k − P_k Φ_kᵀ(I + Φ_k P_k Φ_kᵀ)⁻¹Φ_k P_k)/λ_f
    T̂_{i,k+1} = T̂_{i,k} − p_i r_i δ_i / (1 + p_i r_i²),       p_i ← p_i / (1 + p_i r_i²) / λ_f,  r_i = Δu_i/h

(recursive least squares, the discrete exact form of θ̂̇ = −PΦᵀε, Ṗ = −PΦᵀΦP; λ_f ≤ 1 forgetting).
Least squares rather than a fixed Γ because a log is finite: with P(0) large the estimate after the
last sample is the batch least-squares fit of the whole log, whatever the scale of each parameter
(m ~ 20 kg against I ~ 0.5 kg m²), which a fixed gradient gain Γ would need tuning per vehicle for.

Samples an actuator spends at a limit (|Δu| ≥ 0.9 ṙ_max h, or a command at the magnitude limit the
plant clips) violate (3) and are skipped for that actuator, and so are steps longer than 1.5 times
the median step (samples were lost there, the held command is unknown). Numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import validation
from .vehicles import VehicleSpec

#: Default initial covariance scale: P(0) = diag((c·max(|θ̂(0)|, 1))²) with this c.
INITIAL_COVARIANCE_SCALE = 100.0
RATE_LIMIT_FRACTION = 0.9


@dataclass
class IdentificationResult:
    """On-line estimates per sample and the final fit.

    t (N,); theta_hat (N, q), T_hat (N, p): estimates *before* sample k is used;
    theta_final (q,), T_final (p,): after the last sample; residual_rms (n,) of ε and (p,) of δ at the
    final estimates; actuator_samples_used (p,); contribution_rms (q,): the rms over the log of the
    generalised force each parameter accounts for, ‖Φ_{:,j}‖ max(|θ̂_j|, |θ̂_j(0)|) [N or N·m] — how much
    the log excites it (a parameter whose term stays far below the others' is not identified by this run).
    """

    t: np.ndarray
    theta_hat: np.ndarray
    T_hat: np.ndarray
    theta_final: np.ndarray
    T_final: np.ndarray
    vehicle_residual_rms: np.ndarray
    actuator_residual_rms: np.ndarray
    actuator_samples_used: np.ndarray
    contribution_rms: np.ndarray


def exact_time_constant(T_trap, h):
    """The lag T whose held-sample response the trapezoidal estimate T_trap = h(1/ρ − 1/2) fits:
    ρ = h / (T_trap + h/2), T = −h / ln(1 − ρ) (exact for a first-order lag under a zero-order hold).
    """
    rho = h / (np.maximum(T_trap, 0.0) + 0.5 * h)
    return -h / np.log1p(-np.minimum(rho, 1.0 - 1e-12))


def identify(spec: VehicleSpec, t, eta, v, v_dot, u, u_c, theta0, T0, *, forgetting=1.0,
             covariance_scale=INITIAL_COVARIANCE_SCALE, u_min=None, u_max=None, rate_max=None) -> IdentificationResult:
    """Run the estimator of the module docstring over recorded samples.

    Args:
        spec: the vehicle (Φ, J, B).
        t: (N,) sample times [s], increasing; the actuator update uses each step's own h_k.
        eta: (N, n) pose at t_k.
        v: (N, n) body velocity at t_k.
        v_dot: (N, n) body acceleration at t_k.
        u: (N, p) actuator state (feedback) at t_k.
        u_c: (N, p) command held over [t_k, t_{k+1}).
        theta0: (q,) initial θ̂ (e.g. the datasheet).
        T0: (p,) initial T̂, each > 0.
        forgetting: λ_f ∈ (0, 1]; 1 = no forgetting.
        covariance_scale: c of :data:`INITIAL_COVARIANCE_SCALE`.
        u_min: (p,) actuator lower limits (samples commanded there violate (3) and are skipped); None: none.
        u_max: (p,) upper limits, likewise.
        rate_max: (p,) rate limits (a step moving at ≥ 90 % of it is skipped); None: none.

    Raises:
        ValueError (a :class:`~.errors.CoreError`): wrong shapes, non-finite values, fewer than 3
        samples, times not increasing, a bad ``forgetting``.
    """
    n, p, q = spec.n, spec.p, spec.regressor.q
    t = np.asarray(t, float).reshape(-1)
    N = t.size
    if N < 3:
        raise validation.ShapeError(f"identification needs at least 3 samples, got {N}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise validation.ShapeError("sample times must be finite and strictly increasing")
    arrays = {}
    for name, arr, width in (("eta", eta, n), ("v", v, n), ("v_dot", v_dot, n), ("u", u, p), ("u_c", u_c, p)):
        a = np.asarray(arr, float)
        if a.shape != (N, width):
            raise validation.ShapeError(f"{name}: expected shape ({N}, {width}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise validation.ShapeError(f"{name}: non-finite values")
        arrays[name] = a
    if not 0.0 < float(forgetting) <= 1.0:
        raise validation.ShapeError(f"forgetting must be in (0, 1], got {forgetting!r}")
    theta = validation.vector(theta0, q, "theta0").copy()
    T_hat = validation.positive_vector(T0, p, "T0").copy()
    lam = float(forgetting)
    P = np.diag((covariance_scale * np.maximum(np.abs(theta), 1.0)) ** 2)
    pT = (covariance_scale * np.maximum(T_hat, 1e-3)) ** 2
    eta, v, v_dot, u, u_c = (arrays[k] for k in ("eta", "v", "v_dot", "u", "u_c"))
    lo = np.full(p, -np.inf) if u_min is None else np.asarray(u_min, float)
    hi = np.full(p, np.inf) if u_max is None else np.asarray(u_max, float)
    rate = np.full(p, np.inf) if rate_max is None else np.asarray(rate_max, float)
    reg = spec.regressor
    I_n = np.eye(n)
    th_log, T_log = np.empty((N, q)), np.empty((N, p))
    used = np.zeros(p, int)
    h_gap = 1.5 * float(np.median(np.diff(t)))     # a longer step lost samples: its held command is unknown
    for k in range(N):
        th_log[k], T_log[k] = theta, T_hat
        Phi = reg.phi(v_dot[k], v[k], v[k], eta[k])                 # Φ(v̇, v, v, η)  (7)
        eps = Phi @ theta - spec.input_matrix(v[k]) @ u[k]          # equation error of (1)
        PPhiT = P @ Phi.T
        G = PPhiT @ np.linalg.inv(I_n + Phi @ PPhiT)                # least-squares gain
        theta = theta - G @ eps                                     # θ̂̇ = −PΦᵀε  (the form of (21)/(35))
        P = (P - G @ PPhiT.T) / lam
        P = 0.5 * (P + P.T)
        if k + 1 < N:
            h = t[k + 1] - t[k]
            du = u[k + 1] - u[k]
            r = du / h                                              # regressor u̇ of (3)
            ok = (np.abs(du) < RATE_LIMIT_FRACTION * rate * h) & (u_c[k] > lo) & (u_c[k] < hi) & (h < h_gap)
            delta = T_hat * r - (u_c[k] - 0.5 * (u[k] + u[k + 1]))  # equation error of (3)
            gain = pT * r / (1.0 + pT * r * r)
            T_hat = np.where(ok, T_hat - gain * delta, T_hat)       # T̂̇ = −p u̇ δ  (the form of (22)/(36))
            pT = np.where(ok, pT / (1.0 + pT * r * r) / lam, pT)
            used += ok
    T_hat = exact_time_constant(T_hat, float(np.median(np.diff(t))))
    T_log = exact_time_constant(T_log, float(np.median(np.diff(t))))
    Phis = np.array([reg.phi(v_dot[k], v[k], v[k], eta[k]) for k in range(N)])     # (N, n, q)
    res_v = Phis @ theta - np.array([spec.input_matrix(v[k]) @ u[k] for k in range(N)])
    scale = np.maximum(np.abs(theta), np.abs(np.asarray(theta0, float)))     # a zero truth still has a size
    contribution = np.sqrt(np.mean(np.sum(Phis ** 2, axis=1), axis=0)) * scale
    h = np.diff(t)[:, None]
    res_u = T_hat * np.diff(u, axis=0) / h - (u_c[:-1] - 0.5 * (u[:-1] + u[1:]))
    return IdentificationResult(t, th_log, T_log, theta, T_hat, np.sqrt(np.mean(res_v ** 2, axis=0)),
                                np.sqrt(np.mean(res_u ** 2, axis=0)), used, contribution)
