"""Model fit: how much of the actuator force the vehicle's kind leaves unexplained.

The adaptive law identifies θ of the linear parameterisation (7)/(30), B u = M v̇ + C(v)v + D(v)v + g(η) =
Φ(v̇, v, v, η) θ, along the trajectory it drives. When the vehicle is not of its kind — a linear-damping hull
fitted with the quadratic ``rov_surge`` regressor, say — no θ satisfies it: the estimates chase the best θ of
the current manoeuvre and swing with every set-point change, and nothing else in the loop says so. This module
measures it, numpy only, from the per-step facts (v̇, v, η, u) the controller already has:

* the **prediction residual** of a θ over a window of samples, ε(θ) = ‖τ − Φθ‖ / ‖τ‖ with τ = B u the
  actuator force (u the actuator state, measured or modelled) and Φ = Φ(v̇, v, v, η) row by row — the share of
  the force the model leaves unexplained;
* the **best residual** of the kind over the window: ε at the least-squares θ* of the window (the best any
  estimate could do). Above :attr:`ModelFitConfig.threshold` the vehicle **does not fit its kind**, whatever
  the estimates do; below it, a residual of θ̂ above the threshold only means θ̂ has not converged yet;
* the **swing** of θ* across windows: (max − min) / |median| per parameter — the "estimate swings with the
  manoeuvre" symptom (a kind that fits gives one θ* in every exciting window).

:func:`fit_series` reduces a whole log (the run summaries, ``replay --report``); :class:`ModelFitMonitor` keeps
the last window of a running controller (its ``/diagnostics``).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .supervisor import LEVEL_OK, LEVEL_WARN

#: Status words of :func:`fit_status`.
FITS, DOES_NOT_FIT, NOT_EXCITED = "fits", "does not fit its kind", "not excited"


@dataclass(frozen=True)
class ModelFitConfig:
    """How the fit is measured.

    Attributes:
        window_s: length of one window [s] (long enough to hold a manoeuvre: a step and its settling).
        threshold: best residual above which the vehicle does not fit its kind (a share of ‖τ‖).
        min_force: windows whose RMS force ‖τ‖/√N is below this are not judged (the vehicle at rest),
            in the actuator's units.
        min_share: a parameter is excited in a window when its term, at the whole run's θ*, carries at least
            this share of the window's ‖τ‖; a window's θ* is fitted on its excited parameters only (the
            others held at the run's θ*), and the swing of a parameter runs over the windows that excite it.
    """

    window_s: float = 60.0
    threshold: float = 0.10
    min_force: float = 1e-9
    min_share: float = 0.05

    def __post_init__(self):
        if not (self.window_s > 0 and 0 < self.threshold < 1 and self.min_force >= 0 and 0 <= self.min_share < 1):
            raise ValueError("ModelFitConfig needs window_s > 0, 0 < threshold < 1, min_force ≥ 0, "
                             "0 ≤ min_share < 1")


def rows(regressor, B, eta, v, v_dot, u):
    """(Φ (N n, q), τ (N n,)) of N samples: Φ(v̇, v, v, η) and τ = B u, stacked sample by sample."""
    eta, v, v_dot, u = (np.atleast_2d(np.asarray(a, float)) for a in (eta, v, v_dot, u))
    Phi = np.concatenate([regressor.phi(a, b, b, e) for a, b, e in zip(v_dot, v, eta)], axis=0)
    tau = (u @ np.asarray(B, float).T).reshape(-1)
    return Phi, tau


def residual(Phi, tau, theta) -> float:
    """ε(θ) = ‖τ − Φθ‖ / ‖τ‖ (nan when ‖τ‖ = 0); θ (q,) for every row, or (rows, q) one per row."""
    norm = float(np.linalg.norm(tau))
    if norm == 0.0:
        return float("nan")
    theta = np.asarray(theta, float)
    pred = Phi @ theta if theta.ndim == 1 else np.einsum("ij,ij->i", Phi, theta)
    return float(np.linalg.norm(tau - pred)) / norm


def best_fit(Phi, tau):
    """(θ* (q,), ε(θ*), conditioning): least squares over the rows, columns scaled to unit norm first; the
    conditioning is the scaled Φ's smallest / largest singular value (0 for a column never excited).
    """
    scale = np.linalg.norm(Phi, axis=0)
    safe = np.where(scale > 0, scale, 1.0)
    A = Phi / safe
    sol, *_ = np.linalg.lstsq(A, tau, rcond=None)
    theta = sol / safe
    s = np.linalg.svd(A, compute_uv=False)
    cond = 0.0 if not len(s) or s[0] == 0 or np.any(scale == 0) else float(s[-1] / s[0])
    return theta, residual(Phi, tau, theta), cond


def fit_status(best, config: ModelFitConfig) -> str:
    """:data:`FITS`, :data:`DOES_NOT_FIT` or :data:`NOT_EXCITED` (best residual nan: nothing to judge)."""
    if best is None or not np.isfinite(best):
        return NOT_EXCITED
    return DOES_NOT_FIT if best > config.threshold else FITS


def fit_series(regressor, B, t, eta, v, v_dot, u, theta_hat=None, config: ModelFitConfig = ModelFitConfig()) -> dict:
    """The model fit of a whole run (JSON-ready).

    Args:
        regressor: the kind's Φ (its ``names`` name θ).
        B: the input matrix (n, p).
        t: sample times (N,) [s].
        eta: positions (N, n).
        v: velocities (N, n).
        v_dot: accelerations (N, n), measured or the model's.
        u: actuator states (N, p) (the force is B u).
        theta_hat: optional (N, q) estimates of each sample: their residual is reported too.
        config: window, threshold and excitation rules (:class:`ModelFitConfig`).

    Returns:
        ``status`` (:func:`fit_status` of the whole run's best residual), ``best_residual`` and ``best_theta``
        (least squares over every judged window together), ``residual_estimate`` (ε of θ̂ over the last judged
        window), ``window_best_residual_max``, ``window_theta`` (θ* of each judged window, None for a parameter
        it does not excite), ``theta_swing`` (per parameter, see the module docstring; None with fewer than two
        windows exciting it), ``windows`` (judged / total), ``threshold``, ``window_s``.
    """
    names = list(regressor.names)
    t = np.asarray(t, float)
    n = regressor.n
    Phi, tau = rows(regressor, B, eta, v, v_dot, u)
    th_rows = None if theta_hat is None else np.repeat(np.asarray(theta_hat, float), n, axis=0)
    ok = np.isfinite(tau) & np.all(np.isfinite(Phi), axis=1)
    if th_rows is not None:
        ok &= np.all(np.isfinite(th_rows), axis=1)
    window = np.repeat(np.floor((t - (t[0] if len(t) else 0.0)) / config.window_s), n)
    windows = [ok & (window == w) for w in np.unique(window[ok])]
    full = max((np.count_nonzero(sel) for sel in windows), default=0)
    judged = [sel for sel in windows      # a window at least half full (not the run's last sample alone), not at rest
              if 2 * np.count_nonzero(sel) >= full
              and np.linalg.norm(tau[sel]) / np.sqrt(np.count_nonzero(sel)) > config.min_force]
    out = {"parameters": names, "threshold": config.threshold, "window_s": config.window_s,
           "windows": {"judged": len(judged), "total": len(windows)}}
    if not judged:
        return {**out, "status": NOT_EXCITED, "best_residual": None, "best_theta": None, "residual_estimate": None,
                "window_best_residual_max": None, "window_theta": [], "theta_swing": None}
    every = np.any(judged, axis=0)
    theta, best, _ = best_fit(Phi[every], tau[every])
    bests, per_window = [], []
    for sel in judged:
        P, y = Phi[sel], tau[sel]
        excited = np.linalg.norm(P, axis=0) * np.abs(theta) >= config.min_share * np.linalg.norm(y)
        th_w = np.full(len(names), np.nan)
        if np.any(excited):
            fixed = P[:, ~excited] @ theta[~excited]          # the unexcited terms at the run's θ*
            th_w[excited], _, _ = best_fit(P[:, excited], y - fixed)
            best_w = residual(P, y, np.where(excited, th_w, theta))
        else:
            best_w = 1.0
        bests.append(best_w)
        per_window.append(th_w)
    last_est = None if th_rows is None else residual(Phi[judged[-1]], tau[judged[-1]], th_rows[judged[-1]])
    th = np.array(per_window)
    swing = {}
    for j, nm in enumerate(names):
        col = th[np.isfinite(th[:, j]), j]
        med = np.median(col) if len(col) else 0.0
        swing[nm] = float((col.max() - col.min()) / abs(med)) if len(col) >= 2 and med != 0 else None
    return {**out, "status": fit_status(best, config), "best_residual": best,
            "best_theta": {nm: float(x) for nm, x in zip(names, theta)},
            "residual_estimate": last_est, "window_best_residual_max": float(max(bests)),
            "window_theta": [{nm: (float(x) if np.isfinite(x) else None) for nm, x in zip(names, w)}
                             for w in per_window],
            "theta_swing": swing}


class ModelFitMonitor:
    """The model fit over the last window of a running controller: :meth:`update` each tick with the facts the
    controller used (η, v, v̇, u) and its θ̂; :meth:`summary` (a small least-squares problem over the window, for a
    1 Hz diagnostics publish) gives the window's best residual, the residual of θ̂ and the status.
    """

    def __init__(self, regressor, B, h: float, config: ModelFitConfig = ModelFitConfig()):
        self.regressor, self.B, self.config = regressor, np.asarray(B, float), config
        self.h = float(h)
        self._rows = deque(maxlen=max(2, int(round(config.window_s / h))))
        self._prev = None
        self.samples = 0

    def update(self, eta, v, v_dot, u, theta_hat) -> None:
        """One tick's facts (read-only). Without a measured v̇ (None: the controller then uses its own model's,
        which would fit by construction) v̇ is the difference of v over the last tick, paired with the two ticks'
        mean η, v and u; a non-finite tick is skipped (and restarts the difference).
        """
        eta, v, u = (np.asarray(a, float).reshape(-1) for a in (eta, v, u))
        th = np.asarray(theta_hat, float)
        if v_dot is not None and not np.all(np.isfinite(np.asarray(v_dot, float))):
            v_dot = None                                  # NaN: no acceleration sensor (marine_sim.sensors)
        if v_dot is None:
            prev, self._prev = self._prev, (eta, v, u)
            if prev is None:
                return
            v_dot = (v - prev[1]) / self.h
            eta, v, u = (0.5 * (a + b) for a, b in zip(prev, (eta, v, u)))
        P, tau = rows(self.regressor, self.B, [eta], [v], [v_dot], [u])
        if np.all(np.isfinite(P)) and np.all(np.isfinite(tau)) and np.all(np.isfinite(th)):
            self._rows.append((P, tau, th))
            self.samples += 1
        else:
            self._prev = None

    def summary(self) -> dict:
        """``status``, ``best_residual``, ``residual_estimate``, ``best_theta`` over the window held, ``samples``."""
        if not self._rows:
            return {"status": NOT_EXCITED, "best_residual": None, "residual_estimate": None, "best_theta": None,
                    "samples": 0, "threshold": self.config.threshold}
        P = np.concatenate([r[0] for r in self._rows])
        tau = np.concatenate([r[1] for r in self._rows])
        th = np.concatenate([np.repeat(r[2][None, :], len(r[1]), axis=0) for r in self._rows])
        if np.linalg.norm(tau) / np.sqrt(len(tau)) <= self.config.min_force:
            best, theta, est = None, None, None
        else:
            theta, best, _ = best_fit(P, tau)
            est = residual(P, tau, th)
        return {"status": fit_status(best, self.config), "best_residual": best, "residual_estimate": est,
                "best_theta": None if theta is None else {nm: float(x) for nm, x in zip(self.regressor.names, theta)},
                "samples": len(self._rows), "threshold": self.config.threshold}


def summary_line(fit: dict) -> str:
    """One line of a fit (:func:`fit_series` or :meth:`ModelFitMonitor.summary`)."""
    if fit.get("best_residual") is None:
        return f"model fit: {NOT_EXCITED}"
    est = fit.get("residual_estimate")
    tail = "" if est is None else f", θ̂ leaves {100 * est:.1f} %"
    return (f"model fit: {fit['status']} (the kind's best θ leaves {100 * fit['best_residual']:.1f} % of the "
            f"actuator force unexplained, threshold {100 * fit['threshold']:.0f} %{tail})")


def diagnostics(monitor: ModelFitMonitor) -> list:
    """One ``/diagnostics`` status, (what, level, message, {key: value}) as
    :meth:`~.supervisor.Supervisor.diagnostics` gives them: ``model fit``, WARN while the window's best residual
    is above the threshold (the vehicle does not fit its kind), else OK.
    """
    f = monitor.summary()
    level = LEVEL_WARN if f["status"] == DOES_NOT_FIT else LEVEL_OK
    if f["best_residual"] is None:
        message = "no exciting samples in the window yet" if f["samples"] else "no control step yet"
    else:
        message = summary_line(f).removeprefix("model fit: ")
    best = f["best_theta"] or {}
    values = {"status": f["status"],
              "best residual": "" if f["best_residual"] is None else f"{f['best_residual']:.4f}",
              "residual of the estimates": "" if f["residual_estimate"] is None else f"{f['residual_estimate']:.4f}",
              "threshold": f"{f['threshold']:g}", "window [s]": f"{monitor.config.window_s:g}",
              "samples": str(f["samples"]),
              **{f"best {name}": f"{x:.6g}" for name, x in best.items()}}
    return [("model fit", level, message, values)]
