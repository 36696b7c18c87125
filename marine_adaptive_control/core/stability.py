"""Stability bounds of the sampled (zero-order-hold) loop, for checking gains before they are used.

The laws are continuous-time; the controller samples them every h and holds u_c. Three discrete loops
can then go unstable where the continuous ones cannot (derivations: ``docs/theory/sampled-hold.md``):

1. **Actuator loop** (K_u). With u_c held over a sample, the first-order actuator (3) moves
   u_{k+1} = a u_k + (1 − a) u_c with a = e^{−h/T}. Linearised in ũ (u_d, ṽ frozen):

   * plain hold, u_c = u_k + w_k:           ũ_{k+1} = (1 − (1 − a) K_u) ũ_k,
     stable iff K_u < 2 / (1 − e^{−h/T})  (for every T in the box: at T_min);
   * hold correction (:func:`~.laws.held_command`, exact ZOH target):
     ũ_{k+1} = (1 − r (1 − e^{−K_u h/T̂})) ũ_k,   r = (1 − e^{−h/T}) / (1 − e^{−h/T̂}),
     stable iff r (1 − e^{−K_u h/T̂}) < 2. At T̂ = T (r = 1) this holds for every K_u > 0 and every
     h/T; the bound binds while T̂ is still far from T (r → T̂/T for h ≪ T), so it is checked for
     every T in [T_min, T_max] and every T̂ with T̂/T in [1/ρ, ρ] (``mismatch`` ρ, default 4: the
     range of initial estimates the controller is specified for).

   For a full K_u the same maps are evaluated as matrices (spectral radius), otherwise in closed form.
   The hold correction predicts u_d(t_k + h) by Adams–Bashforth from u̇_d,k and u̇_d,k−1; u̇_d holds
   −B⁺K M⁻¹B ũ (through the measured v̇), so that feed-forward closes a second, two-step loop on ũ of
   gain g = h λ_max(K)/M_min; z² − (E − 3g/2) z − g/2 is stable for g < (1 + E)/2, so g < 1/2 is
   required (keyword ``inertia_min``; K is K_v or K_η).
2. **Parameter adaptation** (Γ, (21)/(35)). A parameter error θ̃ accelerates the vehicle by
   M⁻¹Φθ̃, so over one sample ṽ grows by h M⁻¹Φθ̃ and the next Euler step of (21) changes θ̃ by
   −h² ΓΦᵀM⁻¹Φ θ̃. It must not overshoot: h² λ_max(ΓΦᵀM⁻¹Φ) ≤ 1, with M the smallest inertia and
   |Φ| the largest regressor the vehicle can meet (keywords ``inertia_min``, ``regressor_max``).
3. **Time-constant adaptation** (α, (22)/(36)). A time-constant error T̃ leaves ũ_{k+1} off by
   (h u̇_d/T) T̃, and the next step of (22) changes T̃ by −h α u̇_d ũ: the loop
   [ũ, T̃] has the characteristic polynomial z² − (1 + E)z + E + h²αu̇_d²/T (E = e^{−K_u h/T}),
   stable iff h² α u̇_d² / T < 1 − e^{−K_u h/T} for every T (keyword ``drive_rate_max`` = |u̇_d|max).

:func:`gain_violations` checks all three and returns one human-readable reason per violated bound.
Numpy only. A live gain check (the controller node) calls, with the run's
:class:`~.protection.ParameterBounds` ``b`` and reference model ``ref``::

    kw = envelope_kwargs(spec.regressor, mode, b.theta_lower, *ref.bounds(), lower, upper)
    reasons = gain_violations(gains, h, b.T_lower, b.T_upper, hold_correction=hold, **kw)
    # refuse the change, with the reasons, if reasons is not empty
"""

from __future__ import annotations

import numpy as np

from .linalg import expm

#: Default largest ratio T̂/T (and T/T̂) the actuator-loop bound must hold for.
DEFAULT_MISMATCH = 4.0
#: Number of log-spaced time constants checked in [T_min, T_max] (the box ends included).
GRID_POINTS = 61
#: Number of log-spaced ratios T̂/T checked in [1/ρ, ρ] (1 included).
RATIO_POINTS = 17


def _diag_or_none(K):
    K = np.atleast_2d(np.asarray(K, float))
    return np.diag(K).copy() if np.count_nonzero(K - np.diag(np.diag(K))) == 0 else None


