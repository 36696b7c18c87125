"""Thrusters with direction-dependent gain: the nonlinear actuator model (46) of the paper's conclusion.

Per actuator i (docs/theory/nonlinear-actuator.md, (55)–(56)):

    T_i u̇_i + u_i = k_i⁺ χ_i⁺ + k_i⁻ χ_i⁻,
    branch "command": χ⁺ = max(u_c, 0), χ⁻ = min(u_c, 0)       (static asymmetric map, then a lag)
    branch "state":   χ⁺ = u_c·[u ≥ 0], χ⁻ = u_c·[u < 0]      (G(u) of (46))

u is the thrust the thruster delivers (it enters B u of (1)), u_c the normalised command. Steady state:
u = k⁺u_c forward, k⁻u_c reverse. A T200 gives more thrust forward than reverse (Blue Robotics, "Thruster
User Guide": "optimize thrust and efficiency when thrusting in the forward direction"); about 5.1 kgf
forward against 4.1 kgf reverse at 16 V (../shared/reference/vehicles-and-sensors.md, from the
manufacturer's performance table — not re-checked here), i.e. k⁻/k⁺ ≈ 0.80. The straight branches are the
secants of the (roughly quadratic) measured thrust curve through full command; the dead band is not modelled.

:class:`AsymmetricActuatorPlant` wraps any vehicle plant of :mod:`.plants` (it uses only its ``n``, ``p``,
``M``, ``kinematics``, ``acceleration(η, v, u)`` and ``true_parameters``) and replaces its first-order lag (3)
by this model. Numpy only; imports nothing of ``marine_adaptive_control``.
"""

from __future__ import annotations

import numpy as np

from .plants import rk4_hold

BRANCH_RULES = ("command", "state")
#: Standard gravity [m/s²] (kgf → N).
G0 = 9.80665
#: T200 at 16 V: full-command thrust [N] forward and reverse (5.1 and 4.1 kgf; see module doc).
T200_FORWARD_N = 5.1 * G0
T200_REVERSE_N = 4.1 * G0
#: T200-class spin-up time constant [s]: PX4-Autopilot PR #17032 uses 0.05 s for UUV thrusters; open
#: simulators use 0.05–0.2 s (../shared/reference/vehicles-and-sensors.md).
T200_TIME_CONSTANT = 0.05
DEFAULT_SUBSTEPS = 20


def _positive(x, p, name):
    a = np.array(x, dtype=float)
    a = np.full(p, float(a)) if a.ndim == 0 else a.reshape(-1)
    if a.shape != (p,) or not np.all(np.isfinite(a)) or np.any(a <= 0.0):
        raise ValueError(f"{name}: expected {p} finite values > 0, got {np.asarray(x).tolist()}")
    return a


class AsymmetricThrusters:
    """The actuator model (55)–(56) for p thrusters.

    Args:
        T: time constants T_i > 0 [s], scalar or (p,).
        k_forward, k_reverse: gains k_i⁺, k_i⁻ > 0 (thrust per unit command), scalar or (p,).
        p: number of thrusters.
        branch: ``"command"`` or ``"state"`` (56).
    """

    def __init__(self, T, k_forward, k_reverse, p, branch="command"):
        if branch not in BRANCH_RULES:
            raise ValueError(f"branch must be one of {BRANCH_RULES}, got {branch!r}")
        self.p = int(p)
        self.T = _positive(T, self.p, "T")
        self.k_forward = _positive(k_forward, self.p, "k_forward")
        self.k_reverse = _positive(k_reverse, self.p, "k_reverse")
        self.branch = branch
        self._T_inv = 1.0 / self.T

    @classmethod
    def t200(cls, p, branch="command", time_constant=T200_TIME_CONSTANT):
        """P T200-class thrusters at 16 V: u in N, u_c ∈ [−1, 1] normalised (constants above)."""
        return cls(time_constant, T200_FORWARD_N, T200_REVERSE_N, p, branch)

    def thrust_demand(self, u, u_c):
        """κ = k⁺χ⁺ + k⁻χ⁻ (55)–(56), shape (p,)."""
        if self.branch == "command":
            return self.k_forward * np.maximum(u_c, 0.0) + self.k_reverse * np.minimum(u_c, 0.0)
        return np.where(u >= 0.0, self.k_forward, self.k_reverse) * u_c

    def rate(self, u, u_c):
        """u̇ = (κ − u)/T  (55)."""
        return (self.thrust_demand(u, u_c) - u) * self._T_inv

    def parameters(self, names):
        """Name → value for reports: ``T_<name>``, ``k_forward_<name>``, ``k_reverse_<name>`` per thruster."""
        out = {}
        for i, name in enumerate(names):
            out[f"T_{name}"] = float(self.T[i])
            out[f"k_forward_{name}"] = float(self.k_forward[i])
            out[f"k_reverse_{name}"] = float(self.k_reverse[i])
        return out


