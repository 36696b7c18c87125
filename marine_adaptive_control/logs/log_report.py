"""From a recorded MCAP log to the arrays, figures and JSON summary of the offline ``reproduce`` command.

No rclpy: messages are decoded with ``mcap_ros2`` (:func:`~.mcap_io.decode`) from the schemas stored in
the file, so a log can be reported on any machine with numpy, mcap and matplotlib.

Reading is *tolerant* (:func:`~.mcap_io.read_messages` with ``tolerant=True``): a truncated, crashed
(``.part``) or corrupted file gives what is intact, and :attr:`LogData.notes` / the ``log`` section of
the summary say what was lost. Nothing here raises on a damaged file except :class:`LogReportError`
(nothing readable, or no control sample to report on).

What is taken from where (topics relative to the run's namespace; frames converted back to the core's
NED/FRD with :class:`~..vehicles.VehicleFrames`):

=================  ==========================================================================
array              source
=================  ==========================================================================
``t``              ``estimates`` header stamps (the control times t_k), from 0 (wall-clock
                   runs: minus the first stamp)
``theta_hat``,     ``estimates`` positions, by name (the values used for that sample's u_c)
``T_hat``
``u_c``            ``u_c`` data, paired with the ``estimates`` message of the same step
``eta, v, v_dot``  newest ``odom`` / ``accel`` stamped at or before t_k (lockstep: exactly t_k); the
                   plant's true state from ``ground_truth`` instead when the log has it (the
                   simulator with a sensor profile), so the summary's "true" tracking error is the
                   truth's and the measured one is the controller's (``controller_state``)
``u``              newest ``joint_states`` positions at or before t_k, by actuator name
``x_d, x_d_dot,    **not published by the controller**: recomputed by running the same
u_d, u_tilde,      controller (settings of the run metadata) on the recorded measurements and
error, eta_tilde,  set-points; the recomputed θ̂, T̂ are compared with the recorded ones
setpoint``         (``controller_recomputation`` in the summary); set-points from the scalar
                   reference topics and from ``reference/pose`` / ``reference/twist`` (every DOF
                   at once, in the message's own frame), or the config's schedule
``learning``,      ``controller_state``'s ``learning/theta``, ``learning/T``, ``reference_moving``
``reference_       (the step's learning status codes, :mod:`~..core.learning_status`); without
moving``           them, from the recomputed controller's steps
=================  ==========================================================================

The settings come from the ``marine_adaptive_control.run`` metadata record the recorder writes
(``settings`` JSON), or from a settings file given by the caller.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from ..core.learning_status import GROUPS, NOT_EXCITED, LearningMonitorConfig, reference_moving, step_codes
from ..runs import examples
from ..runs.analysis import summarize_pose_log
from ..runs.plotting import plot_baseline, plot_estimates, plot_states, plot_thrusters_and_pose
from ..runs.settings import RunSettings, SettingsError, from_mapping, read_parameter_file, to_mapping
from ..runs.vehicle_settings import resolve
from ..vehicles import VehicleFrames, make_vehicle
from ..vehicles.frames import FRD_SUFFIXES, NED_SUFFIX
from . import message_layouts as bridge
from .mcap_io import (
    TOOL_MEMORY_LIMIT_BYTES,
    McapIoError,
    McapLimitError,
    ReadReport,
    decode,
    read_messages,
    read_summary,
)

RUN_METADATA_NAME = "marine_adaptive_control.run"
#: Set-point topics (the controller's table: :data:`.message_layouts.SETPOINT_TOPICS`).
REFERENCE_TOPICS = bridge.SETPOINT_TOPICS
#: Pose / twist set-points (every DOF at once; :data:`.message_layouts.VECTOR_SETPOINT_TOPICS` → mode).
VECTOR_REFERENCE_TOPICS = bridge.VECTOR_SETPOINT_TOPICS
STREAMS = ("odom", "accel", "joint_states", "u_c", "estimates")
#: Published by the controller since 0.1.0: what the law computed (see nodes/controller.py).
STATE_TOPIC = "controller_state"
#: The simulator's exact state (nav_msgs/Odometry) at each control instant, with a sensor profile.
TRUTH_TOPIC = "ground_truth"
STATE_FIELDS = bridge.STATE_FIELDS


class LogReportError(ValueError):
    """The log holds nothing to report on (the message says what is missing or lost).

    ``report``: the ReadReport of the failed read, when there is one worth keeping.
    """

    def __init__(self, message: str, report: Optional[ReadReport] = None) -> None:
        super().__init__(message)
        self.report = report


@dataclass
class LogData:
    """A log turned into the core's arrays (shapes as :func:`~..core.runner.log_shapes`)."""

    arrays: Dict[str, np.ndarray]
    settings: RunSettings
    metadata: Dict[str, str]
    read: ReadReport
    notes: List[str] = field(default_factory=list)
    recomputation: Dict[str, object] = field(default_factory=dict)
    messages_undecodable: Dict[str, int] = field(default_factory=dict)


