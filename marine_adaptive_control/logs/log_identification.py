"""Identification from a recorded run: θ and the thruster time constants T of a vehicle from its MCAP log.

What ``identify`` runs (its command-line options arrive as ``args``, :func:`run`): the log is read with
:mod:`.mcap_io` (tolerant: a damaged file gives what is intact; :func:`read_log`), converted to the core's
NED/FRD state through the vehicle's ROS embedding, and fed to the estimator of :mod:`..core.identification`
(the adaptive law's updates driven by the recorded state, no control in the loop); :func:`run` writes
``summary.json`` and, unless told not to, the two figures (:func:`plot`). Its cost is estimated from the
log's message count before anything is read (:func:`estimate_identify`, :func:`budget_problem_identify`).
The topics, what each carries and where the vehicle, true values and starts come from: the ``identify``
command's help (docs/reference/cli.md).
"""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path

import numpy as np

from ..core.identification import identify
from ..runs.overrides import parse_pairs
from ..runs.run_budget import BASE_MEMORY_BYTES, MAX_UNATTENDED_S, MEMORY_SHARE, available_memory
from ..runs.settings import SettingsError
from ..vehicles import UnknownVehicleError, VehicleFrames, get
from ..vehicles.frames import quaternion_to_yaw
from . import message_layouts as bridge
from .mcap_io import McapIoError, decode, read_messages, read_summary
from .mcap_io.report import ReadReport
from .offline_log import RUN_METADATA_NAME, body_ros_to_frd, ros_to_ned

#: A parameter counts as excited by the log when its term's rms generalised force is at least this [N, N·m].
EXCITED = 0.01


class IdentifyError(ValueError):
    """A log or option the tool cannot use; the message says what and why."""


#: CPU seconds per message read of the four topics, decoding and the estimator's share included: measured
#: 44 us (rov_surge, 20 001 samples of 4 messages in 3.5 s CPU on a loaded machine); 100 us leaves room.
MESSAGE_S = 1e-4


#: Bytes held per message read until the estimate is written (the decoded values as Python objects, the
#: arrays and the estimator's histories): measured 0.8 kB (rov_surge, 61 MB for 80 004 messages); 2 kB leaves
#: room for the 6-DOF vehicles' larger messages.
MESSAGE_BYTES = 2048


def estimate_identify(messages: int) -> dict:
    """Time [s] and memory [bytes] of identifying from a log with ``messages`` messages on the four topics,
    before any is read (the count comes from the log's summary, or its scan when it has none).
    """
    return {"messages": int(messages), "time_s": messages * MESSAGE_S,
            "memory_bytes": int(BASE_MEMORY_BYTES + messages * MESSAGE_BYTES)}


def budget_problem_identify(est: dict):
    """Why identifying as estimated does not fit in memory or is too long for an unattended run, else None."""
    gib = 2**30
    free_mem = available_memory()
    said = (f"{est['messages']:,} messages: about {est['time_s'] / 3600:.1f} h ({MESSAGE_S * 1e6:.0f} us CPU per "
            f"message), {est['memory_bytes'] / gib:.2f} GiB of memory")
    if est["memory_bytes"] > MEMORY_SHARE * free_mem:
        return f"identifying does not fit in memory: {said}; {free_mem / gib:.1f} GiB available"
    if est["time_s"] > MAX_UNATTENDED_S:
        return f"identifying would take longer than {MAX_UNATTENDED_S / 3600:g} h: {said}"
    return None


def _vehicle(name):
    """(spec, data, limits (lo, hi, rate) or None, converter, datasheet estimates or None) of a vehicle key."""
    try:
        veh = get(name)
    except UnknownVehicleError as exc:
        raise IdentifyError(f"--vehicle: {exc}") from None
    frames = VehicleFrames(name)
    if frames.spatial:   # the full 6-DOF pose (offline_log's conversions)
        def convert(od, acc):
            eta, v = ros_to_ned(*od)
            return eta, v, (body_ros_to_frd(acc) if acc is not None else None)
    else:
        def convert(od, acc):
            pos, quat, tw = od
            pose = (pos[0], pos[1], quaternion_to_yaw(quat))
            twist = (tw[0], tw[1], tw[5])
            a = (0.0, 0.0, 0.0) if acc is None else (acc[0], acc[1], acc[5])
            eta, v, v_dot = frames.from_ros(pose, twist, a)
            return eta, v, (v_dot if acc is not None else None)

    lim = None
    if veh.limits_from_datasheet:
        p = veh.p
        lim = tuple(np.full(p, vals[0]) if len(vals) == 1 else np.array(vals, float)
                    for vals in (veh.limits.u_min, veh.limits.u_max, veh.limits.rate_max))
    datasheet = None if veh.datasheet_estimates is None else dict(veh.datasheet_estimates)
    return veh.spec(), veh.data, lim, convert, datasheet


