"""Reference models: step set-points → smooth desired trajectories (v_d ∈ C², η_d ∈ C³).

Each channel passes its set-point through

1. a clamp to ``[lower, upper]`` (angles: the clamp bounds the set-point as an angle — a value outside
   ``[lower, upper]`` is first taken modulo 2π into [−π, π) — and the clamped angle is then taken the
   short way round from the filter's set-point, so limits of ±π bound the angle, never the number of turns),
2. a rate limiter of slope ``rate_limit`` (per second), giving a continuous, piecewise-linear r(t),
3. a third-order low-pass  x⃛ = ω³(r − x) − (2ζ+1)ω² ẋ − (2ζ+1)ω ẍ,  i.e. (s + ω)(s² + 2ζωs + ω²),

so x, ẋ, ẍ and x⃛ are continuous (x ∈ C³) and the trajectory a real vehicle must follow is bounded:
with ζ ≥ 1 the filter's impulse response is non-negative with unit area, hence

    |ẋ| ≤ rate_limit,     |ẍ| ≤ c(ζ) ω rate_limit   (c(1) = 4/e² ≈ 0.541),

and the set-point itself stays inside ``[lower, upper]``. The filter is discretised exactly for the
piecewise-linear r over each sample (matrix exponential), so the sampled controller gets the exact
values of x, ẋ, ẍ, x⃛ at every sample.
"""

from __future__ import annotations

import numpy as np

from . import validation
from .errors import ShapeError
from .kinematics import wrap_angle
from .linalg import expm

#: ẍ bound factor for ζ = 1: ∫|h'| dt = 2 max h = 4/e² for h(t) = ω³t²e^{−ωt}/2.
ACCEL_BOUND_FACTOR_ZETA1 = 4.0 / np.e ** 2