def _stamp(header) -> int:
    return bridge.stamp_ns(header.stamp)


def _ns_topic(ns: str, name: str) -> str:
    return (ns.rstrip("/") + "/" + name) if ns not in ("", "/") else "/" + name


def _scan(path, report: ReadReport, max_bytes=TOOL_MEMORY_LIMIT_BYTES):
    """All intact messages and metadata of the file (tolerant; at most ``max_bytes`` in memory)."""
    messages = list(read_messages(path, tolerant=True, report=report, max_bytes=max_bytes))
    try:
        metadata = read_summary(path, tolerant=True).metadata
    except McapIoError:
        metadata = []
    return messages, metadata


def settings_from_metadata(meta: Optional[dict]) -> Optional[RunSettings]:
    if not meta or "settings" not in meta:
        return None
    try:
        return from_mapping(json.loads(meta["settings"]))
    except (ValueError, TypeError, SettingsError):
        return None


def load_log(path, settings: Optional[RunSettings] = None, namespace: Optional[str] = None,
             max_bytes: Optional[int] = TOOL_MEMORY_LIMIT_BYTES) -> LogData:
    """Read ``path`` (tolerant) into :class:`LogData`; ``settings`` overrides the run metadata.

    At most ``max_bytes`` of messages are held (:data:`~.mcap_io.TOOL_MEMORY_LIMIT_BYTES`; None:
    no limit); a larger log raises :class:`LogReportError` before anything is decoded.
    """
    report = ReadReport()
    too_large = None
    try:
        messages, metadata = _scan(path, report, max_bytes)
    except McapLimitError as exc:
        too_large = str(exc)   # raised below, outside this handler: its traceback holds the messages
    except McapIoError as exc:
        raise LogReportError(f"{path}: nothing readable: {exc}") from None
    if too_large is not None:
        raise LogReportError(f"too large: {too_large}", report=report)
    notes = []
    if not report.complete:
        notes.append(f"the file is incomplete or damaged: {report.reason}; "
                     f"{report.bytes_unread} bytes unread" if report.stopped_at is not None else
                     f"the file is incomplete or damaged: {report.reason}")
        if report.chunks_refused:
            notes.append(f"{report.chunks_refused} chunks refused (over the decompression limit)")
        notes.extend(report.problems[:20])
    meta = next((dict(m) for n, m in metadata if n == RUN_METADATA_NAME), {})
    if settings is None:
        settings = settings_from_metadata(meta)
        if settings is None:
            raise LogReportError(f"{path}: no usable {RUN_METADATA_NAME} metadata record (lost or not "
                                 "written); give the run's settings file")
    ns = namespace if namespace is not None else meta.get("namespace", "/")
    veh = make_vehicle(settings.vehicle)
    frames = VehicleFrames(settings.vehicle)
    want = {_ns_topic(ns, name): name for name in STREAMS + (STATE_TOPIC, TRUTH_TOPIC) + tuple(REFERENCE_TOPICS)
            + tuple(VECTOR_REFERENCE_TOPICS)}
    states = {}

    odom, accel, joints, estimates, commands, truth = {}, {}, {}, [], [], {}
    refs = {name: [] for name in tuple(REFERENCE_TOPICS) + tuple(VECTOR_REFERENCE_TOPICS)}
    bad: Dict[str, int] = {}
    est_names = bridge.estimate_names(veh)
    for topic, type_name, log_ns, _pub_ns, data in messages:
        name = want.get(topic)
        if name is None:
            continue
        try:
            m = decode(type_name, data)
            if name == "odom":
                odom[_stamp(m.header)] = bridge.odom_state(m)
            elif name == TRUTH_TOPIC:
                truth[_stamp(m.header)] = bridge.odom_state(m)
            elif name == "accel":
                accel[_stamp(m.header)] = bridge.accel_state(m)
            elif name == "joint_states":
                joints[_stamp(m.header)] = bridge.by_name(m.name, m.position, veh.actuator_names)
            elif name == "estimates":
                estimates.append((log_ns, _stamp(m.header), bridge.by_name(m.name, m.position, est_names)))
            elif name == STATE_TOPIC:
                states[_stamp(m.header)] = {n: float(x) for n, x in zip(m.name, m.position)}
            elif name == "u_c":
                values = [float(x) for x in m.data]
                if len(values) != veh.p:
                    raise ValueError(f"{len(values)} values")
                commands.append((log_ns, values))
            elif name in VECTOR_REFERENCE_TOPICS:
                value = _vector_setpoint(name, m, frames)
                if value is not None:   # one the controller rejected (frame, quaternion) is left out too
                    refs[name].append((log_ns, value))
            else:
                refs[name].append((log_ns, float(m.data)))
        except Exception:  # noqa: BLE001 - a damaged message: count it and go on
            bad[topic] = bad.get(topic, 0) + 1
    if bad:
        notes.append("undecodable or malformed messages skipped: " +
                     ", ".join(f"{t} ×{n}" for t, n in sorted(bad.items())))
    for name in STREAMS:
        if not any(want[t] == name for t in report.messages_per_topic if t in want):
            notes.append(f"no {_ns_topic(ns, name)} messages in the log")
    if not estimates:
        raise LogReportError(f"{path}: no {_ns_topic(ns, 'estimates')} messages: no control sample to report "
                             f"on ({'; '.join(notes) or 'empty log'})")

    # An unstamped (zero-stamp) sample cannot be placed in time (e.g. another publisher on the topic).
    unstamped = sum(1 for e in estimates if e[1] <= 0) if not meta.get("lockstep") == "true" else 0
    if unstamped:
        estimates = [e for e in estimates if e[1] > 0]
        notes.append(f"{unstamped} estimates with a zero stamp ignored")
    # One sample per control step: estimates with a new stamp, in stamp order.
    estimates.sort(key=lambda e: (e[1], e[0]))
    steps, seen = [], set()
    for e in estimates:
        if e[1] not in seen:
            seen.add(e[1])
            steps.append(e)
    if len(steps) < len(estimates):
        notes.append(f"{len(estimates) - len(steps)} estimates with a repeated stamp ignored")
    paired = _pair_commands(steps, commands, notes)

    if truth:   # judged on the truth: the plant's state, not the sensors'
        odom = truth
    keys = {id(tb): np.array(sorted(tb), dtype=np.int64) for tb in (odom, accel, joints)}

    def newest(table, stamp):
        ks = keys[id(table)]
        i = int(np.searchsorted(ks, stamp, side="right")) - 1
        return None if i < 0 else table[int(ks[i])]

    lockstep = meta.get("lockstep") == "true"
    rows = []
    for (log_ns, stamp, est), u_c in zip(steps, paired):
        o, a, j = newest(odom, stamp), newest(accel, stamp), newest(joints, stamp)
        if o is None or j is None:
            continue
        had_accel = a is not None   # else v̇ is a placeholder (the model fit then differentiates v)
        a = a if a is not None else (0.0, 0.0, 0.0)
        eta, v, v_dot = frames.from_ros(o[0], o[1], a)
        rows.append((log_ns, stamp, eta, v, v_dot, np.array(j, float), u_c, est, had_accel))
    if len(rows) < 2:
        raise LogReportError(f"{path}: fewer than 2 control samples with measurements "
                             f"({'; '.join(notes) or 'nothing recorded'})")
    dropped = len(steps) - len(rows)
    if dropped:
        notes.append(f"{dropped} control samples without an odom/joint_states message before them skipped")

    stamps = np.array([r[1] for r in rows], dtype=np.int64)
    t0 = 0 if lockstep else int(stamps[0])
    q = veh.regressor.q
    arrays = {
        "t": (stamps - t0) * 1e-9,
        "eta": np.array([r[2] for r in rows]), "v": np.array([r[3] for r in rows]),
        "v_dot": np.array([r[4] for r in rows]), "u": np.array([r[5] for r in rows]),
        "u_c": np.array([r[6] if r[6] is not None else np.full(veh.p, np.nan) for r in rows], float),
        "theta_hat": np.array([r[7][:q] for r in rows]), "T_hat": np.array([r[7][q:] for r in rows]),
        "v_dot_recorded": np.array([r[8] for r in rows]),   # per sample (runs/analysis.py, model_fit_summary)
    }
    data = LogData(arrays, settings, meta, report, notes, messages_undecodable=bad)
    if states and all(int(st) in states for st in stamps):
        # the controller published what it computed: use it as recorded
        groups = {"dof": veh.dof_names, "act": veh.actuator_names}
        try:
            for key, group in STATE_FIELDS:
                arrays[key] = np.array([[states[int(st)][f"{key}/{x}"] for x in groups[group]] for st in stamps])
            data.recomputation = {"source": f"recorded {STATE_TOPIC}", "samples": len(stamps)}
            if all(name in states[int(st)] for st in stamps for name in bridge.LEARNING_STATE):   # learning status
                learning = np.array([[states[int(st)][name] for name in bridge.LEARNING_STATE] for st in stamps])
                arrays["learning"], arrays["reference_moving"] = learning[:, :-1], learning[:, -1]
            return data
        except KeyError as exc:
            notes.append(f"{STATE_TOPIC} lacks {exc}; recomputing the controller instead")
    elif states:
        notes.append(f"{STATE_TOPIC} missing for some samples; recomputing the controller instead")
    _recompute(data, [r[0] for r in rows], refs)
    return data


