"""What the controller obtains by itself when a vehicle has no acceleration sensor.

The law needs v̇ for u̇_d, the derivative of (19)/(33) (see :mod:`.laws`). No ship measures yaw
acceleration, and an IMU's linear acceleration includes gravity and is noisy. Without an accel sensor
the controller uses the *model-based* estimate from its own current estimates and the measured state:

    v̇̂ = M̂⁻¹ (B u − Ĉ(v) v − D̂(v) v − ĝ(η))                       (from (1) with θ̂)

built from the regressor's linear parameterisation (7)/(30), Φ(a, b, v, η) θ = M a + C(v) b + D(v) b
+ g(η):  M̂ a = Φ(a, 0, v, η) θ̂ − Φ(0, 0, v, η) θ̂  and  Ĉv + D̂v + ĝ = Φ(0, v, v, η) θ̂.

Lag: none — it is an algebraic function of the current samples (a filtered derivative of v would lag
by its filter time constant, and a Kalman filter on (v, v̇) by its bandwidth). Cost: the estimate is
wrong by M̂⁻¹(M̃ v̇ + ...)(θ̃) while θ̂ is wrong and by M̂⁻¹τ_ext under an unmodelled disturbance; the
first vanishes as θ̂ → θ. Its noise is M̂⁻¹(B n_u − ∂(Cv+Dv)/∂v n_v), typically far below an
accelerometer's (docs/notes/estimates-under-noise.md). Numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import NonFiniteError


class ModelAcceleration:
    """v̇̂ = M̂⁻¹(B u − C(v)v − D(v)v − g(η)) from the current θ̂.

    Args:
        vehicle: :class:`~.vehicles.VehicleSpec` (regressor Φ and B).
    """

    lag_s = 0.0      #: the estimate uses only the current samples

    def __init__(self, vehicle):
        self.vehicle = vehicle
        n = vehicle.n
        self._zero = np.zeros(n)

    def mass_matrix(self, theta_hat, v, eta) -> np.ndarray:
        """M̂ (n, n) from θ̂: column i is Φ(e_i, 0, v, η)θ̂ − Φ(0, 0, v, η)θ̂ (:meth:`~.regressors.Regressor.inertia`)."""
        return self.vehicle.regressor.inertia(theta_hat, v, eta)

    def estimate(self, theta_hat, eta, v, u) -> np.ndarray:
        """v̇̂ (n,) from θ̂ (q,), η, v (n,) and the actuator state u (p,)."""
        veh = self.vehicle
        M = self.mass_matrix(theta_hat, v, eta)
        rhs = veh.input_matrix(v) @ u - veh.regressor.phi(self._zero, v, v, eta) @ theta_hat
        try:
            a = np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError:
            raise NonFiniteError("the estimated inertia M̂ is singular; bound θ̂ away from it "
                                 "(adaptation.theta_min)") from None
        if not np.all(np.isfinite(a)):
            raise NonFiniteError("the model-based acceleration estimate is not finite")
        return a


def desired_state(law, ref):
    """(η_d, v_d, v̇_d) (n,) each of the desired trajectory ``ref`` in the law's coordinates.

    Velocity mode: ref = (v_d, v̇_d, v̈_d), η_d is unused (zeros). Position mode: ref = (η_d, η̇_d, η̈_d, η⃛_d),
    v_d = J⁻¹(η_d)η̇_d and v̇_d = J⁻¹(η_d)(η̈_d − J̇ v_d) from (2).
    """
    if law.mode == "velocity":
        return np.zeros_like(ref[0]), ref[0], ref[1]
    kin = law.vehicle.kinematics
    eta_d, eta_d_dot, eta_d_ddot = ref[0], ref[1], ref[2]
    J_inv = kin.J_inv(eta_d)
    v_d = J_inv @ eta_d_dot
    v_d_dot = J_inv @ (eta_d_ddot - kin.J_dot(eta_d, eta_d_dot) @ v_d)
    return eta_d, v_d, v_d_dot


class ProductFilter:
    """First-order low-pass of both factors of each adaptation product (same filter on error and regressor).

    y_k = y_{k−1} + β (x_k − y_{k−1}), β = 1 − e^{−h/τ}. The white measurement noise in the error is cut
    to a bandwidth 1/τ (variance × ≈ h/(2τ)) while the slowly varying regressor passes; filtering both
    factors alike keeps the equilibrium (a constant θ̃ gives F[e] ≈ G F[Φ] θ̃ as before). τ = 0: off.
    ``tau_theta`` (default τ) is the τ of θ̂'s products Φ_dᵀe (keys ``"phi"``, ``"e"``), τ that of T̂'s:
    the filter is a lag inside the adaptation loop, and a θ̂ loop faster than 1/τ oscillates with it
    (docs/notes/estimates-under-noise.md, "`typical` sensors").
    """

    THETA_KEYS = ("phi", "e")

    def __init__(self, h: float, tau: float, tau_theta: float | None = None):
        def beta(t):
            return 1.0 if t <= 0.0 else -np.expm1(-h / t)

        self.beta = beta(tau)
        self.beta_theta = self.beta if tau_theta is None else beta(tau_theta)
        self.state = {}

    def __call__(self, key, x):
        y = self.state.get(key)
        b = self.beta_theta if key in self.THETA_KEYS else self.beta
        y = np.array(x, float) if y is None else y + b * (x - y)
        self.state[key] = y
        return y


def desired_compensation_rates(law, theta_hat, T_hat, eta, u, ref, out, filt=None, u_tilde=None):
    """Adaptation rates with regressors built from the desired trajectory (errors-in-variables fix).

    The paper's (21)/(35) use Φ(v̇_r, v_r, v, η) and (22)/(36) use u̇_d, all evaluated on the *measured*
    state, and multiply them by errors (ṽ or s, and ũ) computed from the *same* noisy samples, so the
    mean of each product carries a noise-correlation term (docs/notes/estimates-under-noise.md). Here the regressors are
    the ones of the desired trajectory (Sadegh & Horowitz's desired compensation): Φ_d = Φ(v̇_d, v_d,
    v_d, η_d) and the feed-forward rate u̇_d,ff = B⁺ Φ̇_d θ̂ (u̇_d at the desired state, where s = 0):

        θ̂̇ = −Γ Φ_dᵀ e,   e = ṽ or J⁻¹(η)s          (21)/(35) with Φ → Φ_d
        T̂̇_i = −α_i ũ_i u̇_d,ff,i                      (22)/(36) with u̇_d → u̇_d,ff

    Both regressors are noise-free, so the products are unbiased. Φ − Φ_d and u̇_d − u̇_d,ff vanish with
    the tracking errors, so at convergence the rates equal the paper's.

    Args: law (:class:`~.laws.CascadedLaw`); theta_hat (q,), T_hat (p,), eta (n,), u (p,); ref: the
    reference derivatives; out: the law's :class:`~.laws.LawOutput` at the measurements; u_tilde (p,): the
    ũ of T̂'s product when it differs from ``out.u_tilde`` (the raw feedback's, docs/notes/campaign-targets.md, "Fast
    rudders"). Returns (theta_dot (q,), T_dot (p,), r (p,)): r is the regressor of the T̂ rate, T̂̇ = −α ũ r.
    """
    if not law.adaptive:
        return out.theta_dot, out.T_dot, out.u_d_dot
    g, veh = law.gains, law.vehicle
    eta_d, v_d, v_d_dot = desired_state(law, ref)
    phi_d = veh.regressor.phi(v_d_dot, v_d, v_d, eta_d)
    e = out.error if law.mode == "velocity" else veh.kinematics.J_inv(eta) @ out.error
    f = filt if filt is not None else (lambda key, x: x)
    theta_dot = -g.Gamma @ (f("phi", phi_d).T @ f("e", e))
    if law.adaptation_gain != 1.0:
        theta_dot = law.adaptation_gain * theta_dot          # Γ(t) = γΓ (.protection.GainDecay)
    if not law.actuator_model:
        return theta_dot, out.T_dot, out.u_d_dot
    at_desired = law.evaluate(theta_hat, T_hat, eta_d, v_d, v_d_dot, u, ref, checked=True)
    r = f("u_d_dot", at_desired.u_d_dot)
    T_dot = -g.alpha * f("u_tilde", out.u_tilde if u_tilde is None else u_tilde) * r
    if law.adaptation_gain != 1.0:
        T_dot = law.adaptation_gain * T_dot                  # α(t) = γα
    return theta_dot, T_dot, r


def fill_unmeasured(v_dot, estimate) -> np.ndarray:
    """v̇ (n,) with its unmeasured components (NaN: no sensor measures them, e.g. the angular half of a
    6-DOF vehicle's v̇ beside an accelerometer; marine_sim.sensors) taken from ``estimate`` (n,).
    """
    v_dot = np.asarray(v_dot, float)
    return np.where(np.isnan(v_dot), estimate, v_dot)


def _age(tau):
    """An age: a float, or one per component (k,) for a quantity measured in parts (marine_sim.sensors)."""
    a = np.asarray(tau, float)
    return float(a) if a.ndim == 0 else a


def arc_mean_factor(ages, T_hat) -> np.ndarray:
    """E = mean_i e^{τ_i/T̂} (p,): the mean over samples of ages τ_i (w,) of the first-order actuator's arc
    under a held command u_c, relative to now. (3) under a hold: u(t − τ) − u_c = (u(t) − u_c) e^{τ/T̂}, so a
    window mean ū of u has ū − u_c = E (u(t) − u_c).
    """
    tau = np.asarray(ages, float)
    # (p, w) rows, each summed as one contiguous row: the batch's (N, w) give each run the same bits
    return np.mean(np.exp(tau[None, :] / np.asarray(T_hat, float)[:, None]), axis=1)


def _within_hold(windows, key, h):
    """The window ages of ``key`` when every one of its samples was taken in the current hold interval."""
    tau = None if windows is None else windows.get(key)
    if tau is None or h is None or len(tau) == 0 or not np.max(tau) < h or not np.max(tau) > 0.0:
        return None        # none, older than the hold, or nothing to align (every sample taken now)
    return tau


def align_to_now(controller, eta, v, v_dot, u, ages, u_c_prev=None, windows=None):
    """Predict held, averaged or delayed samples forward to the current instant along the model.

    A sample of age τ (taken τ seconds ago: sample-and-hold at a lower rate than the controller's, plus
    transport delay) is advanced by τ times its rate of change:

        η ← η + τ_η J(η) v,   v ← v + τ_v v̇,   u ← u + τ_u (u_c,prev − u)/T̂     (2), (1), (3)

    with v̇ the measured acceleration or, without one, the controller's own estimate
    (``controller.acceleration``). Without this the law sees v late by the mean age (0.05 s for a 8 Hz
    DVL read at 10 Hz), which biases m̂ up (docs/notes/estimates-under-noise.md). ``ages``: quantity → τ [s], a float or,
    for a quantity measured in parts by sensors of different rates, one per component; shapes (n,)/(p,).

    ``windows`` (quantity → the ages (w,) of the samples averaged into the read,
    ``SensorSuite.window_ages``) makes the read instant exact where the motion between the samples is
    known (docs/notes/campaign-targets.md, "`typical` and `harsh`", fix 1), for a window whose samples all lie in the
    current hold interval (ages < h, the command u_c,prev held over them):

    * u, the mean ū of the actuator's arc (3): u ← u_c + (ū − u_c)/E_u, E_u = mean_i e^{τ_i/T̂}
      (:func:`arc_mean_factor`; exact for T̂ = T, where the first-order step is not: it also
      overshoots u_c when τ > T̂);
    * v̇, the mean of the accelerometer's samples: v̇ ← v̇ + â(η, v, u) − â(η, v − τ̄ v̇, ū_a), â the model
      acceleration (1) with θ̂ (``controller.acceleration``) and ū_a = u_c + E_a (u − u_c) the actuator's
      arc at the accelerometer's instants (linear in u, so exact in u; first order in v).

    Returns the aligned (η, v, v̇ or None, u).
    """
    tau_v, tau_eta, tau_u = (_age(ages.get(k, 0.0)) for k in ("v", "eta", "u"))
    h = getattr(controller, "h", None)
    if np.any(tau_v > 0.0):
        a = v_dot
        if v_dot is None or np.isnan(v_dot).any():   # unmeasured (in part): the controller's own estimate
            a = controller.acceleration.estimate(controller.theta_hat, eta, v, u)
            a = a if v_dot is None else fill_unmeasured(v_dot, a)
        v = v + tau_v * a
    if np.any(tau_eta > 0.0):
        eta = eta + tau_eta * (controller.law.vehicle.kinematics.J(eta) @ v)
    win_u = _within_hold(windows, "u", h)
    if u_c_prev is not None and win_u is not None:          # the exact arc (3) through the window mean
        u_c = np.asarray(u_c_prev, float)
        u = u_c + (u - u_c) / arc_mean_factor(win_u, controller.T_hat)
    elif np.any(tau_u > 0.0) and u_c_prev is not None:
        u = u + tau_u * (np.asarray(u_c_prev, float) - u) / controller.T_hat
    win_a = _within_hold(windows, "v_dot", h)
    if u_c_prev is not None and win_a is not None and v_dot is not None and not np.isnan(v_dot).any():
        u_c = np.asarray(u_c_prev, float)
        u_a = u_c + arc_mean_factor(win_a, controller.T_hat) * (u - u_c)   # the arc at the samples' instants
        est = controller.acceleration.estimate
        a_now = est(controller.theta_hat, eta, v, u)
        a_then = est(controller.theta_hat, eta, v - float(np.mean(win_a)) * v_dot, u_a)
        v_dot = v_dot + (a_now - a_then)                     # (1): the model's change over the window's age
    return eta, v, v_dot, u


class ActuatorObserver:
    """The actuator state the law uses instead of the raw feedback: the model's prediction, corrected.

    The paper's command u_c = u + w (20)/(34) adds the *measured* u to the drive, so feedback noise n_u
    goes straight into the command (the actuator is kicked by it every sample) and into ũ = u − u_d.
    The observer predicts the held-command response of (3) with T̂ and corrects toward the measurement:

        û⁻_k = û_{k−1} + (1 − e^{−h/T̂}) (u_c,k−1 − û_{k−1})          (3) under the zero-order hold
        û_k  = û⁻_k + L (u_k − û⁻_k)

    A gain L ∈ (0, 1] passes white noise with variance L/(2 − L) (L = 0.3: σ × 0.42); a model error
    (T̂ ≠ T, a rate limit) is corrected with time constant ≈ h/L (0.33 s at 10 Hz for L = 0.3).
    L = 1 is the raw measurement.

    Args: gain L; shapes (p,).
    """

    def __init__(self, gain: float = 0.3):
        if not 0.0 < gain <= 1.0:
            raise ValueError(f"actuator observer gain must be in (0, 1], got {gain!r}")
        self.gain = float(gain)
        self.u_hat = None

    def correct(self, u) -> np.ndarray:
        """û_k from the measurement u_k (the first call starts at the measurement)."""
        u = np.asarray(u, float)
        self.u_hat = u.copy() if self.u_hat is None else self.u_hat + self.gain * (u - self.u_hat)
        return self.u_hat

    def predict(self, u_c, T_hat, h):
        """Advance û over one hold interval with the held command u_c."""
        if self.u_hat is not None:
            self.u_hat = self.u_hat - np.expm1(-h / np.asarray(T_hat, float)) * (np.asarray(u_c, float) - self.u_hat)


def rate_step(v):
    """The finite-difference step of v for the model's damping ∂â/∂v (one DOF): 1e-6 max(1, |v|)."""
    return 1e-6 * np.maximum(1.0, np.abs(v))


def implicit_factor(a, a_plus, v, h):
    """1 + h max(0, −∂â/∂v), ∂â/∂v ≈ (â(v + δ) − â(v))/δ: the divisor of a linearly implicit Euler step
    v⁺ = v + h â/(1 − h ∂â/∂v), with the damping only (an unstable model direction keeps the explicit step).
    The explicit step diverges once h d̂/m̂ > 2 (with the observer's gain L: (1 − L)|1 − h d̂/m̂| > 1), which a
    far estimate inside the projection box reaches (m̂ on its floor 0.5 and d̂ ≫ d: docs/notes/campaign-targets.md, "T̂
    from the actuator channel").
    """
    return 1.0 + h * np.maximum(0.0, -(a_plus - a) / rate_step(v))


class RateObserver:
    """The velocity the law uses under a noisy rate sensor: the model's prediction, corrected.

        v̂⁻_k = v̂_{k−1} + h â(θ̂_k, η_k, v̂_{k−1}, (u_{k−1} + u_k)/2)      (1) with the estimates, over the hold
        v̂_k  = v̂⁻_k + L (v_k − v̂⁻_k)                                    interval (trapezoidal actuator state)

    (â: :class:`ModelAcceleration`; v_k the measured, debiased rate; u the actuator state the law uses.) In
    position mode the law feeds the rate back with gain (m̂λ + K) into u_d, and the actuator loop, whose
    bandwidth K_u/T̂ is 21 rad/s for a 0.1 s rudder, makes the rudder follow that noise every sample; behind
    its rate limit (5 deg/s: linear only for |u_c − u| < ṙ_max T ≈ 0.5 deg) the noise saturates it and T̂
    identifies the saturated servo's slower response (docs/notes/estimates-under-noise.md, "Fast rudders behind a 5
    deg/s rate limit"). The observer passes the rate noise with variance L/(2 − L) and lags a model error by ≈ h/L.
    Shapes (n,).
    """

    def __init__(self, gain: float):
        if not 0.0 < gain <= 1.0:
            raise ValueError(f"rate observer gain must be in (0, 1], got {gain!r}")
        self.gain = float(gain)
        self.v_hat = None
        self._u_prev = None

    def update(self, v, theta_hat, eta, u, acceleration, h) -> np.ndarray:
        """v̂_k from the measured rate v_k (the first call starts at the measurement); ``acceleration``: the
        controller's :class:`ModelAcceleration`.
        """
        v, u = np.asarray(v, float), np.asarray(u, float)
        if self.v_hat is None:
            self.v_hat = v.copy()
        else:
            u_mid = 0.5 * (self._u_prev + u)
            a = acceleration.estimate(theta_hat, eta, self.v_hat, u_mid)
            if a.size == 1:   # one DOF: linearly implicit Euler, stable for any θ̂ in the box
                              # (docs/notes/campaign-targets.md, "T̂ from the actuator channel")
                a = a / implicit_factor(a, acceleration.estimate(theta_hat, eta, self.v_hat + rate_step(self.v_hat),
                                                                  u_mid), self.v_hat, h)
            pred = self.v_hat + h * a
            self.v_hat = pred + self.gain * (v - pred)
        self._u_prev = u.copy()
        return self.v_hat


@dataclass(frozen=True)
class RateBiasModel:
    """Noise model of a fix η and a biased rate v of one component, for the Kalman filter of (η, b).

    Per control sample h: η_{k+1} = η_k + h (v̄_k − b_k) + h w_v, b_{k+1} = b_k + w_b, fix y_k = η_k + w_y.
    ``sigma_fix`` σ(w_y) (the fix's noise), ``sigma_rate`` σ(w_v) (the rate's noise averaged over a
    sample), ``sigma_bias_step`` σ(w_b) (a random walk per sample: how fast b̂ keeps following, the bias
    loop's steady-state time constant), ``sigma_bias0`` the prior σ of b (how fast b̂ first converges).
    """

    sigma_fix: float
    sigma_rate: float
    sigma_bias_step: float
    sigma_bias0: float

    def __post_init__(self):
        vals = (self.sigma_fix, self.sigma_rate, self.sigma_bias_step, self.sigma_bias0)
        if not all(np.isfinite(x) and x >= 0.0 for x in vals) or self.sigma_fix <= 0.0 or self.sigma_bias0 <= 0.0:
            raise ValueError(f"rate-bias model needs finite σ ≥ 0 (fix and prior > 0), got {vals}")

    def initial(self):
        """P₀ = (P_ηη, P_ηb, P_bb) at the first fix: η̂ = the fix, b̂ = 0."""
        return self.sigma_fix ** 2, 0.0, self.sigma_bias0 ** 2

    def gains(self, P, h):
        """One predict + update of P = (P_ηη, P_ηb, P_bb) (arrays broadcast elementwise).

        Returns (L, L_b, P⁺): L = K_η, L_b = −K_b (b̂ is subtracted from the rate, so the gain is positive).
        """
        p11, p12, p22 = P
        m11 = p11 - 2.0 * h * p12 + h * h * p22 + (h * self.sigma_rate) ** 2     # F P Fᵀ + Q, F = [[1, −h], [0, 1]]
        m12 = p12 - h * p22
        m22 = p22 + self.sigma_bias_step ** 2
        k1 = m11 / (m11 + self.sigma_fix ** 2)                                   # K = P⁻Hᵀ/(HP⁻Hᵀ + R), H = [1, 0]
        k2 = m12 / (m11 + self.sigma_fix ** 2)
        return k1, -k2, ((1.0 - k1) * m11, (1.0 - k1) * m12, m22 - k2 * m12)


def bias_observer_gains(h, model: RateBiasModel, max_iter: int = 200000):
    """(L, L_b) of the steady-state Kalman filter of ``model`` (the fixed point of :meth:`RateBiasModel.gains`)."""
    P = model.initial()
    for _ in range(max_iter):
        L, L_b, P_new = model.gains(P, h)
        if np.allclose(P_new, P, rtol=1e-13, atol=0.0):
            break
        P = P_new
    return float(L), float(L_b)


class PositionObserver:
    """Complementary filter of η: integrate the measured velocity, correct toward the position fix.

        η̂⁻_k = η̂_{k−1} + h J(η̂_{k−1}) ((v_{k−1} + v_k)/2 − b̂_{k−1})   (2), trapezoidal
        e_k  = η̂⁻_k ⊖ η_k                                             (⊖: angle-wrapped difference)
        η̂_k  = η̂⁻_k − L_k e_k
        b̂_k  = b̂_{k−1} + L_b,k J(η̂⁻_k)⁻¹ e_k                           (rate bias, ``bias_model`` components)

    A slow, noisy fix (compass at 10 Hz, σ 0.005 rad) is blended with the integral of a fast rate
    (averaged gyro). With a constant gain L and no bias state the fix's noise passes with variance
    L/(2 − L) and a rate bias b leaves a heading offset h b (1 − L)/L (1.2e-4 rad for the ship's gyro bias at
    L = 0.3, h = 0.1 s) — and the law, which drives ṽ + Λη̃ to zero with the biased rate, a tracking offset
    b/λ (2.1e-3 rad for the ship, docs/notes/estimates-under-noise.md, "The ship's true heading error"). With a
    :class:`RateBiasModel` the components it covers are the Kalman filter of (η, b), one 2 × 2 covariance each
    (decoupled: exact for J = I, as the ship's heading): L_k, L_b,k follow the covariance from the prior to their steady
    state (:func:`bias_observer_gains`), b̂ → b, both offsets vanish, and :meth:`rate` gives the law v − b̂.
    L = 1 without a bias model: the raw fix.

    Args: kinematics (J(η), J⁻¹(η), position_error); gain L ∈ (0, 1], or one per component of η (n,),
    for the components without a bias model; ``bias_model`` and ``bias_components`` (bool (n,), default
    all): the components filtered with a bias state.
    """

    def __init__(self, kinematics, gain=0.3, bias_model: RateBiasModel | None = None, bias_components=None):
        g = np.asarray(gain, float)
        if g.ndim > 1 or g.size == 0 or not np.all((g > 0.0) & (g <= 1.0)):
            raise ValueError(f"position observer gain must be in (0, 1] (one value or one per η component), "
                             f"got {gain!r}")
        if bias_model is not None and not isinstance(bias_model, RateBiasModel):
            raise ValueError(f"bias_model must be a RateBiasModel, got {bias_model!r}")
        self.kinematics = kinematics
        self.gain = float(g) if g.ndim == 0 else g   # one per component: fixes of different rates and σ
        self.bias_model = bias_model
        self.bias_components = None if bias_components is None else np.asarray(bias_components, bool)
        self.eta_hat = None
        self.bias = None                              # b̂ (n,), zero until the first update
        self.P = None                                 # (P_ηη, P_ηb, P_bb), each (n,), with a bias model
        self._v_prev = None

    def update(self, eta, v, h) -> np.ndarray:
        """η̂_k from the fix η_k (n,) and the velocity v_k (n,); the first call starts at the fix, b̂ = 0."""
        eta, v = np.asarray(eta, float), np.asarray(v, float)
        if self.eta_hat is None:
            self.eta_hat = eta.copy()
            self.bias = np.zeros_like(v)
            if self.bias_model is not None:
                self._mask = np.ones(eta.size, bool) if self.bias_components is None else self.bias_components
                self.P = tuple(np.full(eta.size, x) for x in self.bias_model.initial())
        else:
            pred = self.eta_hat + h * (self.kinematics.J(self.eta_hat) @ (0.5 * (self._v_prev + v) - self.bias))
            e = self.kinematics.position_error(pred, eta)
            if self.bias_model is None:
                self.eta_hat = pred - self.gain * e
            else:
                L, L_b, self.P = self.bias_model.gains(self.P, h)
                self.eta_hat = pred - np.where(self._mask, L, self.gain) * e
                self.bias = self.bias + np.where(self._mask, L_b, 0.0) * (self.kinematics.J_inv(pred) @ e)
        self._v_prev = v.copy()
        return self.eta_hat

    def rate(self, v) -> np.ndarray:
        """The velocity the law uses: v − b̂ with a bias model, else v unchanged."""
        v = np.asarray(v, float)
        return v - self.bias if self.bias_model is not None and self.bias is not None else v
