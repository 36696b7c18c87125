"""N one-DOF vehicles with actuator lag, integrated together: the batch form of the scalar plants.

Each of the N runs is one of the paper's scalar examples, (40)–(41) or (44)–(45),

    m v̇ + D(v) v = u,    η̇ = v,    T u̇ + u = u_c,     D(v) v = d₀|v|v (ROV surge) or d v (Nomoto ship),

with its own m, d, T and actuator limits (arrays of shape (N,)). The state is held as three (N,) arrays
η, v, u. Between samples u_c is held and the state is integrated with classical RK4 on ``substeps``
sub-intervals, **operation for operation the scheme of** ``marine_sim.models.plants.ScalarPlant.propagate``
(same products, same association order), so run i of a batch produces the same floating-point numbers as
the single-run plant with run i's parameters: numpy's elementwise ``+ − × ÷ |·| min max`` are exact IEEE
operations whatever the array length. ``test/test_batch.py`` checks this bit for bit.

The actuator with limits moves as u̇ = clip((clip(u_c, u_min, u_max) − u)/T, −rate, rate), the
rate-limited servo of the single-run plant.

Numpy only; imports nothing of the controller package.
"""

from __future__ import annotations

import numpy as np

from ..faults import NO_FAULTS, FaultSchedule

#: The clip ufunc: min(max(x, lo), hi) elementwise in one call (np.clip wraps it in Python code).
_clip = np._core.umath.clip

#: Damping laws of the scalar plants: ``quadratic`` d₀|v|v (40), ``linear`` d v (44).
DAMPING_LAWS = ("quadratic", "linear")
DEFAULT_SUBSTEPS = 20


def _per_run(x, n, name, positive=False):
    a = np.array(np.broadcast_to(np.asarray(x, float), (n,)))
    if np.any(np.isnan(a)):
        raise ValueError(f"{name}: NaN")
    if positive and not np.all((a > 0) & np.isfinite(a)):
        raise ValueError(f"{name}: every value must be finite and > 0, got {a[~((a > 0) & np.isfinite(a))][:3]}")
    return a


