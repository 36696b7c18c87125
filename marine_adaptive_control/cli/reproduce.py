"""``reproduce``: run the paper's examples offline (no ROS) and write figures and a JSON summary.

ros2 run marine_adaptive_control reproduce --example rov_speed
ros2 run marine_adaptive_control reproduce --example ship_heading --true m=2 d=0.5 T=0.5 --out out
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .. import __version__
from ..campaigns.campaign_draws import read_definition
from ..campaigns.campaign_space import run_settings
from ..campaigns.single_run_campaign import rerun
from ..core import learning_status, model_fit
from ..core.errors import CoreError
from ..logs.offline_log import write_pid_log
from ..runs.analysis import SUMMARIES
from ..runs.assembly import true_values
from ..runs.example_registry import DEFAULT_EXAMPLE, EXAMPLES, NAMES, SENSOR_PROFILES
from ..runs.overrides import FAULT_HELP, apply_faults, apply_sets, fault_spec, parse_pairs
from ..runs.plotting import (
    PlotsUnavailable,
    plot_baseline,
    plot_estimates,
    plot_states,
    plot_thrusters_and_pose,
    require_matplotlib,
)
from ..runs.run_budget import MAX_UNATTENDED_S, budget_gate, estimate_pose_runs, estimate_run, prepare_out_dir
from ..runs.settings import SettingsError, from_mapping, load_yaml, to_mapping
from ..runs.vehicle_settings import resolve
from ..vehicles import make_vehicle


def _settings_from_args(args):
    if getattr(args, "from_campaign", None) is not None:   # run K of a campaign, alone
        return run_settings(read_definition(args.from_campaign), args.run), Path(args.from_campaign)
    path = Path(args.config) if args.config else EXAMPLES[args.example].config_path()
    settings = load_yaml(path)
    data = to_mapping(settings)
    data["true_values"].update(parse_pairs(args.true, "--true"))
    data["initial_estimates"].update(parse_pairs(args.initial, "--initial"))
    apply_sets(data, args.set)
    apply_faults(data, args.fault)
    for attr, key in (("duration", "duration_s"), ("seed", "seed"), ("rate", "sample_rate_hz")):
        if getattr(args, attr) is not None:
            data[key] = getattr(args, attr)
    if args.no_hold_compensation:
        data["hold_compensation"] = False
    return from_mapping(data), path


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


def _pose_line(summary) -> str:
    """The one line ``reproduce`` says about a ``thrusters_and_pose`` summary."""
    a, when = summary["adaptive"], summary["adaptive"]["T_hat_within_5pct_from_s"]
    r, rp = ({k: "n/a" if v is None else f"{v:.3g}" for k, v in summary[key].items()}   # None: a zero error
             for key in ("ratio_adaptive_over_known", "ratio_pid_over_adaptive"))
    return (f"[reproduce] every T̂ within 5 % from {'never' if when is None else f'{when:.1f} s'}; "
            f"2nd-half RMS position {a['position_rms_m'] * 100:.2f} cm, attitude {a['attitude_rms_deg']:.2f}°; "
            f"× known law: {r['position_rms_m']}, {r['attitude_rms_deg']}; PID ÷ adaptive: "
            f"{rp['position_rms_m']}, {rp['attitude_rms_deg']}")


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
    parser.add_argument("--fault", action="append", type=fault_spec, metavar="SPEC", help=FAULT_HELP)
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
                                ("--set", args.set), ("--fault", args.fault), ("--duration", args.duration),
                                ("--seed", args.seed),
                                ("--rate", args.rate), ("--no-hold-compensation", args.no_hold_compensation)) if v]
        if given:
            parser.error(f"--from-campaign uses the run's own settings; drop {', '.join(given)}")

    try:
        settings, cfg_path = _settings_from_args(args)
    except (SettingsError, ValueError) as exc:
        parser.error(str(exc))
    try:   # every list length and bound (initial estimates inside the projection box, ...) checked before anything
        resolve(settings)   # starts: one line, exit 2
    except SettingsError as exc:
        print(f"reproduce: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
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
    if args.from_campaign is not None and EXAMPLES[args.example].campaign == "single_run":   # its row, alone
        say(f"[reproduce] {args.example}: run {args.run} of the campaign in {args.from_campaign} alone "
            f"({settings.duration_s:g} s at {settings.sample_rate_hz:g} Hz)")
        try:
            summary = rerun(read_definition(args.from_campaign), args.run, out_dir, plots=not args.no_plots)
        except (SettingsError, CoreError, ValueError, ArithmeticError) as exc:
            print(f"reproduce: error: {exc}", file=sys.stderr)
            return 2
        summary["from_campaign"] = str(args.from_campaign)
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
        row, when = summary["campaign_row"], summary["campaign_row"]["thrusters_settled_5"]
        say(f"[reproduce] {'stable' if row['stable'] else 'UNSTABLE'}; every thruster T̂ within 5 % from "
            f"{'never' if when is None else f'{when:g} s'}; 2nd-half RMS position "
            + ("n/a" if row["position_rms_m"] is None else f"{100 * row['position_rms_m']:.2f} cm"))
        print(out_dir / "summary.json")
        return 0
    kind = EXAMPLES[args.example].summary
    estimate = (lambda: estimate_run(settings, plots=not args.no_plots)) if kind == "estimates" else \
        (lambda: estimate_pose_runs(settings, plots=not args.no_plots, sensors=args.sensors))
    refused = budget_gate(settings.duration_s * settings.sample_rate_hz + 1, estimate, out_dir, args.force, say)
    if refused is not None:
        return refused
    say(f"[reproduce] {args.example}: {EXAMPLES[args.example].title} — config {cfg_path}")
    if kind == "estimates":
        say(f"[reproduce] true {true_values(settings)}, {settings.duration_s:g} s at {settings.sample_rate_hz:g} Hz")
    else:
        say(f"[reproduce] {settings.duration_s:g} s at {settings.sample_rate_hz:g} Hz, {args.sensors} sensors, "
            "adaptive, known-parameter and PID runs")
    t0 = time.perf_counter()
    last = [-1]

    def progress(frac):
        pct = int(frac * 100)
        if not args.quiet and pct // 10 != last[0]:
            last[0] = pct // 10
            print(f"[reproduce]   adaptive run {pct:3d} %", flush=True)

    try:
        summary, log, *others = SUMMARIES[kind](settings, progress=progress if kind == "estimates" else None,
                                                 sensors=args.sensors)
    except (SettingsError, ValueError, ArithmeticError) as exc:
        print(f"reproduce: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError as exc:          # a --force run beyond the machine
        print(f"reproduce: error: out of memory during the run ({exc}); nothing written", file=sys.stderr)
        return 2
    if kind == "thrusters_and_pose":    # the three runs' figures of merit, and the PID run's log for identify
        summary["config_file"] = str(cfg_path)
        summary["wall_time_s"] = time.perf_counter() - t0
        if not args.no_plots:
            summary["figures"] = plot_thrusters_and_pose(log, others[0], settings, out_dir, others[1],
                                                         title=EXAMPLES[args.example].title)
        summary["pid_log"] = write_pid_log(settings, others[1], out_dir / "pid_run.mcap")
        path = out_dir / "summary.json"
        path.write_text(json.dumps(summary, indent=2, default=float) + "\n")
        say(_pose_line(summary))
        print(path)
        return 0
    base_log = others[0]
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
