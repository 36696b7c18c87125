"""``run_examples``: the main job — both paper examples and the BlueROV2 Heavy end to end, as ROS 2 processes over DDS.

For each example and each sensor profile (``--sensors``, default ``ideal typical``: the paper's exact
measurements, then every sensor at its own rate with its noise and bias, docs/guides/sensors.md) it starts,
the way ``ros2 run`` would (``<prefix>/lib/marine_adaptive_control/<exe>``
found through the ament index), in a namespace of its own and on its own ``ROS_DOMAIN_ID`` with
localhost-only discovery:

* ``recorder``: every topic of the run into ``<out>/<example>/<profile>/<example>.mcap``;
* ``controller``: the cascaded adaptive law at 10 Hz (simulated time, lockstep);
* ``reference_publisher``: the config's set-point schedule, published on ``reference/speed`` or
  ``reference/heading`` as the run goes (the set-point changes several times during the run);
* ``simulator``: the vehicle with its actuator lag, driving ``/clock`` (lockstep: one plant step per
  command, as fast as the two processes exchange messages), exiting when ``duration_s`` is simulated.

Then it stops the others with SIGINT (the recorder finishes and indexes its file), reads the MCAP file
back, and writes the convergence summary and figures made from it (``summary.json``, PNGs) next to it.
At the end ``<out>/ros_summary.json`` holds every run's summary and ``<out>/ros_summary.md`` a table of
them (final estimates, settling times, tracking error, wall time), all computed from the MCAP files.

What differs between examples is their registry entry's (:mod:`..runs.example_registry`): the parameter
file, the namespace, the sensor profiles the nodes run them with, the run length and which report.
``bluerov2_heavy`` (6 DOF, eight thrusters, 100 Hz) runs the same way from
``config/offline/bluerov2_heavy.yaml`` (:func:`..logs.log_report.write_pose_report`: set-points on
``reference/pose``,
summary of every T̂ and the position and attitude errors, from the MCAP); with ``ideal`` sensors only
(a sensor profile over ROS is refused for 6-DOF vehicles), and for its entry's ``ros_duration_s``
unless ``--duration`` says otherwise.

    ros2 run marine_adaptive_control run_examples [--examples rov_speed ship_heading bluerov2_heavy]
                                                  [--sensors ideal typical] [--out out] [--duration S]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from ..ros.main_job import run_example, summary_table
from ..runs.example_registry import EXAMPLES, NAMES, SENSOR_PROFILES, main_job_examples
from ..runs.run_budget import prepare_out_dir
from ..runs.settings import SettingsError


def _fmt(x):
    return "never" if x is None else f"{x:.1f} s"


def build_parser():
    """The argument parser of this command (also used to generate docs/reference/cli.md)."""
    ap = argparse.ArgumentParser(prog="run_examples", description=__doc__.split("\n\n")[0])
    defaults = main_job_examples()
    limited = [e.name for e in EXAMPLES.values() if e.ros_sensors == ("ideal",)]
    ap.add_argument("--examples", nargs="*", default=list(defaults), choices=NAMES,
                    help=f"examples to run (default: {' '.join(defaults)}; the 6-DOF "
                         f"{', '.join(limited)} with ideal sensors only)")
    ap.add_argument("--sensors", nargs="+", default=["ideal", "typical"], choices=SENSOR_PROFILES,
                    help="sensor profiles to run each example with (default: ideal typical; docs/guides/sensors.md)")
    ap.add_argument("--out", default="out", help="output folder (default: ./out)")
    ap.add_argument("--domain-id", type=int, default=None,
                    help="first ROS_DOMAIN_ID to use (default: $ROS_DOMAIN_ID or 42); one per run")
    ap.add_argument("--timeout", type=float, default=900.0, help="longest wall time per example [s]")
    ap.add_argument("--duration", type=float, default=None,
                    help="simulated duration of every run [s] (default: the config's duration_s; "
                         + ", ".join(f"{e.name}: {e.ros_duration_s:g} s" for e in EXAMPLES.values()
                                     if e.ros_duration_s is not None) + ")")
    return ap


def main(argv=None):
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.duration is not None and not args.duration > 0:
        ap.error("--duration must be > 0")
    base = args.domain_id if args.domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "42") or 42)
    out = Path(args.out)
    try:   # before any node starts: --out must be a writable directory (or creatable)
        for example in args.examples:
            prepare_out_dir(args.out, example)
    except SettingsError as exc:
        ap.error(str(exc))
    results = {}
    profiles = list(dict.fromkeys(args.sensors))
    runs = [(example, profile) for example in args.examples for profile in profiles
            if profile in EXAMPLES[example].ros_sensors]
    skipped = sorted(set(args.examples) - {e for e, _ in runs})
    if skipped:
        allowed = sorted({p for e in skipped for p in EXAMPLES[e].ros_sensors})
        ap.error(f"{', '.join(skipped)} runs over ROS with --sensors {' '.join(allowed)} only (6-DOF vehicles)")
    for example in dict.fromkeys(args.examples):
        entry = EXAMPLES[example]
        others = [p for p in profiles if p not in entry.ros_sensors]
        if others:
            print(f"[run_examples] {example}: {' '.join(entry.ros_sensors)} sensors only over ROS (6-DOF); "
                  f"{', '.join(others)} skipped (offline: reproduce --example {example} --sensors ...)", flush=True)
    for i, (example, profile) in enumerate(runs):
        duration = args.duration if args.duration is not None else EXAMPLES[example].ros_duration_s
        s = run_example(example, out, (base + i) % 102, args.timeout, print, sensors=profile, duration_s=duration)
        if "adaptive" in s:
            a, when = s["adaptive"], s["adaptive"]["T_hat_within_5pct_from_s"]
            print(f"[run_examples] {example} ({profile} sensors): every T̂ within 5 % from {_fmt(when)}; "
                  f"2nd-half RMS position {100 * a['position_rms_m']:.3g} cm, attitude {a['attitude_rms_deg']:.3g}°; "
                  f"{s['ros_run']['wall_time_s']:.1f} s wall", flush=True)
        else:
            st = s["settling_time_s"]
            print(f"[run_examples] {example} ({profile} sensors): final "
                  f"{', '.join(f'{k}={v:.4f}' for k, v in s['final_estimates'].items())}; "
                  f"every estimate within 5 %: {_fmt(st['5%'])}, 2 %: {_fmt(st['2%'])}, 1 %: {_fmt(st['1%'])}; "
                  f"{s['ros_run']['wall_time_s']:.1f} s wall", flush=True)
        results.setdefault(example, {})[profile] = s
    (out / "ros_summary.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    (out / "ros_summary.md").write_text(summary_table(results))
    print(summary_table(results), end="")
    print(out / "ros_summary.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
