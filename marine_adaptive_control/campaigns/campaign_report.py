"""A campaign's results: the per-run table's columns, ``campaign.json`` and the figures.

Columns of ``runs.parquet`` (one row per run): ``run``, ``seed``, ``true.<name>``, ``initial.<name>``,
``final.<name>``, ``settled_5``, ``settled_2``, ``settled_1`` (seconds after which every estimate stays
within 5 / 2 / 1 % of its true value; null if never or unstable), ``rms_tracking_error`` (RMS of ṽ or η̃ of
the true plant state over the second half; null if unstable), ``stable`` and ``settings_hash``; then
``settled_10`` (the same for 10 %), ``bound_time_s`` (seconds after t = 60 s during which some estimate sat
on a projection bound, in total), ``saturated_fraction`` (fraction of samples with a clipped or rate-limited
command), ``rms_tracking_error_measured`` (the same RMS of the controller's own, measured tracking error;
null if unstable, or for an ``ideal`` campaign whose ``noise.*`` settings add white noise) and
``bound_longest_s`` (the longest single stay after t = 60 s with some estimate on a projection bound: issue
9's "no estimate on a bound for more than 1 s after t = 60 s" is ``bound_longest_s ≤ 1``).
"""

from __future__ import annotations

import math

import numpy as np

#: (column, label, tolerance) of the settling times.
SETTLED = (("settled_5", "5%", 0.05), ("settled_2", "2%", 0.02), ("settled_1", "1%", 0.01),
           ("settled_10", "10%", 0.10))
#: "within tolerance from t on" is reported for these t [s] (when the runs last that long).
WITHIN_FROM_S = (50.0, 100.0, 300.0)
WORST_RUNS = 10
#: Panels per row of the final/true figure (the 6-DOF example has 28 parameters).
PANELS_PER_ROW = 7


def _float_or_none(x):
    """JSON value of a time: None for never (∞); rounded to µs (settling times are multiples of h)."""
    return None if x is None or not math.isfinite(x) else round(float(x), 6)


def summarize(table: dict, definition: dict, duration_s: float) -> dict:
    """``campaign.json``'s content from the columns (``table``: name → list, rows in run order)."""
    n = len(table["run"])
    stable = np.array(table["stable"], bool)
    out = {"example": definition["example"], "runs": n, "stable_runs": int(stable.sum()),
           "duration_s": duration_s, "seed": definition["seed"], "sensors": definition["sensors"],
           "true_range": definition["true_range"], "initial_range": definition["initial_range"],
           "base_values": definition["base_values"]}
    within, settling = {}, {}
    for col, label, _ in SETTLED:
        st = np.array([np.inf if x is None else x for x in table[col]], float)   # never / unstable = ∞
        if label in ("10%", "5%", "2%"):
            within[label] = {f"{t0:g}": (float(np.mean(st <= t0)) if t0 <= duration_s else None)
                             for t0 in WITHIN_FROM_S}
        settling[label] = {"median_s": _float_or_none(float(np.median(st))),
                           "p95_s": _float_or_none(float(np.percentile(st, 95, method="higher"))),
                           "never_or_unstable": int(np.sum(~np.isfinite(st)))}
    out["fraction_every_estimate_within_from"] = within
    out["settling_time"] = settling
    out["runs_on_a_bound_over_1s_after_60s"] = int(np.sum(_longest_stay(table) > 1.0))
    out["max_saturated_fraction"] = float(np.max(table["saturated_fraction"]))
    out["criteria"] = criteria(table, duration_s)
    out["worst_runs"] = worst_runs(table, definition["parameters"])
    return out


def _times(table, col):
    return np.array([np.inf if x is None else x for x in table[col]], float)


def _longest_stay(table):
    """Per run, the longest single stay on a bound after 60 s: ``bound_longest_s``, or for a table written
    before that column existed, the total ``bound_time_s`` (an upper bound of it).
    """
    return np.array(table.get("bound_longest_s", table["bound_time_s"]), float)


