"""``recover``: repair a truncated or damaged MCAP log (e.g. the ``.part`` file of a killed recorder).

    ros2 run marine_adaptive_control recover run.mcap.part            # -> run.mcap
    ros2 run marine_adaptive_control recover damaged.mcap -o fixed.mcap

Every intact schema, channel (with its QoS metadata), message and metadata record is copied into a
valid, indexed MCAP file (:func:`marine_adaptive_control.logs.mcap_io.recover`), and what was found and
lost is printed. Exit status: 0 when something was recovered, 2 when nothing is readable (missing or
empty file, no MCAP magic, no record intact), 1 when the output cannot be written (then nothing is
left behind, not even a temporary file). No rclpy needed. This is the one ``recover`` command;
``python -m marine_adaptive_control.logs.mcap_io recover SRC DST`` runs the same :func:`main`.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..logs.mcap_io import McapIoError, recover
from ..logs.mcap_io.writer import PART_SUFFIX


def _default_output(src: Path) -> Path:
    """``x.mcap.part`` → ``x.mcap``; anything else → ``<stem>.recovered.mcap``."""
    if src.name.endswith(PART_SUFFIX) and len(src.name) > len(PART_SUFFIX):
        return src.with_name(src.name[: -len(PART_SUFFIX)])
    stem = src.name[:-5] if src.name.endswith(".mcap") else src.name
    return src.with_name(stem + ".recovered.mcap")


def _output_problem(src: Path, dst: Path):
    """Why ``dst`` cannot be the repaired copy of ``src`` (checked before anything is read), or None."""
    if src.exists() and dst.exists() and src.resolve() == dst.resolve():
        return f"output {dst} is the input; give another with -o"
    if dst.is_dir():
        return f"output {dst} is a directory; give a file name with -o"
    parent = dst.parent
    if not parent.is_dir():
        return f"cannot write {dst}: {parent} is not a directory" if parent.exists() else \
            f"cannot write {dst}: no directory {parent}"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot write {dst}: {parent} is not writable"
    return None


def build_parser():
    """The argument parser of this command (also used to generate docs/reference/cli.md)."""
    parser = argparse.ArgumentParser(prog="recover", description=__doc__.splitlines()[0])
    parser.add_argument("input", help="damaged MCAP file (.mcap or .mcap.part)")
    parser.add_argument("-o", "--output", help="repaired file (default: IN.mcap for IN.mcap.part, "
                        "else IN.recovered.mcap); replaced if it exists")
    parser.add_argument("--drop-unverified", action="store_true",
                        help="drop the messages of chunks whose CRC failed instead of keeping what parses")
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    src = Path(args.input)
    dst = Path(args.output) if args.output else _default_output(src)
    problem = _output_problem(src, dst)
    if problem is not None:
        print(f"recover: {problem}", file=sys.stderr)
        return 1
    try:
        # recover() writes a temporary file beside dst (never the input itself) and renames it;
        # on any error (full disk, ...) it removes the temporary file again.
        report = recover(src, dst, keep_unverified=not args.drop_unverified)
    except McapIoError as exc:
        print(f"recover: nothing readable in {src}: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"recover: cannot write {dst}: {exc}", file=sys.stderr)
        return 1
    print(report.describe())
    nothing = report.messages_total == 0 and report.channels == 0 and report.metadata == 0
    print(f"recover: {'NOTHING recovered' if nothing else 'recovered'} -> {dst} ({report.bytes_written} bytes)")
    return 2 if nothing else 0


if __name__ == "__main__":
    sys.exit(main())
