"""A change detector that brings a decayed adaptation gain back when the data say the vehicle changed.

The real-sensor estimator's decreasing gain (:class:`~.protection.GainDecay`) multiplies Γ in (21)/(35) and α in
(22)/(36) by γ(t_a), a function of the adaptation time t_a alone: once decayed it stays decayed, and after a step
of the vehicle's parameters the estimates follow at γ_min of their first speed (docs/notes/faults.md, "The
mechanism"). The detector watches what the data push the estimates to do, the *drive*

    δ_k = (θ̂_{k+1} − θ̂_k) / (h γ_k |θ̂_k|),

the sample's update of (21)/(35) at full gain, relative to the estimate [1/s]: the regressor-weighted prediction
error Φᵀ(error) the law integrates, normalised by the gain and the estimate's size. Converged, δ is zero-mean
noise; after a parameter step it keeps one sign. Two exponential means of δ per component, over ``short_s``
and ``long_s``, separate the two: the detector fires when, for some component,

    |δ̄_short| > ``threshold``   and   |δ̄_short| > ``ratio`` · |δ̄_long|,

i.e. the estimate is being pushed persistently (over ``short_s``) and more than it was over the longer past —
which a first convergence, whose drive decays, does not do. It is armed only once the gain has decayed to
``arm_gain`` (before that the gain is still nearly whole, and a first convergence may still be under way). When
it fires, the estimator restarts the decay (t_a = 0: γ = 1 in (21)/(35), (22)/(36)), the actuator identifier's
variance of ln T̂ returns to its prior, and both means start again at 0.

Numpy only; the same function serves the single-run controller and the batch core (elementwise, so each run of a
batch computes its own numbers as it does alone).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import GainError

#: Smallest |θ̂| the drive is taken relative to (a θ̂ at 0 would make it infinite).
DRIVE_SCALE_FLOOR = 1e-6


@dataclass(frozen=True)
class ChangeDetector:
    """The detector's settings (module doc): the two means' time constants [s], the drive threshold [1/s], the
    ratio of the short mean to the long one, and the gain γ below which it is armed (1: as soon as γ decays).
    """

    def armed(self, gain) -> np.ndarray:
        """Whether the detector is armed at the sample's gain γ (a float, or (N,)): γ < 1 and γ ≤ ``arm_gain``."""
        gain = np.asarray(gain, float)
        return (gain < 1.0) & (gain <= self.arm_gain)

    short_s: float
    long_s: float
    threshold: float
    ratio: float
    arm_gain: float = 1.0

    def __post_init__(self):
        if isinstance(self.arm_gain, bool) or not isinstance(self.arm_gain, (int, float)) \
                or not 0.0 < self.arm_gain <= 1.0:
            raise GainError(f"change_detector.arm_gain must be in (0, 1], got {self.arm_gain!r}")
        object.__setattr__(self, "arm_gain", float(self.arm_gain))
        for name in ("short_s", "long_s", "threshold", "ratio"):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not np.isfinite(x) or x <= 0:
                raise GainError(f"change_detector.{name} must be finite and > 0, got {x!r}")
            object.__setattr__(self, name, float(x))
        if self.long_s <= self.short_s:
            raise GainError(f"change_detector.long_s ({self.long_s:g} s) must exceed short_s ({self.short_s:g} s)")

    @staticmethod
    def start(shape):
        """The two means (short, long) at the start: zeros of the estimates' shape."""
        return np.zeros(shape), np.zeros(shape)

    def step(self, means, theta_before, theta_next, h, gain, armed):
        """One sample: ``(means, fired)``. ``theta_before``, ``theta_next``: θ̂ before and after the sample ((q,), or
        (N, q) for a batch); ``gain``: γ of the sample (a float, or (N,)); ``armed``: a bool, or (N,).
        """
        short, long_ = means
        gain = np.asarray(gain, float)
        if gain.ndim:
            gain = gain[:, None]
        drive = (theta_next - theta_before) / (h * gain * np.maximum(np.abs(theta_before), DRIVE_SCALE_FLOOR))
        short = short + (h / self.short_s) * (drive - short)
        long_ = long_ + (h / self.long_s) * (drive - long_)
        a = np.abs(short)
        fired = np.asarray(armed) & ((a > self.threshold) & (a > self.ratio * np.abs(long_))).any(axis=-1)
        return (short, long_), fired
