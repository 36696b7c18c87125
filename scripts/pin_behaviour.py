"""Pin the package's observable results, so a restructuring can show that it changed nothing.

Runs, through the installed command-line tools exactly as a user would:

* ``reproduce`` for every example and sensor profile it accepts (its ``summary.json``);
* the held-out seed-7 campaign rows of docs/notes/campaign-measurements.md (``campaign``: the ROV and the
  ship, ideal 1000 x 300 s, typical and harsh 200 x 600 s, the wide space of the guide) and a small BlueROV2 campaign;
* optionally (``--with-ros``) the main job over DDS (``run_examples``), its ``summary.json`` files (wall-clock
  runs, not reproducible bit for bit: ``--compare`` lists their differences as INFO, not counted).

and writes one JSON: every number of every summary (wall-clock times dropped) and, for each campaign, the
per-run table's digest (every numeric column, in run order) and its ``criteria``. ``--compare OLD.json`` then
reports every figure that differs from OLD by more than ``--rel`` (default 1e-12, relative) and exits 1 if any
does. Progress goes to stderr.

    python scripts/pin_behaviour.py --out /tmp/pins-before.json
    python scripts/pin_behaviour.py --out /tmp/pins-after.json --compare /tmp/pins-before.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: keys whose values depend on the machine, not on the code's numbers
VOLATILE = ("wall", "elapsed", "duration_wall", "cpu_s", "seconds_wall", "timestamp", "created", "path", "out",
            "config", "host", "version", "python", "command")

WIDE = ["--true-range", "0.5:2", "T=0.1s:3s", "--initial-range", "0.25:4",
        "--set", "adaptation.T_min=[0.02]", "adaptation.T_max=[15]"]
CAMPAIGNS = {
    # name: arguments after `campaign`
    **{f"{ex}-ideal-seed7": ["--example", ex, "--runs", "1000", "--duration", "300", "--seed", "7",
                             "--sensors", "ideal", *WIDE] for ex in ("rov_speed", "ship_heading")},
    **{f"{ex}-{p}-seed7": ["--example", ex, "--runs", "200", "--duration", "600", "--seed", "7",
                           "--sensors", p, *WIDE]
       for ex in ("rov_speed", "ship_heading") for p in ("typical", "harsh")},
    "bluerov2_heavy-ideal-seed7": ["--example", "bluerov2_heavy", "--runs", "4", "--duration", "60", "--seed", "7",
                                   "--sensors", "ideal"],
}
REPRODUCE = ([(ex, p) for ex in ("rov_speed", "ship_heading") for p in ("ideal", "typical", "harsh")]
             + [("vessel_velocity", "ideal"), ("vessel_position", "ideal"),
                ("bluerov2_heavy", "ideal"), ("bluerov2_heavy", "typical")])


def _volatile(key: str) -> bool:
    k = key.lower()
    return any(v in k for v in VOLATILE)


def _clean(obj):
    """The summary with wall-clock, date and path fields dropped (recursively)."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()
                if not _volatile(str(k)) and not (isinstance(v, str) and ("/pins-" in v or str(k).endswith("_utc")))}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    return obj


def _tool(name: str) -> str:
    root = Path(__file__).resolve().parent.parent     # this checkout's own build first
    cand = root / "install" / "marine_adaptive_control" / "lib" / "marine_adaptive_control" / name
    if cand.exists():
        return str(cand)
    found = shutil.which(name)
    if found:
        return found
    sys.exit(f"pin_behaviour: cannot find the '{name}' command (run `bash scripts/dev.sh setup` and source "
             "install/setup.bash)")


def _run(cmd, cwd):
    t0 = time.monotonic()
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.stderr.write(done.stdout[-3000:] + done.stderr[-3000:])
        raise SystemExit(f"pin_behaviour: {' '.join(cmd[:4])} … exited {done.returncode}")
    return time.monotonic() - t0


def _table_digest(parquet: Path) -> dict:
    import pyarrow.parquet as pq

    table = pq.read_table(parquet)
    h = hashlib.sha256()
    cols = {}
    for name in sorted(table.column_names):
        if _volatile(name):
            continue
        col = table.column(name).to_pylist()
        h.update(name.encode())
        h.update(json.dumps(col, default=str).encode())
        nums = [x for x in col if isinstance(x, (int, float)) and not isinstance(x, bool)]
        if nums:
            cols[name] = math.fsum(float(x) for x in nums if math.isfinite(float(x)))
    return {"rows": table.num_rows, "sha256": h.hexdigest(), "column_sums": cols}


