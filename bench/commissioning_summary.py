#!/usr/bin/env python3
"""Summarise bench/commissioning_family.py's JSON lines per case and sensor profile against the targets of
docs/notes/commissioning.md. Usage: python bench/commissioning_summary.py runs.jsonl [...]
"""

import json
import sys

import numpy as np


def main(paths):
    rows = [json.loads(line) for p in paths for line in open(p) if line.strip()]
    groups = {}
    for r in rows:
        groups.setdefault((r["case"], r.get("sensors", "refused")), []).append(r)
    for (case, prof), rs in sorted(groups.items()):
        if prof == "refused":
            print(f"{case}: {len(rs)} refused: {rs[0]['refused'][:120]}")
            continue
        n = len(rs)
        tv = rs[0]["tau_v_s"]
        settle = [r["settle_5pct_s"] for r in rs]
        done = [s for s in settle if s is not None]
        fe = np.array([r["final_error"] for r in rs])
        w5 = np.mean([r["within_5pct_after"] for r in rs])
        w10 = np.mean([r["within_10pct_after"] for r in rs])
        med = float(np.median(done)) if done else float("nan")
        line = (f"{case:13s} {prof:8s} n={n:2d} τ_v={tv:6.3g}s  within5%@15τ {w5:4.0%}  within10%@15τ {w10:4.0%}"
                f"  settle5% median {med:7.1f}s ({med / tv:5.1f}τ_v), "
                f"never {len(settle) - len(done)}"
                f"  mean final err (m,d,T) {np.array2string(fe.mean(axis=0) * 100, precision=2)}%"
                f"  max sat {max(r['saturated_fraction'] for r in rs):.1%}"
                f" rate {max(r['rate_limited_fraction'] for r in rs):.1%}"
                f"  max overshoot {max(r['overshoot'] for r in rs):.1%}")
        print(line)


if __name__ == "__main__":
    main(sys.argv[1:])
