"""The offline entry points on damaged, foreign or oversized input: a one-line error and exit 2, never a
traceback, a hang or an unbounded allocation; nothing already computed is lost.

Campaign folders are built here in-process (the batches of a tiny rov_speed campaign computed directly, as a
worker would), so resume and merge are exercised without a Dask cluster: ``campaign`` finds every batch done
and only checks and merges the parts.
"""

import json
import math
import os
import resource
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from ros_processes import Processes, installed_or_module

from marine_adaptive_control.campaigns import campaign_cluster, campaign_store
from marine_adaptive_control.campaigns.campaign_draws import read_definition
from marine_adaptive_control.cli import campaign, reproduce

pytestmark = pytest.mark.offline

TB = 10**12


def _argv(out, seed=0, runs=4, batch=2):
    return ["--example", "rov_speed", "--runs", str(runs), "--duration", "5", "--seed", str(seed),
            "--out", str(out), "--batch-size", str(batch), "--workers", "1", "--no-plots", "--quiet"]


def _build(out, seed=0, runs=4, batch=2):
    """A finished campaign folder (every batch done, nothing merged yet); returns its command line."""
    argv = _argv(out, seed, runs, batch)
    args = campaign.build_parser().parse_args(argv)
    definition, _, _ = campaign_cluster.resolve(args)
    manifest, _ = campaign_store.open_campaign(Path(out), definition, batch)
    for b in range(manifest["batches"]):
        result = campaign_cluster.run_campaign_batch(definition, campaign_store.batch_runs(manifest, b))
        campaign_store.record_batch(Path(out), manifest, definition, b, result)
    return argv


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A pristine finished campaign (seed 0) and one of another seed, to copy from."""
    root = tmp_path_factory.mktemp("campaigns")
    argv = _build(root / "a", seed=0)
    _build(root / "b", seed=1)
    return root, argv


@pytest.fixture
def folder(finished, tmp_path):
    root, argv = finished
    out = tmp_path / "c"
    shutil.copytree(root / "a", out)
    return out, [str(out) if a == str(root / "a") else a for a in argv], root / "b"


def _no_cluster(monkeypatch):
    monkeypatch.setattr(campaign_cluster, "connect", lambda *a: pytest.fail("a cluster was started"))


def _main_code(main, argv, capsys):
    """(exit code, stderr) of an entry point, whether it returns or exits through argparse."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


def _one_line_error(err, prog="campaign"):
    lines = [x for x in err.strip().splitlines() if x.startswith(f"{prog}: error")]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def test_a_pristine_campaign_folder_merges(folder, monkeypatch, capsys):
    out, argv, _ = folder
    _no_cluster(monkeypatch)
    code, err = _main_code(campaign.main, argv, capsys)
    assert code == 0, err
    assert pq.read_table(out / "runs.parquet").column("run").to_pylist() == [0, 1, 2, 3]


DAMAGED_MANIFESTS = {
    "a list": [],
    "no batch_size": lambda m: m.pop("batch_size"),
    "no done": lambda m: m.pop("done"),
    "no batches": lambda m: m.pop("batches"),
    "batches 0": lambda m: m.update(batches=0),
    "batches 1e12": lambda m: m.update(batches=TB),
    "runs 1e12": lambda m: m.update(runs=TB),
    "batch_size 1e12": lambda m: m.update(batch_size=TB),
    "batch_size 0": lambda m: m.update(batch_size=0),
    "batch_size a string": lambda m: m.update(batch_size="2"),
    "done a number": lambda m: m.update(done=3),
    "done of strings": lambda m: m.update(done=["0"]),
    "done out of range": lambda m: m.update(done=[0, 1, 7]),
}


@pytest.mark.parametrize("name", DAMAGED_MANIFESTS)
def test_a_damaged_manifest_is_refused_in_one_line(folder, monkeypatch, capsys, name):
    out, argv, _ = folder
    _no_cluster(monkeypatch)
    path = out / "manifest.json"
    damage = DAMAGED_MANIFESTS[name]
    if callable(damage):
        manifest = json.loads(path.read_text())
        damage(manifest)
    else:
        manifest = damage
    path.write_text(json.dumps(manifest))
    t0 = time.monotonic()
    code, err = _main_code(campaign.main, argv, capsys)
    assert code == 2
    assert "manifest.json" in _one_line_error(err)
    assert time.monotonic() - t0 < 30
    assert not (out / "runs.parquet").exists()
    assert sorted(p.name for p in (out / "parts").iterdir()) == ["batch-00000.parquet", "batch-00001.parquet"]


