"""A per-axis cascaded PID with feed-forward, the structure of ArduSub-class autopilots: the baseline
the adaptive law is compared with.

ArduPilot's Sub firmware (``ArduPilot/ardupilot``, ``libraries/AC_AttitudeControl/AC_PosControl.cpp``,
``AC_AttitudeControl_Sub.h``, ``libraries/AP_Motors/AP_Motors6DOF.cpp``) controls each axis with a
cascade — a P loop on the position (or attitude angle) error gives a velocity (or body-rate) target,
to which the shaped path's own velocity is added as feed-forward; a PID loop on the velocity (rate)
error gives an acceleration target (plus the path's acceleration as feed-forward); the acceleration
targets become normalised thrust/torque demands that a fixed mixing matrix (the motor factor table
of ``AP_Motors6DOF``) distributes over the thrusters. Here the same cascade in SI units, per DOF i:

    η̇_t = η̇_d + K_p (η_d − η)                        position / attitude P, path velocity FF
    v_t = J⁻¹(η) η̇_t,   a_ff = J⁻¹(η) η̈_d            targets and FF in the body frame (FRD)
    e = v_t − v,   ξ̇ = e  (anti-windup: ξ frozen while a thruster is at its limit, |ξ_i| ≤ ξ_max,i)
    a_t = a_ff + K_v e + K_i ξ                         velocity / rate PI (ArduSub's Sub defaults
                                                      use no D term on the velocity loops)
    τ = M̂ a_t,   u_c = clip(B⁺ τ)                     nominal inertia (the "datasheet" M), allocation

M̂ plays the part of ArduSub's fixed scaling from acceleration target to motor output; B⁺ (the right
pseudo-inverse of the thrust matrix, :meth:`~.vehicles.VehicleSpec.input_matrix_pinv`) that of the
motor factor table. No model of damping, restoring forces or thruster lag: the integrators absorb
what stays constant (net buoyancy), the rest shows as tracking error — which is what the comparison
measures. Numpy only; the :class:`SampledController` interface that :func:`~.runner.simulate` needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import validation
from .errors import GainError
from .laws import LawOutput
from .protection import ActuatorLimits
from .reference import ReferenceModel
from .vehicles import VehicleSpec


@dataclass(frozen=True)
class PIDGains:
    """Per-DOF gains of the cascade (each (n,), ≥ 0; K_p, K_v > 0).

    K_p [1/s]: position/attitude P; K_v [1/s]: velocity/rate P; K_i [1/s²]: velocity/rate I;
    i_max [m/s, rad/s]: bound of the velocity-error integral ξ (ArduSub's IMAX, here as ξ_max = a_max / K_i).
    """

    K_p: np.ndarray
    K_v: np.ndarray
    K_i: np.ndarray
    i_max: np.ndarray

    @classmethod
    def make(cls, n, K_p, K_v, K_i, i_max):
        return cls(validation.positive_vector(K_p, n, "K_p"), validation.positive_vector(K_v, n, "K_v"),
                   _nonneg(K_i, n, "K_i"), validation.positive_vector(i_max, n, "i_max"))


def _nonneg(x, n, name):
    a = np.array(x, dtype=float)
    a = validation.vector(np.full(n, float(a)) if a.ndim == 0 else a, n, name)
    if np.any(a < 0.0):
        raise GainError(f"{name}: every entry must be ≥ 0, got {a.tolist()}")
    return a


class _Law:
    """What the runner reads of a controller's law: the vehicle and the mode."""

    mode = "position"

    def __init__(self, vehicle):
        self.vehicle = vehicle


class PerAxisPID:
    """The cascade of the module docstring, sampled at the reference model's h.

    Args:
        vehicle: Φ (unused but for its q), J(η), B.
        reference: the same reference model the adaptive law follows (η_d, η̇_d, η̈_d).
        gains: :class:`PIDGains`.
        inertia: diag(M̂) (n,), the nominal inertia the acceleration targets are scaled by.
        limits: thruster limits the command is clipped to (default none).
        theta_hat, T_hat: fixed values reported in the log's estimate columns (the datasheet the
            PID was set up from; nothing is adapted).
    """

    def __init__(self, vehicle: VehicleSpec, reference: ReferenceModel, gains: PIDGains, inertia, *,
                 limits=None, theta_hat, T_hat):
        n = vehicle.n
        self.law = _Law(vehicle)
        self.reference = reference
        self.h = reference.h
        self.gains = gains
        self.inertia = validation.positive_vector(inertia, n, "inertia")
        self.limits = ActuatorLimits.make(vehicle.p) if limits is None else limits
        self.theta_hat = validation.vector(theta_hat, vehicle.regressor.q, "theta_hat")
        self.T_hat = validation.positive_vector(T_hat, vehicle.p, "T_hat")
        self.xi = np.zeros(n)                  # ξ: integral of the velocity/rate error
        self.saturated = np.zeros(vehicle.p, bool)
        self.last_reference = None
        self._started = False
        self._zp = np.zeros(vehicle.p)
        self._zq = np.zeros(vehicle.regressor.q)

    def reset_reference(self, eta0):
        self.reference.reset(np.asarray(eta0, float))
        self.xi[:] = 0.0
        self._started = True

    def step(self, eta, v, v_dot, u, setpoint) -> LawOutput:
        """One sample: u_c (held by the caller) and the cascade's errors; ``v_dot`` and ``u`` are unused."""
        veh, g = self.law.vehicle, self.gains
        n = veh.n
        eta = validation.vector(eta, n, "eta")
        v = validation.vector(v, n, "v")
        setpoint = validation.vector(setpoint, n, "setpoint")
        if not self._started:
            self.reset_reference(eta)
        ref = self.reference.outputs()
        self.last_reference = ref
        eta_d, eta_d_dot, eta_d_ddot = ref[0], ref[1], ref[2]
        kin = veh.kinematics
        e_eta = kin.position_error(eta, eta_d)              # η − η_d (angles wrapped)
        J_inv = kin.J_inv(eta)
        v_t = J_inv @ (eta_d_dot - g.K_p * e_eta)           # P loop + path-velocity feed-forward
        a_ff = J_inv @ eta_d_ddot                           # path-acceleration feed-forward
        e = v_t - v
        a_t = a_ff + g.K_v * e + g.K_i * self.xi            # velocity / rate PI
        tau = self.inertia * a_t
        u_d = veh.input_matrix_pinv(v) @ tau                # allocation, B⁺ τ
        u_c = np.clip(u_d, self.limits.lower, self.limits.upper)
        self.saturated = (u_c != u_d)
        if not self.saturated.any():                        # anti-windup: integrate only unsaturated
            self.xi = np.clip(self.xi + self.h * e, -g.i_max, g.i_max)
        self.reference.advance(setpoint)
        return LawOutput(u_c=u_c, drive=self._zp, u_d=u_d, u_d_dot=self._zp, u_tilde=np.asarray(u, float) - u_d,
                         error=e, eta_tilde=e_eta, theta_dot=self._zq, T_dot=self._zp)
