"""BlueROV2 Heavy with real sensors: T̂'s update on raw feedback samples, and the null-space dither.

docs/notes/bluerov2-heavy.md, "Typical sensors". The mechanism: the held 20 Hz thruster feedback is advanced
to the read instant and observed along the actuator model with T̂, so the ũ the update (36) sees
carries c(T/T̂ − 1)u̇ against the true (T̂ − T)u̇_d/K_u, and T̂ = T is unstable (noise-free, from
T̂(0) = T/2 every T̂ falls). The fix forms the update from the raw sample at its own instant.
"""

import dataclasses

import numpy as np
import pytest

from marine_adaptive_control.core.feedback_samples import SampleInstantAdaptation
from marine_adaptive_control.core.laws import LawOutput
from marine_adaptive_control.core.null_space_dither import group_patterns
from marine_adaptive_control.runs.assembly import make_controller, make_plant, make_schedule, run
from marine_adaptive_control.runs.settings import config_dir, load_yaml
from marine_adaptive_control.vehicles import bluerov2_heavy
from marine_sim.sensors import SensorSuite, profile_channels

pytestmark = pytest.mark.offline

T_TRUE = 0.05


def _settings(duration, T0=None):
    s = load_yaml(config_dir() / "offline" / "bluerov2_heavy.yaml").replace(duration_s=duration)
    if T0 is not None:
        s = s.replace(initial_estimates=dict(s.initial_estimates, **{f"T_thruster{i}": T0 for i in range(1, 9)}))
    return s


def _noise_free_typical_rates(s):
    """The typical profile's rates (USBL 1 Hz, DVL 5 Hz, feedback 20 Hz, ...) without noise or bias."""
    suite = SensorSuite([c.scaled(0.0) for c in profile_channels("bluerov2_heavy", "typical")], seed=0)
    suite.average_s = s.sample_time
    return suite


def test_the_null_space_patterns_exert_no_wrench():
    B = bluerov2_heavy.spec().input_matrix(np.zeros(6))
    N = group_patterns(B, bluerov2_heavy.THRUSTER_GROUPS)
    assert N.shape == (8, 2)
    np.testing.assert_allclose(B @ N, 0.0, atol=1e-12)
    np.testing.assert_allclose(N[:4, 0], 1.0)                   # the four horizontal thrusters all forward
    np.testing.assert_allclose(N[4:, 1], [1.0, -1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="no thrust pattern"):
        group_patterns(B, [(0, 1, 4)])


def test_the_dither_leaves_the_vehicle_where_it_was():
    """Known law, ideal sensors, equal lags: the dithered u_c moves the thrusters, not the vehicle."""
    s = _settings(3.0)
    plain = run(s, "known")
    dither = dataclasses.replace(bluerov2_heavy.REAL_SENSOR_ADAPTATION, alpha=None)
    from marine_adaptive_control.core.runner import simulate

    plant = make_plant(s)
    ctrl = make_controller(s, "known", dither=dither.dither())
    log = simulate(plant, ctrl, make_schedule(s), s.duration_s, x0=plant.initial_state(eta0=s.initial_pose))
    du = np.asarray(log["u"]) - np.asarray(plain["u"])
    assert np.abs(du[100:]).max() > 3.0                         # 4 N at 3 Hz through the 50 ms lag
    np.testing.assert_allclose(np.asarray(log["eta"]), np.asarray(plain["eta"]), rtol=0, atol=1e-9)


class _HeldFeedback:
    """A suite stand-in: feedback sampled every ``every`` controller samples, value = its sample index."""

    def __init__(self, h, every, p):
        self.h, self.every, self.p = h, every, p

    def ages(self, t):
        k = int(round(t / self.h))
        return {"u": (k % self.every) * self.h}

    def read(self, t, *truth):
        k = int(round(t / self.h))
        return None, None, None, np.full(self.p, float(k - k % self.every))


def test_the_update_uses_the_sample_at_its_own_instant():
    h, p = 0.01, 2
    upd = SampleInstantAdaptation(_HeldFeedback(h, 5, p), h, 6, p, tau=0.0)
    alpha = np.array([2.0, 3.0])
    for k in range(12):
        target = np.full(p, 0.5 * k)                            # u_d − ℓu̇_d the law formed at sample k
        r = np.full(p, 10.0 + k)
        z = np.zeros(p)
        out = LawOutput(u_c=z, drive=z, u_d=z, u_d_dot=z, u_tilde=-target, error=np.zeros(6),
                        eta_tilde=np.zeros(6), theta_dot=np.zeros(3), T_dot=z)
        T_dot, reg = upd.rates(np.zeros(p), out, r, alpha)
        ks = k - k % 5                                          # the held sample's instant
        np.testing.assert_allclose(upd.u_tilde, ks - 0.5 * ks)  # raw sample − target at ks
        np.testing.assert_allclose(reg, 10.0 + ks)
        np.testing.assert_allclose(T_dot, -alpha * (0.5 * ks) * (10.0 + ks))


@pytest.mark.slow
def test_time_constant_estimates_rise_toward_the_truth_from_below_on_raw_samples():
    """Noise-free, the typical rates, T̂(0) = T/2, the config's α, no dither, the other examples' observer gain
    (0.5), 10 s (two 10 s 6-DOF runs with
    the multi-rate sensors, ≈ 8 s CPU in all: the mechanism lives in the closed loop of the held feedback).

    Aligned and observed with T̂ (before the fix) T̂ does not rise: T̂1–4 fell to 0.481 T at 10 s and T̂7–8
    to 0.347 T with the earlier alignment; with the exact window alignment of docs/notes/campaign-targets.md, "`typical`
    and `harsh`" (and the relative T̂ gradient it comes with) they stay at 0.496–0.503 T. On the raw samples at their
    instants every T̂ rises (0.584–0.631 T). The law's own path is run with the relative gradient (power 1) it had then;
    with the other examples' power 0.5 of docs/notes/campaign-targets.md, "The estimator's variance" its T̂5–8 creep to
    0.52 T in these 10 s.
    """
    s = _settings(10.0, T0=0.5 * T_TRUE)
    plain = dataclasses.replace(bluerov2_heavy.REAL_SENSOR_ADAPTATION, alpha=None, dither_amplitude_n=(0.0, 0.0))

    def other_observer(c):    # the other examples' actuator observer gain (the real-sensor preset's)
        return dataclasses.replace(c, actuator_observer_gain=0.3)

    def law_path(c):          # (36) on the aligned, observed û, with the relative gradient (power 1) it had then
        return dataclasses.replace(other_observer(c), sample_instant_feedback=None, time_constant_rate_power=1.0)
    fixed = run(s, "theorem", sensors=_noise_free_typical_rates(s), adaptation=plain, estimator=other_observer)
    before = run(s, "theorem", sensors=_noise_free_typical_rates(s), adaptation=plain, estimator=law_path)
    x_fixed = np.asarray(fixed["T_hat"])[-1] / T_TRUE
    x_before = np.asarray(before["T_hat"])[-1] / T_TRUE
    assert np.all(x_fixed > 0.55), x_fixed
    assert np.all(x_before < 0.51), x_before                   # the law's own T̂ path does not learn here
