r"""``campaign``: Monte-Carlo closed loops over plant uncertainty and starting estimates, on Dask.

    ros2 run marine_adaptive_control campaign --example rov_speed --runs 1000 --true-range 0.5:2 \
        --initial-range 0.25:4 --duration 300 --seed 0 --out DIR [--sensors ideal] [--set DOTTED=VALUE ...] \
        [--scheduler tcp://HOST:8786] [--workers N]

Runs are split into batches of the batch core (:mod:`.core.batch`) and sent to Dask (``dask.distributed``):
a local cluster of ``--workers`` processes by default, or the cluster of ``--scheduler``. Each finished batch
is written at once to ``DIR/parts/batch-NNNNN.parquet`` and recorded in ``DIR/manifest.json``, so a campaign
that is interrupted resumes (same command) without redoing finished batches. At the end: ``DIR/runs.parquet``
(one row per run, see :mod:`.campaign_report`), ``DIR/campaign.json`` and the figures. Run K alone:
``reproduce --from-campaign DIR --run K``.

``--example bluerov2_heavy`` (6 DOF, eight thrusters) is not in the batch core, which is scalar only: each
batch's runs go one after another through the example's single-run path inside the Dask task
(:mod:`..campaigns.single_run_campaign`; the ranges' meaning for this vehicle and its extra columns are documented
there and in docs/notes/bluerov2-heavy.md, "Campaigns").

``--sensors typical|harsh`` runs in the batch core too (vectorised sensor suites, observers and filters,
:mod:`marine_sim.batch_sensors`, :mod:`..core.batch_estimation`): run K equals what ``reproduce
--from-campaign DIR --run K`` runs through the single-run path (:func:`..runs.assembly.run` with the profile),
bit for bit (``test/test_batch_sensors.py``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .. import __version__
from ..campaigns.campaign_cluster import (
    CONNECT_TIMEOUT_S,
    MAX_DEFAULT_BATCH,
    NO_WORKER_TIMEOUT_S,
    budget_problem,
    check_args,
    estimate,
    execute,
    resolve,
    single_run,
)
from ..campaigns.campaign_draws import settings_hash
from ..campaigns.campaign_report import plot, summarize
from ..campaigns.campaign_space import SENSOR_PROFILES
from ..campaigns.campaign_store import MANIFEST, CampaignError, collect, open_campaign, write_json
from ..campaigns.single_run_campaign import campaign_targets, summarize_extra
from ..runs.example_registry import DEFAULT_EXAMPLE, EXAMPLES, campaign_examples
from ..runs.overrides import FAULT_HELP, fault_spec
from ..runs.settings import SettingsError


def build_parser():
    examples = campaign_examples()
    single = [e for e in examples if single_run(e)]
    p = argparse.ArgumentParser(
        prog="campaign",
        description="Monte-Carlo campaign of the cascaded adaptive controller: --runs closed loops, each on a "
                    "plant whose parameters (actuator time constants included) are the example's values times "
                    "log-uniform factors from --true-range, starting from estimates that are the true values "
                    "times factors from --initial-range. Runs go in batches to Dask; writes DIR/runs.parquet, "
                    "DIR/campaign.json and figures. An interrupted campaign resumes when rerun.",
        epilog="Ranges: LO:HI (factors) for every parameter, then optional NAME=LO:HI items (e.g. --true-range "
               "0.5:2 T=0.2:2); a true time constant may be given in seconds, T=0.1s:3s. Re-run one run alone: "
               "reproduce --from-campaign DIR --run K (with the campaign's sensor profile).")
    p.add_argument("--example", choices=examples, default=DEFAULT_EXAMPLE,
                   help=f"example (default {DEFAULT_EXAMPLE}): "
                   + "; ".join(f"{k}: {EXAMPLES[k].title}" for k in examples)
                   + f". {', '.join(single)} runs each run through the single-run path (the batch core is scalar "
                     "only): seconds of CPU per run")
    p.add_argument("--config", help="settings file (ROS 2 parameter YAML); default: config/<example>.yaml ("
                                    + ", ".join(f"config/{EXAMPLES[k].config} for {k}" for k in examples
                                                if EXAMPLES[k].config != f"{k}.yaml") + ")")
    p.add_argument("--runs", type=int, default=1000, help="number of runs (default 1000)")
    p.add_argument("--true-range", nargs="+", default=["0.5:2"], metavar="RANGE",
                   help="factor range of the true parameters (default 0.5:2)")
    p.add_argument("--initial-range", nargs="+", default=None, metavar="RANGE",
                   help="factor range of the initial estimates relative to the true values (default 0.25:4; "
                        "for bluerov2_heavy the default is 'datasheet': every run starts from the config's "
                        "initial_estimates, the Wu 2018 values)")
    p.add_argument("--duration", type=float, default=300.0, help="run length [s] (default 300)")
    p.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    p.add_argument("--out", required=True, help="output folder (resumed if it holds this campaign's parts)")
    p.add_argument("--sensors", default="ideal",
                   help=f"sensor profile: {', '.join(sorted(SENSOR_PROFILES))} (default ideal). All run in the "
                        "batch core; typical and harsh (docs/guides/sensors.md) sample the plant at every sensor "
                        "instant, which costs several times the ideal profile per run")
    p.add_argument("--set", nargs="+", default=[], metavar="DOTTED=VALUE",
                   help="any other setting, e.g. --set gains.k_u=[4.0] reference.omega=2")
    p.add_argument("--fault", action="append", type=fault_spec, metavar="SPEC",
                   help=FAULT_HELP + "; the same schedule in every run")
    p.add_argument("--scheduler", metavar="ADDRESS", help="use a running Dask cluster (tcp://HOST:8786) instead "
                                                          "of a local one")
    p.add_argument("--connect-timeout", type=float, default=CONNECT_TIMEOUT_S, metavar="SECONDS",
                   help=f"how long to try to reach --scheduler, its handshake and its workers' versions "
                        f"included (default {CONNECT_TIMEOUT_S:g} s)")
    p.add_argument("--no-worker-timeout", type=float, default=NO_WORKER_TIMEOUT_S, metavar="SECONDS",
                   help="stop the campaign (finished batches kept: rerun to resume) when the cluster has had no "
                        f"worker for this long (default {NO_WORKER_TIMEOUT_S:g} s)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the local cluster (default: the number of CPUs)")
    p.add_argument("--batch-size", type=int, default=None,
                   help=f"runs per batch (default: runs / workers, at most {MAX_DEFAULT_BATCH})")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--force", action="store_true",
                   help="start even when the campaign's estimate (time on the local workers, memory per worker, "
                        "disk) exceeds the machine or an hour of wall time")
    p.add_argument("--quiet", action="store_true", help="print only the path of campaign.json")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return p


# -- resume bookkeeping -------------------------------------------------------------------------


# -- the cluster --------------------------------------------------------------------------------


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        check_args(args)
        definition, base, _ = resolve(args)
        opened = None
        if Path(args.out, MANIFEST).exists():   # refuse a folder of another campaign before starting a cluster
            opened = open_campaign(Path(args.out), definition, args.batch_size)
        problem = budget_problem(args, estimate(args, definition, base))
    except (SettingsError, CampaignError, ValueError) as exc:
        parser.error(str(exc))
    if problem and not args.force:
        print(f"campaign: error: {problem}. Shorten it (--runs, --duration), or use --force to start anyway",
              file=sys.stderr)
        return 2
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    t0 = time.perf_counter()
    try:
        manifest, workers, ran = execute(args, definition, say, opened)
    except CampaignError as exc:
        print(f"campaign: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"campaign: interrupted; finished batches are kept in {args.out}, rerun the same command to resume",
              file=sys.stderr)
        return 130
    wall = time.perf_counter() - t0
    out = Path(args.out)
    try:
        cols = collect(out, manifest, definition)
    except CampaignError as exc:
        print(f"campaign: error: {exc}", file=sys.stderr)
        return 2
    summary = summarize(cols, definition, base.duration_s)
    summary.update({"base_settings_hash": settings_hash(base), "definition_hash": manifest["definition_hash"],
                    "batches": manifest["batches"], "batch_size": manifest["batch_size"], "workers": workers,
                    "batches_run_now": ran, "wall_time_s": wall, "package_version": __version__,
                    "worker_cpu_s": sum(manifest.get("batch_cpu_s", {}).values()),
                    "runs_file": str(out / "runs.parquet")})
    if ran == manifest["batches"] and wall > 0:
        summary["simulated_seconds_per_wall_second"] = definition["runs"] * base.duration_s / wall
        summary["runs_per_second"] = definition["runs"] / wall
    if single_run(definition["example"]):
        summary["runs_through"] = "single-run path in each Dask task (the batch core is scalar only)"
    if EXAMPLES[definition["example"]].summary == "thrusters_and_pose":   # every thruster's T̂ over the runs
        summary["bluerov2"] = summarize_extra(cols, base.duration_s, campaign_targets(definition))
    if not args.no_plots:
        summary["figures"] = {k: str(v) for k, v in plot(cols, definition, base.duration_s, out).items()}
    write_json(out / "campaign.json", summary)
    st = summary["settling_time"]

    def fmt(x):
        return "not reached" if x is None else f"{x:g} s"

    say(f"[campaign] {summary['stable_runs']}/{summary['runs']} stable; settling of every estimate within 5 % / 2 %: "
        f"median {fmt(st['5%']['median_s'])} / {fmt(st['2%']['median_s'])}, p95 {fmt(st['5%']['p95_s'])} / "
        f"{fmt(st['2%']['p95_s'])}; {wall:.1f} s wall")
    if "bluerov2" in summary:
        frac = summary["bluerov2"]["fraction_every_thruster_T_within_5pct_from"]
        say("[campaign] every thruster T̂ within 5 % from " + ", ".join(
            f"{k} s: {'n/a' if v is None else f'{100 * v:.0f} %'}" for k, v in frac.items()) + " of the runs")
    print(out / "campaign.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
