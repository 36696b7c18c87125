"""The `campaign` command as a user runs it: local cluster, an existing Dask cluster, resuming, bad arguments.

Runs the installed executable found through the ament index as `ros2 run` does (falls back to
`python -m marine_adaptive_control.cli.campaign` outside the dev.sh environment). Campaigns here are tiny (a few
runs of a few tens of seconds) so the suite stays fast on 2 cores.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from ros_processes import Processes, installed_or_module

from marine_adaptive_control.campaigns import campaign_cluster, campaign_store
from marine_adaptive_control.campaigns.campaign_draws import read_definition
from marine_adaptive_control.cli import campaign

pytestmark = [pytest.mark.offline, pytest.mark.slow]

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
COLUMNS = {"run", "seed", "true.m", "true.d0", "true.T", "initial.m", "initial.d0", "initial.T", "final.m",
           "final.d0", "final.T", "settled_5", "settled_2", "settled_1", "rms_tracking_error", "stable",
           "settings_hash", "settled_10", "bound_time_s", "saturated_fraction", "rms_tracking_error_measured",
           "bound_longest_s"}


def exe(name):
    """The installed ``campaign`` / ``reproduce``, else ``python -m marine_adaptive_control.cli.<name>``."""
    return installed_or_module(name, f"marine_adaptive_control.cli.{name}")


def run(name, *args, timeout=240):
    return subprocess.run(exe(name) + [str(a) for a in args], capture_output=True, text=True, timeout=timeout)


def rows(out):
    return pq.read_table(Path(out) / "runs.parquet").to_pylist()


def in_process_rows(out, runs):
    """The rows of these runs computed here, as one batch (the batch core equals single runs: test_batch)."""
    cols = campaign_cluster.run_campaign_batch(read_definition(out), list(runs))["columns"]
    return [dict(zip(cols, vals)) for vals in zip(*cols.values())]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_help():
    r = run("campaign", "--help")
    assert r.returncode == 0
    for word in ("--example", "--runs", "--true-range", "--initial-range", "--duration", "--seed", "--out",
                 "--sensors", "--set", "--scheduler", "--workers"):
        assert word in r.stdout


def test_local_cluster_with_two_workers(tmp_path):
    out = tmp_path / "c"
    r = run("campaign", "--example", "rov_speed", "--runs", 8, "--true-range", "0.5:2", "--initial-range", "0.25:4",
            "--duration", 20, "--seed", 3, "--out", out, "--workers", 2, "--batch-size", 2)
    assert r.returncode == 0, r.stderr
    assert "4/4 batches" in r.stdout
    table = rows(out)
    assert [row["run"] for row in table] == list(range(8))
    assert set(table[0]) == COLUMNS
    assert table == in_process_rows(out, range(8))
    assert all(row["rms_tracking_error_measured"] == row["rms_tracking_error"] for row in table)   # noise-free
    for row in table:
        for n in ("m", "d0", "T"):
            assert 0.5 - 1e-12 <= row[f"true.{n}"] / {"m": 4.0, "d0": 1.0, "T": 1.0}[n] <= 2.0 + 1e-12
            assert 0.25 - 1e-12 <= row[f"initial.{n}"] / row[f"true.{n}"] <= 4.0 + 1e-12
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(set(manifest["batch_workers"].values())) == 2          # both worker processes ran batches
    summary = json.loads((out / "campaign.json").read_text())
    assert summary["runs"] == 8 and summary["workers"] == 2
    settled = sorted(row["settled_5"] if row["settled_5"] is not None else float("inf") for row in table)
    assert summary["fraction_every_estimate_within_from"]["5%"]["50"] is None     # runs last 20 s only
    assert summary["settling_time"]["5%"]["never_or_unstable"] == sum(x == float("inf") for x in settled)
    for name in ("settling_cdf", "final_over_true"):
        assert Path(summary["figures"][name]).read_bytes()[:8] == PNG_MAGIC

    # any run re-runs alone, from the campaign folder, through the single-run path
    rep = run("reproduce", "--from-campaign", out, "--run", 5, "--out", tmp_path / "rep", "--no-plots", "--quiet")
    assert rep.returncode == 0, rep.stderr
    one = json.loads((tmp_path / "rep" / "rov_speed" / "summary.json").read_text())
    assert one["final_estimates"] == {n: table[5][f"final.{n}"] for n in ("m", "d0", "T")}
    assert [one["settling_time_s"][k] for k in ("5%", "2%", "1%")] == [table[5][c] for c in
                                                                        ("settled_5", "settled_2", "settled_1")]
    assert one["rms_tracking_error"] == table[5]["rms_tracking_error"]
    bad = run("reproduce", "--from-campaign", out, "--run", 8)
    assert bad.returncode == 2 and "runs 0 to 7" in bad.stderr


def test_existing_cluster_through_scheduler(tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = Path(sys.executable).with_name("dask")
    cli = [str(dask)] if dask.is_file() else [sys.executable, "-m", "dask"]
    procs = Processes(os.environ.copy(), tmp_path)
    try:
        procs.start("scheduler", cli + ["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"])
        procs.start("worker", cli + ["worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
                                     "--host", "127.0.0.1"])
        out = tmp_path / "c"
        r = run("campaign", "--example", "ship_heading", "--runs", 4, "--duration", 15, "--out", out,
                "--scheduler", address, "--batch-size", 2)
        assert r.returncode == 0, r.stderr + procs.output("scheduler") + procs.output("worker")
        assert "on 1 worker(s)" in r.stdout
        table = rows(out)
        assert table == in_process_rows(out, range(4))
        workers = set(json.loads((out / "manifest.json").read_text())["batch_workers"].values())
        assert len(workers) == 1 and f":{os.getpid()}" not in workers.pop()
    finally:
        procs.stop_all()
    bad = run("campaign", "--runs", 2, "--duration", 5, "--out", tmp_path / "d", "--scheduler", address,
              "--connect-timeout", 1)
    assert bad.returncode == 2 and "cannot reach the Dask scheduler" in bad.stderr


def test_resume_after_the_campaign_is_killed(tmp_path):
    out, ref = tmp_path / "killed", tmp_path / "whole"
    args = ["--runs", 16, "--duration", 30, "--seed", 5, "--workers", 1, "--no-plots"]
    procs = Processes(os.environ.copy(), tmp_path)
    proc = procs.start("first", exe("campaign") + [str(a) for a in args] + ["--out", str(out), "--batch-size", "2"])
    manifest_path = out / "manifest.json"
    deadline = time.monotonic() + 120
    done = []
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            done = json.loads(manifest_path.read_text())["done"]
        except (OSError, ValueError):
            done = []
        if len(done) >= 2:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)        # the campaign and its local cluster, mid-way
    proc.wait()
    procs.stop_all()
    done = json.loads(manifest_path.read_text())["done"]
    assert 2 <= len(done) < 8, procs.output("first")
    assert not (out / "runs.parquet").exists()
    parts = {b: out / "parts" / f"batch-{b:05d}.parquet" for b in done}
    stamps = {b: (p.stat().st_mtime_ns, p.read_bytes()) for b, p in parts.items()}

    r = run("campaign", *args, "--out", out)
    assert r.returncode == 0, r.stderr
    assert f"resuming: {len(done)} batches already done" in r.stdout
    assert {b: (p.stat().st_mtime_ns, p.read_bytes()) for b, p in parts.items()} == stamps   # not redone
    summary = json.loads((out / "campaign.json").read_text())
    assert summary["batches_run_now"] == 8 - len(done)

    whole = run("campaign", *args, "--out", ref, "--batch-size", 8)        # uninterrupted, other batching
    assert whole.returncode == 0, whole.stderr
    assert rows(out) == rows(ref)
    again = run("campaign", *args, "--out", out)                            # finished: nothing to redo
    assert again.returncode == 0 and "already done" in again.stdout


BAD = [
    (["--runs", "0"], "--runs"),
    (["--true-range", "2:1"], "0 < LO <= HI"),
    (["--true-range", "abc"], "LO:HI"),
    (["--true-range", "0.5:2", "X=1:2"], "unknown parameter 'X'"),
    (["--initial-range", "0:4"], "0 < LO <= HI"),
    (["--initial-range", "0.001:4"], "projection box"),
    (["--sensors", "noisy"], "unknown sensor profile"),
    (["--sensors", "Typical"], "unknown sensor profile"),
    (["--true-range", "0.5:2", "T=0.1s:3"], "in seconds"),
    (["--true-range", "0.5:2", "m=1s:2s"], "true actuator time constants"),
    (["--true-range", "0.5:2", "T=0s:3s"], "0 < LO <= HI"),
    (["--initial-range", "0.25:4", "T=0.1s:1s"], "true actuator time constants"),
    (["--true-range", "0.5:2", "T=0.1s:3s"], "projection box"),
    (["--example", "vessel_velocity"], "invalid choice"),
    (["--set", "gains.k_u=[-1]"], "gains.k_u"),
    (["--set", "nosuch.key=1"], "nosuch"),
    (["--set", "vehicle=vessel_3dof"], "vessel_3dof"),
    (["--workers", "0"], "--workers"),
    (["--batch-size", "0"], "--batch-size"),
    (["--scheduler", "nonsense"], "tcp://HOST:PORT"),
    (["--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], "--workers"),
    (["--duration", "-1"], "--duration"),
    (["--seed", "-3"], "--seed"),
    (["--connect-timeout", "0"], "--connect-timeout"),
]


@pytest.mark.parametrize("extra,message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_arguments_fail_before_anything_starts(tmp_path, monkeypatch, capsys, extra, message):
    def no_cluster(*a, **k):
        raise AssertionError("a cluster was started for bad arguments")

    monkeypatch.setattr(campaign_cluster, "connect", no_cluster)
    out = tmp_path / "c"
    with pytest.raises(SystemExit) as exc:
        campaign.main(["--runs", "4", "--duration", "5", "--out", str(out)] + extra)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_folder_of_another_campaign_or_a_file_is_refused(tmp_path, monkeypatch, capsys):
    out = tmp_path / "c"
    (out).mkdir()
    (out / "manifest.json").write_text(json.dumps({"definition_hash": "0" * 16, "batch_size": 1, "done": []}))
    monkeypatch.setattr(campaign_cluster, "connect", lambda *a: pytest.fail("cluster started"))
    with pytest.raises(SystemExit):
        campaign.main(["--runs", "4", "--duration", "5", "--out", str(out)])
    assert "holds a different campaign" in capsys.readouterr().err
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(SystemExit):
        campaign.main(["--runs", "4", "--duration", "5", "--out", str(f)])
    assert "not a folder" in capsys.readouterr().err


def test_reproduce_from_campaign_argument_errors(tmp_path):
    r = run("reproduce", "--run", 3)
    assert r.returncode == 2 and "go together" in r.stderr
    r = run("reproduce", "--from-campaign", tmp_path, "--run", 0)
    assert r.returncode == 2 and "not a campaign folder" in r.stderr


def test_workers_without_this_package_are_refused():
    class Client:
        closed = False

        def run(self, fn, on_error):
            return {"tcp://10.0.0.2:4000": ModuleNotFoundError("No module named 'marine_adaptive_control'"),
                    "tcp://10.0.0.3:4000": fn()}

        def close(self):
            self.closed = True

    client = Client()
    with pytest.raises(campaign_store.CampaignError, match="10.0.0.2") as exc:
        campaign_cluster.check_workers(client)
    assert "10.0.0.3" not in str(exc.value) and client.closed