def initial_ranges(name) -> dict:
    """Name → (lo, hi): the range an initial estimate of vehicle ``name`` must lie in, the vehicle's own
    projection box (``theta_min``/``theta_max``, ``T_min``/``T_max`` of :mod:`..vehicles`: the values the
    adaptive law itself may take), each end finite or ±inf.
    """
    veh = get(name)
    lim, data = veh.limits, veh.data

    def per(values, k):
        vals = [float(x) for x in values]
        return vals * k if len(vals) == 1 else vals

    names = list(data.parameter_names) + list(data.time_constant_names)
    q, p = len(data.parameter_names), len(data.time_constant_names)
    lo = per(lim.theta_min, q) + per(lim.T_min, p)
    hi = per(lim.theta_max, q) + per(lim.T_max, p)
    return {n: (a, b) for n, a, b in zip(names, lo, hi)}


def check_initial(initial, ranges, given):
    """An :class:`IdentifyError` naming the value unless every initial estimate is finite and in its range
    (``given``: the names set by ``--initial``, named as such in the message; the others come from the log).
    """
    for k, x in initial.items():
        lo, hi = ranges[k]
        if not (math.isfinite(x) and lo <= x <= hi):
            source = "--initial" if k in given else "--initial (from the log's run metadata)"
            raise IdentifyError(f"{source} {k}={x:g}: outside the vehicle's range [{lo:g}, {hi:g}] (finite values "
                                "in its projection box)")


def _topic(ns, name):
    if name.startswith("/"):
        return name
    return (ns.rstrip("/") + "/" + name) if ns not in ("", "/") else "/" + name


def read_log(path, spec, data, convert, topics):
    """The log's samples as arrays: t, eta, v, v_dot, u, u_c (N, ·) and notes."""
    report = ReadReport()
    want = {topics[k]: k for k in ("odom", "accel", "joint_states", "u_c")}
    odom, accel, joints, cmds, bad = {}, {}, {}, [], {}
    try:
        for topic, type_name, log_ns, _pub, cdr in read_messages(path, list(want), tolerant=True, report=report):
            kind = want[topic]
            try:
                m = decode(type_name, cdr)
                if kind == "odom":
                    p, q, tw = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
                    odom[bridge.stamp_ns(m.header.stamp)] = (
                        (p.x, p.y, p.z), (q.x, q.y, q.z, q.w),
                        (tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z))
                elif kind == "accel":
                    accel[bridge.stamp_ns(m.header.stamp)] = bridge.accel_values(m)
                elif kind == "joint_states":
                    joints[bridge.stamp_ns(m.header.stamp)] = bridge.by_name(m.name, m.position, data.actuator_names)
                else:
                    values = [float(x) for x in m.data]
                    if len(values) != spec.p:
                        raise ValueError(f"{len(values)} values for {spec.p} actuators")
                    cmds.append((log_ns, values))
            except Exception:  # noqa: BLE001 - one damaged or foreign message: count it, go on
                bad[topic] = bad.get(topic, 0) + 1
    except McapIoError as exc:
        raise IdentifyError(f"{path}: nothing readable: {exc}") from None
    notes = [] if report.complete else [f"the file is incomplete or damaged: {report.reason}"]
    if bad:
        notes.append("undecodable or malformed messages skipped: " + ", ".join(f"{t} ×{n}" for t, n in bad.items()))
    for kind, table in (("odom", odom), ("joint_states", joints), ("u_c", cmds)):
        if not table:
            flag = {"joint_states": "joint-states", "u_c": "command"}.get(kind, kind)
            raise IdentifyError(f"{path}: no usable {topics[kind]} messages (set the topic with --{flag}-topic"
                                f"{'; ' + '; '.join(notes) if notes else ''})")
    stamps = np.array(sorted(odom), dtype=np.int64)
    cmds.sort(key=lambda c: c[0])                                # stable: arrival order among equal times
    if len(cmds) == len(stamps):         # one command per step (a lockstep run): paired in order
        held = {int(s): c[1] for s, c in zip(stamps, cmds)}
    else:                                # else: the command held from the newest odom stamp before it
        held = {}
        for log_ns, values in cmds:
            i = int(np.searchsorted(stamps, log_ns, side="right")) - 1
            if i >= 0:
                held[int(stamps[i])] = values
        notes.append(f"{len(cmds)} commands for {len(stamps)} odometry samples: each paired with the newest "
                     "odometry stamp at or before its receive time")
    rows = [s for s in stamps if int(s) in joints and int(s) in held]
    if len(rows) < 3:
        raise IdentifyError(f"{path}: fewer than 3 samples with odometry, actuator state and a command "
                            f"at the same stamp ({len(rows)})")
    if len(rows) < len(stamps):
        notes.append(f"{len(stamps) - len(rows)} odometry samples without joint_states or u_c skipped")
    have_acc = all(int(s) in accel for s in rows)
    if accel and not have_acc:
        notes.append("accel missing for some samples: v̇ from central differences of v instead")
    etas, vs, vds = [], [], []
    for s in rows:
        eta, v, vd = convert(odom[int(s)], accel.get(int(s)) if have_acc else None)
        etas.append(eta)
        vs.append(v)
        vds.append(vd)
    t = (np.array(rows, dtype=np.int64) - int(rows[0])) * 1e-9
    v = np.array(vs, float)
    if have_acc:
        v_dot = np.array(vds, float)
    else:
        v_dot = np.gradient(v, t, axis=0)
        if not accel:
            notes.append(f"no {topics['accel']} messages: v̇ from central differences of v")
    return {"t": t, "eta": np.array(etas, float), "v": v, "v_dot": v_dot,
            "u": np.array([joints[int(s)] for s in rows], float), "u_c": np.array([held[int(s)] for s in rows], float),
            "t0_ns": int(rows[0])}, notes, report


