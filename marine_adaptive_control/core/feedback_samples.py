"""T̂'s update (22)/(36) on the raw thruster feedback at its own sampling instants (held, slow feedback).

With a held feedback (a 20 Hz thrust telemetry read by a 100 Hz controller) the law does not see the
measured u: the runner advances the held sample to the read instant along the actuator model
(:func:`~.estimation.align_to_now`, u ← u + τ(u_c − u)/T̂) and the actuator observer predicts it with T̂
(:class:`~.estimation.ActuatorObserver`). Both are built with the *estimate* T̂, so the actuator state
the law's ũ is formed from carries an error

    û − u ≈ c (T/T̂ − 1) u̇,        c ≈ τ̄ + h(1 − L)/L   (mean sample age τ̄; observer gain L)

while the information (22)/(36) feeds on is the true error's ũ ≈ (T̂ − T) u̇_d / K_u (the quasi-steady
state of T ũ̇ = (T̂ − T) u̇_d − c − K_u ũ). The two have opposite signs, and with x = T̂/T the update
sees ũ ∝ (x − 1)(T/K_u − c/x): it drives T̂ toward T only where x > c K_u/T. For c K_u/T > 1 (BlueROV2,
20 Hz feedback at 100 Hz: c ≈ 0.029 s measured, c K_u/T ≈ 1.2) T̂ = T is an unstable equilibrium, the
stable one sits at x = c K_u/T, and any push below T (noise) runs T̂ to its lower bound
(docs/notes/bluerov2-heavy.md, "Typical sensors": measured noise-free, T̂(0) = 0.5 T → T_min by 60 s).

:class:`SampleInstantAdaptation` forms the time-constant update from the raw sample instead:

    ũ_s = u_meas(t_s) − (u_d − ℓu̇_d)(t_s),     r_s = r(t_s),    T̂̇ = −α F[ũ_s] F[r_s]

with t_s the sample's own instant (its age subtracted), u_d and the regressor r (u̇_d or its
desired-trajectory form, :func:`~.estimation.desired_compensation_rates`) as the law had them at that
sample, and F a first-order low-pass (τ) of each factor, held between samples. No model of the
actuator enters ũ_s (no T̂), and the sample's noise is independent of u_d(t_s) and r(t_s) (both are
computed before or without it), so the product is unbiased: its mean is the true error's. The
command itself still uses the aligned, observed û (it needs the current state).

Numpy only; the sensor suite is duck-typed (``ages(t)``, ``read(t, η, v, v̇, u)``).
"""

from __future__ import annotations

import numpy as np


class SampleInstantAdaptation:
    """The T̂ rate from raw feedback samples (module doc). One per run; shapes (p,).

    Args:
        sensors: the sensor suite the run reads (``ages(t)["u"]``: age of the feedback sample a reader at t
            sees; ``read(t, ...)[3]``: its raw value).
        h: the controller's sample time [s]; n, p: DOF and actuator counts (the read's dummy truth).
        tau: τ [s] of the low-pass F of both factors (0: none).
        history: how many controller samples of (u_d − ℓu̇_d, r) are kept (≥ the feedback's age / h).
        regressor: optional t → r (p,) used instead of the law's r, e.g. the rate N ż(t) of a known
            excitation alone (:class:`~.null_space_dither.DitheredLaw`): a lock-in on it passes what of ũ
            moves at its frequency and rejects the slow errors the vehicle loop puts into ũ (the coupling
            Bᵀ J⁻ᵀ s, the estimated state's drift), whose correlation with the reference's u̇_d biases T̂.
    """

    def __init__(self, sensors, h: float, n: int, p: int, tau: float = 3.0, history: int = 64, regressor=None):
        self.sensors = sensors
        self.regressor = regressor
        self.h = float(h)
        self.beta = 1.0 if tau <= 0.0 else -np.expm1(-self.h / tau)
        self._zeros = (np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(p))
        self._size = int(history)
        self._target = np.zeros((self._size, p))
        self._r = np.zeros((self._size, p))
        self.k = 0                     # controller samples taken
        self._last = None              # index (controller sample) of the newest feedback sample used
        self.u_tilde = None            # ũ_s, r_s of the newest sample
        self.r = None
        self._fu = None                # F[ũ_s], F[r_s]
        self._fr = None

    def rates(self, u, out, r, alpha):
        """(T̂̇ (p,), its regressor (p,)) at the current sample, after storing this sample's target and r.

        ``u``: the actuator state the law used (its ũ = u − (u_d − ℓu̇_d)); ``out``: the law's output;
        ``r``: the law's T̂ regressor; ``alpha``: α (p,).
        """
        k, t = self.k, self.k * self.h
        slot = k % self._size
        self._target[slot] = np.asarray(u, float) - out.u_tilde      # u_d − ℓu̇_d as the law formed it
        self._r[slot] = r if self.regressor is None else self.regressor(t)
        age = float(np.max(self.sensors.ages(t)["u"]))
        ks = k - int(round(age / self.h))                             # the feedback sample's own instant
        if ks != self._last and 0 <= k - ks < self._size and ks >= 0:
            u_raw = self.sensors.read(t, *self._zeros)[3]
            self.u_tilde = u_raw - self._target[ks % self._size]
            self.r = self._r[ks % self._size].copy()
            self._last = ks
        self.k += 1
        if self.u_tilde is None:
            return np.zeros_like(alpha), np.asarray(r, float)
        b = self.beta
        self._fu = self.u_tilde.copy() if self._fu is None else self._fu + b * (self.u_tilde - self._fu)
        self._fr = self.r.copy() if self._fr is None else self._fr + b * (self.r - self._fr)
        return -np.asarray(alpha) * self._fu * self._fr, self._fr
