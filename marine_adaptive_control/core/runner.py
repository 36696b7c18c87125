"""The sampled-loop runner: controller at a fixed rate, zero-order hold on u_c, plant integrated in between.

The plant is any object with ``measure(x) -> (η, v, v̇, u)``, ``propagate(x, u_c, h) -> x`` and
``initial_state()`` (see :mod:`marine_sim.models`); the core does not import the simulator.

The log (:class:`SampleLog`) preallocates its arrays and doubles them when full, so its memory and the
run time grow linearly with the run length.
"""

from __future__ import annotations

import math

import numpy as np

from .controller import SampledController
from .estimation import align_to_now
from .learning_status import GROUPS, OFF, LearningMonitorConfig, reference_moving, step_codes


class SampleLog:
    """Column store of per-sample arrays, grown by doubling (amortised O(1) per sample).

    Args:
        shapes: field name → shape of one sample's value (``()`` for a scalar).
        capacity: initial number of rows.
    """

    def __init__(self, shapes: dict, capacity: int = 1024):
        self.shapes = {k: tuple(v) for k, v in shapes.items()}
        self._cap = max(1, int(capacity))
        self._data = {k: np.empty((self._cap,) + s) for k, s in self.shapes.items()}
        self.size = 0

    def append(self, **row):
        if self.size == self._cap:
            self._cap *= 2
            for k, a in self._data.items():
                grown = np.empty((self._cap,) + a.shape[1:])
                grown[: self.size] = a[: self.size]
                self._data[k] = grown
        i = self.size
        for k, a in self._data.items():
            a[i] = row[k]
        self.size += 1

    def __getitem__(self, key) -> np.ndarray:
        return self._data[key][: self.size]

    def __len__(self):
        return self.size

    @property
    def nbytes(self) -> int:
        """Bytes held (capacity included)."""
        return sum(a.nbytes for a in self._data.values())

    def as_dict(self) -> dict:
        return {k: self[k].copy() for k in self._data}


def log_shapes(n: int, p: int, q: int) -> dict:
    """The fields :func:`simulate` records."""
    return {"t": (), "eta": (n,), "v": (n,), "v_dot": (n,), "u": (p,), "u_c": (p,), "u_d": (p,),
            "u_tilde": (p,), "error": (n,), "eta_tilde": (n,), "x_d": (n,), "x_d_dot": (n,), "setpoint": (n,),
            "theta_hat": (q,), "T_hat": (p,), "learning": (len(GROUPS),), "reference_moving": ()}


