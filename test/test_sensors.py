"""Sensor models (marine_sim.sensors): rates, noise σ, bias, delay, seeds, covariances, profiles."""

import numpy as np
import pytest

from marine_sim.sensors import (
    HARSH_FACTOR,
    TYPICAL,
    Channel,
    SensorError,
    SensorSuite,
    make_suite,
)

pytestmark = pytest.mark.offline


def _record(suite, quantity, signal, t_end, reads_dt):
    """Sample a channel at every instant up to t_end from signal(t); read every reads_dt."""
    ch = suite.channels[quantity]
    i = 0
    while ch.instant(i) <= t_end + 1e-12:
        suite.sample(quantity, i, signal(ch.instant(i)))
        i += 1
    times = np.arange(0.0, t_end, reads_dt)
    zero = np.zeros(1)
    vals = []
    for t in times:
        args = {q: zero for q in ("eta", "v", "v_dot", "u")}
        out = dict(zip(("eta", "v", "v_dot", "u"), suite.read(t, **args)))
        vals.append(out[quantity][0])
    return times, np.array(vals)


def test_sample_and_hold_at_own_rate_with_delay():
    # noise-free 8 Hz channel of the ramp x(t) = t, delay 0.03 s, read at 100 Hz
    suite = SensorSuite([Channel("v", rate_hz=8.0, delay_s=0.03)])
    t, y = _record(suite, "v", lambda s: np.array([s]), 3.0, 0.01)
    expect = np.maximum(0.0, np.floor((t - 0.03) * 8.0 + 1e-9) / 8.0)
    np.testing.assert_allclose(y, expect, atol=1e-12)
    # the value changes only at sample instants + delay
    changes = t[1:][np.diff(y) != 0]
    np.testing.assert_allclose((changes - 0.03) * 8.0 % 1.0, 0.0, atol=0.08 + 1e-9)
    assert len(changes) == 23            # 8 Hz over (0.03, 3) s
    ages = suite.ages(1.0)
    assert ages["v"] == pytest.approx(1.0 - 0.875)


def test_noise_sigma_bias_and_whiteness():
    sigma, bias = 0.02, 0.005
    suite = SensorSuite([Channel("u", rate_hz=20.0, sigma=sigma, bias=bias)], seed=7)
    y = np.array([suite.sample("u", i, np.zeros(1))[0] for i in range(20000)])
    assert abs(y.mean() - bias) < 4 * sigma / np.sqrt(y.size)
    assert abs(y.std() / sigma - 1.0) < 0.03
    r1 = np.corrcoef(y[:-1], y[1:])[0, 1]
    assert abs(r1) < 4 / np.sqrt(y.size)


def test_seed_reproducible_and_random_access():
    a = SensorSuite([Channel("v", 50.0, 0.01)], seed=3)
    b = SensorSuite([Channel("v", 50.0, 0.01)], seed=3)
    c = SensorSuite([Channel("v", 50.0, 0.01)], seed=4)
    ya = [a.sample("v", i, np.zeros(1))[0] for i in range(3000)]
    # b takes only every 7th sample: the same values for the same indices
    yb = {i: b.sample("v", i, np.zeros(1))[0] for i in range(0, 3000, 7)}
    assert all(ya[i] == yb[i] for i in yb)
    yc = [c.sample("v", i, np.zeros(1))[0] for i in range(3000)]
    assert not np.allclose(ya, yc)
    a.reset()
    assert a.sample("v", 5, np.zeros(1))[0] == ya[5]


def test_channels_are_independent():
    s = SensorSuite([Channel("v", 50.0, 1.0), Channel("u", 50.0, 1.0)], seed=0)
    nv = np.array([s.sample("v", i, np.zeros(1))[0] for i in range(5000)])
    nu = np.array([s.sample("u", i, np.zeros(1))[0] for i in range(5000)])
    assert abs(np.corrcoef(nv, nu)[0, 1]) < 4 / np.sqrt(5000)


def test_covariance_from_sigma():
    s = SensorSuite([Channel("v", 8.0, [0.01, 0.02, 0.03])])
    np.testing.assert_allclose(s.covariance("v", 3), np.diag([1e-4, 4e-4, 9e-4]))
    with pytest.raises(SensorError):
        s.covariance("v_dot", 3)


