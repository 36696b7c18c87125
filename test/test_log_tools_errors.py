"""Path and resource errors of the command-line tools (docs/guides/log-tools.md, "Path and resource errors"): each case
that gave a traceback, a misleading message or a leftover file now gives a clear error before anything
runs, and a nonzero exit status.

* ``recorder -p output:=''`` / a directory / no such directory / an unwritable place / an existing
  file (the real node over rclpy, its own ROS_DOMAIN_ID);
* ``reproduce --out <a file>`` and ``--out /proc/x``; ``run_examples`` likewise;
* ``reproduce --duration 1e7``: refused with its estimate (time, memory, disk) before it starts;
* ``replay <a directory> [--report DIR]``: "is a directory", not "does not exist";
* ``recover`` on a full disk (ENOSPC from the output file, also when the buffered data are flushed
  on close): no ``*.part`` / ``*.recovering*`` left behind;
* the recorder's writer creates ``<output>.part`` exclusively (O_EXCL) and never replaces an
  output file that appeared while it was recording.
"""

import errno
import importlib
import io
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ros_processes import installed_or_module, new_domain_id  # noqa: E402

from marine_adaptive_control.logs.mcap_io import Ros2McapWriter, recover

pytestmark = pytest.mark.offline

# The module (the package attribute of the same name is the function).
recover_module = importlib.import_module("marine_adaptive_control.logs.mcap_io.recover")

PKG = "marine_adaptive_control"
REPO_ROOT = Path(__file__).resolve().parent.parent


def float64_cdr(value):
    return b"\x00\x01\x00\x00" + struct.pack("<d", value)


def tool(name, module):
    """The installed executable (as ``ros2 run`` finds it), else ``python -m module``."""
    return installed_or_module(name, f"{PKG}.{module}")


def run(argv, timeout=60, **kw):
    return subprocess.run([str(a) for a in argv], capture_output=True, text=True, timeout=timeout, **kw)


def assert_clean_failure(r, *needles, code=None):
    text = r.stdout + r.stderr
    assert r.returncode != 0, text
    if code is not None:
        assert r.returncode == code, text
    assert "Traceback" not in text, text
    for needle in needles:
        assert needle in text, text


def part_file(tmp_path, n=50):
    """A crashed recording: ``run.mcap.part`` with ``n`` flushed messages and no summary."""
    final = tmp_path / "run.mcap"
    w = Ros2McapWriter(final, flush_period_s=0.0)
    ch = w.add_channel("/x", "std_msgs/msg/Float64", [{}])
    for i in range(n):
        w.write(ch, float64_cdr(float(i)), i * 1000)
    w.flush()
    return final.with_name("run.mcap.part")


# --- recorder --------------------------------------------------------------------------------------

@pytest.fixture
def recorder_cmd():
    pytest.importorskip("rclpy")
    return tool("recorder", "ros.nodes.recorder")


@pytest.mark.parametrize("case", ["empty", "quoted_empty", "directory", "no_directory", "unwritable",
                                  "exists"])
def test_recorder_output_errors_are_clear_and_exit_nonzero(recorder_cmd, tmp_path, case):
    existing = tmp_path / "old.mcap"
    existing.write_bytes(b"keep me")
    output, needle, code = {
        "empty": ("", "invalid ROS arguments", 2),
        "quoted_empty": ("''", "names no file", 2),
        "directory": (str(tmp_path), "is a directory", 2),
        "no_directory": (str(tmp_path / "missing" / "run.mcap"), "no directory", 2),
        "unwritable": ("/proc/run.mcap", "cannot record", 1),
        "exists": (str(existing), "refusing to overwrite", 1),
    }[case]
    env = dict(os.environ, ROS_DOMAIN_ID=str(new_domain_id()))   # the allocator: never another test's domain
    r = run(recorder_cmd + ["--ros-args", "-p", f"output:={output}"], env=env, timeout=60)
    assert_clean_failure(r, needle, code=code)
    assert existing.read_bytes() == b"keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.mcap"]


def test_writer_creates_the_part_file_exclusively(tmp_path, monkeypatch):
    out = tmp_path / "run.mcap"
    part = tmp_path / "run.mcap.part"
    part.write_bytes(b"crash evidence")
    # Even when the existence check is fooled (another recorder creates the file right after it),
    # the open itself refuses: O_EXCL.
    monkeypatch.setattr(Path, "exists", lambda self: False)
    with pytest.raises(FileExistsError):
        Ros2McapWriter(out)
    monkeypatch.undo()
    assert part.read_bytes() == b"crash evidence" and not out.exists()


