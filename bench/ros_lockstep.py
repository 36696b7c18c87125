#!/usr/bin/env python3
"""Speed of the simulated-time ROS loop (simulator + controller in lockstep over DDS), as JSON.

For each example: wall time of a lockstep run of ``duration_s`` simulated seconds between two separate
processes (found through the ament index, as ``ros2 run`` does), the speed-up over real time, and, as
the baseline measured in the same command, the offline closed loop's speed (``examples.run``) and the
ratio of the two. Needs the colcon install space: run under ``bash scripts/dev.sh`` or after
``source install/setup.bash``:

    python bench/ros_lockstep.py [--duration 150] [--examples rov_speed ship_heading]
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from marine_adaptive_control.cli.run_examples import executable  # noqa: E402
from marine_adaptive_control.runs.examples import run  # noqa: E402
from marine_adaptive_control.runs.settings import config_dir, load_yaml  # noqa: E402


def lockstep(example, duration, domain_id):
    cfg = config_dir() / f"{example}.yaml"
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    common = ["--ros-args", "--params-file", str(cfg), "-p", f"duration_s:={duration}"]
    with tempfile.TemporaryFile("w+") as slog, tempfile.TemporaryFile("w+") as clog:
        ctl = subprocess.Popen(executable("controller") + common + ["-p", "lockstep:=true", "-p", "use_sim_time:=true",
                                                                     "-p", "setpoint_source:=schedule"],
                               env=env, stdout=clog, stderr=subprocess.STDOUT)
        t0 = time.monotonic()
        sim = subprocess.run(executable("simulator") + common + ["-p", "lockstep:=true", "-p", "exit_when_done:=true"],
                             env=env, stdout=slog, stderr=subprocess.STDOUT, timeout=1800)
        total = time.monotonic() - t0
        ctl.send_signal(2)
        ctl.wait(10)
        slog.seek(0)
        text = slog.read()
    m = re.search(r"simulated in ([0-9.]+) s wall time", text)
    if sim.returncode != 0 or not m:
        raise SystemExit(f"lockstep run of {example} failed:\n{text[-2000:]}")
    loop_wall = float(m.group(1))
    return loop_wall, total


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=150.0, help="simulated seconds per run (default 150)")
    ap.add_argument("--examples", nargs="*", default=["rov_speed", "ship_heading"])
    ap.add_argument("--domain-id", type=int, default=77)
    args = ap.parse_args(argv)
    rows = []
    for i, ex in enumerate(args.examples):
        loop_wall, total = lockstep(ex, args.duration, args.domain_id + i)
        s = load_yaml(config_dir() / f"{ex}.yaml").replace(duration_s=args.duration)
        t0 = time.perf_counter()
        run(s)
        offline = time.perf_counter() - t0
        rows.append({"example": ex, "simulated_s": args.duration,
                     "lockstep_loop_wall_s": loop_wall, "lockstep_speedup": args.duration / loop_wall,
                     "lockstep_process_wall_s_incl_startup": total,
                     "offline_wall_s": offline, "offline_speedup": args.duration / offline,
                     "offline_over_lockstep_speed_ratio": loop_wall / offline})
        print(f"# {ex}: lockstep {args.duration / loop_wall:.1f}x real time, offline {args.duration / offline:.0f}x",
              file=sys.stderr, flush=True)
    print(json.dumps({"benchmark": "ros_lockstep", "cpus": os.cpu_count(), "results": rows}, indent=2))


if __name__ == "__main__":
    main()
