"""Running a campaign on Dask: the task a worker runs, the campaign's options and cost, the cluster.

A campaign's runs are split into batches (:func:`default_batch_size`) and sent to Dask (``dask.distributed``):
a local cluster of ``workers`` processes by default, or the cluster at a scheduler's address, probed first
(:func:`probe_scheduler`) and bounded in time (:func:`connect`). Each worker runs :func:`run_campaign_batch`:
a batch of the batch core (:mod:`..runs.batch_runs`), or for an example whose campaign takes the single-run
path (its registry entry's ``campaign``) the runs one after another through that path. Finished batches are
recorded in the campaign's folder as they come (:mod:`.campaign_store`); a cluster left with no worker stops the
campaign resumably (:func:`completed`). :func:`estimate` and :func:`budget_problem` give and judge its cost before it
starts, with the run budget's limits (:mod:`..runs.run_budget`).

The functions that take ``args`` read the options of ``campaign``'s command line from it (an
:class:`argparse.Namespace`, or any object with those attributes: ``tune`` passes one per sensor profile):
``example``, ``config``, ``set``, ``duration``, ``runs``, ``true_range``, ``initial_range``, ``seed``, ``sensors``,
``out``, ``scheduler``, ``workers``, ``batch_size``, ``connect_timeout``, ``no_worker_timeout``. Dask is
imported only where a cluster is started or waited on.
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import os
import shutil
import socket
import struct
import threading
import time
from pathlib import Path

import numpy as np

from .. import __version__
from ..runs.assembly import make_plant
from ..runs.batch_runs import check_batchable, check_batchable_vehicle, run_batch
from ..runs.example_registry import EXAMPLES
from ..runs.overrides import apply_faults, apply_sets
from ..runs.run_budget import BASE_MEMORY_BYTES, MAX_UNATTENDED_S, MEMORY_SHARE, available_memory
from ..runs.settings import SettingsError, from_mapping, load_yaml, to_mapping
from .campaign_draws import settings_hash
from .campaign_report import SETTLED
from .campaign_space import make_definition, run_settings
from .campaign_store import MANIFEST, CampaignError, batch_runs, open_campaign, record_batch
from .single_run_campaign import batch_columns

MAX_DEFAULT_BATCH = 500          # runs per batch when --batch-size is not given


#: CPU seconds per run-sample of the batch core on one worker; bench/campaign_throughput.py measured
#: ≈ 4 µs (rov_speed, 500 runs × 300 s in 6.1 s wall on a loaded machine); 10 µs leaves room for load.
BATCH_SAMPLE_S = 1e-5


#: The same with a sensor profile: every hold interval is split at the sensor instants (ROV typical: 10 plant
#: integrations per sample instead of 1); measured 44 µs (200 runs per batch) and 64 µs (100 runs) at load ≈ 25.
SENSOR_BATCH_SAMPLE_S = 1e-4


#: The same for bluerov2_heavy, whose runs take the single-run path: measured 0.8 ms CPU per sample (100 Hz,
#: 2 RK4 substeps; bench/campaign_6dof_throughput.py) on a loaded machine; 1.5 ms leaves room for load.
SINGLE_6DOF_SAMPLE_S = 1.5e-3


#: Bytes per sample of one single-run log of bluerov2_heavy (≈ 150 float64 per sample, kept until the run's
#: row is computed), with the copies the summary makes.
SINGLE_6DOF_LOG_BYTES = 3 * 150 * 8


#: Runs per batch by default for bluerov2_heavy: a run costs seconds whatever the batch, so small batches
#: lose nothing and keep progress, load balance and resume fine-grained.
MAX_DEFAULT_BATCH_6DOF = 4


#: Bytes per run-sample a batch holds: two float64 error arrays over the second half of the run.
BATCH_ROW_BYTES = 8


#: Bytes per run of runs.parquet and its batch parts (≈ 40 numeric columns, twice), and the figures.
ROW_DISK_BYTES, FIGURE_DISK_BYTES = 1024, 10 * 2**20


#: Bytes per run the client process holds: the merged table and its columns as Python lists (≈ 40 numbers,
#: each a float object and a list slot), with a margin.
CLIENT_BYTES_PER_RUN = 4096


CONNECT_TIMEOUT_S = 10.0


#: How long a campaign waits with no worker alive in the cluster before it stops (resumably), s.
NO_WORKER_TIMEOUT_S = 60.0


#: How often the campaign looks at the cluster's workers while it waits for batches, s.
WORKER_POLL_S = 1.0


#: Largest handshake a Dask scheduler sends (a few hundred bytes: its protocol version and compression).
HANDSHAKE_MAX_BYTES = 2**20


def single_run(example) -> bool:
    """Whether a campaign of ``example`` runs its runs one after another through the single-run path."""
    return EXAMPLES[example].campaign == "single_run"


def run_campaign_batch(definition: dict, runs: list) -> dict:
    """Run the given run indices of a campaign as one batch.

    Returns ``{"columns": name → list (the table rows of these runs), "worker": "host:pid", "cpu_s": CPU
    seconds the worker spent on the batch}``.
    """
    cpu0 = time.process_time()
    if single_run(definition["example"]):      # 6 DOF: the single-run path, run after run
        cols = batch_columns(definition, runs)
        return {"columns": cols, "worker": f"{socket.gethostname()}:{os.getpid()}",
                "cpu_s": time.process_time() - cpu0}
    settings = [run_settings(definition, k) for k in runs]
    res = run_batch(settings, sensors=definition.get("sensors", "ideal"))
    names = definition["parameters"]
    cols = {"run": list(runs), "seed": [s.seed for s in settings]}
    for n in names:
        cols[f"true.{n}"] = [s.true_values[n] for s in settings]
    for n in names:
        cols[f"initial.{n}"] = [s.initial_estimates[n] for s in settings]
    for j, n in enumerate(names):
        cols[f"final.{n}"] = res["final"][:, j].tolist()
    for j, (col, _, _) in enumerate(SETTLED):
        cols[col] = [None if math.isnan(x) else x for x in res["settled"][:, j].tolist()]
    cols["rms_tracking_error"] = [None if math.isnan(x) else x for x in res["rms_tracking_error"].tolist()]
    cols["stable"] = res["stable"].tolist()
    cols["settings_hash"] = [settings_hash(s) for s in settings]
    cols["settled_10"] = cols.pop("settled_10")                      # extra columns after the issue's
    cols["bound_time_s"] = res["bound_time_s"].tolist()
    cols["saturated_fraction"] = res["saturated_fraction"].tolist()
    cols["rms_tracking_error_measured"] = [None if math.isnan(x) else x
                                           for x in np.asarray(res["rms_tracking_error_measured"], float).tolist()]
    cols["bound_longest_s"] = res["bound_longest_s"].tolist()       # longest single stay on a bound after 60 s
    return {"columns": cols, "worker": f"{socket.gethostname()}:{os.getpid()}", "cpu_s": time.process_time() - cpu0}


def resolve(args, stream="evaluation"):
    """(definition, base settings, config path) from the arguments; :class:`SettingsError` for anything wrong."""
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise SettingsError(f"--duration: need a positive number of seconds, got {args.duration:g}")
    path = Path(args.config) if args.config else EXAMPLES[args.example].config_path()
    data = to_mapping(load_yaml(path))
    apply_sets(data, args.set)
    apply_faults(data, getattr(args, "fault", None))
    if EXAMPLES[args.example].campaign == "batch":
        check_batchable_vehicle(data.get("vehicle"))   # before the settings: a damping form's names differ
    data["duration_s"] = args.duration
    base = from_mapping(data)
    if base.example != args.example:
        raise SettingsError(f"{path}: holds example {base.example!r}, not {args.example!r}")
    if EXAMPLES[args.example].campaign == "batch":
        check_batchable(base)
    if base.faults.events:     # a fault the vehicle's plant does not model: refused before any batch runs
        try:
            make_plant(base)
        except ValueError as exc:
            raise SettingsError(f"--fault: {exc}") from None
    definition = make_definition(args.example, base, runs=args.runs, true_range=args.true_range,
                                 initial_range=args.initial_range, seed=args.seed, sensors=args.sensors,
                                 stream=stream)
    return definition, base, path


def estimate(args, definition, base) -> dict:
    """Wall time [s] on the local workers, memory per worker and disk [bytes] of a campaign, before it starts.

    The batch core costs :data:`BATCH_SAMPLE_S` per run-sample (:data:`SENSOR_BATCH_SAMPLE_S` with a sensor
    profile) and keeps no per-sample logs, only the true and the measured tracking errors over the second
    half of each run of a batch (:data:`BATCH_ROW_BYTES` per run-sample). With ``--scheduler`` the
    cluster's size is not known before connecting: the time is given for one worker and not checked.
    """
    h = 1.0 / base.sample_rate_hz
    samples = int(round(base.duration_s / h)) + 1
    runs = definition["runs"]
    workers = 1 if args.scheduler else (args.workers or os.cpu_count() or 1)
    if single_run(definition["example"]):    # one run's log at a time
        step_s = SINGLE_6DOF_SAMPLE_S
        memory = BASE_MEMORY_BYTES + samples * SINGLE_6DOF_LOG_BYTES
    else:
        step_s = BATCH_SAMPLE_S if definition["sensors"] == "ideal" else SENSOR_BATCH_SAMPLE_S
        batch = args.batch_size or default_batch_size(definition, workers)
        memory = BASE_MEMORY_BYTES + min(batch, runs) * samples * BATCH_ROW_BYTES
    return {"runs": runs, "samples_per_run": samples, "workers": workers, "step_s": step_s,
            "time_s": runs * samples * step_s / workers, "memory_per_worker_bytes": int(memory),
            "client_memory_bytes": BASE_MEMORY_BYTES + runs * CLIENT_BYTES_PER_RUN,
            "disk_bytes": runs * ROW_DISK_BYTES + FIGURE_DISK_BYTES}


def default_batch_size(definition, workers) -> int:
    """Runs per batch without ``--batch-size``: runs / workers, at most :data:`MAX_DEFAULT_BATCH`; for a
    single-run-path example (bluerov2_heavy) a quarter of that, at most :data:`MAX_DEFAULT_BATCH_6DOF`.
    """
    runs = definition["runs"]
    if single_run(definition["example"]):
        return max(1, min(MAX_DEFAULT_BATCH_6DOF, math.ceil(runs / (4 * workers))))
    return min(MAX_DEFAULT_BATCH, math.ceil(runs / workers))


def budget_problem(args, est: dict, what="the campaign"):
    """Why the estimated campaign (or ``what``: e.g. tune's study of campaigns) does not fit (memory, disk) or
    is too long for an unattended run, else None.
    """
    gib = 2**30
    out = Path(args.out)
    probe = out if out.exists() else out.parent if str(out.parent) else Path(".")
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    free_disk = shutil.disk_usage(probe).free
    said = (f"{est['runs']:,} runs x {est['samples_per_run']:,} samples: about {est['time_s'] / 3600:.1f} h on "
            f"{est['workers']} worker(s) ({est['step_s'] * 1e6:.1f} us CPU per run-sample), "
            f"{est['memory_per_worker_bytes'] / gib:.2f} GiB per worker, {est['disk_bytes'] / 2**20:.0f} MiB on disk")
    client = est.get("client_memory_bytes", 0)
    memory = client + (0 if args.scheduler else est["memory_per_worker_bytes"] * est["workers"])
    free_mem = available_memory()
    if memory > MEMORY_SHARE * free_mem:
        return (f"{what} does not fit in memory: {said}, {client / gib:.2f} GiB in this process; "
                f"{free_mem / gib:.1f} GiB available")
    if est["disk_bytes"] > free_disk:
        return f"{what} does not fit on disk: {said}; {free_disk / 2**20:.0f} MiB free under {probe}"
    if not args.scheduler and est["time_s"] > MAX_UNATTENDED_S:
        return f"{what} would take longer than {MAX_UNATTENDED_S / 3600:g} h: {said}"
    return None


def check_args(args):
    if args.workers is not None and args.workers < 1:
        raise SettingsError(f"--workers: need at least 1, got {args.workers}")
    if args.batch_size is not None and args.batch_size < 1:
        raise SettingsError(f"--batch-size: need at least 1, got {args.batch_size}")
    if not (math.isfinite(args.connect_timeout) and args.connect_timeout > 0):
        raise SettingsError(f"--connect-timeout: need a positive number of seconds, got {args.connect_timeout:g}")
    if args.scheduler is not None and args.workers is not None:
        raise SettingsError("--workers sets the size of the local cluster; with --scheduler the cluster's own "
                            "workers are used")
    if not (math.isfinite(args.no_worker_timeout) and args.no_worker_timeout > 0):
        raise SettingsError(f"--no-worker-timeout: need a positive number of seconds, got {args.no_worker_timeout:g}")
    if args.scheduler is not None:
        scheduler_host_port(args.scheduler)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise SettingsError(f"--out {out}: exists and is not a folder")


def scheduler_host_port(address):
    """(host, port) of a ``--scheduler`` address, ``tcp://HOST:PORT`` or ``HOST:PORT``; a
    :class:`SettingsError` for any other scheme or form.
    """
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme != "tcp":
        raise SettingsError(f"--scheduler {address!r}: only tcp:// addresses are supported (expected "
                            f"tcp://HOST:PORT or HOST:PORT), not {scheme}://")
    host, sep, port = rest.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host or "/" in rest or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise SettingsError(f"--scheduler: expected tcp://HOST:PORT (a port 1 to 65535), got {address!r}")
    return host, int(port)


def _worker_version():
    # Runs on the worker: Dask pickles this function by reference, so ``__version__`` is the worker's own.
    return __version__


def check_workers(client):
    """A clear :class:`CampaignError` if a worker of the cluster lacks this package or has another version."""
    try:
        versions = client.run(_worker_version, on_error="return")
    except Exception as exc:  # noqa: BLE001 - any failure to ask the workers is reported as such
        raise CampaignError(f"cannot query the cluster's workers: {exc}") from None
    bad = {w: (repr(v) if isinstance(v, Exception) else v) for w, v in versions.items() if v != __version__}
    if bad:
        client.close()
        raise CampaignError(f"workers without marine_adaptive_control {__version__}: {bad}; install the same "
                            "version on every worker host")


def _recv_exactly(sock, n, deadline, what):
    data = bytearray()
    while len(data) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError(what)
        sock.settimeout(left)
        chunk = sock.recv(min(n - len(data), 65536))
        if not chunk:
            raise ConnectionError(f"the connection was closed during {what}")
        data += chunk
    return bytes(data)


def probe_scheduler(address, timeout):
    """Check, within ``timeout`` seconds in all, that ``address`` answers as a Dask scheduler does: it accepts
    a TCP connection and sends its handshake at once (a length-prefixed message of frames, at most
    :data:`HANDSHAKE_MAX_BYTES`). A :class:`CampaignError` saying what did not come, before the Dask client
    (which would wait without bound on a silent server, or allocate what a junk length prefix says) is used.
    """
    try:
        host, port = scheduler_host_port(address)
    except SettingsError as exc:
        raise CampaignError(str(exc)) from None
    deadline = time.monotonic() + timeout
    say = f"the Dask scheduler at {address}"
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except OSError as exc:
        raise CampaignError(f"cannot reach {say}: {exc.strerror or exc}") from None
    step = "its handshake"
    try:
        with sock:
            (total,) = struct.unpack("<Q", _recv_exactly(sock, 8, deadline, step))
            if total > HANDSHAKE_MAX_BYTES or total < 8:
                raise ValueError(f"a handshake of {total:,} bytes (a Dask scheduler sends a few hundred)")
            body = _recv_exactly(sock, total, deadline, step)
            (n_frames,) = struct.unpack_from("<Q", body)
            if 8 * (1 + n_frames) > total:
                raise ValueError(f"{n_frames:,} frames in a {total:,}-byte handshake")
            lengths = struct.unpack_from(f"<{n_frames}Q", body, 8)
            rest = sum(lengths) - (total - 8 * (1 + n_frames))
            if not 0 <= rest <= HANDSHAKE_MAX_BYTES:
                raise ValueError("frame lengths that do not add up")
            _recv_exactly(sock, rest, deadline, step)
    except TimeoutError:
        raise CampaignError(f"{say} accepted the connection but sent no complete handshake within "
                            f"{timeout:g} s (--connect-timeout); is it a Dask scheduler?") from None
    except (OSError, ValueError, struct.error) as exc:
        raise CampaignError(f"{say} did not answer as a Dask scheduler ({exc}); is it one?") from None


def _within(seconds, what, fn):
    """``fn()`` in a helper thread, given up after ``seconds`` with a :class:`CampaignError` saying ``what``
    did not finish; its own exceptions are re-raised.
    """
    box = {}

    def target():
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=target, name="campaign-connect", daemon=True)
    thread.start()
    thread.join(seconds)
    if thread.is_alive():
        raise CampaignError(f"{what} did not finish within {seconds:g} s (--connect-timeout)")
    if "error" in box:
        raise box["error"]
    return box["value"]


def connect(args):
    """(client, cluster or None, worker count).

    With ``--scheduler``: the address is probed first (:func:`probe_scheduler`), then the client's connection,
    the workers' version check and the worker count are bounded by ``--connect-timeout`` in all.
    """
    from dask.distributed import Client, LocalCluster

    if args.scheduler:
        t0 = time.monotonic()
        probe_scheduler(args.scheduler, args.connect_timeout)

        def attach():
            try:
                client = Client(args.scheduler, timeout=args.connect_timeout)
            except Exception as exc:  # noqa: BLE001 - whatever the client raises is reported in one line
                raise CampaignError(f"cannot reach the Dask scheduler at {args.scheduler}: "
                                    f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") from None
            try:
                check_workers(client)
                workers = len(client.scheduler_info().get("workers", {})) or 1
            except BaseException:
                client.close()
                raise
            return client, workers

        left = max(args.connect_timeout - (time.monotonic() - t0), 1.0)
        client, workers = _within(left + args.connect_timeout, f"connecting to the Dask scheduler at "
                                                               f"{args.scheduler}", attach)
        return client, None, workers
    import dask

    workers = args.workers or os.cpu_count() or 1
    # Worker processes forked from a fresh server that has the batch core loaded start in a fraction of the
    # time spawned ones need (measured 1.5 s vs 4.8 s for two workers on a loaded 2-core machine) and are as
    # thread-safe (the server is not the client process).
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    if method == "forkserver":
        multiprocessing.set_forkserver_preload(["marine_adaptive_control.runs.batch_runs",
                                                "marine_adaptive_control.campaigns.single_run_campaign",
                                                "marine_adaptive_control.campaigns.campaign_cluster"])
    with dask.config.set({"distributed.worker.multiprocessing-method": method}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
    return Client(cluster), cluster, workers


def _alive_workers(client):
    """Workers of the cluster, as the scheduler counts them now; 0 when the scheduler does not answer within
    :data:`WORKER_POLL_S` (× 5).
    """
    try:
        info = client.sync(client.scheduler.identity, n_workers=0, callback_timeout=5 * WORKER_POLL_S)
        return int(info.get("n_workers", 0))
    except Exception:  # noqa: BLE001 - a scheduler that cannot say counts as no worker
        return 0


def completed(client, futures, no_worker_timeout, say):
    """The futures as they complete (like ``dask.distributed.as_completed``), looking at the cluster every
    :data:`WORKER_POLL_S` while it waits: when no worker has been alive for ``no_worker_timeout`` s, a
    :class:`CampaignError` ends the wait (the batches finished so far are written already: rerun to resume).
    """
    from dask.distributed import as_completed, wait

    pending = as_completed(futures)
    lonely_since = None
    while not pending.is_empty():
        if pending.has_ready():
            yield from pending.next_batch(block=False)
            continue
        running = [f for f in futures if not f.done()]
        if len(running) < pending.count():     # done, and on its way to the queue
            time.sleep(0.01)
            continue
        try:
            wait(running, timeout=WORKER_POLL_S, return_when="FIRST_COMPLETED")
            continue
        except TimeoutError:
            pass
        if _alive_workers(client) > 0:
            lonely_since = None
            continue
        now = time.monotonic()
        if lonely_since is None:
            lonely_since = now
            say(f"[campaign] the cluster has no worker; waiting up to {no_worker_timeout:g} s for one "
                "(--no-worker-timeout)")
        elif now - lonely_since >= no_worker_timeout:
            raise CampaignError(f"no worker alive in the cluster for {no_worker_timeout:g} s "
                                "(--no-worker-timeout); finished batches are kept, rerun the same command to "
                                "resume when workers are back")


def execute(args, definition, say, opened=None):
    """Run the campaign's missing batches; returns (manifest, workers, batches run now).

    ``opened``: (manifest, finished batches) of the folder, when :func:`open_campaign` has already checked it.
    """
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    client, cluster, workers = None, None, 1
    resumed = opened is not None or (out / MANIFEST).exists()
    if resumed:
        manifest, done = opened if opened is not None else open_campaign(out, definition, args.batch_size)
        if len(done) == manifest["batches"]:
            say(f"[campaign] all {manifest['batches']} batches already done in {out}")
            return manifest, 0, 0
    try:
        client, cluster, workers = connect(args)
        if not resumed:
            size = args.batch_size or default_batch_size(definition, workers)
            manifest, done = open_campaign(out, definition, size)
        todo = [b for b in range(manifest["batches"]) if b not in set(done)]
        total = manifest["batches"]
        note = f" (resuming: {len(done)} batches already done)" if resumed else ""
        say(f"[campaign] {definition['runs']} runs in {total} batches of {manifest['batch_size']} on {workers} "
            f"worker(s){note}")
        futures = [client.submit(run_campaign_batch, definition, batch_runs(manifest, b), pure=False,
                                 key=f"campaign-{manifest['definition_hash']}-batch-{b}") for b in todo]
        index = {f.key: b for f, b in zip(futures, todo)}
        finished = set(done)
        t0 = time.perf_counter()
        for fut in completed(client, futures, args.no_worker_timeout, say):
            b = index[fut.key]
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 - a worker's error ends the campaign, resumably
                raise CampaignError(f"batch {b} (runs {batch_runs(manifest, b)[0]}–{batch_runs(manifest, b)[-1]}) "
                                    f"failed: {type(exc).__name__}: {exc}; finished batches are kept, rerun to "
                                    "resume") from None
            record_batch(out, manifest, definition, b, result)
            finished.add(b)
            runs_done = sum(len(batch_runs(manifest, x)) for x in finished)
            say(f"[campaign]   {len(finished)}/{total} batches, {runs_done}/{definition['runs']} runs "
                f"({100.0 * runs_done / definition['runs']:.0f} %), {time.perf_counter() - t0:.1f} s")
        return manifest, workers, len(todo)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