def test_writer_never_replaces_an_output_that_appeared_while_recording(tmp_path):
    out = tmp_path / "run.mcap"
    w = Ros2McapWriter(out, flush_period_s=None, fsync=False)
    ch = w.add_channel("/x", "std_msgs/msg/Float64", [{}])
    assert w.write(ch, float64_cdr(1.0), 1000)
    out.write_bytes(b"someone else")
    assert w.close() == tmp_path / "run.mcap.part"
    assert isinstance(w.error, FileExistsError)
    assert out.read_bytes() == b"someone else"
    assert recover(tmp_path / "run.mcap.part", tmp_path / "fixed.mcap").messages_total == 1


@pytest.mark.parametrize("bad", ["", ".", str(Path("/"))])
def test_writer_refuses_a_path_that_names_no_file(tmp_path, bad):
    from marine_adaptive_control.logs.mcap_io import McapWriterError
    with pytest.raises(McapWriterError):
        Ros2McapWriter(bad)
    with pytest.raises(McapWriterError, match="directory"):
        Ros2McapWriter(tmp_path)


# --- reproduce / run_examples ----------------------------------------------------------------------

REPRODUCE = [sys.executable, "-m", f"{PKG}.cli.reproduce"]


@pytest.mark.parametrize("cli", ["reproduce", "run_examples"])
def test_out_that_is_a_file_or_uncreatable_is_refused_before_anything_runs(tmp_path, cli):
    afile = tmp_path / "afile"
    afile.write_text("x")
    argv = [sys.executable, "-m", f"{PKG}.cli.{cli}"]
    for out, needle in ((afile, "is not a directory"), ("/proc/x", "cannot write to /proc/x")):
        t0 = time.monotonic()
        r = run(argv + ["--out", out])
        assert_clean_failure(r, f"--out {out}", needle, code=2)
        assert time.monotonic() - t0 < 20          # refused at once: no run happened
    assert afile.read_text() == "x"


def test_impossible_duration_is_refused_with_its_estimate(tmp_path):
    t0 = time.monotonic()
    r = run(REPRODUCE + ["--duration", "1e7", "--out", tmp_path], timeout=60)
    assert time.monotonic() - t0 < 30
    assert_clean_failure(r, "refused", "100,000,001 samples", "GiB of memory", "available", "--force", code=2)
    assert not (tmp_path / "rov_speed" / "summary.json").exists()


def test_estimate_follows_samples_and_row_size_and_the_machine(tmp_path, monkeypatch):
    from marine_adaptive_control.runs import run_budget
    from marine_adaptive_control.runs.settings import load_yaml

    s = load_yaml(REPO_ROOT / "config" / "rov_speed.yaml").replace(duration_s=1e5)
    e = run_budget.estimate_run(s, plots=False)
    samples = int(round(1e5 * s.sample_rate_hz)) + 1
    assert e["samples"] == samples
    assert e["memory_bytes"] == int(2 * samples * e["row_bytes"] * run_budget.LOG_COPIES[False]
                                    + run_budget.BASE_MEMORY_BYTES)
    assert e["time_s"] == pytest.approx(2 * samples * e["step_s"])
    assert 1e-6 < e["step_s"] < 0.1
    monkeypatch.setattr(run_budget, "available_memory", lambda: 10 * e["memory_bytes"])
    fits = dict(e, time_s=10.0)
    assert run_budget.budget_problem(fits, tmp_path) is None
    monkeypatch.setattr(run_budget, "available_memory", lambda: e["memory_bytes"])
    assert "does not fit in memory" in run_budget.budget_problem(fits, tmp_path)
    monkeypatch.setattr(run_budget, "available_memory", lambda: 10 * e["memory_bytes"])
    assert "longer than" in run_budget.budget_problem(dict(e, time_s=1e6), tmp_path)
    assert "does not fit on disk" in run_budget.budget_problem(dict(fits, disk_bytes=2**62), tmp_path)
    assert run_budget.available_memory() > 0


# --- replay / recover -----------------------------------------------------------------------------

