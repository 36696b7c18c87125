"""What the controller obtains by itself under real sensors, for N scalar runs: :mod:`.estimation` batched.

Used by :class:`.batch.BatchController` when a non-ideal sensor profile has switched on (``assembly.run``)
desired-regressor adaptation, the adaptation-product filter, the actuator and position observers, or when
the vehicle has no acceleration sensor. Each class or function here performs the operations of its
single-run counterpart in :mod:`.estimation`, in the same order, on (N,) arrays (one actuator, one DOF,
J = I, B = 1 for the scalar examples; a product with an exact 1 or a sum with an exact 0 of the single-run
matrix form is skipped, which changes at most the sign of a zero), so run i of a batch produces the
numbers of run i alone (``test/test_batch_sensors.py``).

Numpy only.
"""

from __future__ import annotations

import numpy as np

from .estimation import _within_hold, arc_mean_factor, implicit_factor, rate_step
from .kinematics import wrap_angle


def regressor(damping, a, b, v):
    """Φ(a, b, v) (N, 2) of (40) [a, |v| b] (``damping`` ``"quadratic"``) or (44) [a, b] (``"linear"``)
    (:mod:`.regressors`, ``Regressor.batch_damping``).
    """
    if damping == "quadratic":
        return np.stack((a, np.abs(v) * b), axis=-1)
    return np.stack((a, b), axis=-1)


def model_acceleration(damping, theta_hat, v, u):
    """v̇̂ = M̂⁻¹(B u − Ĉv − D̂v) (N,): :meth:`.estimation.ModelAcceleration.estimate` for N scalar runs.

    M̂ = Φ(1, 0, v)θ̂ − Φ(0, 0, v)θ̂ and Ĉv + D̂v = Φ(0, v, v)θ̂ through the same BLAS dots (``np.vecdot``, see
    :mod:`.batch`); the 1×1 ``np.linalg.solve`` is the division (measured equal). A non-finite result
    (M̂ = 0) is returned as it is; the caller marks the run failed (the single run raises there).
    """
    zero, one = np.zeros_like(v), np.ones_like(v)
    base = np.vecdot(regressor(damping, zero, zero, v), theta_hat)
    M = np.vecdot(regressor(damping, one, zero, v), theta_hat) - base
    rhs = u - np.vecdot(regressor(damping, zero, v, v), theta_hat)      # B u with B = 1
    return rhs / M


class ProductFilter:
    """:class:`.estimation.ProductFilter` on (N,) / (N, 2) arrays: y ← y + β (x − y), first y = x; θ̂'s
    products (keys ``"phi"``, ``"e"``) with their own β (default: the same).
    """

    THETA_KEYS = ("phi", "e")

    def __init__(self, beta, beta_theta=None):
        self.beta = beta
        self.beta_theta = beta if beta_theta is None else beta_theta
        self.state = {}

    def __call__(self, key, x):
        y = self.state.get(key)
        b = self.beta_theta if key in self.THETA_KEYS else self.beta
        y = np.array(x, float) if y is None else y + b * (x - y)
        self.state[key] = y
        return y


class RateObserver:
    """:class:`.estimation.RateObserver` for N runs (gain L shared, v̂ (N,)), with :func:`model_acceleration`."""

    def __init__(self, gain):
        self.gain = float(gain)
        self.v_hat = None
        self._u_prev = None

    def update(self, damping, v, theta_hat, u, h):
        """v̂_k = v̂⁻_k + L (v_k − v̂⁻_k), v̂⁻_k = v̂_{k−1} + h â(θ̂, v̂_{k−1}, (u_{k−1} + u_k)/2)."""
        if self.v_hat is None:
            self.v_hat = v.copy()
        else:
            u_mid = 0.5 * (self._u_prev + u)
            a = model_acceleration(damping, theta_hat, self.v_hat, u_mid)   # linearly implicit, as the single run
            a = a / implicit_factor(a, model_acceleration(damping, theta_hat, self.v_hat + rate_step(self.v_hat),
                                                          u_mid), self.v_hat, h)
            pred = self.v_hat + h * a
            self.v_hat = pred + self.gain * (v - pred)
        self._u_prev = u.copy()
        return self.v_hat