@pytest.mark.parametrize("name", ["manifest.json", "campaign_definition.json", "parts/batch-00001.parquet"])
def test_a_file_of_a_terabyte_is_refused_before_it_is_read(folder, monkeypatch, capsys, name):
    out, argv, _ = folder
    _no_cluster(monkeypatch)
    os.truncate(out / name, TB)            # sparse: costs no disk
    peak0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    code, err = _main_code(campaign.main, argv, capsys)
    assert code == 2
    line = _one_line_error(err)
    assert Path(name).name in line and "bytes" in line
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak0 < 200 * 1024   # KiB: < 200 MiB more


def _garbage_part(out, other):
    (out / "parts" / "batch-00001.parquet").write_bytes(b"PAR1" + os.urandom(3000) + b"PAR1")


def _part_of_another_campaign(out, other):
    shutil.copy(other / "parts" / "batch-00001.parquet", out / "parts" / "batch-00001.parquet")


def _part_of_another_batch(out, other):
    shutil.copy(out / "parts" / "batch-00000.parquet", out / "parts" / "batch-00001.parquet")


@pytest.mark.parametrize("damage, words", [(_garbage_part, ("remove it",)),
                                           (_part_of_another_campaign, ("another campaign",)),
                                           (_part_of_another_batch, ())],
                         ids=["garbage", "another-campaign", "another-batch"])
def test_a_bad_part_is_refused_naming_the_file(folder, monkeypatch, capsys, damage, words):
    out, argv, other = folder
    _no_cluster(monkeypatch)
    damage(out, other)
    code, err = _main_code(campaign.main, argv, capsys)
    assert code == 2
    line = _one_line_error(err)
    assert "batch-00001.parquet" in line and all(w in line for w in words), line
    assert not (out / "runs.parquet").exists()


def test_a_part_without_the_campaign_hash_is_refused_with_a_rerun_hint(folder, monkeypatch, capsys):
    """A part written before parts carried the definition's hash and seed in their metadata."""
    out, argv, _ = folder
    _no_cluster(monkeypatch)
    path = out / "parts" / "batch-00000.parquet"
    table = pq.read_table(path)
    pq.write_table(table.replace_schema_metadata(None), path)
    code, err = _main_code(campaign.main, argv, capsys)
    assert code == 2
    line = _one_line_error(err)
    assert "batch-00000.parquet" in line and "re-run" in line


def test_the_merged_runs_equal_the_runs_computed_directly(folder, monkeypatch, capsys):
    """The hash and seed in the parts' metadata change nothing in runs.parquet's rows."""
    out, argv, _ = folder
    _no_cluster(monkeypatch)
    assert _main_code(campaign.main, argv, capsys)[0] == 0
    definition = read_definition(out)
    cols = campaign_cluster.run_campaign_batch(definition, [0, 1, 2, 3])["columns"]
    got = pq.read_table(out / "runs.parquet").to_pydict()
    assert got == cols


# -- reproduce --from-campaign ------------------------------------------------------------------

def _reproduce(out_dir, folder_path, capsys):
    return _main_code(reproduce.main, ["--from-campaign", str(folder_path), "--run", "1", "--no-plots", "--quiet",
                                       "--out", str(out_dir)], capsys)


def test_reproduce_from_campaign_refuses_an_edited_definition(folder, tmp_path, capsys):
    out, _, _ = folder
    path = out / "campaign_definition.json"
    definition = json.loads(path.read_text())
    definition["base_values"]["m"] *= 2
    path.write_text(json.dumps(definition))
    code, err = _reproduce(tmp_path / "r", out, capsys)
    assert code == 2
    line = _one_line_error(err, "reproduce")
    assert "campaign_definition.json" in line and "manifest" in line
    assert not (tmp_path / "r" / "rov_speed" / "summary.json").exists()


@pytest.mark.parametrize("keep", [0.5, 0.99])
def test_reproduce_from_campaign_refuses_a_truncated_definition(folder, tmp_path, capsys, keep):
    out, _, _ = folder
    path = out / "campaign_definition.json"
    text = path.read_text()
    path.write_text(text[: int(len(text) * keep)])
    code, err = _reproduce(tmp_path / "r", out, capsys)
    assert code == 2
    assert "campaign_definition.json" in _one_line_error(err, "reproduce")


