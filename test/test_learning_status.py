"""The learning-status monitor (core/learning_status.py) on constructed tick sequences: each status from the step's
facts and its priority, the window's fractions, the warning at exactly the tick it is due, none on a still reference,
the hysteresis, gaps of a recorded run, and the /diagnostics statuses.
"""

import numpy as np
import pytest

from marine_adaptive_control.core import learning_status as ls
from marine_adaptive_control.core.supervisor import LEVEL_OK, LEVEL_WARN

pytestmark = pytest.mark.offline

A, DZ, NE, FS, FR, AB, ST, OFF = (ls.CODE[s] for s in ls.STATUSES)


def test_codes_are_the_documented_numbers():
    assert ls.STATUSES == ("adapting", "within_dead_zone", "not_excited", "frozen_saturation", "frozen_rate_limit",
                           "at_bound", "stale_input", "off")
    assert (A, DZ, NE, FS, FR, AB, ST, OFF) == tuple(range(8))
    assert ls.LEARNING == {A, DZ} and ls.BLOCKING == {NE, FS, FR, AB, ST}   # and off is neither


def test_each_status_from_its_facts_and_the_priority_when_several_apply():
    assert ls.status_of(moved=True) == A
    assert ls.status_of(moved=False, frozen=True, clipped=True) == FS
    assert ls.status_of(moved=False, frozen=True, clipped=False) == FR
    assert ls.status_of(moved=False, excited=False) == NE
    assert ls.status_of(moved=False, dead_zone_closed=True) == DZ
    assert ls.status_of(moved=False, on_bound=True) == AB
    assert ls.status_of(moved=False) == NE                      # a zero rate with nothing frozen
    assert ls.status_of(moved=False, stepped=False) == ST
    assert ls.status_of(moved=False, adapted=False) == OFF
    # priority: stale, off, adapting, frozen (saturation before rate), gate, dead zone, bound
    every = dict(frozen=True, clipped=True, excited=False, dead_zone_closed=True, on_bound=True)
    assert ls.status_of(moved=False, stepped=False, adapted=False, **every) == ST
    assert ls.status_of(moved=True, adapted=False, **every) == OFF
    assert ls.status_of(moved=True, **every) == A
    assert ls.status_of(moved=False, **every) == FS
    assert ls.status_of(moved=False, **{**every, "clipped": False}) == FR
    assert ls.status_of(moved=False, **{**every, "frozen": False}) == NE
    assert ls.status_of(moved=False, dead_zone_closed=True, on_bound=True) == DZ


def _monitor(**kw):
    return ls.LearningMonitor(ls.LearningMonitorConfig(0.1, **kw))


def _feed(mon, codes, moving=True):
    raised = []
    for c in codes:
        raised.append(mon.update([c, c], moving))
    return raised


def test_window_fractions_are_exact():
    mon = _monitor(window_s=1.0)                       # 10 ticks
    _feed(mon, [A] * 4 + [FS] * 3)
    f = mon.group("theta")
    assert f["window_s"] == pytest.approx(0.7)           # not full yet: the ticks so far
    assert f["fractions"]["adapting"] == 4 / 7 and f["fractions"]["frozen_saturation"] == 3 / 7
    _feed(mon, [FS] * 3 + [NE] * 5)                     # 15 ticks: the window holds the last 10
    f = mon.group("theta")
    assert f["window_s"] == pytest.approx(1.0)
    assert f["fractions"] == {**{s: 0.0 for s in ls.STATUSES}, "frozen_saturation": 0.5, "not_excited": 0.5}
    assert f["status"] == "not_excited" and f["status_code"] == NE
    assert f["seconds_since_adapting"] == pytest.approx(1.1)   # 11 ticks since the 4th
    s = mon.summary()["groups"]["theta"]
    assert s["run_fractions"]["adapting"] == 4 / 15 and s["run_fractions"]["not_excited"] == 5 / 15


def test_the_warning_is_raised_at_the_tick_thirty_seconds_of_blocked_motion_complete():
    mon = _monitor()                                    # 30 s at 0.1 s: 300 ticks of motion
    raised = _feed(mon, [FS] * 299)
    assert not any(raised) and not mon.group("theta")["blocked_while_reference_moves"]
    assert mon.group("theta")["seconds_blocked_while_reference_moves"] == pytest.approx(29.9)
    assert mon.update([FS, FS], True) == ["theta", "T"]          # the 300th: raised, once
    f = mon.group("theta")
    assert f["blocked_while_reference_moves"] and f["reason"] == "frozen_saturation"
    assert mon.summary()["groups"]["theta"]["warnings"] == [{"t_s": pytest.approx(29.9), "reason": "frozen_saturation"}]
    assert not any(_feed(mon, [FS] * 100))                      # no second log line while it stays raised
    assert mon.summary()["groups"]["T"]["seconds_warned"] == pytest.approx(10.1)


def test_a_few_adapting_ticks_do_not_hide_a_blocked_stretch_but_a_fair_share_does():
    # 30 ticks of motion (3 s), learning share 0.1: raised with 27 blocked of 30, not with 26
    mon = _monitor(blocked_warning_s=3.0)
    assert not any(_feed(mon, [A] * 3 + [FR] * 26))
    assert mon.update([FR, FR], True) == ["theta", "T"]
    assert mon.group("theta")["reason"] == "frozen_rate_limit"
    mon = _monitor(blocked_warning_s=3.0)
    assert not any(_feed(mon, [A] * 4 + [FR] * 26))
    assert not mon.group("theta")["blocked_while_reference_moves"]


