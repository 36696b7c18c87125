"""Run budgets: what a run or a campaign will cost (time, memory, disk) before it starts, and whether it fits.

``reproduce`` estimates a long run by timing a few hundred samples of the real loop
(:func:`estimate_calibrated`) and refuses one that does not fit the machine's free memory and disk or would
take longer than :data:`MAX_UNATTENDED_S` (:func:`budget_problem`, :func:`budget_gate`); ``campaign`` and
``tune`` use the same limits (:mod:`..campaigns.campaign_cluster`).
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..core.runner import log_shapes
from ..vehicles import make_vehicle
from .assembly import run
from .settings import SettingsError

#: Runs shorter than this many samples start at once (a few seconds at most): no estimate.
BUDGET_MIN_SAMPLES = 100_000


#: Samples of the real loop timed to estimate the cost of one step.
CALIBRATION_SAMPLES = 300


#: Longest run started without --force, s of wall time (estimated).
MAX_UNATTENDED_S = 3600.0


#: Share of the available memory a run may plan to use.
MEMORY_SHARE = 0.5


#: What the interpreter, numpy and the summary take besides the logs, bytes (measured: 40 MB).
BASE_MEMORY_BYTES = 100 * 2**20


#: Memory per byte of the two logs (adaptive and baseline, held to the end), without and with the
#: figures, which draw every sample. Measured on rov_speed at 200 001 samples: 1.1 and 2.9.
LOG_COPIES = {False: 2.0, True: 4.0}


#: Figures and summary.json, bytes (a few PNGs of fixed size).
DISK_BYTES = 10 * 2**20


def available_memory() -> int:
    """Bytes of memory available to a new process: MemAvailable of /proc/meminfo, else free pages."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def estimate_run(settings, plots: bool) -> dict:
    """Time [s], memory and disk [bytes] of ``reproduce`` for ``settings``, before it starts.

    Memory = the two logs (``samples`` rows of ``row_bytes``, :func:`~.core.runner.log_shapes`) times
    :data:`LOG_COPIES` + :data:`BASE_MEMORY_BYTES`; time = 2 runs x samples x the cost of one step,
    timed on the real loop (runs of :data:`CALIBRATION_SAMPLES` and a tenth of it: their difference
    leaves out the set-up).
    """
    veh = make_vehicle(settings.vehicle)
    h = 1.0 / settings.sample_rate_hz
    samples = int(round(settings.duration_s / h)) + 1
    row_bytes = 8 * sum(int(np.prod(shape)) for shape in log_shapes(veh.n, veh.p, veh.regressor.q).values())
    return estimate_calibrated(lambda n: run(settings.replace(duration_s=n * h)), samples, runs=2, plots=plots,
                               row_bytes=row_bytes)