@pytest.mark.parametrize("content", ["{}", "[]", '{"example": "rov_speed"}'])
def test_reproduce_from_campaign_refuses_a_definition_without_its_keys(folder, tmp_path, capsys, content):
    out, _, _ = folder
    (out / "campaign_definition.json").write_text(content)
    code, err = _reproduce(tmp_path / "r", out, capsys)
    assert code == 2
    assert "campaign_definition.json" in _one_line_error(err, "reproduce")


def test_reproduce_from_campaign_of_an_intact_folder_runs(folder, tmp_path, capsys):
    out, _, _ = folder
    code, err = _reproduce(tmp_path / "r", out, capsys)
    assert code == 0, err
    summary = json.loads((tmp_path / "r" / "rov_speed" / "summary.json").read_text())
    assert math.isfinite(summary["rms_tracking_error"])


# -- campaign --scheduler -----------------------------------------------------------------------

def _campaign_process(*args, timeout=90):
    """(completed process, wall seconds) of the installed ``campaign``."""
    t0 = time.monotonic()
    r = subprocess.run(installed_or_module("campaign", "marine_adaptive_control.cli.campaign")
                       + [str(a) for a in args], capture_output=True, text=True, timeout=timeout)
    return r, time.monotonic() - t0


class _LocalServer:
    """A TCP server on 127.0.0.1 that accepts every connection and then says nothing (``junk=None``) or sends
    ``junk`` and stays silent.
    """

    def __init__(self, junk=None):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(0.1)
        self.junk, self.conns, self.stop = junk, [], threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"

    def _serve(self):
        while not self.stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except TimeoutError:
                continue
            self.conns.append(conn)
            if self.junk:
                try:
                    conn.sendall(self.junk)
                except OSError:
                    pass

    def close(self):
        self.stop.set()
        self.thread.join(5)
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize("address", ["http://127.0.0.1:8786", "https://127.0.0.1:8786", "ws://127.0.0.1:1",
                                     "tcp://127.0.0.1:99999", "tcp://:8786"])
def test_a_scheduler_address_of_another_scheme_is_refused_before_connecting(tmp_path, monkeypatch, capsys, address):
    _no_cluster(monkeypatch)
    code, err = _main_code(campaign.main, ["--runs", "2", "--duration", "5", "--out", str(tmp_path / "c"),
                                           "--scheduler", address], capsys)
    assert code == 2
    assert "--scheduler" in _one_line_error(err)
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("junk", [None, b"\xff" * 64, bytes(range(256)) * 8, b"\x10\x00\x00\x00\x00\x00\x00\x00"],
                         ids=["silent", "ff-bytes", "byte-ramp", "short-frame-then-silence"])
def test_a_scheduler_that_is_silent_or_sends_junk_is_given_up_within_the_timeout(tmp_path, junk):
    server = _LocalServer(junk)
    try:
        r, wall = _campaign_process("--runs", 2, "--duration", 5, "--out", tmp_path / "c", "--scheduler",
                                    server.address, "--connect-timeout", 2, timeout=40)
    finally:
        server.close()
    assert r.returncode == 2, r.stderr
    line = _one_line_error(r.stderr)
    assert server.address in line
    if junk is None or len(junk) == 8:         # nothing, or a length prefix and then nothing: the timeout
        assert "within 2 s" in line
    else:                                      # a length no handshake has
        assert "did not answer as a Dask scheduler" in line
    assert wall < 30
    assert not (tmp_path / "c" / "manifest.json").exists()


