#!/usr/bin/env python3
"""Parameter drift over one simulated hour (constant set-point, bounded disturbance): JSON and a figure.

Runs the ship and the ROV example with and without the protections (examples.drift_run) and writes
docs/figures/drift.png (estimates / true value against time). Run from the repository root:

    python bench/drift.py [--out docs/figures/drift.png]
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from marine_adaptive_control.runs.examples import drift_run, true_values  # noqa: E402
from marine_adaptive_control.runs.settings import config_dir, load_yaml  # noqa: E402
from marine_adaptive_control.vehicles import make_vehicle  # noqa: E402

CASES = {"ship_heading": ([0.3], 0.01), "rov_speed": ([1.0], 0.3)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/figures/drift.png")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    rows = []
    for i, (ex, (sp, amp)) in enumerate(sorted(CASES.items())):
        s = load_yaml(config_dir() / f"{ex}.yaml")
        truth = true_values(s)
        for j, protected in enumerate((False, True)):
            t0 = time.perf_counter()
            log = drift_run(s, protected=protected, setpoint=sp, disturbance_amplitude=amp)
            wall = time.perf_counter() - t0
            t = log["t"]
            est = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1)
            veh = make_vehicle(s.vehicle)
            names = list(veh.parameter_names) + list(veh.time_constant_names)
            ax = axes[i, j]
            for k, name in enumerate(names):
                ax.plot(t / 60, est[:, k] / truth[name], label=f"{name}̂/{name}")
            ax.set_title(f"{ex}: {'protected' if protected else 'plain law (control case)'}", fontsize=10)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
            half = t >= t[-1] / 2
            rows.append({"example": ex, "protected": protected, "final_estimates": dict(zip(names, est[-1].tolist())),
                         "second_half_change": dict(zip(names, np.ptp(est[half], axis=0).tolist())),
                         "wall_s": wall})
    for ax in axes[1]:
        ax.set_xlabel("time [min]")
    for ax in axes[:, 0]:
        ax.set_ylabel("estimate / true value")
    fig.suptitle("One hour on a constant set-point with a bounded disturbance")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=100)
    print(json.dumps({"benchmark": "drift", "figure": args.out, "results": rows}, indent=2))


if __name__ == "__main__":
    main()
