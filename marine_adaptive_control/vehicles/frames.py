"""Frame conventions: the core's marine NED/FRD ↔ the ROS topics' REP-103 ENU/FLU.

The numerical core (Fossen) uses

* world frame **NED**: x north, y east, z down; heading ψ measured from north, positive clockwise
  seen from above (toward east);
* body frame **FRD**: x forward, y starboard, z down; yaw rate r > 0 turns the bow to starboard.

ROS topics follow REP-103:

* world frame **ENU** (``odom``, ``map``): x east, y north, z up; yaw measured from east, positive
  counter-clockwise seen from above;
* body frame **FLU** (``base_link``): x forward, y port (left), z up.

Both pairs are related by constant rotations of π about an axis, so every conversion is its own
inverse up to the choice of branch for angles:

=====================  =================================  ======================================
quantity               NED/FRD (core)                      ENU/FLU (ROS)
=====================  =================================  ======================================
position               (x_N, y_E, z_D)                     (x, y, z) = (y_E, x_N, −z_D)
heading / yaw          ψ (from north, clockwise)           yaw = π/2 − ψ (from east, anticlockwise)
body velocity          (u, v, w), (p, q, r)                (u, −v, −w), (p, −q, −r)
body acceleration      (u̇, v̇, ẇ), (ṗ, q̇, ṙ)                (u̇, −v̇, −ẇ), (ṗ, −q̇, −ṙ)
=====================  =================================  ======================================

So a vessel heading north (ψ = 0) has ENU yaw π/2; heading east (ψ = π/2) has ENU yaw 0; a
starboard turn (r > 0 in FRD) is a negative angular velocity about the FLU z axis.

Compass headings (degrees from north, clockwise) are ψ in degrees: ``yaw = π/2 − radians(compass)``.

The 1-DOF examples embed in the plane as follows (see :class:`~.VehicleFrames`):

* ``rov_surge``: η = distance travelled along the body x axis, v = u. The ROV keeps a constant
  heading ψ = π/2 (east), so its track is the ENU x axis of ``odom``: pose x = η, yaw = 0,
  twist.linear.x = u — the usual ROS picture of a robot starting at the origin facing +x.
* ``nomoto_ship``: η = ψ, v = r, no translation: orientation = yaw(π/2 − ψ), twist.angular.z = −r.
* ``vessel_3dof``: η = (x_N, y_E, ψ), v = (u, v, r) map as in the table (planar, z = 0).

* 6-DOF vehicles (``bluerov2_heavy``, :class:`Spatial6`): η = (x_N, y_E, z_D, φ, θ, ψ) with Fossen's
  zyx Euler angles of the FRD body in NED, v = (u, v, w, p, q, r). The pose is the full ENU position
  (y_E, x_N, −z_D) and the quaternion of the FLU body in ENU, :class:`SpatialState`. With
  M = R_ENU←NED = R_z(π/2)·diag(1, −1, −1) and D = R_FRD←FLU = diag(1, −1, −1),
  R_ENU←FLU = M R_zyx(φ, θ, ψ) D = R_zyx(φ, −θ, π/2 − ψ) (D R_z(ψ) D = R_z(−ψ), D R_y(θ) D = R_y(−θ),
  D R_x(φ) D = R_x(φ)): the ENU/FLU zyx Euler angles are (φ, −θ, π/2 − ψ) — the planar yaw rule
  with roll kept and pitch negated. Body vectors flip as (1, −1, −1, 1, −1, −1).

Set-points and outputs use the same embedding: a pose set-point (``reference/pose``) is read as a
full NED pose η6 = (x_N, y_E, z_D, φ, θ, ψ) (:func:`pose_ned_from_ros`) and mapped to η by
:meth:`~.VehicleFrames.pose_setpoint` (planar vehicles take (x_N, y_E, ψ): the ROV's track distance is
the projection on its track; the ship takes ψ only); a twist set-point (``reference/twist``) as
(u, v, w, p, q, r) in FRD (:func:`twist_frd_from_ros`), mapped to v by
:meth:`~.VehicleFrames.twist_setpoint`. The commanded generalised force τ = B u_c goes out as a body
wrench (:meth:`~.VehicleFrames.wrench_to_ros`): τ is dual to v, and each embedding picks components of
(u, …, r), so τ takes the same places in (X, Y, Z, K, M, N) and the same FRD → FLU signs.

REP-156-style frame ids (``odom_ned``, ``base_link_frd``) mark values already in NED / FRD
(:data:`NED_SUFFIX`, :data:`FRD_SUFFIXES`; ``_fsd``, forward-starboard-down, is FRD too): the
set-point readers then take them as they are.

Numpy only (no ROS import), so the conversions are tested without a ROS installation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

HALF_PI = 0.5 * math.pi

#: Heading of the surge-only ROV in NED: east, so that its track is the ENU x axis.
ROV_SURGE_HEADING_NED = HALF_PI


def wrap_to_pi(a):
    """Angle(s) mapped to [−π, π)."""
    return (np.asarray(a, float) + math.pi) % (2.0 * math.pi) - math.pi


# -- world frame ----------------------------------------------------------------------------------

def heading_ned_to_yaw_enu(psi):
    """ENU yaw (from east, anticlockwise) of an NED heading ψ (from north, clockwise), in [−π, π)."""
    return wrap_to_pi(HALF_PI - np.asarray(psi, float))


def yaw_enu_to_heading_ned(yaw):
    """NED heading ψ of an ENU yaw, in [−π, π). Inverse of :func:`heading_ned_to_yaw_enu`."""
    return wrap_to_pi(HALF_PI - np.asarray(yaw, float))


def compass_deg_to_yaw_enu(compass_deg):
    """ENU yaw [rad] of a compass heading [deg, from north, clockwise]."""
    return heading_ned_to_yaw_enu(np.radians(compass_deg))


def yaw_enu_to_compass_deg(yaw):
    """Compass heading in [0, 360) degrees of an ENU yaw [rad]."""
    return np.degrees(yaw_enu_to_heading_ned(yaw)) % 360.0


def position_ned_to_enu(p):
    """(x_N, y_E[, z_D]) → (x_E, y_N[, z_U]); arrays shape (2,) or (3,)."""
    p = np.asarray(p, float)
    if p.shape == (2,):
        return np.array([p[1], p[0]])
    if p.shape == (3,):
        return np.array([p[1], p[0], -p[2]])
    raise ValueError(f"position: expected shape (2,) or (3,), got {p.shape}")


def position_enu_to_ned(p):
    """Inverse of :func:`position_ned_to_enu` (the same swap)."""
    return position_ned_to_enu(p)


def pose_ned_to_enu(eta):
    """Planar pose η = (x_N, y_E, ψ) → (x_E, y_N, yaw_ENU)."""
    eta = np.asarray(eta, float).reshape(3)
    return np.array([eta[1], eta[0], float(heading_ned_to_yaw_enu(eta[2]))])


def pose_enu_to_ned(pose):
    """(x_E, y_N, yaw_ENU) → η = (x_N, y_E, ψ), ψ in [−π, π)."""
    pose = np.asarray(pose, float).reshape(3)
    return np.array([pose[1], pose[0], float(yaw_enu_to_heading_ned(pose[2]))])


# -- body frame -----------------------------------------------------------------------------------

_FRD_FLU_PLANAR = np.array([1.0, -1.0, -1.0])           # (u, v, r) and (u̇, v̇, ṙ)
_FRD_FLU_6 = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])  # (u, v, w, p, q, r)


def body_frd_to_flu(nu):
    """Body velocity or acceleration FRD → FLU: planar (u, v, r) shape (3,) or 6-DOF shape (6,).

    Self-inverse: the same function converts FLU → FRD.
    """
    nu = np.asarray(nu, float)
    if nu.shape == (3,):
        return nu * _FRD_FLU_PLANAR
    if nu.shape == (6,):
        return nu * _FRD_FLU_6
    raise ValueError(f"body vector: expected shape (3,) or (6,), got {nu.shape}")


body_flu_to_frd = body_frd_to_flu


# -- quaternions (x, y, z, w), rotation about the ENU z axis -----------------------------------

def yaw_to_quaternion(yaw):
    """Quaternion (x, y, z, w) of a pure rotation by ``yaw`` about z (ENU, REP-103)."""
    h = 0.5 * float(yaw)
    return np.array([0.0, 0.0, math.sin(h), math.cos(h)])


def quaternion_to_yaw(q):
    """Yaw in [−π, π) of a quaternion (x, y, z, w) (the z-y-x Euler yaw; exact for pure yaw)."""
    x, y, z, w = (float(c) for c in q)
    return float(wrap_to_pi(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))))


def quaternion_to_euler_zyx(q):
    """(roll, pitch, yaw) of a unit quaternion (x, y, z, w): R = R_z(yaw) R_y(pitch) R_x(roll).

    Yaw is :func:`quaternion_to_yaw`'s (so planar readers agree bit for bit); pitch in [−π/2, π/2].
    """
    x, y, z, w = (float(c) for c in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch, quaternion_to_yaw(q)


def euler_zyx_to_quaternion(roll, pitch, yaw):
    """Unit quaternion (x, y, z, w) of R_z(yaw) R_y(pitch) R_x(roll) (angles in rad)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def pose6_ned_to_enu(eta):
    """η6 = (x_N, y_E, z_D, φ, θ, ψ) → ROS pose (x, y, z, q_x, q_y, q_z, q_w) in ENU (FLU attitude)."""
    eta = np.asarray(eta, float).reshape(6)
    q = euler_zyx_to_quaternion(eta[3], -eta[4], float(heading_ned_to_yaw_enu(eta[5])))
    return np.concatenate((position_ned_to_enu(eta[:3]), q))


