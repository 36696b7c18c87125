"""Commissioning arithmetic: gains, reference model, excitation program and projection box of a scalar
vehicle from its rough model (numpy only; the rules and why: ``docs/theory/commissioning.md``).

A scalar vehicle here is m ẋ + D(x) = u with one actuator T u̇ + u = u_c:

* ``position`` mode (the Nomoto ship, (44)-(45)): x = ψ̇ = r, D = d r, set-points are headings;
* ``velocity`` mode (the ROV surge, (40)-(41)): x = v, D = d₀|v|v, set-points are speeds.

:func:`derive` takes a :class:`RoughModel` (rough values with the factor f each may be off by, the
actuator's limits, the sample time, the set-point program's size) and returns a :class:`Design`: every
number the controller's parameter file needs, with the intermediate quantities that justify them. Each
rule is one line below, with its constant named at module level. :func:`derive` raises
:class:`CommissioningError` with the reason when no design fits (e.g. the limits cannot hold the
set-point range for the worst vehicle in the stated uncertainty).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .laws import Gains
from .protection import ParameterBounds
from .reference import ACCEL_BOUND_FACTOR_ZETA1, ReferenceModel
from .regressors import NomotoRegressor, RovSurgeRegressor
from .stability import envelope_kwargs, gain_violations, max_actuator_gain

#: Share of the actuator's magnitude and rate the rough model may need, worst case over the stated box.
COMMAND_FRACTION = 0.6
#: Share of the magnitude the steady drag at the program's top speed may take (velocity mode), worst case.
STEADY_FRACTION = 0.4
#: Closed-loop rate of the tracking error s (or ṽ) as a multiple of the vehicle's own rate 1/τ_v.
BANDWIDTH_PER_VEHICLE_RATE = 3.0
#: Largest ω_b h (at least 1/0.2 ≈ 5 samples per closed-loop time constant).
BANDWIDTH_SAMPLE_PRODUCT = 0.2
#: Largest h K/M_min (the sampled bound, core/stability.py, is 1/2).
FEEDFORWARD_FRACTION = 0.25
#: Actuator-loop rate K_u/T at the slowest actuator in the box, as a multiple of ω_b.
ACTUATOR_SPEEDUP = 4.0
#: Share of the sampled actuator-loop bound K_u may use.
ACTUATOR_BOUND_FRACTION = 0.5
#: λ of (28) as a fraction of ω_b (position mode).
LAMBDA_FRACTION = 0.5
#: The projection box is the stated uncertainty widened by this factor on each side.
BOX_MARGIN = 1.5
#: Slowest adaptation mode's time constant as a multiple of the rough τ_v.
ADAPTATION_TIME_PER_TAU = 2.0
#: The fastest adaptation mode must stay this many times slower than ω_b.
ADAPTATION_SEPARATION = 2.0
#: α is sized for the drive rate u̇_d of the vehicle (m/f^x, d/f^x), x this exponent: u̇_d follows the estimates
#: to the truth, so α⟨u̇_d²⟩/K_u is f^{2x} slower on a vehicle lighter by f than the rough one (x = 0: the rough
#: vehicle, x = 1: the lightest in the box).
DRIVE_DESIGN_FACTOR = 1.0
#: Share of the sampled Euler-step bounds on Γ and α the design may use.
EULER_FRACTION = 0.5
#: Length of a set-point segment after its ramp, in 1/ω_ref (the 3rd-order filter's step is within 6 % at 6/ω:
#: the next step starts as the last one settles, so the gate is open most of the program).
SETTLE_PER_OMEGA = 6.0
#: Excitation gate κ (fraction of the reference's rate/acceleration bounds).
EXCITATION_THRESHOLD = 0.01
#: Run length of the written file, in rough τ_v (at least three program periods).
DURATION_PER_TAU = 30.0
#: Velocity-mode program: set-points as fractions of [v_low, v_top], in order.
SPEED_PROGRAM = (0.0, 0.75, 0.25, 1.0)
#: Velocity-mode program: the lowest speed as a fraction of the top speed.
SPEED_LOW_FRACTION = 0.2


def jerk_bound_factor() -> float:
    """c₂ of |x⃛| ≤ c₂ ω² rate_limit for the ζ = 1 reference filter (``core/reference.py``).

    The filter's impulse response h = ω³t²e^{−ωt}/2 has h'' = (ω³/2)(x² − 4x + 2)e^{−x}, x = ωt, whose
    antiderivative in x is F = −x(x − 2)e^{−x}; ∫|h''|dt = (ω²/2)(|F(x₁)| + |F(x₂) − F(x₁)| + |F(x₂)|) at the
    roots x₁,₂ = 2 ∓ √2, which is ω² (F(x₁) − F(x₂)).
    """
    x1, x2 = 2.0 - math.sqrt(2.0), 2.0 + math.sqrt(2.0)
    F = lambda x: -x * (x - 2.0) * math.exp(-x)   # noqa: E731
    return F(x1) - F(x2)


ACCEL_FACTOR = ACCEL_BOUND_FACTOR_ZETA1
JERK_FACTOR = jerk_bound_factor()


class CommissioningError(ValueError):
    """No design fits the description; the message says which rule failed and by how much."""


@dataclass(frozen=True)
class Rough:
    """A rough value and the factor f ≥ 1 it may be off by (the truth lies in [value/f, value·f])."""

    value: float
    factor: float

    @property
    def low(self) -> float:
        return self.value / self.factor

    @property
    def high(self) -> float:
        return self.value * self.factor


@dataclass(frozen=True)
class RoughModel:
    """What :func:`derive` needs (units: the vessel's; angles in rad).

    Attributes:
        mode: ``position`` (x = ψ̇, linear damping d) or ``velocity`` (x = v, quadratic damping d₀|v|v).
        inertia: m (kg, or kg m² for yaw in the ship's moment units) and its factor.
        damping: d (linear) or d₀ (quadratic) and its factor.
        time_constant: the actuator's T [s] and its factor.
        u_min, u_max: actuator magnitude limits; rate_max: |u̇| limit [units/s].
        sample_time: h [s].
        lower, upper: set-point clamps (position: heading range; velocity: speed range, lower ≥ 0).
        step: position mode: the heading step of the program [rad] (0: not used).
        nominal_speed: velocity mode: the speed the damping is linearised at for τ_v (None: the program's mid speed).
        bandwidth: desired ω_b [rad/s] (None: from the rules).
        angular: the set-point is an angle (taken the short way).
    """

    mode: str
    inertia: Rough
    damping: Rough
    time_constant: Rough
    u_min: float
    u_max: float
    rate_max: float
    sample_time: float
    lower: float
    upper: float
    step: float = 0.0
    nominal_speed: float | None = None
    bandwidth: float | None = None
    angular: bool = False


@dataclass(frozen=True)
class Design:
    """The derived numbers (see :func:`derive`); ``notes`` states each rule with its numbers."""

    tau_v: float
    damping_linear: float
    bandwidth: float
    k: float
    k_u: float
    lam: float
    gamma: tuple
    alpha: float
    omega_ref: float
    rate_limit: float
    accel_bound: float
    jerk_bound: float
    worst_command: float
    worst_rate: float
    theta_min: tuple
    theta_max: tuple
    T_min: float
    T_max: float
    schedule_times: tuple
    schedule_values: tuple
    repeat_period: float
    duration_s: float
    excitation_threshold: float
    setpoint_upper: float
    regressor_rms: tuple
    drive_rate_rms: float
    adaptation_time: float
    excitation_duty: float
    notes: tuple


def _program(model: RoughModel, top: float):
    """(set-point values, largest step) of the excitation program."""
    if model.mode == "position":
        a = model.step
        return (a, 0.0, -a, 0.0), a
    low = max(model.lower, SPEED_LOW_FRACTION * top)
    vals = tuple(low + f * (top - low) for f in SPEED_PROGRAM)
    return vals, top - low


def ramp_response(w, t):
    """(x, ẋ, ẍ, x⃛) of the ζ = 1 reference filter (s + ω)³ at times ``t`` (array) for a unit-slope ramp of its
    set-point starting at t = 0 from rest (zero before): with y = ωt,
    x = (y − 3 + e^{−y}(3 + 2y + y²/2))/ω, ẋ = 1 − e^{−y}(1 + y + y²/2), ẍ = ω e^{−y} y²/2,
    x⃛ = ω² e^{−y}(y − y²/2).
    """
    y = np.maximum(w * np.asarray(t, float), 0.0)
    e = np.exp(-y)
    on = np.asarray(t) > 0
    return (np.where(on, (y - 3.0 + e * (3.0 + 2.0 * y + 0.5 * y * y)) / w, 0.0),
            np.where(on, 1.0 - e * (1.0 + y + 0.5 * y * y), 0.0),
            np.where(on, w * e * 0.5 * y * y, 0.0),
            np.where(on, w * w * e * (y - 0.5 * y * y), 0.0))


#: Points of the time grid a transition of the program is evaluated on.
TRANSITION_POINTS = 1500


def transition(w, r, start, target):
    """(x, ẋ, ẍ, x⃛) arrays of the reference from rest at ``start`` to ``target`` (rate limit ``r``, ω ``w``),
    by superposing two ramps (the rate limiter's start and end) through :func:`ramp_response`.
    """
    delta = target - start
    tau = abs(delta) / r
    t = np.linspace(0.0, tau + SETTLE_PER_OMEGA / w, TRANSITION_POINTS)
    a, b = ramp_response(w, t), ramp_response(w, t - tau)
    sgn = math.copysign(r, delta)
    return tuple((start if i == 0 else 0.0) + sgn * (ai - bi) for i, (ai, bi) in enumerate(zip(a, b)))


def required(mode, m, d, T, traj):
    """(u_d, u̇_d, u_d + T u̇_d) of the model (m, d, T) along a reference trajectory (x, ẋ, ẍ, x⃛): position mode
    u_d = m ẍ + d ẋ (x a heading); velocity mode u_d = m ẋ + d|x|x (x a speed).
    """
    x, xd, xdd, xddd = traj
    if mode == "position":
        ud, udot = m * xdd + d * xd, m * xddd + d * xdd
    else:
        ud, udot = m * xd + d * np.abs(x) * x, m * xdd + 2.0 * d * np.abs(x) * xd
    return ud, udot, ud + T * udot


def worst_case(model, w, r, transitions):
    """(largest u_c, smallest u_c, largest |u̇_d|) the models at the corners of the stated box need along the
    program's transitions (each from rest): the commanded u_c = u_d + T u̇_d of (20)/(34) with θ̂ and T̂ right.
    """
    hi, lo, rate = -np.inf, np.inf, 0.0
    for start, target in transitions:
        traj = transition(w, r, start, target)
        for m in (model.inertia.low, model.inertia.high):
            for d in (model.damping.low, model.damping.high):
                for T in (model.time_constant.low, model.time_constant.high):
                    _, udot, uc = required(model.mode, m, d, T, traj)
                    hi, lo = max(hi, float(np.max(uc))), min(lo, float(np.min(uc)))
                    rate = max(rate, float(np.max(np.abs(udot))))
    return hi, lo, rate


def size_reference(model, wb, values):
    """(ω, rate limit, worst u_c max, min, worst |u̇_d|, segment length) of the fastest program whose every
    transition keeps the worst-case command within :data:`COMMAND_FRACTION` of the limits (grid over ω ≤ ω_b,
    the largest rate limit for each ω by bisection).
    """
    transitions = list(zip(values, values[1:] + values[:1]))
    step = max(abs(b - a) for a, b in transitions)
    umax, umin, rmax = (COMMAND_FRACTION * model.u_max, COMMAND_FRACTION * model.u_min,
                        COMMAND_FRACTION * model.rate_max)

    def fits(w, r):
        hi, lo, rate = worst_case(model, w, r, transitions)
        return hi <= umax and lo >= umin and rate <= rmax

    best = None
    for w in np.geomspace(wb / 100.0, wb, REFERENCE_OMEGAS):
        w = float(w)
        lo_r, hi_r = 0.0, step * w          # a ramp faster than the filter adds nothing
        if fits(w, hi_r):
            r = hi_r
        else:
            for _ in range(BISECTIONS):
                mid = 0.5 * (lo_r + hi_r)
                lo_r, hi_r = (mid, hi_r) if fits(w, mid) else (lo_r, mid)
            r = lo_r
        if r <= 0:
            continue
        t_seg = step / r + SETTLE_PER_OMEGA / w
        if best is None or t_seg < best[0]:
            best = (t_seg, w, r)
    if best is None:
        hi, lo, _ = worst_case(model, wb / 100.0, 1e-12 * step, transitions)
        raise CommissioningError(f"no reference keeps the worst-case command within {COMMAND_FRACTION:g} of the limits "
                                 f"[{model.u_min:g}, {model.u_max:g}] (at rest the program needs "
                                 f"[{lo:.4g}, {hi:.4g}]): "
                                 "lower the set-point range or widen the limits")
    _, w, r = best
    hi, lo, rate = worst_case(model, w, r, transitions)
    return w, r, hi, lo, rate


#: Candidate reference frequencies (log-spaced in [ω_b/100, ω_b]) and bisection steps of the rate limit.
REFERENCE_OMEGAS = 41
BISECTIONS = 30


def _program_statistics(model, omega, rate, times, values, period, kappa, m, d):
    """Mean over one program period (the second, periodic one) of gate·ΦᵀΦ (2, 2) and gate·u̇_d² of the rough
    model along the reference, and the gate's duty; the reference as :class:`~.reference.ReferenceModel` makes it.
    """
    h = model.sample_time
    ref = ReferenceModel(1, omega, 1.0, rate, model.lower, model.upper, h, angular=[model.angular],
                         x0=[0.0])
    acc_bound = ACCEL_FACTOR * omega * rate
    n = int(round(period / h))
    G = np.zeros((2, 2))
    ud2 = 0.0
    duty = 0
    times = np.asarray(times)
    for k in range(2 * n):
        t = k * h
        tt = t % period
        sp = values[int(np.searchsorted(times, tt, side="right")) - 1]
        x, xd, xdd, xddd = (float(a[0]) for a in ref.outputs())
        if k >= n:
            gate = max(abs(xd) / rate, abs(xdd) / acc_bound) > kappa
            if gate:
                if model.mode == "position":       # Φ = [v̇_r, v_r] ≈ [ψ̈_d, ψ̇_d], u̇_d = m ψ⃛_d + d ψ̈_d
                    phi = np.array([xdd, xd])
                    udot = m * xddd + d * xdd
                else:                              # Φ = [v̇_d, |v_d| v_d], u̇_d = m v̈_d + 2 d₀|v_d| v̇_d
                    phi = np.array([xd, abs(x) * x])
                    udot = m * xdd + 2.0 * d * abs(x) * xd
                G += np.outer(phi, phi)
                ud2 += udot * udot
                duty += 1
        ref.advance(np.array([sp]))
    return G / n, ud2 / n, duty / n


def derive(model: RoughModel) -> Design:
    """The commissioning design of ``model`` (rules: module constants and ``docs/theory/commissioning.md``).

    Raises:
        CommissioningError: no design fits; the message names the rule.
    """
    notes = []
    h = model.sample_time
    m, d, T = model.inertia.value, model.damping.value, model.time_constant.value
    for name, r in (("inertia", model.inertia), ("damping", model.damping), ("time constant", model.time_constant)):
        if not (r.value > 0 and math.isfinite(r.value) and r.factor >= 1 and math.isfinite(r.factor)):
            raise CommissioningError(f"{name}: need a value > 0 and a factor ≥ 1, got {r.value!r} × {r.factor!r}")
    if not (model.u_max > 0 > model.u_min):
        raise CommissioningError(f"actuator limits [{model.u_min:g}, {model.u_max:g}]: need u_min < 0 < u_max "
                                 "(both directions, for steps up and down)")
    # -- the program's size and the vehicle's time scale
    if model.mode == "position":
        if not model.step > 0:
            raise CommissioningError("setpoints.step: a heading step > 0 is needed for the excitation program")
        top = 0.0
        d_lin = d
    else:
        top_reach = math.sqrt(STEADY_FRACTION * model.u_max / model.damping.high)
        top = min(model.upper, top_reach)
        if not top > 0:
            raise CommissioningError(f"setpoints: the speed range [{model.lower:g}, {model.upper:g}] has no "
                                     "positive speed")
        if top <= model.lower:
            raise CommissioningError(
                f"setpoints.lower = {model.lower:g}: above the top speed the thrust can hold for the worst damping in "
                f"the box, √({STEADY_FRACTION:g} u_max / d₀·f) = {top_reach:.4g}")
        notes.append(f"top speed {top:.4g} (the steady drag of the worst d₀ = {model.damping.high:.4g} at it is "
                     f"≤ {STEADY_FRACTION:g} u_max)")
    values, step = _program(model, top)
    if model.mode == "velocity":
        v_n = model.nominal_speed if model.nominal_speed else 0.5 * (min(values) + max(values))
        d_lin = 2.0 * d * v_n
        notes.append(f"linearised damping 2 d₀ v_n = {d_lin:.4g} at v_n = {v_n:.4g}")
    tau_v = m / d_lin
    # -- loop gains (docs/theory/commissioning.md, "Loop gains"): ω_b from the vehicle, capped by the sample rate
    # and the feed-forward bound
    m_min = model.inertia.low / BOX_MARGIN
    caps = {"3/τ_v": BANDWIDTH_PER_VEHICLE_RATE / tau_v, "sample rate": BANDWIDTH_SAMPLE_PRODUCT / h,
            "feed-forward bound": (FEEDFORWARD_FRACTION * m_min / h + d_lin) / m}
    if model.bandwidth:
        caps["desired"] = float(model.bandwidth)
    which = min(caps, key=caps.get)
    wb = caps[which]
    k = max(m * wb - d_lin, 0.0)                          # K_η (33) / K_v (19): m ω_b = d + K
    notes.append(f"ω_b = {wb:.4g} rad/s ({which}; τ_v = m/d = {tau_v:.4g} s); K = m ω_b − d = {k:.4g}")
    T_hi = model.time_constant.high
    T_min, T_max = model.time_constant.low / BOX_MARGIN, T_hi * BOX_MARGIN
    ku_bound = max_actuator_gain(h, T_min, T_max, hold_correction=True,
                                 mismatch=max(model.time_constant.factor * BOX_MARGIN, 4.0))
    k_u = min(ACTUATOR_SPEEDUP * wb * T_hi, ACTUATOR_BOUND_FRACTION * ku_bound)   # K_u (20)/(34)
    notes.append(f"K_u = {ACTUATOR_SPEEDUP:g} ω_b T·f = {k_u:.4g} (actuator loop ≥ {k_u / T_hi:.4g} rad/s at "
                 f"T = {T_hi:.4g} s; sampled bound {ku_bound:.4g})")
    lam = LAMBDA_FRACTION * wb                             # λ (28)
    # -- reference (docs/theory/commissioning.md, "The reference model and the actuator budget"): the fastest
    # program whose worst-case command stays within the fractions
    w_ref, r_ref, worst_hi, worst_lo, worst_rate = size_reference(model, wb, list(values))
    acc, jerk = ACCEL_FACTOR * w_ref * r_ref, JERK_FACTOR * w_ref * w_ref * r_ref
    worst_cmd = max(worst_hi, -worst_lo)
    notes.append(f"reference ω = {w_ref:.4g} rad/s, rate limit {r_ref:.4g} (|ẍ_d| ≤ {acc:.4g}, |x⃛_d| ≤ {jerk:.4g}): "
                 f"worst-case u_c in [{worst_lo:.4g}, {worst_hi:.4g}] within {COMMAND_FRACTION:g} × "
                 f"[{model.u_min:.4g}, {model.u_max:.4g}], |u̇_d| ≤ {worst_rate:.4g} within {COMMAND_FRACTION:g} × "
                 f"{model.rate_max:.4g}")
    seg = math.ceil(step / r_ref + SETTLE_PER_OMEGA / w_ref)
    times = tuple(float(i * seg) for i in range(len(values)))
    period = float(len(values) * seg)
    # -- adaptation gains from the regressor the program produces (docs/theory/commissioning.md, "Adaptation gains")
    G, _, duty = _program_statistics(model, w_ref, r_ref, times, values, period, EXCITATION_THRESHOLD, m, d)
    light = DRIVE_DESIGN_FACTOR                           # u̇_d of a vehicle lighter than the rough one (see below)
    _, ud2, _ = _program_statistics(model, w_ref, r_ref, times, values, period, EXCITATION_THRESHOLD,
                                    m / model.inertia.factor ** light, d / model.damping.factor ** light)
    if not (G[0, 0] > 0 and G[1, 1] > 0 and ud2 > 0):
        raise CommissioningError("the excitation program leaves a regressor column at zero")
    Dn = np.sqrt(np.diag(G))
    C = G / np.outer(Dn, Dn)
    lam_c = np.linalg.eigvalsh(C)
    tau_a = max(ADAPTATION_TIME_PER_TAU * tau_v, ADAPTATION_SEPARATION * lam_c[-1] / (lam_c[0] * wb))
    c = m * wb / (tau_a * lam_c[0])                       # slowest mode of Γ⟨ΦᵀΦ⟩/(m ω_b) at 1/τ_a
    gamma = c / np.diag(G)                                 # Γ (21)/(35)
    alpha = k_u / (tau_a * ud2)                            # α (22)/(36): rate α⟨u̇_d²⟩/K_u = 1/τ_a
    notes.append(f"adaptation time τ_a = {tau_a:.4g} s; Γ = {np.array2string(gamma, precision=4)}, α = {alpha:.4g} "
                 f"(RMS Φ = {np.array2string(Dn, precision=4)}, RMS u̇_d = {math.sqrt(ud2):.4g}, gate open "
                 f"{100 * duty:.0f} % of the program, correlation eigenvalues {np.array2string(lam_c, precision=3)})")
    # -- box (docs/theory/commissioning.md, "The projection box")
    theta_min = (model.inertia.low / BOX_MARGIN, model.damping.low / BOX_MARGIN)
    theta_max = (model.inertia.high * BOX_MARGIN, model.damping.high * BOX_MARGIN)
    # -- sampled-loop check (core/stability.py; docs/theory/commissioning.md, "The sampled-loop check"), with the
    # Euler steps scaled into their bounds first
    bounds = ParameterBounds.make(2, 1, list(theta_min), list(theta_max), [T_min], [T_max])
    lower = model.lower if model.mode == "velocity" else None
    upper = top if model.mode == "velocity" else None
    regressor = NomotoRegressor() if model.mode == "position" else RovSurgeRegressor()
    kw = envelope_kwargs(regressor, model.mode, bounds.theta_lower, [r_ref], [acc],
                         None if lower is None else [lower], None if upper is None else [upper])
    transitions = list(zip(values, values[1:] + values[:1]))
    drive = max(float(np.max(np.abs(required(model.mode, m, d, T, transition(w_ref, r_ref, a, b))[1])))
                for a, b in transitions)                  # |u̇_d| of the rough model along the program
    mismatch = max(model.time_constant.factor * BOX_MARGIN, 4.0)

    def gains_of(g, a):
        return Gains.make(1, 1, 2, np.diag([k]), np.diag([k_u]), np.diag(g), [a], lam)

    def violations(g, a):
        """The box's bounds (K_u, K, Γ over [T_min, T_max]) and α's over the stated T range at ``drive``."""
        return (gain_violations(gains_of(g, a), h, T_min, T_max, mismatch=mismatch, **kw)
                + gain_violations(gains_of(g, a), h, model.time_constant.low, model.time_constant.high,
                                  mismatch=mismatch, drive_rate_max=drive))

    for why in violations(gamma, alpha):
        if why.startswith("Gamma"):
            P = np.abs(kw["regressor_max"])
            ratio = h * h * float(np.max(np.linalg.eigvals(P @ np.diag(gamma) @ P.T)).real) / kw["inertia_min"]
            gamma = gamma * (EULER_FRACTION / ratio)
            notes.append(f"Γ scaled by {EULER_FRACTION / ratio:.3g} into the sampled Euler-step bound")
        if why.startswith("alpha"):
            Ts = np.geomspace(model.time_constant.low, model.time_constant.high, 61)
            a_max = float(np.min(-np.expm1(-k_u * h / Ts) * Ts / (h * h * drive * drive)))
            alpha = EULER_FRACTION * a_max
            notes.append(f"α set to {EULER_FRACTION:g} × its sampled bound {a_max:.4g} (|u̇_d| ≤ {drive:.4g} of the "
                         f"rough model, T in [{model.time_constant.low:.4g}, {model.time_constant.high:.4g}] s)")
    reasons = sorted(set(violations(gamma, alpha)))
    if reasons:
        raise CommissioningError("the sampled loop bound fails: " + "; ".join(reasons))
    notes.append("sampled-loop bounds (core/stability.py gain_violations): none violated")
    duration = period * max(3, math.ceil(DURATION_PER_TAU * tau_v / period))
    return Design(tau_v=tau_v, damping_linear=d_lin, bandwidth=wb, k=k, k_u=k_u, lam=lam,
                  gamma=tuple(float(g) for g in gamma), alpha=float(alpha), omega_ref=w_ref, rate_limit=r_ref,
                  accel_bound=acc, jerk_bound=jerk, worst_command=worst_cmd, worst_rate=worst_rate,
                  theta_min=theta_min, theta_max=theta_max, T_min=T_min, T_max=T_max, schedule_times=times,
                  schedule_values=tuple(float(v) for v in values), repeat_period=period, duration_s=float(duration),
                  excitation_threshold=EXCITATION_THRESHOLD,
                  setpoint_upper=top if model.mode == "velocity" else model.upper,
                  regressor_rms=tuple(float(x) for x in Dn),
                  drive_rate_rms=math.sqrt(ud2), adaptation_time=tau_a, excitation_duty=duty, notes=tuple(notes))

