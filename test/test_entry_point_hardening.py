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
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from marine_adaptive_control.cli import campaign, reproduce

TB = 10**12


def _argv(out, seed=0, runs=4, batch=2):
    return ["--example", "rov_speed", "--runs", str(runs), "--duration", "5", "--seed", str(seed),
            "--out", str(out), "--batch-size", str(batch), "--workers", "1", "--no-plots", "--quiet"]


def _build(out, seed=0, runs=4, batch=2):
    """A finished campaign folder (every batch done, nothing merged yet); returns its command line."""
    argv = _argv(out, seed, runs, batch)
    args = campaign.build_parser().parse_args(argv)
    definition, _, _ = campaign.resolve(args)
    manifest, _ = campaign.open_campaign(Path(out), definition, batch)
    for b in range(manifest["batches"]):
        result = campaign.run_campaign_batch(definition, campaign._batch_runs(manifest, b))
        campaign.record_batch(Path(out), manifest, definition, b, result)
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
    monkeypatch.setattr(campaign, "connect", lambda *a: pytest.fail("a cluster was started"))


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


def test_a_garbage_part_is_refused_naming_the_file(folder, monkeypatch, capsys):
    out, argv, _ = folder
    _no_cluster(monkeypatch)
    (out / "parts" / "batch-00001.parquet").write_bytes(b"PAR1" + os.urandom(3000) + b"PAR1")
    code, err = _main_code(campaign.main, argv, capsys)
    assert code == 2
    line = _one_line_error(err)
    assert "batch-00001.parquet" in line and "remove it" in line
    assert not (out / "runs.parquet").exists()


def test_a_part_copied_from_another_campaign_is_refused(folder, monkeypatch, capsys):
    out, argv, other = folder
    _no_cluster(monkeypatch)
    shutil.copy(other / "parts" / "batch-00001.parquet", out / "parts" / "batch-00001.parquet")
    code, err = _main_code(campaign.main, argv, capsys)
    assert code == 2
    line = _one_line_error(err)
    assert "batch-00001.parquet" in line and "another campaign" in line
    assert not (out / "runs.parquet").exists()


def test_a_part_of_another_batch_of_the_same_campaign_is_refused(folder, monkeypatch, capsys):
    out, argv, _ = folder
    _no_cluster(monkeypatch)
    shutil.copy(out / "parts" / "batch-00000.parquet", out / "parts" / "batch-00001.parquet")
    code, err = _main_code(campaign.main, argv, capsys)
    assert code == 2
    assert "batch-00001.parquet" in _one_line_error(err)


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
    definition = campaign.read_definition(out)
    cols = campaign.run_campaign_batch(definition, [0, 1, 2, 3])["columns"]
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
