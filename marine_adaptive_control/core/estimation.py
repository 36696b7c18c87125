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
accelerometer's (docs/noise.md). Numpy only.
"""

from __future__ import annotations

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
        self._eye = np.eye(n)

    def mass_matrix(self, theta_hat, v, eta) -> np.ndarray:
        """M̂ (n, n) from θ̂: column i is Φ(e_i, 0, v, η)θ̂ − Φ(0, 0, v, η)θ̂."""
        phi = self.vehicle.regressor.phi
        base = phi(self._zero, self._zero, v, eta) @ theta_hat
        return np.column_stack([phi(e, self._zero, v, eta) @ theta_hat - base for e in self._eye])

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
