"""The gain search's objective, constraints and records (``tune``; the search itself is Optuna's, in ``tune``).

A trial's gains are judged on one tuning campaign per sensor profile (:func:`resolve_profiles`: the campaign
space's *tuning* stream, :data:`.campaign_draws.STREAMS`), run on Dask as the campaigns are
(:func:`evaluate`, :func:`.campaign_cluster.run_campaign_batch`). Per profile the objective is a statistic of
the settling times plus a tie-break (:func:`score`); the trial's is the worst profile's or their sum
(:func:`combine`); the constraints count violating runs, failed shipping checks (:mod:`.shipping_checks`) and
gain sets outside the sampled loop's stability bound (:func:`bound_violations`, :func:`refused_violation`).
:func:`best_record` picks the shippable best; :func:`write_results` writes the tuned config and ``study.json``.
What each value means and why: the ``tune`` command's help (docs/reference/cli.md) and docs/notes/tuning.md.

The functions that take ``args`` read ``tune``'s command-line options from it (an :class:`argparse.Namespace`).
"""

from __future__ import annotations

import copy
import json
import math
import os
import re

import numpy as np
import yaml

from .. import __version__
from ..core.runner import log_shapes
from ..runs.live_gains import controller_gains, violations
from ..runs.run_budget import BASE_MEMORY_BYTES
from ..runs.settings import SettingsError, load_yaml, to_mapping
from ..vehicles import make_vehicle
from .campaign_cluster import NO_WORKER_TIMEOUT_S, completed, estimate, resolve, run_campaign_batch
from .campaign_draws import parse_range
from .campaign_space import run_settings
from .shipping_checks import CHECKS, check_runs

UNSTABLE_PENALTY = 10.0
#: CPU seconds per sample of a shipping check's single run (the single-run path, set-up and summary included),
#: without and with a sensor profile: measured 0.2 and 1.0 ms (rov_speed and ship_heading, at load 10 on 2
#: cores); twice that leaves room for load.
CHECK_SAMPLE_S = {"ideal": 4e-4, "typical": 2e-3}
#: Copies of a check run's log held at once (the adaptive and the baseline log of a summary, and the summary's
#: arrays), as ``reproduce``'s estimate counts them.
CHECK_LOG_COPIES = 4.0


NEVER_FACTOR = 2.0


TIE_BREAK = 0.01


#: At most this many gain sets are proposed per counted trial (the rest refused by the stability bound).
MAX_ASKS_PER_TRIAL = 20


#: Settling tolerances [%] the runs' table has (``settled_<tol>`` columns of the campaign).
TOLERANCES_PCT = (1, 2, 5, 10)


#: Default tolerance [%] per profile: the campaign targets' ideal criterion (2 %) and its typical/harsh one (5 %).
DEFAULT_TOLERANCE_PCT = {"ideal": 2}


OTHER_TOLERANCE_PCT = 5


#: Constraints a run trial sets (Optuna's names; each the number of runs breaking it), in this order.
RUN_CONSTRAINTS = ("unstable_runs", "bound_stay_runs", "saturated_runs")


#: Statistics of a profile's settling times the objective can use (``--statistic``).
STATISTICS = ("p95", "median", "mean")


#: How a trial's objective combines its profiles' scores (``--combine``).
COMBINE = ("worst", "sum")


#: ``--ideal-within-by``: the fraction of the ideal tuning runs that may settle later (campaign target: ≥ 99 % within
#: 2 % from 100 s on), and the shipping-check name of that criterion in the study record.
IDEAL_SLOW_FRACTION = 0.01


IDEAL_CHECK = "ideal_within_by"


def per_profile(values, profiles, flag):
    """One value per profile from ``values`` (one value for all, or one each); :class:`SettingsError` else."""
    values = list(values)
    if len(values) == 1:
        return values * len(profiles)
    if len(values) != len(profiles):
        raise SettingsError(f"{flag}: give one value or one per --sensors profile ({len(profiles)}), got "
                            f"{len(values)}")
    return values


