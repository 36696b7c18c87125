"""Checking a live gain change without building a controller.

:func:`check` builds only the :class:`~.core.laws.Gains` of the new settings (the list-length and
sign rules of :func:`~.examples.make_controller`); nothing else is constructed (no reference model,
no law, no controller).
"""

from __future__ import annotations

import numpy as np

from .core.laws import Gains
from .core.vehicles import make_vehicle
from .examples import _per
from .settings import RunSettings, SettingsError


def controller_gains(settings: RunSettings) -> Gains:
    """The :class:`Gains` the controller uses for ``settings`` (raises ValueError for bad ones)."""
    veh = make_vehicle(settings.vehicle)
    n, p, q = veh.n, veh.p, veh.regressor.q
    g = settings.gains
    return Gains.make(n, p, q, np.diag(_per(g.k, n, "gains.k")), np.diag(_per(g.k_u, p, "gains.k_u")),
                      np.diag(_per(g.gamma, q, "gains.gamma")), _per(g.alpha, p, "gains.alpha"), g.lam)


def check(settings: RunSettings) -> Gains:
    """The gains of ``settings``.

    Raises:
        SettingsError: the gains are malformed (the reason).
    """
    try:
        return controller_gains(settings)
    except ValueError as exc:
        raise SettingsError(str(exc)) from None
