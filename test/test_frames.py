"""NED/FRD ↔ ENU/FLU conversions (marine_adaptive_control.vehicles.frames): known cases and round trips, planar and
the 6-DOF embedding (frames.Spatial6: NED/FRD with zyx Euler angles ↔ ENU/FLU with a quaternion).
"""

import math

import numpy as np
import pytest

from marine_adaptive_control.core.kinematics import Euler6DOF
from marine_adaptive_control.vehicles import VehicleFrames
from marine_adaptive_control.vehicles import frames as fr
from marine_adaptive_control.vehicles.frames import (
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

ATOL = 1e-12


@pytest.mark.parametrize("psi, yaw", [
    (0.0, math.pi / 2),            # heading north → ENU yaw +90°
    (math.pi / 2, 0.0),            # heading east → ENU yaw 0
    (math.pi, -math.pi / 2),       # heading south → ENU yaw −90°
    (-math.pi / 2, -math.pi),      # heading west → ENU yaw ±180° (−π in [−π, π))
    (math.radians(30), math.radians(60)),
])
def test_heading_to_yaw_known_cases(psi, yaw):
    assert float(fr.heading_ned_to_yaw_enu(psi)) == pytest.approx(yaw, abs=ATOL)
    back = float(fr.yaw_enu_to_heading_ned(yaw))
    assert float(fr.wrap_to_pi(back - psi)) == pytest.approx(0.0, abs=ATOL)


def test_compass_conversion():
    assert float(fr.compass_deg_to_yaw_enu(0.0)) == pytest.approx(math.pi / 2, abs=ATOL)
    assert float(fr.compass_deg_to_yaw_enu(90.0)) == pytest.approx(0.0, abs=ATOL)
    assert float(fr.yaw_enu_to_compass_deg(0.0)) == pytest.approx(90.0, abs=1e-9)
    assert float(fr.yaw_enu_to_compass_deg(math.pi / 2)) == pytest.approx(0.0, abs=1e-9)
    assert float(fr.yaw_enu_to_compass_deg(-math.pi / 2)) == pytest.approx(180.0, abs=1e-9)  # south
    deg = np.linspace(0.0, 359.0, 37)
    assert np.allclose(fr.yaw_enu_to_compass_deg(fr.compass_deg_to_yaw_enu(deg)), deg, atol=1e-9)


def test_wrap_range():
    a = np.linspace(-20.0, 20.0, 401)
    w = fr.wrap_to_pi(a)
    assert np.all(w >= -math.pi) and np.all(w < math.pi)
    assert np.allclose(np.sin(w), np.sin(a)) and np.allclose(np.cos(w), np.cos(a))


def test_position_swap():
    assert np.array_equal(fr.position_ned_to_enu([1.0, 2.0]), [2.0, 1.0])        # 1 m north, 2 m east
    assert np.array_equal(fr.position_ned_to_enu([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])  # 3 m deep → z = −3
    p = np.array([0.3, -4.0, 7.5])
    assert np.array_equal(fr.position_enu_to_ned(fr.position_ned_to_enu(p)), p)
    with pytest.raises(ValueError):
        fr.position_ned_to_enu([1.0])


def test_body_known_cases():
    # Starboard turn (r > 0 in FRD) is a negative rotation about FLU z (up).
    assert fr.body_frd_to_flu([0.0, 0.0, 0.2])[2] == pytest.approx(-0.2)
    # Moving to starboard (v > 0) is moving to the right: negative FLU y.
    assert fr.body_frd_to_flu([1.0, 0.5, 0.0]).tolist() == [1.0, -0.5, 0.0]
    # 6 DOF: heave down (w > 0) is negative FLU z; roll p keeps its sign, pitch q flips.
    assert fr.body_frd_to_flu([1, 2, 3, 4, 5, 6]).tolist() == [1, -2, -3, 4, -5, -6]
    with pytest.raises(ValueError):
        fr.body_frd_to_flu([1.0, 2.0])


def test_body_round_trip():
    rng = np.random.default_rng(3)
    for shape in (3, 6):
        nu = rng.normal(size=shape)
        assert np.array_equal(fr.body_flu_to_frd(fr.body_frd_to_flu(nu)), nu)


def test_quaternion_yaw():
    q = fr.yaw_to_quaternion(math.pi / 2)
    assert q == pytest.approx([0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)])
    assert np.linalg.norm(q) == pytest.approx(1.0)
    for yaw in np.linspace(-math.pi, math.pi - 1e-9, 25):
        assert fr.quaternion_to_yaw(fr.yaw_to_quaternion(yaw)) == pytest.approx(yaw, abs=1e-12)
    # q and −q are the same rotation
    assert fr.quaternion_to_yaw(-fr.yaw_to_quaternion(1.0)) == pytest.approx(1.0, abs=1e-12)
    # beyond ±π the yaw comes back wrapped
    assert fr.quaternion_to_yaw(fr.yaw_to_quaternion(3 * math.pi / 2)) == pytest.approx(-math.pi / 2)


def test_pose_known_and_round_trip():
    # 10 m north, 5 m east, heading north → ENU (5, 10), yaw π/2
    assert fr.pose_ned_to_enu([10.0, 5.0, 0.0]) == pytest.approx([5.0, 10.0, math.pi / 2])
    eta = np.array([-3.0, 2.0, 2.5])
    assert fr.pose_enu_to_ned(fr.pose_ned_to_enu(eta)) == pytest.approx(eta, abs=ATOL)


def test_velocity_in_world_consistent():
    """Rotating the body velocity into the world agrees in both conventions."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        x, y, psi = rng.normal(size=3) * [5, 5, 2]
        nu = rng.normal(size=3)
        c, s = math.cos(psi), math.sin(psi)
        ned_rate = np.array([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1]])   # η̇ = R(ψ) ν (NED)
        pose = fr.pose_ned_to_enu([x, y, psi])
        flu = fr.body_frd_to_flu(nu)
        cy, sy = math.cos(pose[2]), math.sin(pose[2])
        enu_rate = np.array([cy * flu[0] - sy * flu[1], sy * flu[0] + cy * flu[1]])
        assert enu_rate == pytest.approx(fr.position_ned_to_enu(ned_rate), abs=1e-12)
        # ψ̇ = r (NED) and yaẇ = ω_z (ENU) are consistent: yaw = π/2 − ψ ⇒ yaẇ = −r = ω_z
        assert flu[2] == pytest.approx(-nu[2])


def test_vehicle_frames_rov_surge():
    vf = VehicleFrames("rov_surge")
    st = vf.to_ros([12.0], [1.5], [0.2])
    assert st.pose == pytest.approx([12.0, 0.0, 0.0], abs=1e-12)   # along the odom x axis, facing +x
    assert st.twist.tolist() == [1.5, 0.0, 0.0]
    assert st.accel.tolist() == [0.2, 0.0, 0.0]
    eta, v, v_dot = vf.from_ros(st.pose, st.twist, st.accel)
    assert eta == pytest.approx([12.0], abs=1e-12) and v.tolist() == [1.5] and v_dot.tolist() == [0.2]


def test_vehicle_frames_nomoto_ship():
    vf = VehicleFrames("nomoto_ship")
    st = vf.to_ros([0.0], [0.05], [-0.01])                          # heading north, turning to starboard
    assert st.pose == pytest.approx([0.0, 0.0, math.pi / 2])
    assert st.twist == pytest.approx([0.0, 0.0, -0.05])
    assert st.accel == pytest.approx([0.0, 0.0, 0.01])
    eta, v, v_dot = vf.from_ros(st.pose, st.twist, st.accel)
    assert eta == pytest.approx([0.0], abs=1e-12)
    assert v == pytest.approx([0.05]) and v_dot == pytest.approx([-0.01])
    # 20° to starboard of north → ENU yaw 70°
    st = vf.to_ros([math.radians(20)], [0.0], [0.0])
    assert st.pose[2] == pytest.approx(math.radians(70))
    # a heading beyond π comes back wrapped
    eta, _, _ = vf.from_ros(*vf.to_ros([3.5], [0.0], [0.0]).__dict__.values())
    assert float(fr.wrap_to_pi(eta[0] - 3.5)) == pytest.approx(0.0, abs=1e-12)
    assert -math.pi <= eta[0] < math.pi


def test_vehicle_frames_vessel_round_trip():
    vf = VehicleFrames("vessel_3dof")
    rng = np.random.default_rng(11)
    for _ in range(10):
        eta = rng.normal(size=3) * [10, 10, 1]
        v, v_dot = rng.normal(size=3), rng.normal(size=3)
        st = vf.to_ros(eta, v, v_dot)
        e2, v2, a2 = vf.from_ros(st.pose, st.twist, st.accel)
        assert e2 == pytest.approx(eta, abs=1e-12)
        assert v2 == pytest.approx(v) and a2 == pytest.approx(v_dot)


def test_unknown_vehicle():
    with pytest.raises(ValueError, match="unknown vehicle"):
        VehicleFrames("submarine")


def test_frames_import_without_ros():
    import subprocess
    import sys
    from pathlib import Path
    code = ("import sys; sys.modules['rclpy'] = None\n"
            "import marine_adaptive_control.vehicles.frames as f\n"
            "assert abs(float(f.heading_ned_to_yaw_enu(0.0)) - 1.5707963267948966) < 1e-15\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=Path(__file__).resolve().parents[1])
    assert r.returncode == 0, r.stderr


# -- the 6-DOF embedding (frames.Spatial6) ----------------------------------------------------------------------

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
