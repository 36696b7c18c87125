"""Figures in the manner of the paper's Figures 1–4, rendered to PNG with matplotlib (Agg).

Each function takes a mapping of arrays shaped like :func:`~..core.runner.log_shapes` (a
:class:`~..core.runner.SampleLog` or a dict read back from an MCAP log), so runs and replays plot alike.
"""

from __future__ import annotations

import math

import numpy as np

from ..vehicles import get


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
