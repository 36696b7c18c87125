"""Reference models: exact discretisation, bounded derivatives, clamping, shortest-way angles."""

import math

import numpy as np
import pytest

from marine_adaptive_control.core.reference import ACCEL_BOUND_FACTOR_ZETA1, ReferenceModel, SetpointSchedule

pytestmark = pytest.mark.offline


def fine_solution(omega, zeta, rate, h, setpoints, x0=0.0, sub=100):
    """Integrate the same 3rd-order filter + rate limiter with RK4 at h/sub (an independent check)."""
    a2, a1, a0 = (2 * zeta + 1) * omega, (2 * zeta + 1) * omega ** 2, omega ** 3
    x = np.array([x0, 0.0, 0.0])
    r = x0
    out = []
    dt = h / sub
    for sp in setpoints:
        out.append(x.copy())
        step = np.clip(sp - r, -rate * h, rate * h)
        rdot = step / h
        for i in range(sub):
            def f(z, t, r=r, rdot=rdot):
                return np.array([z[1], z[2], a0 * (r + rdot * t - z[0]) - a1 * z[1] - a2 * z[2]])
            t = i * dt
            k1 = f(x, t)
            k2 = f(x + dt / 2 * k1, t + dt / 2)
            k3 = f(x + dt / 2 * k2, t + dt / 2)
            k4 = f(x + dt * k3, t + dt)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        r = r + step
    return np.array(out)


@pytest.mark.parametrize("omega,zeta", [(1.0, 1.0), (0.5, 1.5)])
def test_exact_discretisation_matches_fine_integration(omega, zeta):
    h, rate = 0.1, 0.4
    sps = [1.0] * 60 + [-0.5] * 60 + [0.3] * 40
    ref = ReferenceModel(1, omega, zeta, rate, -np.inf, np.inf, h)
    got = []
    for sp in sps:
        x, xd, xdd, _ = ref.outputs()
        got.append([x[0], xd[0], xdd[0]])
        ref.advance([sp])
    assert np.allclose(np.array(got), fine_solution(omega, zeta, rate, h, sps), atol=1e-9)


def test_derivative_bounds_hold_for_random_setpoints():
    rng = np.random.default_rng(3)
    omega, rate, h = 1.3, 0.5, 0.1
    ref = ReferenceModel(2, omega, 1.0, rate, -np.inf, np.inf, h)
    max_d, max_dd, max_jerk_jump = 0.0, 0.0, 0.0
    sp = np.zeros(2)
    jerk_prev = None
    for k in range(5000):
        if k % 37 == 0:
            sp = rng.uniform(-20, 20, 2)
        x, xd, xdd, jerk = ref.outputs()
        max_d, max_dd = max(max_d, np.abs(xd).max()), max(max_dd, np.abs(xdd).max())
        if jerk_prev is not None:
            max_jerk_jump = max(max_jerk_jump, np.abs(jerk - jerk_prev).max())
        jerk_prev = jerk
        ref.advance(sp)
    assert max_d <= rate * (1 + 1e-9)
    assert max_dd <= ACCEL_BOUND_FACTOR_ZETA1 * omega * rate * (1 + 1e-9)
    assert max_dd > 0.9 * ACCEL_BOUND_FACTOR_ZETA1 * omega * rate   # the bound is tight, not loose
    # x⃛ is continuous: between samples it changes by O(h), no jumps
    assert max_jerk_jump < 2 * omega ** 3 * rate * h * 3


def test_setpoints_are_clamped():
    ref = ReferenceModel(1, 1.0, 1.0, 100.0, 0.0, 2.0, 0.1)
    for _ in range(500):
        ref.advance([1000.0])           # an errant publisher asking for 1 km
    x, xd, _, _ = ref.outputs()
    assert ref.setpoint_filtered[0] == 2.0 and abs(x[0] - 2.0) < 1e-6 and abs(xd[0]) < 1e-6


def test_heading_goes_the_short_way_round():
    ref = ReferenceModel(1, 1.0, 1.0, 0.2, -np.inf, np.inf, 0.1, angular=[True], x0=[math.radians(170)])
    for _ in range(400):
        ref.advance([math.radians(-170)])
    x = ref.outputs()[0][0]
    assert abs(x - math.radians(190)) < 1e-6  # +20°, not −340°


def test_schedule_repeats():
    s = SetpointSchedule([0.0, 5.0], [1.0, 2.0], repeat_period=10.0)
    assert [s(t)[0] for t in (0.0, 4.9, 5.0, 9.99, 10.0, 15.5)] == [1.0, 1.0, 2.0, 2.0, 1.0, 2.0]
