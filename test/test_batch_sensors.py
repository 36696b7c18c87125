"""The batch core under real sensors equals the single-run path, run by run, bit for bit.

``run_batch(settings, sensors=profile)`` (vectorised sensor suites, observers, product filter, desired-regressor
adaptation, model-based acceleration for the ship) against ``sensor_runs.run_one`` (``assembly.run`` with the
profile, one run alone): every per-run value must be *equal* — final estimates, settling times (the whole
estimate trajectory), the RMS of the true and of the measured tracking error (the whole error trajectories),
the time on a projection bound, the saturated fraction and the sample count. Short runs (15–20 s) keep the
file cheap; the ROV samples at 100 Hz (v̇), 20 Hz (u) and 8 Hz (v, η) and the ship at 50, 20 and 10 Hz, so every
hold interval is split at several sensor instants, with averaging windows of 1 to 10 samples.
"""

from dataclasses import replace

import numpy as np
import pytest
from test_batch import random_runs

from marine_adaptive_control.core.batch import simulate_batch
from marine_adaptive_control.runs.batch_runs import BATCH_TOLERANCES, build_batch, run_batch
from marine_adaptive_control.runs.sensor_runs import run_one
from marine_sim.batch_sensors import BatchSensorSuite
from marine_sim.sensors import Channel, SensorError, SensorSuite, make_suite

pytestmark = [pytest.mark.offline, pytest.mark.slow]

TOLS = tuple(tol for _, tol in BATCH_TOLERANCES)
KEYS = ("final", "settled", "rms_tracking_error", "rms_tracking_error_measured", "stable", "samples",
        "bound_time_s", "saturated_fraction")


def assert_runs_equal(settings, profile, res, estimator=None):
    for i, s in enumerate(settings):
        one = run_one(s, profile, TOLS, estimator)
        for key in KEYS:
            assert np.array_equal(np.asarray(res[key][i]), np.asarray(one[key]), equal_nan=True), (i, key)


@pytest.mark.parametrize("example,profile,seed", [("rov_speed", "typical", 1), ("rov_speed", "harsh", 2),
                                                  ("ship_heading", "typical", 3), ("ship_heading", "harsh", 4)])
def test_every_run_of_a_sensor_batch_equals_the_run_alone(example, profile, seed):
    settings = random_runs(example, 3, 20.0, seed=seed)
    res = run_batch(settings, sensors=profile)
    assert_runs_equal(settings, profile, res)
    assert res["stable"].all()
    # the sensors act: the controller's measured error is not the true one, and each run has its own noise
    assert np.all(res["rms_tracking_error_measured"] != res["rms_tracking_error"])
    assert len({tuple(f) for f in res["final"]}) == len(settings)


def test_a_profile_batch_of_one_and_gains_of_its_own():
    """A batch of one; runs with their own gains and dead zones (θ̂ frozen on saturation, T̂ not)."""
    s = random_runs("rov_speed", 1, 15.0, seed=5)
    assert_runs_equal(s, "typical", run_batch(s, sensors="typical"))
    settings = random_runs("ship_heading", 2, 15.0, seed=6, vary_gains=True)
    assert_runs_equal(settings, "typical", run_batch(settings, sensors="typical"))


def test_saturating_sensor_runs():
    """Tight actuator limits under typical sensors: clipped commands and the observed rate test in the same
    samples as alone, with T̂ adapting while saturated (the profile's freeze_T_on_saturation False). With T̂ by
    (22)/(36) (the identifier off), so that the saturation error model is on and its batch form is covered.
    """
    def gradient(c):
        return replace(c, identifier=None, saturation_error_model=True)
    settings = [s.replace(limits=type(s.limits)(u_min=(-1.0,), u_max=(1.0,), rate_max=(0.5,)))
                for s in random_runs("rov_speed", 2, 15.0, seed=11)]
    res = run_batch(settings, sensors="typical", estimator=gradient)
    assert_runs_equal(settings, "typical", res, gradient)
    assert np.all(res["saturated_fraction"] > 0.0)
    ctrl = build_batch(settings, sensors="typical", estimator=gradient)[1]
    assert not ctrl.freeze_T and ctrl.adaptation_regressor == "desired"
    assert ctrl.actuator_observer is not None and ctrl.actuator_observer.gain < 1.0
    # the saturation error model (docs/notes/campaign-targets.md, "A second held-out stream") is on and acts in these
    # runs, so the equality above covers its batch form
    assert ctrl.saturation_error_model
    plant, ctrl, schedule, truth, suites = build_batch(settings, None, "typical", gradient)
    simulate_batch(plant, ctrl, schedule, 15.0, truth, sensors=suites)
    assert np.all(np.abs(ctrl.saturation_error[1]) > 0.0)


def test_batch_suite_measures_what_each_suite_measures():
    """Sample by sample, with windows of 1 to 20 samples, a delay, a bias and vector seeds."""
    chans = [Channel("v", 100.0, 0.3, 0.05, 0.013), Channel("u", 7.0, 0.1, 0.0, 0.0), Channel("eta", 10.0)]
    seeds = [3, 8, 21]
    rng = np.random.default_rng(0)
    for average_s in (0.0, 0.1, 0.2):
        singles = [SensorSuite(chans, seed=s, average_s=average_s) for s in seeds]
        batch = BatchSensorSuite(SensorSuite(chans, seed=99, average_s=average_s), seeds)
        t_prev = -1.0
        for k in range(40):
            t = 0.1 * k
            for _, due in batch.needed_instants(t_prev, t, [t + 0.1 * j for j in range(4)]):   # reads ahead
                truth = {q: rng.normal(size=len(seeds)) for q in due}
                for q, i in due.items():
                    got = batch.sample(q, i, truth[q])
                    want = [one.sample(q, i, truth[q][r:r + 1])[0] for r, one in enumerate(singles)]
                    assert np.array_equal(got, want)
            x = rng.normal(size=len(seeds))
            got = batch.read(t, x, x, x, x)
            for r, one in enumerate(singles):
                want = one.read(t, x[r:r + 1], x[r:r + 1], x[r:r + 1], x[r:r + 1])
                assert got[2] is None and want[2] is None
                for g, w in zip(got, want):
                    if w is not None:
                        assert g[r] == w[0], (average_s, k, r)
            t_prev = t