def wait_until_listening(port, procs, timeout=60.0):
    """Wait (at most ``timeout`` s) until the scheduler started on ``port`` accepts connections: under load its
    start-up took longer than the campaign's, which then found nothing there ("Connection refused").
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1.0):
                return
        except OSError:
            time.sleep(0.1)
    raise AssertionError(f"the Dask scheduler never listened on port {port}: " + procs.output("scheduler"))


@pytest.mark.slow(seconds=25)
def test_when_the_only_worker_dies_the_campaign_stops_keeping_its_batches_and_resumes(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = Path(sys.executable).with_name("dask")
    cli = [str(dask)] if dask.is_file() else [sys.executable, "-m", "dask"]
    worker_cmd = cli + ["worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard", "--host",
                        "127.0.0.1"]
    procs = Processes(os.environ.copy(), tmp_path)
    out = tmp_path / "c"
    args = ["--example", "rov_speed", "--runs", 12, "--duration", 120, "--batch-size", 1, "--no-plots",
            "--out", out, "--scheduler", address, "--no-worker-timeout", 5, "--force"]
    try:
        procs.start("scheduler", cli + ["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"])
        wait_until_listening(port, procs)
        worker = procs.start("worker", worker_cmd)
        first = procs.start("first", installed_or_module("campaign", "marine_adaptive_control.cli.campaign")
                            + [str(a) for a in args])
        deadline = time.monotonic() + 120
        done = []
        while time.monotonic() < deadline and first.poll() is None and not done:
            try:
                done = json.loads((out / "manifest.json").read_text())["done"]
            except (OSError, ValueError, KeyError):
                pass
            time.sleep(0.05)
        assert done, procs.output("first") + procs.output("worker")
        os.killpg(worker.pid, signal.SIGKILL)               # the worker and its nanny: no worker is left
        t_kill = time.monotonic()
        first.wait(timeout=90)
        waited = time.monotonic() - t_kill
        text = procs.output("first")
        assert first.returncode == 2, text
        assert "no worker" in text and "resume" in text and "Traceback" not in text
        assert waited < 5 + 30
        kept = json.loads((out / "manifest.json").read_text())["done"]
        assert len(kept) >= len(done) and not (out / "runs.parquet").exists()
        procs.start("worker2", worker_cmd)
        r, _ = _campaign_process(*args, timeout=240)
        assert r.returncode == 0, r.stderr
        assert f"resuming: {len(kept)} batches already done" in r.stdout
        assert pq.read_table(out / "runs.parquet").column("run").to_pylist() == list(range(12))
    finally:
        procs.stop_all()


# -- run budgets --------------------------------------------------------------------------------

def _peak_kib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


@pytest.mark.parametrize("duration", ["1e7", "1e6"])
def test_reproduce_bluerov2_heavy_refuses_a_run_beyond_the_budget_with_its_estimate(tmp_path, capsys, duration):
    """1e7 s at 100 Hz: 1e9 samples, three runs (adaptive, known-parameter, PID) whose logs alone take tens of
    GiB; 1e6 s: days of CPU. Both are refused before anything runs, with the estimate.
    """
    peak0, t0 = _peak_kib(), time.monotonic()
    code, err = _main_code(reproduce.main, ["--example", "bluerov2_heavy", "--duration", duration, "--no-plots",
                                            "--quiet", "--out", str(tmp_path)], capsys)
    assert code == 2, err
    assert "Traceback" not in err
    line = [x for x in err.splitlines() if x.startswith("reproduce: refused")]
    assert len(line) == 1, err
    assert "x 3 runs" in line[0] and "--force" in line[0]
    assert ("does not fit in memory" in line[0]) or ("longer than 1 h" in line[0])
    assert time.monotonic() - t0 < 60
    assert _peak_kib() - peak0 < 300 * 1024
    assert not (tmp_path / "bluerov2_heavy" / "summary.json").exists()


def test_the_bluerov2_heavy_estimate_scales_with_the_run(tmp_path):
    from marine_adaptive_control.runs import run_budget
    from marine_adaptive_control.runs.settings import config_dir, load_yaml

    s = load_yaml(config_dir() / "offline" / "bluerov2_heavy.yaml").replace(duration_s=1e7)
    est = run_budget.estimate_pose_runs(s, plots=False)
    assert est["runs"] == 3 and est["samples"] == int(round(1e7 * s.sample_rate_hz)) + 1
    assert est["memory_bytes"] > 30 * 2**30          # the three logs of 1e9 samples
    assert est["time_s"] > 1e5
    assert "does not fit in memory" in run_budget.budget_problem(est, tmp_path)


def _tune(capsys, tmp_path, *extra):
    from marine_adaptive_control.cli import tune

    return _main_code(tune.main, ["--example", "rov_speed", "--duration", "30", "--no-shipping-checks", "--workers",
                                  "1", "--out", str(tmp_path / "t"), "--quiet", *extra], capsys)


@pytest.mark.parametrize("extra", [["--runs", "1000000000"], ["--trials", "1000000000"],
                                   ["--runs", "50000", "--trials", "100", "--duration", "3000"]],
                         ids=["runs-1e9", "trials-1e9", "long-study"])
def test_tune_refuses_a_study_beyond_the_budget_before_it_starts(tmp_path, monkeypatch, capsys, extra):
    from marine_adaptive_control.cli import tune

    monkeypatch.setattr(tune, "connect", lambda *a: pytest.fail("a cluster was started"))
    peak0, t0 = _peak_kib(), time.monotonic()
    code, err = _tune(capsys, tmp_path, *extra)
    assert code == 2
    line = _one_line_error(err, "tune")
    assert "trials x" in line and "--force" in line
    assert time.monotonic() - t0 < 30 and _peak_kib() - peak0 < 200 * 1024
    assert not (tmp_path / "t").exists()


def _tune_with_checks(capsys, tmp_path, monkeypatch, *extra):
    """Tune with the shipping checks (all, the default); a study that passes its budget stops at the cluster."""
    from marine_adaptive_control.cli import tune

    def no_cluster(*a):
        raise tune.CampaignError("reached the cluster")

    monkeypatch.setattr(tune, "connect", no_cluster)
    return _main_code(tune.main, ["--example", "rov_speed", "--duration", "5", "--runs", "1", "--workers", "1",
                                  "--out", str(tmp_path / "t"), "--quiet", *extra], capsys)


def test_tune_counts_the_shipping_checks_in_its_budget(tmp_path, monkeypatch, capsys):
    """1000 trials of one 5 s run: the campaigns alone take seconds, but every trial first runs the shipping checks
    (the paper example and the halved plant, each with the baseline, and 400 s with typical sensors: about 10 s of
    CPU per trial), hours in all: refused with the estimate, which names the checks. Without the checks the same
    study fits; --force starts it anyway (here it stops at the cluster).
    """
    code, err = _tune_with_checks(capsys, tmp_path, monkeypatch, "--trials", "1000")
    assert code == 2
    line = _one_line_error(err, "tune")
    assert "would take longer than 1 h" in line and "5,000 shipping-check runs" in line and "--force" in line
    assert "reached the cluster" not in err
    assert not (tmp_path / "t").exists()

    code, err = _tune_with_checks(capsys, tmp_path, monkeypatch, "--trials", "1000", "--no-shipping-checks")
    assert code == 2 and _one_line_error(err, "tune") == "tune: error: reached the cluster"

    code, err = _tune_with_checks(capsys, tmp_path, monkeypatch, "--trials", "1000", "--force")
    assert code == 2 and _one_line_error(err, "tune") == "tune: error: reached the cluster"


def test_the_shipping_checks_estimate_follows_their_runs(tmp_path):
    """The checks' runs per trial (check_runs) and their cost: the ship has the far start too (3 variants)."""
    from marine_adaptive_control.campaigns import tuning
    from marine_adaptive_control.campaigns.shipping_checks import check_runs
    from marine_adaptive_control.cli import tune
    from marine_adaptive_control.runs.run_budget import BASE_MEMORY_BYTES
    from marine_adaptive_control.runs.settings import config_dir, load_yaml

    ship = load_yaml(config_dir() / "ship_heading.yaml")
    assert check_runs(ship, "ship_heading") == [("paper_example", 2, ship.duration_s, "ideal"),
                                                ("halved_plant", 2, 80.0, "ideal"),
                                                ("typical_other_plant", 1, 400.0, "typical"),
                                                ("far_start", 3, ship.duration_s, "ideal")]
    rov = load_yaml(config_dir() / "rov_speed.yaml")
    assert [r[0] for r in check_runs(rov, "rov_speed")] == ["paper_example", "halved_plant", "typical_other_plant"]
    args = tune.build_parser().parse_args(["--example", "rov_speed", "--out", str(tmp_path)])
    est = tuning.checks_estimate(args, config_dir() / "rov_speed.yaml")
    samples = 2 * (int(rov.duration_s * rov.sample_rate_hz) + 1) + 2 * 801
    assert est["runs"] == 5
    cost = samples * tuning.CHECK_SAMPLE_S["ideal"] + 4001 * tuning.CHECK_SAMPLE_S["typical"]
    assert est["time_s"] == pytest.approx(cost)
    assert est["memory_bytes"] > BASE_MEMORY_BYTES
    args = tune.build_parser().parse_args(["--example", "rov_speed", "--out", str(tmp_path), "--no-shipping-checks"])
    assert tuning.checks_estimate(args, config_dir() / "rov_speed.yaml")["time_s"] == 0.0