def test_unmeasured_quantity_reads_none_and_unsampled_read_is_an_error():
    s = make_suite("nomoto_ship", "typical")
    assert not s.measures("v_dot")
    for q in ("eta", "v", "u"):
        s.sample(q, 0, np.zeros(1))
    _, v, v_dot, _ = s.read(0.0, np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
    assert v_dot is None
    assert abs(v[0] - TYPICAL["nomoto_ship"]["v"][2]) < 5 * TYPICAL["nomoto_ship"]["v"][1]   # bias + noise
    with pytest.raises(SensorError, match="not taken"):
        s.read(0.5, np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))


def test_typical_profiles_are_the_documented_sensors_and_harsh_is_three_times():
    rov, ship = make_suite("rov_surge", "typical"), make_suite("nomoto_ship", "typical")
    v, a, u = rov.channels["v"], rov.channels["v_dot"], rov.channels["u"]
    assert (v.rate_hz, v.sigma) == (8.0, 0.01) and (a.rate_hz, a.sigma) == (100.0, 0.05)
    assert (u.rate_hz, u.sigma) == (20.0, 0.02)
    h, r, d = ship.channels["eta"], ship.channels["v"], ship.channels["u"]
    assert (h.rate_hz, h.sigma) == (10.0, 0.005) and (r.rate_hz, r.sigma, r.bias) == (50.0, 0.002, 0.0005)
    assert (d.rate_hz, d.sigma) == (20.0, 0.002) and "v_dot" not in ship.channels
    harsh = make_suite("nomoto_ship", "harsh")
    for q, ch in ship.channels.items():
        assert harsh.channels[q].sigma == pytest.approx(HARSH_FACTOR * ch.sigma)
        assert harsh.channels[q].bias == pytest.approx(HARSH_FACTOR * ch.bias)
        assert harsh.channels[q].rate_hz == ch.rate_hz
    assert make_suite("rov_surge", "ideal").ideal
    for q, ch in list(rov.channels.items()) + list(ship.channels.items()):
        assert ch.source, q


@pytest.mark.parametrize("bad", [{"quantity": "speed"}, {"quantity": "v", "rate_hz": 0.0},
                                 {"quantity": "v", "sigma": -1.0}, {"quantity": "v", "delay_s": -0.1},
                                 {"quantity": "v", "bias": float("nan")}])
def test_bad_channel_is_a_clear_error(bad):
    with pytest.raises(SensorError):
        Channel(**bad)


def test_unknown_profile_or_vehicle():
    with pytest.raises(SensorError, match="unknown sensor profile"):
        make_suite("rov_surge", "awful")
    with pytest.raises(SensorError, match="no 'typical' sensor profile"):
        make_suite("rov_6dof", "typical")


def test_reader_average_over_the_last_period_cuts_sigma_and_reports_the_mean_age():
    s = SensorSuite([Channel("v", rate_hz=50.0, sigma=1.0)], seed=2, average_s=0.1)
    ch = s.channels["v"]
    z = np.zeros(1)
    err, i = [], 0
    for t in np.arange(1.0, 400.0, 0.1):
        while ch.instant(i) <= t + 1e-9:
            s.sample("v", i, np.array([ch.instant(i)]))    # x(t) = t plus noise
            i += 1
        err.append(s.read(t, z, z, z, z)[1][0] - (t - s.ages(t)["v"]))
    err = np.array(err)
    assert s.ages(1.0)["v"] == pytest.approx(0.04)          # mean of 0, 0.02, …, 0.08
    assert abs(err.std() - 1.0 / np.sqrt(5.0)) < 0.03        # five samples per read
    assert s.needed_instants(0.0, 0.1, [0.1]) == [(round(k * 0.02, 9), {"v": k}) for k in range(1, 6)]


def _parts_suite(**kw):
    """η measured in parts: (x, y) at 1 Hz with a bias, z at 20 Hz, the attitude at 10 Hz (noise-free)."""
    return SensorSuite([Channel("eta", 1.0, 0.0, [0.5, -0.5], components=(0, 1)),
                        Channel("eta", 20.0, components=(2,)),
                        Channel("eta", 10.0, components=(3, 4, 5))], **kw)


