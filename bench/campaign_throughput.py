#!/usr/bin/env python3
"""Campaign throughput, as JSON: the single-run loop, the batch core on one worker, the campaign on two.

All three run the ROV example (Theorem 1, 10 Hz, RK4 at 5 ms) on plants and starts of the default campaign
space (true values 0.5–2 x default, initial estimates 0.25–4 x truth), under the sensor profile ``--sensors``
(default ``ideal``; ``typical`` / ``harsh`` sample the plant at every sensor instant, docs/guides/sensors.md):

* ``single_run_loop``: ``assembly.run`` (the single-run path) with the profile, one run after another;
* ``batch_core_one_worker``: :func:`marine_adaptive_control.runs.batch_runs.run_batch`, all runs in one batch in
  this process (its CPU time, ``cpu_s``, is the figure least sensitive to other work on the machine);
* ``campaign_two_workers``: the ``campaign`` command (a fresh process: interpreter start, imports, local Dask
  cluster of two worker processes, parquet, summary and figures, cluster shut-down — all in the wall time).

Targets (of the batch core and `campaign`): campaign 1000 runs x 300 s in ≤ 15 s wall on 2 cores, and the batch core ≥
50x the single-run throughput. Run from the repository root:

    python bench/campaign_throughput.py [--runs 1000] [--duration 300] [--single-runs 2] [--batch-runs 500] \
        [--sensors ideal|typical|harsh] [--example rov_speed|ship_heading]

On a shared machine the wall times depend on the load (``load_average_at_start`` / ``_at_end`` are
reported); compare CPU seconds.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from marine_adaptive_control.campaigns.campaign_space import make_definition, run_settings  # noqa: E402
from marine_adaptive_control.runs.assembly import run  # noqa: E402
from marine_adaptive_control.runs.batch_runs import run_batch  # noqa: E402
from marine_adaptive_control.runs.settings import config_dir, load_yaml  # noqa: E402

CAMPAIGN_TARGET_S = 15.0
BATCH_SPEEDUP_TARGET = 50.0


def rates(runs, duration, wall, cpu=None):
    out = {"runs": runs, "duration_s": duration, "wall_s": wall, "runs_per_s": runs / wall,
           "simulated_s_per_wall_s": runs * duration / wall}
    if cpu is not None:      # CPU time is less sensitive than wall time to other work on the machine
        out.update(cpu_s=cpu, simulated_s_per_cpu_s=runs * duration / cpu)
    return out


def campaign_command():
    try:
        from ament_index_python.packages import get_package_prefix

        exe = Path(get_package_prefix("marine_adaptive_control")) / "lib" / "marine_adaptive_control" / "campaign"
        if exe.is_file():
            return [str(exe)]
    except Exception:  # noqa: BLE001 - not installed through colcon
        pass
    return [sys.executable, "-m", "marine_adaptive_control.cli.campaign"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000, help="campaign runs (default 1000)")
    ap.add_argument("--duration", type=float, default=300.0, help="run length [s] (default 300)")
    ap.add_argument("--single-runs", type=int, default=2, help="runs of the single-run loop (default 2)")
    ap.add_argument("--batch-runs", type=int, default=500, help="runs of the one-worker batch (default 500)")
    ap.add_argument("--workers", type=int, default=2, help="campaign workers (default 2)")
    ap.add_argument("--sensors", choices=("ideal", "typical", "harsh"), default="ideal",
                    help="sensor profile of every run (default ideal)")
    ap.add_argument("--example", choices=("rov_speed", "ship_heading"), default="rov_speed",
                    help="example (default rov_speed)")
    args = ap.parse_args()

    base = load_yaml(config_dir() / f"{args.example}.yaml").replace(duration_s=args.duration)
    definition = make_definition(args.example, base, runs=max(args.runs, args.batch_runs, args.single_runs),
                                 true_range=["0.5:2"], initial_range=["0.25:4"], seed=0, sensors=args.sensors)
    out = {"example": args.example, "sensors": args.sensors, "cpus": os.cpu_count(),
           "load_average_at_start": os.getloadavg()}

    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(args.single_runs):
        run(run_settings(definition, k), sensors=args.sensors)
    out["single_run_loop"] = rates(args.single_runs, args.duration, time.perf_counter() - t0,
                                   time.process_time() - c0)

    settings = [run_settings(definition, k) for k in range(args.batch_runs)]
    t0, c0 = time.perf_counter(), time.process_time()
    run_batch(settings, sensors=args.sensors)
    out["batch_core_one_worker"] = rates(args.batch_runs, args.duration, time.perf_counter() - t0,
                                         time.process_time() - c0)

    with tempfile.TemporaryDirectory() as tmp:
        cmd = campaign_command() + ["--example", args.example, "--runs", str(args.runs), "--duration",
                                    str(args.duration), "--seed", "0", "--out", tmp, "--workers", str(args.workers),
                                    "--sensors", args.sensors, "--quiet"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            sys.exit(f"campaign failed:\n{proc.stderr}")
        summary = json.loads((Path(tmp) / "campaign.json").read_text())
    out["campaign_two_workers"] = dict(rates(args.runs, args.duration, wall), workers=args.workers,
                                       campaign_internal_wall_s=summary["wall_time_s"],
                                       worker_cpu_s=summary["worker_cpu_s"],
                                       stable_runs=summary["stable_runs"])
    speedup = out["batch_core_one_worker"]["runs_per_s"] / out["single_run_loop"]["runs_per_s"]
    out["batch_over_single_throughput"] = speedup
    out["batch_over_single_per_cpu_s"] = (out["batch_core_one_worker"]["simulated_s_per_cpu_s"]
                                          / out["single_run_loop"]["simulated_s_per_cpu_s"])
    out["load_average_at_end"] = os.getloadavg()
    out["targets"] = {
        f"campaign_{args.runs}x{args.duration:g}s_wall_le_{CAMPAIGN_TARGET_S:g}s": wall <= CAMPAIGN_TARGET_S,
        f"batch_core_ge_{BATCH_SPEEDUP_TARGET:g}x_single": speedup >= BATCH_SPEEDUP_TARGET,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
