#!/usr/bin/env python3
"""Figure of docs/notes/campaign-targets.md, "T̂ from the actuator channel": T̂ of held-out ship runs under `typical`
sensors with the Lyapunov update (22)/(36) of "A second held-out stream" and with the actuator identifier (shipped with
real sensors), and the identifier's σ(ln T̂).

Left: a fast rudder (seed 7, run 116: T = 0.104 s, T̂(0) = 0.43 T), T̂/T. Middle: a slow rudder started high
(seed 8, run 3: T̂(0) = 3.8 T), T̂/T and m̂/m. Right: the identifier's √P (its σ of ln T̂) in both runs, beside
|T̂/T − 1|. From the repository root:

    python scripts/figure_actuator_identifier.py [--out docs/figures/actuator_identifier.png]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from typical_campaign_space import gradient_law, held_out_definition, save_figure  # noqa: E402

RUNS = ((7, 116, "fast rudder"), (8, 3, "slow rudder started high"))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=300.0, help="seconds simulated (default 300)")
    p.add_argument("--out", default="docs/figures/actuator_identifier.png", help="PNG path")
    a = p.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marine_adaptive_control.campaigns.campaign_space import run_settings
    from marine_adaptive_control.runs import assembly

    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
    for (seed, run, what), ax, color in zip(RUNS, axes[:2], ("tab:blue", "tab:purple")):
        s = run_settings(held_out_definition("ship_heading", run + 1, a.duration, seed=seed), run)
        tv = s.true_values
        for label, identifier in (("(22)/(36), saturation error model", False), ("identifier (shipped)", True)):
            sigma = []

            def hook(c, identifier=identifier, sigma=sigma):
                if not identifier:
                    return
                step = c.step

                def stepped(*args, **kw):
                    out = step(*args, **kw)
                    sigma.append(np.sqrt(c.identifier_state.P[0]))
                    return out
                c.step = stepped
            log = assembly.run(s, sensors="typical", controller_hook=hook,
                               estimator=None if identifier else gradient_law(s.mode))
            t = log["t"]
            T_rel = np.asarray(log["T_hat"])[:, 0] / tv["T"]
            ls = "-" if identifier else "--"
            ax.plot(t, T_rel, lw=1.0, ls=ls, label=f"T̂/T, {label}")
            ax.plot(t, np.asarray(log["theta_hat"])[:, 0] / tv["m"], lw=0.8, ls=ls, alpha=0.7,
                    label=f"m̂/m, {label}")
            if identifier:
                axes[2].semilogy(t[:len(sigma)], sigma, color=color, lw=1.0, label=f"σ(ln T̂), {what}")
                axes[2].semilogy(t, np.abs(T_rel - 1.0) + 1e-6, color=color, lw=0.6, alpha=0.5,
                                 label=f"|T̂/T − 1|, {what}")
        ax.axhspan(0.95, 1.05, color="tab:green", alpha=0.12, lw=0)
        ax.axvline(150.0, color="k", lw=0.6, ls=":")
        ax.set_ylim(0.3, 2.0)
        ax.set_title(f"{what}: seed {seed} run {run}, T = {tv['T']:.3g} s, m = {tv['m']:.3g}", fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("estimate / truth")
        ax.legend(fontsize=7, loc="upper right")
    axes[2].axhline(0.05, color="tab:green", lw=0.7, ls=":", label="5 %")
    axes[2].set_xlabel("time [s]")
    axes[2].set_title("the identifier's confidence and its actual error", fontsize=9)
    axes[2].legend(fontsize=7, loc="upper right")
    save_figure(fig, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