def test_tune_force_is_an_option():
    from marine_adaptive_control.cli import tune

    assert tune.build_parser().parse_args(["--out", "x", "--force"]).force


# -- identify and recover -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def rov_log(tmp_path_factory):
    from marine_adaptive_control.logs.offline_log import write_run_log
    from marine_adaptive_control.runs import assembly
    from marine_adaptive_control.runs.settings import config_dir, load_yaml
    from marine_adaptive_control.vehicles import get

    s = load_yaml(config_dir() / "rov_speed.yaml").replace(duration_s=20.0)
    return write_run_log(tmp_path_factory.mktemp("log") / "rov.mcap", assembly.run(s), vehicle="rov_surge",
                         actuator_names=get("rov_surge").actuator_names, namespace="/rov",
                         metadata={"true_values": assembly.true_values(s),
                                   "initial_estimates": assembly.initial_estimates(s)})


@pytest.mark.parametrize("initial", ["m=-1e300", "m=1e300", "m=nan", "m=inf", "d0=-inf", "T=1e300", "m=-1",
                                     "T=0"])
def test_identify_refuses_initial_values_outside_the_vehicles_range(rov_log, tmp_path, capsys, initial):
    from marine_adaptive_control.cli import identify

    out = tmp_path / "out"
    code, err = _main_code(identify.main, [str(rov_log), "--out", str(out), "--no-plots", "--quiet", "--initial",
                                           initial], capsys)
    assert code == 2
    line = _one_line_error(err, "identify")
    assert "--initial" in line and initial.split("=")[0] in line
    assert not (out / "summary.json").exists()


