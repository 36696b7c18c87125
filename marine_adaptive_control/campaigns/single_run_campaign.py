"""Campaigns through the single-run path: an example whose registry entry's ``campaign`` is ``single_run``
(6 DOF, eight thrusters: ``bluerov2_heavy``), its definition, run draws and one run's table row.

The batch core (:mod:`..core.batch`) steps scalar vehicles only, so such a campaign runs each run of a batch
through the single-run path (:mod:`..runs.assembly`: the vehicle's plant, the
:class:`~..core.controller.SampledController`, :func:`~..core.runner.simulate`) inside the Dask task, one after
another: correct by construction (``reproduce --from-campaign DIR --run K`` runs the same function on the same
settings, :func:`rerun`), but each run costs what a run alone costs (docs/notes/bluerov2-heavy.md, "Campaigns":
the measured throughput). Its rows carry the ``thrusters_and_pose`` figures of merit
(:func:`..runs.analysis.summarize_pose_log`), the summary kind of the examples that take this path.

What the ranges mean (:func:`make_definition`):

* true value of each parameter and of each actuator time constant = the settings' value × a log-uniform factor of
  ``--true-range``, each drawn on its own (eight thrusters, eight lags). ``T=LO:HI`` (or ``T=LOs:HIs`` in seconds)
  sets every time constant at once. A zero true value (dl2, dl4, dl6 of [vB22]) stays 0.
* initial estimates: by default (``--initial-range datasheet``) the settings' ``initial_estimates`` — for the
  BlueROV2 the Wu 2018 datasheet values, what ``reproduce --example bluerov2_heavy`` starts from — whatever the
  drawn plant; or, given factors ``LO:HI``, the true value × a log-uniform factor (as the scalar examples).

Per-run columns (:func:`run_one`) are the scalar campaign's (:mod:`.campaign_report`) with these meanings, plus
the figures of merit of :func:`..runs.analysis.summarize_pose_log`:

* ``settled_X``: every estimate whose true value is non-zero stays within X % of it from then on (a
  relative tolerance of a zero true value is empty, so dl2, dl4, dl6 are not judged; their ``final.`` is);
* ``rms_tracking_error``: the RMS over the second half of the true position error ‖p − p_d‖ [m]
  (= ``position_rms_m``), ``rms_tracking_error_measured`` the same of the controller's η̃ (equal: ideal
  sensors);
* ``thrusters_settled_5``: every actuator T̂ within 5 % from then on (the BlueROV2 target's "every T̂ within 5 %
  from 120 s on"); ``position_rms_m``, ``attitude_rms_deg``, ``position_max_m``, ``attitude_max_deg`` (second
  half), ``max_thrust_N``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ..core.errors import CoreError
from ..core.runner import rms, simulate
from ..runs.analysis import pose_errors, pose_targets, summarize_pose_log
from ..runs.assembly import make_controller, make_plant, make_schedule
from ..runs.example_registry import EXAMPLES
from ..runs.sensor_runs import BOUND_AFTER_S, _StepRecorder, longest_stay
from ..runs.settings import SettingsError, from_mapping, to_mapping
from ..runs.vehicle_settings import resolve
from .campaign_draws import SEED_MAX, STREAMS, draw_run, parse_ranges, settings_hash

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


def parameter_names(vehicle) -> list:
    """The parameters and then the time constants of ``vehicle`` (a resolved settings' :class:`~..vehicles.Vehicle`)."""
    return list(vehicle.parameter_names) + list(vehicle.time_constant_names)


def _expand_lags(items, lags):
    """``T=LO:HI`` → one ``NAME=LO:HI`` item per time constant of ``lags``; other items unchanged."""
    items = [items] if isinstance(items, str) else list(items or [])
    out = []
    for item in items:
        key, sep, rest = item.partition("=")
        if sep and key == ALL_LAGS:
            out.extend(f"{k}={rest}" for k in lags)
        else:
            out.append(item)
    return out


def make_definition(example, base, *, runs, true_range, initial_range, seed, sensors="ideal", stream="evaluation"):
    """The campaign's definition (JSON-ready; the keys of :func:`.campaign_space.make_definition`) of ``example``
    with the base settings ``base``.

    ``initial_range`` None or ``[DATASHEET]``: every run starts from ``base.initial_estimates`` (stored as
    ``initial_values``; ``initial_range`` is then the string ``DATASHEET``). Raises :class:`SettingsError`
    for bad input, including initial estimates the ranges allow outside the projection box.
    """
    allowed = EXAMPLES[example].campaign_sensors
    if sensors not in allowed:
        raise SettingsError(f"--sensors {sensors}: the {example} campaign runs {' or '.join(allowed)} sensors only "
                            "(its other profiles are not part of the campaign yet)")
    if not isinstance(runs, int) or runs < 1:
        raise SettingsError(f"--runs: need a positive integer, got {runs!r}")
    if not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise SettingsError(f"--seed: need an integer in [0, {SEED_MAX}], got {seed!r}")
    r = resolve(base)
    lag_names = r.vehicle.time_constant_names
    names = parameter_names(r.vehicle)
    defaults = {n: float(r.true_values[n]) for n in names}
    lags = {n: defaults[n] for n in lag_names}
    tr = parse_ranges(_expand_lags(true_range, lag_names), names, "--true-range", seconds=lags)
    step = 1.0 / (base.sample_rate_hz * base.substeps)      # the plant's RK4 step [s]
    for n in lag_names:     # a lag shorter than the RK4 step makes the plant's integration blow up
        if defaults[n] * tr[n][0] < step:
            raise SettingsError(f"--true-range {n}: true time constants down to {defaults[n] * tr[n][0]:g} s, "
                                f"shorter than the plant's RK4 step {step:g} s (raise --set substeps=…)")
    datasheet = initial_range is None or list(initial_range) in ([DATASHEET], DATASHEET)
    lower = list(r.per["adaptation.theta_min"]) + list(r.per["adaptation.T_min"])
    upper = list(r.per["adaptation.theta_max"]) + list(r.per["adaptation.T_max"])
    definition = {"example": example, "base_settings": to_mapping(base), "runs": runs, "seed": seed,
                  "sensors": sensors, "parameters": names, "base_values": defaults, "true_range": tr}
    if datasheet:
        init = {n: float(r.initial_estimates[n]) for n in names}
        bad = [n for j, n in enumerate(names) if not lower[j] <= init[n] <= upper[j]]
        if bad:
            raise SettingsError(f"initial_estimates.{bad[0]} = {init[bad[0]]:g} lies outside the projection box")
        definition.update(initial_range=DATASHEET, initial_values=init)
    else:
        ir = parse_ranges(_expand_lags(initial_range, lag_names), names, "--initial-range")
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
    """The :class:`~..runs.settings.RunSettings` of run ``k``: the base settings with its draws."""
    truth, init, seed = draw_run(definition, k)
    doc = json.loads(json.dumps(definition["base_settings"]))
    doc["true_values"], doc["initial_estimates"], doc["seed"] = truth, init, seed
    return from_mapping(doc)


def run_one(s) -> dict:
    """Run ``s`` through the single-run path; its row values (module docstring), plus ``log``."""
    r = resolve(s)
    plant = make_plant(r)
    x0 = plant.initial_state(eta0=s.initial_pose) if s.initial_pose else None
    ctrl = make_controller(r)
    recorder = _StepRecorder(ctrl)           # records θ̂, T̂ before each step and the saturation flags
    try:
        log = simulate(plant, ctrl, make_schedule(r), s.duration_s, x0=x0)
        failed = False
    except (CoreError, ArithmeticError, ValueError):
        if not recorder.estimates:           # refused before the loop: bad settings
            raise
        log, failed = None, True             # the law refused mid-run (non-finite): unstable
    names = parameter_names(r.vehicle)
    truth = np.array([r.true_values[n] for n in names])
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
    lags = np.arange(len(names)) >= len(r.vehicle.parameter_names)
    row["settled"] = [settled(judged, tol) for tol in TOLERANCES]
    row["thrusters_settled_5"] = settled(lags, 0.05)
    b = ctrl.bounds
    lower, upper = np.concatenate((b.theta_lower, b.T_lower)), np.concatenate((b.theta_upper, b.T_upper))
    on_bound = ((est <= lower) | (est >= upper)).any(axis=1) & (np.arange(len(est)) * h >= BOUND_AFTER_S)
    row["bound_time_s"] = int(on_bound.sum()) * h
    row["bound_longest_s"] = longest_stay(on_bound) * h
    if stable:
        summary = summarize_pose_log(r, log)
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


def summarize_extra(table: dict, duration_s: float, targets: dict) -> dict:
    """``campaign.json``'s section of a ``thrusters_and_pose`` campaign (key ``bluerov2``): thruster T̂ convergence
    and the tracking figures, against ``targets`` (the vehicle's ideal-sensor targets, :func:`campaign_targets`).
    """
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
        "fraction_tracking_targets_met": float(np.mean((pos <= targets["position_rms_m"])
                                                       & (att <= targets["attitude_rms_deg"]))),
        "targets": targets,
    }


