#!/usr/bin/env python3
"""Controller step cost and offline simulation speed, as JSON.

For each shipped example: the mean and p99 wall time of one SampledController.step (µs) measured over a
closed-loop run, its ratio to the 100 ms control period, and the offline closed loop's speed in
simulated seconds per wall second (plant RK4 included). Run from the repository root:

    python bench/step_cost.py [--duration 60] [--repeats 3] [--example bluerov2_heavy ...]

The closed loop is deterministic, so step k does the same work in every repeat: ``step_cpu_us_*_intrinsic``
are the percentiles over k of the smallest CPU time step k took in ``--repeats`` identical runs, which
removes what other processes and the host (this machine is a VM: its steal time counts as the thread's
CPU time) add to single samples; the raw percentiles of the first run are kept beside them. The
``machine_jitter`` entry is the same measurement on a fixed numpy workload of about the same size (60
6×6 solves) in the same process: its p99/p50 is what the machine adds to any code's p99.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from marine_adaptive_control.runs.example_registry import EXAMPLES  # noqa: E402
from marine_adaptive_control.runs.examples import make_controller, make_plant, make_schedule  # noqa: E402
from marine_adaptive_control.runs.settings import load_yaml  # noqa: E402


def _closed_loop(example, duration):
    """(steps, wall ns, CPU ns (steps,) each, wall s, settings, vehicle, mode, h) of one closed loop."""
    s = load_yaml(EXAMPLES[example].config_path()).replace(duration_s=duration)
    plant, ctrl, sched = make_plant(s), make_controller(s), make_schedule(s)
    x = plant.initial_state(eta0=s.initial_pose) if s.initial_pose else plant.initial_state()
    vehicle, mode = s.vehicle, s.mode
    h = ctrl.h
    steps = int(round(duration / h))
    step_ns = np.empty(steps)
    cpu_ns = np.empty(steps)   # CPU time of the step (thread clock): excludes time the OS ran other processes
    t_start = time.perf_counter()
    for k in range(steps):
        eta, v, v_dot, u = plant.measure(x)
        sp = sched(k * h)
        t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        out = ctrl.step(eta, v, v_dot, u, sp)
        step_ns[k] = time.perf_counter_ns() - t0
        cpu_ns[k] = time.thread_time_ns() - c0
        x = plant.propagate(x, out.u_c, h)
    wall = time.perf_counter() - t_start
    return steps, step_ns, cpu_ns, wall, s, vehicle, mode, h


def machine_jitter(samples=4000):
    """p50 / p99 (µs) and their ratio of a fixed numpy workload (60 solves of a 6×6 system) timed like a step."""
    rng = np.random.default_rng(0)
    a, b = rng.random((6, 6)) + 6.0 * np.eye(6), rng.random(6)
    cpu = np.empty(samples)
    for k in range(samples):
        c0 = time.thread_time_ns()
        for _ in range(60):
            np.linalg.solve(a, b)
        cpu[k] = time.thread_time_ns() - c0
    us = cpu / 1e3
    p50, p99 = float(np.percentile(us, 50)), float(np.percentile(us, 99))
    return {"workload": "60 numpy.linalg.solve of 6x6", "cpu_us_p50": p50, "cpu_us_p99": p99, "p99_over_p50": p99 / p50}


def measure(example, duration, repeats=1):
    steps, step_ns, cpu_ns, wall, s, vehicle, mode, h = _closed_loop(example, duration)
    cpu_min = cpu_ns.copy()
    for _ in range(repeats - 1):
        cpu_min = np.minimum(cpu_min, _closed_loop(example, duration)[2])
    us = step_ns / 1e3
    return {"example": example, "vehicle": vehicle, "mode": mode, "steps": steps, "repeats": repeats,
            "step_us_mean": float(us.mean()), "step_us_p50": float(np.percentile(us, 50)),
            "step_us_p99": float(np.percentile(us, 99)), "step_us_max": float(us.max()),
            "step_over_period_p99": float(np.percentile(us, 99) * 1e-6 / h),
            "step_cpu_us_p50": float(np.percentile(cpu_ns / 1e3, 50)),
            "step_cpu_us_p99": float(np.percentile(cpu_ns / 1e3, 99)),
            "step_cpu_us_p50_intrinsic": float(np.percentile(cpu_min / 1e3, 50)),
            "step_cpu_us_p99_intrinsic": float(np.percentile(cpu_min / 1e3, 99)),
            "plant_substeps": s.substeps,
            "simulated_s_per_wall_s": duration / wall}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="simulated seconds per example (default 60)")
    ap.add_argument("--repeats", type=int, default=3,
                    help="identical closed loops per example for the intrinsic percentiles (default 3)")
    ap.add_argument("--example", nargs="*", help="examples to measure (default: all, incl. bluerov2_heavy)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    examples = ("rov_speed", "ship_heading", "vessel_velocity", "vessel_position", "bluerov2_heavy")
    rows = [measure(ex, args.duration, args.repeats) for ex in (args.example or examples)]
    print(json.dumps({"benchmark": "step_cost", "python": sys.version.split()[0], "numpy": np.__version__,
                      "machine_jitter": machine_jitter(), "results": rows}, indent=2))


if __name__ == "__main__":
    main()