def _grid(T_min, T_max, points):
    T_min, T_max = float(T_min), float(T_max)
    if T_max <= T_min:
        return np.array([T_min])
    return np.geomspace(T_min, T_max, points)


def actuator_multiplier(K_u, h, T, T_hat, *, hold_correction=True):
    """Spectral radius of the linearised one-sample actuator map ũ_k → ũ_{k+1} (see module doc).

    Args: K_u (p, p) gain (or scalar for p = 1); h sample time; T, T_hat (p,) true and estimated time
    constants. Returns a float; < 1 is stable.
    """
    K = np.atleast_2d(np.asarray(K_u, float))
    p = K.shape[0]
    T = np.broadcast_to(np.asarray(T, float), (p,))
    T_hat = np.broadcast_to(np.asarray(T_hat, float), (p,))
    one_minus_a = -np.expm1(-h / T)
    if not hold_correction:
        A = np.eye(p) - one_minus_a[:, None] * K
    else:
        r = one_minus_a / -np.expm1(-h / T_hat)
        E = expm(-h * K / T_hat[:, None])
        A = np.eye(p) - r[:, None] * (np.eye(p) - E)
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def _actuator_worst(K_u, h, T_min, T_max, hold_correction, mismatch):
    """(largest multiplier, T, T̂, actuator index or None) over the grid; closed form for diagonal K_u."""
    Ts = _grid(T_min, T_max, GRID_POINTS)
    ratios = np.geomspace(1.0 / mismatch, mismatch, RATIO_POINTS) if hold_correction else np.ones(1)
    T = np.repeat(Ts, ratios.size)
    T_hat = np.clip(T * np.tile(ratios, Ts.size), float(T_min), float(T_max))
    kd = _diag_or_none(K_u)
    if kd is not None:                                   # closed form per actuator (module doc, item 1)
        one_minus_a = -np.expm1(-h / T)[:, None]
        if hold_correction:
            r = one_minus_a / -np.expm1(-h / T_hat)[:, None]
            m = np.abs(1.0 - r * -np.expm1(-h * kd[None, :] / T_hat[:, None]))
        else:
            m = np.abs(1.0 - one_minus_a * kd[None, :])
        j, i = np.unravel_index(int(np.argmax(m)), m.shape)
        return float(m[j, i]), float(T[j]), float(T_hat[j]), int(i)
    p = np.atleast_2d(K_u).shape[0]
    worst = (-1.0, None, None, None)
    for Tj, Thj in zip(T, T_hat):
        m = actuator_multiplier(K_u, h, np.full(p, Tj), np.full(p, Thj), hold_correction=hold_correction)
        if m > worst[0]:
            worst = (m, float(Tj), float(Thj), None)
    return worst


def max_actuator_gain(h, T_min, T_max, *, hold_correction=True, mismatch=DEFAULT_MISMATCH) -> float:
    """Largest scalar K_u for which the actuator loop is stable over the box (inf if none binds).

    Plain hold: 2/(1 − e^{−h/T_min}). Hold correction: min over the grid of −(T̂/h) ln(1 − 2/r) where
    r > 2 (r ≤ 2 imposes no limit).
    """
    if not hold_correction:
        return float(2.0 / -np.expm1(-h / float(T_min)))
    Ts = _grid(T_min, T_max, GRID_POINTS)
    ratios = np.geomspace(1.0 / mismatch, mismatch, RATIO_POINTS)
    T = np.repeat(Ts, ratios.size)
    T_hat = np.clip(T * np.tile(ratios, Ts.size), float(T_min), float(T_max))
    r = -np.expm1(-h / T) / -np.expm1(-h / T_hat)
    big = r > 2.0
    if not np.any(big):
        return float("inf")
    return float(np.min(-(T_hat[big] / h) * np.log1p(-2.0 / r[big])))