def pose6_enu_to_ned(pose):
    """ROS pose (x, y, z, q_x, q_y, q_z, q_w) in ENU → η6; inverse of :func:`pose6_ned_to_enu`."""
    pose = np.asarray(pose, float).reshape(7)
    return pose_ned_from_ros(pose[:3], pose[3:])


# -- set-point frames ----------------------------------------------------------------------------

#: Suffix of a world frame id whose pose is in NED with an FRD body attitude (``odom_ned``).
NED_SUFFIX = "_ned"
#: Suffixes of a body frame id whose twist is in FRD: ``base_link_frd`` (MAVROS' spelling) and
#: ``base_link_fsd`` (forward-starboard-down, the same axes).
FRD_SUFFIXES = ("_frd", "_fsd")


def pose_ned_from_ros(position, quaternion, ned=False):
    """Full NED pose η6 = (x_N, y_E, z_D, φ, θ, ψ) of a ROS pose.

    Args:
        position: (x, y, z) in an ENU world frame (``ned`` False) or NED (``ned`` True).
        quaternion: (x, y, z, w), unit: the FLU body in ENU, or (``ned``) the FRD body in NED.
        ned: the pose is in a ``*_ned`` frame: values taken as they are (zyx Euler angles of q).
    """
    p = np.asarray(position, float).reshape(3)
    roll, pitch, yaw = quaternion_to_euler_zyx(quaternion)
    if ned:
        return np.array([p[0], p[1], p[2], roll, pitch, yaw])
    return np.array([p[1], p[0], -p[2], roll, -pitch, float(yaw_enu_to_heading_ned(yaw))])


