"""N sensor suites of one profile, sampled together: the batch form of :class:`.sensors.SensorSuite`.

Each of the N runs of a batch has its own noise seed; every run's channels (rates, σ, bias, delay) and the
reader's averaging window are those of one template :class:`~.sensors.SensorSuite`. The measured quantities
are the scalar vehicles' (k = 1 component each), held as (N,) arrays.

**Run i measures what its suite alone measures, bit for bit**, because every number is computed as
:class:`~.sensors.SensorSuite` computes it:

* sample j of channel q of run i is ``(x + bias) + σ z`` with z the j-th draw of
  ``default_rng([seed_i, index of q, block]).standard_normal((BLOCK, 1))`` (the suite's blocks, generated
  here for all N runs when a block is first needed); a channel with σ = 0 adds ``0·z = ±0`` alone, which
  leaves every value unchanged, so no draws are made for it;
* which samples a read at t sees, the instants the plant must be sampled at and the samples' ages are
  the template's own methods (:meth:`~.sensors.SensorSuite.needed_instants`, ``_window``,
  :meth:`~.sensors.SensorSuite.ages`): they depend on the channels and t only, not on the runs (so do the
  template's sensor dropouts, ``marine_sim.faults``: every run of a batch loses the same samples);
* the mean over a window of w samples is ``numpy.mean`` over the (N, w) rows, which sums each row as the
  suite's ``numpy.mean`` over the (w, 1) stack sums its column (checked for w = 2…20 in
  ``test/test_batch_sensors.py``).

Numpy only; imports nothing of the controller package.
"""

from __future__ import annotations

import numpy as np

from .sensors import BLOCK, QUANTITIES, SensorError, SensorSuite, _vec

#: Samples kept per channel behind the newest (as :meth:`.sensors.SensorSuite.sample`).
HELD_BACK = 64


class BatchSensorSuite:
    """The sensor suites of N runs: the template's channels, run i's noise from ``seeds[i]``.

    Args:
        template: a :class:`~.sensors.SensorSuite` (its channels and ``average_s``; its seed is not used).
        seeds: (N,) integer noise seeds, one per run.

    Raises :class:`~.sensors.SensorError` for a channel the batch does not take: a noisy or biased channel
    sampled on read (``rate_hz=None``; no shipped profile has one) or a vector-valued σ or bias.
    """

    def __init__(self, template: SensorSuite, seeds):
        if not isinstance(template, SensorSuite):
            raise SensorError(f"a batch sensor suite takes a SensorSuite template, not {type(template).__name__}")
        self.template = template
        self.channels = template.channels
        self.average_s = template.average_s
        self.name = template.name
        self.seeds = [int(s) for s in np.asarray(seeds).reshape(-1)]
        self.N = len(self.seeds)
        if self.N < 1:
            raise SensorError("a batch sensor suite needs at least one run")
        self._bias, self._sigma = {}, {}
        for q, ch in self.channels.items():
            sigma, bias = _vec(ch.sigma, q), _vec(ch.bias, q)
            if sigma.size != 1 or bias.size != 1:
                raise SensorError(f"{q}: the batch sensors take one σ and one bias per channel (scalar vehicles)")
            if ch.rate_hz is None and (sigma[0] or bias[0]):
                raise SensorError(f"{q}: a noisy channel sampled on read is not batched")
            self._sigma[q] = np.asarray(ch.sigma, float)      # as SensorSuite.sample: np.asarray(ch.sigma)
            self._bias[q] = np.asarray(ch.bias, float)
        self._index = {q: QUANTITIES.index(q) for q in self.channels}
        self.reset()

    def reset(self):
        """Forget every taken sample."""
        self._held = {q: {} for q in self.channels}
        self._block = {q: (-1, None) for q in self.channels}

    # -- the template's timing -----------------------------------------------------------------
    def measures(self, quantity: str) -> bool:
        return quantity in self.channels

    def needed_instants(self, t0, t1, reads):
        """:meth:`.sensors.SensorSuite.needed_instants` (the same instants for every run)."""
        return self.template.needed_instants(t0, t1, reads)

    def ages(self, t):
        """:meth:`.sensors.SensorSuite.ages` (the same ages for every run)."""
        return self.template.ages(t)

    def window_ages(self, t):
        """:meth:`.sensors.SensorSuite.window_ages` (the same ages for every run)."""
        return self.template.window_ages(t)

    # -- sampling ------------------------------------------------------------------------------
    def _noise(self, q, i):
        """(N,) standard-normal draws of sample i of channel q: column i of each run's block."""
        b, Z = self._block[q]
        if i // BLOCK != b:
            b = i // BLOCK
            Z = np.stack([np.random.default_rng([s, self._index[q], b]).standard_normal((BLOCK, 1))[:, 0]
                          for s in self.seeds], axis=1)               # (BLOCK, N): row i − b·BLOCK is sample i
            self._block[q] = (b, Z)
        return Z[i - b * BLOCK]

    def sample(self, quantity, i, value):
        """Take sample i of ``quantity`` from the true values (N,) at its instant; returns the (N,) measurement."""
        x = np.asarray(value, float)
        y = x + self._bias[quantity]
        if np.any(self._sigma[quantity]):
            y = y + self._sigma[quantity] * self._noise(quantity, max(i, 0))
        if i >= 0:
            held = self._held[quantity]
            held[i] = y
            for old in [j for j in held if j < i - HELD_BACK]:
                del held[old]
        return y

    def read(self, t, eta, v, v_dot, u):
        """(η, v, v̇ or None, u or None), each (N,): what each run's reader sees at t (see the module doc)."""
        truth = {"eta": eta, "v": v, "v_dot": v_dot, "u": u}
        out = {}
        for q in QUANTITIES:
            ch = self.channels.get(q)
            if ch is None:
                out[q] = None
            elif ch.rate_hz is None:                       # noise-free and unbiased (checked at construction)
                out[q] = np.array(truth[q], float)
            else:
                held = self._held[q]
                w = self.template._window(ch, t)
                for i in w:
                    if i not in held:
                        raise SensorError(f"{q}: sample {i} (t = {ch.instant(i):.4f} s) was not taken before "
                                          f"reading at t = {t:.4f} s; call sample() at needed_instants()")
                out[q] = held[w[0]].copy() if len(w) == 1 else np.mean(np.stack([held[i] for i in w], axis=1),
                                                                        axis=1)
        return out["eta"], out["v"], out["v_dot"], out["u"]
