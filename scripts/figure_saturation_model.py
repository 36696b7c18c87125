#!/usr/bin/env python3
"""Figure of docs/notes/campaign-targets.md, "A second held-out stream": held-out ship run 51 of seed 8 (m = 7.50, T =
2.78 s, m̂(0) = 3.95 m, T̂(0) = 2.49 T), `harsh` sensors, with and without the saturation error model
(``SampledController.saturation_error_model``, Karason & Annaswamy's augmented error).

Left: m̂/m and T̂/T (log scale) with the projection bounds. Right: the commanded rudder angle and its 35° limits.
From the repository root:

    python scripts/figure_saturation_model.py [--out docs/figures/saturation_model.png]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from typical_campaign_space import gradient_law, held_out_definition, save_figure  # noqa: E402

RUN = 51
SEED = 8


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sensors", default="harsh", help="sensor profile (default harsh)")
    p.add_argument("--duration", type=float, default=300.0, help="seconds simulated (default 300)")
    p.add_argument("--out", default="docs/figures/saturation_model.png", help="PNG path")
    a = p.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marine_adaptive_control.campaigns.campaign_space import run_settings
    from marine_adaptive_control.runs import assembly

    definition = held_out_definition("ship_heading", RUN + 1, a.duration, seed=SEED)
    s = run_settings(definition, RUN)
    tv = s.true_values
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for label, on, color in (("without the saturation error model", False, "tab:orange"),
                             ("with it", True, "tab:blue")):
        def law(c, on=on):   # the gradient T̂ law (22)/(36), not the actuator identifier
            return dataclasses.replace(gradient_law(s.mode)(c), saturation_error_model=on)
        log = assembly.run(s, sensors=a.sensors, estimator=law)
        t = log["t"]
        axes[0].plot(t, np.asarray(log["theta_hat"])[:, 0] / tv["m"], color=color, lw=1.0, label=f"m̂/m, {label}")
        axes[0].plot(t, np.asarray(log["T_hat"])[:, 0] / tv["T"], color=color, lw=1.0, ls="--",
                     label=f"T̂/T, {label}")
        axes[1].plot(t, np.degrees(np.asarray(log["u_c"])[:, 0]), color=color, lw=0.6, label=label)
    axes[0].axhline(s.adaptation.T_max[0] / tv["T"], color="tab:red", lw=0.7, ls=":", label="T̂'s bound")
    axes[0].axhspan(0.95, 1.05, color="tab:green", alpha=0.12, lw=0)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("estimate / truth")
    axes[0].legend(loc="upper right", fontsize=7)
    limit = np.degrees(s.limits.u_max[0])
    for sign in (1, -1):
        axes[1].axhline(sign * limit, color="tab:red", lw=0.7, ls=":")
    axes[1].set_ylabel("commanded rudder [deg]")
    axes[1].legend(loc="upper right", fontsize=7)
    for ax in axes:
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3, which="both")
    fig.suptitle(f"ship, {a.sensors}, held-out run {RUN} (seed {SEED}): m = {tv['m']:.2f}, d = {tv['d']:.2f}, "
                 f"T = {tv['T']:.2f} s, started at {s.initial_estimates['m'] / tv['m']:.2f} m, "
                 f"{s.initial_estimates['T'] / tv['T']:.2f} T", fontsize=9)
    save_figure(fig, a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