def simulate(plant, controller: SampledController, schedule, duration: float, x0=None, *,
             noise_std=None, rng=None, sensors=None, align=True, progress=None, diverge_at: float = 1e6,
             disturbance=None, moving_level: float = LearningMonitorConfig.moving_level) -> SampleLog:
    """Run the sampled closed loop for ``duration`` seconds.

    Args:
        plant: plant model (see module doc).
        controller: the sampled controller (its sample time h is the loop's).
        schedule: t → set-point (n,), e.g. :class:`~.reference.SetpointSchedule`.
        duration: run length [s]; ``round(duration / h) + 1`` samples are taken.
        x0: initial plant state, default ``plant.initial_state()``.
        noise_std: optional dict ``{"v": σ, "v_dot": σ, "eta": σ, "u": σ}`` of white measurement noise.
        rng: ``numpy.random.Generator`` for the noise.
        sensors: optional sensor suite (duck-typed, e.g. ``marine_sim.sensors.SensorSuite``) instead of
            ``noise_std``: ``needed_instants(t0, t1, reads) -> [(s, {quantity: index})]``,
            ``sample(quantity, index, value)`` and ``read(t, η, v, v̇, u) -> (η, v, v̇ or None, u)``. The
            plant is evaluated at each needed sensor instant inside the hold interval (the interval is
            split there), so each quantity is measured at its own rate, with its own noise, bias and
            delay. A ``None`` v̇ (no acceleration sensor) is passed on to the controller, which then
            estimates v̇ itself (:mod:`.estimation`).
        align: with ``sensors``, predict each held/delayed sample to the read instant by its age
            (``sensors.ages(t)``, :func:`~.estimation.align_to_now`).
        progress: optional callable ``(fraction_done)`` called about 20 times.
        diverge_at: stop early (the log ends there) when |state| exceeds this: the loop went unstable.
        disturbance: optional t → τ_ext (n,), held over each sample (``plant.set_disturbance``).
        moving_level: the reference's excitation level above which the log's ``reference_moving`` is 1
            (:mod:`.learning_status`; the log's ``learning`` holds each step's status codes (θ̂, T̂)).

    A plant with ``set_time(t)`` (its scheduled faults, ``marine_sim.faults``) is told each sample's time t
    before it is measured and propagated over the hold interval from t.
    """
    h = controller.h
    steps = int(round(duration / h))
    veh = controller.law.vehicle
    log = SampleLog(log_shapes(veh.n, veh.p, veh.regressor.q), capacity=steps + 1)
    x = plant.initial_state() if x0 is None else np.array(x0, float)
    noise_std = {k: float(s) for k, s in (noise_std or {}).items() if s}
    if noise_std and rng is None:
        rng = np.random.default_rng(0)
    if sensors is not None and noise_std:
        raise ValueError("give either sensors or noise_std, not both")
    ahead = read_horizon(sensors, h) if sensors is not None else 0
    u_c_prev = None
    every = max(1, steps // 20)
    set_time = getattr(plant, "set_time", None)
    for k in range(steps + 1):
        t = k * h
        if set_time is not None:
            set_time(t)
        eta, v, v_dot, u = plant.measure(x)
        if sensors is not None:
            if k == 0:
                take_samples(sensors, -1.0, 0.0, [0.0], x, plant, 0.0)
            eta_m, v_m, v_dot_m, u_m = sensors.read(t, eta, v, v_dot, u)
            if align and hasattr(sensors, "ages"):   # held / delayed samples predicted to t
                eta_m, v_m, v_dot_m, u_m = align_to_now(controller, eta_m, v_m, v_dot_m, u_m, sensors.ages(t),
                                                        u_c_prev, getattr(sensors, "window_ages", lambda t: None)(t))
        elif noise_std:
            meas = {"eta": eta, "v": v, "v_dot": v_dot, "u": u}
            for key, s in noise_std.items():
                meas[key] = meas[key] + rng.normal(0.0, s, meas[key].shape)
            eta_m, v_m, v_dot_m, u_m = meas["eta"], meas["v"], meas["v_dot"], meas["u"]
        else:
            eta_m, v_m, v_dot_m, u_m = eta, v, v_dot, u
        sp = schedule(t)
        theta_hat, T_hat = controller.theta_hat, controller.T_hat
        out = controller.step(eta_m, v_m, v_dot_m, u_m, sp)
        u_c_prev = out.u_c
        ref = controller.last_reference
        log.append(t=t, eta=eta, v=v, v_dot=v_dot, u=u, u_c=out.u_c, u_d=out.u_d, u_tilde=out.u_tilde,
                   error=out.error, eta_tilde=out.eta_tilde, x_d=ref[0], x_d_dot=ref[1], setpoint=sp,
                   theta_hat=theta_hat, T_hat=T_hat, **learning_fields(controller, theta_hat, T_hat, moving_level))
        if progress is not None and k % every == 0:
            progress(k / steps if steps else 1.0)
        if k == steps:
            break
        if disturbance is not None:
            plant.set_disturbance(disturbance(t))
        if sensors is None:
            x = plant.propagate(x, out.u_c, h)
        else:
            reads = [(k + 1 + j) * h for j in range(ahead)]
            x = take_samples(sensors, t, t + h, reads, x, plant, out.u_c)
        if not np.all(np.isfinite(x)) or np.abs(x).max() > diverge_at:
            break
    return log


def learning_fields(controller, theta_hat, T_hat, moving_level) -> dict:
    """The log's ``learning`` (the step's status codes, :mod:`.learning_status`) and ``reference_moving``; a
    controller other than :class:`SampledController` (a baseline, e.g. :class:`~.pid_baseline.PerAxisPID`) adapts
    nothing: ``off``.
    """
    if not isinstance(controller, SampledController):
        return {"learning": np.full(len(GROUPS), OFF), "reference_moving": False}
    return {"learning": step_codes(controller, theta_hat, T_hat),
            "reference_moving": reference_moving(controller, moving_level)}


def read_horizon(sensors, h) -> int:
    """How many future controller reads can see a sample taken in the current hold interval."""
    span = 0.0
    for ch in getattr(sensors, "channels", {}).values():
        span = max(span, getattr(ch, "delay_s", 0.0) + (getattr(ch, "period", None) or 0.0))
    return math.ceil(span / h) + 2


def take_samples(sensors, t0, t1, reads, x, plant, u_c):
    """Integrate from t0 to t1 (u_c held), stopping at each sensor instant in (t0, t1] to sample it."""
    t = max(t0, 0.0)
    for s, due in sensors.needed_instants(t0, t1, reads):
        if s > t + 1e-12:
            x = plant.propagate(x, u_c, s - t)
            t = s
        meas = dict(zip(("eta", "v", "v_dot", "u"), plant.measure(x)))
        for q, i in due.items():   # q: a channel's key, its quantity or a part of it ("eta[0,1]")
            sensors.sample(q, i, meas[sensors.channels[q].quantity] if q not in meas else meas[q])
    if t1 > t + 1e-12:
        x = plant.propagate(x, u_c, t1 - t)
    return x


def settling_time(t, estimate, true_value, tol: float):
    """Earliest time after which |estimate − true| ≤ tol·|true| at every later sample; None if never.

    ``estimate`` shape (N,), ``true_value`` scalar (≠ 0).
    """
    bad = np.abs(np.asarray(estimate) - true_value) > tol * abs(true_value)
    if bad[-1]:
        return None
    idx = np.flatnonzero(bad)
    return float(t[0]) if idx.size == 0 else float(t[idx[-1] + 1])


def relearning_time(t, estimates, truth_after, t_fault: float, tol: float):
    """How long after a parameter step at ``t_fault`` every estimate is back within ``tol`` of the new truth for
    good: the earliest Δ ≥ 0 after which |estimate_j − truth_j| ≤ tol·|truth_j| for every j at every sample from
    t_fault + Δ on; None if never (by the end of the log).

    ``estimates`` (N, k), ``truth_after`` (k,) the true values after the step (each ≠ 0).
    """
    t = np.asarray(t, float)
    est = np.asarray(estimates, float).reshape(t.size, -1)
    truth = np.asarray(truth_after, float)
    after = t >= t_fault - 1e-9
    bad = (np.abs(est - truth) > tol * np.abs(truth)).any(axis=1) & after
    if not after.any() or bad[-1]:
        return None
    idx = np.flatnonzero(bad)
    return 0.0 if idx.size == 0 else float(t[idx[-1] + 1] - t_fault)


def rms(x) -> float:
    x = np.asarray(x, float)
    return math.sqrt(float(np.mean(x * x))) if x.size else float("nan")


def simulate_continuous(plant, law, reference, theta0, T0, duration: float, dt: float, x0=None,
                        record_every: int = 1):
    """Continuous-time closed loop: the law (without hold correction) evaluated at every RK4 stage.

    Used to check the paper's continuous-time claims (Lyapunov functions (4), (17), (27)). The
    augmented state [x, θ̂, T̂] is integrated with RK4 at step ``dt``.

    Args:
        plant: plant model with ``state_size``, ``measure(x)``, ``derivatives(x, u_c)`` and
            ``initial_state()`` (see module doc).
        law: :class:`~.laws.CascadedLaw` with ``hold_correction=False``.
        reference: t → tuple of desired derivatives ((v_d, v̇_d, v̈_d) or (η_d, …, η⃛_d)), each (n,).
        theta0: initial parameter estimate θ̂(0) (q,).
        T0: initial actuator time-constant estimate T̂(0) (p,).
        duration: run length [s]; ``round(duration / dt)`` RK4 steps are taken.
        dt: RK4 step [s].
        x0: initial plant state, default ``plant.initial_state()``.
        record_every: keep every ``record_every``-th step in the returned arrays (the initial state is always kept).

    Returns:
        dict of arrays: ``t`` (N,), ``x`` (N, state), ``theta_hat`` (N, q), ``T_hat`` (N, p).
    """
    if law.hold_correction:
        raise ValueError("simulate_continuous needs a continuous-time law (hold_correction=False)")
    q = law.vehicle.regressor.q
    nx = plant.state_size

    def f(t, z):
        x, th, Th = z[:nx], z[nx:nx + q], z[nx + q:]
        eta, v, v_dot, u = plant.measure(x)
        out = law.evaluate(th, Th, eta, v, v_dot, u, reference(t), checked=True)
        return np.concatenate((plant.derivatives(x, out.u_c), out.theta_dot, out.T_dot))

    x0 = plant.initial_state() if x0 is None else np.asarray(x0, float)
    z = np.concatenate((x0, np.asarray(theta0, float), np.asarray(T0, float)))
    steps = int(round(duration / dt))
    rows = [(0.0, z.copy())]
    for k in range(steps):
        t = k * dt
        k1 = f(t, z)
        k2 = f(t + 0.5 * dt, z + 0.5 * dt * k1)
        k3 = f(t + 0.5 * dt, z + 0.5 * dt * k2)
        k4 = f(t + dt, z + dt * k3)
        z = z + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        if (k + 1) % record_every == 0:
            rows.append(((k + 1) * dt, z.copy()))
    t = np.array([r[0] for r in rows])
    Z = np.array([r[1] for r in rows])
    return {"t": t, "x": Z[:, :nx], "theta_hat": Z[:, nx:nx + q], "T_hat": Z[:, nx + q:]}