def regressor_envelope(regressor, mode, rate_max, accel_max, lower=None, upper=None) -> np.ndarray:
    """|Φ| bound (n, q) over the reference's envelope, for the Γ check.

    Velocity mode: Φ(v̇_d, v_d, v = v_d) with |v̇_d| ≤ ``rate_max`` and v_d in [lower, upper]
    (± ``rate_max``·1 s where a bound is infinite is not meaningful: infinite bounds are an error).
    Position mode: Φ(v̇_r, v_r, v_r) with |v̇_r| ≤ ``accel_max``, |v_r| ≤ ``rate_max`` (the desired
    trajectory's rate and second-derivative bounds; the λη̃ part of (29) is neglected, small once tracking).
    Evaluated at every corner of the box (η = 0) and maximised elementwise.
    """
    n = regressor.n
    rate_max = np.broadcast_to(np.asarray(rate_max, float), (n,))
    accel_max = np.broadcast_to(np.asarray(accel_max, float), (n,))
    if mode == "velocity":
        a_b = rate_max
        lo = np.broadcast_to(np.asarray(-np.inf if lower is None else lower, float), (n,))
        hi = np.broadcast_to(np.asarray(np.inf if upper is None else upper, float), (n,))
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError("regressor_envelope: velocity mode needs finite set-point bounds")
    else:
        a_b, lo, hi = accel_max, -rate_max, rate_max
    out = np.zeros((n, regressor.q))
    corners = np.array(np.meshgrid(*([[-1.0, 1.0]] * n), *([[0.0, 1.0]] * n), indexing="ij")).reshape(2 * n, -1).T
    for c in corners:
        a = a_b * c[:n]
        b = lo + (hi - lo) * c[n:]
        out = np.maximum(out, np.abs(regressor.phi(a, b, b, np.zeros(n))))
    return out


def gain_violations(gains, h, T_min, T_max, *, hold_correction=True, mismatch=DEFAULT_MISMATCH,
                    inertia_min=None, regressor_max=None, drive_rate_max=None) -> list:
    """Reasons the sampled loop with these gains can go unstable; an empty list means none.

    Args:
        gains: :class:`~.laws.Gains` (K_u (p, p), Γ (q, q), α (p,) are used).
        h: sample time [s].
        T_min: lower end of the box of the actuator time constants (the projection bound of T̂), scalar or
            (p,) (its smallest entry is used).
        T_max: upper end of that box, scalar or (p,) (its largest entry is used).
        hold_correction: the law's hold correction (:func:`~.laws.held_command`) is on.
        mismatch: ρ, the largest T̂/T (and T/T̂) the actuator bound must hold for (hold correction only).
        inertia_min: smallest inertia, scalar, (n,) diagonal or (n, n) (its smallest eigenvalue is used):
            K check (hold correction) and, with ``regressor_max``, Γ check.
        regressor_max: |Φ| bound (n, q), e.g. :func:`regressor_envelope`. With ``inertia_min``: Γ check.
        drive_rate_max: |u̇_d| bound (p,) or scalar: α check.
    """
    h = float(h)
    T_min = float(np.min(T_min))
    T_max = float(np.max(T_max))
    if not (h > 0 and np.isfinite(h)):
        return [f"sample time h = {h!r} must be finite and > 0"]
    if not (0 < T_min <= T_max and np.isfinite(T_max)):
        return [f"time-constant box [{T_min:g}, {T_max:g}] s must be finite with 0 < T_min ≤ T_max"]
    out = []
    K_u = np.atleast_2d(np.asarray(gains.K_u, float))
    m, T, T_hat, i = _actuator_worst(K_u, h, T_min, T_max, hold_correction, float(mismatch))
    if not m < 1.0:
        which = "" if i is None else f"[{i}] = {K_u[i, i]:g}"
        if hold_correction:
            kmax = max_actuator_gain(h, T_min, T_max, hold_correction=True, mismatch=mismatch)
            out.append(f"K_u{which}: the sampled actuator loop (hold correction) is unstable at T = {T:.3g} s, "
                       f"T̂ = {T_hat:.3g} s (h = {h:g} s): |1 − r(1 − e^{{−K_u h/T̂}})| = {m:.3g} ≥ 1 with "
                       f"r = (1 − e^{{−h/T}})/(1 − e^{{−h/T̂}}); need K_u < {kmax:.4g} for T in "
                       f"[{T_min:g}, {T_max:g}] s and T̂/T in [1/{mismatch:g}, {mismatch:g}]")
        else:
            kmax = max_actuator_gain(h, T_min, T_max, hold_correction=False)
            out.append(f"K_u{which}: the sampled actuator loop (plain hold) is unstable at T = {T:.3g} s "
                       f"(h = {h:g} s): |1 − (1 − e^{{−h/T}}) K_u| = {m:.3g} ≥ 1; need "
                       f"K_u < 2/(1 − e^{{−h/T_min}}) = {kmax:.4g}")
    if inertia_min is not None:
        Mi = np.asarray(inertia_min, float)
        m_min = float(np.min(np.linalg.eigvalsh(Mi)) if Mi.ndim == 2 else np.min(Mi))
        k_max = float(np.max(np.linalg.eigvalsh(np.asarray(gains.K, float))))
        g = h * k_max / m_min
        if hold_correction and not g < 0.5:
            out.append(f"K: the feed-forward prediction of the hold correction is unstable: h λ_max(K)/M_min = "
                       f"{h:g} · {k_max:.4g} / {m_min:.4g} = {g:.3g} ≥ 1/2; need K < {0.5 * m_min / h:.4g}")
    if inertia_min is not None and regressor_max is not None:
        Phi = np.atleast_2d(np.abs(np.asarray(regressor_max, float)))
        P = Phi @ np.abs(np.asarray(gains.Gamma, float)) @ Phi.T
        lam = float(np.max(np.abs(np.linalg.eigvals(P))))
        ratio = h * h * lam / m_min
        if not ratio <= 1.0:
            out.append(f"Gamma: the Euler step of (21)/(35) overshoots: h² λ_max(|Φ|Γ|Φ|ᵀ)/M_min = "
                       f"{h:g}² · {lam:.4g} / {m_min:.4g} = {ratio:.3g} > 1 (|Φ|max = {Phi.tolist()}); "
                       f"need Γ ≤ {1.0 / ratio:.3g} × the given Γ")
    if drive_rate_max is not None:
        alpha = np.asarray(gains.alpha, float).reshape(-1)
        ud = np.broadcast_to(np.abs(np.asarray(drive_rate_max, float)), alpha.shape)
        ku = np.diag(K_u) if _diag_or_none(K_u) is not None else np.full(alpha.shape, np.min(np.linalg.eigvalsh(K_u)))
        Ts = _grid(T_min, T_max, GRID_POINTS)[:, None]
        lhs = h * h * alpha * ud * ud / Ts
        rhs = -np.expm1(-ku * h / Ts)
        j, i = np.unravel_index(int(np.argmax(lhs / rhs)), lhs.shape)
        if not lhs[j, i] < rhs[j, i]:
            out.append(f"alpha[{i}] = {alpha[i]:g}: the sampled time-constant adaptation (22)/(36) is unstable at "
                       f"T = {Ts[j, 0]:.3g} s: h²α|u̇_d|²/T = {lhs[j, i]:.3g} ≥ 1 − e^{{−K_u h/T}} = "
                       f"{rhs[j, i]:.3g} (|u̇_d|max = {ud[i]:g}); need α < {alpha[i] * rhs[j, i] / lhs[j, i]:.3g}")
    return out


