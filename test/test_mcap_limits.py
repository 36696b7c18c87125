"""Decompression bombs against every log tool (docs/guides/log-tools.md, "Memory limits").

A 50 KB MCAP file whose one zstd chunk expands to 1 GiB, and a 401 KB one with 8 such chunks,
each with an honest chunk header, one that claims too little (1000 bytes) and one that claims too
much (1 TiB), are given to the real command-line tools in a subprocess: ``replay FILE --report
DIR``, ``replay FILE`` (ROS mode; it reads the log before it starts ROS), ``recover`` and
``python -m marine_adaptive_control.logs.mcap_io info --tolerant`` (on the same file cut before its
summary, as a killed recorder leaves it, so that it scans). Each must finish within
``TIME_LIMIT_S`` at a peak RSS (``RUSAGE_CHILDREN`` of a fresh helper process that runs only that
tool) of at most ``RSS_LIMIT_MB``, refuse the chunks, and say so (reason and count). On main
before the fix: ``replay --report`` 12 s at 3.2 GB for one chunk, ``recover`` 52 s at 3.2 GB for
eight.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from marine_adaptive_control.logs.mcap_io import read_messages, recover
from marine_adaptive_control.logs.mcap_io.records import MAX_CHUNK_BYTES, decompress
from marine_adaptive_control.logs.mcap_io.scan import Scanner

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mcap_bombs import GIB, compressed_chunk_data, write_bomb  # noqa: E402
from ros_processes import installed_or_module  # noqa: E402

pytestmark = [pytest.mark.offline, pytest.mark.slow]

PKG = "marine_adaptive_control"
RSS_LIMIT_MB = 400
TIME_LIMIT_S = 10.0
DECLARED = {"honest": None, "too_small": 1000, "too_large": 1 << 40}

# Runs argv[1:] as a child and prints its peak RSS (KiB on Linux) and wall time as JSON.
_MEASURE = (
    'import json, resource, subprocess, sys, time\n'
    't = time.monotonic()\n'
    'r = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n'
    'dt = time.monotonic() - t\n'
    'rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss\n'
    'print(json.dumps({"rc": r.returncode, "rss_kb": rss, "s": dt, "out": r.stdout, "err": r.stderr}))\n'
)


#: The tools' modules, run with ``python -m`` outside the colcon install.
TOOL_MODULES = {"replay": "marine_adaptive_control.ros.nodes.replay", "recover": "marine_adaptive_control.cli.recover"}


def tool(name):
    """The installed executable (as ``ros2 run`` finds it), else the module."""
    return installed_or_module(name, TOOL_MODULES[name])


def measured(argv, env=None):
    out = subprocess.run([sys.executable, "-c", _MEASURE] + [str(a) for a in argv],
                         capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def bombs(tmp_path_factory):
    d = tmp_path_factory.mktemp("bombs")
    files = {}
    for n_chunks in (1, 8):
        for kind, declared in DECLARED.items():
            path = d / f"bomb{n_chunks}_{kind}.mcap"
            write_bomb(path, n_chunks=n_chunks, declared=declared)
            files[n_chunks, kind] = path
            part = d / f"bomb{n_chunks}_{kind}.mcap.part"
            write_bomb(part, n_chunks=n_chunks, declared=declared, finished=False)
            files[n_chunks, kind, "part"] = part
    return files


def test_the_bomb_files_are_small_and_expand_over_20000_fold(bombs):
    data, _ = compressed_chunk_data(GIB)
    assert len(data) * 20000 < GIB                           # expands > 20 000-fold
    assert bombs[1, "honest"].stat().st_size < 64 * 1024
    assert bombs[8, "honest"].stat().st_size < 512 * 1024


@pytest.mark.parametrize("declared", DECLARED)
@pytest.mark.parametrize("n_chunks", [1, 8])
def test_every_log_tool_refuses_bombs_in_bounded_memory_and_time(bombs, tmp_path, n_chunks, declared):
    path = bombs[n_chunks, declared]
    config = Path(__file__).resolve().parent.parent / "config" / "rov_speed.yaml"
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + n_chunks + 2 * list(DECLARED).index(declared)))
    runs = {
        "replay --report": tool("replay") + [path, "--report", tmp_path / "rep", "--no-plots",
                                             "--config", config],
        "replay": tool("replay") + [path, "--rate", "1000", "--ack-timeout", "0.5"],
        "recover": tool("recover") + [path, "-o", tmp_path / "fixed.mcap"],
        "info --tolerant": [sys.executable, "-m", f"{PKG}.logs.mcap_io", "info", "--tolerant",
                            bombs[n_chunks, declared, "part"]],
        "recover .part": tool("recover") + [bombs[n_chunks, declared, "part"], "-o",
                                            tmp_path / "fixed_part.mcap"],
    }
    for name, argv in runs.items():
        r = measured(argv, env=env)
        rss_mb = r["rss_kb"] / 1024
        where = f'{name} on {path.name}: {r["s"]:.1f} s, {rss_mb:.0f} MB, rc {r["rc"]}\n{r["err"][-2000:]}'
        assert rss_mb <= RSS_LIMIT_MB, where
        assert r["s"] <= TIME_LIMIT_S, where
        assert "Traceback" not in r["err"] + r["out"], where
        text = r["out"] + r["err"]
        assert f"{n_chunks} chunks refused" in text, where
        assert ("more than the limit" in text) != (declared == "too_small"), where
        assert ("expands past the 1000 bytes" in text) == (declared == "too_small"), where
    summary = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert summary["log"]["chunks_refused"] == n_chunks
    assert summary["log"]["messages_per_topic"] == {"/bomb": 0}


@pytest.mark.parametrize("declared", DECLARED)
def test_library_calls_count_and_refuse_every_bomb_chunk(bombs, tmp_path, declared):
    path = bombs[8, declared]
    scanner = Scanner(path)
    assert not [r for r in scanner.records() if type(r).__name__ == "Message"]
    assert scanner.report.chunks_refused == 8 and not scanner.report.complete
    assert all(d.refused and d.messages_salvaged == 0 for d in scanner.report.damaged_chunks)
    report = recover(path, tmp_path / "fixed.mcap")
    assert report.chunks_refused == 8 and report.messages_total == 0
    assert list(read_messages(path, tolerant=True)) == []
    with pytest.raises(Exception) as info:
        list(read_messages(path))
    assert type(info.value).__name__ == "McapReadError"
    assert ("more than the limit" in str(info.value)) != (declared == "too_small")


def test_decompression_never_produces_more_than_the_declared_size_plus_one():
    data, crc = compressed_chunk_data(64 * 2**20)
    out, problem, overrun = decompress("zstd", data, 64 * 2**20, limit=64 * 2**20)
    assert (len(out), problem, overrun) == (64 * 2**20, None, False)
    for size in (0, 1000, 2**20 + 1):
        out, problem, overrun = decompress("zstd", data, size)
        assert overrun and out == b"" and f"past the {size} bytes" in problem
    lz4_frame = pytest.importorskip("lz4.frame")
    blob = lz4_frame.compress(bytes(8 * 2**20))
    out, problem, overrun = decompress("lz4", blob, 4096)
    assert overrun and out == b""
    out, problem, overrun = decompress("lz4", blob, 8 * 2**20)
    assert (len(out), problem, overrun) == (8 * 2**20, None, False)
    assert MAX_CHUNK_BYTES == 32 * 2**20


def _small_log(tmp_path):
    import struct

    from marine_adaptive_control.logs.mcap_io import Ros2McapWriter
    path = tmp_path / "small.mcap"
    with Ros2McapWriter(path, chunk_size=200, flush_period_s=None, fsync=False) as w:
        ch = w.add_channel("/a", "std_msgs/msg/Float64", [{}])
        for i in range(40):
            w.write(ch, b"\x00\x01\x00\x00" + struct.pack("<d", i), 10**9 + (40 - i) * 1000)
    return path


def test_intact_files_are_read_by_the_mcap_stream_reader_damaged_ones_by_the_scanner(tmp_path, monkeypatch):
    import mcap.stream_reader

    import marine_adaptive_control.logs.mcap_io.reader as reader_module
    used = []

    class SpyStreamReader(mcap.stream_reader.StreamReader):
        def __init__(self, *args, **kwargs):
            used.append(kwargs)
            super().__init__(*args, **kwargs)

    class SpyScanner(Scanner):
        def __init__(self, *args, **kwargs):
            used.append("scanner")
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(reader_module, "StreamReader", SpyStreamReader)
    monkeypatch.setattr(reader_module, "Scanner", SpyScanner)
    path = _small_log(tmp_path)
    got = list(read_messages(path, tolerant=True))
    assert [m[2] for m in got] == sorted(10**9 + (40 - i) * 1000 for i in range(40))   # log-time order
    assert used == [{"emit_chunks": True, "validate_crcs": True, "record_size_limit": path.stat().st_size}]
    blob = bytearray(path.read_bytes())
    blob[200] ^= 0xFF                                  # inside the first chunk: its CRC fails
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(blob))
    used.clear()
    with pytest.raises(Exception) as info:
        list(read_messages(damaged))
    assert type(info.value).__name__ == "McapReadError" and used[1:] == []
    used.clear()
    from marine_adaptive_control.logs.mcap_io import ReadReport
    report = ReadReport()
    salvaged = list(read_messages(damaged, tolerant=True, report=report))
    assert used[1:] == ["scanner"] and 0 < len(salvaged) <= 40 and report.problems


def test_many_chunks_under_the_limit_are_refused_by_the_in_memory_tools(tmp_path):
    """160 honest 32 MiB chunks (5 GiB of messages in a 272 KB file): each chunk is within the
    per-chunk limit, so ``replay`` and the report stop at their in-memory limit instead
    (TOOL_MEMORY_LIMIT_BYTES, ``--max-memory-mb``).
    """
    path = tmp_path / "many.mcap"
    write_bomb(path, n_chunks=160, expanded=MAX_CHUNK_BYTES)
    assert path.stat().st_size < 300 * 1024
    config = Path(__file__).resolve().parent.parent / "config" / "rov_speed.yaml"
    runs = {
        "replay --report": tool("replay") + [path, "--report", tmp_path / "rep", "--no-plots",
                                             "--config", config],
        "replay": tool("replay") + [path, "--rate", "1000"],
    }
    for name, argv in runs.items():
        r = measured(argv, env=dict(os.environ, ROS_DOMAIN_ID="149"))
        rss_mb = r["rss_kb"] / 1024
        where = f'{name}: {r["s"]:.1f} s, {rss_mb:.0f} MB, rc {r["rc"]}\n{r["err"][-2000:]}'
        assert r["rc"] == 1 and "in-memory limit" in r["err"], where
        assert rss_mb <= RSS_LIMIT_MB and r["s"] <= TIME_LIMIT_S, where
        assert "Traceback" not in r["err"], where
