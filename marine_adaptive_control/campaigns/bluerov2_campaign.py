"""Campaigns of the 6-DOF ``bluerov2_heavy`` example: definition, run draws and one run's table row.

The batch core (:mod:`..core.batch`) steps scalar vehicles only, so a BlueROV2 campaign runs each run of a
batch through the example's **single-run path** (:func:`..runs.bluerov2_example.run`: the von Benzon plant, the
position-mode :class:`~..core.controller.SampledController`, :func:`~..core.runner.simulate`) inside the
Dask task, one after another: correct by construction (``reproduce --from-campaign DIR --run K`` runs the
same function on the same settings), but each run costs what a run alone costs (docs/notes/bluerov2-heavy.md,
"Campaigns": the measured throughput).

What the ranges mean for this vehicle (:func:`make_definition`):

* true value of each of the 20 θ parameters (m1…m6, dl1…dl6, dq1…dq6, w_minus_b, bg_w) and of each of the
  eight thruster time constants ``T_thruster1…8`` = the example's value ([vB22] Table A1 and T = 0.05 s of
  PX4-17032, or the config's ``true_values``) × a log-uniform factor of ``--true-range``, each drawn on
  its own (eight thrusters, eight lags). ``T=LO:HI`` (or ``T=LOs:HIs`` in seconds) sets all eight lags at
  once. A zero true value (dl2, dl4, dl6 of [vB22]) stays 0.
* initial estimates: by default (``--initial-range datasheet``) the config's ``initial_estimates`` — the
  Wu 2018 BlueROV2 values, what ``reproduce --example bluerov2_heavy`` starts from — whatever the drawn
  plant; or, given factors ``LO:HI``, the true value × a log-uniform factor (as the scalar examples).

Per-run columns (:func:`run_one`) are the scalar campaign's (:mod:`.campaign_report`) with these
meanings, plus the 6-DOF figures of merit of :func:`..runs.bluerov2_example.summarize_log`:

* ``settled_X``: every estimate whose true value is non-zero stays within X % of it from then on (a
  relative tolerance of a zero true value is empty, so dl2, dl4, dl6 are not judged; their ``final.`` is);
* ``rms_tracking_error``: the RMS over the second half of the true position error ‖p − p_d‖ [m]
  (= ``position_rms_m``), ``rms_tracking_error_measured`` the same of the controller's η̃ (equal: ideal
  sensors);
* ``thrusters_settled_5``: every thruster T̂ within 5 % from then on (the BlueROV2 targets' "every T̂ within 5 % from
  120 s on"); ``position_rms_m``, ``attitude_rms_deg``, ``position_max_m``, ``attitude_max_deg`` (second
  half), ``max_thrust_N``.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from marine_vehicle_data import bluerov2_heavy as data

from ..core.errors import CoreError
from ..core.runner import rms, simulate
from ..runs import bluerov2_example as ex
from ..runs.overrides import apply_sets
from ..runs.sensor_runs import BOUND_AFTER_S, _StepRecorder, longest_stay
from ..runs.settings import SettingsError, read_parameter_file, to_mapping
from .campaign_draws import SEED_MAX, STREAMS, draw_run, parse_ranges, read_definition, settings_hash

EXAMPLE = ex.EXAMPLE
#: ``--initial-range`` value (the default for this example): start every run from the config's
#: ``initial_estimates`` (the Wu 2018 datasheet values) instead of truth × a factor.
DATASHEET = "datasheet"
#: Shorthand of ``--true-range`` / ``--initial-range`` items for all eight thruster time constants.
ALL_LAGS = "T"
#: Per-run tolerances of ``settled_5/2/1/10`` (the campaign table's order).
TOLERANCES = (0.05, 0.02, 0.01, 0.10)
#: Extra columns of a BlueROV2 campaign (after the scalar campaign's), see the module docstring.
EXTRA_COLUMNS = ("thrusters_settled_5", "position_rms_m", "attitude_rms_deg", "position_max_m",
                 "attitude_max_deg", "max_thrust_N")
#: "every T̂ within 5 % from t on" is reported for these t [s] (BlueROV2 target: 120 s with ideal sensors).
THRUSTER_WITHIN_FROM_S = (60.0, 120.0, 300.0)


def parameter_names() -> list:
    return list(data.DATA.parameter_names) + list(data.DATA.time_constant_names)


def load_base(path, sets=(), duration_s=None):
    """The example's settings from ``path`` with ``--set DOTTED=VALUE`` items and ``--duration`` applied."""
    doc = read_parameter_file(path)
    apply_sets(doc, sets)
    if duration_s is not None:
        doc["duration_s"] = duration_s
    try:
        return ex.from_mapping(doc)
    except SettingsError as exc:
        raise SettingsError(f"{path}: {exc}") from None