def profiles_of(args):
    """[(profile, runs, tolerance %, statistic)] from ``--sensors``, ``--runs``, ``--tolerance``,
    ``--statistic``; checked.
    """
    names = [n for item in args.sensors for n in item.split(",") if n]
    if not names or len(set(names)) != len(names):
        raise SettingsError(f"--sensors: need distinct profile names, got {args.sensors}")
    runs = per_profile(args.runs, names, "--runs")
    tols = per_profile(args.tolerance if args.tolerance is not None
                       else [DEFAULT_TOLERANCE_PCT.get(n, OTHER_TOLERANCE_PCT) for n in names], names, "--tolerance")
    for t in tols:
        if t not in TOLERANCES_PCT:
            raise SettingsError(f"--tolerance: one of {TOLERANCES_PCT} %, got {t:g}")
    for flag, v in (("--max-bound-stay", args.max_bound_stay), ("--max-saturated", args.max_saturated),
                    ("--ideal-within-by", getattr(args, "ideal_within_by", None))):
        if v is not None and not v > 0:
            raise SettingsError(f"{flag}: need a positive number, got {v:g}")
    stats = per_profile(args.statistic, names, "--statistic")
    return [(n, r, int(t), st) for n, r, t, st in zip(names, runs, tols, stats)]


def resolve_profiles(args):
    """({profile: definition}, base settings, config path): one tuning campaign per profile."""
    definitions, base, cfg_path = {}, None, None
    for name, runs, _, _ in profiles_of(args):
        a = copy.copy(args)
        a.sensors, a.runs = name, runs
        definitions[name], base, cfg_path = resolve(a, stream="tuning")
    return definitions, base, cfg_path


def checks_estimate(args, cfg_path) -> dict:
    """The shipping checks' cost per trial, before the study starts: CPU time [s] (the checks of a trial run
    as one task on one worker, before its campaigns) and the memory of their largest run [bytes], from the runs
    :func:`~.shipping_checks.check_runs` lists and :data:`CHECK_SAMPLE_S`; nothing with
    ``--no-shipping-checks``.
    """
    if args.no_shipping_checks:
        return {"runs": 0, "time_s": 0.0, "memory_bytes": 0}
    s = load_yaml(cfg_path)
    veh = make_vehicle(s.vehicle)
    row_bytes = 8 * sum(int(np.prod(shape)) for shape in log_shapes(veh.n, veh.p, veh.regressor.q).values())
    runs = check_runs(s, args.example, args.shipping_checks)
    samples = [(n, int(round(duration * s.sample_rate_hz)) + 1, sensors) for _, n, duration, sensors in runs]
    return {"runs": sum(n for n, _, _ in samples),
            "time_s": sum(n * k * CHECK_SAMPLE_S[sensors] for n, k, sensors in samples),
            "memory_bytes": int(BASE_MEMORY_BYTES + max((k for _, k, _ in samples), default=0) * row_bytes
                                * CHECK_LOG_COPIES)}


def study_estimate(args, definitions, base, cfg_path=None) -> dict:
    """The study's cost before it starts, as :func:`.campaign_cluster.estimate` gives it for one campaign:
    ``--trials`` times the campaigns of every profile (each split into one batch per worker, as :func:`evaluate`
    does) and the shipping checks of every trial (:func:`checks_estimate`: one worker, while the others wait);
    memory: the largest batch or check run per worker, and the client's merged columns of one trial.
    """
    workers = 1 if args.scheduler else (args.workers or os.cpu_count() or 1)
    ests = []
    for d in definitions.values():
        a = copy.copy(args)
        a.batch_size = math.ceil(d["runs"] / workers)
        ests.append(estimate(a, d, base))
    runs = sum(e["runs"] for e in ests)
    checks = checks_estimate(args, cfg_path) if cfg_path is not None else {"runs": 0, "time_s": 0.0, "memory_bytes": 0}
    return dict(ests[0], runs=args.trials * runs,
                time_s=args.trials * (sum(e["time_s"] for e in ests) + checks["time_s"]),
                memory_per_worker_bytes=max([e["memory_per_worker_bytes"] for e in ests] + [checks["memory_bytes"]]),
                client_memory_bytes=sum(e["client_memory_bytes"] for e in ests),
                disk_bytes=sum(e["disk_bytes"] for e in ests),
                check_runs=args.trials * checks["runs"], check_time_s=args.trials * checks["time_s"],
                check_memory_bytes=checks["memory_bytes"])


