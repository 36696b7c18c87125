"""NED/FRD ↔ ENU/FLU conversions (marine_adaptive_control.frames): known cases and round trips."""

import math

import numpy as np
import pytest

from marine_adaptive_control import frames as fr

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
    vf = fr.VehicleFrames("rov_surge")
    st = vf.to_ros([12.0], [1.5], [0.2])
    assert st.pose == pytest.approx([12.0, 0.0, 0.0], abs=1e-12)   # along the odom x axis, facing +x
    assert st.twist.tolist() == [1.5, 0.0, 0.0]
    assert st.accel.tolist() == [0.2, 0.0, 0.0]
    eta, v, v_dot = vf.from_ros(st.pose, st.twist, st.accel)
    assert eta == pytest.approx([12.0], abs=1e-12) and v.tolist() == [1.5] and v_dot.tolist() == [0.2]


def test_vehicle_frames_nomoto_ship():
    vf = fr.VehicleFrames("nomoto_ship")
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
    vf = fr.VehicleFrames("vessel_3dof")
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
        fr.VehicleFrames("submarine")


def test_frames_import_without_ros():
    import subprocess
    import sys
    from pathlib import Path
    code = ("import sys; sys.modules['rclpy'] = None\n"
            "import marine_adaptive_control.frames as f\n"
            "assert abs(float(f.heading_ned_to_yaw_enu(0.0)) - 1.5707963267948966) < 1e-15\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=Path(__file__).resolve().parents[1])
    assert r.returncode == 0, r.stderr