def _expand_lags(items):
    """``T=LO:HI`` → one ``T_thrusterK=LO:HI`` item per thruster; other items unchanged."""
    items = [items] if isinstance(items, str) else list(items or [])
    out = []
    for item in items:
        key, sep, rest = item.partition("=")
        if sep and key == ALL_LAGS:
            out.extend(f"{k}={rest}" for k in data.DATA.time_constant_names)
        else:
            out.append(item)
    return out


def make_definition(base, *, runs, true_range, initial_range, seed, sensors="ideal", stream="evaluation"):
    """The campaign's definition (JSON-ready; the keys of :func:`.campaign_space.make_definition`).

    ``initial_range`` None or ``[DATASHEET]``: every run starts from ``base.initial_estimates`` (stored as
    ``initial_values``; ``initial_range`` is then the string ``DATASHEET``). Raises :class:`SettingsError`
    for bad input, including initial estimates the ranges allow outside the projection box.
    """
    if sensors != "ideal":
        raise SettingsError(f"--sensors {sensors}: the {EXAMPLE} campaign runs ideal sensors only (its typical "
                            "profile is not part of the campaign yet)")
    if not isinstance(runs, int) or runs < 1:
        raise SettingsError(f"--runs: need a positive integer, got {runs!r}")
    if not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise SettingsError(f"--seed: need an integer in [0, {SEED_MAX}], got {seed!r}")
    names = parameter_names()
    defaults = {n: float(base.true_values[n]) for n in names}
    lags = {n: defaults[n] for n in data.DATA.time_constant_names}
    tr = parse_ranges(_expand_lags(true_range), names, "--true-range", seconds=lags)
    step = 1.0 / (base.sample_rate_hz * base.substeps)      # the plant's RK4 step [s]
    for n in data.DATA.time_constant_names:   # a lag shorter than the RK4 step makes the plant's integration blow up
        if defaults[n] * tr[n][0] < step:
            raise SettingsError(f"--true-range {n}: true time constants down to {defaults[n] * tr[n][0]:g} s, "
                                f"shorter than the plant's RK4 step {step:g} s (raise --set substeps=…)")
    datasheet = initial_range is None or list(initial_range) in ([DATASHEET], DATASHEET)
    a = base.adaptation
    lower = list(ex._per(a.theta_min, "parameter", "adaptation.theta_min")) + list(
        ex._per(a.T_min, "actuator", "adaptation.T_min"))
    upper = list(ex._per(a.theta_max, "parameter", "adaptation.theta_max")) + list(
        ex._per(a.T_max, "actuator", "adaptation.T_max"))
    definition = {"example": EXAMPLE, "base_settings": to_mapping(base), "runs": runs, "seed": seed,
                  "sensors": sensors, "parameters": names, "base_values": defaults, "true_range": tr}
    if datasheet:
        init = {n: float(base.initial_estimates[n]) for n in names}
        bad = [n for j, n in enumerate(names) if not lower[j] <= init[n] <= upper[j]]
        if bad:
            raise SettingsError(f"initial_estimates.{bad[0]} = {init[bad[0]]:g} lies outside the projection box")
        definition.update(initial_range=DATASHEET, initial_values=init)
    else:
        ir = parse_ranges(_expand_lags(initial_range), names, "--initial-range")
        for j, n in enumerate(names):    # every start the ranges allow must lie in the projection box
            lo, hi = sorted((defaults[n] * tr[n][0] * ir[n][0], defaults[n] * tr[n][1] * ir[n][1]))
            if lo < lower[j] or hi > upper[j]:
                raise SettingsError(
                    f"initial estimates of {n} range over [{lo:g}, {hi:g}] (base {defaults[n]:g} x --true-range "
                    f"x --initial-range), outside the projection box [{lower[j]:g}, {upper[j]:g}] "
                    f"(adaptation.theta_min/theta_max/T_min/T_max); narrow the ranges or widen the box with --set")
        definition["initial_range"] = ir
    if stream != "evaluation":
        if stream not in STREAMS:
            raise SettingsError(f"unknown run stream {stream!r}; one of {sorted(STREAMS)}")
        definition["stream"] = stream
    return definition


