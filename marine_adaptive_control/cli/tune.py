"""``tune``: search the controller gains on a campaign objective, with Optuna, on tuning plants.

    ros2 run marine_adaptive_control tune --example rov_speed --trials 40 --runs 200 --duration 150 --out DIR

Each trial is a set of gains (K, K_u, Γ, α and, in position mode, λ; each log-uniform in ``--gain-range``
times the config's value; the config's own gains are the first trial) evaluated on a campaign of ``--runs``
runs of the batch core on Dask. The runs are drawn from the *tuning* stream of the campaign space
(:data:`~.campaign_space.STREAMS`): the same factor ranges as ``campaign`` but other plants and starts than
any campaign (the evaluation stream) draws, so tuned gains are judged on plants they were not tuned on.

Objective (minimised): the p95 over the runs of the time after which every estimate stays within 2 % of
the truth, a run that never settles counting as twice the run length, plus ``TIE_BREAK`` x the mean of the
same times (so trials with equal p95 are ordered by how fast the rest settle). Constraints (Optuna's
constrained TPE): every run stable (a trial with an unstable run also scores ``UNSTABLE_PENALTY`` x run
length x (1 + unstable runs)), and the gains inside the sampled loop's stability bound
(:func:`~.live_gains.violations`: K_u, K and Γ, the bound a live gain change must pass) -- a gain set
outside it is recorded with the reasons and not run, and does not count as one of ``--trials``
(``--no-stability-bound`` lifts this constraint). Writes ``DIR/<example>_tuned.yaml`` (the config with
the best gains, a ROS 2 parameter file) and ``DIR/study.json`` (every trial's gains and scores).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

import numpy as np

from .. import __version__
from ..campaign_space import (
    CAMPAIGN_EXAMPLES,
    SENSOR_PROFILES,
    parse_range,
    run_settings,
)
from ..settings import SettingsError, load_yaml, to_mapping
from .campaign import (
    CONNECT_TIMEOUT_S,
    CampaignError,
    connect,
    resolve,
    run_campaign_batch,
)

UNSTABLE_PENALTY = 10.0
NEVER_FACTOR = 2.0
TIE_BREAK = 0.01
#: At most this many gain sets are proposed per counted trial (the rest refused by the stability bound).
MAX_ASKS_PER_TRIAL = 20


def build_parser():
    p = argparse.ArgumentParser(
        prog="tune", description="Tune the controller gains with Optuna on a campaign objective (p95 of the 2 % "
                                 "settling time, every run stable) over tuning plants drawn apart from the "
                                 "evaluation plants of `campaign`. Writes DIR/<example>_tuned.yaml and "
                                 "DIR/study.json.")
    p.add_argument("--example", choices=CAMPAIGN_EXAMPLES, default="rov_speed", help="example (default rov_speed)")
    p.add_argument("--config", help="settings file to start from; default: config/<example>.yaml")
    p.add_argument("--trials", type=int, default=40, help="Optuna trials (default 40)")
    p.add_argument("--runs", type=int, default=200, help="tuning runs per trial (default 200)")
    p.add_argument("--duration", type=float, default=150.0, help="run length [s] (default 150)")
    p.add_argument("--true-range", nargs="+", default=["0.5:2"], metavar="RANGE", help="as campaign (default 0.5:2)")
    p.add_argument("--initial-range", nargs="+", default=["0.25:4"], metavar="RANGE",
                   help="as campaign (default 0.25:4)")
    p.add_argument("--gain-range", default="0.25:4", metavar="LO:HI",
                   help="search range of each gain, as factors of the config's value (default 0.25:4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the tuning plants and of the sampler (default 0)")
    p.add_argument("--sensors", default="ideal", help=f"sensor profile: {', '.join(sorted(SENSOR_PROFILES))}")
    p.add_argument("--set", nargs="+", default=[], metavar="DOTTED=VALUE", help="any other setting")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--no-stability-bound", action="store_true",
                   help="also run gain sets outside the sampled loop's stability bound (core/stability.py; by "
                        "default they are refused unrun, as a live gain change would be)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="use a running Dask cluster (tcp://HOST:8786)")
    p.add_argument("--connect-timeout", type=float, default=CONNECT_TIMEOUT_S, metavar="SECONDS",
                   help=argparse.SUPPRESS)
    p.add_argument("--workers", type=int, default=None, help="local cluster worker processes (default: CPUs)")
    p.add_argument("--quiet", action="store_true", help="print only the path of the tuned config")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return p


def search_space(base, gain_range):
    """{name: (lo, hi)} of the gains searched, around the base settings' values."""
    lo, hi = parse_range(gain_range, "--gain-range")
    g = base.gains
    space = {"k": g.k[0], "k_u": g.k_u[0], **{f"gamma_{i}": x for i, x in enumerate(g.gamma)}, "alpha": g.alpha[0]}
    if base.mode == "position":
        space["lam"] = g.lam
    if any(len(x) != 1 for x in (g.k, g.k_u, g.alpha)):
        raise SettingsError("tune searches one K, K_u and α (scalar examples)")
    if space["k"] <= 0:
        raise SettingsError("gains.k: tune searches log-uniformly and needs a positive start")
    return {name: (v * lo, v * hi, v) for name, v in space.items()}


