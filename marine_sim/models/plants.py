"""Continuous-time plant models: vehicle dynamics (1), kinematics (2) and actuator lag (3).

    M v̇ + C(v) v + D(v) v + g(η) = B u,    η̇ = J(η) v,    T u̇ + u = u_c

State layout ``x = [η (n), v (n), u (p)]``. Between samples u_c is held (zero-order hold) and the state
is integrated with classical RK4 on ``substeps`` equal sub-intervals of the sample (default 20 per
0.1 s, i.e. 5 ms). Against 2000 steps per sample, the error per 0.1 s is below 1e-10 for the 1-DOF
examples at 20 steps and below 1e-8 for the 3-DOF vessel at its 10 steps; the linear ship matches the
matrix exponential to 1e-12 (``test/test_core_math.py``).

Numpy only (no ROS), and nothing of :mod:`marine_adaptive_control`: the vehicles here write M, C, D, g
and the thrust mapping out explicitly from the shared data in :mod:`marine_vehicle_data`, independently
of the controller's regressors and input matrices (``test/test_vehicle_data_agreement.py``).
"""

from __future__ import annotations

import numpy as np

from marine_vehicle_data import nomoto_ship as nomoto_ship_data
from marine_vehicle_data import rov_6dof as rov_6dof_data
from marine_vehicle_data import rov_surge as rov_surge_data
from marine_vehicle_data import vessel_3dof as vessel_3dof_data

from ..faults import NO_FAULTS, FaultError, FaultSchedule
from .kinematics import EulerJ, IdentityJ, PlanarJ, skew
from .thrust import thrust_matrix

DEFAULT_SUBSTEPS = 20


class PlantParameterError(ValueError):
    """A plant parameter is non-finite, of the wrong shape or out of range; the message names it."""