def test_batch_suite_refuses_what_it_does_not_mirror():
    with pytest.raises(SensorError, match="sampled on read"):
        BatchSensorSuite(SensorSuite([Channel("v", None, 0.1)]), [1])
    with pytest.raises(SensorError, match="one σ"):
        BatchSensorSuite(SensorSuite([Channel("v", 10.0, [0.1, 0.2])]), [1])
    with pytest.raises(SensorError, match="at least one run"):
        BatchSensorSuite(make_suite("rov_surge", "typical"), [])


@pytest.mark.parametrize("example", ["rov_speed", "ship_heading"])
def test_the_remark_baseline_under_sensors(example):
    """The negligible-actuator law (Remark 2 / 3, the baseline ``summarize`` runs under the same sensors)."""
    from marine_adaptive_control.runs.analysis import summarize_log
    from marine_adaptive_control.runs.assembly import run

    settings = random_runs(example, 2, 10.0, seed=8)
    res = run_batch(settings, "negligible_actuator", sensors="typical")
    for i, s in enumerate(settings):
        log = run(s, "negligible_actuator", sensors="typical")
        sm = summarize_log(s, log)
        assert np.array_equal(res["final"][i], np.concatenate([log["theta_hat"][-1], log["T_hat"][-1]])), i
        assert res["rms_tracking_error"][i] == sm["rms_tracking_error_true"], i
        assert res["rms_tracking_error_measured"][i] == sm["rms_tracking_error"], i


@pytest.mark.parametrize("example,seed", [("rov_speed", 21), ("ship_heading", 22)])
def test_decaying_gain_in_a_sensor_batch_equals_the_run_alone(example, seed):
    """The real-sensor profiles' decreasing adaptation gain (core/protection.GainDecay), made to act within
    20 s (γ falls from t_a = 2 s to its floor 0.3 at 9 s; the ship's excitation gate holds t_a back):
    equal run by run, and it acts (the estimates differ from the constant gains').
    """
    from marine_adaptive_control.core.protection import GainDecay
    settings = random_runs(example, 3, 20.0, seed=seed)
    constant = run_batch(settings, sensors="typical", estimator=lambda c: replace(c, gain_decay=None))
    def fast_decay(c):
        return replace(c, gain_decay=GainDecay(2.0, 3.0, 0.3))
    res = run_batch(settings, sensors="typical", estimator=fast_decay)
    assert_runs_equal(settings, "typical", res, fast_decay)
    assert np.all(np.abs(res["final"] - constant["final"]).max(axis=1) > 1e-6)


@pytest.mark.parametrize("example,profile,seed", [("rov_speed", "typical", 5), ("ship_heading", "harsh", 6)])
def test_a_faulted_sensor_batch_equals_the_run_alone(example, profile, seed):
    """Plant faults and a sensor dropout (marine_sim.faults) in a sensor batch: the same bits as each run alone,
    and they act.
    """
    from marine_adaptive_control.runs.settings import FaultSettings
    spec = "mass_step:t=5,factor=0.7; thrust_loss:t=8,loss=0.5; sensor_dropout:t=10,duration=4,sensor=v"
    settings = [s.replace(faults=FaultSettings(spec)) for s in random_runs(example, 3, 20.0, seed=seed)]
    res = run_batch(settings, sensors=profile)
    assert_runs_equal(settings, profile, res)
    clean = run_batch([s.replace(faults=FaultSettings()) for s in settings], sensors=profile)
    assert np.all(np.abs(res["final"] - clean["final"]).max(axis=1) > 1e-4)


@pytest.mark.parametrize("example,seed", [("rov_speed", 5), ("ship_heading", 6)])
def test_the_change_detector_in_a_sensor_batch_equals_the_run_alone(example, seed):
    """The change detector (core/change_detector.py) made to fire within 20 s (a fast gain decay, short means) on a
    mass step: equal run by run, detections included, and it fires.
    """
    from marine_adaptive_control.core.batch import simulate_batch
    from marine_adaptive_control.core.change_detector import ChangeDetector
    from marine_adaptive_control.core.protection import GainDecay
    from marine_adaptive_control.runs.assembly import run
    from marine_adaptive_control.runs.batch_runs import build_batch
    from marine_adaptive_control.runs.settings import FaultSettings

    def detecting(c):
        return replace(c, gain_decay=GainDecay(2.0, 3.0, 0.3), change_detector=ChangeDetector(1.0, 5.0, 0.01, 2.0))
    step = FaultSettings("mass_step:t=12,factor=0.6")
    settings = [s.replace(faults=step) for s in random_runs(example, 3, 20.0, seed)]
    assert_runs_equal(settings, "typical", run_batch(settings, sensors="typical", estimator=detecting), detecting)
    plant, ctrl, schedule, truth, suites = build_batch(settings, sensors="typical", estimator=detecting)
    simulate_batch(plant, ctrl, schedule, 20.0, truth, sensors=suites)
    alone = []
    for s in settings:
        got = []
        run(s, sensors="typical", estimator=detecting, controller_hook=got.append)
        alone.append(got[0].changes_detected)
    assert ctrl.changes_detected.tolist() == alone
    assert min(alone) > 0