def test_identify_never_writes_a_non_finite_estimate(rov_log, tmp_path, monkeypatch, capsys):
    """Whatever the estimator returns: a non-finite θ̂ or T̂ is an error, and no summary is written."""
    from marine_adaptive_control.cli import identify
    from marine_adaptive_control.logs import log_identification

    real = log_identification.identify

    def diverging(*a, **k):
        res = real(*a, **k)
        res.theta_final[0] = float("nan")
        return res

    monkeypatch.setattr(log_identification, "identify", diverging)
    out = tmp_path / "out"
    code, err = _main_code(identify.main, [str(rov_log), "--out", str(out), "--no-plots", "--quiet"], capsys)
    assert code == 2
    assert "non-finite" in _one_line_error(err, "identify")
    assert not (out / "summary.json").exists()


def test_identify_of_an_intact_log_with_ordinary_initial_values_runs(rov_log, tmp_path, capsys):
    from marine_adaptive_control.cli import identify

    out = tmp_path / "out"
    code, err = _main_code(identify.main, [str(rov_log), "--out", str(out), "--no-plots", "--quiet", "--initial",
                                           "m=2", "T=0.5"], capsys)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert all(math.isfinite(v) for v in summary["identified"].values())


def _fifo(tmp_path, name):
    path = tmp_path / name
    os.mkfifo(path)
    return path