class BatchScalarPlant:
    """N scalar vehicles (40)–(41) or (44)–(45), stepped together.

    Args:
        damping: the damping law, ``"quadratic"`` d₀|v|v (40) or ``"linear"`` d v (44) (the builder passes the
            vehicle regressor's ``batch_damping``).
        m, d, T: inertia, damping (d₀ or d) and actuator time constant, each scalar or (N,).
        n_runs: N.
        substeps: RK4 steps per hold interval (as the single-run plant).
        u_min, u_max, rate_max: actuator magnitude and rate limits, scalar or (N,) (±inf for none).
        faults: a :class:`marine_sim.faults.FaultSchedule` shared by every run (None: none), applied at
            :meth:`set_time` as ``ScalarPlant`` applies it: m × factor, d × factor, T × factor, the force
            eff·u of a thrust loss and a constant force F (v̇ gains F/m), with the same operations.
    """

    def __init__(self, damping, m, d, T, n_runs, substeps=DEFAULT_SUBSTEPS, u_min=-np.inf, u_max=np.inf,
                 rate_max=np.inf, faults=None):
        if damping not in DAMPING_LAWS:
            raise ValueError(f"batch plant damping law must be one of {DAMPING_LAWS}, got {damping!r}")
        self.damping_law = damping
        self.N = N = int(n_runs)
        if N < 1:
            raise ValueError("a batch needs at least one run")
        self.m = _per_run(m, N, "m", positive=True)
        self.d = _per_run(d, N, "d")
        self.T = _per_run(T, N, "T", positive=True)
        self.substeps = int(substeps)
        if self.substeps < 1:
            raise ValueError("substeps must be ≥ 1")
        self.u_min, self.u_max = _per_run(u_min, N, "u_min"), _per_run(u_max, N, "u_max")
        self.rate_max = _per_run(rate_max, N, "rate_max")
        if np.any(self.u_min >= self.u_max) or np.any(self.rate_max <= 0):
            raise ValueError("limits: need u_min < u_max and rate_max > 0")
        self._any_limited = not bool(np.all(np.isinf(self.u_min) & np.isinf(self.u_max) & np.isinf(self.rate_max)))
        self._neg_rate = -self.rate_max
        self._m_inv = 1.0 / self.m                       # ScalarPlant: 1.0 / float(m)
        self._T_inv = 1.0 / self.T                       # VehiclePlant: 1.0 / T
        self.eta = np.zeros(N)
        self.v = np.zeros(N)
        self.u = np.zeros(N)
        self.faults = NO_FAULTS if faults is None else faults
        if not isinstance(self.faults, FaultSchedule):
            raise ValueError(f"faults: expected a FaultSchedule, got {faults!r}")
        self.faults.check_plant(1, 1)
        self._nominal = (self.m, self.d, self.T, self._m_inv, self._T_inv)
        self._eff = None              # thrust effectiveness (a float) while a thrust loss is active
        self._force = None            # a fault's constant force (a float) while active
        self._tau = None              # its acceleration F/m (N,)
        self._active = ()

    def set_time(self, t):
        """Apply the faults active at time t (:meth:`marine_sim.faults.FaultSchedule.plant_at`), as
        ``ScalarPlant.set_time`` does; nothing changes without faults or when the active set is unchanged.
        """
        if not self.faults:
            return
        active = self.faults.active_at(t)
        if active == self._active:
            return
        self._active = active
        f = self.faults.plant_at(t, 1, 1)
        m0, d0, T0, m_inv0, T_inv0 = self._nominal
        self.m = m0 * f.mass
        self._m_inv = 1.0 / self.m                                # ScalarPlant: 1.0 / (m₀ · factor)
        self.d = d0 * f.damping
        self.T, self._T_inv = (T0, T_inv0) if f.lag[0] == 1.0 else (T0 * f.lag[0], 1.0 / (T0 * f.lag[0]))
        self._eff = None if f.effectiveness[0] == 1.0 else float(f.effectiveness[0])
        self._force = float(f.force[0]) if f.force[0] else None
        self._tau = None if self._force is None else self._force * self._m_inv

    # -- model ----------------------------------------------------------------------------------
    def _damping(self, v):
        """D(v)v: d₀|v|v (40) or d v (44), as the single-run plant's ``forces`` computes it."""
        if self.damping_law == "quadratic":
            return self.d * np.abs(v) * v
        return self.d * v

    def measure(self):
        """(η, v, v̇, u), each (N,): the measurements the controller needs (v̇ = M⁻¹(u − D(v)v), (1))."""
        thrust = self.u if self._eff is None else self.u * self._eff
        if self._force is not None:
            thrust = thrust + self._force
        v_dot = self._m_inv * (thrust - self._damping(self.v))
        return self.eta.copy(), self.v.copy(), v_dot, self.u.copy()

    def _accel(self, v, u):
        """v̇ of (40)/(44): ``ScalarPlant.accel_scalar`` elementwise."""
        return (u - self._damping(v)) * self._m_inv

    def reset_runs(self, mask):
        """Set the state of the runs in ``mask`` to rest (used to park runs that diverged)."""
        self.eta[mask] = 0.0
        self.v[mask] = 0.0
        self.u[mask] = 0.0

    # -- integration ----------------------------------------------------------------------------
    def propagate(self, u_c, h):
        """Integrate every run over one hold interval h with its u_c (N,) held (RK4, ``substeps`` steps).

        The stacked form of ``ScalarPlant.propagate``: for each component, x + (h/2)k, x + h k and
        x + (h/6)(k₁ + 2k₂ + 2k₃ + k₄) in the same association order, so the same numbers. The state is
        stacked as Y = [η; v; u] (3, N) so that each RK4 stage is two numpy calls for all three components;
        every call writes into preallocated arrays. At a few hundred runs the cost is the number of numpy
        calls, not their length (≈ 0.6 µs each here), hence the derivative is written out in the loop
        (47–49 calls per substep) rather than called as a method.
        """
        uc = np.asarray(u_c, float)
        limited = self._any_limited
        if limited:                 # clipping at ±inf is the identity, so unlimited runs are unchanged
            uc = np.minimum(np.maximum(uc, self.u_min), self.u_max)
        N = self.N
        X = np.stack((self.eta, self.v, self.u))
        K1, K2, K3, K4, Y, A, B = (np.empty((3, N)) for _ in range(7))
        tmp = np.empty(N)
        dt = h / self.substeps
        c2, c6 = 0.5 * dt, dt / 6.0
        quadratic = self.damping_law == "quadratic"
        d, m_inv, T_inv, lo, hi = self.d, self._m_inv, self._T_inv, self._neg_rate, self.rate_max
        eff, tau = self._eff, self._tau                           # faults (None: none active)
        thrust = np.empty(N)
        mul, add, sub, absolute, copyto = np.multiply, np.add, np.subtract, np.abs, np.copyto
        for _ in range(self.substeps):
            for S, K, c, Ynext in ((X, K1, c2, Y), (Y, K2, c2, Y), (Y, K3, dt, Y), (Y, K4, None, None)):
                # K ← ẋ at S = [η; v; u]: (2), (40)/(44), (3)
                v, u = S[1], S[2]
                copyto(K[0], v)                                   # η̇ = v   (2)
                if quadratic:                                     # (u − d₀|v|v)/m   (40)
                    absolute(v, out=tmp)
                    mul(d, tmp, out=tmp)
                    mul(tmp, v, out=tmp)
                else:                                             # (u − d v)/m   (44)
                    mul(d, v, out=tmp)
                if eff is None:
                    sub(u, tmp, out=tmp)
                else:                                             # a thrust loss: (eff·u − D(v)v)/m
                    mul(u, eff, out=thrust)
                    sub(thrust, tmp, out=tmp)
                mul(tmp, m_inv, out=K[1])
                if tau is not None:                               # a constant force: + F/m
                    add(K[1], tau, out=K[1])
                sub(uc, u, out=tmp)                               # u̇ = (u_c − u)/T   (3)
                if limited:                                       # ... rate-limited: min(max(·, −r), r)
                    mul(tmp, T_inv, out=tmp)
                    _clip(tmp, lo, hi, out=K[2])
                else:
                    mul(tmp, T_inv, out=K[2])
                if c is not None:                                 # next stage: x + c k
                    mul(K, c, out=A)
                    add(X, A, out=Ynext)
            mul(K2, 2.0, out=A)                                   # k₁ + 2k₂ + 2k₃ + k₄, left to right
            add(K1, A, out=A)
            mul(K3, 2.0, out=B)
            add(A, B, out=A)
            add(A, K4, out=A)
            mul(A, c6, out=A)
            add(X, A, out=X)
        self.eta, self.v, self.u = X[0].copy(), X[1].copy(), X[2].copy()