def gains_mapping(params, base):
    n_gamma = len(base.gains.gamma)
    return {"k": [params["k"]], "k_u": [params["k_u"]], "gamma": [params[f"gamma_{i}"] for i in range(n_gamma)],
            "alpha": [params["alpha"]], "lam": params.get("lam", base.gains.lam)}


def score(cols, duration):
    """(objective, statistics) of one trial's runs."""
    st = np.array([NEVER_FACTOR * duration if x is None else x for x in cols["settled_2"]], float)
    unstable = int(np.sum(~np.array(cols["stable"], bool)))
    p95 = float(np.percentile(st, 95, method="higher"))
    stats = {"p95_settled_2_s": p95, "median_settled_2_s": float(np.median(st)), "unstable_runs": unstable,
             "never_settled_2": int(np.sum(st >= NEVER_FACTOR * duration))}
    stats["mean_settled_2_s"] = float(np.mean(st))
    value = UNSTABLE_PENALTY * duration * (1 + unstable) if unstable else p95 + TIE_BREAK * stats["mean_settled_2_s"]
    return value, stats


def bound_violations(definition, gains, check_bound=True):
    """The sampled loop's stability-bound reasons against ``gains`` with the definition's settings ([]: none).

    Raises :class:`SettingsError` for gains the settings do not admit (checked also without ``check_bound``).
    """
    from ..live_gains import controller_gains, violations

    d = dict(definition, base_settings=dict(definition["base_settings"], gains=gains))
    s = run_settings(d, 0)
    gains = controller_gains(s)
    return violations(s, gains) if check_bound else []


def bound_name(reason):
    """The gain a stability-bound reason is about ("K", "K_u", "Gamma", "alpha"), from its leading word."""
    return re.match(r"[A-Za-z_]*", reason).group() or reason[:40]


def evaluate(client, definition, gains, workers):
    d = dict(definition, base_settings=dict(definition["base_settings"], gains=gains))
    run_settings(d, 0)                         # the gains are valid settings (else SettingsError)
    runs = list(range(d["runs"]))
    chunks = [list(c) for c in np.array_split(runs, min(workers, len(runs))) if len(c)]
    chunks = [[int(k) for k in c] for c in chunks]
    results = client.gather(client.map(run_campaign_batch, [d] * len(chunks), chunks, pure=False))
    return {k: [x for r in results for x in r["columns"][k]] for k in results[0]["columns"]}