def test_recover_refuses_a_fifo_without_waiting_on_it(tmp_path):
    """Nothing ever writes to the FIFO: opening it for reading would block for good."""
    fifo = _fifo(tmp_path, "run.mcap.part")
    t0 = time.monotonic()
    r = subprocess.run(installed_or_module("recover", "marine_adaptive_control.cli.recover") + [str(fifo)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert "not a regular file" in r.stderr and "Traceback" not in r.stderr
    assert time.monotonic() - t0 < 30
    assert not (tmp_path / "run.mcap").exists()


def test_the_recover_library_call_refuses_a_fifo(tmp_path):
    from marine_adaptive_control.logs.mcap_io import McapIoError
    from marine_adaptive_control.logs.mcap_io.recover import recover

    fifo = _fifo(tmp_path, "x.mcap")
    with pytest.raises(McapIoError, match="not a regular file"):
        recover(fifo, tmp_path / "y.mcap")
    assert not (tmp_path / "y.mcap").exists()


def test_identify_refuses_a_fifo(tmp_path, capsys):
    from marine_adaptive_control.cli import identify

    fifo = _fifo(tmp_path, "x.mcap")
    code, err = _main_code(identify.main, [str(fifo), "--out", str(tmp_path / "o"), "--no-plots"], capsys)
    assert code == 2
    assert "not a regular file" in _one_line_error(err, "identify")


def test_identify_refuses_a_log_beyond_the_budget_with_its_estimate(rov_log, tmp_path, monkeypatch, capsys):
    """The estimate comes from the log's message counts, before a message is read: here the budget is shrunk to
    below what the 20 s log costs; --force starts it anyway.
    """
    from marine_adaptive_control.cli import identify
    from marine_adaptive_control.logs import log_identification

    monkeypatch.setattr(log_identification, "MAX_UNATTENDED_S", 1e-3)
    monkeypatch.setattr(log_identification, "read_log", lambda *a: pytest.fail("the log was read"))
    out = tmp_path / "out"
    code, err = _main_code(identify.main, [str(rov_log), "--out", str(out), "--no-plots", "--quiet"], capsys)
    assert code == 2
    line = _one_line_error(err, "identify")
    assert "messages" in line and "--force" in line and "longer than" in line
    assert not (out / "summary.json").exists()
    monkeypatch.undo()
    monkeypatch.setattr(log_identification, "MAX_UNATTENDED_S", 1e-3)
    code, err = _main_code(identify.main, [str(rov_log), "--out", str(out), "--no-plots", "--quiet", "--force"],
                           capsys)
    assert code == 0, err


def test_the_identify_estimate_scales_with_the_messages():
    from marine_adaptive_control.logs import log_identification as identify

    small, big = identify.estimate_identify(1000), identify.estimate_identify(10**9)
    assert big["time_s"] == pytest.approx(small["time_s"] * 1e6, rel=1e-3)
    assert big["memory_bytes"] > 10**12 and identify.budget_problem_identify(big) is not None
    assert identify.budget_problem_identify(small) is None


@pytest.mark.parametrize("example", ["bluerov2_heavy", "rov_speed"])
def test_a_forced_run_that_runs_out_of_memory_ends_in_one_line(tmp_path, monkeypatch, capsys, example):
    from marine_adaptive_control.runs import analysis

    def no_memory(*a, **k):
        raise MemoryError("Unable to allocate 44.7 GiB")

    monkeypatch.setitem(analysis.SUMMARIES, "thrusters_and_pose", no_memory)   # reproduce picks it by summary kind
    monkeypatch.setitem(analysis.SUMMARIES, "estimates", no_memory)
    code, err = _main_code(reproduce.main, ["--example", example, "--duration", "5", "--no-plots", "--quiet",
                                            "--out", str(tmp_path)], capsys)
    assert code == 2
    assert "out of memory" in _one_line_error(err, "reproduce")
    assert not (tmp_path / example / "summary.json").exists()


@pytest.mark.slow(seconds=10)
def test_when_the_only_worker_dies_tune_stops_keeping_its_finished_trials(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = Path(sys.executable).with_name("dask")
    cli = [str(dask)] if dask.is_file() else [sys.executable, "-m", "dask"]
    procs = Processes(os.environ.copy(), tmp_path)
    out = tmp_path / "t"
    try:
        procs.start("scheduler", cli + ["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"])
        wait_until_listening(port, procs)
        worker = procs.start("worker", cli + ["worker", address, "--nworkers", "1", "--nthreads", "1",
                                              "--no-dashboard", "--host", "127.0.0.1"])
        study = procs.start("tune", installed_or_module("tune", "marine_adaptive_control.cli.tune") + [
            "--example", "rov_speed", "--trials", "50", "--runs", "2", "--duration", "60", "--no-shipping-checks",
            "--out", str(out), "--scheduler", address, "--no-worker-timeout", "5"])
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and study.poll() is None and not (out / "study.json").exists():
            time.sleep(0.05)
        assert (out / "study.json").exists(), procs.output("tune") + procs.output("worker")
        os.killpg(worker.pid, signal.SIGKILL)
        t_kill = time.monotonic()
        study.wait(timeout=90)
        text = procs.output("tune")
        assert study.returncode == 2, text
        assert "no worker" in text and "study.json" in text and "Traceback" not in text
        assert time.monotonic() - t_kill < 5 + 30
        assert json.loads((out / "study.json").read_text())["trials"]
    finally:
        procs.stop_all()