class AsymmetricActuatorPlant:
    """A vehicle plant (1)–(2) driven through :class:`AsymmetricThrusters` instead of the lag (3).

    State ``x = [η (n), v (n), u (p)]`` as in :mod:`.plants`; the same RK4 with the command held.

    Args:
        vehicle: a :class:`~.plants.VehiclePlant` (its own T is ignored).
        thrusters: :class:`AsymmetricThrusters` with ``p == vehicle.p``.
        substeps: RK4 steps per :meth:`propagate` interval.
    """

    def __init__(self, vehicle, thrusters: AsymmetricThrusters, substeps=DEFAULT_SUBSTEPS):
        if thrusters.p != vehicle.p:
            raise ValueError(f"vehicle has {vehicle.p} actuators, thrusters {thrusters.p}")
        self.vehicle = vehicle
        self.thrusters = thrusters
        self.n, self.p = vehicle.n, vehicle.p
        self.M = vehicle.M
        self.kinematics = vehicle.kinematics
        self.state_size = 2 * self.n + self.p
        self.substeps = int(substeps)
        if self.substeps < 1:
            raise ValueError("substeps must be ≥ 1")
        params = {k: v for k, v in vehicle.true_parameters.items() if k != "T" and not k.startswith("T_")}
        self.true_parameters = dict(params, **thrusters.parameters([f"{i}" for i in range(self.p)]))

    def set_disturbance(self, tau):
        """External generalised force (n,) added to (1), see the wrapped plant."""
        self.vehicle.set_disturbance(tau)

    def split(self, x):
        n = self.n
        return x[:n], x[n:2 * n], x[2 * n:]

    def derivatives(self, x, u_c):
        """ẋ for the held command u_c: (2), (1), (55)."""
        eta, v, u = self.split(x)
        return np.concatenate((self.kinematics.J(eta) @ v,                # η̇ = J(η)v  (2)
                               self.vehicle.acceleration(eta, v, u),     # (1)
                               self.thrusters.rate(u, u_c)))             # T u̇ + u = κ  (55)

    def measure(self, x):
        """(η, v, v̇, u) at state x."""
        eta, v, u = self.split(x)
        return eta.copy(), v.copy(), self.vehicle.acceleration(eta, v, u), u.copy()

    def initial_state(self, eta0=None, v0=None, u0=None):
        n, p = self.n, self.p
        parts = [np.zeros(n) if eta0 is None else np.asarray(eta0, float).reshape(n),
                 np.zeros(n) if v0 is None else np.asarray(v0, float).reshape(n),
                 np.zeros(p) if u0 is None else np.asarray(u0, float).reshape(p)]
        return np.concatenate(parts)

    def propagate(self, x, u_c, h):
        """Integrate over one hold interval h with u_c held (RK4, ``substeps`` steps)."""
        return rk4_hold(self.derivatives, x, u_c, h, self.substeps)