def test_a_quantity_measured_in_parts_composes_each_component_from_its_own_sensor():
    s = _parts_suite()
    assert set(s.channels) == {"eta[0,1]", "eta[2]", "eta[3,4,5]"} and s.measures("eta") and not s.measures("v")
    truth = lambda t: np.array([t, 2 * t, 3 * t, 4 * t, 5 * t, 6 * t])   # noqa: E731
    for key, ch in s.channels.items():
        for i in range(int(2.0 * ch.rate_hz) + 1):
            s.sample(key, i, truth(ch.instant(i)))                      # the whole η; the channel takes its part
    t = 1.37
    eta, v, v_dot, u = s.read(t, truth(t), None, None, None)
    # newest instants: 1.0 s (1 Hz), 1.35 s (20 Hz), 1.3 s (10 Hz)
    np.testing.assert_allclose(eta, [1.0 + 0.5, 2.0 - 0.5, 3 * 1.35, 4 * 1.3, 5 * 1.3, 6 * 1.3], atol=1e-12)
    assert v is None and v_dot is None and u is None
    np.testing.assert_allclose(s.ages(t)["eta"], [0.37, 0.37, 0.02, 0.07, 0.07, 0.07], atol=1e-12)
    s2 = SensorSuite([Channel("eta", 1.0, [0.1, 0.2], components=(0, 1)), Channel("eta", 20.0, 0.3, components=(2,))])
    np.testing.assert_allclose(np.diag(s2.covariance("eta", 3)), [0.01, 0.04, 0.09])
    with pytest.raises(SensorError, match=r"components \[3\] of 4"):
        s2.covariance("eta", 4)


def test_parts_must_not_overlap_and_must_cover_the_quantity():
    with pytest.raises(SensorError, match="overlap"):
        SensorSuite([Channel("v", 5.0, components=(0, 1, 2)), Channel("v", 100.0, components=(2, 3))])
    with pytest.raises(SensorError, match="overlap"):
        SensorSuite([Channel("v", 5.0), Channel("v", 100.0, components=(3,))])
    with pytest.raises(SensorError, match="two channels"):
        SensorSuite([Channel("v", 5.0, components=(0,)), Channel("v", 5.0, components=(0,))])
    for bad in [(), (1, 1), (-1,), (0.5,), (True,)]:
        with pytest.raises(SensorError, match="components"):
            Channel("v", 5.0, components=bad)
    with pytest.raises(SensorError, match="needs a rate_hz"):
        Channel("v", None, components=(0,))
    s = SensorSuite([Channel("v", 5.0, components=(0, 1, 2))])
    s.sample("v[0,1,2]", 0, np.zeros(6))
    with pytest.raises(SensorError, match=r"components \[3, 4, 5\] of 6 are measured by no channel"):
        s.read(0.0, None, np.zeros(6), None, None)


def test_bluerov2_typical_profile_and_harsh():
    s, harsh = make_suite("bluerov2_heavy", "typical"), make_suite("bluerov2_heavy", "harsh")
    rates = {k: (ch.rate_hz, ch.components) for k, ch in s.channels.items()}
    assert rates == {"eta[0,1]": (1.0, (0, 1)), "eta[2]": (20.0, (2,)), "eta[3,4,5]": (10.0, (3, 4, 5)),
                     "v[0,1,2]": (5.0, (0, 1, 2)), "v[3,4,5]": (100.0, (3, 4, 5)),
                     "v_dot[0,1,2]": (100.0, (0, 1, 2)), "u": (20.0, None)}
    assert s.measures("v_dot")                           # its linear half: the accelerometer
    assert s.channels["v[3,4,5]"].bias == 0.0005 and s.channels["eta[0,1]"].sigma == 0.2
    for k, ch in s.channels.items():
        assert ch.source
        np.testing.assert_allclose(harsh.channels[k].sigma, np.multiply(ch.sigma, HARSH_FACTOR))
        np.testing.assert_allclose(harsh.channels[k].bias, np.multiply(ch.bias, HARSH_FACTOR))


def test_whole_quantity_suites_keep_their_noise_streams():
    """The parts extension leaves the 1-DOF profiles' keys and noise draws as they were."""
    for vehicle in ("rov_surge", "nomoto_ship"):
        s = make_suite(vehicle, "typical", seed=3)
        assert set(s.channels) == set(TYPICAL[vehicle]) and not s.parts
        for q in s.channels:
            rng = np.random.default_rng([3, ("eta", "v", "v_dot", "u").index(q), 0])
            ch = s.channels[q]
            want = 1.0 + ch.bias + ch.sigma * rng.standard_normal((1024, 1))[0, 0]
            assert s.sample(q, 0, np.ones(1))[0] == want


