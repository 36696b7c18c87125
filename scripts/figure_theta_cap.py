#!/usr/bin/env python3
"""Figure of docs/notes/campaign-targets.md, "Runs on a bound": two tuning-stream ships started far above the truth,
`typical` sensors.

Left, run 82 (m = 5.80, m̂(0) = 3.3 m, d̂(0) = 0.41 d): d̂ with and without the [θ̂, product-filter] loop's cap
λτ_θ ≤ 1/2 (``SampledController.theta_filter_cap``). Right, run 36 (every estimate 2.6–3.4× high): m̂ with θ̂
frozen while the rudder saturates (the paper's anti-windup) and without (shipped with real sensors). The runs
are the wide campaign space, tuning seed 0 (``campaign_draws.draw_run``). From the repository root:

    python scripts/figure_theta_cap.py [--out docs/figures/theta_cap.png]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from typical_campaign_space import gradient_law, held_out_definition, save_figure  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sensors", default="typical", help="sensor profile (default typical)")
    p.add_argument("--duration", type=float, default=200.0, help="seconds simulated (default 200)")
    p.add_argument("--out", default="docs/figures/theta_cap.png", help="PNG path")
    a = p.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marine_adaptive_control.campaigns.campaign_space import run_settings
    from marine_adaptive_control.runs import assembly

    definition = held_out_definition("ship_heading", 83, a.duration, seed=0)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    def paper_T(c, **changes):   # the gradient T̂ law (22)/(36), not the actuator identifier
        return dataclasses.replace(gradient_law("position")(c), **changes)
    panels = ((axes[0], 82, 1, "d", (("no cap", lambda c: paper_T(c, theta_filter_cap=None)),
                                      ("cap λτθ ≤ 1/2", paper_T))),
              (axes[1], 36, 0, "m", (("θ̂ frozen while saturated", lambda c: paper_T(c, freeze_on_saturation=True)),
                                      ("not frozen", paper_T))))
    for ax, run, k, name, variants in panels:
        s = run_settings(definition, run)
        truth = s.true_values[name]
        for label, hook in variants:
            log = assembly.run(s, sensors=a.sensors, estimator=hook)
            ax.plot(log["t"], np.asarray(log["theta_hat"])[:, k] / truth, lw=1.0, label=label)
        lower = definition["base_settings"]["adaptation"]["theta_min"][k] / truth
        ax.axhline(lower, color="tab:red", lw=0.7, ls="--", label="projection bound")
        ax.axhspan(0.95, 1.05, color="tab:green", alpha=0.12, lw=0)
        ax.axvline(60.0, color="k", lw=0.6, ls=":")
        ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{name}̂ / {name}")
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="upper right", fontsize=8)
        tv = s.true_values
        ax.set_title(f"ship, {a.sensors}, tuning run {run}: m = {tv['m']:.2f}, T = {tv['T']:.2f} s, "
                     f"m̂(0) = {s.initial_estimates['m'] / tv['m']:.1f} m", fontsize=9)
    save_figure(fig, a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