def campaign_targets(definition) -> dict:
    """The targets a campaign's runs are judged against: its vehicle's, for its sensor profile."""
    return pose_targets(resolve(run_settings(definition, 0)).vehicle, definition.get("sensors", "ideal"))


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

    t, pos, att = pose_errors(log)
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for i, k in enumerate(resolve(s).vehicle.time_constant_names):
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


def rerun(definition, k, out_dir: Path, plots: bool) -> dict:
    """Run ``k`` of a campaign alone, through the same single-run path as the campaign; its summary, with
    ``campaign_row`` (the row ``runs.parquet`` holds for run K) and, when stable, the figures of merit and
    (``plots``) ``campaign_run.png`` in ``out_dir``. Raises what the run raises (bad settings, a refused law).
    """
    s = run_settings(definition, k)
    t0 = time.perf_counter()
    values = run_one(s)
    row = row_of(definition, k, values)
    r = resolve(s)
    summary = {"example": definition["example"], "from_campaign": None, "run": k,
               "campaign_row": row, "wall_time_s": time.perf_counter() - t0,
               "true_values": dict(r.true_values), "initial_estimates": dict(r.initial_estimates)}
    if values["stable"]:
        summary["adaptive"] = summarize_pose_log(r, values["log"])
        if plots:
            summary["figures"] = plot_run(s, values["log"], out_dir)
    return summary