def search_space(base, gain_range):
    """{name: (lo, hi, start)} of the gains searched, around the base settings' values.

    ``gain_range``: ``"LO:HI"`` or a list ``["LO:HI", "NAME=LO:HI", ...]`` (factors of the base values).
    """
    items = [gain_range] if isinstance(gain_range, str) else list(gain_range)
    g = base.gains
    space = {"k": g.k[0], "k_u": g.k_u[0], **{f"gamma_{i}": x for i, x in enumerate(g.gamma)}, "alpha": g.alpha[0]}
    if base.mode == "position":
        space["lam"] = g.lam
    if any(len(x) != 1 for x in (g.k, g.k_u, g.alpha)):
        raise SettingsError("tune searches one K, K_u and α (scalar examples)")
    if space["k"] <= 0:
        raise SettingsError("gains.k: tune searches log-uniformly and needs a positive start")
    default, per = None, {}
    for item in items:
        key, sep, rng = item.partition("=")
        if not sep:
            if default is not None:
                raise SettingsError(f"--gain-range: give one LO:HI, then NAME=LO:HI items; got {items}")
            default = parse_range(item, "--gain-range")
        elif key not in space:
            raise SettingsError(f"--gain-range {item}: unknown gain {key!r}; this example searches {list(space)}")
        else:
            per[key] = parse_range(rng, f"--gain-range {key}")
    if default is None:
        raise SettingsError(f"--gain-range: give LO:HI for all gains first, got {items}")
    return {name: (v * per.get(name, default)[0], v * per.get(name, default)[1], v) for name, v in space.items()}


def gains_mapping(params, base):
    n_gamma = len(base.gains.gamma)
    return {"k": [params["k"]], "k_u": [params["k_u"]], "gamma": [params[f"gamma_{i}"] for i in range(n_gamma)],
            "alpha": [params["alpha"]], "lam": params.get("lam", base.gains.lam)}


def score(cols, duration, tolerance_pct=2, max_bound_stay=None, max_saturated=None, statistic="p95"):
    """(objective, statistics) of one profile's runs (``cols``: the campaign table's columns).

    The objective is ``statistic`` (one of :data:`STATISTICS`) of the settling times plus :data:`TIE_BREAK`
    x their mean. The statistics hold the p95, median and mean of the settling time within ``tolerance_pct`` (never:
    :data:`NEVER_FACTOR` x duration) and the runs breaking each of :data:`RUN_CONSTRAINTS` (a constraint
    not asked for, None, counts 0).
    """
    col = f"settled_{tolerance_pct:g}"
    st = np.array([NEVER_FACTOR * duration if x is None else x for x in cols[col]], float)
    unstable = int(np.sum(~np.array(cols["stable"], bool)))
    p95 = float(np.percentile(st, 95, method="higher"))
    stats = {"tolerance_pct": tolerance_pct, f"p95_{col}_s": p95, f"median_{col}_s": float(np.median(st)),
             "unstable_runs": unstable, f"never_{col}": int(np.sum(st >= NEVER_FACTOR * duration))}
    stats[f"mean_{col}_s"] = float(np.mean(st))
    stats["statistic"] = statistic
    stats["bound_stay_runs"] = (0 if max_bound_stay is None
                                else int(np.sum(np.array(cols["bound_longest_s"], float) > max_bound_stay)))
    stats["saturated_runs"] = (0 if max_saturated is None
                               else int(np.sum(np.array(cols["saturated_fraction"], float) >= max_saturated)))
    if statistic not in STATISTICS:
        raise ValueError(f"statistic: one of {STATISTICS}, got {statistic!r}")
    value = (UNSTABLE_PENALTY * duration * (1 + unstable) if unstable
             else stats[f"{statistic}_{col}_s"] + TIE_BREAK * stats[f"mean_{col}_s"])
    return value, stats


