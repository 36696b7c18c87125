"""Per-actuator health: OK, degraded or failed, from the actuator channel, the force it makes and T̂.

Two faults of an actuator are observable from different signals (``marine_sim.faults``, the plant's
``PlantFaults``):

* a **slower actuator** (``lag_step``: T × factor) and a **dead actuator** (its state stays where it is
  whatever the command) show in the actuator channel: the measured actuator state u does not follow the
  command u_c as the model T̂ u̇ + u = u_c (3) says it should;
* a **loss of thrust effectiveness** (``thrust_loss``: the force is (1 − loss) B u) does *not* show there —
  the actuator state still follows its command; only the vehicle's response shows it: the force the vehicle
  feels, Φ(v̇, v, v, η) θ̂ (the model of (7)/(30) at the current estimates), is no longer B u.

Each is measured as a **following gain** over a sliding window, a least-squares gain with its standard error:

* actuator channel, per actuator: the measured increment Δu_k = u_k − u_{k−1} regressed on the predicted one
  δ_k = û_k − u_{k−1}, û_k = u_c + (u_{k−1} − u_c) e^{−h/T̂} (the exact hold-interval solution of (3), the
  predicted step clipped to the rate limit); g_u = Σ Δu δ / Σ δ². Healthy: g_u ≈ 1; an actuator three times
  slower than T̂: g_u ≈ 1/3 until T̂ follows; a dead one: g_u ≈ 0;
* force channel, all actuators at once: f_k = Φ(v̇_k, v_k, v_k, η_k) θ̂ regressed on B diag(u_k) (v̇ the
  central difference of the measured v, so the sample is judged one control step late); g_f (p,) is each
  actuator's effectiveness. Healthy: ≈ 1 once θ̂ has converged; a failed thruster: ≈ 0. Judged only on a
  vehicle with no more actuators than DOF (see :attr:`ActuatorHealthMonitor.force_attributable`).

A gain is *judged* only on a window whose standard error is at most ``max_standard_error`` (the window excites
the channel: at rest, or with the actuator still, nothing is judged and the status holds). The actuator's
status is the worst of its conditions, each held for its persistence before it is raised; a degraded
condition clears after ``clear_s`` without it, a failed one stays until the monitor is made anew (a restart:
the operator's acknowledgement — once a thruster has failed the law re-learns θ̂ to explain the missing
force, and Φθ̂ would then call the dead thruster effective again):

==========  =====  =====================================================================================
status      level  condition (:class:`ActuatorHealthConfig`)
==========  =====  =====================================================================================
``failed``  ERROR  g_u < ``failed_gain`` (u does not follow u_c) or g_f < ``failed_gain`` (no force), for
                   ``failed_persist_s``
``degraded``WARN   g_u < ``degraded_gain`` for ``degraded_persist_s`` (slower than T̂), or T̂ ≥
                   ``degraded_factor`` × the commissioned T with σ(ln T̂) ≤ ``max_log_sigma`` for
                   ``degraded_persist_s`` (slower than commissioned, and the identifier is sure of it)
``ok``      OK     none of these
==========  =====  =====================================================================================

The force channel and the degraded conditions are judged only after ``settle_s`` (θ̂ and T̂ start from a
guess — half the truth in the shipped runs — and until they have converged Φθ̂ explains only part of the
force and the actuator follows "slower than T̂"); a dead actuator (the state channel's failed) is judged from
the first window on. A thrust loss short of
failure is not reported as degraded: θ̂ of a one-actuator vehicle absorbs it (the law re-learns the vehicle as
a heavier, more damped one with the same force) and nothing tells the two apart. Numpy only.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .supervisor import LEVEL_OK, LEVEL_WARN

#: Statuses by code (the index); the code is also the diagnostic level (OK 0, WARN 1, ERROR 2).
STATUSES = ("ok", "degraded", "failed")
OK, DEGRADED, FAILED = range(len(STATUSES))
LEVEL_ERROR = 2


@dataclass(frozen=True)
class ActuatorHealthConfig:
    """What the health monitor judges and when (rationale: docs/notes/actuator-health.md, "Thresholds").

    Args:
        sample_time_s: the controller's sample time h [s].
        T_nominal: the commissioned time constant of each actuator [s] (p,).
        window_s: the window each following gain is taken over [s].
        max_standard_error: a window's gain is judged only when its standard error is at most this.
        failed_gain: a following gain below this is a failed actuator (0: nothing follows).
        degraded_gain: an actuator-channel gain below this is an actuator slower than T̂ (1/3: three times).
        degraded_factor: T̂ at or above this many times the commissioned T is degraded.
        max_log_sigma: ... when the identifier's σ(ln T̂) is at most this (None: the σ is not known, T̂ alone).
        failed_persist_s, degraded_persist_s: how long a condition holds before it is raised [s].
        clear_s: how long a raised condition must be absent before it clears [s].
        settle_s: the force channel and the degraded conditions are judged from this time on [s] (θ̂ and T̂
            have converged).
    """

    sample_time_s: float
    T_nominal: tuple
    window_s: float = 2.0
    max_standard_error: float = 0.1
    failed_gain: float = 0.2
    degraded_gain: float = 0.6
    degraded_factor: float = 2.0
    max_log_sigma: float = 0.2
    failed_persist_s: float = 1.0
    degraded_persist_s: float = 5.0
    clear_s: float = 10.0
    settle_s: float = 30.0

    def __post_init__(self):
        T = tuple(float(x) for x in np.atleast_1d(np.asarray(self.T_nominal, float)))
        if not T or not all(np.isfinite(x) and x > 0 for x in T):
            raise ValueError(f"ActuatorHealthConfig.T_nominal must be finite values > 0, got {self.T_nominal!r}")
        object.__setattr__(self, "T_nominal", T)
        for name in ("sample_time_s", "window_s", "max_standard_error", "degraded_factor", "max_log_sigma",
                     "failed_persist_s", "degraded_persist_s", "clear_s"):
            x = getattr(self, name)
            if not (isinstance(x, (int, float)) and np.isfinite(x) and x > 0.0):
                raise ValueError(f"ActuatorHealthConfig.{name} must be finite and > 0, got {x!r}")
        if not 0.0 < self.failed_gain < self.degraded_gain < 1.0:
            raise ValueError("ActuatorHealthConfig needs 0 < failed_gain < degraded_gain < 1, got "
                             f"{self.failed_gain!r}, {self.degraded_gain!r}")
        if not (np.isfinite(self.settle_s) and self.settle_s >= 0.0):
            raise ValueError(f"ActuatorHealthConfig.settle_s must be ≥ 0, got {self.settle_s!r}")

    def samples(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.sample_time_s)))


def following_gain(measured, predicted):
    """(g, standard error) of the least-squares gain of ``measured`` on ``predicted`` (1-D); (nan, inf) when the
    prediction carries nothing or there are fewer than 3 samples.
    """
    y, x = np.asarray(measured, float), np.asarray(predicted, float)
    sxx = float(x @ x)
    if y.size < 3 or sxx <= 0.0:
        return float("nan"), float("inf")
    g = float(x @ y) / sxx
    res = y - g * x
    return g, float(np.sqrt(float(res @ res) / (y.size - 1) / sxx))


def predicted_state(u_prev, u_c, T_hat, h, rate=None):
    """û after one hold interval h from ``u_prev`` under the held command (3) with T̂, the step clipped to
    ``rate`` · h (the rate limit; None or inf: none).
    """
    u_prev, u_c, T = (np.asarray(a, float) for a in (u_prev, u_c, T_hat))
    step = (u_c - u_prev) * (1.0 - np.exp(-h / T))
    if rate is not None:
        lim = np.asarray(rate, float) * h
        step = np.clip(step, -lim, lim)
    return u_prev + step


class _Condition:
    """A condition raised after ``persist`` judged samples in a row and cleared after ``clear`` judged without
    (never, when it ``latches``).
    """

    def __init__(self, persist: int, clear: int, latches: bool = False):
        self.persist, self.clear, self.latches = persist, clear, latches
        self.on, self.run, self.off_run = False, 0, 0

    def judge(self, bad):
        """``bad``: True / False, or None (not judged: nothing changes)."""
        if bad is None:
            return
        if bad:
            self.run += 1
            self.off_run = 0
            if self.run >= self.persist:
                self.on = True
        else:
            self.run = 0
            self.off_run += 1
            if self.off_run >= self.clear and not self.latches:
                self.on = False


class ActuatorHealthMonitor:
    """Per-actuator health over sliding windows, fed once per control step (:meth:`update`).

    ``regressor`` and ``B`` are the vehicle's (Φ of (7)/(30) and the thrust matrix); ``rate`` the actuators' rate
    limits (None: none). :meth:`actuator` gives one actuator's figures, :meth:`summary` all of them with each
    status change of the run.
    """

    def __init__(self, config: ActuatorHealthConfig, regressor, B, rate=None):
        if not isinstance(config, ActuatorHealthConfig):
            raise TypeError(f"config must be an ActuatorHealthConfig, got {config!r}")
        self.config, self.regressor = config, regressor
        self.B = np.atleast_2d(np.asarray(B, float))
        p = self.B.shape[1]
        if len(config.T_nominal) != p:
            raise ValueError(f"T_nominal has {len(config.T_nominal)} values, the vehicle {p} actuators")
        self.p = p
        #: the force channel judges an actuator only when there are no more actuators than DOF: on an
        #: over-actuated vehicle the allocation keeps u in the range of Bᵀ and the lost force of one thruster was
        #: measured to be attributed to another (docs/notes/actuator-health.md, "Measured")
        self.force_attributable = p <= self.B.shape[0]
        self.rate = None if rate is None else np.broadcast_to(np.asarray(rate, float), (p,)).copy()
        c, w = config, config.samples(config.window_s)
        self._du = deque(maxlen=w)          # (Δu (p,), δ (p,)) of the actuator channel
        self._force = deque(maxlen=w)       # (f (n,), B diag(u) (n, p)) of the force channel
        self._prev = None                   # (u, u_c, T̂) of the previous step
        self._vel = deque(maxlen=3)         # (η, v, u, θ̂) of the last steps, for the central difference of v
        self._cond = [{"u_failed": _Condition(c.samples(c.failed_persist_s), c.samples(c.clear_s), latches=True),
                       "force_failed": _Condition(c.samples(c.failed_persist_s), c.samples(c.clear_s), latches=True),
                       "u_slow": _Condition(c.samples(c.degraded_persist_s), c.samples(c.clear_s)),
                       "T_high": _Condition(c.samples(c.degraded_persist_s), c.samples(c.clear_s))}
                      for _ in range(p)]
        self.status = [OK] * p
        self._since = [0] * p
        self.gain_u = np.full(p, np.nan)
        self.se_u = np.full(p, np.inf)
        self.gain_f = np.full(p, np.nan)
        self.se_f = np.full(p, np.inf)
        self.residual = np.full(p, np.nan)
        self.T_hat = np.full(p, np.nan)
        self.log_sigma = np.full(p, np.nan)
        self.changes = []                   # (t [s], actuator, status, reason)
        self.samples = 0

    # -- channels --------------------------------------------------------------------------------
    def _actuator_channel(self, u, u_c, T_hat):
        h = self.config.sample_time_s
        if self._prev is not None:
            u0, uc0, T0 = self._prev
            pred = predicted_state(u0, uc0, T0, h, self.rate)
            self._du.append((u - u0, pred - u0, u - pred))
        self._prev = (u, u_c, T_hat)
        if len(self._du) < 3:
            return
        du = np.array([d[0] for d in self._du])
        dp = np.array([d[1] for d in self._du])
        res = np.array([d[2] for d in self._du])
        for j in range(self.p):
            self.gain_u[j], self.se_u[j] = following_gain(du[:, j], dp[:, j])
        self.residual = np.sqrt(np.mean(res * res, axis=0))

    def _force_channel(self, eta, v, u, theta_hat):
        h = self.config.sample_time_s
        self._vel.append((eta, v, u, theta_hat))
        if len(self._vel) < 3:
            return
        (_, v0, _, _), (e1, v1, u1, th1), (_, v2, _, _) = self._vel
        v_dot = (v2 - v0) / (2.0 * h)
        f = self.regressor.phi(v_dot, v1, v1, e1) @ th1
        A = self.B * u1[None, :]
        if np.all(np.isfinite(f)) and np.all(np.isfinite(A)):
            self._force.append((f, A))
        if len(self._force) < 3:
            return
        F = np.concatenate([x[0] for x in self._force])
        A = np.concatenate([x[1] for x in self._force])
        AtA = A.T @ A
        if np.linalg.matrix_rank(AtA) < self.p:     # an actuator not excited in this window: judge one by one
            for j in range(self.p):
                self.gain_f[j], self.se_f[j] = following_gain(F - np.delete(A, j, axis=1) @ np.ones(self.p - 1),
                                                              A[:, j])
            return
        g = np.linalg.solve(AtA, A.T @ F)
        res = F - A @ g
        dof = max(1, F.size - self.p)
        cov = np.linalg.inv(AtA) * float(res @ res) / dof
        self.gain_f, self.se_f = g, np.sqrt(np.maximum(np.diag(cov), 0.0))

    # -- update ----------------------------------------------------------------------------------
    def update(self, u_c, u, eta, v, theta_hat, T_hat, log_T_variance=None) -> list:
        """One control step: the command sent, the measured actuator state, η and v as the controller read them,
        the estimates θ̂, T̂ and the identifier's variance of ln T̂ (None: not known). Returns the
        (actuator, status) pairs whose status changed at this step.
        """
        c = self.config
        u_c, u, eta, v, th, T = (np.asarray(a, float).reshape(-1) for a in (u_c, u, eta, v, theta_hat, T_hat))
        k, t = self.samples, self.samples * c.sample_time_s
        self.T_hat = T.copy()
        self.log_sigma = np.full(self.p, np.nan) if log_T_variance is None else \
            np.sqrt(np.asarray(log_T_variance, float).reshape(-1))
        if np.all(np.isfinite(u)) and np.all(np.isfinite(u_c)):
            self._actuator_channel(u, u_c, T)
        else:
            self._prev = None
        if np.all(np.isfinite(v)) and np.all(np.isfinite(eta)) and np.all(np.isfinite(u)):
            self._force_channel(eta, v, u, th)
        else:
            self._vel.clear()
        changed = []
        for j in range(self.p):
            cond = self._cond[j]
            judged_u = bool(self.se_u[j] <= c.max_standard_error)
            cond["u_failed"].judge(bool(self.gain_u[j] < c.failed_gain) if judged_u else None)
            settled = t >= c.settle_s
            cond["u_slow"].judge(bool(self.gain_u[j] < c.degraded_gain) if judged_u and settled else None)
            judged_f = settled and self.force_attributable and bool(self.se_f[j] <= c.max_standard_error)
            cond["force_failed"].judge(bool(self.gain_f[j] < c.failed_gain) if judged_f else None)
            sure = np.isnan(self.log_sigma[j]) or bool(self.log_sigma[j] <= c.max_log_sigma)
            cond["T_high"].judge(bool(T[j] >= c.degraded_factor * c.T_nominal[j] and sure) if settled else None)
            status = FAILED if (cond["u_failed"].on or cond["force_failed"].on) else \
                DEGRADED if (cond["u_slow"].on or cond["T_high"].on) else OK
            if status != self.status[j]:
                self.status[j], self._since[j] = status, k
                self.changes.append((t, j, STATUSES[status], self.reason(j)))
                changed.append((j, STATUSES[status]))
        self.samples += 1
        return changed

    def reason(self, j) -> str:
        cond = self._cond[j]
        words = {"u_failed": "the actuator state does not follow its command",
                 "force_failed": "the actuator makes no force (the vehicle does not respond to it)",
                 "u_slow": "the actuator follows its command slower than T̂",
                 "T_high": "T̂ above the commissioned time constant"}
        on = [words[k] for k in ("u_failed", "force_failed", "u_slow", "T_high") if cond[k].on]
        return "; ".join(on)

    def actuator(self, j) -> dict:
        """One actuator's figures (JSON-ready)."""
        def num(x):
            return None if not np.isfinite(x) else float(x)
        return {"status": STATUSES[self.status[j]], "level": self.status[j], "reason": self.reason(j),
                "seconds_in_status": (self.samples - self._since[j]) * self.config.sample_time_s,
                "T_hat": num(self.T_hat[j]), "T_nominal": self.config.T_nominal[j],
                "sigma_log_T": num(self.log_sigma[j]), "residual": num(self.residual[j]),
                "following_gain": num(self.gain_u[j]), "following_gain_se": num(self.se_u[j]),
                "effectiveness": num(self.gain_f[j]), "effectiveness_se": num(self.se_f[j])}

    def summary(self, names=None) -> dict:
        names = list(names) if names is not None else [f"u{j}" for j in range(self.p)]
        return {"samples": self.samples,
                "actuators": {names[j]: self.actuator(j) for j in range(self.p)},
                "changes": [{"t_s": t, "actuator": names[j], "status": s, "reason": r} for t, j, s, r in self.changes]}