def _pair_commands(steps, commands, notes):
    """The u_c of each step: one-to-one when the counts agree, else the newest unused one before it."""
    commands = sorted(commands, key=lambda c: c[0])
    if len(commands) == len(steps):
        return [np.array(c[1]) for c in commands]
    out, j, unpaired = [None] * len(steps), 0, 0
    for i in sorted(range(len(steps)), key=lambda i: steps[i][0]):   # in receive order
        best = None
        while j < len(commands) and commands[j][0] <= steps[i][0]:
            best = commands[j]
            j += 1
        unpaired += best is None
        out[i] = None if best is None else np.array(best[1])
    notes.append(f"{len(commands)} u_c for {len(steps)} estimates: paired each with the newest u_c received "
                 "before it" + (f"; {unpaired} samples without one use the recomputed u_c" if unpaired else ""))
    return out


def _vector_setpoint(topic: str, msg, frames: VehicleFrames):
    """The core set-point (n,) of a recorded PoseStamped / TwistStamped, or None where the controller
    would have rejected it. The frame is the message's own (ENU/FLU, or NED/FRD by its suffix): the log
    does not hold the controller's frame-id parameters.
    """
    frame = msg.header.frame_id
    if topic == "reference/pose":
        base = frame[:-len(NED_SUFFIX)] if frame.endswith(NED_SUFFIX) else frame
        value, _, _ = bridge.pose_setpoint(msg, base)
        return None if value is None else frames.pose_setpoint(value)
    base = next((frame[:-len(x)] for x in FRD_SUFFIXES if frame.endswith(x)), frame)
    value, _, _ = bridge.twist_setpoint(msg, base)
    return None if value is None else frames.twist_setpoint(value)


