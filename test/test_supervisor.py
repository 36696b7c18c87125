"""The ROS-free supervisor (core/supervisor.py): plausibility, source, stamps, freshness, hold, ramp back."""

import math

import numpy as np
import pytest

from marine_adaptive_control.core import supervisor as sv

pytestmark = pytest.mark.offline

S = 1_000_000_000
TOPICS = ("odom", "accel", "joint_states")


def make(**kw):
    cfg = dict(topics=TOPICS, p=2, h=0.1, rate=[1.0, np.inf], timeout_s=0.5, hold_after_s=0.25, limit=100.0)
    cfg.update(kw)
    return sv.Supervisor(sv.SupervisorConfig(**cfg))


def feed(s, t_ns, stamp_ns=None):
    for topic in TOPICS:
        s.accept(topic, t_ns, t_ns if stamp_ns is None else stamp_ns)


def test_config_is_checked():
    with pytest.raises(ValueError, match="hold_after_s"):
        make(hold_after_s=0.6)
    with pytest.raises(ValueError, match="rate"):
        make(rate=[1.0])
    with pytest.raises(ValueError, match="rate"):
        make(rate=[0.0, 1.0])


def test_values_plausibility():
    s = make()
    assert s.check_values([0.0, -100.0, 100.0]) is None
    assert s.check_values([1.0, math.nan])[0] == "non_finite"
    assert s.check_values([math.inf])[0] == "non_finite"
    reason, detail = s.check_values([100.0000001])
    assert reason == "out_of_range" and "100" in detail


def test_source_frame_ids():
    s = make()
    assert s.check_source(("odom", "base_link"), ("odom", "base_link"), ("frame_id", "child_frame_id")) is None
    reason, detail = s.check_source(("", "base_link"), ("odom", "base_link"), ("frame_id", "child_frame_id"))
    assert reason == "wrong_frame" and "frame_id '' (expected 'odom')" in detail and "child_frame_id" not in detail


