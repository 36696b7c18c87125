"""The identities the 6-DOF step's shortcuts rest on (docs/notes/bluerov2-heavy.md, "Performance").

Each shortcut replaces a computation by an exact equivalent: J̈ affine in η̈ (the hold's second v̇), the
BlueROV2's explicit M̂ for (∂Φ/∂a)θ̂ (the reference correction), the kinematics' per-attitude memo, and
the reference model's peeked next state. These tests check the identities themselves, so a shortcut that
stops being exact fails here, not only in a closed-loop tolerance.
"""

import numpy as np
import pytest

from marine_adaptive_control.core.bluerov2_regressor import BlueROV2HeavyRegressor
from marine_adaptive_control.core.errors import SingularityError
from marine_adaptive_control.core.kinematics import Euler6DOF, Identity, Planar3DOF
from marine_adaptive_control.core.reference import ReferenceModel

pytestmark = pytest.mark.offline


@pytest.mark.parametrize("kin", [Euler6DOF(), Planar3DOF(), Identity(1)], ids=["6dof", "3dof", "1dof"])
def test_J_ddot_is_affine_in_eta_ddot_with_J_dot_as_its_slope(kin):
    """J̈(η, η̇, η̈₂) = J̈(η, η̇, η̈₁) + J̇(η, η̈₂ − η̈₁): what CascadedLaw._position_rate uses for the hold's
    second evaluation at v̇ + δa.
    """
    rng = np.random.default_rng(3)
    n = kin.n
    for _ in range(20):
        eta = rng.uniform(-1.0, 1.0, n)
        eta_dot, dd1, dd2 = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
        lhs = kin.J_ddot(eta, eta_dot, dd2)
        rhs = kin.J_ddot(eta, eta_dot, dd1) + kin.J_dot(eta, dd2 - dd1)
        np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-12)


def test_euler_kinematics_memo_never_serves_another_attitude():
    """J, J⁻¹, J̇, J̈ of one object visiting attitudes A, B, A equal a fresh object's at each (bit for bit)."""
    rng = np.random.default_rng(4)
    kin = Euler6DOF()
    etas = [rng.uniform(-1.0, 1.0, 6) for _ in range(3)]
    for eta in etas + etas[::-1] + [etas[0].copy()]:
        fresh = Euler6DOF()
        w, x = rng.normal(size=6), rng.normal(size=6)
        for name, args in (("J", ()), ("J_inv", ()), ("J_dot", (w,)), ("J_ddot", (w, x))):
            np.testing.assert_array_equal(getattr(kin, name)(eta, *args), getattr(fresh, name)(eta, *args))
    with pytest.raises(SingularityError, match="singular"):
        kin.J(np.array([0.0, 0.0, 0.0, 0.0, np.pi / 2, 0.0]))
    np.testing.assert_array_equal(kin.J(etas[0]), Euler6DOF().J(etas[0]))   # a refused attitude is not kept


def test_bluerov2_explicit_inertia_equals_phi_dot_with_only_the_acceleration_rate():
    """(∂Φ/∂a)θ̂ X = Φ̇(a, 0, v, η, X, 0, 0, 0) θ̂ = M̂ X: CascadedLaw.reference_correction takes M̂ X when the
    regressor's M̂ is explicit (``closed_form_inertia``).
    """
    reg = BlueROV2HeavyRegressor()
    assert reg.closed_form_inertia
    rng = np.random.default_rng(5)
    z = np.zeros(6)
    for _ in range(10):
        theta = rng.uniform(0.5, 30.0, reg.q)
        a, v, eta, X = rng.normal(size=6), rng.normal(size=6), rng.uniform(-1, 1, 6), rng.normal(size=6)
        np.testing.assert_allclose(reg.phi_dot(a, z, v, eta, X, z, z, z) @ theta, reg.inertia(theta, v, eta) @ X,
                                   rtol=1e-14, atol=1e-14)


def test_reference_advance_after_peek_equals_advance_alone():
    """Advance reuses peek's next state only for the same state and set-point: the trajectories of a model
    that peeks every sample (with a set-point change, a reset and a restored state in between) equal those
    of one that never peeks, bit for bit.
    """
    def make():
        return ReferenceModel(2, [0.5, 0.8], [1.0, 1.2], [0.1, 0.3], [-1.0, -np.inf], [1.0, np.inf], 0.1,
                              angular=[True, False])
    a, b = make(), make()
    sps = [np.array([0.3, 2.0])] * 15 + [np.array([-0.5, 1.0])] * 15
    for k, sp in enumerate(sps):
        if k == 10:
            a.reset(np.array([0.1, 0.2]))
            b.reset(np.array([0.1, 0.2]))
        a.peek(sp)
        if k == 20:                       # a step refused after the peek: state restored in place, no advance
            saved = a.z.copy()             # (SampledController restores z in place; b skips the step too)
            a.peek(np.array([0.9, -3.0]))
            a.z[:] = saved
            continue
        a.advance(sp)
        b.advance(sp)
        np.testing.assert_array_equal(a.z, b.z)
    a.peek(np.array([0.2, 0.0]))
    a.advance(np.array([0.25, 0.0]))      # another set-point than the peeked one: computed afresh
    b.advance(np.array([0.25, 0.0]))
    np.testing.assert_array_equal(a.z, b.z)