def _recompute(data: LogData, log_times, refs) -> None:
    """Run the run's controller on the recorded measurements for the values it does not publish."""
    s, a = data.settings, data.arrays
    veh = make_vehicle(s.vehicle)
    n, p, N = veh.n, veh.p, len(a["t"])
    for key, width in (("u_d", p), ("u_tilde", p), ("error", n), ("eta_tilde", n), ("x_d", n),
                       ("x_d_dot", n), ("setpoint", n)):
        a[key] = np.full((N, width), np.nan)
    source = data.metadata.get("setpoint_source", "unknown")
    if source == "unknown":   # recorded set-point messages mean the controller took them from topics
        source = "topics" if any(refs.values()) else "schedule"
    schedule = examples.make_schedule(s) if source == "schedule" else None
    def used(name):
        if name in VECTOR_REFERENCE_TOPICS:
            return VECTOR_REFERENCE_TOPICS[name] == s.mode
        return REFERENCE_TOPICS[name].mode == s.mode and REFERENCE_TOPICS[name].dof in veh.dof_names

    updates = sorted(((t, name, value) for name, items in refs.items() if used(name) for t, value in items),
                     key=lambda u: (u[0], u[1]))
    est = np.concatenate([a["theta_hat"], a["T_hat"]], axis=1)
    recomputed = np.full_like(est, np.nan)
    u_c_re = np.full((N, p), np.nan)
    info = {"setpoint_source": source, "samples": 0}
    a["learning"], a["reference_moving"] = np.full((N, len(GROUPS)), NOT_EXCITED), np.zeros(N)
    try:
        ctrl = examples.make_controller(s)
        position = s.mode == "position"
        base = (a["eta"][0] if position else a["v"][0]).copy()
        overrides, k_upd = {}, 0
        ctrl.reset_reference(base)
        h = ctrl.h
        for k in range(N):
            if schedule is not None:
                sp = np.asarray(schedule(k * h), float)
            else:
                while k_upd < len(updates) and updates[k_upd][0] <= log_times[k]:
                    _, name, value = updates[k_upd]
                    if name in VECTOR_REFERENCE_TOPICS:   # a pose or twist sets every DOF
                        overrides.update(enumerate(float(x) for x in value))
                    else:
                        spec = REFERENCE_TOPICS[name]
                        overrides[veh.dof_names.index(spec.dof)] = spec.to_core(value)
                    k_upd += 1
                sp = base.copy()
                for i, value in overrides.items():
                    sp[i] = value
            recomputed[k] = np.concatenate([ctrl.theta_hat, ctrl.T_hat])
            out = ctrl.step(a["eta"][k], a["v"][k], a["v_dot"][k], a["u"][k], sp)
            ref = ctrl.last_reference
            a["u_d"][k], a["u_tilde"][k], a["error"][k] = out.u_d, out.u_tilde, out.error
            a["eta_tilde"][k], a["x_d"][k], a["x_d_dot"][k], a["setpoint"][k] = out.eta_tilde, ref[0], ref[1], sp
            u_c_re[k] = out.u_c
            a["learning"][k] = step_codes(ctrl, recomputed[k, :veh.regressor.q], recomputed[k, veh.regressor.q:])
            a["reference_moving"][k] = reference_moving(ctrl, LearningMonitorConfig.moving_level)
            info["samples"] = k + 1
    except (ValueError, ArithmeticError, IndexError) as exc:
        data.notes.append(f"recomputing the controller stopped at sample {info['samples']}: {exc}")
        info["error"] = str(exc)
        del a["learning"], a["reference_moving"]   # the statuses after the stop are not known
    missing = ~np.isfinite(a["u_c"]).all(axis=1)     # samples without a paired u_c message
    a["u_c"][missing] = u_c_re[missing]
    ok = np.isfinite(recomputed).all(axis=1)
    info["max_abs_estimate_difference"] = float(np.max(np.abs(recomputed[ok] - est[ok]))) if ok.any() else None
    info["max_abs_u_c_difference"] = (float(np.nanmax(np.abs(u_c_re - a["u_c"])))
                                      if np.isfinite(u_c_re).any() else None)
    info["computed"] = ["u_d", "u_tilde", "error", "eta_tilde", "x_d", "x_d_dot", "setpoint", "learning"]
    data.recomputation = info