def test_parts_through_the_runner_are_the_ideal_loop_when_sampled_every_step_without_noise():
    """BlueROV2, 2 s at 100 Hz (about 1 s of CPU): η and v each in parts, every part sampled at the
    controller's instants, v̇ and u exact on read: the runner's split hold intervals, the composed reads
    and the per-component ages (all 0) give the ideal closed loop (to rounding of the split steps).
    """
    from marine_adaptive_control.core.runner import simulate
    from marine_adaptive_control.runs import assembly as ex
    from marine_adaptive_control.runs.settings import config_dir, load_yaml

    s = load_yaml(config_dir() / "offline" / "bluerov2_heavy.yaml").replace(duration_s=2.0)
    suite = SensorSuite([Channel("eta", 100.0, components=(0, 1)), Channel("eta", 100.0, components=(2,)),
                         Channel("eta", 100.0, components=(3, 4, 5)), Channel("v", 100.0, components=(0, 1, 2)),
                         Channel("v", 100.0, components=(3, 4, 5)), Channel("v_dot"), Channel("u")])
    plant = ex.make_plant(s)
    x0 = plant.initial_state(eta0=s.initial_pose)
    got = simulate(plant, ex.make_controller(s), ex.make_schedule(s), 2.0, x0=x0, sensors=suite)
    want = ex.run(s)
    for key in ("eta", "u_c", "T_hat", "theta_hat"):
        np.testing.assert_allclose(np.asarray(got[key]), np.asarray(want[key]), rtol=1e-9, atol=1e-12, err_msg=key)


def test_partial_acceleration_reads_nan_where_unmeasured_and_the_controller_fills_it_from_its_model():
    """v̇ may be measured in part (PARTIAL_QUANTITIES): the angular half reads NaN, and the controller
    takes those components from its model estimate (core.estimation.fill_unmeasured), the measured ones as read.
    """
    from marine_adaptive_control.core.estimation import fill_unmeasured

    s = SensorSuite([Channel("v_dot", 100.0, 0.0, [0.1, 0.2, 0.3], components=(0, 1, 2))])
    s.sample("v_dot[0,1,2]", 0, np.arange(6.0))
    _, _, a, _ = s.read(0.0, None, None, np.zeros(6), None)
    np.testing.assert_array_equal(a[:3], [0.1, 1.2, 2.3])
    assert np.isnan(a[3:]).all()
    np.testing.assert_array_equal(fill_unmeasured(a, np.full(6, 7.0)), [0.1, 1.2, 2.3, 7.0, 7.0, 7.0])


def _arc_suite_reading(T, u0, u_c, rate_hz, t_read=1.0, h=0.1):
    """A suite with one channel ``u`` at rate_hz averaged over h, sampled along the arc of (3) from u0 at
    t_read − h under the held u_c; returns (suite, the window mean read at t_read, the true u(t_read)).
    """
    s = SensorSuite([Channel("u", rate_hz)], average_s=h)
    arc = lambda t: u_c + (u0 - u_c) * np.exp(-(t - (t_read - h)) / T)   # noqa: E731
    for sd, due in s.needed_instants(t_read - h - 1e-6, t_read, [t_read]):
        for key, i in due.items():
            s.sample(key, i, np.array([arc(sd)]))
    return s, s.read(t_read, None, None, None, None)[3], arc(t_read)


def test_averaged_actuator_feedback_is_aligned_exactly_along_the_arc():
    """Fix 1 of docs/notes/campaign-targets.md, "`typical` and `harsh`": the 20 Hz feedback's window mean, aligned with
    its window ages along (3)'s arc, is u at the read instant to rounding for T̂ = T; the first-order step by the mean
    age is not (and overshoots u_c where the age exceeds T̂).
    """
    from types import SimpleNamespace

    from marine_adaptive_control.core.estimation import align_to_now
    T = 0.1
    suite, u_mean, u_now = _arc_suite_reading(T, 0.2, 1.0, 20.0)
    np.testing.assert_allclose(suite.window_ages(1.0)["u"], [0.05, 0.0], atol=1e-12)
    ctrl = SimpleNamespace(h=0.1, T_hat=np.array([T]))
    z = np.zeros(1)
    exact = align_to_now(ctrl, z, z, None, u_mean, suite.ages(1.0), np.array([1.0]), suite.window_ages(1.0))[3]
    first = align_to_now(ctrl, z, z, None, u_mean, suite.ages(1.0), np.array([1.0]))[3]
    assert abs(exact[0] - u_now) < 1e-12
    assert abs(first[0] - u_now) > 1e-3


