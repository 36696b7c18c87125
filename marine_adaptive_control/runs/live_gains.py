"""Checking a (live) gain change against the sampled loop's stability bound, without building a controller.

``ros2 param set /controller gains.k_u "[20.0]"`` must be refused when the new gains would make the
10 Hz loop unstable. :func:`check` resolves the new settings (:func:`~.vehicle_settings.resolve`:
list lengths, gains, bounds) and asks
:func:`~..core.stability.gain_violations` (docs/theory/sampled-hold.md) for every reason they are not
acceptable at the sample time h:

* **K_u**: the sampled actuator loop over the time-constant box [T_min, T_max] of the estimates
  (``adaptation.T_min`` / ``T_max``), with or without the hold correction (``hold_compensation``);
* **K** (hold correction): the feed-forward loop of the hold correction, h λ_max(K)/M_min < 1/2;
* **Γ**: the one-sample non-overshoot bound, with |Φ| over the reference's envelope
  (``reference.rate_limit``, its second-derivative bound, and in velocity mode the set-point range
  ``reference.lower`` / ``upper``; with an infinite set-point bound in velocity mode there is no
  envelope and Γ is not checked);

  both with the smallest inertia M_min the estimates can take: M at the projection box's lower bounds
  ``adaptation.theta_min`` (:func:`smallest_inertia`);
* α is not checked (the bound needs |u̇_d|max, which no setting states).

No reference model, law or controller is constructed.
"""

from __future__ import annotations

import numpy as np

from ..core.laws import Gains
from ..core.reference import ACCEL_BOUND_FACTOR_ZETA1
from ..core.stability import gain_violations, regressor_envelope
from ..vehicles import make_vehicle
from .settings import RunSettings, SettingsError
from .vehicle_settings import VehicleSettings, resolve


def controller_gains(settings) -> Gains:
    """The :class:`Gains` the controller uses for ``settings`` (raises SettingsError for bad ones)."""
    return resolve(settings).gains


def _inertia(regressor, theta) -> np.ndarray:
    """M (n, n) of θ: column i is Φ(eᵢ, 0, 0, 0) θ (the v̇ part of the regressor)."""
    n = regressor.n
    zero = np.zeros(n)
    return np.column_stack([regressor.phi(np.eye(n)[i], zero, zero, zero) @ theta for i in range(n)])


def smallest_inertia(settings) -> np.ndarray:
    """The inertia the bound assumes: M at the projection box's lower bounds θ_min (``adaptation.theta_min``).

    Where that M is not a finite, symmetric positive-definite matrix (a box corner that is no
    vehicle, e.g. an unbounded or negative coupling term of the 3-DOF vessel), M of the initial
    estimates θ̂₀ is used instead (the designer's nominal model).
    """
    r = resolve(settings)
    veh = make_vehicle(r.settings.vehicle)
    theta_min = np.asarray(r.per["adaptation.theta_min"], float)
    if np.all(np.isfinite(theta_min)):
        M = _inertia(veh.regressor, theta_min)
        if np.allclose(M, M.T) and np.min(np.linalg.eigvalsh(0.5 * (M + M.T))) > 0:
            return M
    return _inertia(veh.regressor, np.array(r.initial_vectors()[0], float))


def _envelope(res: VehicleSettings, veh):
    r = res.settings.reference
    n = veh.n
    rate = np.asarray(res.per["reference.rate_limit"], float)
    omega, zeta = np.broadcast_to(np.asarray(r.omega, float), (n,)), np.broadcast_to(np.asarray(r.zeta, float), (n,))
    accel = np.where(zeta == 1.0, ACCEL_BOUND_FACTOR_ZETA1, 1.0) * omega * rate    # ReferenceModel.bounds()
    try:
        return regressor_envelope(veh.regressor, res.settings.mode, rate, accel, res.per["reference.lower"],
                                  res.per["reference.upper"])
    except ValueError:
        return None          # no finite set-point range: no envelope (see the module docstring)


def violations(settings, gains: Gains) -> list:
    """The stability bound's reasons against ``gains`` for ``settings`` (empty: acceptable)."""
    res = resolve(settings)
    veh = make_vehicle(res.settings.vehicle)
    envelope = _envelope(res, veh)
    kw = {"inertia_min": smallest_inertia(res)}
    if envelope is not None:
        kw["regressor_max"] = envelope
    return gain_violations(gains, res.sample_time, np.asarray(res.per["adaptation.T_min"], float),
                           np.asarray(res.per["adaptation.T_max"], float),
                           hold_correction=bool(res.settings.hold_compensation), **kw)


def check(settings: RunSettings, strict: bool = True) -> Gains:
    """The gains of ``settings`` if they are well-formed and (``strict``) the sampled loop is stable with them.

    The controller checks its start-up settings with ``strict=False`` (the configuration is the
    designer's; it warns about :func:`violations` instead) and every live change with ``strict=True``.

    Raises:
        SettingsError: the gains are malformed, or (``strict``) every reason the stability bound gives.
    """
    try:
        gains = controller_gains(settings)
    except SettingsError:
        raise
    except ValueError as exc:
        raise SettingsError(str(exc)) from None
    if strict:
        reasons = violations(settings, gains)
        if reasons:
            raise SettingsError("refused by the sampled loop's stability bound: " + "; ".join(reasons))
    return gains
