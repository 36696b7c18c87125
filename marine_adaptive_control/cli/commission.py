"""``commission``: a controller parameter file from a rough vehicle description.

    ros2 run marine_adaptive_control commission frigate.yaml -o frigate_params.yaml
    reproduce --example ship_heading --config frigate_params.yaml --true m=150 d=5.56 T=1

Reads and validates the description (:mod:`marine_adaptive_control.runs.commissioning`), derives gains,
projection box, reference model, adaptation gains and the excitation program by the rules of
docs/theory/commissioning.md, checks the sampled-loop bound, and writes a ROS 2 parameter file that the
controller node (``--ros-args --params-file``), ``reproduce --config`` and ``campaign --config`` read.
Prints a summary (``--json``: as JSON). Exit status: 0 written; 2 a bad description or no design fits (one
line on stderr says why); 1 the output cannot be written.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .. import __version__
from ..core.commissioning import CommissioningError
from ..runs.commissioning import DescriptionError, commission, load_description, params_text


def build_parser():
    """The argument parser of this command (also used to generate docs/reference/cli.md)."""
    parser = argparse.ArgumentParser(prog="commission", description=__doc__.splitlines()[0],
                                     epilog="The description's keys: docs/guides/your-own-vehicle.md; the rules: "
                                            "docs/theory/commissioning.md.")
    parser.add_argument("description", help="vehicle description (YAML): kind, rough parameters with their "
                        "uncertainty factors, actuator limits and time constant, sensors, sample rate, set-points")
    parser.add_argument("-o", "--output", required=True, help="parameter file to write (replaced if it exists)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        result = commission(load_description(args.description))
    except (DescriptionError, CommissioningError) as exc:
        print(f"commission: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.output)
    try:
        out.write_text(params_text(result))
    except OSError as exc:
        print(f"commission: cannot write {out}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    summary = {**result.summary(), "params_file": str(out)}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"[commission] {summary['name']} ({summary['vehicle']}): τ_v {summary['tau_v_s']:.4g} s, "
              f"ω_b {summary['bandwidth_rad_s']:.4g} rad/s, adaptation time {summary['adaptation_time_s']:.4g} s")
        for line in summary["notes"]:
            print(f"  {line}")
        print(f"[commission] wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
