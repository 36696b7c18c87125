"""The heading observer's gyro-bias state (core.estimation.PositionObserver with L_b > 0;
docs/notes/estimates-under-noise.md, "The ship's true heading error").

Mechanism it removes: the position-mode law drives s = ṽ + λη̃ to zero with the *measured* rate, so a
gyro bias b leaves a heading offset η̃ = −b/λ (2.1e-3 rad for the ship's 0.0005 rad/s at λ = 0.24) — the
largest part of the ship's true tracking error with `typical` sensors — plus the filter's own h b/L.
"""

import json

import numpy as np
import pytest

from marine_adaptive_control.core.estimation import PositionObserver, RateBiasModel, bias_observer_gains
from marine_adaptive_control.core.kinematics import Identity
from marine_adaptive_control.runs import assembly

pytestmark = [pytest.mark.offline, pytest.mark.slow]

H = 0.1
SHIP = RateBiasModel(sigma_fix=0.005, sigma_rate=0.002 / np.sqrt(5.0), sigma_bias_step=9.5e-6 * np.sqrt(H),
                     sigma_bias0=0.002)


def test_bias_state_removes_the_offset_that_the_plain_filter_leaves():
    kin = Identity(1, angular=[True])
    b, r = 0.0005, 0.02
    L, L_b = bias_observer_gains(H, SHIP)
    with_bias, plain = PositionObserver(kin, 0.3, SHIP), PositionObserver(kin, L)
    for k in range(6000):                                 # exact fix, biased rate, 600 s
        psi = np.angle(np.exp(1j * (1.0 + r * k * H)))
        e_b = with_bias.update(np.array([psi]), np.array([r + b]), H) - psi
        e_p = plain.update(np.array([psi]), np.array([r + b]), H) - psi
    assert with_bias.bias[0] == pytest.approx(b, rel=1e-6)
    assert with_bias.rate(np.array([r + b]))[0] == pytest.approx(r, abs=1e-9)
    assert abs(np.angle(np.exp(1j * e_b[0]))) < 1e-9
    # the plain filter's offset is its closed form h b (1 − L)/L (the fix corrects after the prediction)
    assert np.angle(np.exp(1j * e_p[0])) == pytest.approx(H * b * (1 - L) / L, rel=1e-6)
    assert plain.rate(np.array([r + b]))[0] == r + b


def _error_variance(L, L_b, steps=40000, runs=64, seed=0):
    """Empirical var(η̂ − η) of the observer form on the Kalman model (vectorised over runs; the same
    noise for every gain pair).
    """
    rng = np.random.default_rng(seed)
    b_true = np.full(runs, 0.0005)
    eta, eta_hat, b_hat = np.zeros(runs), np.zeros(runs), np.zeros(runs)
    errs = []
    for k in range(steps):
        w = rng.normal(0.0, SHIP.sigma_rate, runs)
        b_true = b_true + rng.normal(0.0, SHIP.sigma_bias_step, runs)     # the model's bias walk
        r_meas = 0.01 + b_true + w
        eta = eta + H * 0.01                          # truth: constant rate
        pred = eta_hat + H * (r_meas - b_hat)         # the observer's prediction, one mean rate per sample
        e = pred - (eta + rng.normal(0.0, SHIP.sigma_fix, runs))
        eta_hat, b_hat = pred - L * e, b_hat + L_b * e
        if k > steps // 4:
            errs.append(eta_hat - eta)
    return float(np.var(np.array(errs)))


def test_bias_observer_gains_are_the_minimum_variance_gains():
    """The steady-state Kalman gains beat the same filter with either gain 40 % off (and the plain L = 0.3)."""
    L, L_b = bias_observer_gains(H, SHIP)
    assert 0.0 < L < 0.1 and 0.0 < L_b < L
    best = _error_variance(L, L_b)
    for other in ((1.4 * L, L_b), (L / 1.4, L_b), (L, 1.4 * L_b), (L, L_b / 1.4)):
        assert _error_variance(*other) > best, other
    assert _error_variance(0.3, 0.0) > 2.0 * best
    with pytest.raises(ValueError):
        RateBiasModel(0.005, 0.001, -1e-6, 0.002)
    with pytest.raises(ValueError):
        PositionObserver(Identity(1, angular=[True]), 0.3, (0.005, 0.001, 1e-6, 0.002))


def test_time_varying_gains_reach_the_steady_state_and_converge_faster_first():
    """From the prior the gains start high (b̂ learns fast), then settle on :func:`bias_observer_gains`."""
    P = SHIP.initial()
    L0, Lb0, P = SHIP.gains(P, H)
    for _ in range(20000):
        L, L_b, P = SHIP.gains(P, H)
    assert (L, L_b) == pytest.approx(bias_observer_gains(H, SHIP), rel=1e-9)
    assert L0 > 10 * L and Lb0 > 10 * L_b


def test_ship_typical_tracks_the_truth_ten_times_better_than_the_baseline(tmp_path):
    """The campaign targets' ratio (≥ 10x, the Remark 3 baseline under the same sensors): 7.5x without the bias state.

    About 4 s of CPU (two 150 s ship runs).
    """
    from marine_adaptive_control.cli.reproduce import main

    assert main(["--example", "ship_heading", "--sensors", "typical", "--duration", "150", "--no-plots",
                 "--quiet", "--out", str(tmp_path)]) == 0
    s = json.loads((tmp_path / "ship_heading" / "summary.json").read_text())
    assert s["baseline"]["rms_tracking_error_true_ratio_baseline_over_adaptive"] >= 10.0, s["baseline"]
    assert s["rms_tracking_error_true"] <= 0.4 * 0.005          # 0.4 σ of the compass (was 0.41 σ: 2.04e-3)


def test_real_sensor_position_mode_uses_the_bias_state():
    from marine_adaptive_control.runs.settings import config_dir, load_yaml

    s = load_yaml(config_dir() / "ship_heading.yaml")
    ctrl = assembly.make_controller(s, config=assembly.estimator_config(s.vehicle, "position"))
    assert ctrl.position_observer.bias_model is not None
    assert ctrl.position_observer.bias_model == SHIP