def _clean(x):
    """JSON-safe: numpy → Python, non-finite floats → None."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def log_section(data_or_report, notes=(), undecodable=None) -> dict:
    r = data_or_report
    return {
        "path": r.path, "complete": r.complete, "reason": r.reason, "file_size": r.file_size,
        "bytes_unread": r.bytes_unread, "messages_per_topic": dict(r.messages_per_topic),
        "messages_known_lost": r.messages_known_lost, "unverified_messages": r.unverified_messages,
        "chunks_refused": r.chunks_refused,
        "undecodable_messages": dict(undecodable or {}), "problems": list(r.problems), "notes": list(notes),
    }


def summarize(data: LogData, with_baseline: bool = True) -> dict:
    """The ``reproduce`` summary of a log (plus ``log``, ``source`` and ``controller_recomputation``)."""
    s = data.settings
    arrays = data.arrays
    lockstep = data.metadata.get("lockstep") == "true"
    eff = s if lockstep else s.replace(duration_s=float(arrays["t"][-1]))
    main = examples.summarize_log(eff, arrays)
    summary = {
        "example": s.example, "vehicle": s.vehicle, "mode": s.mode,
        "true_values": examples.true_values(s), "initial_estimates": examples.initial_estimates(s),
        **main,
        "reference_bounds": examples.reference_bounds(s),
        "source": "mcap log",
        "samples": int(len(arrays["t"])),
        "duration_recorded_s": float(arrays["t"][-1] - arrays["t"][0]),
        "controller_recomputation": data.recomputation,
        "run_metadata": data.metadata,
        "log": log_section(data.read, data.notes, data.messages_undecodable),
    }
    if not lockstep:
        summary["completed_note"] = "wall-clock run: 'completed' compares with the recorded span, not duration_s"
    if with_baseline:
        base = examples.summarize_log(eff, _baseline_log(eff))
        summary["baseline"] = {
            "law": "negligible_actuator (offline on the same settings; not from the log)",
            "stable": base["stable"], "rms_tracking_error": base["rms_tracking_error"],
            "rms_actuator_error": base["rms_actuator_error"], "final_estimates": base["final_estimates"],
        }
    summary["settings"] = to_mapping(s)
    return summary


_baseline_cache = {}


def _baseline_log(settings):
    key = repr(settings)
    if key not in _baseline_cache:
        _baseline_cache.clear()
        _baseline_cache[key] = examples.run(settings, law_name="negligible_actuator")
    return _baseline_cache[key]


def write_report(path, out_dir, *, settings: Optional[RunSettings] = None, plots: bool = True,
                 namespace: Optional[str] = None, with_baseline: bool = True,
                 max_bytes: Optional[int] = TOOL_MEMORY_LIMIT_BYTES) -> dict:
    """Write ``out_dir/summary.json`` (and ``states.png``, ``estimates.png``, ``baseline.png``).

    Returns the summary. On a log with nothing to report on, ``summary.json`` still records what was
    read and lost (``"error"``) and :class:`LogReportError` is raised.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    try:
        data = load_log(path, settings=settings, namespace=namespace, max_bytes=max_bytes)
    except LogReportError as exc:
        report = exc.report
        if report is None:
            report = ReadReport(path=str(path))
            try:
                list(read_messages(path, tolerant=True, report=report, max_bytes=max_bytes))
            except McapIoError:
                pass
        (out / "summary.json").write_text(json.dumps(_clean({"error": str(exc), "log": log_section(report)}),
                                                     indent=2) + "\n")
        raise
    try:
        summary = summarize(data, with_baseline=with_baseline and plots)
    except (SettingsError, ValueError, ArithmeticError) as exc:
        # e.g. stamps spanning more than the longest run the settings allow: a clear error, no traceback
        raise LogReportError(f"{path}: cannot summarize the recorded samples: {exc}") from None
    if plots:
        s = data.settings
        veh = make_vehicle(s.vehicle)
        names = list(veh.parameter_names) + list(veh.time_constant_names)
        figs = {
            "states": plot_states(data.arrays, vehicle=s.vehicle, mode=s.mode, dof_names=veh.dof_names,
                                  actuator_names=veh.actuator_names, path=out / "states.png",
                                  title=f"{s.example} (from {Path(path).name}): states and tracking errors"),
            "estimates": plot_estimates(data.arrays, names=names, truth=summary["true_values"],
                                        path=out / "estimates.png",
                                        title=f"{s.example} (from {Path(path).name}): estimates / true values"),
        }
        if with_baseline:
            eff = s if data.metadata.get("lockstep") == "true" else s.replace(duration_s=float(data.arrays["t"][-1]))
            figs["baseline"] = plot_baseline(data.arrays, _baseline_log(eff), mode=s.mode, vehicle=s.vehicle,
                                             path=out / "baseline.png")
        summary["figures"] = {k: str(v) for k, v in figs.items()}
    (out / "summary.json").write_text(json.dumps(_clean(summary), indent=2) + "\n")
    return summary


