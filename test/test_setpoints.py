"""Topic set-points held on the first measurement (core/setpoints.py)."""

import numpy as np
import pytest

from marine_adaptive_control.core.setpoints import HeldSetpoint

pytestmark = pytest.mark.offline


def test_components_hold_the_first_measurement_until_set():
    sp = HeldSetpoint(3)
    assert sp.set(2, -0.1) is True
    assert sp.set(2, -0.1) is False                      # the same value again: no change
    assert np.array_equal(sp.value([1.0, 2.0, 3.0]), [1.0, 2.0, -0.1])
    assert np.array_equal(sp.value([9.0, 9.0, 9.0]), [1.0, 2.0, -0.1])   # the base is the first measurement
    assert sp.set(0, 0.5) is True
    out = sp.value([0.0, 0.0, 0.0])
    assert np.array_equal(out, [0.5, 2.0, -0.1])
    out[1] = 7.0
    assert sp.value([0.0, 0.0, 0.0])[1] == 2.0            # a copy
