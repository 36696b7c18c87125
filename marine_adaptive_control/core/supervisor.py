"""Supervision of a sampled controller's inputs and output, independent of any middleware.

The :class:`Supervisor` decides, at every control tick, whether the law may run on the newest
measurements, and shapes what is commanded around it:

* **Plausibility** (:meth:`Supervisor.check_values`): every number finite and within ``limit``.
* **Source** (:meth:`Supervisor.check_source`): the frame ids a message names must be those of the
  configured source (a second localisation node, or a test tool, usually names other frames or none).
* **Stamps** (:meth:`Supervisor.check_stamp`): well-formed (0 ≤ nanosec < 10⁹, sec ≥ 0); an all-zero
  ("unstamped") stamp is rejected unless ``zero_stamp_ok`` (simulated time starts at t₀ = 0); with
  ``stamp_age_check`` a stamp more than ``timeout_s`` away from the clock is rejected, with the sign
  spelt out ("… s ahead of the clock (in the future)"); and per topic the stamps must move strictly
  forward (``allow_repeated_stamp``: an equal stamp is accepted — the lockstep simulator re-sends a
  state unchanged).
* **Freshness** (:meth:`Supervisor.mode`), from the receive time of each topic's newest *accepted*
  message (a rejected one never refreshes it):

  - ``WAITING``: some topic has had no accepted message yet: command nothing (an *optional* topic,
    ``optional_topics``, e.g. an acceleration sensor a vehicle may lack, counts only once it has
    delivered: absent, it is not stale; once it has delivered, it is held to the same rules);
  - ``FRESH``: every topic is at most ``hold_after_s`` old: run the law;
  - ``HOLD``: some topic is older than ``hold_after_s`` but none older than ``timeout_s``: the law
    does **not** run (it would integrate the reference model and the estimates on data that no longer
    moves, extrapolating u_c); the last command is held, unchanged — the zero-order hold the
    actuator model (3) assumes, for at most ``timeout_s``;
  - ``STALE``: some topic is older than ``timeout_s``, or (``exclusive_source``) a measurement topic is
    *contested*: command neutral (zeros); adaptation stops with the law.

* **One source** (:meth:`Supervisor.note_publishers`, :meth:`Supervisor.check_sequence`): a topic is
  contested while it has more than one publisher (the node's graph count), and for
  ``second_writer_hold_s`` after a message whose publication sequence number is at or below that of
  the topic's last accepted message (the middleware numbers each publisher's messages 1, 2, 3, …: such
  a message is another publisher's). Such a message is rejected (``second_writer``). This check needs
  no graph poll and no frame ids: it sees a second source that copies the configured one's frame ids
  and stamps at its first message interleaved with the source's. A second source whose messages are
  rejected on other grounds never becomes the reference, so it cannot crowd the configured one out.
  When the topic has had no accepted message for ``second_writer_hold_s`` (a restarted source, numbering
  from 1 again), the next plausible message starts the count afresh.

* **Return** (:meth:`Supervisor.begin_step`, :meth:`Supervisor.shape`): after a stale spell the
  reference model restarts from the measured state, and the command goes from the neutral one to the
  law's no faster than the actuator rate limit (when one is set); after a hold, from the held command
  to the law's, at the same rate.

Numpy only; the ROS node feeds it receive times and stamps in integer nanoseconds.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Dict, Iterable, Optional, Tuple

import numpy as np

WAITING, FRESH, HOLD, STALE = "waiting", "fresh", "hold", "stale"

#: diagnostic_msgs/DiagnosticStatus levels (the numbers of the message definition).
LEVEL_OK, LEVEL_WARN, LEVEL_ERROR = 0, 1, 2

NS_PER_S = 1_000_000_000

#: A rejection: (reason, detail).
Rejection = Tuple[str, str]


class RejectCounts:
    """Rejections counted by ``"topic: reason"``; :meth:`reject` says when a warning is due.

    A warning is due for the first rejection of a key and then at most every ``throttle_s`` per key,
    so one reason cannot hide another and an outside party cannot flood the log.
    """

    def __init__(self, throttle_s: float = 2.0):
        self.throttle_s = float(throttle_s)
        self.counts: Counter = Counter()
        self._last_warned: Dict[str, float] = {}

    def reject(self, key: str, now_s: float) -> bool:
        """Count one rejection of ``key`` at monotonic time ``now_s``; True when a warning is due."""
        self.counts[key] += 1
        if now_s - self._last_warned.get(key, -math.inf) >= self.throttle_s:
            self._last_warned[key] = now_s
            return True
        return False

    def summary(self) -> str:
        return ", ".join(f"{k} ×{n}" for k, n in sorted(self.counts.items())) or "none"


@dataclass(frozen=True)
class SupervisorConfig:
    """Args:
    topics: the measurement topics that must all be fresh.
    p: number of actuators (size of the neutral command).
    h: sample time [s].
    rate: actuator rate limits (p,) [unit/s]; inf = none (no ramp after a stale spell).
    timeout_s: age beyond which the command is neutral.
    hold_after_s: age beyond which the law stops and the last command is held (≤ ``timeout_s``).
    limit: largest plausible magnitude of a measured value.
    stamp_age_check: compare stamps with the clock (wall-clock runs).
    zero_stamp_ok: accept an all-zero stamp (simulated time from t₀ = 0).
    allow_repeated_stamp: accept a stamp equal to the previous one of the topic.
    exclusive_source: a contested measurement topic (more than one publisher, or a broken publication
        sequence within ``second_writer_hold_s``) makes the command neutral.
    optional_topics: measurement topics that count only once a message of theirs has been accepted.
    second_writer_hold_s: how long a broken publication sequence keeps its topic contested [s].
    order: the order in which the watched topics are reported (every topic and optional topic once);
        empty: ``topics``, then ``optional_topics``.
    """

    topics: Tuple[str, ...]
    p: int
    h: float
    rate: np.ndarray
    timeout_s: float = 0.5
    hold_after_s: float = 0.25
    limit: float = 1e4
    stamp_age_check: bool = True
    zero_stamp_ok: bool = False
    allow_repeated_stamp: bool = False
    exclusive_source: bool = False
    optional_topics: Tuple[str, ...] = ()
    second_writer_hold_s: float = 1.0
    order: Tuple[str, ...] = ()

    def __post_init__(self):
        if self.order and sorted(self.order) != sorted(tuple(self.topics) + tuple(self.optional_topics)):
            raise ValueError(f"order must list every topic and optional topic once, got {self.order!r}")
        if not (0.0 < self.hold_after_s <= self.timeout_s):
            raise ValueError(f"hold_after_s must be in (0, timeout_s = {self.timeout_s:g}], got {self.hold_after_s!r}")
        rate = np.asarray(self.rate, float).reshape(-1)
        if rate.shape != (self.p,) or np.any(~(rate > 0)):
            raise ValueError(f"rate: expected {self.p} values > 0 (inf for none), got {self.rate!r}")
        object.__setattr__(self, "rate", rate)


class Supervisor:
    """State of the supervision of one controller (see the module docstring)."""

    def __init__(self, config: SupervisorConfig):
        self.config = config
        self._received: Dict[str, int] = {}        # topic → receive time [ns] of the newest accepted message
        self._stamps: Dict[str, int] = {}          # topic → its stamp [ns]
        self.publishers: Dict[str, int] = {}       # topic → publisher count last seen
        self._sequence: Dict[str, int] = {}        # topic → publication sequence number of its newest message
        self._writer_switch: Dict[str, int] = {}   # topic → receive time [ns] of its last broken sequence
        self.running = False                       # the law ran on the previous fresh tick
        self.last_command: Optional[np.ndarray] = None
        self._ramping = False

    # -- per message ----------------------------------------------------------------------------
    def check_values(self, values: Iterable[float]) -> Optional[Rejection]:
        """A rejection for non-finite values or values beyond ``limit``; None if plausible."""
        values = [float(x) for x in values]
        if not all(math.isfinite(x) for x in values):
            return "non_finite", ""
        if any(abs(x) > self.config.limit for x in values):
            return "out_of_range", f"a value exceeds measurement_limit {self.config.limit:g}"
        return None

    @staticmethod
    def check_source(got: Tuple[str, ...], expected: Tuple[str, ...], what: Tuple[str, ...]) -> Optional[Rejection]:
        """A rejection when the frame ids ``got`` differ from ``expected`` (named by ``what``)."""
        wrong = [f"{w} {g!r} (expected {e!r})" for g, e, w in zip(got, expected, what) if g != e]
        if wrong:
            return "wrong_frame", "not the configured source: " + ", ".join(wrong)
        return None

    def check_stamp(self, topic: str, sec: int, nanosec: int, now_ns: int) -> Optional[Rejection]:
        """A rejection for a malformed, unstamped, implausibly old/new or non-increasing stamp."""
        c = self.config
        if nanosec >= NS_PER_S or nanosec < 0 or sec < 0:
            return "bad_stamp", "malformed stamp: nanosec ≥ 1e9 or negative seconds"
        stamp = int(sec) * NS_PER_S + int(nanosec)
        if stamp == 0 and not c.zero_stamp_ok:
            return "unstamped", "all-zero stamp (an unstamped message)"
        if c.stamp_age_check:
            ahead = (stamp - now_ns) * 1e-9
            if ahead > c.timeout_s:
                return "bad_stamp", (f"stamp {ahead:+.1f} s ahead of the clock (in the future; limit "
                                     f"±{c.timeout_s:g} s)")
            if ahead < -c.timeout_s:
                return "bad_stamp", (f"stamp {ahead:+.1f} s behind the clock (in the past; limit "
                                     f"±{c.timeout_s:g} s)")
        last = self._stamps.get(topic)
        if last is not None and (stamp < last or (stamp == last and not c.allow_repeated_stamp)):
            return "stamp_not_increasing", (f"stamp {(stamp - last) * 1e-9:+.3f} s after the previous accepted "
                                            "one (stamps must move forward)")
        return None

    def accept(self, topic: str, receive_ns: int, stamp_ns: int, sequence=None) -> None:
        """Record an accepted message of ``topic`` (received at ``receive_ns``, stamped ``stamp_ns``, with the
        publication sequence number ``sequence``, if numbered).
        """
        self._received[topic] = int(receive_ns)
        self._stamps[topic] = int(stamp_ns)
        if sequence:
            self._sequence[topic] = int(sequence)

    def check_sequence(self, topic: str, sequence, receive_ns: int) -> Optional[Rejection]:
        """A rejection (``second_writer``) when the publication sequence number ``sequence`` of a message of
        ``topic`` is not above that of the topic's last accepted message (:meth:`accept` records it), unless
        that one is older than ``second_writer_hold_s`` (a restarted source); None (or 0: the middleware does
        not number its messages) passes.
        """
        if not sequence:
            return None
        last = self._sequence.get(topic)
        if last is None or int(sequence) > last:
            return None
        if receive_ns - self._received.get(topic, receive_ns) > self.config.second_writer_hold_s * NS_PER_S:
            return None            # the last accepted publisher has gone quiet: a restart counts afresh
        self._writer_switch[topic] = int(receive_ns)
        return "second_writer", (f"publication sequence number {int(sequence)} at or below the last accepted "
                                 f"one's, {last}: a second publisher on the topic")

    def note_publishers(self, topic: str, count: int) -> None:
        """Record the publisher count of ``topic`` (see :attr:`contested`)."""
        self.publishers[topic] = int(count)

    @property
    def contested(self) -> Tuple[str, ...]:
        """Measurement topics with more than one publisher."""
        return tuple(t for t in self.watched() if self.publishers.get(t, 0) > 1)

    def interleaved(self, now_ns: int) -> Tuple[str, ...]:
        """Measurement topics whose publication sequence broke within ``second_writer_hold_s`` of ``now_ns``."""
        hold_ns = self.config.second_writer_hold_s * NS_PER_S
        return tuple(t for t in self.watched() if t in self._writer_switch
                     and now_ns - self._writer_switch[t] <= hold_ns)

    def contention(self, now_ns: int) -> Dict[str, str]:
        """Contested measurement topics → why (publisher count, broken publication sequence)."""
        out = {t: f"{self.publishers[t]} publishers" for t in self.contested}
        for t in self.interleaved(now_ns):
            out[t] = (out[t] + ", " if t in out else "") + "broken publication sequence"
        return out

    def watched(self) -> Tuple[str, ...]:
        """The topics supervised now: every required one, and the optional ones that have delivered (in ``order``)."""
        c = self.config
        order = c.order or tuple(c.topics) + tuple(c.optional_topics)
        return tuple(t for t in order if t in c.topics or t in self._received)

    # -- per tick ---------------------------------------------------------------------------------
    def ages(self, now_ns: int) -> Dict[str, float]:
        """Age [s] of each watched topic's newest accepted message (inf: none yet)."""
        return {t: (now_ns - self._received[t]) * 1e-9 if t in self._received else math.inf
                for t in self.watched()}

    def mode(self, now_ns: int) -> str:
        """WAITING, FRESH, HOLD or STALE (see the module docstring)."""
        c = self.config
        if any(t not in self._received for t in c.topics):
            return WAITING
        oldest = max(self.ages(now_ns).values())
        if oldest > c.timeout_s or (c.exclusive_source and (self.contested or self.interleaved(now_ns))):
            return STALE
        if oldest > c.hold_after_s:
            return HOLD
        return FRESH

    def diagnostics(self, now_ns: int, mode: str, rejects: Dict[str, int], steps: int):
        """Two statuses, (name, level, message, values): ``measurement sources`` and ``control loop``.

        ``rejects``: counts by ``"topic: reason"`` (those of the measurement topics are reported).
        Sources: ERROR with more than one publisher on a measurement topic, WARN after rejections, else
        OK. Loop: OK fresh, WARN waiting or hold, ERROR stale.
        """
        contested = self.contention(now_ns)
        source_rejects = {k: n for k, n in sorted(rejects.items()) if k.split(": ")[0] in self.watched()}
        level = LEVEL_ERROR if contested else (LEVEL_WARN if source_rejects else LEVEL_OK)
        if contested:
            message = (f"more than one publisher on {', '.join(contested)} ("
                       + "; ".join(f"{t}: {why}" for t, why in contested.items()) + ")")
            message += ("; commanding neutral until one remains" if self.config.exclusive_source
                        else "; accepted (multiple_publishers: warn)")
        else:
            message = "rejected measurements (see values)" if source_rejects else "one source per topic"
        values = {f"{t} publishers": self.publishers.get(t, 0) for t in self.watched()}
        values.update({f"rejected {k}": n for k, n in source_rejects.items()})
        loop_level = {FRESH: LEVEL_OK, HOLD: LEVEL_WARN, WAITING: LEVEL_WARN}.get(mode, LEVEL_ERROR)
        loop_values = {"mode": mode, "steps": steps}
        loop_values.update({f"{t} age [s]": f"{a:.3f}" for t, a in self.ages(now_ns).items()})
        return [("measurement sources", level, message, values), ("control loop", loop_level, mode, loop_values)]

    def neutral(self) -> np.ndarray:
        """The neutral command (zeros); the law stops, so the next fresh step restarts the reference."""
        self.running = False
        return self.record(np.zeros(self.config.p))

    def held(self) -> np.ndarray:
        """The command to hold while the measurements pause (the last one; neutral if none yet).

        The law's first command after the pause is rate-limited from the held one (as after a stale
        spell): the state moved on while the law stood still.
        """
        if self.last_command is None:
            return self.neutral()
        self._ramping = bool(np.all(np.isfinite(self.config.rate)))
        return self.last_command.copy()

    def begin_step(self) -> bool:
        """Called before a law step; True when the reference model must restart from the measured state."""
        if self.running:
            return False
        self.running = True
        self._ramping = self.last_command is not None and bool(np.all(np.isfinite(self.config.rate)))
        return True

    def shape(self, u_law) -> np.ndarray:
        """The command for the law's ``u_law``: rate-limited from the last command while ramping back."""
        u_law = np.asarray(u_law, float)
        if self._ramping and self.last_command is not None:
            step = self.config.rate * self.config.h
            u = self.last_command + np.clip(u_law - self.last_command, -step, step)
            self._ramping = bool(np.any(np.abs(u_law - u) > 0))
            return u
        return u_law

    def record(self, u_c) -> np.ndarray:
        """Remember ``u_c`` as the last command published; returns it."""
        self.last_command = np.array(u_c, float)
        return self.last_command.copy()
