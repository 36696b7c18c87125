"""The single-run checks a gain set must pass to ship: what the shipped gains' tests ask of them.

``tune`` runs these on every trial (an Optuna constraint, ``shipping_checks``) and chooses only a gain set
that passes all of them, so the config file it writes can be shipped as is. Each check mirrors a test
that pins the shipped gains' behaviour (the test keeps its own copy of the numbers, so a change here
cannot loosen it):

- ``paper_example`` (``test_closed_loop.py::test_paper_example_meets_target``, the campaign targets' "the default
  examples keep what they have now"): the config's own plant and start, noise-free: stable, every estimate
  within 2 % from t ≤ 50 s on and within 1 % by the end, the tracking error and ũ of the second half below
  5 % of their peak in the first 30 s, the adaptive law better than the Remark 2/3 baseline.
- ``halved_plant`` (``test_reproduce_cli.py::test_writes_summary_and_figures``): m, d and T halved, the start
  halved again (T̂ at 40 %), 80 s: 2 % settling before 50 s, RMS tracking and actuator errors below 0.01.
- ``typical_other_plant`` (``test_closed_loop_sensors.py``): ``typical`` sensors, seed 1, 400 s, on
  another plant and start: every estimate within 5 % of the truth from 200 s on, their means within 1 %,
  the true tracking error's RMS within 1.5 x the sensor's σ.
- ``far_start`` (``test_estimation.py::test_far_start_above_the_truth_no_longer_locks_t_hat_at_its_bound``,
  the campaign targets' start above the truth): the ship from m̂, d̂, T̂ = 10, 3, 3, noise-free, with each
  rate-saturation test of the anti-windup (the observed one, the T̂-predicted one, with and without the
  sampled-loop margin): every estimate within 2 % by 50 s. No case for the ROV (passes).

Each check returns a list of failure messages ([] = passed). Runs the single-run path
(:func:`~..runs.assembly.run`), a few CPU seconds per gain set.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from marine_sim.sensors import TYPICAL

from ..core.runner import simulate
from ..runs.analysis import summarize, summarize_log
from ..runs.assembly import make_controller, make_plant, make_schedule, run, settings_estimator
from ..runs.example_registry import get as get_example
from ..runs.settings import config_dir, from_mapping, load_yaml, to_mapping
from ..vehicles import make_vehicle

#: Paper example: the 2 % settling time bound [s], the 1 % check at the end, the decay bound of the
#: second half against the first :data:`EARLY_S` seconds.
PAPER_2PCT_BY_S = 50.0
FINAL_WITHIN = 0.01
DECAY = 0.05
EARLY_S = 30.0
#: Halved plant (``reproduce --true ... --initial ... --duration 80``; the plant and start: the example's registry
#: entry, ``shipping_plants.halved``).
HALVED_DURATION_S = 80.0
HALVED_2PCT_BEFORE_S = 50.0
HALVED_MAX_RMS = 0.01
#: Typical sensors on another plant and start (true, initial, max deviation, the noisy quantity: the example's
#: registry entry, ``shipping_plants.typical``).
TYPICAL_SEED = 1
TYPICAL_DURATION_S = 400.0
TYPICAL_FROM_S = 200.0
TYPICAL_MEAN_WITHIN = 0.01
TYPICAL_RMS_SIGMAS = 1.5

#: Far start above the truth (the initial estimates: the example's registry entry, ``shipping_plants.far_start``),
#: the 2 % settling bound [s], and the (rate-saturation test, sampled-loop margin kept) variants that must all meet it.
FAR_START_2PCT_BY_S = 50.0
FAR_START_VARIANTS = (("observed", False), ("predicted", False), ("predicted", True))

CHECKS = ("paper_example", "halved_plant", "typical_other_plant", "far_start")


def with_gains(settings, gains):
    """``settings`` with the gains mapping ``gains`` ({k, k_u, gamma, alpha, lam}); None keeps them."""
    if gains is None:
        return settings
    data = to_mapping(settings)
    data["gains"] = dict(data["gains"], **gains)
    return from_mapping(data)


def paper_example(settings):
    summary, log, _ = summarize(settings)
    if not (summary["stable"] and summary["completed"]):
        return ["paper example: not stable"]
    fails = []
    st = summary["settling_time_s"]
    if st["2%"] is None or st["2%"] > PAPER_2PCT_BY_S:
        fails.append(f"paper example: 2 % settling {st['2%']} s > {PAPER_2PCT_BY_S:g} s")
    if st["1%"] is None:
        fails.append("paper example: never within 1 %")
    for name, val in summary["final_estimates"].items():
        if not abs(val / summary["true_values"][name] - 1.0) < FINAL_WITHIN:
            fails.append(f"paper example: final {name} {val:.4g} not within 1 %")
    t = log["t"]
    late, early = t > settings.duration_s / 2, t < EARLY_S
    err = np.abs(log["eta_tilde"] if settings.mode == "position" else log["error"])[:, 0]
    for label, x in (("tracking error", err), ("u_tilde", np.abs(log["u_tilde"]))):
        ratio = x[late].max() / x[early].max()
        if not ratio < DECAY:
            fails.append(f"paper example: {label} of the second half {100 * ratio:.1f} % of its early peak")
    if not summary["baseline"]["rms_tracking_error"] > summary["rms_tracking_error"]:
        fails.append("paper example: not better than the baseline")
    return fails


def halved_plant(settings, example):
    true, init = get_example(example).shipping_plants.halved
    s = settings.replace(duration_s=HALVED_DURATION_S, true_values={**settings.true_values, **true},
                         initial_estimates={**settings.initial_estimates, **init})
    summary, _, _ = summarize(s)
    st = summary["settling_time_s"]["2%"]
    fails = [] if summary["stable"] else ["halved plant: not stable"]
    if st is None or not st < HALVED_2PCT_BEFORE_S:
        fails.append(f"halved plant: 2 % settling {st} s, not before {HALVED_2PCT_BEFORE_S:g} s")
    for key in ("rms_tracking_error", "rms_actuator_error"):
        if not 0 < summary[key] < HALVED_MAX_RMS:
            fails.append(f"halved plant: {key} {summary[key]:.3g}")
    return fails


def typical_other_plant(settings, example, estimator=None):
    true, init, max_dev, noise_q = get_example(example).shipping_plants.typical
    s = settings.replace(duration_s=TYPICAL_DURATION_S, seed=TYPICAL_SEED,
                         true_values={**settings.true_values, **true},
                         initial_estimates={**settings.initial_estimates, **init})
    log = run(s, sensors="typical", estimator=estimator)
    summary = summarize_log(s, log)
    if not (summary["stable"] and summary["completed"]):
        return ["typical, other plant: not stable"]
    veh = make_vehicle(s.vehicle)
    names = list(veh.parameter_names) + list(veh.time_constant_names)
    est = np.concatenate([log["theta_hat"], log["T_hat"]], axis=1)
    rel = est / np.array([true[n] for n in names]) - 1.0
    late = log["t"] >= TYPICAL_FROM_S
    fails = []
    dev, mean = np.abs(rel[late]).max(axis=0), np.abs(rel[late].mean(axis=0))
    if not dev.max() <= max_dev:
        fails.append("typical, other plant: max deviation from 200 s "
                     + ", ".join(f"{n} {100 * x:.2f} %" for n, x in zip(names, dev)))
    if not mean.max() <= TYPICAL_MEAN_WITHIN:
        fails.append("typical, other plant: mean deviation from 200 s "
                     + ", ".join(f"{n} {100 * x:.2f} %" for n, x in zip(names, mean)))
    sigma = TYPICAL[s.vehicle][noise_q][1]
    if not summary["rms_tracking_error_true"] <= TYPICAL_RMS_SIGMAS * sigma:
        fails.append(f"typical, other plant: true RMS tracking error {summary['rms_tracking_error_true']:.3g} > "
                     f"{TYPICAL_RMS_SIGMAS:g} sigma")
    return fails


def far_start(settings, example):
    far = get_example(example).shipping_plants.far_start
    if far is None:
        return []
    s = settings.replace(initial_estimates={**settings.initial_estimates, **far})
    fails = []
    for test, margin in FAR_START_VARIANTS:
        base = settings_estimator(s)
        ctrl = make_controller(s, config=replace(base, rate_saturation=test,
                                                 time_constant_margin=base.time_constant_margin if margin else None))
        summary = summarize_log(s, simulate(make_plant(s), ctrl, make_schedule(s), s.duration_s))
        st = summary["settling_time_s"]["2%"]
        if not (summary["stable"] and st is not None and st <= FAR_START_2PCT_BY_S):
            fails.append(f"far start ({test} rate test{', margin' if margin else ''}): 2 % settling {st} s > "
                         f"{FAR_START_2PCT_BY_S:g} s")
    return fails


def check_runs(settings, example, names=CHECKS):
    """The single runs the checks ``names`` make for the example's config ``settings``, before they run:
    [(check, runs, duration [s], sensor profile)] (for ``tune``'s budget). As the checks above: the paper
    example and the halved plant each run the adaptive law and the baseline (:func:`~..runs.analysis.summarize`),
    the real-sensor check one run, the far start one run per variant (the ship only).
    """
    out = []
    for name in names:
        if name == "paper_example":
            out.append((name, 2, settings.duration_s, "ideal"))
        elif name == "halved_plant":
            out.append((name, 2, HALVED_DURATION_S, "ideal"))
        elif name == "typical_other_plant":
            out.append((name, 1, TYPICAL_DURATION_S, "typical"))
        elif name == "far_start" and get_example(example).shipping_plants.far_start is not None:
            out.append((name, len(FAR_START_VARIANTS), settings.duration_s, "ideal"))
    return out


def run_checks(example, gains=None, config=None, names=CHECKS, estimator=None):
    """{check: [failure messages]} of the checks ``names`` (default all :data:`CHECKS`) for ``gains`` on the
    example's config (default ``config/<example>.yaml``); every list empty = shippable. ``estimator``: the
    real-sensor check's estimator changed or replaced (as :func:`..runs.assembly.run`'s).
    """
    s = with_gains(load_yaml(config or config_dir() / f"{example}.yaml"), gains)
    run = {"paper_example": lambda: paper_example(s), "halved_plant": lambda: halved_plant(s, example),
           "typical_other_plant": lambda: typical_other_plant(s, example, estimator),
           "far_start": lambda: far_start(s, example)}
    unknown = set(names) - set(run)
    if unknown:
        raise ValueError(f"shipping checks: unknown {sorted(unknown)}; known: {list(CHECKS)}")
    return {name: run[name]() for name in names}