#: Regressor parameter names that are a (scalar) inertia, for :func:`envelope_kwargs`.
INERTIA_PARAMETERS = ("m",)


def envelope_kwargs(regressor, mode, theta_min, rate_max, accel_max, lower=None, upper=None) -> dict:
    """The vehicle-bound keywords of :func:`gain_violations` from a run's settings-level numbers.

    Args: the vehicle's regressor; the law's mode; ``theta_min`` (q,) the projection box's lower bounds
    (the inertia bound is the lower bound of the parameter named in :data:`INERTIA_PARAMETERS`);
    ``rate_max``, ``accel_max`` (n,) the reference model's bounds (``ReferenceModel.bounds()``);
    ``lower``, ``upper`` (n,) the set-point clamps (velocity mode).
    Returns {} (only the actuator bound is then checked) when the vehicle has no scalar inertia
    parameter, its lower bound is not > 0, or the envelope is unbounded.
    """
    names = list(regressor.names)
    idx = [names.index(k) for k in INERTIA_PARAMETERS if k in names]
    theta_min = np.broadcast_to(np.asarray(theta_min, float), (len(names),))
    if not idx or not theta_min[idx[0]] > 0:
        return {}
    try:
        env = regressor_envelope(regressor, mode, rate_max, accel_max, lower, upper)
    except ValueError:
        return {}
    return {"inertia_min": float(theta_min[idx[0]]), "regressor_max": env}
