"""``tune``: search the controller gains on a campaign objective, with Optuna, on tuning plants.

    ros2 run marine_adaptive_control tune --example rov_speed --trials 40 --runs 200 --duration 150 --out DIR

Each trial is a set of gains (K, K_u, Γ, α and, in position mode, λ; each log-uniform in ``--gain-range``
times the config's value; the config's own gains are the first trial) evaluated on a campaign of ``--runs``
runs of the batch core on Dask. The runs are drawn from the *tuning* stream of the campaign space
(:data:`~.campaign_draws.STREAMS`): the same factor ranges as ``campaign`` but other plants and starts than
any campaign (the evaluation stream) draws, so tuned gains are judged on plants they were not tuned on.

With several sensor profiles (``--sensors ideal typical``, each with its own ``--runs``, ``--tolerance`` and
``--statistic``) every trial runs one tuning campaign per profile, on the same tuning plants and starts
(runs 0, 1, ... of the tuning stream).

Objective (minimised): per profile, a statistic (``--statistic``: p95 by default, or median or mean) over
its runs of the time after which every estimate stays within the profile's tolerance of the truth
(``--tolerance``; default 2 % for ``ideal``, 5 % otherwise, the campaign targets' criteria), a run that never settles
counting as twice the run length, plus ``TIE_BREAK`` x the mean of the same times (so trials with equal p95
are ordered by how fast the rest settle); the trial's objective is the largest of these (``--combine
sum``: their sum). Constraints (Optuna's constrained TPE, each the number of runs that break it, feasible
at 0): every run stable (a trial with an unstable run also scores ``UNSTABLE_PENALTY`` x run length x
(1 + unstable runs)); with ``--max-bound-stay S`` no estimate on a projection bound for more than S s at a
stretch after 60 s; with ``--max-saturated F`` the command clipped or rate-limited in less than the
fraction F of each run's samples; and the gains inside the sampled loop's stability bound
(:func:`~.live_gains.violations`: K_u, K and Γ, the bound a live gain change must pass) -- a gain set
outside it is recorded with the reasons and not run, and does not count as one of ``--trials``
(``--no-stability-bound`` lifts this constraint). ``--gain-range LO:HI NAME=LO:HI ...`` caps single gains
(names k, k_u, gamma_0, gamma_1, alpha, lam).

Shipping checks (``--shipping-checks``, :mod:`~.shipping_checks`; all by default): before its campaigns, every
trial runs the single-run checks the shipped gains' tests ask for (the paper example within 2 % by 50 s, the
halved plant of ``reproduce``, ``typical`` sensors on another plant); a gain set failing one gets the
constraint ``shipping_checks`` (ranked below every gain set passing them, above every refused one), its
campaigns are not run, and it is never chosen. So the written config can be shipped as it is.

The best trial is, among those passing the shipping checks, the feasible one with the lowest objective (if
none is feasible: the fewest violating runs, then the objective). Writes ``DIR/<example>_tuned.yaml`` (the
config with the best gains, a ROS 2 parameter file; not written, and exit status 1, if no trial passes the
shipping checks) and ``DIR/study.json`` (every trial's gains, shipping-check results and scores).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .. import __version__
from ..campaigns.campaign_cluster import CONNECT_TIMEOUT_S, NO_WORKER_TIMEOUT_S, budget_problem, connect
from ..campaigns.campaign_space import SENSOR_PROFILES
from ..campaigns.campaign_store import CampaignError
from ..campaigns.shipping_checks import CHECKS, run_checks
from ..campaigns.tuning import (
    COMBINE,
    IDEAL_CHECK,
    MAX_ASKS_PER_TRIAL,
    OTHER_TOLERANCE_PCT,
    RUN_CONSTRAINTS,
    STATISTICS,
    TOLERANCES_PCT,
    UNSTABLE_PENALTY,
    best_record,
    bound_name,
    bound_violations,
    check_violation,
    combine,
    evaluate,
    gains_mapping,
    ideal_within_by,
    profiles_of,
    refused_violation,
    resolve_profiles,
    results_in_order,
    score,
    search_space,
    study_estimate,
    write_results,
)
from ..runs.example_registry import DEFAULT_EXAMPLE, campaign_examples
from ..runs.settings import SettingsError


def build_parser():
    p = argparse.ArgumentParser(
        prog="tune", description="Tune the controller gains with Optuna on a campaign objective (the worst sensor "
                                 "profile's p95 of the settling time, every run stable) over tuning plants drawn "
                                 "apart from the evaluation plants of `campaign`. Writes DIR/<example>_tuned.yaml "
                                 "and DIR/study.json.",
        epilog="Example with sensor noise: tune --example ship_heading --sensors ideal typical --runs 100 30 "
               "--max-bound-stay 1 --max-saturated 0.01 --gain-range 0.25:4 gamma_0=0.25:2 --out DIR")
    p.add_argument("--example", choices=campaign_examples("batch"), default=DEFAULT_EXAMPLE,
                   help=f"example (default {DEFAULT_EXAMPLE})")
    p.add_argument("--config", help="settings file to start from; default: config/<example>.yaml")
    p.add_argument("--trials", type=int, default=40, help="Optuna trials (default 40)")
    p.add_argument("--runs", type=int, nargs="+", default=[200], metavar="N",
                   help="tuning runs per trial: one count, or one per --sensors profile (default 200)")
    p.add_argument("--duration", type=float, default=150.0, help="run length [s] (default 150)")
    p.add_argument("--true-range", nargs="+", default=["0.5:2"], metavar="RANGE", help="as campaign (default 0.5:2)")
    p.add_argument("--initial-range", nargs="+", default=["0.25:4"], metavar="RANGE",
                   help="as campaign (default 0.25:4)")
    p.add_argument("--gain-range", nargs="+", default=["0.25:4"], metavar="RANGE",
                   help="search range of the gains as factors of the config's values, LO:HI, then optional "
                        "NAME=LO:HI for single gains (k, k_u, gamma_0, gamma_1, alpha, lam), e.g. 0.25:4 "
                        "alpha=0.25:1 (default 0.25:4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the tuning plants and of the sampler (default 0)")
    p.add_argument("--sensors", nargs="+", default=["ideal"], metavar="PROFILE",
                   help=f"sensor profiles, one or more of {', '.join(sorted(SENSOR_PROFILES))} (default ideal); "
                        "the objective is the worst profile's")
    p.add_argument("--tolerance", type=float, nargs="+", default=None, metavar="PCT",
                   help=f"settling tolerance [%%] per profile, one of {TOLERANCES_PCT} (default: 2 for ideal, "
                        f"{OTHER_TOLERANCE_PCT} for the others)")
    p.add_argument("--statistic", nargs="+", choices=STATISTICS, default=["p95"], metavar="STAT",
                   help=f"statistic of the settling times per profile, one of {STATISTICS} (default p95); a "
                        "profile where most runs never settle (typical sensors) is better scored by the mean")
    p.add_argument("--combine", choices=COMBINE, default="worst",
                   help="a trial's objective from its profiles' scores: the worst (default) or their sum (so that "
                        "a profile whose score is the smaller still counts)")
    p.add_argument("--max-bound-stay", type=float, default=None, metavar="SECONDS",
                   help="constraint: no run has an estimate on a projection bound for longer than this at a "
                        "stretch after 60 s (campaign target: 1 s; default: no such constraint)")
    p.add_argument("--max-saturated", type=float, default=None, metavar="FRACTION",
                   help="constraint: every run has its command clipped or rate-limited in less than this fraction "
                        "of its samples (campaign target: 0.01; default: no such constraint)")
    p.add_argument("--set", nargs="+", default=[], metavar="DOTTED=VALUE", help="any other setting")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--no-stability-bound", action="store_true",
                   help="also run gain sets outside the sampled loop's stability bound (core/stability.py; by "
                        "default they are refused unrun, as a live gain change would be)")
    p.add_argument("--shipping-checks", nargs="+", choices=CHECKS, default=list(CHECKS), metavar="CHECK",
                   help="the single-run checks a gain set must pass to be chosen (marine_adaptive_control/"
                        f"shipping_checks.py: {', '.join(CHECKS)}; default all): the paper example within 2 %% "
                        "by 50 s, the halved plant of `reproduce`, typical sensors on another plant; a gain set "
                        "failing one is never chosen, and its campaigns are not run")
    p.add_argument("--no-shipping-checks", action="store_true", help="run no shipping checks")
    p.add_argument("--ideal-within-by", type=float, default=None, metavar="SECONDS",
                   help="shipping check on the ideal profile's tuning runs: at least 99 %% of them within 2 %% from "
                        "this time on (campaign target: 100 s); a trial missing it is never chosen "
                       "(default: not checked)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="use a running Dask cluster (tcp://HOST:8786)")
    p.add_argument("--connect-timeout", type=float, default=CONNECT_TIMEOUT_S, metavar="SECONDS",
                   help=argparse.SUPPRESS)
    p.add_argument("--no-worker-timeout", type=float, default=NO_WORKER_TIMEOUT_S, metavar="SECONDS",
                   help="stop the study (the trials so far kept in study.json) when the cluster has had no worker "
                        f"for this long (default {NO_WORKER_TIMEOUT_S:g} s)")
    p.add_argument("--workers", type=int, default=None, help="local cluster worker processes (default: CPUs)")
    p.add_argument("--force", action="store_true",
                   help="start even when the study's estimate (--trials x the campaigns of every profile and the "
                        "shipping checks: time on the local workers, memory, disk) exceeds the machine or an hour of "
                        "wall time")
    p.add_argument("--quiet", action="store_true", help="print only the path of the tuned config")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return p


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
        if not (args.no_worker_timeout > 0 and args.no_worker_timeout < float("inf")):
            raise SettingsError("--no-worker-timeout: need a positive number of seconds, got "
                                f"{args.no_worker_timeout:g}")
        profiles = profiles_of(args)
        definitions, base, cfg_path = resolve_profiles(args)
        space = search_space(base, args.gain_range)
        runs = sum(r for _, r, _, _ in profiles)
        est = study_estimate(args, definitions, base, cfg_path)
        problem = budget_problem(args, est, what=(
            f"the study ({args.trials:,} trials x {runs:,} runs, and {est['check_runs']:,} shipping-check runs: "
            f"about {est['check_time_s'] / 3600:.1f} h of them, {est['check_memory_bytes'] / 2**20:.0f} MiB each)"))
    except (SettingsError, ValueError) as exc:
        parser.error(str(exc))
    if problem and not args.force:
        print(f"tune: error: {problem}. Lower --trials, --runs or --duration (or run fewer --shipping-checks), or use "
              "--force to start anyway", file=sys.stderr)
        return 2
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
                reasons = bound_violations(next(iter(definitions.values())), gains, not args.no_stability_bound)
            except (SettingsError, ValueError) as exc:   # gains outside the settings' admissible ranges
                reasons = [str(exc)]
            if reasons:                            # not run: a live gain change would be refused
                # Optuna's constraints: feasible iff all ≤ 0; infeasible trials rank by their sum
                trial.set_constraint("stability_bound", refused_violation(definitions))
                trial.set_constraint("shipping_checks", 0.0)
                for c in RUN_CONSTRAINTS:
                    trial.set_constraint(c, 0.0)
                study.tell(trial, UNSTABLE_PENALTY * base.duration_s * 1e3)
                refused.append({"number": trial.number, "gains": gains,   # the bounds violated (K, K_u, Gamma)
                                "refused": [bound_name(r) for r in reasons]})
                continue
            t_trial = time.perf_counter()
            checks = ({} if args.no_shipping_checks else results_in_order(client, [client.submit(   # on a worker
                run_checks, args.example, gains, cfg_path, args.shipping_checks, pure=False)],
                args.no_worker_timeout)[0])
            failed = [name for name, fails in checks.items() if fails]
            if failed:                             # not shippable: the campaigns are not run
                value, constraints, scores = UNSTABLE_PENALTY * base.duration_s * 1e2, dict.fromkeys(
                    RUN_CONSTRAINTS, 0), {}
            else:
                columns = {name: evaluate(client, definitions[name], gains, workers, args.no_worker_timeout)
                           for name, _, _, _ in profiles}
                scores = {name: score(columns[name], base.duration_s, tol, args.max_bound_stay, args.max_saturated,
                                      stat) for name, _, tol, stat in profiles}
                value, constraints = combine(scores, args.combine)
                if args.ideal_within_by is not None and "ideal" in columns:
                    checks[IDEAL_CHECK] = ideal_within_by(columns["ideal"], args.ideal_within_by)
                    failed += [IDEAL_CHECK] if checks[IDEAL_CHECK] else []
            trial.set_constraint("stability_bound", 0.0)
            trial.set_constraint("shipping_checks", len(failed) * check_violation(definitions))
            for c, n in constraints.items():
                trial.set_constraint(c, float(n))
            study.tell(trial, value)
            records.append({"number": trial.number, "gains": gains, "objective": value, "constraints": constraints,
                            "shipping_checks": checks,
                            "profiles": {name: {"objective": v, **st} for name, (v, st) in scores.items()},
                            "wall_time_s": time.perf_counter() - t_trial})
            best = best_record(records)
            write_results(args, out, cfg_path, base, definitions, space, records, refused, time.perf_counter() - t0)
            best_text = ("none passes the shipping checks" if best is None
                         else f"best {best['objective']:.4g}, trial {best['number']}")
            say(f"[tune] trial {len(records)}/{args.trials}: "
                + (f"fails shipping checks {failed}" if failed
                   else f"objective {value:.4g}, constraint violations {constraints}")
                + f" ({best_text}; {len(refused)} refused by the stability bound), "
                f"{records[-1]['wall_time_s']:.0f} s, {time.perf_counter() - t0:.0f} s in all")
    except CampaignError as exc:           # the cluster lost its workers: what the study found is kept
        kept = f"the {len(records)} finished trial(s) are in {out / 'study.json'}" if records else "no trial finished"
        print(f"tune: error: {exc}; {kept}", file=sys.stderr)
        return 2
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    if not records:                                         # (only refused gain sets: nothing written)
        print(f"tune: error: every one of {len(refused)} proposed gain sets is outside the sampled loop's stability "
              f"bound (the last: {reasons}); narrow --gain-range or start from stable gains",
              file=sys.stderr)
        return 1
    best, tuned = write_results(args, out, cfg_path, base, definitions, space, records, refused,
                                time.perf_counter() - t0)
    if best is None:
        print(f"tune: error: none of the {len(records)} trials passes the shipping checks (trial 0, the config's "
              f"gains: {records[0]['shipping_checks']}); no config written, see {out / 'study.json'}",
              file=sys.stderr)
        return 1
    say(f"[tune] best objective {best['objective']:.4g} (constraint violations {best['constraints']}) with "
        f"{best['gains']}")
    print(tuned)
    return 0


if __name__ == "__main__":
    sys.exit(main())