def combine(scores, how="worst"):
    """(objective, constraints) of a trial from its profiles' {profile: (objective, stats)}.

    The objective is the worst profile's (``how="sum"``: their sum); per constraint of
    :data:`RUN_CONSTRAINTS`, the runs breaking it in all profiles together.
    """
    if how not in COMBINE:
        raise ValueError(f"combine: one of {COMBINE}, got {how!r}")
    values = [v for v, _ in scores.values()]
    value = max(values) if how == "worst" else sum(values)
    return value, {c: sum(st[c] for _, st in scores.values()) for c in RUN_CONSTRAINTS}


def check_violation(definitions):
    """The constraint value of one failed shipping check: more than any run trial's sum of violating runs.

    So that Optuna's constrained TPE, which ranks infeasible trials by the sum of their constraint values,
    ranks a gain set failing a shipping check below every gain set passing them all.
    """
    return float(len(RUN_CONSTRAINTS) * sum(d["runs"] for d in definitions.values()) + 1)


def refused_violation(definitions):
    """The constraint value of a gain set refused by the stability bound: more than any run trial's sum.

    Optuna's constrained TPE ranks infeasible trials by the sum of their constraint values; a refused set
    must rank below every run trial (whose sum is at most :data:`RUN_CONSTRAINTS` x the runs, plus
    :func:`check_violation` per failed shipping check), or the sampler, when no run trial is feasible,
    models the refused region as the good one and keeps proposing there (the first sensor studies: 783
    of 800 ship proposals refused).
    """
    return (len(CHECKS) + 2) * check_violation(definitions)      # (+ the ideal criterion, --ideal-within-by)


def ideal_within_by(cols, by_s, tolerance_pct=2):
    """The campaign targets' `ideal` criterion on a trial's ideal tuning runs: at most :data:`IDEAL_SLOW_FRACTION` of
    them not within ``tolerance_pct`` from ``by_s`` on (settled later, or never). [] if met, else one message.
    """
    st = cols[f"settled_{tolerance_pct:g}"]
    slow = sum(1 for x in st if x is None or x > by_s)
    allowed = int(IDEAL_SLOW_FRACTION * len(st))
    return ([] if slow <= allowed else
            [f"ideal runs: {slow} of {len(st)} not within {tolerance_pct:g} % from {by_s:g} s on (allowed {allowed})"])


def shippable(record):
    """True if the record passed every shipping check (or the study ran none)."""
    return not any(record.get("shipping_checks", {}).values())


def best_record(records):
    """The best record: one passing every shipping check first (:mod:`~.shipping_checks`), then the
    fewest violating runs, then the lowest objective. None if no record is shippable.
    """
    ok = [r for r in records if shippable(r)]
    return min(ok, key=lambda r: (sum(r["constraints"].values()), r["objective"])) if ok else None


def bound_violations(definition, gains, check_bound=True):
    """The sampled loop's stability-bound reasons against ``gains`` with the definition's settings ([]: none).

    Raises :class:`SettingsError` for gains the settings do not admit (checked also without ``check_bound``).
    """
    d = dict(definition, base_settings=dict(definition["base_settings"], gains=gains))
    s = run_settings(d, 0)
    gains = controller_gains(s)
    return violations(s, gains) if check_bound else []