def rk4_hold(f, x, u_c, h, substeps):
    """Integrate ẋ = f(x, u_c) over one hold interval h with u_c held: ``substeps`` classical RK4 steps."""
    u_c = np.asarray(u_c, float)
    dt = h / substeps
    for _ in range(substeps):
        k1 = f(x, u_c)
        k2 = f(x + 0.5 * dt * k1, u_c)
        k3 = f(x + 0.5 * dt * k2, u_c)
        k4 = f(x + dt * k3, u_c)
        x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def _matrix(x, shape, name):
    a = np.array(x, dtype=float)
    if a.shape != tuple(shape):
        raise PlantParameterError(f"{name}: expected shape {tuple(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise PlantParameterError(f"{name}: non-finite entry")
    return a


def _vector(x, n, name):
    a = np.array(x, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    return _matrix(a.reshape(-1) if a.ndim <= 1 else a, (n,), name)


def _positive(x, n, name):
    a = _vector(x, n, name)
    if np.any(a <= 0.0):
        raise PlantParameterError(f"{name}: every entry must be > 0, got {a.tolist()}")
    return a


def _inertia(M, n):
    a = _matrix(M, (n, n), "M")
    if not np.allclose(a, a.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(a).max())):
        raise PlantParameterError("M: must be symmetric")
    if np.linalg.eigvalsh(a).min() <= 0.0:
        raise PlantParameterError("M: must be positive definite")
    return a


class VehiclePlant:
    """A vehicle (1)–(3) with per-actuator time constants.

    Subclasses define :meth:`forces`, returning C(v)v + D(v)v + g(η) (shape (n,)).

    Args:
        M: inertia matrix (n, n), symmetric positive definite.
        B: input matrix (n, p).
        T: actuator time constants (p,), > 0.
        kinematics: J(η).
        true_parameters: name → value, for reports.
        limits: optional actuator limits, any object with arrays ``lower``, ``upper`` and ``rate`` (p,)
            (±inf for none): the actuator clips its command to [lower, upper] and moves no faster than
            ``rate`` (a rate-limited servo): u̇ = clip((clip(u_c) − u)/T, −rate, rate).
        faults: a :class:`marine_sim.faults.FaultSchedule` (None: none): the deviation of the true model at
            time t (:meth:`set_time`), applied from the first hold interval at or after each fault's start.
    """

    #: Whether the plant models a mass or damping step (the one-DOF plants; a multi-DOF plant's C(v) is written
    #: from its nominal masses).
    parameter_faults = False

    def __init__(self, M, B, T, kinematics, true_parameters, substeps=DEFAULT_SUBSTEPS, limits=None, faults=None):
        self.n = kinematics.n
        self.M = _inertia(M, self.n)
        self.B = _matrix(B, (self.n, np.shape(B)[1]), "B")
        self.p = self.B.shape[1]
        self.T = _positive(T, self.p, "T")
        self.kinematics = kinematics
        self.true_parameters = dict(true_parameters)
        self.substeps = int(substeps)
        if self.substeps < 1:
            raise PlantParameterError("substeps must be ≥ 1")
        self._M_inv = np.linalg.inv(self.M)
        self._T_inv = 1.0 / self.T
        self.state_size = 2 * self.n + self.p
        self.tau_ext = np.zeros(self.n)
        self.set_limits(limits)
        self.faults = NO_FAULTS if faults is None else faults
        if not isinstance(self.faults, FaultSchedule):
            raise PlantParameterError(f"faults: expected a FaultSchedule, got {faults!r}")
        try:
            self.faults.check_plant(self.n, self.p, self.parameter_faults)
        except FaultError as exc:
            raise PlantParameterError(str(exc)) from None
        self._nominal = (self.M, self._M_inv, self.B, self.T, self._T_inv)
        self._B_eff = self.B                  # B with each actuator's thrust effectiveness (a thrust loss)
        self._tau = self.tau_ext              # τ_ext plus a fault's constant force
        self._fault_force = None
        self._active = ()

    def set_time(self, t):
        """Apply the faults active at time t (:meth:`marine_sim.faults.FaultSchedule.plant_at`), held over the
        hold interval that starts at t; nothing changes without faults or when the active set is unchanged.
        """
        if not self.faults:
            return
        active = self.faults.active_at(t)
        if active == self._active:
            return
        self._active = active
        self._apply_faults(self.faults.plant_at(t, self.n, self.p))

    def _apply_faults(self, f):
        """Install the deviation ``f`` (:class:`marine_sim.faults.PlantFaults`) over the nominal model."""
        M0, M_inv0, B0, T0, T_inv0 = self._nominal
        self.M, self._M_inv = (M0, M_inv0) if f.mass == 1.0 else (M0 * f.mass, np.linalg.inv(M0 * f.mass))
        eff = np.array(f.effectiveness)
        self._B_eff = B0 if np.all(eff == 1.0) else B0 * eff
        lag = np.array(f.lag)
        self.T, self._T_inv = (T0, T_inv0) if np.all(lag == 1.0) else (T0 * lag, 1.0 / (T0 * lag))
        self._fault_force = np.array(f.force) if any(f.force) else None
        self._tau = self.tau_ext if self._fault_force is None else self.tau_ext + self._fault_force

    def set_disturbance(self, tau):
        """External generalised force τ_ext (n,) (current, wind, waves) added to (1) until changed.

        The caller holds it over each sample (``marine_adaptive_control.core.runner.simulate`` does);
        the controller is not told of it.
        """
        self.tau_ext = _vector(tau, self.n, "disturbance")
        force = getattr(self, "_fault_force", None)
        self._tau = self.tau_ext if force is None else self.tau_ext + force

    def set_limits(self, limits):
        """Install actuator limits (None, or all ±inf: an ideal first-order lag (3))."""
        lim = None
        if limits is not None:
            lim = tuple(np.broadcast_to(np.asarray(getattr(limits, k), float), (self.p,)).copy()
                        for k in ("lower", "upper", "rate"))
            if any(np.any(np.isnan(a)) for a in lim):
                raise PlantParameterError("limits: NaN bound")
            if all(np.all(np.isinf(a)) for a in lim):
                lim = None
        self.limits = None if lim is None else limits
        self._lim = lim

    def actuator_rate(self, u, u_c):
        """u̇ of (3), with the magnitude and rate limits if any."""
        if self.limits is None:
            return (u_c - u) * self._T_inv                        # (3)
        lo, hi, rate = self._lim
        return np.clip((np.clip(u_c, lo, hi) - u) * self._T_inv, -rate, rate)

    # -- model ----------------------------------------------------------------------------------
    def forces(self, eta, v):  # pragma: no cover - interface
        """C(v)v + D(v)v + g(η)."""
        raise NotImplementedError

    def split(self, x):
        n = self.n
        return x[:n], x[n:2 * n], x[2 * n:]

    def acceleration(self, eta, v, u):
        """v̇ = M⁻¹ (B u + τ_ext − C(v)v − D(v)v − g(η))  (1), τ_ext the disturbance (zero by default); with
        faults, M, B (thrust effectiveness) and τ_ext (a constant force) of the time (:meth:`set_time`).
        """
        return self._M_inv @ (self._B_eff @ u + self._tau - self.forces(eta, v))

    def derivatives(self, x, u_c):
        """ẋ for the held command u_c: (2), (1), (3)."""
        eta, v, u = self.split(x)
        return np.concatenate((self.kinematics.J(eta) @ v,       # η̇ = J(η) v   (2)
                               self.acceleration(eta, v, u),    # (1)
                               self.actuator_rate(u, u_c)))     # u̇ = (u_c − u)/T   (3)

    def measure(self, x):
        """(η, v, v̇, u) at state x: the measurements the controller needs."""
        eta, v, u = self.split(x)
        return eta.copy(), v.copy(), self.acceleration(eta, v, u), u.copy()

    def initial_state(self, eta0=None, v0=None, u0=None):
        n, p = self.n, self.p
        return np.concatenate((np.zeros(n) if eta0 is None else _vector(eta0, n, "eta0"),
                               np.zeros(n) if v0 is None else _vector(v0, n, "v0"),
                               np.zeros(p) if u0 is None else _vector(u0, p, "u0")))

    # -- integration ----------------------------------------------------------------------------
    def propagate(self, x, u_c, h):
        """Integrate over one hold interval of length h with u_c held (RK4, ``substeps`` steps)."""
        return rk4_hold(self.derivatives, x, u_c, h, self.substeps)


class ScalarPlant(VehiclePlant):
    """A 1-DOF, 1-actuator plant integrated on Python floats (the same RK4, ~30x less overhead).

    Subclasses define :meth:`accel_scalar` (v̇ from η, v, u as floats) and :meth:`_set_damping`.
    With faults, the actuator's force is its effectiveness × u, the inertia m × factor and the damping
    × factor (:meth:`_apply_faults`); ``marine_sim.models.batch_plants.BatchScalarPlant`` applies the same
    deviation with the same operations.
    """

    parameter_faults = True

    def _init_scalar(self, m, damping):
        """The nominal m and damping coefficient (floats) the faults scale."""
        self._m0, self._d0 = float(m), float(damping)
        self._m_inv = 1.0 / self._m0
        self._eff = 1.0

    def _set_damping(self, d):  # pragma: no cover - interface
        raise NotImplementedError

    def _apply_faults(self, f):
        """:meth:`VehiclePlant._apply_faults`, and the float copies the RK4 on floats reads: 1/(m·factor), the
        damping × factor and the effectiveness.
        """
        super()._apply_faults(f)
        self._m_inv = 1.0 / (self._m0 * f.mass)
        self._M_inv = np.array([[self._m_inv]])
        self._set_damping(self._d0 * f.damping)
        self._eff = float(f.effectiveness[0])

    @property
    def current_parameters(self) -> dict:
        """The true parameters of the plant now (the nominal ones scaled by the faults active)."""
        out = dict(self.true_parameters)
        (m_name, d_name, t_name) = out
        out.update({m_name: 1.0 / self._m_inv, d_name: self._current_damping(), t_name: float(self.T[0])})
        return out

    def accel_scalar(self, eta, v, u):  # pragma: no cover - interface
        raise NotImplementedError

    def propagate(self, x, u_c, h):
        """RK4 over ``substeps`` sub-intervals with u_c held, on floats (same scheme as the base class)."""
        e, v, u = float(x[0]), float(x[1]), float(x[2])
        uc = float(np.asarray(u_c).reshape(-1)[0])
        ti = float(self._T_inv[0])
        tau = float(self._tau[0]) * float(self._M_inv[0, 0])
        acc = self.accel_scalar
        if self._eff != 1.0:                                     # a thrust loss: the force is eff·u
            base, eff = acc, self._eff

            def acc(e_, v_, u_):
                return base(e_, v_, u_ * eff)
        if self.limits is None:
            def act(u_):
                return (uc - u_) * ti                            # (3)
        else:
            lo, hi, rate = float(self._lim[0][0]), float(self._lim[1][0]), float(self._lim[2][0])
            ucl = min(max(uc, lo), hi)

            def act(u_):
                return min(max((ucl - u_) * ti, -rate), rate)   # (3) with magnitude and rate limits
        dt = h / self.substeps
        for _ in range(self.substeps):
            k1e, k1v, k1u = v, acc(e, v, u) + tau, act(u)
            e2, v2, u2 = e + 0.5 * dt * k1e, v + 0.5 * dt * k1v, u + 0.5 * dt * k1u
            k2e, k2v, k2u = v2, acc(e2, v2, u2) + tau, act(u2)
            e3, v3, u3 = e + 0.5 * dt * k2e, v + 0.5 * dt * k2v, u + 0.5 * dt * k2u
            k3e, k3v, k3u = v3, acc(e3, v3, u3) + tau, act(u3)
            e4, v4, u4 = e + dt * k3e, v + dt * k3v, u + dt * k3u
            k4e, k4v, k4u = v4, acc(e4, v4, u4) + tau, act(u4)
            e += dt / 6.0 * (k1e + 2.0 * k2e + 2.0 * k3e + k4e)
            v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            u += dt / 6.0 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u)
        return np.array([e, v, u])


