"""Actuator health: detection times of failed / slowed actuators and false alarms over fault-free typical runs.

Each run is a single closed loop (``runs.analysis.health_run``) with the health monitor fed on line what the
controller read. ``python bench/actuator_health_campaign.py --hours 10 --out /tmp/health.json``.
"""

from __future__ import annotations

import argparse
import json
import time

from marine_adaptive_control.runs.analysis import health_run
from marine_adaptive_control.runs.example_registry import EXAMPLES
from marine_adaptive_control.runs.overrides import apply_faults
from marine_adaptive_control.runs.settings import from_mapping, load_yaml, to_mapping


def settings(example, seed, duration, faults=()):
    data = to_mapping(load_yaml(EXAMPLES[example].config_path()))
    apply_faults(data, list(faults))
    data["seed"], data["duration_s"] = seed, duration
    return from_mapping(data)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=10.0)
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--examples", default="rov_speed,ship_heading")
    ap.add_argument("--faults-only", action="store_true")
    ap.add_argument("--first-seed", type=int, default=100)
    ap.add_argument("--no-faults", action="store_true", help="only the fault-free runs")
    ap.add_argument("--out", default="/tmp/actuator-health.json")
    a = ap.parse_args()
    examples = a.examples.split(",")
    out = {"detections": [], "fault_free": []}
    t0 = time.time()
    for ex in ([] if a.no_faults else examples):
        for spec in ("thrust_loss:t=100,actuator=0,loss=1", "lag_step:t=100,actuator=0,factor=3"):
            for seed in (1, 2, 3):
                s, _ = health_run(settings(ex, seed, 200.0, [spec]), sensors="typical")
                out["detections"].append({"example": ex, "fault": spec, "seed": seed, "detections": s["detections"],
                                          "false_alarms": s["false_alarms"], "changes": s["changes"]})
                print(ex, spec, seed, s["detections"], "false", s["false_alarms"], flush=True)
    if not a.faults_only:
        runs = int(round(a.hours * 3600.0 / a.duration / len(examples)))
        for seed in range(a.first_seed, a.first_seed + runs):   # the examples interleaved (a cut-short run: both)
            for ex in examples:
                s, _ = health_run(settings(ex, seed, a.duration), sensors="typical")
                row = {"example": ex, "seed": seed, "duration_s": a.duration, "false_alarms": s["false_alarms"],
                       "changes": s["changes"], "wall_s": time.time() - t0}
                out["fault_free"].append(row)
                print(json.dumps(row), flush=True)
        out["fault_free_hours"] = len(out["fault_free"]) * a.duration / 3600.0
        out["fault_free_alarms"] = sum(r["false_alarms"] for r in out["fault_free"])
    out["wall_s"] = time.time() - t0
    print({k: v for k, v in out.items() if k in ("fault_free_hours", "fault_free_alarms", "wall_s")})
    json.dump(out, open(a.out, "w"), indent=1)


if __name__ == "__main__":
    main()