def write_results(args, out, cfg_path, base, definition, space, records, refused, wall_time_s):
    """Write DIR/<example>_tuned.yaml (the best gains so far) and DIR/study.json; (best record, yaml path).

    Called after every trial, so an interrupted study keeps what it has found.
    """
    import yaml

    best = min(records, key=lambda r: r["objective"])
    cfg = to_mapping(load_yaml(cfg_path))
    cfg["gains"] = best["gains"]
    tuned = out / f"{args.example}_tuned.yaml"
    _replace(tuned, f"# Gains chosen by `tune` ({len(records)} trials, {args.runs} tuning runs of "
                    f"{base.duration_s:g} s, seed {args.seed}); see study.json.\n"
                    + yaml.safe_dump({"/**": {"ros__parameters": cfg}}, sort_keys=False))
    load_yaml(tuned)                                        # what we wrote reads back as settings
    _replace(out / "study.json", json.dumps({
        "objective": "p95 over runs of the 2 % settling time of every estimate (never = "
                     f"{NEVER_FACTOR:g} x duration) + {TIE_BREAK:g} x their mean; unstable trials penalised",
        "command": "tune " + " ".join(args.argv),
        "definition": definition, "search_space": {k: [lo, hi] for k, (lo, hi, _) in space.items()},
        "stability_bound": not args.no_stability_bound, "trials_requested": args.trials, "trials": records,
        "refused": refused, "best": best, "wall_time_s": wall_time_s, "package_version": __version__,
    }, indent=2, default=float) + "\n")
    return best, tuned


def _replace(path, text):
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def main(argv=None):
    import optuna

    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = [str(a) for a in (sys.argv[1:] if argv is None else argv)]     # for the study record
    try:
        if args.trials < 1:
            raise SettingsError(f"--trials: need at least 1, got {args.trials}")
        if args.workers is not None and args.workers < 1:
            raise SettingsError(f"--workers: need at least 1, got {args.workers}")
        definition, base, cfg_path = resolve(args, stream="tuning")
        space = search_space(base, args.gain_range)
    except (SettingsError, ValueError) as exc:
        parser.error(str(exc))
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize",
                                sampler=optuna.samplers.TPESampler(seed=args.seed))
    study.enqueue_trial({name: v for name, (_, _, v) in space.items()})     # the config's gains first
    records, refused = [], []
    t0 = time.perf_counter()
    try:
        client, cluster, workers = connect(args)
    except CampaignError as exc:
        print(f"tune: error: {exc}", file=sys.stderr)
        return 2
    try:
        for _ in range(MAX_ASKS_PER_TRIAL * args.trials):
            if len(records) == args.trials:
                break
            trial = study.ask()
            params = {name: trial.suggest_float(name, lo, hi, log=True) for name, (lo, hi, _) in space.items()}
            gains = gains_mapping(params, base)
            try:
                reasons = bound_violations(definition, gains, not args.no_stability_bound)
            except (SettingsError, ValueError) as exc:   # gains outside the settings' admissible ranges
                reasons = [str(exc)]
            if reasons:                            # not run: a live gain change would be refused
                trial.set_constraint("stability_bound", 1.0)    # Optuna's constraints: feasible iff ≤ 0
                study.tell(trial, UNSTABLE_PENALTY * base.duration_s * 1e3)
                refused.append({"number": trial.number, "gains": gains,   # the bounds violated (K, K_u, Gamma)
                                "refused": [bound_name(r) for r in reasons]})
                continue
            value, stats = score(evaluate(client, definition, gains, workers), base.duration_s)
            trial.set_constraint("stability_bound", 0.0)
            trial.set_constraint("unstable_runs", float(stats["unstable_runs"]))
            study.tell(trial, value)
            records.append({"number": trial.number, "gains": gains, "objective": value, **stats})
            best_value = min(r["objective"] for r in records)
            write_results(args, out, cfg_path, base, definition, space, records, refused, time.perf_counter() - t0)
            say(f"[tune] trial {len(records)}/{args.trials}: objective {value:.4g}  {stats}  "
                f"(best {best_value:.4g}; {len(refused)} refused by the stability bound), "
                f"{time.perf_counter() - t0:.0f} s")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    if not records:                                         # (only refused gain sets: nothing written)
        print(f"tune: error: every one of {len(refused)} proposed gain sets is outside the sampled loop's stability "
              f"bound (the last: {reasons}); narrow --gain-range or start from stable gains",
              file=sys.stderr)
        return 1
    best, tuned = write_results(args, out, cfg_path, base, definition, space, records, refused,
                                time.perf_counter() - t0)
    say(f"[tune] best objective {best['objective']:.4g} with {best['gains']}")
    print(tuned)
    return 0


if __name__ == "__main__":
    sys.exit(main())