def run_settings(definition, k):
    """The :class:`~..runs.bluerov2_example.ExampleSettings` of run ``k``: the base settings with its draws."""
    truth, init, _seed = draw_run(definition, k)
    doc = json.loads(json.dumps(definition["base_settings"]))
    doc["true_values"], doc["initial_estimates"] = truth, init
    return ex.from_mapping(doc)


def run_one(s) -> dict:
    """Run ``s`` through the example's single-run path; its row values (module docstring), plus ``log``."""
    plant = ex.make_plant(s)
    x0 = plant.initial_state(eta0=s.initial_pose)
    ctrl = ex.make_controller(s)
    recorder = _StepRecorder(ctrl)           # records θ̂, T̂ before each step and the saturation flags
    try:
        log = simulate(plant, ctrl, ex.make_schedule(s), s.duration_s, x0=x0)
        failed = False
    except (CoreError, ArithmeticError, ValueError):
        if not recorder.estimates:           # refused before the loop: bad settings
            raise
        log, failed = None, True             # the law refused mid-run (non-finite): unstable
    names = parameter_names()
    truth = np.array([s.true_values[n] for n in names])
    h = s.sample_time
    steps = round(s.duration_s / h)
    est = np.array(recorder.estimates).reshape(-1, len(names))
    samples = len(recorder.saturated)
    stable = (not failed) and len(log) == steps + 1 and bool(np.all(np.isfinite(np.asarray(log["eta"]))))
    nan = math.nan
    row = {"final": est[-1], "stable": stable, "samples": samples,
           "saturated_fraction": (sum(recorder.saturated) / samples) if samples else nan}
    dev = np.abs(est - truth)

    def settled(cols, tol):          # first time after which every estimate of ``cols`` stays within tol
        bad = np.flatnonzero((dev[:, cols] > tol * np.abs(truth[cols])).any(axis=1))
        last = bad[-1] if bad.size else -1
        return nan if (not stable or last == steps) else (last + 1) * h

    judged = truth != 0.0                                    # a zero true value has no relative tolerance
    lags = np.arange(len(names)) >= len(data.DATA.parameter_names)
    row["settled"] = [settled(judged, tol) for tol in TOLERANCES]
    row["thrusters_settled_5"] = settled(lags, 0.05)
    b = ctrl.bounds
    lower, upper = np.concatenate((b.theta_lower, b.T_lower)), np.concatenate((b.theta_upper, b.T_upper))
    on_bound = ((est <= lower) | (est >= upper)).any(axis=1) & (np.arange(len(est)) * h >= BOUND_AFTER_S)
    row["bound_time_s"] = int(on_bound.sum()) * h
    row["bound_longest_s"] = longest_stay(on_bound) * h
    if stable:
        summary = ex.summarize_log(s, log)
        t = np.asarray(log["t"])
        half = t >= 0.5 * t[-1]
        measured = np.linalg.norm(np.asarray(log["eta_tilde"])[half, :3], axis=1)
        row.update({k: summary[k] for k in EXTRA_COLUMNS[1:]},
                   rms_tracking_error=summary["position_rms_m"], rms_tracking_error_measured=rms(measured))
    else:
        row.update({k: nan for k in EXTRA_COLUMNS[1:]}, rms_tracking_error=nan, rms_tracking_error_measured=nan)
    row["log"] = log
    return row