class ReferenceModel:
    """Vector reference model with ``n`` independent channels.

    Args:
        n: number of channels.
        omega: natural frequency ω [rad/s], scalar or (n,).
        zeta: relative damping ζ ≥ 1, scalar or (n,).
        rate_limit: largest |ṙ| of the set-point ramp (units of x per second), scalar or (n,).
        lower, upper: set-point clamp, scalar or (n,) (±inf for none).
        sample_time: h [s] of the exact discretisation.
        angular: bool mask (n,) of channels that are angles (set-points taken the short way).
        x0: initial value (n,); derivatives start at zero.
    """

    def __init__(self, n, omega, zeta, rate_limit, lower, upper, sample_time, angular=None, x0=None):
        self.n = int(n)
        self.omega = validation.positive_vector(omega, self.n, "reference.omega")
        self.zeta = validation.positive_vector(zeta, self.n, "reference.zeta")
        if np.any(self.zeta < 1.0):
            raise validation.GainError("reference.zeta must be ≥ 1 (non-overshooting, bounded-rate filter)")
        self.rate_limit = validation.positive_vector(rate_limit, self.n, "reference.rate_limit")
        self.lower = np.broadcast_to(np.array(lower, float), (self.n,)).copy()
        self.upper = np.broadcast_to(np.array(upper, float), (self.n,)).copy()
        if np.any(np.isnan(self.lower)) or np.any(np.isnan(self.upper)) or np.any(self.lower > self.upper):
            raise ShapeError("reference: need lower ≤ upper")
        self.h = validation.positive_scalar(sample_time, "sample_time")
        self.angular = np.zeros(self.n, bool) if angular is None else np.array(angular, bool).reshape(self.n)
        # z = [x, ẋ, ẍ, r, ṙ] per channel; ż = A z with ṙ constant over a sample.
        self._a = []
        self._Phi = []
        done = {}   # channels with the same (ω, ζ) share one matrix exponential (many channels: a batch of runs)
        for w, z in zip(self.omega, self.zeta):
            if (w, z) not in done:
                a2, a1, a0 = (2 * z + 1) * w, (2 * z + 1) * w * w, w ** 3
                A = np.zeros((5, 5))
                A[0, 1] = A[1, 2] = A[3, 4] = 1.0
                A[2, :4] = [-a0, -a1, -a2, a0]
                done[(w, z)] = ((a0, a1, a2), expm(A * self.h))
            self._a.append(done[(w, z)][0])
            self._Phi.append(done[(w, z)][1])
        self._a = np.array(self._a)
        self._Phi = np.array(self._Phi)  # (n, 5, 5)
        self.z = np.zeros((self.n, 5))
        self._peeked = None   # (set-point, state, next state) of the last peek, for advance
        self.reset(np.zeros(self.n) if x0 is None else x0)

    def reset(self, x0):
        """Rest at ``x0``: x = r = x0, all derivatives zero."""
        x0 = validation.vector(x0, self.n, "reference.x0")
        self._peeked = None
        self.z[:] = 0.0
        self.z[:, 0] = x0
        # an angle channel follows the measured angle on whatever turn it is (its limits bound set-points)
        self.z[:, 3] = np.where(self.angular, x0, np.clip(x0, self.lower, self.upper))

    @property
    def setpoint_filtered(self) -> np.ndarray:
        """r: the clamped, rate-limited set-point the filter is following."""
        return self.z[:, 3].copy()

    def outputs(self):
        """(x, ẋ, ẍ, x⃛) at the current sample, each shape (n,)."""
        z = self.z
        a0, a1, a2 = self._a[:, 0], self._a[:, 1], self._a[:, 2]
        jerk = a0 * (z[:, 3] - z[:, 0]) - a1 * z[:, 1] - a2 * z[:, 2]
        return z[:, 0].copy(), z[:, 1].copy(), z[:, 2].copy(), jerk

    def as_limited(self, setpoint) -> np.ndarray:
        """The set-point as the limits read it: angles outside ``[lower, upper]`` taken modulo 2π."""
        sp = validation.vector(setpoint, self.n, "setpoint")
        if not self.angular.any():
            return sp
        outside = self.angular & ((sp < self.lower) | (sp > self.upper))
        return np.where(outside, wrap_angle(sp), sp)

    def outside(self, setpoint) -> np.ndarray:
        """Bool mask (n,): the channels whose set-point (angles: as an angle) lies outside ``[lower, upper]``."""
        sp = self.as_limited(setpoint)
        return (sp < self.lower) | (sp > self.upper)

    def target(self, setpoint) -> np.ndarray:
        """The clamped (and, for angles, unwrapped toward r) set-point."""
        sp = np.clip(self.as_limited(setpoint), self.lower, self.upper)
        if self.angular.any():
            r = self.z[:, 3]
            sp = np.where(self.angular, r + wrap_angle(sp - r), sp)
        return sp

    def _next_state(self, setpoint):
        """The state z one sample ahead toward ``setpoint`` (shape (n,)), without moving."""
        target = self.target(setpoint)
        z = self.z.copy()
        r_next = z[:, 3] + np.clip(target - z[:, 3], -self.rate_limit * self.h, self.rate_limit * self.h)
        z[:, 4] = (r_next - z[:, 3]) / self.h
        z = np.einsum("nij,nj->ni", self._Phi, z)
        z[:, 3] = r_next  # the ramp ends exactly on r_next (no rounding drift past the target)
        z[:, 4] = 0.0
        return z

    def advance(self, setpoint):
        """Move one sample ahead toward ``setpoint`` (shape (n,))."""
        peeked, self._peeked = self._peeked, None
        if (peeked is not None and isinstance(setpoint, np.ndarray) and setpoint.shape == peeked[0].shape
                and np.array_equal(setpoint, peeked[0]) and np.array_equal(self.z, peeked[1])):
            self.z = peeked[2]        # :meth:`peek`'s next state from this state and set-point: the same numbers
            return
        self.z = self._next_state(setpoint)

    def peek(self, setpoint):
        """(x, ẋ, ẍ, x⃛) one sample ahead toward ``setpoint``, as :meth:`outputs` after :meth:`advance`,
        without moving (the hold correction's exact reference prediction, :mod:`.laws`). The next state is
        kept, so an :meth:`advance` from the same state toward the same set-point does not compute it again.
        """
        saved = self.z
        z_next = self._next_state(setpoint)
        self._peeked = (np.array(setpoint, float), saved.copy(), z_next) if isinstance(setpoint, np.ndarray) else None
        self.z = z_next
        try:
            return self.outputs()
        finally:
            self.z = saved

    def bounds(self):
        """Guaranteed bounds (|ẋ|max, |ẍ|max) per channel (exact for ζ = 1, conservative otherwise)."""
        acc = np.where(self.zeta == 1.0, ACCEL_BOUND_FACTOR_ZETA1, 1.0) * self.omega * self.rate_limit
        return self.rate_limit.copy(), acc


class SetpointSchedule:
    """Piecewise-constant set-points: ``values[i]`` from ``times[i]`` on, optionally repeating.

    Args:
        times: increasing switch times [s], the first normally 0.
        values: one set-point per time, each a scalar or (n,).
        repeat_period: if given (> times[-1]), the schedule repeats with this period.
    """

    def __init__(self, times, values, repeat_period=None):
        self.times = np.array(times, float).reshape(-1)
        vals = np.array(values, float)
        self.values = vals.reshape(len(self.times), -1)
        if self.times.size == 0 or np.any(np.diff(self.times) <= 0) or not np.all(np.isfinite(self.times)):
            raise ShapeError("schedule: times must be finite and strictly increasing")
        if not np.all(np.isfinite(self.values)):
            raise validation.NonFiniteError("schedule: non-finite set-point")
        if repeat_period is not None:
            repeat_period = validation.positive_scalar(repeat_period, "schedule.repeat_period")
            if repeat_period <= self.times[-1]:
                raise ShapeError("schedule: repeat_period must exceed the last switch time")
        self.repeat_period = repeat_period

    def __call__(self, t: float) -> np.ndarray:
        if self.repeat_period is not None and t >= self.times[0]:
            t = self.times[0] + (t - self.times[0]) % self.repeat_period
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        return self.values[max(i, 0)].copy()
