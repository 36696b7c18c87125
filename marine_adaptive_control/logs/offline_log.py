"""Offline runs as MCAP logs with the simulator's topics, and 6-DOF pose/twist in ROS frames.

:func:`write_run_log` records a :class:`~..core.runner.SampleLog` of an offline closed loop (e.g. the
BlueROV2 Heavy flown by the PID baseline, :func:`write_pid_log`) the way the simulator and
controller nodes publish it, through :class:`~.mcap_io.Ros2McapWriter`:

===========================  =================================  =======================================
topic (under the namespace)  type                               content
===========================  =================================  =======================================
``odom``                     ``nav_msgs/msg/Odometry``          pose in ``odom`` (ENU), twist in
                                                                ``base_link`` (FLU), REP-103
``accel``                    ``geometry_msgs/msg/AccelStamped`` body acceleration v̇ (FLU)
``joint_states``             ``sensor_msgs/msg/JointState``     actuator state u (position, by name)
``u_c``                      ``std_msgs/msg/Float64MultiArray`` command held from that stamp on
``fault_events``             ``diagnostic_msgs/msg/             each scheduled fault's onset and end, at
                             DiagnosticArray``                  the sample it took effect (``faults``;
                                                                the simulator node's format)
===========================  =================================  =======================================

every message stamped with the sample time t_k (a simulated clock from 0, as the nodes' lockstep
runs), plus a ``marine_adaptive_control.run`` metadata record (vehicle, law, true values, initial
estimates, namespace) like the recorder's. Messages are encoded from the package's schemas with
``mcap_ros2`` (no rclpy: this module is not a node).

The 6-DOF conversions (:func:`ned_to_ros`, :func:`ros_to_ned`): NED position → ENU (x_E, y_N, z_U) =
(y, x, −z); attitude R_ENU←FLU = A R_NED←FRD(φ, θ, ψ) F with A the NED↔ENU and F = diag(1, −1, −1) the
FRD↔FLU axis swaps; body velocities and accelerations v_FLU = F v_FRD per (linear, angular) triple.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from marine_sim.faults import mark_status

from ..runs.example_registry import EXAMPLES
from ..runs.vehicle_settings import resolve
from ..vehicles import VehicleFrames
from ..vehicles.frames import yaw_to_quaternion
from .mcap_io import Ros2McapWriter, schema_text

RUN_METADATA_NAME = "marine_adaptive_control.run"
#: The type of the ``fault_events`` topic (as the simulator node's).
FAULT_EVENTS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
_A = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])   # NED ↔ ENU
_F = np.diag([1.0, -1.0, -1.0])                                         # FRD ↔ FLU


def _rot_zyx(phi, theta, psi):
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    return np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
                     [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
                     [-st, ct * sf, ct * cf]])


def _quat_from_matrix(R):
    """(x, y, z, w) of a rotation matrix (Shepperd's method), w ≥ 0."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = ((R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s)
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (R[j, i] + R[i, j]) / s
        v[k] = (R[k, i] + R[i, k]) / s
        q = (v[0], v[1], v[2], (R[k, j] - R[j, k]) / s)
    return tuple(-x for x in q) if q[3] < 0 else q


def _matrix_from_quat(q):
    x, y, z, w = q
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not norm > 0 or not math.isfinite(norm):
        raise ValueError(f"orientation quaternion {q!r} has no direction")
    x, y, z, w = (c / norm for c in q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def ned_to_ros(eta, v):
    """Core η (6,) NED and v (6,) FRD → (position ENU (3,), quaternion (x, y, z, w), twist FLU (6,))."""
    eta, v = np.asarray(eta, float), np.asarray(v, float)
    R = _A @ _rot_zyx(*eta[3:]) @ _F
    return _A @ eta[:3], _quat_from_matrix(R), np.concatenate((_F @ v[:3], _F @ v[3:]))


def ros_to_ned(position, quaternion, twist):
    """Inverse of :func:`ned_to_ros`: η (6,) NED with φ, θ, ψ ∈ [−π, π], v (6,) FRD."""
    R = _A @ _matrix_from_quat(quaternion) @ _F
    phi = math.atan2(R[2, 1], R[2, 2])
    theta = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    psi = math.atan2(R[1, 0], R[0, 0])
    tw = np.asarray(twist, float)
    return (np.concatenate((_A @ np.asarray(position, float), [phi, theta, psi])),
            np.concatenate((_F @ tw[:3], _F @ tw[3:])))


def body_ros_to_frd(values):
    """A FLU (linear, angular) 6-vector → FRD."""
    a = np.asarray(values, float)
    return np.concatenate((_F @ a[:3], _F @ a[3:]))


def ros_state_function(vehicle: str):
    """(η, v, v̇) core → (position ENU (3,), quaternion, twist FLU (6,), accel FLU (6,)) for a vehicle key:
    the full 6-DOF conversion for a 6-DOF vehicle (``bluerov2_heavy``), the registry's planar embedding
    otherwise.
    """
    frames = VehicleFrames(vehicle)
    if frames.spatial:
        def convert(eta, v, v_dot):
            pos, quat, tw = ned_to_ros(eta, v)
            return pos, quat, tw, body_ros_to_frd(v_dot)   # the FRD↔FLU swap is its own inverse
        return convert

    def convert(eta, v, v_dot):
        st = frames.to_ros(eta, v, v_dot)
        x, y, yaw = (float(c) for c in st.pose)
        return ((x, y, 0.0), tuple(yaw_to_quaternion(yaw)), (st.twist[0], st.twist[1], 0.0, 0.0, 0.0, st.twist[2]),
                (st.accel[0], st.accel[1], 0.0, 0.0, 0.0, st.accel[2]))
    return convert


def _encoders(type_names):
    """CDR encoders (message dict → bytes) built from the package's schemas, no rclpy (mcap_ros2)."""
    from mcap_ros2._dynamic import serialize_dynamic


    return {t: serialize_dynamic(t, schema_text(t))[t] for t in type_names}


def _stamp(ns_time):
    return {"sec": ns_time // 10 ** 9, "nanosec": ns_time % 10 ** 9}


def _xyz(values):
    return dict(zip("xyz", (float(x) for x in values)))


def write_run_log(path, log, *, vehicle, actuator_names, namespace="/bluerov2", metadata=None,
                  overwrite=False, faults=None) -> Path:
    """Write ``log`` (fields ``t, eta, v, v_dot, u, u_c``) of vehicle ``vehicle`` as an MCAP file; its path.

    ``faults``: the run's :class:`marine_sim.faults.FaultSchedule` (None or empty: none), recorded as the
    ``fault_events`` topic (each onset and end at the first sample at or after it, when the plant applied it,
    :func:`marine_sim.faults.mark_status`) and as the metadata's ``faults`` (the spec strings).

    Messages are serialised from the package's ``msg_defs`` schemas (``mcap_ros2``), so no ROS 2
    installation is needed; ``ros2 bag`` and the nodes' ``rclpy`` read them like the recorder's.
    """
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    topics = {"odom": "nav_msgs/msg/Odometry", "accel": "geometry_msgs/msg/AccelStamped",
              "joint_states": "sensor_msgs/msg/JointState", "u_c": "std_msgs/msg/Float64MultiArray"}
    enc = _encoders(topics.values())
    qos = [{"history": "keep_last", "depth": 1000, "reliability": "reliable", "durability": "volatile"}]
    path = Path(path)
    names = list(actuator_names)
    convert = ros_state_function(vehicle)
    with Ros2McapWriter(path, flush_period_s=None, fsync=False, overwrite=overwrite) as w:
        for name, type_name in topics.items():
            w.add_channel(f"{ns}/{name}", type_name, qos)
        for k in range(len(log["t"])):
            ns_time = int(round(float(log["t"][k]) * 1e9))
            stamp = _stamp(ns_time)
            pos, quat, tw, a = convert(log["eta"][k], log["v"][k], log["v_dot"][k])
            msgs = {
                "odom": {"header": {"stamp": stamp, "frame_id": "odom"}, "child_frame_id": "base_link",
                         "pose": {"pose": {"position": _xyz(pos), "orientation": dict(zip("xyzw", map(float, quat)))}},
                         "twist": {"twist": {"linear": _xyz(tw[:3]), "angular": _xyz(tw[3:])}}},
                "accel": {"header": {"stamp": stamp, "frame_id": "base_link"},
                          "accel": {"linear": _xyz(a[:3]), "angular": _xyz(a[3:])}},
                "joint_states": {"header": {"stamp": stamp}, "name": names,
                                 "position": [float(x) for x in log["u"][k]]},
                "u_c": {"data": [float(x) for x in log["u_c"][k]]},
            }
            for name, msg in msgs.items():
                w.write(f"{ns}/{name}", enc[topics[name]](msg), ns_time, ns_time)
        marks = faults.onsets() if faults else []
        if marks:
            fault_topic = f"{ns}/fault_events"
            w.add_channel(fault_topic, FAULT_EVENTS_TYPE, qos)
            encode = _encoders([FAULT_EVENTS_TYPE])[FAULT_EVENTS_TYPE]
            t_log = np.asarray(log["t"], float)
            for mark in marks:
                k = int(np.searchsorted(t_log, mark[0] - 1e-9))
                if k >= t_log.size:
                    continue                      # after the run's end
                ns_time = int(round(float(t_log[k]) * 1e9))
                name, hw, level, message, values = mark_status(mark, float(t_log[k]))
                msg = {"header": {"stamp": _stamp(ns_time), "frame_id": ""},
                       "status": [{"level": level, "name": name, "message": message, "hardware_id": hw,
                                   "values": [{"key": k_, "value": v_} for k_, v_ in values.items()]}]}
                w.write(fault_topic, encode(msg), ns_time, ns_time)
        meta = {"vehicle": vehicle, "namespace": ns or "/", "lockstep": "true", "use_sim_time": "true"}
        if faults:
            meta["faults"] = json.dumps(list(faults.specs))
        meta.update({k: v if isinstance(v, str) else json.dumps(v) for k, v in (metadata or {}).items()})
        w.add_metadata(RUN_METADATA_NAME, meta)
    return path


def write_pid_log(settings, pid_log, path) -> str:
    """The PID baseline's run of ``settings`` (``reproduce`` of a ``thrusters_and_pose`` example) as an MCAP log with
    the simulator's topics in its example's namespace (:func:`write_run_log`), for ``identify``; its path.
    """
    r = resolve(settings)
    meta = {"example": r.settings.example, "law": "pid", "true_values": dict(r.true_values),
            "initial_estimates": dict(r.initial_estimates), "sample_rate_hz": str(r.settings.sample_rate_hz)}
    return str(write_run_log(path, pid_log, vehicle=r.name, actuator_names=r.vehicle.actuator_names,
                             namespace=EXAMPLES[r.settings.example].namespace, metadata=meta, overwrite=True))
