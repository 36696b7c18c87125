#!/usr/bin/env python3
"""Measure the zero-order-hold bias of T̂ with and without the correction (docs/theory/sampled-hold.md).

Prints JSON: for each example and sample rate, the final T̂/T and m̂/m after a long run with the plain
held law and with the corrected one, and the ratio of their T̂ errors. Run from the repository root:

    python bench/hold_bias.py [--duration 300]
"""

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from marine_adaptive_control.runs.examples import run, true_values  # noqa: E402
from marine_adaptive_control.runs.settings import config_dir, load_yaml  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=300.0, help="run length [s] (default 300)")
    ap.add_argument("--rates", type=float, nargs="*", default=[10.0, 20.0], help="sample rates [Hz]")
    args = ap.parse_args(argv)
    rows = []
    for example in ("rov_speed", "ship_heading"):
        base = load_yaml(config_dir() / f"{example}.yaml").replace(duration_s=args.duration)
        truth = true_values(base)
        for rate in args.rates:
            row = {"example": example, "sample_rate_hz": rate}
            for label, comp in (("plain_zoh", False), ("corrected", True)):
                log = run(base.replace(sample_rate_hz=rate, hold_compensation=comp))
                row[label] = {"T_hat_over_T": float(log["T_hat"][-1, 0] / truth["T"]),
                              "m_hat_over_m": float(log["theta_hat"][-1, 0] / truth["m"])}
            e_plain = abs(row["plain_zoh"]["T_hat_over_T"] - 1)
            e_fix = abs(row["corrected"]["T_hat_over_T"] - 1)
            row["T_error_ratio_plain_over_corrected"] = e_plain / e_fix if e_fix > 0 else None
            rows.append(row)
            print(f"# {example} {rate:g} Hz: T̂/T plain {row['plain_zoh']['T_hat_over_T']:.4f}, "
                  f"corrected {row['corrected']['T_hat_over_T']:.4f}", file=sys.stderr, flush=True)
    print(json.dumps({"benchmark": "hold_bias", "duration_s": args.duration, "results": rows}, indent=2))


if __name__ == "__main__":
    main()
