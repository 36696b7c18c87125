#!/usr/bin/env python3
"""Figure of docs/notes/campaign-targets.md, "Fast rudders": a fast rudder's T̂ with its error taken from the raw
actuator feedback (shipped) and from the actuator observer's estimate, `typical` sensors, one held-out ship run.

The run is one of the wide campaign space (seed 7, drawn by ``campaign_draws.draw_run``); the only
difference between the two curves is ``SampledController.time_constant_feedback``. From the repository
root:

    python scripts/figure_raw_feedback.py [--run 116] [--out docs/figures/raw_feedback.png]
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
    p.add_argument("--run", type=int, default=116, help="run index of the held-out ship stream (seed 7)")
    p.add_argument("--duration", type=float, default=400.0, help="seconds simulated (default 400)")
    p.add_argument("--out", default="docs/figures/raw_feedback.png", help="PNG path")
    a = p.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marine_adaptive_control.campaigns.campaign_space import run_settings
    from marine_adaptive_control.runs import assembly

    s = run_settings(held_out_definition("ship_heading", a.run + 1, a.duration), a.run)
    T = s.true_values["T"]
    fig, ax = plt.subplots(figsize=(9, 3.6))
    variants = (("T̂'s ũ from the observer's estimate", "observed"), ("from the raw feedback", "raw"))
    for label, feedback in variants:
        def law(c, feedback=feedback):   # the gradient T̂ law (22)/(36), not the actuator identifier
            return dataclasses.replace(gradient_law(s.mode)(c), time_constant_feedback=feedback)
        log = assembly.run(s, sensors="typical", estimator=law)
        ax.plot(log["t"], np.asarray(log["T_hat"])[:, 0] / T, lw=1.1, label=label)
    ax.axhspan(0.95, 1.05, color="tab:green", alpha=0.12, lw=0)
    ax.axvline(150.0, color="k", lw=0.6, ls=":")
    ax.set_ylim(0.3, 1.3)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("T̂ / T")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(f"ship, typical sensors, held-out run {a.run}: T = {T:.3f} s, T̂(0) = "
                 f"{s.initial_estimates['T'] / T:.2f} T; ±5 % band, 150 s", fontsize=9)
    save_figure(fig, a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