def batch_columns(definition, runs) -> dict:
    """The table columns of these runs (the keys and order of ``campaign.run_campaign_batch``'s)."""
    rows = []
    for k in runs:
        values = run_one(run_settings(definition, k))
        values.pop("log")                       # the row needs none of it; free it before the next run
        rows.append(values)
    return _columns(definition, runs, rows)


def _columns(definition, runs, rows) -> dict:
    settings = [run_settings(definition, k) for k in runs]
    names = definition["parameters"]

    def opt(x):
        return None if x is None or not math.isfinite(x) else float(x)

    cols = {"run": list(runs), "seed": [draw_run(definition, k)[2] for k in runs]}   # drawn; unused (ideal)
    for n in names:
        cols[f"true.{n}"] = [float(s.true_values[n]) for s in settings]
    for n in names:
        cols[f"initial.{n}"] = [float(s.initial_estimates[n]) for s in settings]
    for j, n in enumerate(names):
        cols[f"final.{n}"] = [float(r["final"][j]) for r in rows]
    for j, col in enumerate(("settled_5", "settled_2", "settled_1")):
        cols[col] = [opt(r["settled"][j]) for r in rows]
    cols["rms_tracking_error"] = [opt(r["rms_tracking_error"]) for r in rows]
    cols["stable"] = [bool(r["stable"]) for r in rows]
    cols["settings_hash"] = [settings_hash(s) for s in settings]
    cols["settled_10"] = [opt(r["settled"][3]) for r in rows]
    for key in ("bound_time_s", "saturated_fraction"):
        cols[key] = [float(r[key]) for r in rows]
    cols["rms_tracking_error_measured"] = [opt(r["rms_tracking_error_measured"]) for r in rows]
    cols["bound_longest_s"] = [float(r["bound_longest_s"]) for r in rows]
    for key in EXTRA_COLUMNS:
        cols[key] = [opt(r[key]) for r in rows]
    return cols


def summarize_extra(table: dict, duration_s: float) -> dict:
    """``campaign.json``'s ``bluerov2`` section: thruster T̂ convergence and the tracking figures."""
    st = np.array([np.inf if x is None else x for x in table["thrusters_settled_5"]], float)

    def stats(col, scale=1.0):
        vals = np.array([x for x in table[col] if x is not None], float) * scale
        if not vals.size:
            return None
        return {"median": float(np.median(vals)), "p95": float(np.percentile(vals, 95, method="higher")),
                "max": float(vals.max())}

    pos, att = (np.array([np.inf if x is None else x for x in table[c]], float)
                for c in ("position_rms_m", "attitude_rms_deg"))
    return {
        "fraction_every_thruster_T_within_5pct_from": {
            f"{t0:g}": (float(np.mean(st <= t0)) if t0 <= duration_s else None) for t0 in THRUSTER_WITHIN_FROM_S},
        "thrusters_settled_5_s": {"median": _time(float(np.median(st))),
                                  "p95": _time(float(np.percentile(st, 95, method="higher"))),
                                  "never_or_unstable": int(np.sum(~np.isfinite(st)))},
        "position_rms_m": stats("position_rms_m"), "attitude_rms_deg": stats("attitude_rms_deg"),
        "position_max_m": stats("position_max_m"), "attitude_max_deg": stats("attitude_max_deg"),
        "max_thrust_N": stats("max_thrust_N"),
        "fraction_tracking_targets_met": float(np.mean((pos <= ex.TARGETS["position_rms_m"])
                                                       & (att <= ex.TARGETS["attitude_rms_deg"]))),
        "targets": ex.TARGETS,
    }


