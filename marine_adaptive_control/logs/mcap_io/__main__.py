"""``python -m marine_adaptive_control.logs.mcap_io``: inspect, repair, refresh ``msg_defs``.

info FILE [--tolerant]      channels, types, QoS and counts (tolerant: scan a damaged file)
recover SRC DST             the `recover` command (nodes/recover.py): repair a damaged file
refresh-msg-defs DIR        copy the installed Jazzy .msg files of PUBLISHED_TYPES to DIR
"""

import argparse
import sys

from ...cli.recover import main as recover_main
from .errors import McapIoError
from .msgdefs import copy_installed_defs
from .reader import read_summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m marine_adaptive_control.logs.mcap_io",
                                     description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="print channels and counts")
    info.add_argument("file")
    info.add_argument("--tolerant", action="store_true")
    rec = sub.add_parser("recover", help="repair a truncated or damaged file")
    rec.add_argument("src")
    rec.add_argument("dst")
    rec.add_argument("--drop-unverified", action="store_true",
                     help="drop messages of chunks whose CRC failed")
    ref = sub.add_parser("refresh-msg-defs", help="copy installed .msg files")
    ref.add_argument("dir")
    args = parser.parse_args(argv)
    try:
        if args.command == "info":
            s = read_summary(args.file, tolerant=args.tolerant)
            print(f'{s.path}: profile {s.profile!r}, library {s.library!r}, '
                  f'{s.message_count} messages, {len(s.channels)} channels'
                  f'{"" if s.from_index else " (rebuilt by a tolerant scan)"}')
            for ch in s.channels.values():
                print(f"  {ch.topic} [{ch.type_name}] {ch.message_count} msgs")
            for name, _ in s.metadata:
                print(f"  metadata {name!r}")
            if s.report is not None:
                print(s.report.describe())
        elif args.command == "recover":
            # The one recover command (nodes/recover.py imports no rclpy): same checks, output
            # and exit status as `ros2 run marine_adaptive_control recover`.
            return recover_main([args.src, "-o", args.dst]
                                + (["--drop-unverified"] if args.drop_unverified else []))
        else:
            for path in copy_installed_defs(args.dir):
                print(path)
    except McapIoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
