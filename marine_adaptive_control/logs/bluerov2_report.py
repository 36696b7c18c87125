"""The ``bluerov2_heavy`` run of the main job, reported from its MCAP log (no rclpy); and its offline
``reproduce`` (:func:`reproduce`), which writes the PID run as an MCAP log for ``identify``.

The 6-DOF example's figures of merit are not the 1-DOF examples' (:func:`.log_report.write_report`):
what a BlueROV2 run is judged on is every thruster's T̂ against its T over time, the position and
attitude tracking errors of the second half (against the reference model's η_d, which the
controller publishes on ``controller_state``), and the issue's targets. They are computed here
with the offline example's own functions (:func:`..runs.bluerov2_example.summarize_log`,
:func:`..runs.bluerov2_example.plot`) on the arrays :func:`.log_report.load_log` reads from the log:

* ``adaptive``: position / attitude RMS and max of the second half, each T̂'s 5 % settling time and
  ``T_hat_within_5pct_from_s`` (every T̂ within 5 % from then on), final θ̂ and T̂;
* ``T_hat_error_pct``: per thruster, the final error and the largest |T̂/T − 1| from each of
  :data:`ERROR_FROM_S` on (the T̂ error over time, in numbers; ``estimates.png`` draws it);
* ``targets`` / ``targets_met``: the BlueROV2 targets' ideal-sensor targets; the T̂ one ("within 5 % from
  120 s on") is judged (not None) on a run that goes on at least :data:`MIN_JUDGED_WINDOW_S` past
  120 s (the main job's 150 s run: a 30 s window; the offline example asks for 240 s).

The nodes run the offline example's parameter file (``config/offline/bluerov2_heavy.yaml``) except
for the keys only the offline example reads (its registry entry's ``offline_only_keys``): over ROS the vehicle
starts at rest at the origin (η = 0) rather than at ``initial_pose``, so the first hold of the
waypoints (1 m deep) is a 1 m dive.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from ..runs import bluerov2_example as ex
from ..runs.example_registry import EXAMPLES
from ..runs.overrides import parse_pairs
from ..runs.settings import RunSettings, SettingsError, config_dir, from_mapping, read_parameter_file
from .log_report import STATE_TOPIC, LogReportError, _clean, load_log, log_section
from .offline_log import write_run_log

EXAMPLE = ex.EXAMPLE
#: Keys of the offline example's parameter file that the ROS nodes do not take (they warn about them).
OFFLINE_ONLY_KEYS = EXAMPLES[EXAMPLE].offline_only_keys
#: Times [s] from which the largest T̂ error is reported (``T_hat_error_pct.max_from``).
ERROR_FROM_S = (0.0, 30.0, 60.0, 120.0, 180.0)
#: Shortest stretch past the T̂ target's 120 s over which that target is judged [s].
MIN_JUDGED_WINDOW_S = 30.0


def ros_settings(path, duration_s=None) -> RunSettings:
    """The :class:`RunSettings` the nodes run from the example's parameter file (``duration_s`` replaced)."""
    doc = read_parameter_file(path)
    if not isinstance(doc, dict):
        raise SettingsError(f"{path}: expected a mapping of parameters")
    doc = {k: v for k, v in doc.items() if k not in OFFLINE_ONLY_KEYS}
    if duration_s is not None:
        doc["duration_s"] = float(duration_s)
    try:
        return from_mapping(doc)
    except SettingsError as exc:
        raise SettingsError(f"{path}: {exc}") from None


def t_hat_errors(t, T_hat, true_values) -> dict:
    """Per thruster: the final |T̂/T − 1| and the largest from each of :data:`ERROR_FROM_S` on [%].

    ``t`` (N,) [s], ``T_hat`` (N, 8) [s]; a time beyond the run is left out.
    """
    t, T_hat = np.asarray(t), np.asarray(T_hat)
    names = ex.data.DATA.time_constant_names
    err = 100.0 * np.abs(T_hat / np.array([true_values[k] for k in names]) - 1.0)
    out = {"final": dict(zip(names, (float(x) for x in err[-1])))}
    out["max_from"] = {f"{t0:g}": dict(zip(names, (float(x) for x in err[t >= t0].max(axis=0))))
                       for t0 in ERROR_FROM_S if t0 <= t[-1]}
    return out