def _time(x):
    return None if not math.isfinite(x) else round(x, 6)


def row_of(definition, k, values) -> dict:
    """Run ``k``'s table row (column → value, as in ``runs.parquet``) from :func:`run_one`'s ``values``."""
    cols = _columns(definition, [k], [values])
    return {name: col[0] for name, col in cols.items()}


def plot_run(s, log, out_dir) -> dict:
    """``estimates.png`` (T̂ / T per thruster) and ``errors.png`` (position and attitude error) of one run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, pos, att = ex.errors(log)
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for i, k in enumerate(data.DATA.time_constant_names):
        axes[0].plot(t, np.asarray(log["T_hat"])[:, i] / s.true_values[k], label=f"{k}̂ / {k}")
    axes[0].axhspan(0.95, 1.05, color="g", alpha=0.12, label="±5 %")
    axes[0].set(ylabel="T̂ / T", ylim=(0.0, 2.5))
    axes[0].legend(fontsize=7, ncol=3)
    axes[1].plot(t, pos)
    axes[1].set(ylabel="position error [m]", yscale="log")
    axes[2].plot(t, att)
    axes[2].set(ylabel="attitude error [deg]", yscale="log", xlabel="time [s]")
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path = out_dir / "campaign_run.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return {"campaign_run": str(path)}


def reproduce_from_campaign(args, parser) -> int:
    """``reproduce --from-campaign DIR --run K`` of a ``bluerov2_heavy`` campaign: run K alone, through the same
    single-run path as the campaign; writes ``<out>/bluerov2_heavy/summary.json`` with ``campaign_row`` (the
    row ``runs.parquet`` holds for run K) and the example's figures of merit, and ``campaign_run.png``.
    """
    try:
        definition = read_definition(args.from_campaign)
        if args.sensors not in (None, definition.get("sensors", "ideal")):
            raise SettingsError(f"--from-campaign: this campaign ran with --sensors {definition['sensors']}; "
                                f"drop --sensors {args.sensors}")
        s = run_settings(definition, args.run)
    except SettingsError as exc:
        parser.error(str(exc))
    out_dir = Path(args.out) / EXAMPLE
    out_dir.mkdir(parents=True, exist_ok=True)
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    say(f"[reproduce] {EXAMPLE}: run {args.run} of the campaign in {args.from_campaign} alone ({s.duration_s:g} s "
        f"at {s.sample_rate_hz:g} Hz)")
    t0 = time.perf_counter()
    try:
        values = run_one(s)
    except (SettingsError, CoreError, ValueError, ArithmeticError) as exc:
        print(f"reproduce: error: {exc}", file=sys.stderr)
        return 2
    row = row_of(definition, args.run, values)
    summary = {"example": EXAMPLE, "from_campaign": str(args.from_campaign), "run": args.run,
               "campaign_row": row, "wall_time_s": time.perf_counter() - t0,
               "true_values": dict(s.true_values), "initial_estimates": dict(s.initial_estimates)}
    if values["stable"]:
        summary["adaptive"] = ex.summarize_log(s, values["log"])
        if not args.no_plots:
            summary["figures"] = plot_run(s, values["log"], out_dir)
    out = out_dir / "summary.json"
    out.write_text(json.dumps(summary, indent=2, default=float) + "\n")
    when = row["thrusters_settled_5"]
    say(f"[reproduce] {'stable' if row['stable'] else 'UNSTABLE'}; every thruster T̂ within 5 % from "
        f"{'never' if when is None else f'{when:g} s'}; 2nd-half RMS position "
        + ("n/a" if row["position_rms_m"] is None else f"{100 * row['position_rms_m']:.2f} cm"))
    print(out)
    return 0