def test_stamps_malformed_unstamped_and_the_sign_of_the_age():
    s = make()
    now = 1_700_000_000 * S
    assert s.check_stamp("odom", 5, S, now)[0] == "bad_stamp"
    assert s.check_stamp("odom", -1, 0, now)[0] == "bad_stamp"
    assert s.check_stamp("odom", 0, 0, now)[0] == "unstamped"
    reason, detail = s.check_stamp("odom", now // S + 10, 0, now)        # 10 s in the future
    assert reason == "bad_stamp" and "+10.0 s ahead" in detail and "in the future" in detail
    reason, detail = s.check_stamp("odom", now // S - 10, 0, now)        # 10 s old
    assert reason == "bad_stamp" and "-10.0 s behind" in detail and "in the past" in detail
    assert s.check_stamp("odom", now // S, 400_000_000, now) is None     # 0.4 s ahead: within the timeout


def test_stamps_must_move_forward_per_topic():
    s = make()
    now = 1_700_000_000 * S
    s.accept("odom", now, now)
    assert s.check_stamp("odom", now // S, 0, now)[0] == "stamp_not_increasing"          # repeated
    reason, detail = s.check_stamp("odom", (now - S // 10) // S, (now - S // 10) % S, now)   # 0.1 s back
    assert reason == "stamp_not_increasing" and "-0.100 s" in detail
    assert s.check_stamp("odom", now // S, 1, now) is None                                # 1 ns later
    assert s.check_stamp("accel", now // S, 0, now) is None                               # per topic


def test_lockstep_config_accepts_t0_and_repeats_but_not_backwards():
    s = make(stamp_age_check=False, zero_stamp_ok=True, allow_repeated_stamp=True)
    assert s.check_stamp("odom", 0, 0, 123 * S) is None
    s.accept("odom", 0, 5 * S)
    assert s.check_stamp("odom", 5, 0, 0) is None
    assert s.check_stamp("odom", 4, 999_999_999, 0)[0] == "stamp_not_increasing"
    assert s.check_stamp("odom", 10 ** 6, 0, 0) is None                  # no age check in simulated time


def test_modes_by_age_of_the_oldest_topic():
    s = make()
    assert s.mode(0) == sv.WAITING
    s.accept("odom", 0, 1)
    s.accept("accel", 0, 1)
    assert s.mode(0) == sv.WAITING
    s.accept("joint_states", 0, 1)
    assert s.mode(0) == sv.FRESH
    assert s.mode(250_000_000) == sv.FRESH            # exactly hold_after_s
    assert s.mode(250_000_001) == sv.HOLD
    assert s.mode(500_000_000) == sv.HOLD             # exactly timeout_s
    assert s.mode(500_000_001) == sv.STALE
    s.accept("odom", 400_000_000, 2)                  # one fresh topic does not help the others
    assert s.mode(500_000_001) == sv.STALE
    assert s.ages(500_000_000)["odom"] == pytest.approx(0.1)


def test_exclusive_source_makes_a_second_publisher_stale():
    s = make(exclusive_source=True)
    feed(s, 0)
    s.note_publishers("odom", 2)
    assert s.contested == ("odom",) and s.mode(0) == sv.STALE
    s.note_publishers("odom", 1)
    assert s.contested == () and s.mode(0) == sv.FRESH
    w = make()
    feed(w, 0)
    w.note_publishers("accel", 3)
    assert w.contested == ("accel",) and w.mode(0) == sv.FRESH   # warn only


def test_a_broken_publication_sequence_is_a_second_writer_and_holds_neutral_for_a_while():
    """A second publisher that copies the source's frame ids and stamps: its messages are numbered from 1,
    the source's are further on. One publisher count per second cannot see it in time; the sequence can.
    """
    MS = 1_000_000
    s = make(exclusive_source=True)

    def source(t, seq):                     # a message of the configured source, checked and accepted
        assert s.check_sequence("odom", seq, t) is None
        for topic in TOPICS:
            s.accept(topic, t, t, seq if topic == "odom" else None)

    source(0, 500)
    source(1 * MS, 501)
    reason, detail = s.check_sequence("odom", 1, 2 * MS)            # the newcomer's first message
    assert reason == "second_writer" and "1 at or below the last accepted one's, 501" in detail
    assert s.interleaved(2 * MS) == ("odom",) and s.mode(2 * MS) == sv.STALE
    assert s.contention(2 * MS) == {"odom": "broken publication sequence"}
    sources, _ = s.diagnostics(2 * MS, sv.STALE, {}, 7)
    assert sources[1] == sv.LEVEL_ERROR and "commanding neutral until one remains" in sources[2]
    source(3 * MS, 502)                                              # a rejected message never becomes the
    assert s.check_sequence("odom", 2, 4 * MS) is not None           # reference: the source goes on passing
    t = 4 * MS + int(s.config.second_writer_hold_s * 1e9) - MS       # the source alone, within the hold
    source(t, 503)
    assert s.interleaved(t) == ("odom",) and s.mode(t) == sv.STALE
    t += 2 * MS                                                      # past it: fresh again
    source(t, 504)
    assert s.interleaved(t) == () and s.mode(t) == sv.FRESH
    assert s.check_sequence("odom", 0, t) is None and s.check_sequence("odom", None, t) is None   # not numbered
    # a restarted source numbers from 1 again: once the old one has been quiet for the hold, it counts afresh
    t_restart = t + int(s.config.second_writer_hold_s * 1e9) + MS
    assert s.check_sequence("odom", 1, t_restart) is None
    w = make()                                                       # warn: rejected and counted, not neutral
    feed(w, 0)
    w.accept("odom", 0, 0, 9)
    assert w.check_sequence("odom", 3, 0) is not None and w.mode(0) == sv.FRESH


def test_hold_keeps_the_last_command_and_the_law_running_state():
    s = make()
    assert np.array_equal(s.held(), [0.0, 0.0]) and not s.running    # nothing yet: neutral
    assert s.begin_step() is True
    s.record([0.3, -0.2])
    assert s.begin_step() is False
    held = s.held()
    assert np.array_equal(held, [0.3, -0.2]) and s.running           # a hold does not restart the reference
    held[0] = 9.0
    assert s.last_command[0] == 0.3                                  # a copy


def test_neutral_then_ramp_back_at_the_rate_limit():
    s = make(rate=[1.0, 20.0])
    s.begin_step()
    s.record(s.shape([2.0, 5.0]))                  # first step: no ramp (nothing to ramp from)
    assert np.array_equal(s.last_command, [2.0, 5.0])
    assert np.array_equal(s.neutral(), [0.0, 0.0]) and not s.running
    assert s.begin_step() is True                  # the reference model restarts
    got = []
    for _ in range(25):
        got.append(s.record(s.shape([2.0, 5.0])))
    got = np.array(got)
    # rate · h per sample: actuator 0 0.1 per sample up to 2.0, actuator 1 2.0 per sample up to 5.0
    assert np.allclose(got[:20, 0], 0.1 * np.arange(1, 21))
    assert np.all(got[20:, 0] == 2.0)
    assert np.array_equal(got[:3, 1], [2.0, 4.0, 5.0]) and np.all(got[3:, 1] == 5.0)
    assert np.array_equal(s.shape([-1.0, 1.0]), [-1.0, 1.0])          # ramp over: the law's command


@pytest.mark.parametrize("rate", [[np.inf, np.inf], [1.0, np.inf]])
def test_no_ramp_unless_every_actuator_has_a_rate_limit(rate):
    s = make(rate=rate)
    s.begin_step()
    s.record([1.0, 1.0])
    s.neutral()
    s.begin_step()
    assert np.array_equal(s.shape([3.0, -3.0]), [3.0, -3.0])


def test_reject_counts_throttle_per_key():
    c = sv.RejectCounts(throttle_s=2.0)
    assert c.reject("odom: non_finite", 0.0) is True
    assert c.reject("odom: non_finite", 1.0) is False
    assert c.reject("odom: bad_stamp", 1.0) is True          # another reason is not hidden
    assert c.reject("odom: non_finite", 2.0) is True
    assert c.counts["odom: non_finite"] == 3
    assert c.summary() == "odom: bad_stamp ×1, odom: non_finite ×3"


def test_diagnostics_levels():
    s = make()
    feed(s, 0)
    sources, loop = s.diagnostics(100_000_000, sv.FRESH, {}, 7)
    assert sources == ("measurement sources", sv.LEVEL_OK, "one source per topic",
                       {"odom publishers": 0, "accel publishers": 0, "joint_states publishers": 0})
    assert loop[:3] == ("control loop", sv.LEVEL_OK, "fresh") and loop[3]["odom age [s]"] == "0.100"
    sources, _ = s.diagnostics(0, sv.FRESH, {"odom: wrong_frame": 3, "control: hold": 1}, 7)
    assert sources[1] == sv.LEVEL_WARN and sources[3]["rejected odom: wrong_frame"] == 3
    assert "rejected control: hold" not in sources[3]
    s.note_publishers("odom", 2)
    sources, loop = s.diagnostics(0, sv.STALE, {}, 7)
    assert sources[1:3] == (sv.LEVEL_ERROR, "more than one publisher on odom (odom: 2 publishers); accepted "
                            "(multiple_publishers: warn)") and sources[3]["odom publishers"] == 2
    assert loop[1] == sv.LEVEL_ERROR
    assert s.diagnostics(0, sv.HOLD, {}, 7)[1][1] == sv.LEVEL_WARN


def test_after_a_hold_the_law_command_returns_at_the_rate_limit():
    s = make(rate=[1.0, 20.0])
    s.begin_step()
    s.record(s.shape([1.0, 1.0]))
    assert np.array_equal(s.held(), [1.0, 1.0])
    assert s.begin_step() is False                     # a hold does not restart the reference model
    assert np.allclose(s.record(s.shape([1.5, 5.0])), [1.1, 3.0])
    assert np.allclose(s.record(s.shape([1.5, 5.0])), [1.2, 5.0])
    for _ in range(3):
        s.record(s.shape([1.5, 5.0]))
    assert np.allclose(s.shape([-2.0, 0.0]), [-2.0, 0.0])   # caught up: the law's command again