def twist_frd_from_ros(linear, angular, frd=False):
    """FRD body velocity (u, v, w, p, q, r) of a ROS twist (linear (3,), angular (3,)).

    ``frd`` False: the twist is in FLU (REP-103 ``base_link``) and is converted; True (a ``*_frd``
    frame): taken as it is.
    """
    nu = np.concatenate((np.asarray(linear, float).reshape(3), np.asarray(angular, float).reshape(3)))
    return nu if frd else body_flu_to_frd(nu)


#: Planar components (x_N, y_E, ψ) of η6 and (u, v, r) of ν6.
PLANAR_OF_6 = np.array([0, 1, 5])


# -- per-vehicle embedding ------------------------------------------------------------------------

@dataclass(frozen=True)
class PlanarState:
    """A vehicle's planar state in ROS frames (ENU world, FLU body).

    Attributes:
        pose: (x, y, yaw) in ``odom`` [m, m, rad].
        twist: (v_x, v_y, ω_z) in ``base_link`` [m/s, m/s, rad/s].
        accel: (a_x, a_y, α_z) in ``base_link`` [m/s², m/s², rad/s²].
    """

    pose: np.ndarray
    twist: np.ndarray
    accel: np.ndarray


@dataclass(frozen=True)
class SpatialState:
    """A 6-DOF vehicle's state in ROS frames (ENU world, FLU body).

    Attributes:
        pose: (x, y, z, q_x, q_y, q_z, q_w): position in ``odom`` [m] and the FLU body's attitude.
        twist: (v_x, v_y, v_z, ω_x, ω_y, ω_z) in ``base_link`` [m/s, rad/s].
        accel: the body acceleration, the same layout [m/s², rad/s²].
    """

    pose: np.ndarray
    twist: np.ndarray
    accel: np.ndarray