# -- the thrusters_and_pose report (a 6-DOF run of the nodes) ---------------------------------------------------
#
# What such a run is judged on is every thruster's T̂ against its T over time, the position and attitude tracking
# errors of the second half (against the reference model's η_d, which the controller publishes on
# ``controller_state``) and the vehicle's targets: the offline summary's figures of merit
# (:func:`..runs.analysis.summarize_pose_log`) on the arrays :func:`load_log` reads from the log. The nodes run the
# example's parameter file except for the keys only the offline run reads (its registry entry's
# ``offline_only_keys``): over ROS the vehicle starts at rest at the origin (η = 0) rather than at ``initial_pose``,
# so the first hold of the BlueROV2's waypoints (1 m deep) is a 1 m dive.

#: Times [s] from which the largest T̂ error is reported (``T_hat_error_pct.max_from``).
ERROR_FROM_S = (0.0, 30.0, 60.0, 120.0, 180.0)
#: Shortest stretch past the T̂ target's time over which that target is judged [s] (the main job's 150 s BlueROV2
#: run: a 30 s window past 120 s; the offline example asks for twice the target's time).
MIN_JUDGED_WINDOW_S = 30.0


def ros_settings(path, duration_s=None, offline_only_keys=()) -> RunSettings:
    """The :class:`RunSettings` the nodes run from a parameter file: without ``offline_only_keys`` (its registry
    entry's: the keys the nodes do not take), ``duration_s`` replaced.
    """
    doc = read_parameter_file(path)
    if not isinstance(doc, dict):
        raise SettingsError(f"{path}: expected a mapping of parameters")
    doc = {k: v for k, v in doc.items() if k not in offline_only_keys}
    if duration_s is not None:
        doc["duration_s"] = float(duration_s)
    try:
        return from_mapping(doc)
    except SettingsError as exc:
        raise SettingsError(f"{path}: {exc}") from None


