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
from ..settings import SettingsError, config_dir, from_mapping, load_yaml, to_mapping

EXAMPLES = {
    "rov_speed": "Example 1: ROV surge speed, Theorem 1",
    "ship_heading": "Example 2: Nomoto ship heading autopilot, Theorem 2",
    "vessel_velocity": "3-DOF vessel, 4 thrusters, velocity mode (Theorem 1)",
    "vessel_position": "3-DOF vessel, 4 thrusters, position mode (Theorem 2)",
}


def _pairs(items, flag):
    out = {}
    for item in items or []:
        key, sep, val = item.partition("=")
        if not sep or not key:
            raise SettingsError(f"{flag}: expected NAME=VALUE, got {item!r}")
        try:
            out[key.strip()] = float(val)
        except ValueError:
            raise SettingsError(f"{flag} {key}: {val!r} is not a number") from None
    return out


def _set_dotted(mapping, dotted, raw):
    import yaml

    keys = dotted.split(".")
    node = mapping
    for k in keys[:-1]:
        node = node.setdefault(k, {})
        if not isinstance(node, dict):
            raise SettingsError(f"--set {dotted}: {k} is not a group")
    node[keys[-1]] = yaml.safe_load(raw)


def build_settings(args):
    if getattr(args, "from_campaign", None) is not None:   # run K of a campaign, alone
        from .campaign import reproduce_settings

        return reproduce_settings(args.from_campaign, args.run), Path(args.from_campaign)
    path = Path(args.config) if args.config else config_dir() / f"{args.example}.yaml"
    settings = load_yaml(path)
    data = to_mapping(settings)
    data["true_values"].update(_pairs(args.true, "--true"))
    data["initial_estimates"].update(_pairs(args.initial, "--initial"))
    for item in args.set or []:
        key, sep, val = item.partition("=")
        if not sep:
            raise SettingsError(f"--set: expected dotted.name=value, got {item!r}")
        _set_dotted(data, key.strip(), val)
    for attr, key in (("duration", "duration_s"), ("seed", "seed"), ("rate", "sample_rate_hz")):
        if getattr(args, attr) is not None:
            data[key] = getattr(args, attr)
    if args.no_hold_compensation:
        data["hold_compensation"] = False
    return from_mapping(data), path


def _fmt(x, digits=1):
    return "never" if x is None else f"{x:.{digits}f} s"


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="reproduce",
        description="Reproduce the simulation examples of Fossen & Fjellstad offline: runs the cascaded "
                    "adaptive controller and the negligible-actuator baseline on the lagged plant, and "
                    "writes <out>/<example>/summary.json and PNG figures.",
        epilog="Examples: " + "; ".join(f"{k}: {v}" for k, v in EXAMPLES.items()))
    parser.add_argument("--example", choices=sorted(EXAMPLES), default="rov_speed",
                        help="which example to run (default: rov_speed)")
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
    parser.add_argument("--sensors", choices=("ideal", "typical", "harsh"), default=None,
                        help="sensor profile (rates, noise, bias; docs/sensors.md); default: ideal (the paper), "
                             "or the campaign's profile with --from-campaign")
    parser.add_argument("--out", default="out", help="output folder (default: ./out)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="print only the summary path")
    parser.add_argument("--from-campaign", metavar="DIR",
                        help="re-run one run of the campaign in DIR alone (with --run K; its own settings)")
    parser.add_argument("--run", type=int, metavar="K", help="run index for --from-campaign")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    args = parser.parse_args(argv)
    if (args.from_campaign is None) != (args.run is None):
        parser.error("--from-campaign DIR and --run K go together")
    if args.from_campaign is not None:
        given = [f for f, v in (("--config", args.config), ("--true", args.true), ("--initial", args.initial),
                                ("--set", args.set), ("--duration", args.duration), ("--seed", args.seed),
                                ("--rate", args.rate), ("--no-hold-compensation", args.no_hold_compensation)) if v]
        if given:
            parser.error(f"--from-campaign uses the run's own settings; drop {', '.join(given)}")

    try:
        settings, cfg_path = build_settings(args)
    except (SettingsError, ValueError) as exc:
        parser.error(str(exc))
    args.example = settings.example if args.from_campaign is not None else args.example
    if args.from_campaign is not None:              # the campaign's own sensor profile
        from ..campaign_space import read_definition

        profile = read_definition(args.from_campaign).get("sensors", "ideal")
        if args.sensors not in (None, profile):
            parser.error(f"--from-campaign: this campaign ran with --sensors {profile}; drop --sensors "
                         f"{args.sensors}")
        args.sensors = profile
    args.sensors = args.sensors or "ideal"

    from ..analysis import summarize
    from ..assembly import true_values
    from ..vehicles import make_vehicle

    out_dir = Path(args.out) / args.example
    out_dir.mkdir(parents=True, exist_ok=True)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    say(f"[reproduce] {args.example}: {EXAMPLES[args.example]} — config {cfg_path}")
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
    wall = time.perf_counter() - t0
    summary["settings"] = to_mapping(settings)
    summary["config_file"] = str(cfg_path)
    summary["package_version"] = __version__
    summary["wall_time_s"] = wall
    summary["simulated_seconds_per_wall_second"] = 2 * settings.duration_s / wall if wall > 0 else None

    veh = make_vehicle(settings.vehicle)
    if not args.no_plots:
        from ..plotting import plot_baseline, plot_estimates, plot_states

        names = list(veh.parameter_names) + list(veh.time_constant_names)
        figs = {
            "states": plot_states(log, vehicle=settings.vehicle, mode=settings.mode, dof_names=veh.dof_names,
                                  actuator_names=veh.actuator_names, path=out_dir / "states.png",
                                  title=f"{EXAMPLES[args.example]}: states and tracking errors"),
            "estimates": plot_estimates(log, names=names, truth=summary["true_values"],
                                        path=out_dir / "estimates.png",
                                        title=f"{EXAMPLES[args.example]}: estimates / true values"),
            "baseline": plot_baseline(log, base_log, mode=settings.mode, vehicle=settings.vehicle,
                                      path=out_dir / "baseline.png"),
        }
        summary["figures"] = {k: str(v) for k, v in figs.items()}
    path = out_dir / "summary.json"
    path.write_text(json.dumps(summary, indent=2, default=float) + "\n")

    st = summary["settling_time_s"]
    say(f"[reproduce] final estimates {', '.join(f'{k}={v:.4f}' for k, v in summary['final_estimates'].items())}")
    say(f"[reproduce] every estimate within 5 %: {_fmt(st['5%'])}, 2 %: {_fmt(st['2%'])}, 1 %: {_fmt(st['1%'])}")
    b = summary["baseline"]
    say(f"[reproduce] RMS tracking error (2nd half) {summary['rms_tracking_error']:.3g}; baseline "
        f"{'stable' if b['stable'] else 'UNSTABLE'} with {b['rms_tracking_error']:.3g}")
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