def detection_times(summary, onsets) -> list:
    """Per fault onset ``(t, actuator name, kind)``: the first time after it the actuator left ``ok`` (None:
    never), as the delay [s] after the onset.
    """
    out = []
    for t0, name, kind in onsets:
        hits = [c["t_s"] for c in summary["changes"] if c["actuator"] == name and c["status"] != "ok"
                and c["t_s"] >= t0 - 1e-9]
        out.append({"t_s": t0, "actuator": name, "kind": kind,
                    "detected_after_s": (hits[0] - t0) if hits else None})
    return out


def false_alarms(summary, onsets=()) -> int:
    """Status rises from ``ok`` before any fault onset (all of them in a fault-free run)."""
    first = min((t for t, _, _ in onsets), default=float("inf"))
    return sum(1 for c in summary["changes"] if c["t_s"] < first and c["status"] != "ok")


def diagnostics(monitor: ActuatorHealthMonitor, names) -> list:
    """One ``/diagnostics`` status per actuator, (what, level, message, {key: value}): ``actuator <name>``."""
    out = []
    for j, name in enumerate(names):
        a = monitor.actuator(j)
        level = {OK: LEVEL_OK, DEGRADED: LEVEL_WARN, FAILED: LEVEL_ERROR}[monitor.status[j]]
        message = a["status"] + (f": {a['reason']}" if a["reason"] else "") + \
            f" (for {a['seconds_in_status']:.1f} s)"
        def fmt(x):
            return "" if x is None else f"{x:.4g}"
        values = {"status": a["status"], "reason": a["reason"], "seconds in status": f"{a['seconds_in_status']:.1f}",
                  "T_hat [s]": fmt(a["T_hat"]), "T commissioned [s]": fmt(a["T_nominal"]),
                  "sigma(ln T_hat)": fmt(a["sigma_log_T"]), "residual": fmt(a["residual"]),
                  "following gain": fmt(a["following_gain"]), "following gain se": fmt(a["following_gain_se"]),
                  "effectiveness": fmt(a["effectiveness"]), "effectiveness se": fmt(a["effectiveness_se"])}
        out.append((f"actuator {name}", level, message, values))
    return out