def criteria(table: dict, duration_s: float) -> dict:
    """The campaign targets' "estimates that stay right" / "judged on the truth" figures of a campaign (JSON-ready).

    A run is "within X % from t₀ on" when its ``settled_X`` ≤ t₀: every estimate stays within the
    tolerance from t₀ to the run's end (never-settled and unstable runs count as not within).
    ``max_bound_time_after_60s_s`` is the largest ``bound_time_s`` (the *total* time after 60 s during which
    some estimate sat on a projection bound); ``max_bound_stay_after_60s_s`` the largest ``bound_longest_s``
    (the longest single stay), which ``runs_on_a_bound_over_1s_after_60s`` counts against 1 s.
    ``saturated_fraction`` counts samples with a clipped or rate-limited command.
    """
    n = len(table["run"])
    stable = np.array(table["stable"], bool)
    s5, s2, s10 = _times(table, "settled_5"), _times(table, "settled_2"), _times(table, "settled_10")
    bound = np.array(table["bound_time_s"], float)
    stay = _longest_stay(table)
    sat = np.array(table["saturated_fraction"], float)

    def frac(st, t0):
        return float(np.mean(st <= t0)) if t0 <= duration_s else None

    def med(col):
        vals = [x for x in table.get(col, []) if x is not None]
        return float(np.median(vals)) if vals else None

    return {
        "fraction_within_2pct_from_100s": frac(s2, 100.0),
        "fraction_within_5pct_from_150s": frac(s5, 150.0),
        "fraction_within_10pct_from_300s": frac(s10, 300.0),
        "median_settled_2_s": _float_or_none(float(np.median(s2))),
        "diverged_runs": int(n - stable.sum()),
        "max_bound_time_after_60s_s": float(np.max(bound)) if n else None,
        "max_bound_stay_after_60s_s": float(np.max(stay)) if n else None,
        "runs_on_a_bound_over_1s_after_60s": int(np.sum(stay > 1.0)),
        "saturated_fraction": {"max": float(np.max(sat)), "median": float(np.median(sat)),
                               "fraction_of_runs_below_1pct": float(np.mean(sat < 0.01))},
        "median_rms_tracking_error_true": med("rms_tracking_error"),
        "median_rms_tracking_error_measured": med("rms_tracking_error_measured"),
    }


def worst_runs(table, names, k=WORST_RUNS):
    """Indices of the k worst runs: unstable first, then by largest final relative error, then slowest."""
    score = []
    for i in range(len(table["run"])):
        err = max((abs(table[f"final.{n}"][i] / table[f"true.{n}"][i] - 1.0) for n in names
                   if table[f"true.{n}"][i] != 0.0), default=0.0)      # a zero true value has no relative error
        st = table["settled_2"][i]
        score.append((0 if not table["stable"][i] else 1, -err if math.isfinite(err) else -math.inf,
                      -(st if st is not None else math.inf), table["run"][i]))
    return [s[3] for s in sorted(score)[:k]]


def plot(table, definition, duration_s, out_dir) -> dict:
    """Write ``settling_cdf.png`` and ``final_over_true.png``; returns name → path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    n = len(table["run"])
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for col, label, _ in SETTLED[:3]:
        st = np.sort([x for x in table[col] if x is not None])
        if st.size:
            ax.step(np.concatenate(([0.0], st)), np.arange(st.size + 1) / n, where="post", label=f"within {label}")
    if "thrusters_settled_5" in table:       # bluerov2_heavy: the BlueROV2 targets' every-T̂-within-5 % criterion
        st = np.sort([x for x in table["thrusters_settled_5"] if x is not None])
        if st.size:
            ax.step(np.concatenate(([0.0], st)), np.arange(st.size + 1) / n, where="post", ls="--",
                    label="every thruster T̂ within 5%")
    ax.set_xlim(0.0, duration_s)
    ax.set_ylim(0.0, 1.0)
    ax.set_xlabel("settling time of every estimate [s]" if "thrusters_settled_5" not in table else
                  "settling time [s]: every estimate (zero true values not judged), every T̂ (dashed)")
    ax.set_ylabel("fraction of runs")
    ax.set_title(f"{definition['example']}: {n} runs (never-settled and unstable runs stay below 1)")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="lower right")
    else:
        ax.text(0.5, 0.5, "no run settled", transform=ax.transAxes, ha="center")
    fig.tight_layout()
    paths = {"settling_cdf": out_dir / "settling_cdf.png"}
    fig.savefig(paths["settling_cdf"], dpi=120)
    plt.close(fig)

    names = definition["parameters"]
    cols = min(len(names), PANELS_PER_ROW)
    nrows = -(-len(names) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.0 * cols, 3.6 * nrows), squeeze=False)
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    stable = np.array(table["stable"], bool)
    for ax, name in zip(axes.flat, names):
        true = np.array(table[f"true.{name}"], float)
        if not np.any(true != 0.0):          # a true value of 0 (BlueROV2 dl2, dl4, dl6): the final value itself
            ax.scatter(np.arange(n)[stable], np.array(table[f"final.{name}"], float)[stable], s=6)
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_xlabel("run")
            ax.set_ylabel(f"final {name} (true 0)")
            ax.grid(True, alpha=0.3)
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.array(table[f"final.{name}"], float) / true
        ax.scatter(true[stable], ratio[stable], s=6, label="stable")
        if (~stable).any():
            ax.scatter(true[~stable], ratio[~stable], s=12, marker="x", color="red", label="unstable")
        ax.axhline(1.0, color="k", lw=0.8)
        for tol in (0.05,):
            ax.axhspan(1 - tol, 1 + tol, color="green", alpha=0.1)
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        ax.set_xlabel(f"true {name}")
        ax.set_ylabel(f"final {name} / true")
        ax.grid(True, alpha=0.3)
    axes.flat[0].legend(loc="best")
    fig.suptitle(f"{definition['example']}: final estimate / true value at t = {duration_s:g} s (band: ±5 %)")
    fig.tight_layout()
    paths["final_over_true"] = out_dir / "final_over_true.png"
    fig.savefig(paths["final_over_true"], dpi=120)
    plt.close(fig)
    return paths
