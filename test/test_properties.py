"""Property-based tests of the core's entry points (Hypothesis, fixed seed, 10,000 cases each).

Whatever the input, an entry point either returns finite values within their limits or raises the
core's own exception for bad input; nothing else escapes, and a refused sample changes no state.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from marine_adaptive_control.core.errors import CoreError
from marine_adaptive_control.runs.examples import make_controller
from marine_adaptive_control.runs.settings import SettingsError, config_dir, from_mapping, load_yaml

pytestmark = [pytest.mark.offline, pytest.mark.slow]

CASES = 10_000
PROFILE = dict(max_examples=CASES, deadline=None, derandomize=True, database=None,
               suppress_health_check=list(HealthCheck))

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
sane_float = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False)
mixed_float = st.one_of(sane_float, any_float, st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e300]))


def vec(n):
    return st.lists(mixed_float, min_size=n, max_size=n)


def maybe_bad_vec(n):
    return st.one_of(vec(n), st.lists(mixed_float, min_size=0, max_size=n + 2))


CONTROLLERS = {ex: load_yaml(config_dir() / f"{ex}.yaml") for ex in ("rov_speed", "ship_heading", "vessel_position")}


@pytest.mark.slow(seconds=145)
@pytest.mark.parametrize("example", sorted(CONTROLLERS))
def test_sampled_controller_step_never_escapes(example):
    s = CONTROLLERS[example]
    ctrl = make_controller(s)
    n, p = ctrl.law.vehicle.n, ctrl.law.vehicle.p
    lo, hi = ctrl.limits.lower, ctrl.limits.upper

    @seed(20261213)
    @settings(**PROFILE)
    @given(eta=maybe_bad_vec(n), v=maybe_bad_vec(n), v_dot=maybe_bad_vec(n), u=maybe_bad_vec(p),
           sp=maybe_bad_vec(n))
    def check(eta, v, v_dot, u, sp):
        before = (ctrl.theta_hat.copy(), ctrl.T_hat.copy(), ctrl.reference.z.copy())
        try:
            out = ctrl.step(eta, v, v_dot, u, sp)
        except CoreError:
            assert np.array_equal(before[0], ctrl.theta_hat) and np.array_equal(before[1], ctrl.T_hat)
            assert np.array_equal(before[2], ctrl.reference.z)
            return
        assert np.all(np.isfinite(out.u_c)) and np.all(out.u_c >= lo) and np.all(out.u_c <= hi)
        assert np.all(np.isfinite(ctrl.theta_hat)) and np.all(np.isfinite(ctrl.T_hat))
        assert ctrl.bounds.contains(ctrl.theta_hat, ctrl.T_hat)
        assert np.all(np.isfinite(ctrl.reference.z))

    check()


@pytest.mark.slow(seconds=96)
def test_reference_model_never_escapes():
    ctrl = make_controller(CONTROLLERS["rov_speed"])
    ref = ctrl.reference

    @seed(7)
    @settings(**PROFILE)
    @given(sp=maybe_bad_vec(1))
    def check(sp):
        try:
            ref.advance(sp)
        except CoreError:
            pass
        x, xd, xdd, jerk = ref.outputs()
        assert all(np.all(np.isfinite(a)) for a in (x, xd, xdd, jerk))
        assert ref.lower[0] <= ref.setpoint_filtered[0] <= ref.upper[0]
        assert abs(xd[0]) <= ref.rate_limit[0] * (1 + 1e-9)

    check()


settings_values = st.recursive(
    st.one_of(st.none(), st.booleans(), mixed_float, st.integers(-10, 10 ** 6), st.text(max_size=12)),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=10), inner, max_size=4)),
    max_leaves=8)
KEYS = ["vehicle", "mode", "law", "sample_rate_hz", "gains", "reference", "true_values", "initial_estimates",
        "limits", "adaptation", "duration_s", "seed", "substeps", "hold_compensation"]


@pytest.mark.slow(seconds=300)
def test_settings_from_mapping_never_escapes():
    @seed(11)
    @settings(**PROFILE)
    @given(data=st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=8), settings_values, max_size=5))
    def check(data):
        try:
            s = from_mapping(data)
        except SettingsError:
            return
        assert math.isfinite(s.sample_rate_hz) and s.sample_rate_hz > 0

    check()
