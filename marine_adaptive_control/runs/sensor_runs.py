"""Runs under a non-ideal sensor profile through the single-run path, one after another: the reference.

:func:`run_one` runs one run through :func:`.assembly.run` with the profile (the path ``reproduce
--from-campaign DIR --run K`` takes) and reduces it to the per-run values of
:func:`..core.batch.simulate_batch`. Campaigns run their sensor batches in the batch core
(:func:`.batch_runs.run_batch` with ``sensors=``), which equals :func:`run_one` run by run bit for bit
(``test/test_batch_sensors.py``); :func:`run_sensor_batch` is kept as the slow reference (the single-run
loop: 77× / 94× real time per CPU second for the ROV / ship with ``typical`` sensors, 600 s runs).

:func:`run_sensor_batch` returns the arrays of :func:`..core.batch.simulate_batch` with the same
definitions (``final``, ``settled``, ``rms_tracking_error`` of the true state, ``rms_tracking_error_measured``
(the controller's own tracking error, from the measurements), ``stable``, ``samples``, ``bound_time_s``,
``bound_longest_s``, ``saturated_fraction``). Numpy only.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import CoreError
from .analysis import summarize_log
from .assembly import run
from .vehicle_settings import resolve

#: ``bound_time_s`` counts from this time on (as :func:`..core.batch.simulate_batch`'s default).
BOUND_AFTER_S = 60.0


class _StepRecorder:
    """Wraps a controller's ``step`` to record, per sample, the estimates before the step and whether the
    command was clipped or rate-limited (``controller.saturated``); the numbers are not touched.
    """

    def __init__(self, controller):
        self.controller = controller
        self.estimates, self.saturated = [], []
        self._step = controller.step
        controller.step = self.step

    def step(self, *args, **kwargs):
        c = self.controller
        self.estimates.append(np.concatenate((c.theta_hat, c.T_hat)))
        out = self._step(*args, **kwargs)
        self.saturated.append(bool(np.any(c.saturated)))
        return out


def longest_stay(mask) -> int:
    """Length of the longest unbroken run of True in the bool array ``mask`` (0 if none)."""
    edges = np.diff(np.concatenate(([0], np.asarray(mask, np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return int(np.max(ends - starts)) if starts.size else 0


def run_one(settings, sensors: str, tolerances, estimator=None) -> dict:
    """One run of the single-run path under ``sensors``; a dict of the per-run values (see module doc).
    ``estimator``: as :func:`.assembly.run`'s (the profile's estimator, replaced or changed).
    """
    r = resolve(settings)
    names = list(r.vehicle.estimate_names)
    truth = np.array([r.true_values[n] for n in names])
    h = r.settings.sample_time
    steps = round(r.settings.duration_s / h)
    rec = []
    try:
        log = run(r, sensors=sensors, controller_hook=lambda c: rec.append(_StepRecorder(c)), estimator=estimator)
        failed = False
    except (CoreError, ArithmeticError, ValueError):
        if not rec:                                        # refused before the loop: bad settings
            raise
        log, failed = None, True                           # the law refused mid-run (non-finite): unstable
    recorder = rec[0]
    est = np.array(recorder.estimates).reshape(-1, len(names))
    samples = len(recorder.saturated)
    summary = summarize_log(r, log) if log is not None else None
    stable = (not failed) and summary["stable"] and len(log) == steps + 1
    b = recorder.controller.bounds
    lower = np.concatenate((b.theta_lower, b.T_lower))
    upper = np.concatenate((b.theta_upper, b.T_upper))
    k = np.arange(len(est))
    on_bound = ((est <= lower) | (est >= upper)).any(axis=1) & (k * h >= BOUND_AFTER_S)
    settled = []
    dev = np.abs(est - truth)
    for tol in tolerances:
        bad = np.flatnonzero((dev > tol * np.abs(truth)).any(axis=1))
        last = bad[-1] if bad.size else -1
        settled.append(np.nan if (not stable or last == steps) else (last + 1) * h)
    nan = float("nan")
    return {"final": est[-1] if len(est) else np.full(len(names), nan),
            "settled": settled,
            "rms_tracking_error": summary["rms_tracking_error_true"] if stable else nan,
            "rms_tracking_error_measured": summary["rms_tracking_error"] if stable else nan,
            "stable": stable, "samples": samples,
            "bound_time_s": int(on_bound.sum()) * h, "bound_longest_s": longest_stay(on_bound) * h,
            "saturated_fraction": (sum(recorder.saturated) / samples) if samples else nan}


def run_sensor_batch(settings_list, sensors: str, tolerances) -> dict:
    """Run each settings under ``sensors`` alone; per-run arrays as :func:`..core.batch.simulate_batch`'s."""
    rows = [run_one(s, sensors, tolerances) for s in settings_list]
    return {"final": np.array([r["final"] for r in rows], float),
            "settled": np.array([r["settled"] for r in rows], float).reshape(len(rows), len(tolerances)),
            **{key: np.array([r[key] for r in rows], dtype)
               for key, dtype in (("rms_tracking_error", float), ("rms_tracking_error_measured", float),
                                  ("stable", bool), ("samples", np.int64), ("bound_time_s", float),
                                  ("bound_longest_s", float),
                                  ("saturated_fraction", float))}}
