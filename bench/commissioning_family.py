#!/usr/bin/env python3
"""Commissioning from rough models, measured: for each case, rough starts drawn log-uniformly in × [1/3, 3] of the
truth (every parameter and the actuator time constant), each commissioned on its own (no hand tuning), run on
the true plant with ideal and with the described sensors. Prints one JSON line per run and a summary per case
(docs/notes/commissioning.md). From the repository root:

    python bench/commissioning_family.py [--runs 20] [--cases frigate,usv_surge,...] [--out runs.jsonl]
"""

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from marine_adaptive_control.core.commissioning import CommissioningError  # noqa: E402
from marine_adaptive_control.runs.assembly import run  # noqa: E402
from marine_adaptive_control.runs.commissioning import commission, description_from_mapping  # noqa: E402

DEG = math.pi / 180.0
TYPICAL_SHIP = {"eta": {"rate_hz": 10.0, "sigma": 0.005}, "v": {"rate_hz": 50.0, "sigma": 0.002, "bias": 0.0005},
                "u": {"rate_hz": 20.0, "sigma": 0.002}}
TYPICAL_ROV = {"eta": {"rate_hz": 8.0, "sigma": 0.0}, "v": {"rate_hz": 8.0, "sigma": 0.01},
               "v_dot": {"rate_hz": 100.0, "sigma": 0.05}, "u": {"rate_hz": 20.0, "sigma": 0.02}}
#: name: (kind, truth, actuator limits, sensors, sample rate, set-points, extra)
CASES = {
    "frigate": ("nomoto_ship", {"m": 150.0, "d": 5.56, "T": 1.0}, (-30 * DEG, 30 * DEG, 10 * DEG), TYPICAL_SHIP, 10.0,
                {"step": 20 * DEG}, {}),
    "usv_surge": ("rov_surge", {"m": 85.5, "d0": 77.6, "T": 0.1}, (-133.0, 239.0, 744.0),
                  {**TYPICAL_ROV, "u": {"rate_hz": 20.0, "sigma": 2.4}}, 20.0, {"lower": 0.0, "upper": 2.0},
                  {"nominal_speed": 1.0}),
    "ship_heading": ("nomoto_ship", {"m": 4.0, "d": 1.0, "T": 1.0}, (-35 * DEG, 35 * DEG, 5 * DEG), TYPICAL_SHIP, 10.0,
                     {"step": 20 * DEG}, {}),
    "rov_speed": ("rov_surge", {"m": 4.0, "d0": 1.0, "T": 1.0}, (-10.0, 10.0, 10.0), TYPICAL_ROV, 10.0,
                  {"lower": 0.0, "upper": 2.0}, {}),
}
SPREAD = 3.0
#: Shortest run [s]: a few program segments even for the fastest vehicle.
MIN_DURATION_S = 60.0


def description(case, factors):
    kind, truth, (lo, hi, rate), sensors, fs, sp, extra = CASES[case]
    damping = "d" if kind == "nomoto_ship" else "d0"
    return description_from_mapping({
        "name": case, "vehicle": kind,
        "parameters": {"m": {"value": truth["m"] * factors[0], "factor": SPREAD},
                       damping: {"value": truth[damping] * factors[1], "factor": SPREAD}},
        "actuator": {"u_min": lo, "u_max": hi, "rate_max": rate,
                     "time_constant": {"value": truth["T"] * factors[2], "factor": SPREAD}},
        "sensors": sensors, "sample_rate_hz": fs, "setpoints": sp, **extra})


def tau_v(case):
    kind, truth, *_ , extra = CASES[case]
    if kind == "nomoto_ship":
        return truth["m"] / truth["d"]
    return truth["m"] / (2.0 * truth["d0"] * extra.get("nominal_speed", 1.0))


def metrics(log, c, truth, case, t_from):
    t = np.asarray(log["t"])
    names = ["m", c.description.kind.damping, "T"]
    est = np.column_stack([np.asarray(log["theta_hat"]), np.asarray(log["T_hat"])])
    err = np.abs(est / np.array([truth[n] for n in names]) - 1.0)
    out = {}
    for tol in (0.05, 0.10):
        bad = np.flatnonzero(np.any(err > tol, axis=1))
        out[f"settle_{int(tol * 100)}pct_s"] = 0.0 if not len(bad) else (
            float(t[bad[-1] + 1]) if bad[-1] + 1 < len(t) else None)
        after = t >= t_from
        out[f"within_{int(tol * 100)}pct_after"] = bool(np.all(err[after] <= tol))
    out["final_error"] = [float(x) for x in err[-1]]
    s = c.settings
    uc = np.asarray(log["u_c"])[:, 0]
    u = np.asarray(log["u"])[:, 0]
    h = s.sample_time
    mag = (uc >= 0.999 * s.limits.u_max[0]) | (uc <= 0.999 * s.limits.u_min[0])
    rate = np.abs(np.diff(u, prepend=u[0])) >= 0.999 * s.limits.rate_max[0] * h
    out["saturated_fraction"] = float(np.mean(mag))
    out["rate_limited_fraction"] = float(np.mean(rate))
    # step overshoot on the true state, per set-point segment, relative to the step
    x = np.asarray(log["eta"])[:, 0] if s.mode == "position" else np.asarray(log["v"])[:, 0]
    sp = np.asarray(log["setpoint"])[:, 0]
    changes = np.flatnonzero(np.diff(sp) != 0) + 1
    starts = np.concatenate([[0], changes])
    ends = np.concatenate([changes, [len(t)]])
    worst = 0.0
    prev = 0.0
    for a, b in zip(starts, ends):
        target = sp[a]
        step = target - prev
        if abs(step) > 1e-9:
            worst = max(worst, float(np.max((x[a:b] - target) * np.sign(step))) / abs(step))
        prev = target
    out["overshoot"] = max(worst, 0.0)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--sensors", default="ideal,typical")
    ap.add_argument("--typical-runs", type=int, default=None, help="runs with the described sensors (default: all)")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    sink = open(args.out, "a") if args.out else None
    for case in args.cases.split(","):
        rng = np.random.default_rng([args.seed, sorted(CASES).index(case)])
        truth = CASES[case][1]
        tv = tau_v(case)
        for k in range(args.runs):
            factors = np.exp(rng.uniform(-math.log(SPREAD), math.log(SPREAD), 3))
            if k == 0 and case == "frigate":
                factors = np.array([2.0, 11.1 / 5.56, 3.0])     # the rough start
            row = {"case": case, "run": k, "factors": [float(f) for f in factors], "tau_v_s": tv}
            try:
                c = commission(description(case, factors))
            except CommissioningError as exc:
                row["refused"] = str(exc)
                print(json.dumps(row), flush=True)
                continue
            duration = max(25.0 * tv, MIN_DURATION_S)   # targets judged from 15 τ_v on; final error at the end
            s = c.settings.replace(true_values=dict(truth), duration_s=duration)
            for prof in args.sensors.split(","):
                if prof != "ideal" and args.typical_runs is not None and k >= args.typical_runs:
                    continue
                suite = None if prof == "ideal" else c.description.sensor_suite(seed=k)
                log = run(s, sensors=suite)
                m = metrics(log, c, truth, case, 15.0 * tv)
                out = {**row, "sensors": prof, **m, "bandwidth": c.design.bandwidth, "omega_ref": c.design.omega_ref}
                print(json.dumps(out), flush=True)
                if sink:
                    sink.write(json.dumps(out) + "\n")
                    sink.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
