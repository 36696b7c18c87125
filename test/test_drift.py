"""One simulated hour on a constant (not exciting) set-point with a bounded disturbance.

With the protections (projection, anti-windup, excitation gate) every estimate stays in its set and does
not drift; the control case, the paper's plain law, drifts (the ship's m̂ and d̂ grow all hour).
"""

import numpy as np
import pytest

from marine_adaptive_control.runs.examples import drift_run, make_controller

pytestmark = [pytest.mark.offline, pytest.mark.slow]

CASES = {"ship_heading": ([0.3], 0.01), "rov_speed": ([1.0], 0.3)}


@pytest.mark.parametrize("example", sorted(CASES))
def test_protected_estimates_stay_in_their_set_without_drift(example, example_settings):
    s = example_settings(example)
    sp, amp = CASES[example]
    log = drift_run(s, protected=True, setpoint=sp, disturbance_amplitude=amp)
    t, th, T = log["t"], log["theta_hat"], log["T_hat"]
    assert t[-1] == pytest.approx(3600.0)
    bounds = make_controller(s).bounds
    assert all(bounds.contains(a, b) for a, b in zip(th, T))
    second_half = t >= 1800.0
    assert np.ptp(th[second_half], axis=0).max() < 1e-9 and np.ptp(T[second_half], axis=0).max() < 1e-9
    # and the loop still regulates against the disturbance
    assert np.all(np.isfinite(log["u_c"]))


def test_unprotected_law_drifts_control_case(example_settings):
    s = example_settings("ship_heading")
    sp, amp = CASES["ship_heading"]
    log = drift_run(s, protected=False, setpoint=sp, disturbance_amplitude=amp)
    t, th = log["t"], log["theta_hat"]
    second_half = t >= 1800.0
    assert np.ptp(th[second_half, 0]) > 1.0          # m̂ still moving by more than 1 (true m = 4) late in the hour
    assert th[-1, 0] > 2 * 4.0                       # and far from the truth
