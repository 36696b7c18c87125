"""The 6-DOF frame embedding (frames.Spatial6): NED/FRD with zyx Euler angles ↔ ENU/FLU with a quaternion."""

import math

import numpy as np
import pytest

from marine_adaptive_control.core.kinematics import Euler6DOF
from marine_adaptive_control.frames import (
    VehicleFrames,
    euler_zyx_to_quaternion,
    heading_ned_to_yaw_enu,
    pose6_enu_to_ned,
    pose6_ned_to_enu,
    pose_ned_from_ros,
    quaternion_to_euler_zyx,
    quaternion_to_yaw,
    wrap_to_pi,
    yaw_to_quaternion,
)

pytestmark = pytest.mark.offline

#: R_ENU←NED and R_FRD←FLU (both symmetric, self-inverse).
M_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
D_FRD_FLU = np.diag([1.0, -1.0, -1.0])


def matrix(q):
    """Rotation matrix of a unit quaternion (x, y, z, w) (Hamilton, active)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def random_eta(rng):
    return np.array([*rng.uniform(-20, 20, 3), rng.uniform(-math.pi, math.pi), rng.uniform(-1.4, 1.4),
                     rng.uniform(-math.pi, math.pi)])


@pytest.mark.parametrize("seed", range(20))
def test_attitude_is_M_R_D_and_round_trips(seed):
    """The ENU/FLU quaternion is R_ENU←FLU = M R_zyx(φ, θ, ψ) D (Fossen's R of the core), and back."""
    eta = random_eta(np.random.default_rng(seed))
    pose = pose6_ned_to_enu(eta)
    assert np.linalg.norm(pose[3:]) == pytest.approx(1.0, abs=1e-15)
    R_nb = Euler6DOF.rotation(*eta[3:])
    assert matrix(pose[3:]) == pytest.approx(M_ENU_NED @ R_nb @ D_FRD_FLU, abs=1e-12)
    assert pose[:3] == pytest.approx([eta[1], eta[0], -eta[2]], abs=0)
    back = pose6_enu_to_ned(pose)
    assert back[:5] == pytest.approx(eta[:5], abs=1e-12)
    assert float(wrap_to_pi(back[5] - eta[5])) == pytest.approx(0.0, abs=1e-12)


def test_pure_yaw_agrees_with_the_planar_rule():
    for psi in np.linspace(-3.0, 3.0, 13):
        q = pose6_ned_to_enu([0, 0, 0, 0, 0, psi])[3:]
        assert q == pytest.approx(yaw_to_quaternion(heading_ned_to_yaw_enu(psi)), abs=1e-15)
        assert quaternion_to_yaw(q) == quaternion_to_euler_zyx(q)[2]


def test_euler_quaternion_round_trip_and_ned_option():
    rng = np.random.default_rng(7)
    for _ in range(20):
        r, p, y = rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)
        assert quaternion_to_euler_zyx(euler_zyx_to_quaternion(r, p, y)) == pytest.approx((r, p, y), abs=1e-12)
        # a pose in odom_ned (FRD body in NED) is η6 as it is
        eta = pose_ned_from_ros((1.0, 2.0, 3.0), euler_zyx_to_quaternion(r, p, y), ned=True)
        assert eta == pytest.approx([1.0, 2.0, 3.0, r, p, y], abs=1e-12)


def test_known_case_nose_up_heading_east():
    """Heading east (ψ = π/2), nose up 0.3 rad (θ = 0.3 in NED/FRD): in ENU/FLU yaw 0, pitch −0.3 (REP-103:
    a positive pitch about FLU y, which points left, puts the nose down).
    """
    q = pose6_ned_to_enu([0, 0, 0, 0.0, 0.3, math.pi / 2])[3:]
    assert quaternion_to_euler_zyx(q) == pytest.approx((0.0, -0.3, 0.0), abs=1e-12)
    nose = matrix(q) @ [1.0, 0.0, 0.0]                      # body x in ENU
    assert nose == pytest.approx([math.cos(0.3), 0.0, math.sin(0.3)], abs=1e-12)   # east and up


def test_vehicle_frames_6dof_round_trip_and_planar_input_refused():
    frames = VehicleFrames("bluerov2_heavy")
    rng = np.random.default_rng(2)
    eta, v, a = random_eta(rng), rng.normal(size=6), rng.normal(size=6)
    st = frames.to_ros(eta, v, a)
    assert st.twist == pytest.approx(v * [1, -1, -1, 1, -1, -1], abs=0)
    back = frames.from_ros(st.pose, st.twist, st.accel)
    assert back[0][:5] == pytest.approx(eta[:5], abs=1e-12) and back[1] == pytest.approx(v, abs=0)
    assert back[2] == pytest.approx(a, abs=0)
    with pytest.raises(ValueError, match="expected pose"):
        frames.from_ros((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    force, torque = frames.wrench_to_ros([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    assert list(force) == [1.0, -2.0, -3.0] and list(torque) == [4.0, -5.0, -6.0]


@pytest.mark.parametrize("vehicle", ["rov_surge", "nomoto_ship", "vessel_3dof"])
def test_planar_vehicles_read_the_full_layouts_as_the_planar_ones(vehicle):
    """The controller reads odom / accel in the full layouts: the same numbers as the planar ones, bit for bit."""
    frames = VehicleFrames(vehicle)
    n = frames.embedding.n
    st = frames.to_ros(np.linspace(0.1, 0.5, n), np.linspace(-0.3, 0.2, n), np.linspace(1.0, 2.0, n))
    full_pose = np.concatenate(([st.pose[0], st.pose[1], 0.0], yaw_to_quaternion(st.pose[2])))
    full = [np.array([b[0], b[1], 0.0, 0.0, 0.0, b[2]]) for b in (st.twist, st.accel)]
    planar = frames.from_ros((st.pose[0], st.pose[1], quaternion_to_yaw(full_pose[3:])), st.twist, st.accel)
    for got, want in zip(frames.from_ros(full_pose, *full), planar):
        assert np.array_equal(got, want)
