"""The ``bluerov2_heavy`` run of the main job, reported from its MCAP log (no rclpy).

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
from pathlib import Path

import numpy as np

from ..runs import bluerov2_example as ex
from ..runs.example_registry import EXAMPLES
from ..runs.settings import RunSettings, SettingsError, from_mapping, read_parameter_file
from .log_report import STATE_TOPIC, LogReportError, _clean, load_log, log_section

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