def t_hat_errors(t, T_hat, true_values, names) -> dict:
    """Per actuator of ``names``: the final |T̂/T − 1| and the largest from each of :data:`ERROR_FROM_S` on [%].

    ``t`` (N,) [s], ``T_hat`` (N, p) [s]; a time beyond the run is left out.
    """
    t, T_hat = np.asarray(t), np.asarray(T_hat)
    err = 100.0 * np.abs(T_hat / np.array([true_values[k] for k in names]) - 1.0)
    out = {"final": dict(zip(names, (float(x) for x in err[-1])))}
    out["max_from"] = {f"{t0:g}": dict(zip(names, (float(x) for x in err[t >= t0].max(axis=0))))
                       for t0 in ERROR_FROM_S if t0 <= t[-1]}
    return out


def summarize_pose(arrays, settings) -> dict:
    """The ``thrusters_and_pose`` figures of merit of one run's arrays (the keys of :func:`load_log`)."""
    r = resolve(settings)
    a = summarize_pose_log(r, arrays)
    targets = r.vehicle.targets["ideal"]
    long_enough = r.settings.duration_s >= targets["T_hat_within_5pct_from_s"] + MIN_JUDGED_WINDOW_S
    when = a["T_hat_within_5pct_from_s"]
    met = {"T_hat_within_5pct_from_s": (when is not None and when <= targets["T_hat_within_5pct_from_s"])
           if long_enough else None,
           "position_rms_m": a["position_rms_m"] <= targets["position_rms_m"],
           "attitude_rms_deg": a["attitude_rms_deg"] <= targets["attitude_rms_deg"]}
    return {"adaptive": a, "T_hat_error_pct": t_hat_errors(arrays["t"], arrays["T_hat"], r.true_values,
                                                           r.vehicle.time_constant_names),
            "targets": targets, "targets_met": met}


