"""Sensor models: each measured quantity sampled at its own rate, with white noise, a bias and a delay.

A :class:`Channel` measures one quantity of the plant's measurement tuple ``(η, v, v̇, u)``
(``"eta"``, ``"v"``, ``"v_dot"``, ``"u"``, each shape (k,)) as a real sensor does:

* it samples at instants ``s_i = i / rate_hz`` (i = 0, 1, …);
* sample i is ``y_i = x(s_i) + bias + σ w_i`` with ``w_i`` standard normal, white in i and across
  channels;
* a reader at time t sees the newest sample with ``s_i + delay_s ≤ t`` and holds it until the next
  one arrives (sample-and-hold); before the first sample has arrived it sees sample 0. With the
  suite's ``average_s`` > 0 it sees the mean of the samples arrived in the last ``average_s``.

Noise is drawn per sample index from the suite's seed (blocks of :data:`BLOCK` draws seeded with
``(seed, channel index, block)``), so the value of sample i is the same whichever samples a caller
takes: the offline runner (which takes only the samples a controller reads) and a node publishing
every sample report identical measurements for one seed.

A :class:`SensorSuite` holds one channel per measured quantity. A quantity without a channel is not
measured: ``read`` returns ``None`` for it (e.g. the ship has no yaw-acceleration sensor); the
consumer must then obtain it otherwise (``marine_adaptive_control.core.estimation``).
``covariance(quantity)`` gives the diagonal σ² matrix for message covariance fields.

Profiles (:data:`PROFILES`, sources in docs/sensors.md): per vehicle ``ideal`` (the paper: every
quantity, every controller sample, no noise), ``typical`` and ``harsh`` (3× the typical σ and bias).

Numpy only; nothing of ``marine_adaptive_control`` is imported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

QUANTITIES = ("eta", "v", "v_dot", "u")
BLOCK = 1024                 #: noise draws generated at once per channel
_EPS = 1e-9                  #: tolerance [s] when comparing instants (floating-point rates)


class SensorError(ValueError):
    """A sensor specification or profile that cannot be used."""


def _vec(x, name):
    a = np.atleast_1d(np.asarray(x, dtype=float)).reshape(-1)
    if not np.all(np.isfinite(a)):
        raise SensorError(f"{name}: must be finite, got {a.tolist()}")
    return a


@dataclass(frozen=True)
class Channel:
    """One sensor.

    Attributes:
        quantity: which measurement: ``"eta"``, ``"v"``, ``"v_dot"`` or ``"u"``.
        rate_hz: sample rate > 0 [Hz]; ``None`` samples whenever read (the paper's ideal sensor).
        sigma: white-noise standard deviation per sample (scalar or one per component), ≥ 0.
        bias: constant offset added to every sample (scalar or per component).
        delay_s: transport delay ≥ 0 [s] between sampling and availability.
        source: where the figures come from (sensor class and datasheet figure), for reports.
    """

    quantity: str
    rate_hz: float | None = None
    sigma: object = 0.0
    bias: object = 0.0
    delay_s: float = 0.0
    source: str = ""

    def __post_init__(self):
        if self.quantity not in QUANTITIES:
            raise SensorError(f"unknown quantity {self.quantity!r}; choose one of {QUANTITIES}")
        if self.rate_hz is not None and not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise SensorError(f"{self.quantity}: rate_hz must be > 0 (or None), got {self.rate_hz!r}")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise SensorError(f"{self.quantity}: delay_s must be ≥ 0, got {self.delay_s!r}")
        if np.any(_vec(self.sigma, f"{self.quantity}.sigma") < 0):
            raise SensorError(f"{self.quantity}: sigma must be ≥ 0, got {self.sigma!r}")
        _vec(self.bias, f"{self.quantity}.bias")

    @property
    def period(self) -> float | None:
        return None if self.rate_hz is None else 1.0 / self.rate_hz

    def index_at(self, t: float) -> int:
        """Index of the sample a reader sees at time t (newest with s_i + delay ≤ t; 0 before any)."""
        if self.rate_hz is None:
            return -1
        return max(0, math.floor((t - self.delay_s) * self.rate_hz + _EPS))

    def instant(self, i: int) -> float:
        return i / self.rate_hz

    def scaled(self, factor: float) -> Channel:
        """The same sensor with σ and bias multiplied by ``factor``."""
        return replace(self, sigma=np.multiply(self.sigma, factor).tolist(),
                       bias=np.multiply(self.bias, factor).tolist())


@dataclass
class _State:
    block: int = -1
    draws: np.ndarray | None = None
    held: dict = field(default_factory=dict)    # sample index → measured value


class SensorSuite:
    """A set of channels with one seed.

    Args:
        channels: iterable of :class:`Channel`, at most one per quantity.
        seed: integer seed of the noise (reproducible; independent streams per channel).
        name: profile name, for reports.
        average_s: the reader's averaging window [s]: a read returns the mean of the samples that
            arrived in (t − average_s, t] (at least the newest one), as a controller at rate 1/h that
            uses every sample of a faster sensor does with average_s = h (σ/√N for N samples; mean age
            reported by :meth:`ages`). 0: the newest sample only.
    """

    def __init__(self, channels, seed: int = 0, name: str = "custom", average_s: float = 0.0):
        self.channels = {}
        for ch in channels:
            if ch.quantity in self.channels:
                raise SensorError(f"two channels measure {ch.quantity!r}")
            self.channels[ch.quantity] = ch
        self.seed = int(seed)
        self.name = name
        self.average_s = float(average_s)
        if not (math.isfinite(self.average_s) and self.average_s >= 0):
            raise SensorError(f"average_s must be ≥ 0, got {average_s!r}")
        self._index = {q: QUANTITIES.index(q) for q in self.channels}
        self.reset()

    def reset(self):
        """Forget every taken sample (a new run with the same seed repeats the same noise)."""
        self._state = {q: _State() for q in self.channels}

    # -- description ---------------------------------------------------------------------------
    def measures(self, quantity: str) -> bool:
        return quantity in self.channels

    @property
    def ideal(self) -> bool:
        """True when every quantity is measured noise-free, unbiased, undelayed at every read."""
        return all(q in self.channels for q in QUANTITIES) and all(
            ch.rate_hz is None and ch.delay_s == 0 and not np.any(_vec(ch.sigma, "")) and not np.any(_vec(ch.bias, ""))
            for ch in self.channels.values())

    def covariance(self, quantity: str, k: int) -> np.ndarray:
        """Diagonal covariance (k, k) of a measured quantity's noise, σ² (the bias is not included)."""
        ch = self.channels.get(quantity)
        if ch is None:
            raise SensorError(f"{quantity!r} is not measured by this suite")
        s = np.broadcast_to(_vec(ch.sigma, quantity), (k,))
        return np.diag(s * s)

    # -- sampling ------------------------------------------------------------------------------
    def _noise(self, q: str, i: int, k: int) -> np.ndarray:
        """Standard-normal draws (k,) of sample i of channel q (random access by sample index)."""
        st = self._state[q]
        rows = BLOCK // max(1, k)
        b = i // rows
        if b != st.block:
            rng = np.random.default_rng([self.seed, self._index[q], b])
            st.draws, st.block = rng.standard_normal((rows, k)), b
        return st.draws[i - b * rows]

    def sample(self, quantity: str, i: int, value) -> np.ndarray:
        """Take sample i of ``quantity`` from the true value at its instant; returns the measurement."""
        ch = self.channels[quantity]
        x = np.asarray(value, dtype=float)
        y = x + np.asarray(ch.bias, float) + np.asarray(ch.sigma, float) * self._noise(quantity, max(i, 0), x.size)
        if i >= 0:
            held = self._state[quantity].held
            held[i] = y
            for old in [j for j in held if j < i - 64]:     # keep what a delayed reader may still need
                del held[old]
        return y

    def needed_instants(self, t0: float, t1: float, reads) -> list:
        """Sample instants s in (t0, t1] whose samples are seen at some read time in ``reads``.

        Returns sorted ``(s, [quantities])``; the caller evaluates the plant at s and calls
        :meth:`sample` for each quantity. Channels with ``rate_hz=None`` are sampled in :meth:`read`.
        """
        due = {}
        for q, ch in self.channels.items():
            if ch.rate_hz is None:
                continue
            for tr in reads:
                for i in self._window(ch, tr):
                    s = ch.instant(i)
                    if t0 + _EPS < s <= t1 + _EPS:
                        due.setdefault(round(s, 9), {})[q] = i
        return [(s, due[s]) for s in sorted(due)]

    def _window(self, ch, t) -> range:
        """Indices of the samples a reader at t averages: those arrived in (t − average_s, t], at least
        the newest.
        """
        hi = ch.index_at(t)
        lo = ch.index_at(t - self.average_s) + 1 if self.average_s > 0 and t - self.average_s >= ch.delay_s else hi
        return range(min(lo, hi), hi + 1)

    def ages(self, t: float) -> dict:
        """Quantity → age [s] at time t of the sample a reader sees (t − its sampling instant; 0 when
        sampled on read). A consumer aligns the held samples to t with it (delay and hold).
        """
        out = {}
        for q, ch in self.channels.items():
            if ch.rate_hz is None:
                out[q] = 0.0
            else:
                w = self._window(ch, t)
                out[q] = max(0.0, t - sum(ch.instant(i) for i in w) / len(w))
        return out

    def read(self, t: float, eta, v, v_dot, u):
        """The measurements a reader sees at time t: (η, v, v̇ or None, u or None).

        ``eta, v, v_dot, u`` are the true values at t (used only by channels sampled on read).
        A quantity without a channel is ``None``.
        """
        truth = {"eta": eta, "v": v, "v_dot": v_dot, "u": u}
        out = {}
        for q in QUANTITIES:
            ch = self.channels.get(q)
            if ch is None:
                out[q] = None
            elif ch.rate_hz is None:
                out[q] = self.sample(q, -1, truth[q]) if (np.any(_vec(ch.sigma, q)) or np.any(_vec(ch.bias, q))) \
                    else np.array(truth[q], float)
            else:
                held = self._state[q].held
                w = self._window(ch, t)
                for i in w:
                    if i not in held:
                        raise SensorError(f"{q}: sample {i} (t = {ch.instant(i):.4f} s) was not taken before "
                                          f"reading at t = {t:.4f} s; call sample() at needed_instants()")
                out[q] = held[w[0]].copy() if len(w) == 1 else np.mean([held[i] for i in w], axis=0)
        return out["eta"], out["v"], out["v_dot"], out["u"]


# -- profiles -----------------------------------------------------------------------------------
#: Profile data per vehicle: quantity → (rate_hz, σ, bias, source). ``typical`` figures are sourced
#: in docs/sensors.md; ``harsh`` is ``typical`` with σ and bias × HARSH_FACTOR; ``ideal`` is the paper.
TYPICAL = {
    "rov_surge": {
        "eta": (8.0, 0.0, 0.0, "DVL-integrated position at 8 Hz; not used by the velocity-mode law"),
        "v": (8.0, 0.01, 0.0, "DVL surge velocity: single-ping noise 0.5-1 cm/s at 5-8 Hz"),
        "v_dot": (100.0, 0.05, 0.0, "MEMS IMU linear acceleration: noise 0.02-0.05 m/s^2 at 100 Hz"),
        "u": (20.0, 0.02, 0.0, "thruster RPM feedback: ~1 % of range at 10-50 Hz"),
    },
    "nomoto_ship": {
        "eta": (10.0, 0.005, 0.0, "gyrocompass / GNSS compass heading: 0.1-1 deg at 1-10 Hz"),
        "v": (50.0, 0.002, 0.0005, "MEMS IMU yaw rate: 0.001-0.005 rad/s per sample, bias 0.0005 rad/s"),
        "u": (20.0, 0.002, 0.0, "rudder angle feedback: ~1 % of range at 10-50 Hz"),
    },
}
HARSH_FACTOR = 3.0
PROFILE_NAMES = ("ideal", "typical", "harsh")


def profile_channels(vehicle: str, name: str) -> list:
    """The channels of profile ``name`` for ``vehicle`` (a clear error for an unknown one)."""
    if name not in PROFILE_NAMES:
        raise SensorError(f"unknown sensor profile {name!r}; choose one of {PROFILE_NAMES}")
    if name == "ideal":
        return [Channel(q, source="ideal: the paper's exact, continuous measurement") for q in QUANTITIES]
    if vehicle not in TYPICAL:
        raise SensorError(f"no {name!r} sensor profile for vehicle {vehicle!r}; profiles exist for "
                          f"{sorted(TYPICAL)} (use 'ideal')")
    chans = [Channel(q, rate, sigma, bias, 0.0, src) for q, (rate, sigma, bias, src) in TYPICAL[vehicle].items()]
    return [c.scaled(HARSH_FACTOR) for c in chans] if name == "harsh" else chans


def make_suite(vehicle: str, name: str = "ideal", seed: int = 0) -> SensorSuite:
    """A :class:`SensorSuite` for a named profile."""
    return SensorSuite(profile_channels(vehicle, name), seed=seed, name=name)
