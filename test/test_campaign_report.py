"""campaign_report: the campaign targets' projection-bound criterion counts the longest single stay, not the total."""

import numpy as np
import pytest

from marine_adaptive_control.campaigns.campaign_report import criteria
from marine_adaptive_control.runs.sensor_runs import longest_stay

pytestmark = pytest.mark.offline


def test_longest_stay_counts_unbroken_runs():
    assert longest_stay(np.array([], bool)) == 0
    assert longest_stay(np.array([False, False])) == 0
    assert longest_stay(np.array([True, True, False, True, True, True, False, True])) == 3
    assert longest_stay(np.array([True] * 5)) == 5


def _table(total, longest):
    n = len(total)
    return {"run": list(range(n)), "stable": [True] * n, "settled_5": [1.0] * n, "settled_2": [1.0] * n,
            "settled_10": [1.0] * n, "saturated_fraction": [0.0] * n, "rms_tracking_error": [0.1] * n,
            "bound_time_s": total, **({} if longest is None else {"bound_longest_s": longest})}


def test_bound_criterion_uses_the_longest_stay():
    # run 1: 30 s on a bound in total, but never more than 0.5 s at a time -> meets "≤ 1 s"; run 2 does not
    c = criteria(_table([0.0, 30.0, 1.5], [0.0, 0.5, 1.2]), 600.0)
    assert c["runs_on_a_bound_over_1s_after_60s"] == 1
    assert c["max_bound_stay_after_60s_s"] == 1.2 and c["max_bound_time_after_60s_s"] == 30.0
    # a table from before the column existed: the total is the (upper-bound) stand-in
    c = criteria(_table([0.0, 30.0, 1.5], None), 600.0)
    assert c["runs_on_a_bound_over_1s_after_60s"] == 2 and c["max_bound_stay_after_60s_s"] == 30.0
