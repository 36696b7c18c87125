"""Damping forms of the scalar kinds as registry keys: ``rov_surge:linear``, ``nomoto_ship:linear_quadratic+bias``.

A scalar kind's regressor (:class:`~..core.regressors.ScalarDampingRegressor`) covers linear, quadratic or both
damping terms and an optional constant bias b (current, trim, payload); the form is part of the vehicle key, so
that every entry point (settings, plant, controller, ROS parameters, estimates topic, log report) that looks the
vehicle up gets the same form and the same parameter names (m, d1 / d, d0, b). The key is
``<kind>:<damping>[+bias]``; the kind's own form is its plain key (``rov_surge`` ≡ ``rov_surge:quadratic``,
``nomoto_ship`` ≡ ``nomoto_ship:linear``). The batch core implements the plain keys only (``campaign`` and
``tune`` refuse the others).
"""

from __future__ import annotations

import dataclasses

from ..core.regressors import ScalarDampingRegressor
from .vehicle import Vehicle

#: Default true value and projection box of each term a form adds (normalised units, like the examples').
TERM_DEFAULTS = {"d1": (1.0, 0.01, 100.0), "d": (1.0, 0.01, 100.0), "d0": (1.0, 0.01, 100.0),
                 "b": (0.0, -100.0, 100.0)}


def has_forms(vehicle: Vehicle) -> bool:
    """True for a kind whose regressor takes a damping form (a :class:`ScalarDampingRegressor`)."""
    return isinstance(vehicle.spec().regressor, ScalarDampingRegressor)


def form_key(vehicle: Vehicle, damping: str, bias: bool) -> str:
    """The registry key of a kind's damping form (the plain key for its own form)."""
    reg = _regressor_class(vehicle)(damping, bias)
    return vehicle.name if reg.default_form else f"{vehicle.name}:{damping}{'+bias' if bias else ''}"


def _regressor_class(vehicle):
    if not has_forms(vehicle):
        raise ValueError(f"{vehicle.name}: its regressor takes no damping form")
    return type(vehicle.spec().regressor)


def formed(base: Vehicle, damping: str, bias: bool) -> Vehicle:
    """``base`` (a scalar kind's registry entry) with the regressor form (damping, bias): parameter names, default
    true values and projection box follow the form; the plant is the kind's with the form's terms.
    """
    cls = _regressor_class(base)
    reg = cls(damping, bias)
    key = form_key(base, damping, bias)
    if key == base.name:
        return base
    names = reg.names
    old = base.data.parameter_names
    lim = base.limits

    def per(vals, j):
        return vals[0] if len(vals) == 1 else vals[j]

    def term(name, field):
        if damping == "linear_quadratic" and field == "theta_min" and name in ("d", "d1", "d0"):
            return 0.0     # either damping term may vanish when both are modelled (true values ≥ 0)
        if name in old:
            return per(getattr(lim, field), old.index(name))
        return TERM_DEFAULTS[name][{"theta_min": 1, "theta_max": 2}[field]]

    truth = {k: (base.true_values[k] if k in base.true_values else TERM_DEFAULTS[k][0]) for k in names}
    truth.update({k: base.true_values[k] for k in base.time_constant_names})
    data = dataclasses.replace(base.data, name=key, parameter_names=names, true_values=truth)
    limits = dataclasses.replace(lim, theta_min=tuple(term(k, "theta_min") for k in names),
                                 theta_max=tuple(term(k, "theta_max") for k in names))
    base_spec = base.spec()

    def spec():
        return dataclasses.replace(base_spec, name=key, regressor=cls(damping, bias))

    def plant(values, **kw):
        return base.plant(values, **kw)

    return dataclasses.replace(base, data=data, spec=spec, plant=plant, limits=limits,
                               description=f"{base.description}, {damping} damping{' and a bias' if bias else ''}",
                               datasheet_estimates=None)