def _json_map(meta, key):
    try:
        value = json.loads(meta.get(key, "null"))
    except (TypeError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def run(args) -> dict:
    """Identify from ``args`` (parsed); returns the summary (also written). Raises IdentifyError."""
    path = Path(args.log)
    try:
        mode = os.stat(path).st_mode          # before any open: a FIFO would block it
    except OSError:
        raise IdentifyError(f"{path}: no such file") from None
    if not stat.S_ISREG(mode):
        raise IdentifyError(f"{path}: not a regular file")
    try:
        summ = read_summary(path, tolerant=True)
        meta = summ.metadata_dict(RUN_METADATA_NAME) or {}
    except McapIoError as exc:
        raise IdentifyError(f"{path}: not a readable MCAP file: {exc}") from None
    name = args.vehicle or meta.get("vehicle")
    if not name:
        raise IdentifyError(f"{path}: the log has no run metadata naming the vehicle; give --vehicle")
    spec, data, limits, convert, datasheet = _vehicle(name)
    ns = args.namespace if args.namespace is not None else meta.get("namespace", "/")
    topics = {"odom": _topic(ns, args.odom_topic or "odom"), "accel": _topic(ns, args.accel_topic or "accel"),
              "joint_states": _topic(ns, args.joint_states_topic or "joint_states"),
              "u_c": _topic(ns, args.command_topic or "u_c")}
    names = list(data.parameter_names) + list(data.time_constant_names)
    initial = dict(datasheet or data.true_values)
    initial.update(_json_map(meta, "initial_estimates") or {})
    truth = _json_map(meta, "true_values") or {}
    try:
        given = parse_pairs(args.initial, "--initial")
        initial.update(given)
        truth.update(parse_pairs(args.true, "--true"))
    except SettingsError as exc:
        raise IdentifyError(str(exc)) from None
    for flag, m in (("--initial", initial), ("--true", truth)):
        unknown = sorted(set(m) - set(names))
        if unknown:
            raise IdentifyError(f"{flag} {unknown[0]}: unknown for vehicle {name}; expected names {names}")
    if any(initial[k] <= 0 for k in data.time_constant_names):
        bad = next(k for k in data.time_constant_names if initial[k] <= 0)
        raise IdentifyError(f"--initial {bad}={initial[bad]:g}: every time constant must be > 0")
    check_initial(initial, initial_ranges(name), given)
    wanted = set(topics.values())
    messages = sum(ch.message_count for ch in summ.channels.values() if ch.topic in wanted)
    problem = budget_problem_identify(estimate_identify(messages))
    if problem is not None and not args.force:
        raise IdentifyError(f"refused: {problem}. Identify from a shorter log, or start it anyway with --force")
    arrays, notes, report = read_log(path, spec, data, convert, topics)
    lo, hi, rate = limits if limits is not None else (None, None, None)
    q = spec.regressor.q
    try:
        res = identify(spec, arrays["t"], arrays["eta"], arrays["v"], arrays["v_dot"], arrays["u"], arrays["u_c"],
                       [initial[k] for k in data.parameter_names], [initial[k] for k in data.time_constant_names],
                       forgetting=args.forgetting, u_min=lo, u_max=hi, rate_max=rate)
    except ValueError as exc:
        raise IdentifyError(str(exc)) from None
    final = dict(zip(names, [float(x) for x in np.concatenate((res.theta_final, res.T_final))]))
    bad = [k for k, x in final.items() if not math.isfinite(x)]
    if bad:
        raise IdentifyError(f"{path}: the estimator gave non-finite estimates of {', '.join(bad)}; nothing written")
    errors = {k: (final[k] - truth[k]) for k in names if k in truth}
    rel = {k: (errors[k] / truth[k] if truth[k] != 0 else None) for k in errors}
    out = Path(args.out) if args.out else Path("out") / "identify" / path.stem
    out.mkdir(parents=True, exist_ok=True)
    summary = {
        "log": str(path), "vehicle": name, "topics": topics, "samples": int(len(arrays["t"])),
        "duration_s": float(arrays["t"][-1]), "acceleration_source": "accel topic" if not any(
            "central differences" in n for n in notes) else "central differences of v",
        "estimator": "recursive least squares on the equation errors of (1) and (3) (core.identification)",
        "forgetting": args.forgetting,
        "initial_estimates": {k: initial[k] for k in names}, "identified": final,
        "true_values": {k: truth[k] for k in names if k in truth}, "error": errors, "relative_error": rel,
        "vehicle_residual_rms": dict(zip(data.dof_names, res.vehicle_residual_rms.tolist())),
        "actuator_residual_rms": dict(zip(data.actuator_names, res.actuator_residual_rms.tolist())),
        "actuator_samples_used": dict(zip(data.actuator_names, res.actuator_samples_used.tolist())),
        "contribution_rms": dict(zip(names[:q], res.contribution_rms.tolist())),
        "excited": {k: bool(c >= EXCITED) for k, c in zip(names[:q], res.contribution_rms.tolist())},
        "excited_threshold": EXCITED,
        "read": {"complete": report.complete, "messages_per_topic": dict(report.messages_per_topic),
                 "notes": notes},
    }
    if not args.no_plots:
        summary["figures"] = plot(res, data, names[:q], names[q:], initial, truth, out)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    summary["summary_path"] = str(out / "summary.json")
    return summary


def plot(res, data, theta_names, T_names, initial, truth, out: Path) -> dict:
    """Two figures, θ̂ and T̂ over log time: the error |θ̂_j − θ_j| / max(|θ_j|, 1) on a log scale when
    every true value is known (a zero truth, e.g. a damping term, is then measured absolutely), else
    the estimates themselves.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = {}
    for key, cols, arr in (("parameters", theta_names, res.theta_hat), ("time_constants", T_names, res.T_hat)):
        fig, ax = plt.subplots(figsize=(9, 4.5))
        known = all(k in truth for k in cols)
        for j, k in enumerate(cols):
            if known:
                err = np.abs(arr[:, j] - truth[k]) / max(abs(truth[k]), 1.0)
                ax.semilogy(res.t, np.maximum(err, 1e-12), label=k, lw=1)
            else:
                ax.plot(res.t, arr[:, j], label=k, lw=1)
        if known:
            ax.axhline(0.05, color="g", lw=0.8, ls="--", label="5 %")
        ax.set(xlabel="log time [s]", ylabel="|estimate − true| / max(|true|, 1)" if known else "estimate",
               title=f"{data.name}: identification from the log ({key.replace('_', ' ')})")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=4, loc="upper right")
        fig.tight_layout()
        paths[key] = out / f"{key}.png"
        fig.savefig(paths[key], dpi=100)
        plt.close(fig)
    return {k: str(v) for k, v in paths.items()}