class PlanarEmbedding:
    """How a vehicle's core vectors (η, v, v̇) (NED/FRD) sit in the horizontal plane.

    Subclasses map them to and from planar NED/FRD triples (η3 = (x_N, y_E, ψ), ν3 = (u, v, r),
    ν̇3); :class:`~.VehicleFrames` adds the NED/FRD ↔ ENU/FLU conversion. Each registered vehicle names
    its embedding (:mod:`marine_adaptive_control.vehicles`).
    """

    n: int

    def to_planar(self, eta, v, v_dot):  # pragma: no cover - interface
        """Core (η, v, v̇) → planar NED/FRD (η3, ν3, ν̇3)."""
        raise NotImplementedError

    def from_planar(self, eta3, nu3, nu3_dot):  # pragma: no cover - interface
        """Planar NED/FRD (η3, ν3, ν̇3) → core (η, v, v̇)."""
        raise NotImplementedError


class SurgeTrack(PlanarEmbedding):
    """1 DOF along a straight track at the fixed NED heading ``heading``: η = distance, v = u."""

    n = 1

    def __init__(self, heading=ROV_SURGE_HEADING_NED):
        self.heading = float(heading)

    def to_planar(self, eta, v, v_dot):
        psi = self.heading
        eta3 = np.array([eta[0] * math.cos(psi), eta[0] * math.sin(psi), psi])
        return eta3, np.array([v[0], 0.0, 0.0]), np.array([v_dot[0], 0.0, 0.0])

    def from_planar(self, eta3, nu3, nu3_dot):
        psi = self.heading
        along = eta3[0] * math.cos(psi) + eta3[1] * math.sin(psi)   # projection on the track
        return np.array([along]), nu3[:1].copy(), nu3_dot[:1].copy()


class YawOnly(PlanarEmbedding):
    """1 DOF heading at the origin: η = ψ, v = r, no translation."""

    n = 1

    def to_planar(self, eta, v, v_dot):
        return np.array([0.0, 0.0, eta[0]]), np.array([0.0, 0.0, v[0]]), np.array([0.0, 0.0, v_dot[0]])

    def from_planar(self, eta3, nu3, nu3_dot):
        return eta3[2:].copy(), nu3[2:].copy(), nu3_dot[2:].copy()


class Planar3(PlanarEmbedding):
    """3 DOF in the plane: η = (x_N, y_E, ψ), v = (u, v, r) as they are."""

    n = 3

    def to_planar(self, eta, v, v_dot):
        return eta.reshape(3), v.reshape(3), v_dot.reshape(3)

    def from_planar(self, eta3, nu3, nu3_dot):
        return eta3, nu3, nu3_dot


class Spatial6:
    """6 DOF (η = (x_N, y_E, z_D, φ, θ, ψ), v = (u, v, w, p, q, r)): the full pose, no plane (see module docs)."""

    n = 6
