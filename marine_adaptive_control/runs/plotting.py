"""Figures in the manner of the paper's Figures 1–4, rendered to PNG with matplotlib (Agg).

Each function takes a mapping of arrays shaped like :func:`~..core.runner.log_shapes` (a
:class:`~..core.runner.SampleLog` or a dict read back from an MCAP log), so runs and replays plot alike.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..vehicles import get
from .analysis import pose_errors
from .vehicle_settings import resolve


class PlotsUnavailable(RuntimeError):
    """matplotlib cannot be imported; the message tells the user what to do."""


def require_matplotlib() -> None:
    """Raise :class:`PlotsUnavailable` ("install matplotlib or use --no-plots") if matplotlib is missing.

    The command-line tools call this before any work, so a missing matplotlib is a one-line error,
    not a traceback after the run.
    """
    try:
        import matplotlib  # noqa: F401
    except ImportError as exc:
        raise PlotsUnavailable(f"the figures need matplotlib, which cannot be imported ({exc}); "
                               "install matplotlib or use --no-plots") from None


def _plt():
    require_matplotlib()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _angle_scale(mode, vehicle):
    """Degrees for a position-mode run whose every DOF is an angle (the ship's heading), else as is."""
    angular = get(vehicle).spec().kinematics.angular
    return (180.0 / math.pi, "deg") if (mode == "position" and bool(angular.all())) else (1.0, "")


def plot_states(log, *, vehicle, mode, dof_names, actuator_names, path, title=""):
    """Figure 1/3: state and desired value, actuator state and u_d (top); their errors (bottom)."""
    plt = _plt()
    t = np.asarray(log["t"])
    scale, unit = _angle_scale(mode, vehicle)
    state = np.asarray(log["eta"] if mode == "position" else log["v"])
    desired = np.asarray(log["x_d"])
    err = np.asarray(log["eta_tilde"] if mode == "position" else log["error"])
    u, u_d, u_t = np.asarray(log["u"]), np.asarray(log["u_d"]), np.asarray(log["u_tilde"])
    sym = "η" if mode == "position" else "v"
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    for i, name in enumerate(dof_names):
        axes[0, 0].plot(t, state[:, i] * scale, label=f"{sym} {name}")
        axes[0, 0].plot(t, desired[:, i] * scale, "--", label=f"{sym}_d {name}")
        axes[1, 0].plot(t, err[:, i] * scale, label=f"{sym}̃ {name}")
    for j, name in enumerate(actuator_names):
        axes[0, 1].plot(t, u[:, j], label=f"u {name}")
        axes[0, 1].plot(t, u_d[:, j], "--", label=f"u_d {name}")
        axes[1, 1].plot(t, u_t[:, j], label=f"ũ {name}")
    axes[0, 0].set_ylabel(f"{'position/heading' if mode == 'position' else 'velocity'} {unit}".strip())
    axes[1, 0].set_ylabel(f"tracking error {unit}".strip())
    axes[0, 1].set_ylabel("actuator state")
    axes[1, 1].set_ylabel("actuator error ũ = u − u_d")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "States, desired values and tracking errors")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_estimates(log, *, names, truth, path, title="", tolerance=0.02):
    """Figure 2/4: each estimate normalised by its true value, with the ±tolerance band."""
    plt = _plt()
    t = np.asarray(log["t"])
    est = np.concatenate([np.asarray(log["theta_hat"]), np.asarray(log["T_hat"])], axis=1)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for j, name in enumerate(names):
        ax.plot(t, est[:, j] / truth[name], label=f"{name}̂ / {name} (true {truth[name]:g})")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axhspan(1 - tolerance, 1 + tolerance, color="g", alpha=0.12, label=f"±{tolerance:.0%}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("estimate / true value")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title or "Normalised parameter estimates")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_baseline(log, base_log, *, mode, vehicle, path, title=""):
    """Tracking error of the cascaded law against the negligible-actuator baseline on the same plant."""
    plt = _plt()
    scale, unit = _angle_scale(mode, vehicle)
    key = "eta_tilde" if mode == "position" else "error"
    fig, ax = plt.subplots(figsize=(9, 4))
    for lg, label in ((base_log, "baseline: actuator lag ignored (Remark 2/3)"), (log, "cascaded adaptive (Theorem)")):
        e = np.asarray(lg[key])
        ax.plot(np.asarray(lg["t"]), np.linalg.norm(e, axis=1) * scale, label=label)
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"|tracking error| {unit}".strip())
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "Tracking error: cascaded law vs. baseline")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_thrusters_and_pose(log, known_log, settings, out_dir, pid_log=None, label="adaptive (Theorem 2)",
                            title="", title_suffix="") -> dict:
    """The ``thrusters_and_pose`` figures of a run: ``estimates.png`` (T̂ / T per thruster) and ``errors.png``
    (position and attitude errors of the laws given; ``known_log``, ``pid_log``: None leaves that run out;
    ``label``: the adaptive run's legend; ``title``: what the figures' titles start with). Returns name → path.
    """
    plt = _plt()
    r = resolve(settings)
    out_dir = Path(out_dir)
    t = np.asarray(log["t"])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for i, k in enumerate(r.vehicle.time_constant_names):
        ax.plot(t, np.asarray(log["T_hat"])[:, i] / r.true_values[k], label=f"{k}̂ / {k}")
    ax.axhspan(0.95, 1.05, color="g", alpha=0.12, label="±5 %")
    ax.set_ylim(0.0, 2.5)
    ax.set(xlabel="time [s]", ylabel="T̂ / T", title=f"{title}: thruster time-constant estimates{title_suffix}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    paths = {"estimates": out_dir / "estimates.png", "errors": out_dir / "errors.png"}
    fig.savefig(paths["estimates"], dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    runs = [(log, label)]
    if known_log is not None:
        runs.append((known_log, "known parameters"))
    if pid_log is not None:
        runs.append((pid_log, "per-axis PID"))
    for lg, name in runs:
        tt, pos, att = pose_errors(lg)
        axes[0].plot(tt, pos, label=name)
        axes[1].plot(tt, att, label=name)
    axes[0].set(ylabel="position error [m]", yscale="log", title=f"{title}: tracking errors{title_suffix}")
    axes[1].set(ylabel="attitude error [deg]", yscale="log", xlabel="time [s]")
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(paths["errors"], dpi=110)
    plt.close(fig)
    return {k: str(v) for k, v in paths.items()}