def _damping_terms(extra, names):
    """The optional damping/bias terms a scalar plant was given beyond its paper form (name → float, nonzero)."""
    return {k: float(extra[k]) for k in names if float(extra.get(k, 0.0)) != 0.0}


class RovSurgePlant(ScalarPlant):
    """Example 1, (40)–(41): m v̇ + d₀|v|v = u, T u̇ + u = u_c; η = x (surge position).

    Optionally (keywords) linear damping ``d1`` and a constant bias ``b``: m v̇ + d₁ v + d₀|v|v + b = u (the
    regressor forms of ``marine_adaptive_control.core.regressors.ScalarDampingRegressor``).
    """

    DEFAULTS = rov_surge_data.DATA.true_values

    def __init__(self, m=DEFAULTS["m"], d0=DEFAULTS["d0"], T=DEFAULTS["T"], d1=0.0, b=0.0, **kw):  # kw: substeps
        extra = _damping_terms({"d1": d1, "b": b}, ("d1", "b"))
        super().__init__([[m]], [[1.0]], [T], IdentityJ(1), {"m": m, "d0": d0, "T": T, **extra}, **kw)
        self.d0 = float(d0)
        self._init_scalar(m, d0)
        self.d1, self.b = float(d1), float(b)
        if extra:
            self.accel_scalar = self._accel_extra

    def _set_damping(self, d):
        self.d0 = d

    def _current_damping(self):
        return self.d0

    def forces(self, eta, v):
        f = self.d0 * np.abs(v) * v                     # D(v)v = d₀|v|v
        return f + self.d1 * v + self.b if self.d1 or self.b else f   # + d₁ v + b

    def accel_scalar(self, eta, v, u):
        return (u - self.d0 * abs(v) * v) * self._m_inv  # (40)

    def _accel_extra(self, eta, v, u):
        return (u - self.d1 * v - self.d0 * abs(v) * v - self.b) * self._m_inv


