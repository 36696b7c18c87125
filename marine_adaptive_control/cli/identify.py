"""``identify``: estimate a vehicle's parameters θ and thruster time constants T from a recorded run.

    ros2 run marine_adaptive_control identify LOG.mcap [--vehicle NAME] [--out DIR]

Runs the estimator of :mod:`..core.identification` (the adaptive law's updates driven by the
recorded odometry, acceleration, actuator feedback and commands; no control in the loop) and writes
``<out>/summary.json`` (θ̂, T̂, their errors against the true values when the log or ``--true`` gives
them, residuals, what was read) and two PNG figures (convergence of θ̂ and of T̂).

What is read (topics relative to ``--namespace``, each name settable):

* ``odom`` (``nav_msgs/Odometry``, REP-103: pose in ENU, twist in the body FLU frame) → η, v;
* ``accel`` (``geometry_msgs/AccelStamped``, body FLU) → v̇; without it v̇ is the central difference
  of v (say so in the summary: it is noisier);
* ``joint_states`` (``sensor_msgs/JointState``, position by actuator name) → u;
* ``u_c`` (``std_msgs/Float64MultiArray``, one value per actuator) → the command held from the
  newest odometry stamp at or before its receive time.

The vehicle, namespace, true values and initial estimates come from the log's
``marine_adaptive_control.run`` metadata when present (the recorder and :mod:`..logs.offline_log` write
it), else from the options. Vehicles: the registered ones (:mod:`..vehicles`): planar ones through
their ROS embedding (:class:`~..vehicles.VehicleFrames`), 6-DOF ones (``bluerov2_heavy``) as the full
pose (:mod:`..logs.offline_log`'s conversions), starting from their datasheet estimates when they have any.
Messages are read with :mod:`..logs.mcap_io` (tolerant: a damaged file gives what is intact).
"""

from __future__ import annotations

import argparse
import sys

from ..logs.log_identification import IdentifyError, run
from ..runs.run_budget import MAX_UNATTENDED_S


def build_parser():
    ap = argparse.ArgumentParser(
        prog="identify",
        description="Estimate θ and the thruster time constants T of a vehicle from a recorded run (MCAP): "
                    "the adaptive law's updates driven by the recorded odometry, actuator feedback and "
                    "commands, no control in the loop. Writes summary.json and convergence figures.")
    ap.add_argument("log", help="the MCAP file (a ros2 bag from this package or any stack with the same topics)")
    ap.add_argument("--vehicle", help="vehicle key (default: the log's run metadata); a registered vehicle, "
                                      "'bluerov2_heavy' among them")
    ap.add_argument("--out", help="output directory (default out/identify/<log name>)")
    ap.add_argument("--namespace", help="topic namespace (default: the log's run metadata, else none)")
    for kind, what in (("odom", "nav_msgs/Odometry"), ("accel", "geometry_msgs/AccelStamped"),
                       ("joint-states", "sensor_msgs/JointState (actuator state)"),
                       ("command", "std_msgs/Float64MultiArray (u_c)")):
        default = {"joint-states": "joint_states", "command": "u_c"}.get(kind, kind)
        ap.add_argument(f"--{kind}-topic", help=f"{what} topic (default: <namespace>/{default})")
    ap.add_argument("--initial", nargs="*", metavar="NAME=VALUE",
                    help="initial estimates (default: the log's, else the vehicle's datasheet/defaults)")
    ap.add_argument("--true", nargs="*", metavar="NAME=VALUE", help="true values to compare with (default: the log's)")
    ap.add_argument("--forgetting", type=float, default=1.0, help="least-squares forgetting factor in (0, 1] (1)")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    ap.add_argument("--force", action="store_true",
                    help="start even when the estimate (from the log's message counts: time, memory) exceeds the "
                         f"machine's free memory or {MAX_UNATTENDED_S / 3600:g} h")
    ap.add_argument("--quiet", action="store_true", help="print only the summary path")
    return ap


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not 0.0 < args.forgetting <= 1.0:
        parser.error(f"--forgetting must be in (0, 1], got {args.forgetting}")
    try:
        summary = run(args)
    except IdentifyError as exc:
        print(f"identify: error: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        rel = summary["relative_error"]
        worst = max((abs(v), k) for k, v in rel.items() if v is not None) if rel else None
        verdict = (f"largest relative error {worst[0] * 100:.3g} % ({worst[1]})" if worst
                   else "no true values to compare")
        print(f"[identify] {summary['vehicle']}: {summary['samples']} samples over {summary['duration_s']:.1f} s; "
              + verdict, flush=True)
    print(summary["summary_path"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