def bound_name(reason):
    """The gain a stability-bound reason is about ("K", "K_u", "Gamma", "alpha"), from its leading word."""
    return re.match(r"[A-Za-z_]*", reason).group() or reason[:40]


def results_in_order(client, futures, no_worker_timeout):
    """The futures' results in their order, waiting as :func:`.campaign_cluster.completed` does (a
    :class:`CampaignError` when no worker has been alive for ``no_worker_timeout`` s).
    """
    for _ in completed(client, futures, no_worker_timeout, lambda *a: None):
        pass
    return [f.result() for f in futures]


def evaluate(client, definition, gains, workers, no_worker_timeout=NO_WORKER_TIMEOUT_S):
    d = dict(definition, base_settings=dict(definition["base_settings"], gains=gains))
    run_settings(d, 0)                         # the gains are valid settings (else SettingsError)
    runs = list(range(d["runs"]))
    chunks = [list(c) for c in np.array_split(runs, min(workers, len(runs))) if len(c)]
    chunks = [[int(k) for k in c] for c in chunks]
    results = results_in_order(client, client.map(run_campaign_batch, [d] * len(chunks), chunks, pure=False),
                       no_worker_timeout)
    return {k: [x for r in results for x in r["columns"][k]] for k in results[0]["columns"]}


def write_results(args, out, cfg_path, base, definitions, space, records, refused, wall_time_s):
    """Write DIR/<example>_tuned.yaml (the best gains so far) and DIR/study.json; (best record, yaml path).

    Called after every trial, so an interrupted study keeps what it has found.
    """
    best = best_record(records)
    tuned = out / f"{args.example}_tuned.yaml"
    if best is not None:                                    # (else: no gain set passed the shipping checks)
        cfg = to_mapping(load_yaml(cfg_path))
        cfg["gains"] = best["gains"]
        runs = ", ".join(f"{d['runs']} {name}" for name, d in definitions.items())
        checks = "none" if args.no_shipping_checks else ", ".join(args.shipping_checks) + " passed"
        _replace(tuned, f"# Gains chosen by `tune` (trial {best['number']} of {len(records)}, tuning runs of "
                        f"{base.duration_s:g} s: {runs}; seed {args.seed}; shipping checks: {checks}); "
                        "see study.json.\n"
                        + yaml.safe_dump({"/**": {"ros__parameters": cfg}}, sort_keys=False))
        load_yaml(tuned)                                    # what we wrote reads back as settings
    profiles = {name: {"runs": runs_, "tolerance_pct": tol, "statistic": stat}
                for name, runs_, tol, stat in profiles_of(args)}
    _replace(out / "study.json", json.dumps({
        "objective": f"{args.combine} over the sensor profiles of: the profile's statistic (p95, median or mean) over "
                     "runs of the settling time of every estimate within the profile's tolerance "
                     f"(never = {NEVER_FACTOR:g} x duration) + {TIE_BREAK:g} x "
                     "their mean; unstable trials penalised",
        "command": "tune " + " ".join(args.argv), "profiles": profiles,
        "constraints": {"every_run_stable": True, "max_bound_stay_s": args.max_bound_stay,
                        "ideal_within_2pct_by_s": args.ideal_within_by,
                        "max_saturated_fraction": args.max_saturated, "stability_bound": not args.no_stability_bound,
                        "shipping_checks": [] if args.no_shipping_checks else list(args.shipping_checks)},
        "definition": next(iter(definitions.values())), "definitions": definitions,
        "search_space": {k: [lo, hi] for k, (lo, hi, _) in space.items()},
        "stability_bound": not args.no_stability_bound, "trials_requested": args.trials, "trials": records,
        "refused": refused, "best": best, "wall_time_s": wall_time_s, "package_version": __version__,
    }, indent=2, default=float) + "\n")
    return best, tuned


def _replace(path, text):
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text)
    tmp.replace(path)