def test_averaged_accelerometer_is_aligned_to_the_read_instant_along_the_model():
    """Fix 1 of docs/notes/campaign-targets.md, "`typical` and `harsh`": a 100 Hz accelerometer averaged over the last
    0.1 s is v̇ about 0.045 s ago; aligned along the model (1) with the actuator's arc it is v̇ now (exact where v̇ is
    linear in u: here the ROV at θ̂ = (m, 0)), which the plain read is not.
    """
    from types import SimpleNamespace

    from marine_adaptive_control.core.estimation import ModelAcceleration, align_to_now
    from marine_adaptive_control.vehicles import make_vehicle
    T, m, u0, u_c = 0.15, 4.0, 0.3, 1.2
    s = SensorSuite([Channel("v_dot", 100.0)], average_s=0.1)
    arc = lambda t: u_c + (u0 - u_c) * np.exp(-(t - 0.9) / T)       # noqa: E731
    for sd, due in s.needed_instants(0.9 - 1e-6, 1.0, [1.0]):
        s.sample("v_dot", due["v_dot"], np.array([arc(sd) / m]))     # v̇ = u/m: the ROV with d = 0
    a_mean = s.read(1.0, None, None, None, None)[2]
    ctrl = SimpleNamespace(h=0.1, T_hat=np.array([T]), theta_hat=np.array([m, 0.0]),
                           acceleration=ModelAcceleration(make_vehicle("rov_surge")))
    z, u_now = np.zeros(1), np.array([arc(1.0)])
    got = align_to_now(ctrl, z, np.array([0.5]), a_mean, u_now, s.ages(1.0), np.array([u_c]), s.window_ages(1.0))[2]
    assert abs(got[0] - u_now[0] / m) < 1e-12
    assert abs(a_mean[0] - u_now[0] / m) > 1e-2


@pytest.mark.parametrize("vehicle", ["rov_surge", "nomoto_ship"])
def test_stream_window_ages_equal_the_suite_window_ages(vehicle):
    """The controller node aligns its windows with `SampleWindows.window_ages` (fix 1 of docs/notes/campaign-targets.md,
    "`typical` and `harsh`"); they must be the suite's `window_ages` bit for bit, so the lockstep DDS run equals the
    offline one.
    """
    from marine_adaptive_control.runs.sensor_streams import SampleWindows, sample_stamp_ns
    suite = make_suite(vehicle, "typical", seed=3)
    suite.average_s = 0.1
    windows = SampleWindows(100_000_000)
    taken = {q: 0 for q in suite.channels}
    for k in range(25):
        t = k * 0.1
        for q, ch in suite.channels.items():
            while taken[q] <= ch.index_at(t):
                windows.add(q, sample_stamp_ns(ch, taken[q]), np.zeros(1))
                taken[q] += 1
        for q, want in suite.window_ages(t).items():
            got = windows.window_ages(q, k * 100_000_000, t)
            assert np.array_equal(got, want), (q, k, got, want)
            assert np.mean(want) == pytest.approx(suite.ages(t)[q], abs=1e-15)


def test_typical_profiles_are_the_vehicles_own_data():
    """Each vehicle's typical figures sit in its data module; the profile table is built from them."""
    import marine_vehicle_data
    from marine_vehicle_data import nomoto_ship
    assert TYPICAL == {k: d.typical_sensors for k, d in marine_vehicle_data.ALL.items() if d.typical_sensors}
    assert set(TYPICAL) == {"rov_surge", "nomoto_ship", "bluerov2_heavy"}
    assert dict(TYPICAL["nomoto_ship"]) == nomoto_ship.TYPICAL_SENSORS
    assert marine_vehicle_data.ALL["vessel_3dof"].typical_sensors is None
    with pytest.raises(SensorError, match=r"no 'typical' sensor profile for vehicle 'vessel_3dof'; profiles exist "
                                          r"for \['bluerov2_heavy', 'nomoto_ship', 'rov_surge'\]"):
        make_suite("vessel_3dof", "typical")