def summarize(arrays, settings: ex.ExampleSettings) -> dict:
    """The figures of merit of one run's arrays (the keys of :func:`.log_report.load_log`)."""
    a = ex.summarize_log(settings, arrays)
    long_enough = settings.duration_s >= ex.TARGETS["T_hat_within_5pct_from_s"] + MIN_JUDGED_WINDOW_S
    when = a["T_hat_within_5pct_from_s"]
    met = {"T_hat_within_5pct_from_s": (when is not None and when <= ex.TARGETS["T_hat_within_5pct_from_s"])
           if long_enough else None,
           "position_rms_m": a["position_rms_m"] <= ex.TARGETS["position_rms_m"],
           "attitude_rms_deg": a["attitude_rms_deg"] <= ex.TARGETS["attitude_rms_deg"]}
    return {"adaptive": a, "T_hat_error_pct": t_hat_errors(arrays["t"], arrays["T_hat"], settings.true_values),
            "targets": ex.TARGETS, "targets_met": met}


def write_report(path, out_dir, *, config, namespace, duration_s=None, plots=True) -> dict:
    """Read the MCAP log ``path`` of a ``bluerov2_heavy`` run of the nodes; write ``summary.json`` and
    (``plots``) ``estimates.png`` (T̂ / T per thruster) and ``errors.png`` in ``out_dir``; return the summary.

    ``config``: the parameter file the nodes ran; ``duration_s``: the duration they were given, if replaced.
    Raises :class:`.log_report.LogReportError` on a log with nothing to report on.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run_settings = ros_settings(config, duration_s)
    offline = ex.load(config)
    offline = offline.replace(duration_s=run_settings.duration_s, initial_pose=(0.0,) * 6)
    data = load_log(path, settings=run_settings, namespace=namespace)
    if data.recomputation.get("source") != f"recorded {STATE_TOPIC}":
        # the log report's recomputation replays the scalar set-point topics only, not reference/pose
        lost = {t: n for t, n in data.read.messages_per_topic.items() if n < len(data.arrays["t"])}
        raise LogReportError(f"{path}: {STATE_TOPIC} is not recorded for every control sample (messages per "
                             f"topic short of {len(data.arrays['t'])}: {lost}); the 6-DOF errors need the η_d "
                             "the controller used")
    summary = {"example": EXAMPLE, "vehicle": run_settings.vehicle, "mode": run_settings.mode,
               "source": "mcap log", "true_values": dict(offline.true_values),
               "initial_estimates": dict(offline.initial_estimates),
               **summarize(data.arrays, offline),
               "samples": int(len(data.arrays["t"])),
               "duration_recorded_s": float(data.arrays["t"][-1] - data.arrays["t"][0]),
               "controller_recomputation": data.recomputation, "run_metadata": data.metadata,
               "log": log_section(data.read, data.notes, data.messages_undecodable),
               "not_taken_over_ros": {k: "offline example only (the nodes start at rest at η = 0)"
                                      if k == "initial_pose" else "offline example only (the PID baseline)"
                                      for k in OFFLINE_ONLY_KEYS}}
    if plots:
        summary["figures"] = ex.plot(data.arrays, None, offline, out, label="adaptive (Theorem 2) over ROS",
                                     title_suffix=f" (from {Path(path).name})")
    (out / "summary.json").write_text(json.dumps(_clean(summary), indent=2) + "\n")
    return summary


# -- the offline run (``reproduce --example bluerov2_heavy``) -----------------------------------------

def write_pid_log(s: ex.ExampleSettings, pid_log, path: Path):
    """The PID run as an MCAP log with the simulator's topics (:mod:`..logs.offline_log`), for ``identify``; its
    path.
    """
    meta = {"example": ex.EXAMPLE, "law": "pid", "true_values": dict(s.true_values),
            "initial_estimates": dict(s.initial_estimates), "sample_rate_hz": str(s.sample_rate_hz)}
    return str(write_run_log(path, pid_log, vehicle=ex.data.DATA.name, actuator_names=ex.data.DATA.actuator_names,
                             metadata=meta, overwrite=True))


def reproduce(args, parser, budget=None) -> int:
    """``reproduce --example bluerov2_heavy`` (called by :mod:`..cli.reproduce` with its parsed ``args``).

    Supports ``--config``, ``--true``, ``--initial``, ``--duration``, ``--rate``, ``--out``,
    ``--no-plots``, ``--quiet``, ``--sensors`` (the BlueROV2 profiles, docs/guides/sensors.md) and, with
    ``--sensors typical`` or ``harsh``, ``--seed``; ``--set`` and ``--no-hold-compensation`` are refused.
    Writes ``<out>/bluerov2_heavy/summary.json``, two figures and
    ``pid_run.mcap`` (the PID run with the simulator's topics, for ``identify``).
    """
    sensors = getattr(args, "sensors", None) or "ideal"
    refused = [f for f, v in (("--set", args.set), ("--seed", args.seed if sensors == "ideal" else None),
                              ("--no-hold-compensation", args.no_hold_compensation)) if v]
    if refused:
        parser.error(f"the {ex.EXAMPLE} example does not take {', '.join(refused)}"
                     + (" (--seed: with --sensors typical or harsh only)" if "--seed" in refused else ""))
    path = Path(args.config) if args.config else config_dir() / "offline" / f"{ex.EXAMPLE}.yaml"
    try:
        s = ex.load(path)
        changes = {}
        for flag, key, items in (("--true", "true_values", args.true),
                                 ("--initial", "initial_estimates", args.initial)):
            extra = parse_pairs(items, flag)
            if extra:
                unknown = sorted(set(extra) - set(ex.data.DATA.true_values))
                if unknown:
                    raise SettingsError(f"{flag} {unknown[0]}: unknown; expected names "
                                        f"{sorted(ex.data.DATA.true_values)}")
                changes[key] = dict(getattr(s, key), **extra)
        if args.duration is not None:
            changes["duration_s"] = float(args.duration)
        if args.rate is not None:
            changes["sample_rate_hz"] = float(args.rate)
        if changes.get("duration_s", 1.0) <= 0 or changes.get("sample_rate_hz", 1.0) <= 0:
            raise SettingsError("--duration and --rate must be > 0")
        s = s.replace(**changes)
    except (SettingsError, ValueError) as exc:
        parser.error(str(exc))
    out_dir = Path(args.out) / ex.EXAMPLE
    out_dir.mkdir(parents=True, exist_ok=True)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    say(f"[reproduce] {ex.EXAMPLE}: BlueROV2 Heavy (von Benzon 2022 plant, Wu 2018 start), 6 DOF, Theorem 2 "
        f"— config {path}; {s.duration_s:g} s at {s.sample_rate_hz:g} Hz, {sensors} sensors, adaptive, known-parameter "
        "and PID runs")
    refused = budget(s, sensors, out_dir, say) if budget is not None else None   # estimate and refuse first
    if refused is not None:
        return refused
    t0 = time.perf_counter()
    try:
        summary, log, known_log, pid_log = ex.summarize(s, sensors=sensors, seed=args.seed or 0)
    except (SettingsError, ValueError, ArithmeticError) as exc:
        print(f"reproduce: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError as exc:          # a --force run beyond the machine
        print(f"reproduce: error: out of memory during the run ({exc}); nothing written", file=sys.stderr)
        return 2
    summary["config_file"] = str(path)
    summary["wall_time_s"] = time.perf_counter() - t0
    if not args.no_plots:
        summary["figures"] = ex.plot(log, known_log, s, out_dir, pid_log)
    summary["pid_log"] = write_pid_log(s, pid_log, out_dir / "pid_run.mcap")
    out = out_dir / "summary.json"
    out.write_text(json.dumps(summary, indent=2, default=float) + "\n")
    a, r = summary["adaptive"], summary["ratio_adaptive_over_known"]
    when = a["T_hat_within_5pct_from_s"]
    r = {k: "n/a" if v is None else f"{v:.3g}" for k, v in r.items()}   # None: the known law's error is 0
    rp = summary["ratio_pid_over_adaptive"]
    rp = {k: "n/a" if v is None else f"{v:.3g}" for k, v in rp.items()}
    say(f"[reproduce] every T̂ within 5 % from {'never' if when is None else f'{when:.1f} s'}; "
        f"2nd-half RMS position {a['position_rms_m'] * 100:.2f} cm, attitude {a['attitude_rms_deg']:.2f}°; "
        f"× known law: {r['position_rms_m']}, {r['attitude_rms_deg']}; PID ÷ adaptive: "
        f"{rp['position_rms_m']}, {rp['attitude_rms_deg']}")
    print(out)
    return 0