def write_pose_report(path, out_dir, *, example, namespace, duration_s=None, plots=True) -> dict:
    """Read the MCAP log ``path`` of a ``thrusters_and_pose`` example's run of the nodes; write ``summary.json`` and
    (``plots``) ``estimates.png`` (T̂ / T per thruster) and ``errors.png`` in ``out_dir``; return the summary.

    ``example``: its registry entry (the parameter file the nodes ran, the keys they do not take);
    ``duration_s``: the duration they were given, if replaced. Raises :class:`LogReportError` on a log with
    nothing to report on.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run_settings = ros_settings(example.config_path(), duration_s, example.offline_only_keys)
    r = resolve(run_settings)
    data = load_log(path, settings=run_settings, namespace=namespace)
    if data.recomputation.get("source") != f"recorded {STATE_TOPIC}":
        # the log report's recomputation replays the scalar set-point topics only, not reference/pose
        lost = {t: n for t, n in data.read.messages_per_topic.items() if n < len(data.arrays["t"])}
        raise LogReportError(f"{path}: {STATE_TOPIC} is not recorded for every control sample (messages per "
                             f"topic short of {len(data.arrays['t'])}: {lost}); the 6-DOF errors need the η_d "
                             "the controller used")
    summary = {"example": example.name, "vehicle": run_settings.vehicle, "mode": run_settings.mode,
               "source": "mcap log", "true_values": dict(r.true_values),
               "initial_estimates": dict(r.initial_estimates),
               **summarize_pose(data.arrays, r),
               "samples": int(len(data.arrays["t"])),
               "duration_recorded_s": float(data.arrays["t"][-1] - data.arrays["t"][0]),
               "controller_recomputation": data.recomputation, "run_metadata": data.metadata,
               "log": log_section(data.read, data.notes, data.messages_undecodable),
               "not_taken_over_ros": {k: "offline example only (the nodes start at rest at η = 0)"
                                      if k == "initial_pose" else "offline example only (the PID baseline)"
                                      for k in example.offline_only_keys}}
    if plots:
        summary["figures"] = plot_thrusters_and_pose(data.arrays, None, r, out, label="adaptive (Theorem 2) over ROS",
                                                     title=example.title, title_suffix=f" (from {Path(path).name})")
    (out / "summary.json").write_text(json.dumps(_clean(summary), indent=2) + "\n")
    return summary