def test_no_warning_while_the_reference_is_still_and_rest_does_not_break_the_stretch():
    mon = _monitor(blocked_warning_s=3.0)
    assert not any(_feed(mon, [NE] * 1000, moving=False))
    assert mon.group("theta")["seconds_blocked_while_reference_moves"] == 0.0
    assert not any(_feed(mon, [FS] * 15))
    assert not any(_feed(mon, [NE] * 200, moving=False))       # at rest between two steps
    assert not any(_feed(mon, [FS] * 14))
    assert mon.update([FS, FS], True) == ["theta", "T"]         # the 30th blocked tick of motion
    assert mon.group("T")["reason"] == "frozen_saturation"     # 30 of motion, all frozen (the gate ticks were at rest)


def test_learning_clears_the_warning_with_hysteresis_and_a_new_episode_warns_again():
    mon = _monitor(blocked_warning_s=3.0)                       # raised at ≥ 27 of 30, cleared at ≤ 24
    _feed(mon, [AB] * 30)
    assert mon.group("theta")["reason"] == "at_bound"
    _feed(mon, [A] * 5)                                         # 25 blocked of the last 30
    assert mon.group("theta")["blocked_while_reference_moves"]
    _feed(mon, [DZ])                                            # the dead zone counts as learning: 24
    assert not mon.group("theta")["blocked_while_reference_moves"]
    # stale ticks push out the at_bound ones first (24 blocked, as before), then the learning ones: raised again at
    # the 27th, when 27 of the last 30 ticks of motion block
    assert not any(_feed(mon, [ST] * 26))
    assert mon.update([ST, ST], True) == ["theta", "T"]
    warnings = mon.summary()["groups"]["theta"]["warnings"]
    assert [w["reason"] for w in warnings] == ["at_bound", "stale_input"]
    assert [w["t_s"] for w in warnings] == [pytest.approx(2.9), pytest.approx(6.2)]


def test_a_group_the_law_does_not_adapt_never_warns():
    mon = _monitor(blocked_warning_s=1.0)
    for _ in range(50):
        assert mon.update([FS, OFF], True) in (["theta"], [])
    assert mon.group("T")["status"] == "off" and not mon.group("T")["blocked_while_reference_moves"]
    assert mon.group("theta")["blocked_while_reference_moves"]


def test_a_recorded_run_with_gaps_counts_them_as_stale_input():
    t = np.array([0.0, 0.1, 0.2, 0.6, 0.7])                    # three ticks missing after 0.2 s
    codes = np.array([[A, A]] * 5)
    s = ls.summarize_series(codes, np.ones(5), ls.LearningMonitorConfig(0.1), t=t)
    g = s["groups"]["theta"]
    assert s["samples"] == 8
    assert g["run_fractions"]["stale_input"] == 3 / 8 and g["run_fractions"]["adapting"] == 5 / 8
    assert ls.summarize_series(codes, np.ones(5), ls.LearningMonitorConfig(0.1))["samples"] == 5


def test_diagnostics_and_the_log_line():
    mon = _monitor(blocked_warning_s=3.0)
    assert [d[:2] for d in ls.diagnostics(mon)] == [("learning θ̂", LEVEL_OK), ("learning T̂", LEVEL_OK)]
    _feed(mon, [A] * 10)
    what, level, message, values = ls.diagnostics(mon)[0]
    assert level == LEVEL_OK and message == "adapting; adapting 100 % of the last 1 s"
    assert values["status"] == "adapting" and values["fraction adapting"] == "1.000"
    _feed(mon, [FS] * 30)
    what, level, message, values = ls.diagnostics(mon)[1]
    assert what == "learning T̂" and level == LEVEL_WARN
    assert message == "not learning: frozen_saturation for 3.0 s of the last 3 s of reference motion"
    assert values["blocked while the reference moves"] is True and values["reason"] == "frozen_saturation"
    assert values["seconds since adapting"] == "3.0" and values["fraction frozen_saturation"] == "0.750"
    assert "magnitude limit" in ls.warning_text(mon, "theta")
    mon = ls.LearningMonitor(ls.LearningMonitorConfig(0.1), ("theta", "T"))
    mon.update([FS, OFF], True)
    assert ls.diagnostics(mon)[1][1:3] == (LEVEL_OK, "not adapted by this law")


@pytest.mark.parametrize("bad", [dict(sample_time_s=0.0), dict(window_s=-1.0), dict(blocked_warning_s=float("inf")),
                                 dict(moving_level=-0.1), dict(learning_share=0.5)])
def test_config_refuses_nonsense(bad):
    with pytest.raises(ValueError):
        ls.LearningMonitorConfig(**{"sample_time_s": 0.1, **bad})


def test_update_refuses_wrong_codes():
    mon = _monitor()
    with pytest.raises(ValueError):
        mon.update([A], True)
    with pytest.raises(ValueError):
        mon.update([A, 8], True)


def test_summary_line():
    mon = _monitor(blocked_warning_s=3.0)
    _feed(mon, [A] * 10 + [FS] * 30)
    assert ls.summary_line(mon.summary()) == (
        "θ̂ adapting 25.0 % of the run, BLOCKED while the reference moves from t = 3.6 s (frozen_saturation; 0 s in "
        "all); T̂ adapting 25.0 % of the run, BLOCKED while the reference moves from t = 3.6 s (frozen_saturation; "
        "0 s in all)")
    mon = ls.LearningMonitor(ls.LearningMonitorConfig(0.1))
    mon.update([A, OFF], True)
    assert ls.summary_line(mon.summary()) == "θ̂ adapting 100.0 % of the run; T̂ not adapted"
