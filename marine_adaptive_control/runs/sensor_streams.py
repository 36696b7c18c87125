"""Sensor samples as message streams: the stamps a simulator gives them, the read a controller makes.

The offline runner reads a :class:`marine_sim.sensors.SensorSuite` directly; over ROS the simulator
publishes every sample of each sensor at its own instant (stamp = the sampling instant) and the
controller reads the streams the way the suite's reader does (docs/guides/sensors.md): at a control time t
with sample time h, the mean of the samples stamped in (t − h, t] (at least the newest one), and
their mean age, which :func:`~..core.estimation.align_to_now` removes. The arithmetic is the suite's
(the same mean, the same sum of instants), so in lockstep the controller node sees the offline
runner's numbers.

Stamps are integer nanoseconds: sample i of a channel at ``rate_hz`` is stamped
``round(i · 10⁹ / rate_hz)``; for rates whose period is a whole number of nanoseconds (8, 10, 20,
50, 100 Hz, ...) ``stamp / 10⁹`` is then exactly the suite's instant ``i / rate_hz`` (both are the
correctly rounded value of the same rational number).

Numpy only (no ROS, no ``marine_sim``: channels are duck-typed, ``rate_hz`` and ``index_at(t)``).
"""

from __future__ import annotations

from collections import deque

import numpy as np

NS_PER_S = 1_000_000_000
#: Samples kept per quantity (a window needs at most rate · h of them; 100 Hz at 1 Hz is 100).
KEEP = 256


def sample_stamp_ns(channel, i: int) -> int:
    """Stamp [ns] of sample i of a channel (its sampling instant)."""
    return int(round(i * 1e9 / channel.rate_hz))


def expected_stamp_ns(channel, t: float) -> int:
    """Stamp [ns] of the newest sample a reader at t [s] sees (lockstep: wait until it has arrived)."""
    return sample_stamp_ns(channel, channel.index_at(t))


class SampleWindows:
    """The recent samples of each measured quantity and the windowed read of a controller at 1/h.

    Args:
        h_ns: the controller's sample time [ns] (the averaging window).
    """

    def __init__(self, h_ns: int):
        self.h_ns = int(h_ns)
        self._buf = {}          # quantity → deque of (stamp_ns, value (k,))

    def add(self, quantity: str, stamp_ns: int, value) -> None:
        """Record a sample; a sample with the newest stamp again (a lockstep resend) replaces it."""
        buf = self._buf.setdefault(quantity, deque(maxlen=KEEP))
        item = (int(stamp_ns), np.array(value, float).reshape(-1))
        if buf and buf[-1][0] == item[0]:
            buf[-1] = item
        elif not buf or buf[-1][0] < item[0]:
            buf.append(item)

    def has(self, quantity: str) -> bool:
        return bool(self._buf.get(quantity))

    def newest_stamp(self, quantity: str):
        buf = self._buf.get(quantity)
        return buf[-1][0] if buf else None

    def window_ages(self, quantity: str, t_ns: int, t_s: float):
        """The ages [s] (w,) of the samples :meth:`read` averages at t (None if there is none): t_s minus
        each stamp, as ``SensorSuite.window_ages`` (for :func:`~..core.estimation.align_to_now`'s ``windows``).
        """
        seen = [x for x in self._buf.get(quantity, ()) if x[0] <= t_ns]
        window = [x for x in seen if x[0] > t_ns - self.h_ns] or seen[-1:]
        return np.array([max(0.0, t_s - st / 1e9) for st, _ in window]) if window else None

    def read(self, quantity: str, t_ns: int, t_s: float):
        """(value or None, age [s]) a reader at t sees: the mean of the samples stamped in (t − h, t],
        else the newest one stamped at or before t (None if there is none); age = t_s − their mean
        instant (≥ 0). ``t_s`` is t in the caller's float seconds (the runner's k·h in lockstep).
        """
        seen = [x for x in self._buf.get(quantity, ()) if x[0] <= t_ns]
        window = [x for x in seen if x[0] > t_ns - self.h_ns] or seen[-1:]
        if not window:
            return None, 0.0
        value = window[0][1].copy() if len(window) == 1 else np.mean([v for _, v in window], axis=0)
        age = max(0.0, t_s - sum(st / 1e9 for st, _ in window) / len(window))
        return value, age
