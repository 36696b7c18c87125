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

**Parts of a quantity.** A 6-DOF vehicle's η is measured by several sensors at their own rates (a
USBL fix of x, y; a pressure sensor's depth z; an AHRS's attitude), its v by others (a DVL's u, v,
w; the IMU's gyro p, q, r). A channel with ``components`` measures only those entries of its
quantity's vector; the suite then holds several channels for that quantity, keyed
``"eta[0,1]"`` etc. (:attr:`Channel.key`; a whole-quantity channel keeps the key ``"eta"``). Their
components must not overlap, and a read needs them to cover the whole vector: a read composes the
parts (each part's newest sample or window mean), and :meth:`SensorSuite.ages` gives one age per
component for such a quantity. Only v̇ may be measured in part (:data:`PARTIAL_QUANTITIES`: an
accelerometer gives the linear half; the other components read NaN, which the controller fills with
its own estimate, ``marine_adaptive_control.core.estimation.fill_unmeasured``; docs/guides/sensors.md).

Profiles (:data:`PROFILES`, sources in docs/guides/sensors.md): per vehicle ``ideal`` (the paper: every
quantity, every controller sample, no noise), ``typical`` and ``harsh`` (3× the typical σ and bias).

Numpy and the vehicles' data (:mod:`marine_vehicle_data`) only; nothing of ``marine_adaptive_control`` is
imported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from marine_vehicle_data import ALL as VEHICLE_DATA

from .faults import NO_FAULTS, FaultError, FaultSchedule

QUANTITIES = ("eta", "v", "v_dot", "u")
#: Quantities a suite may measure in part: the components no channel measures read as NaN, which the
#: controller fills with its own estimate (an accelerometer gives the linear half of a 6-DOF v̇ only).
PARTIAL_QUANTITIES = ("v_dot",)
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
        components: indices of the quantity's vector this sensor measures (σ and bias: scalar or one per
            listed component); ``None``: the whole vector.
    """

    quantity: str
    rate_hz: float | None = None
    sigma: object = 0.0
    bias: object = 0.0
    delay_s: float = 0.0
    source: str = ""
    components: tuple | None = None

    def __post_init__(self):
        if self.quantity not in QUANTITIES:
            raise SensorError(f"unknown quantity {self.quantity!r}; choose one of {QUANTITIES}")
        if self.components is not None:
            comps = tuple(self.components)
            if not comps or any(isinstance(c, bool) or not isinstance(c, int) or c < 0 for c in comps) \
                    or len(set(comps)) != len(comps):
                raise SensorError(f"{self.quantity}: components must be distinct indices ≥ 0, got {self.components!r}")
            if self.rate_hz is None:
                raise SensorError(f"{self.quantity}{list(comps)}: a part of a quantity needs a rate_hz")
            object.__setattr__(self, "components", comps)
        if self.rate_hz is not None and not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise SensorError(f"{self.quantity}: rate_hz must be > 0 (or None), got {self.rate_hz!r}")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise SensorError(f"{self.quantity}: delay_s must be ≥ 0, got {self.delay_s!r}")
        if np.any(_vec(self.sigma, f"{self.quantity}.sigma") < 0):
            raise SensorError(f"{self.quantity}: sigma must be ≥ 0, got {self.sigma!r}")
        _vec(self.bias, f"{self.quantity}.bias")

    @property
    def key(self) -> str:
        """The suite's key of this channel: the quantity, or ``"eta[0,1]"`` for a part of it."""
        return self.quantity if self.components is None else f"{self.quantity}[{','.join(map(str, self.components))}]"

    def select(self, value) -> np.ndarray:
        """The entries of the quantity's value (k,) this channel measures."""
        x = np.asarray(value, dtype=float).reshape(-1)
        return x if self.components is None else x[list(self.components)]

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
        faults: a :class:`marine_sim.faults.FaultSchedule` (None: none); its ``sensor_dropout`` events name a
            channel key or a quantity (all its channels). A sample whose instant falls in a dropout is lost: a
            reader keeps seeing the newest sample before it (its age grows) until samples arrive again.
    """

    def __init__(self, channels, seed: int = 0, name: str = "custom", average_s: float = 0.0, faults=None):
        self.channels = {}                     # key (the quantity, or "eta[0,1]" for a part) → Channel
        self.parts = {}                        # quantity measured in parts → its channel keys
        for ch in channels:
            same = [c for c in self.channels.values() if c.quantity == ch.quantity]
            if any(c.components is None or ch.components is None or set(c.components) & set(ch.components)
                   for c in same):
                raise SensorError(f"two channels measure {ch.key!r}" if ch.key in self.channels else
                                  f"the channels of {ch.quantity!r} overlap: {[c.key for c in same]} and {ch.key!r}")
            self.channels[ch.key] = ch
            if ch.components is not None:
                self.parts.setdefault(ch.quantity, []).append(ch.key)
        self.seed = int(seed)
        self.name = name
        self.average_s = float(average_s)
        if not (math.isfinite(self.average_s) and self.average_s >= 0):
            raise SensorError(f"average_s must be ≥ 0, got {average_s!r}")
        # noise stream of each channel: its quantity's index (a whole channel: as before parts existed),
        # then one of its own per part
        self._index = {key: QUANTITIES.index(ch.quantity) if ch.components is None else
                       len(QUANTITIES) + j for j, (key, ch) in enumerate(self.channels.items())}
        self.faults = NO_FAULTS if faults is None else faults
        if not isinstance(self.faults, FaultSchedule):
            raise SensorError(f"faults: expected a FaultSchedule, got {faults!r}")
        try:
            self.faults.check_sensors(self.channels, {k: ch.quantity for k, ch in self.channels.items()})
        except FaultError as exc:
            raise SensorError(str(exc)) from None
        self._dropouts = {k: d for k, ch in self.channels.items() if (d := self.faults.dropouts(k, ch.quantity))}
        for k in self._dropouts:
            if self.channels[k].rate_hz is None:
                raise SensorError(f"sensor_dropout: {k!r} is sampled on read (ideal); a dropout needs a sensor "
                                  "with a rate (a typical or harsh profile)")
        self.reset()

    def reset(self):
        """Forget every taken sample (a new run with the same seed repeats the same noise)."""
        self._state = {q: _State() for q in self.channels}

    # -- description ---------------------------------------------------------------------------
    def measures(self, quantity: str) -> bool:
        return quantity in self.channels or quantity in self.parts

    @property
    def ideal(self) -> bool:
        """True when every quantity is measured noise-free, unbiased, undelayed at every read."""
        return all(q in self.channels for q in QUANTITIES) and all(
            ch.rate_hz is None and ch.delay_s == 0 and not np.any(_vec(ch.sigma, "")) and not np.any(_vec(ch.bias, ""))
            for ch in self.channels.values())

    def covariance(self, quantity: str, k: int) -> np.ndarray:
        """Diagonal covariance (k, k) of a measured quantity's noise, σ² (the bias is not included)."""
        if quantity in self.parts:
            s = np.full(k, np.nan)
            for key in self.parts[quantity]:
                ch = self.channels[key]
                s[list(ch.components)] = np.broadcast_to(_vec(ch.sigma, key), (len(ch.components),))
            if np.isnan(s).any():
                raise SensorError(f"{quantity!r}: components {np.flatnonzero(np.isnan(s)).tolist()} of {k} "
                                  "are measured by no channel")
            return np.diag(s * s)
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
        """Take sample i of channel ``quantity`` (a key of :attr:`channels`) from the true value (k,) of its
        quantity at its instant; returns the measurement (of the channel's components).
        """
        ch = self.channels[quantity]
        x = ch.select(value) if ch.components is not None else np.asarray(value, dtype=float)
        y = x + np.asarray(ch.bias, float) + np.asarray(ch.sigma, float) * self._noise(quantity, max(i, 0), x.size)
        if i >= 0:
            held = self._state[quantity].held
            held[i] = y
            for old in [j for j in held if j < i - 64]:     # keep what a delayed reader may still need
                del held[old]
        return y

    def needed_instants(self, t0: float, t1: float, reads) -> list:
        """Sample instants s in (t0, t1] whose samples are seen at some read time in ``reads``.

        Returns sorted ``(s, {key: index})``; the caller evaluates the plant at s and calls
        :meth:`sample` for each key with the value of its channel's ``quantity``. Channels with
        ``rate_hz=None`` are sampled in :meth:`read`.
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
        lost = self._dropouts.get(ch.key)
        if lost is None:
            return range(min(lo, hi), hi + 1)
        return _surviving(ch, min(lo, hi), hi, lost)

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
        for q, keys in self.parts.items():   # one age per component (k,) of a quantity measured in parts
            k = 1 + max(c for key in keys for c in self.channels[key].components)
            age = np.zeros(k)
            for key in keys:
                age[list(self.channels[key].components)] = out.pop(key)
            out[q] = age
        return out

    def window_ages(self, t: float) -> dict:
        """Quantity → ages [s] (w,) at time t of each sample a reader averages (:meth:`ages` is their mean),
        for the whole-quantity channels with a rate (a channel sampled on read, or a part of a quantity, is
        left out). A consumer that knows how the quantity moved between those instants aligns the mean
        exactly (``marine_adaptive_control.core.estimation.align_to_now``'s ``windows``).
        """
        return {q: np.array([max(0.0, t - ch.instant(i)) for i in self._window(ch, t)])
                for q, ch in self.channels.items() if ch.rate_hz is not None and ch.components is None}

    def read(self, t: float, eta, v, v_dot, u):
        """The measurements a reader sees at time t: (η, v, v̇ or None, u or None).

        ``eta, v, v_dot, u`` are the true values at t (used only by channels sampled on read).
        A quantity without a channel is ``None``.
        """
        truth = {"eta": eta, "v": v, "v_dot": v_dot, "u": u}
        out = {}
        for q in QUANTITIES:
            ch = self.channels.get(q)
            if q in self.parts:
                out[q] = self._read_parts(q, t, np.asarray(truth[q], float).size)
            elif ch is None:
                out[q] = None
            elif ch.rate_hz is None:
                out[q] = self.sample(q, -1, truth[q]) if (np.any(_vec(ch.sigma, q)) or np.any(_vec(ch.bias, q))) \
                    else np.array(truth[q], float)
            else:
                out[q] = self._held_value(q, ch, t)
        return out["eta"], out["v"], out["v_dot"], out["u"]

    def _held_value(self, key, ch, t):
        """The newest sample (or window mean) of channel ``key`` a reader at t sees."""
        held = self._state[key].held
        w = self._window(ch, t)
        for i in w:
            if i not in held:
                raise SensorError(f"{key}: sample {i} (t = {ch.instant(i):.4f} s) was not taken before "
                                  f"reading at t = {t:.4f} s; call sample() at needed_instants()")
        return held[w[0]].copy() if len(w) == 1 else np.mean([held[i] for i in w], axis=0)

    def _read_parts(self, q, t, k):
        """A quantity measured in parts, composed (k,): each component from the channel measuring it."""
        y = np.full(k, np.nan)
        for key in self.parts[q]:
            ch = self.channels[key]
            if max(ch.components) >= k:
                raise SensorError(f"{key}: component {max(ch.components)} of a {q} of {k} entries")
            y[list(ch.components)] = self._held_value(key, ch, t)
        if np.isnan(y).any() and q not in PARTIAL_QUANTITIES:
            raise SensorError(f"{q}: components {np.flatnonzero(np.isnan(y)).tolist()} of {k} are measured "
                              "by no channel (a quantity is measured whole or not at all)")
        return y


def _surviving(ch, lo, hi, lost) -> list:
    """The indices in [lo, hi] of samples not lost in a dropout ``lost`` ((start, end) intervals), at least the
    newest surviving one at or before hi (sample 0 when every earlier one is lost: a reader sees sample 0 before
    any has arrived).
    """
    def is_lost(i):
        s = ch.instant(i)
        return any(a - _EPS <= s < b - _EPS for a, b in lost)

    while hi > 0 and is_lost(hi):
        start = min(a for a, b in lost if a - _EPS <= ch.instant(hi) < b - _EPS)
        hi = min(hi - 1, math.ceil((start - _EPS) * ch.rate_hz) - 1)   # the newest sample before that dropout
    hi = max(hi, 0)
    window = [i for i in range(min(lo, hi), hi + 1) if not is_lost(i)]
    return window or [hi]


# -- profiles -----------------------------------------------------------------------------------
#: Profile data per vehicle, read from each vehicle's own data (``marine_vehicle_data.<vehicle>``, its
#: ``DATA.typical_sensors``): quantity → (rate_hz, σ, bias, source), or a list of (components, rate_hz, σ, bias,
#: source) for a quantity measured in parts (6 DOF). ``typical`` figures are sourced in docs/guides/sensors.md;
#: ``harsh`` is ``typical`` with σ and bias × HARSH_FACTOR; ``ideal`` is the paper.
TYPICAL = {name: data.typical_sensors for name, data in VEHICLE_DATA.items() if data.typical_sensors is not None}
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
    chans = []
    for q, spec in TYPICAL[vehicle].items():
        if isinstance(spec, list):   # measured in parts: (components, rate, σ, bias, source) each
            chans += [Channel(q, rate, sigma, bias, 0.0, src, components=comps)
                      for comps, rate, sigma, bias, src in spec]
        else:
            rate, sigma, bias, src = spec
            chans.append(Channel(q, rate, sigma, bias, 0.0, src))
    return [c.scaled(HARSH_FACTOR) for c in chans] if name == "harsh" else chans


def make_suite(vehicle: str, name: str = "ideal", seed: int = 0, faults=None) -> SensorSuite:
    """A :class:`SensorSuite` for a named profile (``faults``: its dropouts, :class:`SensorSuite`)."""
    return SensorSuite(profile_channels(vehicle, name), seed=seed, name=name, faults=faults)
