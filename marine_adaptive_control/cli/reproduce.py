"""``reproduce``: run the paper's examples offline (no ROS) and write figures and a JSON summary.

ros2 run marine_adaptive_control reproduce --example rov_speed
ros2 run marine_adaptive_control reproduce --example ship_heading --true m=2 d=0.5 T=0.5 --out out
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .. import __version__
from ..campaigns.bluerov2_campaign import reproduce_from_campaign
from ..campaigns.campaign_draws import read_definition
from ..campaigns.campaign_space import run_settings
from ..core import learning_status, model_fit
from ..core.runner import log_shapes
from ..runs.analysis import summarize
from ..runs.assembly import run, true_values
from ..runs.bluerov2_example import reproduce as reproduce_own
from ..runs.bluerov2_example import run as run_6dof
from ..runs.example_registry import DEFAULT_EXAMPLE, EXAMPLES, NAMES, SENSOR_PROFILES
from ..runs.overrides import apply_sets, parse_pairs
from ..runs.plotting import PlotsUnavailable, plot_baseline, plot_estimates, plot_states, require_matplotlib
from ..runs.settings import SettingsError, from_mapping, load_yaml, to_mapping
from ..runs.vehicle_settings import resolve
from ..vehicles import make_vehicle


def build_settings(args):
    if getattr(args, "from_campaign", None) is not None:   # run K of a campaign, alone
        return run_settings(read_definition(args.from_campaign), args.run), Path(args.from_campaign)
    path = Path(args.config) if args.config else EXAMPLES[args.example].config_path()
    settings = load_yaml(path)
    data = to_mapping(settings)
    data["true_values"].update(parse_pairs(args.true, "--true"))
    data["initial_estimates"].update(parse_pairs(args.initial, "--initial"))
    apply_sets(data, args.set)
    for attr, key in (("duration", "duration_s"), ("seed", "seed"), ("rate", "sample_rate_hz")):
        if getattr(args, attr) is not None:
            data[key] = getattr(args, attr)
    if args.no_hold_compensation:
        data["hold_compensation"] = False
    return from_mapping(data), path


#: Runs shorter than this many samples start at once (a few seconds at most): no estimate.
BUDGET_MIN_SAMPLES = 100_000
#: Samples of the real loop timed to estimate the cost of one step.
CALIBRATION_SAMPLES = 300
#: Longest run started without --force, s of wall time (estimated).
MAX_UNATTENDED_S = 3600.0
#: Share of the available memory a run may plan to use.
MEMORY_SHARE = 0.5
#: What the interpreter, numpy and the summary take besides the logs, bytes (measured: 40 MB).
BASE_MEMORY_BYTES = 100 * 2**20
#: Memory per byte of the two logs (adaptive and baseline, held to the end), without and with the
#: figures, which draw every sample. Measured on rov_speed at 200 001 samples: 1.1 and 2.9.
LOG_COPIES = {False: 2.0, True: 4.0}
#: Figures and summary.json, bytes (a few PNGs of fixed size).
DISK_BYTES = 10 * 2**20


def available_memory() -> int:
    """Bytes of memory available to a new process: MemAvailable of /proc/meminfo, else free pages."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def estimate_run(settings, plots: bool) -> dict:
    """Time [s], memory and disk [bytes] of ``reproduce`` for ``settings``, before it starts.

    Memory = the two logs (``samples`` rows of ``row_bytes``, :func:`~.core.runner.log_shapes`) times
    :data:`LOG_COPIES` + :data:`BASE_MEMORY_BYTES`; time = 2 runs x samples x the cost of one step,
    timed on the real loop (runs of :data:`CALIBRATION_SAMPLES` and a tenth of it: their difference
    leaves out the set-up).
    """
    veh = make_vehicle(settings.vehicle)
    h = 1.0 / settings.sample_rate_hz
    samples = int(round(settings.duration_s / h)) + 1
    row_bytes = 8 * sum(int(np.prod(shape)) for shape in log_shapes(veh.n, veh.p, veh.regressor.q).values())
    return estimate_calibrated(lambda n: run(settings.replace(duration_s=n * h)), samples, runs=2, plots=plots,
                               row_bytes=row_bytes)