def pin(with_ros: bool, only: str | None) -> dict:
    out: dict = {"reproduce": {}, "campaign": {}, "main_job": {}}
    with tempfile.TemporaryDirectory(prefix="pins-") as tmp:
        tmp = Path(tmp)
        for ex, prof in REPRODUCE:
            key = f"{ex}-{prof}"
            if only and only not in key:
                continue
            d = tmp / "reproduce" / key
            s = _run([_tool("reproduce"), "--example", ex, "--sensors", prof, "--out", str(d), "--no-plots",
                      "--quiet"], tmp)
            summary = json.loads(next(d.rglob("summary.json")).read_text())
            out["reproduce"][key] = _clean(summary)
            print(f"[pin] reproduce {key}: {s:.1f} s", file=sys.stderr, flush=True)
        for key, args in CAMPAIGNS.items():
            if only and only not in key:
                continue
            d = tmp / "campaign" / key
            s = _run([_tool("campaign"), *args, "--workers", "2", "--out", str(d)], tmp)
            report = json.loads((d / "campaign.json").read_text())
            out["campaign"][key] = {"runs": _table_digest(d / "runs.parquet"),
                                    "criteria": _clean(report.get("criteria", {}))}
            print(f"[pin] campaign {key}: {s:.1f} s", file=sys.stderr, flush=True)
        if with_ros:
            d = tmp / "main_job"
            s = _run([_tool("run_examples"), "--out", str(d)], tmp)
            for f in sorted(d.rglob("summary.json")):
                out["main_job"][str(f.parent.relative_to(d))] = _clean(json.loads(f.read_text()))
            print(f"[pin] main job: {s:.1f} s", file=sys.stderr, flush=True)
    return out


def _diff(a, b, rel, path=""):
    """Yield (path, old, new) for every leaf that differs beyond ``rel``."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                yield f"{path}/{k}", a.get(k, "<missing>"), b.get(k, "<missing>")
            else:
                yield from _diff(a[k], b[k], rel, f"{path}/{k}")
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            yield from _diff(x, y, rel, f"{path}[{i}]")
    elif (isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool)
          and not isinstance(b, bool)):
        if a == b or (math.isnan(a) and math.isnan(b)):
            return
        if not (math.isfinite(a) and math.isfinite(b)) or abs(a - b) > rel * max(abs(a), abs(b)):
            yield path, a, b
    elif a != b:
        yield path, a, b


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--out", type=Path, required=True, help="where to write the pins (JSON)")
    ap.add_argument("--compare", type=Path, help="earlier pins to compare with; exit 1 on any difference")
    ap.add_argument("--rel", type=float, default=1e-12, help="relative tolerance of --compare (default 1e-12)")
    ap.add_argument("--with-ros", action="store_true", help="also run the main job over DDS (about 3 min)")
    ap.add_argument("--only", help="pin only the items whose name contains this text")
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    pins = pin(args.with_ros, args.only)
    args.out.write_text(json.dumps(pins, indent=1, sort_keys=True))
    print(f"[pin] wrote {args.out}", file=sys.stderr)
    if args.compare is None:
        return 0
    old = json.loads(args.compare.read_text())
    if args.only:   # compare only what was pinned now
        old = {sec: {k: v for k, v in items.items() if k in pins.get(sec, {})} for sec, items in old.items()}
    main_old, main_new = old.pop("main_job", {}), pins.pop("main_job", {})
    diffs = list(_diff(old, pins, args.rel))
    # The main job runs in wall-clock time over DDS: it is not reproducible run to run (two runs of one commit
    # differ by ~1e-3 relative in RMS errors and by up to 2 s in a settling time), so its differences are shown for
    # reading against that spread and do not count.
    for path, a, b in _diff(main_old, main_new, args.rel):
        print(f"INFO /main_job{path}: {a!r} -> {b!r}")
    for path, a, b in diffs:
        print(f"DIFF {path}: {a!r} -> {b!r}")
    print(f"[pin] {len(diffs)} difference(s) beyond rel {args.rel:g}", file=sys.stderr)
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
