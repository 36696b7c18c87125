#!/usr/bin/env python3
"""Figure of docs/notes/campaign-targets.md, "The estimator's variance": one `typical` run with the shipped decreasing
adaptation gain and with constant gains (the real-sensor estimator's ``gain_decay`` None), estimates over true values
against time.

The run is one of the wide campaign space (a plant and start drawn by ``campaign_draws.draw_run`` from a
fixed seed), so the figure shows the variance the decay removes, not a hand-picked point. From the
repository root:

    python scripts/figure_gain_decay.py [--example rov_speed] [--run 5] [--out docs/figures/gain_decay.png]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from typical_campaign_space import held_out_definition, save_figure  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--example", default="rov_speed", choices=("rov_speed", "ship_heading"))
    p.add_argument("--run", type=int, default=5, help="run index of the held-out stream (seed 7)")
    p.add_argument("--duration", type=float, default=600.0, help="seconds simulated (default 600)")
    p.add_argument("--out", default="docs/figures/gain_decay.png", help="PNG path")
    a = p.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marine_adaptive_control.campaigns.campaign_space import run_settings
    from marine_adaptive_control.runs import assembly

    s = run_settings(held_out_definition(a.example, a.run + 1, a.duration), a.run)
    logs = {"constant Γ, α": assembly.run(s, sensors="typical",
                                          estimator=lambda c: dataclasses.replace(c, gain_decay=None)),
            "decreasing gain (shipped)": assembly.run(s, sensors="typical")}
    names = list(s.true_values)
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.2 * len(names)), sharex=True)
    for label, log in logs.items():
        est = np.concatenate([np.asarray(log["theta_hat"]), np.asarray(log["T_hat"])], axis=1)
        for ax, k, col in zip(axes, names, est.T):
            ax.plot(log["t"], col / s.true_values[k], lw=1.0, label=label)
    for ax, k in zip(axes, names):
        ax.axhspan(0.95, 1.05, color="tab:green", alpha=0.12, lw=0)
        ax.axvline(150.0, color="k", lw=0.6, ls=":")
        ax.set_ylabel(f"{k}: estimate / true", fontsize=8)
        ax.set_ylim(0.8, 1.2)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"{a.example}, typical sensors, run {a.run} of the held-out stream: ±5 % band, 150 s")
    axes[-1].set_xlabel("time [s]")
    save_figure(fig, a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