def log_row_bytes(log) -> int:
    """Bytes per sample of a run's log (a :class:`~.core.runner.SampleLog`, or a mapping of per-sample arrays)."""
    shapes = getattr(log, "shapes", None)
    if shapes is not None:
        return 8 * sum(int(np.prod(shape)) for shape in shapes.values())
    rows = [np.asarray(v) for v in dict(log).values()]
    n = max((len(a) for a in rows if a.ndim), default=1)
    return int(sum(a.nbytes for a in rows if a.ndim and len(a) == n) // max(n, 1))


def estimate_calibrated(run_samples, samples: int, runs: int, plots: bool, disk_logs: int = 0,
                        row_bytes=None) -> dict:
    """Time [s], memory and disk [bytes] of ``runs`` runs of ``samples`` samples each, before they start:
    ``run_samples(n)`` runs ``n`` samples of the real loop and returns its log, which gives the cost of one
    step (runs of :data:`CALIBRATION_SAMPLES` and a tenth of it: their difference leaves out the set-up) and
    the log's bytes per sample (unless ``row_bytes`` gives them). Memory = the ``runs`` logs (held to the end)
    times :data:`LOG_COPIES` + :data:`BASE_MEMORY_BYTES`; disk = :data:`DISK_BYTES` + ``disk_logs`` logs written
    whole.
    """
    cost, log = [], None
    for n in (CALIBRATION_SAMPLES // 10, CALIBRATION_SAMPLES):   # the difference cancels the set-up
        t0 = time.process_time()   # CPU time: the wall clock of a busy machine would exaggerate it
        log = run_samples(n)
        cost.append(time.process_time() - t0)
    step_s = max(cost[1] - cost[0], cost[1] / 10) / (CALIBRATION_SAMPLES - CALIBRATION_SAMPLES // 10)
    row_bytes = log_row_bytes(log) if row_bytes is None else row_bytes
    return {
        "samples": samples, "runs": runs, "row_bytes": row_bytes, "step_s": step_s,
        "time_s": runs * samples * step_s,
        "memory_bytes": int(runs * samples * row_bytes * LOG_COPIES[bool(plots)] + BASE_MEMORY_BYTES),
        "disk_bytes": DISK_BYTES + disk_logs * samples * row_bytes,
    }


def budget_gate(samples: int, make_estimate, out_dir: Path, force: bool, say):
    """Estimate a run of ``samples`` samples (``make_estimate()``, :func:`estimate_run`-like) unless it is
    shorter than :data:`BUDGET_MIN_SAMPLES`, and refuse it when it does not fit (:func:`budget_problem`) unless
    ``force``. Returns None to go on, or the exit status (2) after saying why on stderr in one line.
    """
    if samples < BUDGET_MIN_SAMPLES:
        return None
    try:
        estimate = make_estimate()
    except (SettingsError, ValueError, ArithmeticError) as exc:
        print(f"reproduce: error: {exc}", file=sys.stderr)
        return 2
    problem = budget_problem(estimate, out_dir)
    if problem is not None and not force:
        print(f"reproduce: refused: {problem}. Shorten --duration, or start it anyway with --force.",
              file=sys.stderr)
        return 2
    say(f"[reproduce] estimate: {estimate['time_s']:.0f} s, {estimate['memory_bytes'] / 2**20:.0f} MiB"
        + (f" (--force: {problem})" if problem else ""))
    return None


def estimate_bluerov2(s, plots: bool, sensors="ideal", seed=0) -> dict:
    """:func:`estimate_calibrated` for ``reproduce --example bluerov2_heavy`` (``s``: its
    :class:`~..runs.bluerov2_example.ExampleSettings`): three runs (adaptive, known-parameter, PID), their logs held to
    the end, the PID log written to MCAP.
    """
    h = 1.0 / s.sample_rate_hz
    samples = int(round(s.duration_s / h)) + 1
    return estimate_calibrated(lambda n: run_6dof(s.replace(duration_s=n * h), "theorem", sensors=sensors,
                                                  seed=seed), samples, runs=3, plots=plots, disk_logs=1)


def budget_problem(estimate: dict, out_dir: Path):
    """Why the estimated run does not fit this machine (memory, disk) or is too long, else None."""
    gib = 2**30
    free_mem = available_memory()
    free_disk = shutil.disk_usage(out_dir).free
    e = estimate
    said = (f"{e['samples']:,} samples x {e.get('runs', 2)} runs: about {e['time_s'] / 3600:.1f} h "
            f"({e['step_s'] * 1e6:.0f} us CPU per step, measured), {e['memory_bytes'] / gib:.1f} GiB of memory "
            f"({e['row_bytes']} B per sample per log), {e['disk_bytes'] / 2**20:.0f} MiB on disk")
    if e["memory_bytes"] > MEMORY_SHARE * free_mem:
        return f"the run does not fit in memory: {said}; {free_mem / gib:.1f} GiB available"
    if e["disk_bytes"] > free_disk:
        return f"the run does not fit on disk: {said}; {free_disk / 2**20:.0f} MiB free in {out_dir}"
    if e["time_s"] > MAX_UNATTENDED_S:
        return f"the run would take longer than {MAX_UNATTENDED_S / 3600:g} h: {said}"
    return None


def prepare_out_dir(out: str, example: str) -> Path:
    """``<out>/<example>``, created and checked writable; SettingsError with the reason otherwise."""
    root = Path(out)
    if root.exists() and not root.is_dir():
        raise SettingsError(f"--out {out}: is not a directory")
    out_dir = root / example
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out_dir):
            pass
    except OSError as exc:
        raise SettingsError(f"--out {out}: cannot write to {out_dir} ({exc.strerror or exc})") from None
    return out_dir


def _write_outputs(args, settings, summary, log, base_log, out_dir: Path) -> Path:
    """The figures (unless --no-plots) and summary.json; returns the summary's path."""
    veh = make_vehicle(settings.vehicle)
    if not args.no_plots:
        names = list(veh.parameter_names) + list(veh.time_constant_names)
        figs = {
            "states": plot_states(log, vehicle=settings.vehicle, mode=settings.mode, dof_names=veh.dof_names,
                                  actuator_names=veh.actuator_names, path=out_dir / "states.png",
                                  title=f"{EXAMPLES[args.example].title}: states and tracking errors"),
            "estimates": plot_estimates(log, names=names, truth=summary["true_values"],
                                        path=out_dir / "estimates.png",
                                        title=f"{EXAMPLES[args.example].title}: estimates / true values"),
            "baseline": plot_baseline(log, base_log, mode=settings.mode, vehicle=settings.vehicle,
                                      path=out_dir / "baseline.png"),
        }
        summary["figures"] = {k: str(v) for k, v in figs.items()}
    path = out_dir / "summary.json"
    path.write_text(json.dumps(summary, indent=2, default=float) + "\n")
    return path


def _fmt(x, digits=1):
    return "never" if x is None else f"{x:.{digits}f} s"


def build_parser():
    """The argument parser of this command (also used to generate docs/reference/cli.md)."""
    parser = argparse.ArgumentParser(
        prog="reproduce",
        description="Reproduce the simulation examples of Fossen & Fjellstad offline: runs the cascaded "
                    "adaptive controller and the negligible-actuator baseline on the lagged plant, and "
                    "writes <out>/<example>/summary.json and PNG figures.",
        epilog="Examples: " + "; ".join(f"{k}: {e.title}" for k, e in EXAMPLES.items()))
    parser.add_argument("--example", choices=NAMES, default=DEFAULT_EXAMPLE,
                        help=f"which example to run (default: {DEFAULT_EXAMPLE})")
    parser.add_argument("--config", help="settings file (ROS 2 parameter YAML); default: config/<example>.yaml")
    parser.add_argument("--true", nargs="*", metavar="NAME=VALUE",
                        help="true plant parameters, e.g. --true m=2 d0=0.5 T=0.5")
    parser.add_argument("--initial", nargs="*", metavar="NAME=VALUE",
                        help="initial estimates, e.g. --initial m=1 d0=0.25 T=0.2")
    parser.add_argument("--set", nargs="*", metavar="DOTTED=VALUE",
                        help="any other setting, e.g. --set gains.k_u=[4.0] reference.omega=2")
    parser.add_argument("--duration", type=float, help="run length [s]")
    parser.add_argument("--seed", type=int, help="random seed (measurement noise)")
    parser.add_argument("--rate", type=float, help="controller rate [Hz] (default 10)")
    parser.add_argument("--no-hold-compensation", action="store_true",
                        help="use the plain zero-order-hold law (shows the T̂ bias the correction removes)")
    parser.add_argument("--sensors", choices=SENSOR_PROFILES, default=None,
                        help="sensor profile (rates, noise, bias; docs/guides/sensors.md); default: ideal (the paper), "
                             "or the campaign's profile with --from-campaign")
    parser.add_argument("--out", default="out", help="output folder (default: ./out)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="print only the summary path")
    parser.add_argument("--from-campaign", metavar="DIR",
                        help="re-run one run of the campaign in DIR alone (with --run K; its own settings)")
    parser.add_argument("--run", type=int, metavar="K", help="run index for --from-campaign")
    parser.add_argument("--force", action="store_true",
                        help=f"start a run even when its estimate exceeds the machine's free memory/disk "
                             f"or {MAX_UNATTENDED_S / 3600:g} h (long runs are estimated before they start)")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if (args.from_campaign is None) != (args.run is None):
        parser.error("--from-campaign DIR and --run K go together")
    if args.from_campaign is not None:
        given = [f for f, v in (("--config", args.config), ("--true", args.true), ("--initial", args.initial),
                                ("--set", args.set), ("--duration", args.duration), ("--seed", args.seed),
                                ("--rate", args.rate), ("--no-hold-compensation", args.no_hold_compensation)) if v]
        if given:
            parser.error(f"--from-campaign uses the run's own settings; drop {', '.join(given)}")

    if args.from_campaign is not None:   # a campaign of an example with its own settings takes its own path
        try:
            name = read_definition(args.from_campaign).get("example")
        except SettingsError as exc:
            parser.error(str(exc))
        if isinstance(name, str) and name in EXAMPLES and EXAMPLES[name].own_settings:
            return reproduce_from_campaign(args, parser)
    if EXAMPLES[args.example].own_settings and args.from_campaign is None:   # its own settings type and run
        return reproduce_own(args, parser, budget=lambda s, sensors, out_dir, say: budget_gate(
            s.duration_s * s.sample_rate_hz + 1,
            lambda: estimate_bluerov2(s, not args.no_plots, sensors, args.seed or 0), out_dir, args.force, say))
    try:
        settings, cfg_path = build_settings(args)
    except (SettingsError, ValueError) as exc:
        parser.error(str(exc))
    try:   # the vehicle's own checks (initial estimates inside the projection box, ...): one line, exit 2
        resolve(settings)
    except SettingsError as exc:
        print(f"reproduce: error: {exc}", file=sys.stderr)
        return 2
    args.example = settings.example if args.from_campaign is not None else args.example
    if args.from_campaign is not None:              # the campaign's own sensor profile
        profile = read_definition(args.from_campaign).get("sensors", "ideal")
        if args.sensors not in (None, profile):
            parser.error(f"--from-campaign: this campaign ran with --sensors {profile}; drop --sensors "
                         f"{args.sensors}")
        args.sensors = profile
    args.sensors = args.sensors or "ideal"
    if args.sensors not in EXAMPLES[args.example].sensors:
        parser.error(f"--sensors {args.sensors}: {args.example} runs with "
                     f"{', '.join(EXAMPLES[args.example].sensors)}")
    if not args.no_plots:
        try:
            require_matplotlib()
        except PlotsUnavailable as exc:
            print(f"reproduce: error: {exc}", file=sys.stderr)
            return 2


    try:
        out_dir = prepare_out_dir(args.out, args.example)
    except SettingsError as exc:
        parser.error(str(exc))
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    refused = budget_gate(settings.duration_s * settings.sample_rate_hz + 1,
                          lambda: estimate_run(settings, plots=not args.no_plots), out_dir, args.force, say)
    if refused is not None:
        return refused
    say(f"[reproduce] {args.example}: {EXAMPLES[args.example].title} — config {cfg_path}")
    say(f"[reproduce] true {true_values(settings)}, {settings.duration_s:g} s at {settings.sample_rate_hz:g} Hz")
    t0 = time.perf_counter()
    last = [-1]

    def progress(frac):
        pct = int(frac * 100)
        if not args.quiet and pct // 10 != last[0]:
            last[0] = pct // 10
            print(f"[reproduce]   adaptive run {pct:3d} %", flush=True)

    try:
        summary, log, base_log = summarize(settings, progress=progress, sensors=args.sensors)
    except (SettingsError, ValueError, ArithmeticError) as exc:
        print(f"reproduce: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError as exc:          # a --force run beyond the machine
        print(f"reproduce: error: out of memory during the run ({exc}); nothing written", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0
    summary["settings"] = to_mapping(settings)
    summary["config_file"] = str(cfg_path)
    summary["package_version"] = __version__
    summary["wall_time_s"] = wall
    summary["simulated_seconds_per_wall_second"] = 2 * settings.duration_s / wall if wall > 0 else None

    try:
        path = _write_outputs(args, settings, summary, log, base_log, out_dir)
    except OSError as exc:   # e.g. the disk filled up during the run
        print(f"reproduce: error: cannot write the results to {out_dir}: {exc}", file=sys.stderr)
        return 1

    st = summary["settling_time_s"]
    say(f"[reproduce] final estimates {', '.join(f'{k}={v:.4f}' for k, v in summary['final_estimates'].items())}")
    say(f"[reproduce] every estimate within 5 %: {_fmt(st['5%'])}, 2 %: {_fmt(st['2%'])}, 1 %: {_fmt(st['1%'])}")
    b = summary["baseline"]
    say(f"[reproduce] RMS tracking error (2nd half) {summary['rms_tracking_error']:.3g}; baseline "
        f"{'stable' if b['stable'] else 'UNSTABLE'} with {b['rms_tracking_error']:.3g}")
    if summary.get("learning"):   # docs/guides/learning-status.md
        say(f"[reproduce] learning: {learning_status.summary_line(summary['learning'])}")
    if summary.get("model_fit"):   # docs/guides/your-own-vehicle.md, "Damping form and bias"
        say(f"[reproduce] {model_fit.summary_line(summary['model_fit'])}")
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