class NomotoShipPlant(ScalarPlant):
    """Example 2, (44)–(45): m ψ̈ + d ψ̇ = δ, T δ̇ + δ = δ_c; η = ψ, v = r.

    From Nomoto's model (42)–(43) with m = T₁/K and d = 1/K. Optionally (keywords) quadratic yaw damping ``d0``
    and a constant rudder offset / current moment ``b``: m ṙ + d r + d₀|r|r + b = δ.
    """

    DEFAULTS = nomoto_ship_data.DATA.true_values

    def __init__(self, m=DEFAULTS["m"], d=DEFAULTS["d"], T=DEFAULTS["T"], d0=0.0, b=0.0, **kw):
        extra = _damping_terms({"d0": d0, "b": b}, ("d0", "b"))
        super().__init__([[m]], [[1.0]], [T], IdentityJ(1), {"m": m, "d": d, "T": T, **extra}, **kw)
        self.d = float(d)
        self._init_scalar(m, d)
        self.d0, self.b = float(d0), float(b)
        if extra:
            self.accel_scalar = self._accel_extra

    def _set_damping(self, d):
        self.d = d

    def _current_damping(self):
        return self.d

    def forces(self, eta, v):
        f = self.d * v                                  # D v = d r
        return f + self.d0 * np.abs(v) * v + self.b if self.d0 or self.b else f   # + d₀|r|r + b

    def accel_scalar(self, eta, v, u):
        return (u - self.d * v) * self._m_inv           # (44)

    def _accel_extra(self, eta, v, u):
        return (u - self.d * v - self.d0 * abs(v) * v - self.b) * self._m_inv