def test_replay_of_a_directory_says_it_is_a_directory(tmp_path):
    replay = tool("replay", "ros.nodes.replay")
    for extra in (["--report", tmp_path / "rep"], []):
        r = run(replay + [tmp_path] + extra)
        assert_clean_failure(r, "is a directory", code=2)
        assert "does not exist" not in r.stderr
    r = run(replay + [tmp_path / "missing.mcap", "--report", tmp_path / "rep"])
    assert_clean_failure(r, "does not exist", code=2)
    log = part_file(tmp_path)
    afile = tmp_path / "afile"
    afile.write_text("x")
    r = run(replay + [log, "--report", afile])
    assert_clean_failure(r, "is a file, not a directory", code=2)
    r = run(replay + [log, "--report", "/proc/x"])
    assert_clean_failure(r, "cannot write the report to /proc/x", code=1)


class _FullDiskFile(io.FileIO):
    """A real file on a full disk: every write fails with ENOSPC, as on a full tmpfs. The buffered
    writer above it then still holds the header when the file is closed, so close() fails too --
    which on main skipped the removal of the temporary file.
    """

    CAPACITY = 0

    def write(self, b):
        room = self.CAPACITY - self.tell()
        if len(b) > room:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self.name)
        return super().write(b)


def _full_disk_open(path, mode="rb", *args, **kwargs):
    assert "w" in mode
    return io.BufferedWriter(_FullDiskFile(path, "w"))


def test_recover_on_a_full_disk_leaves_nothing_behind(tmp_path, monkeypatch, capsys):
    from marine_adaptive_control.cli.recover import main as recover_main

    part = part_file(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    monkeypatch.setattr(recover_module, "open", _full_disk_open, raising=False)
    with pytest.raises(OSError) as info:
        recover(part, tmp_path / "run.mcap")
    assert info.value.errno == errno.ENOSPC
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert recover_main([str(part)]) == 1                      # IN.mcap.part -> IN.mcap
    assert "cannot write" in capsys.readouterr().err
    assert recover_main([str(part), "-o", str(tmp_path / "other.mcap")]) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    monkeypatch.undo()
    assert recover_main([str(part)]) == 0
    assert (tmp_path / "run.mcap").is_file() and part.is_file()


def test_recover_output_problems_are_found_before_reading(tmp_path, capsys):
    from marine_adaptive_control.cli.recover import main as recover_main

    part = part_file(tmp_path)
    assert recover_main([str(part), "-o", str(tmp_path)]) == 1
    assert "is a directory" in capsys.readouterr().err
    assert recover_main([str(part), "-o", str(tmp_path / "no" / "x.mcap")]) == 1
    assert "no directory" in capsys.readouterr().err
    assert recover_main([str(part), "-o", str(part)]) == 1
    assert "is the input" in capsys.readouterr().err


def test_python_m_mcap_io_recover_is_the_same_command(tmp_path, capsys):
    from marine_adaptive_control.logs.mcap_io.__main__ import main

    part = part_file(tmp_path)
    assert main(["recover", str(part), str(tmp_path)]) == 1     # the recover command's own check
    assert "recover: output" in capsys.readouterr().err
    assert main(["recover", str(part), str(tmp_path / "fixed.mcap")]) == 0
    assert "recover: recovered ->" in capsys.readouterr().out


def test_a_log_the_settings_cannot_describe_is_a_clear_report_error(tmp_path, monkeypatch, capsys):
    """Seen once over DDS under heavy load: samples spanning 1.8e9 s made the report's
    ``settings.replace(duration_s=...)`` raise SettingsError through ``replay --report`` (a traceback).
    Any such failure while summarizing is now a LogReportError with the reason.
    """
    from marine_adaptive_control.logs import log_report
    from marine_adaptive_control.ros.nodes.replay import main as replay_main
    from marine_adaptive_control.runs.settings import SettingsError

    def span_too_long(*args, **kwargs):
        raise SettingsError("duration_s: 1.79743e+09 is above the maximum 1e+07")

    monkeypatch.setattr(log_report, "load_log", lambda *a, **k: object())
    monkeypatch.setattr(log_report, "summarize", span_too_long)
    log = part_file(tmp_path)
    with pytest.raises(log_report.LogReportError, match="cannot summarize"):
        log_report.write_report(log, tmp_path / "rep", plots=False)
    assert replay_main([str(log), "--report", str(tmp_path / "rep2"), "--no-plots"]) == 1
    assert "no report" in capsys.readouterr().err