class ActuatorObserver:
    """:class:`.estimation.ActuatorObserver` for N runs (gain L shared, û (N,))."""

    def __init__(self, gain):
        self.gain = float(gain)
        self.u_hat = None

    def correct(self, u):
        """û_k = û⁻_k + L (u_k − û⁻_k) (the first call starts at the measurement)."""
        self.u_hat = u.copy() if self.u_hat is None else self.u_hat + self.gain * (u - self.u_hat)
        return self.u_hat

    def predict(self, u_c, T_hat, h):
        """û⁻_{k+1} = û_k + (1 − e^{−h/T̂})(u_c − û_k): (3) under the zero-order hold."""
        if self.u_hat is not None:
            self.u_hat = self.u_hat - np.expm1(-h / T_hat) * (u_c - self.u_hat)


class PositionObserver:
    """:class:`.estimation.PositionObserver` for N runs (J = I; ``angular``: wrap the correction; an optional
    :class:`.estimation.RateBiasModel`: the Kalman filter of (η, b), its covariance (N,) per entry).
    """

    def __init__(self, gain, angular, bias_model=None):
        self.gain = float(gain)
        self.bias_model = bias_model
        self.angular = bool(angular)
        self.eta_hat = None
        self.bias = None
        self.P = None
        self._v_prev = None

    def update(self, eta, v, h):
        """η̂_k = η̂⁻_k − L_k e_k, e_k = η̂⁻_k ⊖ η_k, η̂⁻_k = η̂_{k−1} + h ((v_{k−1} + v_k)/2 − b̂_{k−1}) (trapezoidal (2));
        with a bias model b̂_k = b̂_{k−1} + L_b,k e_k, (L_k, L_b,k) from the covariance.
        """
        if self.eta_hat is None:
            self.eta_hat = eta.copy()
            self.bias = np.zeros_like(v)
            if self.bias_model is not None:
                self.P = tuple(np.full(eta.shape, x) for x in self.bias_model.initial())
        else:
            pred = self.eta_hat + h * (0.5 * (self._v_prev + v) - self.bias)
            e = pred - eta                                           # kinematics.position_error(pred, η)
            if self.angular:
                e = wrap_angle(e)
            if self.bias_model is None:
                self.eta_hat = pred - self.gain * e
            else:
                L, L_b, self.P = self.bias_model.gains(self.P, h)
                self.eta_hat = pred - L * e
                self.bias = self.bias + L_b * e
        self._v_prev = v.copy()
        return self.eta_hat

    def rate(self, v):
        """The velocity the law uses: v − b̂ with a bias model, else v."""
        return v - self.bias if self.bias_model is not None and self.bias is not None else v


def align_to_now(controller, eta, v, v_dot, u, ages, u_c_prev=None, windows=None):
    """:func:`.estimation.align_to_now` for N runs: held or delayed samples predicted to now by their ages,
    averaged windows (``windows``) along the actuator's arc and the model.

    ``controller`` is the :class:`.batch.BatchController` (its θ̂, T̂ and damping law); shapes (N,).
    """
    tau_v, tau_eta, tau_u = (float(ages.get(k, 0.0)) for k in ("v", "eta", "u"))
    h = controller.h
    if tau_v > 0.0:
        a = v_dot if v_dot is not None else model_acceleration(controller.damping, controller.theta_hat, v, u)
        v = v + tau_v * a                                            # (1)
    if tau_eta > 0.0:
        eta = eta + tau_eta * v                                      # (2) with J = I
    win_u = _within_hold(windows, "u", h)
    if u_c_prev is not None and win_u is not None:                  # the exact arc (3) through the mean
        u = u_c_prev + (u - u_c_prev) / arc_mean_factor(win_u, controller.T_hat)
    elif tau_u > 0.0 and u_c_prev is not None:
        u = u + tau_u * (u_c_prev - u) / controller.T_hat            # (3)
    win_a = _within_hold(windows, "v_dot", h)
    if u_c_prev is not None and win_a is not None and v_dot is not None:
        u_a = u_c_prev + arc_mean_factor(win_a, controller.T_hat) * (u - u_c_prev)
        a_now = model_acceleration(controller.damping, controller.theta_hat, v, u)
        a_then = model_acceleration(controller.damping, controller.theta_hat, v - float(np.mean(win_a)) * v_dot, u_a)
        v_dot = v_dot + (a_now - a_then)                             # (1) over the window's age
    return eta, v, v_dot, u
