"""The main job's runs: each example's nodes started as ROS 2 processes over DDS, then reported from the log.

:func:`run_example` starts, for one example and sensor profile, the recorder, controller, reference publisher
and simulator the way ``ros2 run`` would (:func:`executable`: ``<prefix>/lib/marine_adaptive_control/<exe>``
through the ament index), in the example's namespace on its own ``ROS_DOMAIN_ID`` with localhost-only
discovery; stops them when the simulator has simulated ``duration_s``; and writes the summary and figures
made from the MCAP log (the example's registry entry says which report: :mod:`..logs.log_report` or
:func:`..logs.log_report.write_pose_report`). :func:`summary_table` is the Markdown table of every run. ``run_examples``
(its command line) runs these for every example and profile asked for.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

from ..logs.log_report import LogReportError, write_pose_report, write_report
from ..runs.example_registry import EXAMPLES
from ..runs.settings import load_yaml

PKG = "marine_adaptive_control"


def example_config(example: str) -> Path:
    """The parameter file the nodes of ``example`` run (its registry entry's)."""
    return EXAMPLES[example].config_path()


def executable(name: str) -> list:
    """The command ``ros2 run marine_adaptive_control <name>`` runs."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        exe = Path(get_package_prefix(PKG)) / "lib" / PKG / name
    except PackageNotFoundError:
        raise SystemExit(f"run_examples: package {PKG} is not on AMENT_PREFIX_PATH; source install/setup.bash "
                         "(bash scripts/dev.sh run does)") from None
    if not exe.is_file():
        raise SystemExit(f"run_examples: {exe} is missing; rebuild with bash scripts/dev.sh build")
    return [str(exe)]


class Process:
    def __init__(self, name, argv, env, log_path):
        self.name = name
        self.log = open(log_path, "w")
        self.proc = subprocess.Popen(argv, env=env, stdout=self.log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)

    def stop(self, timeout=10.0):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()
        return self.proc.returncode


def run_example(example: str, out: Path, domain_id: int, timeout_s: float, say, sensors: str = "ideal",
                duration_s: float | None = None) -> dict:
    """One example with one sensor profile over DDS into ``<out>/<example>/<sensors>/``; returns its summary.

    ``duration_s``: simulated duration given to every node instead of the config's ``duration_s``.
    """
    cfg = example_config(example)
    ex_dir = out / example / sensors
    ex_dir.mkdir(parents=True, exist_ok=True)
    mcap = ex_dir / f"{example}.mcap"
    for stale in (mcap, mcap.with_name(mcap.name + ".part")):
        if stale.exists():
            stale.unlink()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    entry = EXAMPLES[example]
    ns = entry.namespace
    common = ["--ros-args", "--params-file", str(cfg), "-r", f"__ns:={ns}"]
    if duration_s is not None:
        common += ["-p", f"duration_s:={float(duration_s)!r}"]
    sim_time = ["-p", "use_sim_time:=true"]
    profile = ["-p", f"sensors:={sensors}"]
    procs = []

    def start(name, extra):
        p = Process(name, executable(name) + common + extra, env, ex_dir / f"{name}.log")
        procs.append(p)
        return p

    t0 = time.monotonic()
    try:
        start("recorder", sim_time + ["-p", f"output:={mcap}", "-p", f"config_file:={cfg}", "-p", "lockstep:=true",
                                      "-p", "setpoint_source:=topics"])
        start("controller", sim_time + profile + ["-p", "lockstep:=true", "-p", "setpoint_source:=topics",
                                                  "-p", "lockstep_wait_subscribers:=1"])
        # a 6-DOF pose set-point is one PoseStamped on reference/pose, as a ROS user sends it
        start("reference_publisher", sim_time + (["-p", "vector_setpoints:=true"] if entry.pose_setpoints else []))
        # both wait for the recorder: on the controller's outputs and on the simulator's state topics
        sim = start("simulator", profile + ["-p", "lockstep:=true", "-p", "exit_when_done:=true",
                                            "-p", "lockstep_wait_subscribers:=1"])
        say(f"[run_examples] {example} ({sensors} sensors): simulator, controller, reference_publisher, recorder "
            f"started in {ns} (ROS_DOMAIN_ID={domain_id}); logs in {ex_dir}")
        while sim.proc.poll() is None:
            if time.monotonic() - t0 > timeout_s:
                raise SystemExit(f"run_examples: {example} did not finish within {timeout_s:g} s; see {ex_dir}/*.log")
            dead = [p.name for p in procs if p.proc.poll() not in (None, 0)]
            if dead:
                raise SystemExit(f"run_examples: {', '.join(dead)} exited early; see {ex_dir}/*.log")
            time.sleep(0.2)
        if sim.proc.returncode != 0:
            raise SystemExit(f"run_examples: the simulator failed (exit {sim.proc.returncode}); "
                             f"see {ex_dir}/simulator.log")
    finally:
        codes = {p.name: p.stop() for p in reversed(procs)}
    wall = time.monotonic() - t0
    if codes.get("recorder") not in (0, None) or not mcap.exists():
        raise SystemExit(f"run_examples: the recorder did not finish {mcap} (exit {codes.get('recorder')})")
    if entry.summary == "thrusters_and_pose":
        try:
            summary = write_pose_report(mcap, ex_dir, example=entry, namespace=ns, duration_s=duration_s)
        except LogReportError as exc:
            raise SystemExit(f"run_examples: {example}: {exc}") from None
    else:
        settings = load_yaml(cfg)
        if duration_s is not None:
            settings = settings.replace(duration_s=float(duration_s))
        summary = write_report(mcap, ex_dir, settings=settings, namespace=ns)
    summary["sensors"] = sensors
    summary["ros_run"] = {"wall_time_s": wall, "domain_id": domain_id, "namespace": ns, "mcap": str(mcap),
                          "exit_codes": codes, "sensors": sensors}
    (ex_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    return summary


def _fmt(x):
    return "never" if x is None else f"{x:.1f} s"


def summary_table(results: dict) -> str:
    """A Markdown table of the runs' summaries (``results[example][profile]``), all from the MCAP files."""
    lines = ["| example | sensors | final estimates (error vs truth) | every estimate within 5 % / 2 % from | "
             "RMS tracking error, measured / true (2nd half) | wall time |", "|---|---|---|---|---|---|"]
    spatial = []
    for example, runs in results.items():
        for profile, s in runs.items():
            if "adaptive" in s:   # a 6-DOF run: its own table below
                spatial.append((example, profile, s))
                continue
            est = ", ".join(f"{k} = {v:.4g} ({100 * (v / s['true_values'][k] - 1):+.2f} %)"
                            for k, v in s["final_estimates"].items())
            st = s["settling_time_s"]
            rms = f"{s['rms_tracking_error']:.3g} / {s['rms_tracking_error_true']:.3g} ({s['rms_tracking_error_name']})"
            lines.append(f"| {example} | {profile} | {est} | {_fmt(st['5%'])} / {_fmt(st['2%'])} | {rms} | "
                         f"{s['ros_run']['wall_time_s']:.1f} s |")
    if len(lines) == 2:   # no 1-DOF run: no empty table
        lines = []
    if spatial:
        lines += [""] if lines else []
        lines += ["| example | sensors | simulated | every T̂ within 5 % from | largest T̂ error from 120 s | "
                  "position RMS / max (2nd half) | attitude RMS / max (2nd half) | wall time |",
                  "|---|---|---|---|---|---|---|---|"]
        for example, profile, s in spatial:
            a = s["adaptive"]
            late = s["T_hat_error_pct"]["max_from"].get("120")
            late = "—" if late is None else f"{max(late.values()):.2f} %"
            lines.append(f"| {example} | {profile} | {s['duration_recorded_s']:.0f} s | "
                         f"{_fmt(a['T_hat_within_5pct_from_s'])} | {late} | "
                         f"{100 * a['position_rms_m']:.3g} / {100 * a['position_max_m']:.3g} cm | "
                         f"{a['attitude_rms_deg']:.3g} / {a['attitude_max_deg']:.3g}° | "
                         f"{s['ros_run']['wall_time_s']:.1f} s |")
    return "\n".join(lines) + "\n"