#: Default true parameters of the 3-DOF vessel (see :mod:`marine_vehicle_data.vessel_3dof`).
VESSEL_3DOF_DEFAULTS = dict(vessel_3dof_data.DATA.true_values)


def _split_params(params, defaults, vehicle):
    """(plant keyword arguments, full parameter map) from a constructor's ``**params``."""
    kw = {k: params.pop(k) for k in ("substeps", "limits", "faults") if k in params}
    unknown = set(params) - set(defaults)
    if unknown:
        raise ValueError(f"unknown {vehicle} parameters {sorted(unknown)}")
    return kw, dict(defaults, **params)


class Vessel3DOFPlant(VehiclePlant):
    """Horizontal-plane vessel with four thrusters (:mod:`marine_vehicle_data.vessel_3dof`).

    M = [[m11, 0, 0], [0, m22, m23], [0, m23, m33]], D = diag(d11, d22, d33),
    C(v) = [[0, 0, −(m22 v + m23 r)], [0, 0, m11 u], [m22 v + m23 r, −m11 u, 0]].
    """

    ACTUATORS = vessel_3dof_data.DATA.time_constant_names

    def __init__(self, geometry=None, **params):
        kw, p = _split_params(params, VESSEL_3DOF_DEFAULTS, vessel_3dof_data.DATA.name)
        M = [[p["m11"], 0.0, 0.0], [0.0, p["m22"], p["m23"]], [0.0, p["m23"], p["m33"]]]
        thrusters = vessel_3dof_data.thrusters(**dict(vessel_3dof_data.GEOMETRY, **(geometry or {})))
        B = thrust_matrix(thrusters, vessel_3dof_data.DATA.dof_names)     # (X, Y, N) per thruster
        super().__init__(M, B, [p[k] for k in self.ACTUATORS], PlanarJ(), p, **kw)
        self.p_ = p
        self.D = np.diag([p["d11"], p["d22"], p["d33"]])

    def coriolis(self, v):
        p = self.p_
        c = p["m22"] * v[1] + p["m23"] * v[2]
        return np.array([[0.0, 0.0, -c], [0.0, 0.0, p["m11"] * v[0]], [c, -p["m11"] * v[0], 0.0]])

    def forces(self, eta, v):
        return self.coriolis(v) @ v + self.D @ v        # C(v)v + D v  (g = 0 at the surface)


#: Default true parameters of the 6-DOF ROV (see :mod:`marine_vehicle_data.rov_6dof`).
ROV_6DOF_DEFAULTS = dict(rov_6dof_data.DATA.true_values)


class Rov6DOFPlant(VehiclePlant):
    """6-DOF ROV with eight thrusters (:mod:`marine_vehicle_data.rov_6dof`).

    M = diag(m1 … m6), C(v) = [[0, −S(M₁v₁)], [−S(M₁v₁), −S(M₂v₂)]], D = diag(d1 … d6),
    g(η) = [0, 0, 0, W·BG cosθ sinφ, W·BG sinθ, 0]; Euler-angle kinematics J(η) (2).
    """

    def __init__(self, geometry=None, **params):
        kw, p = _split_params(params, ROV_6DOF_DEFAULTS, rov_6dof_data.DATA.name)
        data = rov_6dof_data.DATA
        thrusters = rov_6dof_data.thrusters(**dict(rov_6dof_data.GEOMETRY, **(geometry or {})))
        B = thrust_matrix(thrusters, data.dof_names)                      # (X, Y, Z, K, M, N) per thruster
        M = np.diag([p[f"m{i}"] for i in range(1, 7)])
        super().__init__(M, B, [p[k] for k in data.time_constant_names], EulerJ(), p, **kw)
        self.D = np.diag([p[f"d{i}"] for i in range(1, 7)])
        self.w_bg = p["w_bg"]

    def coriolis(self, v):
        m = np.diag(self.M)
        C = np.zeros((6, 6))
        S1 = skew(m[:3] * v[:3])
        C[:3, 3:] = -S1
        C[3:, :3] = -S1
        C[3:, 3:] = -skew(m[3:] * v[3:])
        return C

    def restoring(self, eta):
        phi, theta = eta[3], eta[4]
        return np.array([0.0, 0.0, 0.0, self.w_bg * np.cos(theta) * np.sin(phi), self.w_bg * np.sin(theta), 0.0])

    def forces(self, eta, v):
        return self.coriolis(v) @ v + self.D @ v + self.restoring(eta)   # C(v)v + D v + g(η)
