#!/usr/bin/env python3
"""Throughput of the 6-DOF ``bluerov2_heavy`` campaign, as JSON: the single-run loop and the campaign on two workers.

The batch core steps scalar vehicles only, so a BlueROV2 campaign runs each run through the example's
single-run path inside its Dask task (``marine_adaptive_control/campaigns/single_run_campaign.py``). Both figures are
measured in the same command on runs of the default campaign space (true values 0.5–2 x the von Benzon
values and 0.05 s lags, Wu 2018 starts; 100 Hz, 2 RK4 substeps):

* ``single_run_loop``: :func:`marine_adaptive_control.campaigns.single_run_campaign.run_one` (the single-run
  path plus the row's reductions), one run after another in this process;
* ``campaign_two_workers``: the ``campaign`` command (a fresh process: interpreter start, imports, local Dask
  cluster of ``--workers`` processes, parquet, summary and figures, shut-down — all in the wall time).

``campaign_over_single_throughput`` is the ratio of their runs per wall second (at best the worker count, as
nothing is vectorised); ``..._per_cpu_s`` the ratio per CPU second (≈ 1: the same work, plus Dask's
overhead). Run from the repository root:

    python bench/campaign_6dof_throughput.py [--runs 8] [--duration 60] [--single-runs 2] [--workers 2] \
        [--json bench/campaign_6dof_throughput.json]

On a shared machine the wall times depend on the load (``load_average_at_start`` / ``_at_end`` are reported);
compare CPU seconds.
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

from marine_adaptive_control.campaigns.campaign_space import make_definition  # noqa: E402
from marine_adaptive_control.campaigns.single_run_campaign import run_one, run_settings  # noqa: E402
from marine_adaptive_control.runs.settings import config_dir, load_yaml  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from campaign_throughput import campaign_command, rates  # noqa: E402  (the ROV bench's: one definition)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8, help="campaign runs (default 8)")
    ap.add_argument("--duration", type=float, default=60.0, help="run length [s] (default 60)")
    ap.add_argument("--single-runs", type=int, default=2, help="runs of the single-run loop (default 2)")
    ap.add_argument("--workers", type=int, default=2, help="campaign workers (default 2)")
    ap.add_argument("--json", help="also write the JSON to this file")
    args = ap.parse_args()

    base = load_yaml(config_dir() / "offline" / "bluerov2_heavy.yaml").replace(duration_s=args.duration)
    definition = make_definition("bluerov2_heavy", base, runs=max(args.runs, args.single_runs),
                                 true_range=["0.5:2"], initial_range=None, seed=0)
    out = {"example": "bluerov2_heavy", "path": "single-run path in each Dask task (the batch core is scalar only)",
           "sample_rate_hz": base.sample_rate_hz, "substeps": base.substeps, "cpus": os.cpu_count(),
           "load_average_at_start": os.getloadavg()}

    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(args.single_runs):
        run_one(run_settings(definition, k))
    out["single_run_loop"] = rates(args.single_runs, args.duration, time.perf_counter() - t0,
                                   time.process_time() - c0)

    with tempfile.TemporaryDirectory() as tmp:
        cmd = campaign_command() + ["--example", "bluerov2_heavy", "--runs", str(args.runs), "--duration",
                                    str(args.duration), "--seed", "0", "--out", tmp, "--workers", str(args.workers),
                                    "--quiet"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            sys.exit(f"campaign failed:\n{proc.stderr}")
        summary = json.loads((Path(tmp) / "campaign.json").read_text())
    camp = dict(rates(args.runs, args.duration, wall), workers=args.workers,
                campaign_internal_wall_s=summary["wall_time_s"], worker_cpu_s=summary["worker_cpu_s"],
                simulated_s_per_worker_cpu_s=args.runs * args.duration / summary["worker_cpu_s"],
                stable_runs=summary["stable_runs"])
    out["campaign_two_workers"] = camp
    out["campaign_over_single_throughput"] = camp["runs_per_s"] / out["single_run_loop"]["runs_per_s"]
    out["campaign_over_single_per_cpu_s"] = (camp["simulated_s_per_worker_cpu_s"]
                                             / out["single_run_loop"]["simulated_s_per_cpu_s"])
    out["load_average_at_end"] = os.getloadavg()
    text = json.dumps(out, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