def log_row_bytes(log) -> int:
    """Bytes per sample of a run's log (a :class:`~.core.runner.SampleLog`, or a mapping of per-sample arrays)."""
    shapes = getattr(log, "shapes", None)
    if shapes is not None:
        return 8 * sum(int(np.prod(shape)) for shape in shapes.values())
    rows = [np.asarray(v) for v in dict(log).values()]
    n = max((len(a) for a in rows if a.ndim), default=1)
    return int(sum(a.nbytes for a in rows if a.ndim and len(a) == n) // max(n, 1))


def estimate_calibrated(run_samples, samples: int, runs: int, plots: bool, disk_logs: int = 0,
                        row_bytes=None) -> dict:
    """Time [s], memory and disk [bytes] of ``runs`` runs of ``samples`` samples each, before they start:
    ``run_samples(n)`` runs ``n`` samples of the real loop and returns its log, which gives the cost of one
    step (runs of :data:`CALIBRATION_SAMPLES` and a tenth of it: their difference leaves out the set-up) and
    the log's bytes per sample (unless ``row_bytes`` gives them). Memory = the ``runs`` logs (held to the end)
    times :data:`LOG_COPIES` + :data:`BASE_MEMORY_BYTES`; disk = :data:`DISK_BYTES` + ``disk_logs`` logs written
    whole.
    """
    cost, log = [], None
    for n in (CALIBRATION_SAMPLES // 10, CALIBRATION_SAMPLES):   # the difference cancels the set-up
        t0 = time.process_time()   # CPU time: the wall clock of a busy machine would exaggerate it
        log = run_samples(n)
        cost.append(time.process_time() - t0)
    step_s = max(cost[1] - cost[0], cost[1] / 10) / (CALIBRATION_SAMPLES - CALIBRATION_SAMPLES // 10)
    row_bytes = log_row_bytes(log) if row_bytes is None else row_bytes
    return {
        "samples": samples, "runs": runs, "row_bytes": row_bytes, "step_s": step_s,
        "time_s": runs * samples * step_s,
        "memory_bytes": int(runs * samples * row_bytes * LOG_COPIES[bool(plots)] + BASE_MEMORY_BYTES),
        "disk_bytes": DISK_BYTES + disk_logs * samples * row_bytes,
    }


def budget_gate(samples: int, make_estimate, out_dir: Path, force: bool, say):
    """Estimate a run of ``samples`` samples (``make_estimate()``, :func:`estimate_run`-like) unless it is
    shorter than :data:`BUDGET_MIN_SAMPLES`, and refuse it when it does not fit (:func:`budget_problem`) unless
    ``force``. Returns None to go on, or the exit status (2) after saying why on stderr in one line.
    """
    if samples < BUDGET_MIN_SAMPLES:
        return None
    try:
        estimate = make_estimate()
    except (SettingsError, ValueError, ArithmeticError) as exc:
        print(f"reproduce: error: {exc}", file=sys.stderr)
        return 2
    problem = budget_problem(estimate, out_dir)
    if problem is not None and not force:
        print(f"reproduce: refused: {problem}. Shorten --duration, or start it anyway with --force.",
              file=sys.stderr)
        return 2
    say(f"[reproduce] estimate: {estimate['time_s']:.0f} s, {estimate['memory_bytes'] / 2**20:.0f} MiB"
        + (f" (--force: {problem})" if problem else ""))
    return None


def estimate_pose_runs(settings, plots: bool, sensors="ideal") -> dict:
    """:func:`estimate_calibrated` for ``reproduce`` of a ``thrusters_and_pose`` example: three runs (adaptive,
    known-parameter, PID) under sensor profile ``sensors``, their logs held to the end, the PID log written to MCAP.
    """
    h = 1.0 / settings.sample_rate_hz
    samples = int(round(settings.duration_s / h)) + 1
    return estimate_calibrated(lambda n: run(settings.replace(duration_s=n * h), "theorem", sensors=sensors),
                               samples, runs=3, plots=plots, disk_logs=1)


def budget_problem(estimate: dict, out_dir: Path):
    """Why the estimated run does not fit this machine (memory, disk) or is too long, else None."""
    gib = 2**30
    free_mem = available_memory()
    free_disk = shutil.disk_usage(out_dir).free
    e = estimate
    said = (f"{e['samples']:,} samples x {e.get('runs', 2)} runs: about {e['time_s'] / 3600:.1f} h "
            f"({e['step_s'] * 1e6:.0f} us CPU per step, measured), {e['memory_bytes'] / gib:.1f} GiB of memory "
            f"({e['row_bytes']} B per sample per log), {e['disk_bytes'] / 2**20:.0f} MiB on disk")
    if e["memory_bytes"] > MEMORY_SHARE * free_mem:
        return f"the run does not fit in memory: {said}; {free_mem / gib:.1f} GiB available"
    if e["disk_bytes"] > free_disk:
        return f"the run does not fit on disk: {said}; {free_disk / 2**20:.0f} MiB free in {out_dir}"
    if e["time_s"] > MAX_UNATTENDED_S:
        return f"the run would take longer than {MAX_UNATTENDED_S / 3600:g} h: {said}"
    return None


def prepare_out_dir(out: str, example: str) -> Path:
    """``<out>/<example>``, created and checked writable; SettingsError with the reason otherwise."""
    root = Path(out)
    if root.exists() and not root.is_dir():
        raise SettingsError(f"--out {out}: is not a directory")
    out_dir = root / example
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out_dir):
            pass
    except OSError as exc:
        raise SettingsError(f"--out {out}: cannot write to {out_dir} ({exc.strerror or exc})") from None
    return out_dir
