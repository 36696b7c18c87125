#!/usr/bin/env python3
"""The campaign targets' "no drift" under a sensor profile: one hour on a constant set-point with the bounded
disturbance.

The set-point and the disturbance are :func:`marine_adaptive_control.runs.analysis.drift_run`'s (75 % of the
largest scheduled set-point; τ_ext = A(0.5 + sin(2πt/25) + 0.5 sin(2πt/7.3)), A a tenth of the actuator
force); the sensors are a named profile (default ``typical``). Prints JSON: the estimates at 1800 s and
at the end, and the largest relative move of each estimate over the second half hour. From the
repository root:

    python bench/drift_sensors.py [--sensors typical] [--example rov_speed ...] [--duration 3600]
"""

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from marine_adaptive_control.core.reference import SetpointSchedule  # noqa: E402
from marine_adaptive_control.runs.assembly import make_controller, run  # noqa: E402
from marine_adaptive_control.runs.settings import config_dir, load_yaml  # noqa: E402
from marine_adaptive_control.vehicles import get  # noqa: E402

DISTURBANCE_PERIOD_S = 25.0


def drift(example, sensors, duration_s):
    s = load_yaml(config_dir() / f"{example}.yaml").replace(duration_s=duration_s)
    n = get(s.vehicle).n
    setpoint = np.array(s.reference.schedule_values, float).reshape(-1, n).max(axis=0) * 0.75
    amp = 0.1 * float(np.max(np.abs(make_controller(s).law.vehicle.B).sum(axis=1)))
    w1, w2 = 2 * math.pi / DISTURBANCE_PERIOD_S, 2 * math.pi / (0.292 * DISTURBANCE_PERIOD_S)

    def tau(t):
        return np.full(n, amp * (0.5 + math.sin(w1 * t) + 0.5 * math.sin(w2 * t)))

    log = run(s, sensors=sensors, schedule=SetpointSchedule([0.0], [setpoint]), disturbance=tau)
    names = list(s.true_values)
    est = np.column_stack([log["theta_hat"], log["T_hat"]])
    i0 = int(np.searchsorted(log["t"], duration_s / 2))
    move = np.max(np.abs(est[i0:] - est[i0]) / np.abs(est[i0]), axis=0)
    return {"example": example, "sensors": sensors, "duration_s": duration_s,
            "true": {k: float(s.true_values[k]) for k in names},
            "at_half": dict(zip(names, est[i0].tolist())), "final": dict(zip(names, est[-1].tolist())),
            "max_relative_move_second_half": dict(zip(names, move.tolist()))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sensors", default="typical", choices=("ideal", "typical", "harsh"))
    ap.add_argument("--example", nargs="+", default=["rov_speed", "ship_heading"])
    ap.add_argument("--duration", type=float, default=3600.0, help="run length [s] (default 3600)")
    args = ap.parse_args(argv)
    print(json.dumps([drift(ex, args.sensors, args.duration) for ex in args.example], indent=2))


if __name__ == "__main__":
    main()
