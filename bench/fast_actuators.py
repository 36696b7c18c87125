#!/usr/bin/env python3
"""T̂ over a grid of true actuator time constants at 10 Hz (docs/theory/sampled-hold.md, "Measured: T̂ over T = 0.1 … 5
s").

For each shipped paper example and each T, runs the example (noise-free, only the true T changed) with
the hold correction on and off and prints the final T̂ error relative to T, as JSON. From the
repository root:

    python bench/fast_actuators.py [--duration 300] [--T 0.1 0.2 0.3 0.5 1 2 5]
"""

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from marine_adaptive_control.runs.examples import run, summarize_log  # noqa: E402
from marine_adaptive_control.runs.settings import config_dir, load_yaml  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=300.0, help="run length [s] (default 300)")
    ap.add_argument("--T", type=float, nargs="*", default=[0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 5.0],
                    help="true actuator time constants [s]")
    args = ap.parse_args(argv)
    rows = []
    for example in ("rov_speed", "ship_heading"):
        base = load_yaml(config_dir() / f"{example}.yaml").replace(duration_s=args.duration)
        for T in args.T:
            row = {"example": example, "T": T}
            for label, comp in (("plain_zoh", False), ("corrected", True)):
                s = base.replace(true_values={**base.true_values, "T": T}, hold_compensation=comp)
                summ = summarize_log(s, run(s))
                row[label] = {"T_hat_error": summ["final_estimates"]["T"] / T - 1.0,
                              "final_estimates": summ["final_estimates"],
                              "settling_time_2pct_s": summ["settling_time_s"]["2%"]}
            rows.append(row)
            print(f"# {example} T = {T:g} s: T̂ error plain {100 * row['plain_zoh']['T_hat_error']:+.2f} %, "
                  f"corrected {100 * row['corrected']['T_hat_error']:+.2f} %", file=sys.stderr, flush=True)
    print(json.dumps({"benchmark": "fast_actuators", "duration_s": args.duration, "results": rows}, indent=2))


if __name__ == "__main__":
    main()
