#!/usr/bin/env python3
"""Which `typical` sensor noise limits the ship's fast rudders (docs/notes/campaign-targets.md, "Fast rudders").

Runs the held-out stream's (seed 7) ship runs of the wide campaign space whose true rudder time constant is below
``--t-max`` seconds, under the shipped `typical` law, once per sensor variant: the full profile, then with
one quantity's noise (σ, and the gyro's bias) removed, then with no noise at all (the rates, the
observers and the decreasing gain unchanged). Prints one JSON object: per variant the fraction of runs
whose every estimate is within 5 % from 150 s on, and the median and 90th percentile of |T̂/T − 1| at
150 s, 300 s and at the end. From the repository root:

    python scripts/ablate_ship_noise.py [--t-max 0.3] [--runs 200] [--duration 600]

A diagnostic (about 1 min on one core), not a test: the figures it prints are quoted in the docs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from typical_campaign_space import held_out_definition  # noqa: E402

#: variant name → quantities whose noise (σ and bias) is removed from the ship's `typical` profile
VARIANTS = {"full": (), "no heading noise": ("eta",), "no yaw-rate noise": ("v",),
            "no rudder-angle noise": ("u",), "no noise": ("eta", "v", "u")}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--t-max", type=float, default=0.3, help="keep runs with a true T below this [s] (default 0.3)")
    p.add_argument("--runs", type=int, default=200, help="runs of the held-out stream drawn (default 200)")
    p.add_argument("--duration", type=float, default=600.0, help="seconds simulated (default 600)")
    a = p.parse_args(argv)

    import marine_sim.sensors as sensors
    from marine_adaptive_control.campaigns.campaign_draws import draw_run
    from marine_adaptive_control.campaigns.campaign_space import run_settings
    from marine_adaptive_control.core.batch import simulate_batch
    from marine_adaptive_control.runs.batch_runs import build_batch

    definition = held_out_definition("ship_heading", a.runs, a.duration)
    runs = [k for k in range(a.runs) if draw_run(definition, k)[0]["T"] < a.t_max]
    settings = [dataclasses.replace(run_settings(definition, k), duration_s=a.duration) for k in runs]
    shipped = dict(sensors.TYPICAL["nomoto_ship"])
    result = {"runs": len(runs), "true_T_below_s": a.t_max, "duration_s": a.duration, "variants": {}}
    h = 1.0 / settings[0].sample_rate_hz
    for name, removed in VARIANTS.items():
        sensors.TYPICAL["nomoto_ship"] = {q: (spec[0], 0.0, 0.0, spec[3]) if q in removed else spec
                                          for q, spec in shipped.items()}
        try:
            plant, ctrl, schedule, truth, suites = build_batch(settings, None, "typical")
            history = []
            step = ctrl.step

            def recording_step(*x, _step=step, _ctrl=ctrl, _log=history, _truth=truth, **kw):
                _log.append(_ctrl.T_hat / _truth[:, 2] - 1.0)
                return _step(*x, **kw)

            ctrl.step = recording_step
            res = simulate_batch(plant, ctrl, schedule, a.duration, truth, sensors=suites)
        finally:
            sensors.TYPICAL["nomoto_ship"] = shipped
        err = np.abs(np.array(history))

        def at(t, err=err):
            e = err[min(int(round(t / h)), len(err) - 1)]
            return {"median": round(float(np.median(e)), 4), "p90": round(float(np.percentile(e, 90)), 4)}

        settled5 = res["settled"][:, 0]
        result["variants"][name] = {
            "within_5pct_from_150s": round(float(np.mean(settled5 <= 150.0)), 3),
            "T_error_150s": at(150.0), "T_error_300s": at(300.0), "T_error_end": at(a.duration)}
        print(f"{name}: {result['variants'][name]}", file=sys.stderr, flush=True)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
