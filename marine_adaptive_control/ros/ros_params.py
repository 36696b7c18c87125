"""RunSettings as ROS 2 parameters: declared with descriptors, read back validated, checked on set.

Every field of :class:`~..runs.settings.RunSettings` becomes one parameter with the dotted name of
:func:`~..runs.settings.parameter_table` (``gains.k_u``, ``reference.omega``, ``true_values.m``). Its
:class:`~rcl_interfaces.msg.ParameterDescriptor` carries

* ``description``: the field's description with its unit in brackets;
* ``floating_point_range`` / ``integer_range`` for scalars whose two bounds are finite (ROS has no
  half-open ranges; a one-sided bound is written into ``additional_constraints`` instead, as are the
  bounds of list parameters, whose every element is checked on set);
* ``additional_constraints``: choices, bounds and the list-length rules;
* ``read_only``: everything a node cannot apply while running (the vehicle, the mode, the sample rate,
  ...). Each node names the prefixes it *can* apply live (``live=("gains.",)``).

The per-vehicle maps (``true_values``, ``initial_estimates``) are declared name by name from the
vehicle chosen by the ``vehicle`` parameter (declared first, so a ``--params-file`` override of it
decides which names exist), with the example defaults (true values of the paper; initial estimates
at half the true value).

Values come from ``--ros-args --params-file config/<example>.yaml -p name:=value`` through rclpy's
parameter overrides (the node must be created with ``automatically_declare_parameters_from_overrides
=False``, the default). The values read back are validated once by :func:`~..runs.settings.from_mapping`
(plus a node-specific ``check``); a bad value in a file stops the node with the
:class:`~..runs.settings.SettingsError` message. Later ``ros2 param set`` calls go through the same
validation in an ``on_set_parameters`` callback and are refused with that message as the reason.

Overrides that name no declared parameter are reported in one warning (the shipped config files
are ``/**`` files shared by all nodes, so a node sees the others' parameters too).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Iterable, Optional

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

from ..runs.settings import RunSettings, SettingsError, from_mapping, parameter_table
from ..runs.vehicle_settings import default_settings, length_rule, resolve, truth_problems, truth_ranges
from ..vehicles import get as get_vehicle

#: The per-vehicle maps, declared name by name from the chosen vehicle.
PER_VEHICLE_MAPS = ("true_values", "initial_estimates")


def _finite(x) -> bool:
    return x is not None and math.isfinite(x)


def describe(name, value, description, unit="", rng=(None, None), choices=None, read_only=True,
             extra_constraints="") -> ParameterDescriptor:
    """The descriptor of one parameter (see the module docstring)."""
    lo, hi = rng if rng is not None else (None, None)
    text = description + (f" [{unit}]" if unit else "")
    constraints = []
    d = ParameterDescriptor(name=name, description=text, read_only=bool(read_only))
    scalar_number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if scalar_number and _finite(lo) and _finite(hi):
        if isinstance(value, int):
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    else:
        what = "each element" if isinstance(value, (list, tuple)) else "value"
        if lo is not None:
            constraints.append(f"{what} >= {lo:g}")
        if hi is not None:
            constraints.append(f"{what} <= {hi:g}")
    if choices:
        constraints.append("one of: " + ", ".join(choices))
    if extra_constraints:
        constraints.append(extra_constraints)
    d.additional_constraints = "; ".join(constraints)
    return d


def unflatten(flat: dict) -> dict:
    """``{"gains.k": [1.0], "vehicle": "x"}`` → ``{"gains": {"k": [1.0]}, "vehicle": "x"}``."""
    out: dict = {}
    for name, value in flat.items():
        parts = name.split(".")
        d = out
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = value
    return out


def _python_value(value):
    """A parameter value as the settings expect it (lists for arrays)."""
    if isinstance(value, (str, bool, int, float)):
        return value
    return [float(x) for x in value]


def _map_description(field_name: str) -> str:
    return next(f.metadata["description"] for f in dataclasses.fields(RunSettings) if f.name == field_name)


def _is_live(name: str, live: Iterable[str]) -> bool:
    return any(name == p or (p.endswith(".") and name.startswith(p)) for p in live)


class SettingsParameters:
    """Declares the RunSettings parameters on ``node`` and keeps :attr:`settings` up to date.

    Args:
        node: the rclpy node (created with ``automatically_declare_parameters_from_overrides=False``).
        live: names or prefixes (ending in ``.``) that may change at run time; all others are read-only.
        check: optional ``check(settings)`` raising ``ValueError`` for settings this node cannot use
            (e.g. ``assembly.make_controller``); called at start-up and on every set, after the
            settings have been resolved for their vehicle (:func:`~..runs.vehicle_settings.resolve`: list
            lengths, gains, limits, bounds), which every node gets without asking.
        on_change: optional ``on_change(settings, changed_names)`` called after a successful set.

    Raises:
        SettingsError: a value from the command line or a parameter file is invalid.
    """

    def __init__(self, node, live: Iterable[str] = (), check: Optional[Callable] = None,
                 on_change: Optional[Callable] = None):
        self.node = node
        self.live = tuple(live)
        self.check = check
        self.on_change = on_change
        self.names: list = []
        self._pending = None
        self.vehicle = None     # the registry entry, once the vehicle parameter is read
        self._resolved_candidate = None
        vehicle = self._declare("vehicle", "rov_surge", *self._meta("vehicle"))
        try:
            veh = get_vehicle(vehicle)
        except ValueError as exc:
            raise SettingsError(f"vehicle: {exc}") from None
        self.vehicle = veh
        base = default_settings(vehicle)
        # The true values first: the initial estimates default to half of them.
        truth = dict(veh.true_values)
        unit = {k: "s" for k in veh.time_constant_names}   # θ is in the example's (normalised) units
        ranges = truth_ranges(veh)     # physical: positive inertias, non-negative damping, bounded T
        declared_truth = {k: self._declare(f"true_values.{k}", float(v), f"{_map_description('true_values')}: {k}",
                                           unit.get(k, ""), (None, None), None,
                                           f"value in {ranges[k].text()}") for k, v in truth.items()}
        problems = truth_problems(veh, declared_truth)
        if problems:
            raise SettingsError("; ".join(problems))
        init_defaults = {k: 0.5 * declared_truth[k] for k in veh.estimate_names}
        for k, v in init_defaults.items():
            self._declare(f"initial_estimates.{k}", float(v), f"{_map_description('initial_estimates')}: {k}",
                          unit.get(k, ""), (None, None), None)
        for name, value, desc, unit, rng, choices in parameter_table(base):
            if name == "vehicle" or name.split(".")[0] in PER_VEHICLE_MAPS:
                continue
            self._declare(name, value, desc, unit, rng, choices)
        self.settings = self._build(self.current_flat())
        #: The settings resolved for the vehicle (:class:`~..runs.vehicle_settings.VehicleSettings`), kept in
        #: step with :attr:`settings`.
        self.resolved = self._resolved_candidate
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._on_post_set)

    # -- declaration --------------------------------------------------------------------------
    @staticmethod
    def _meta(name):
        for row in parameter_table(RunSettings()):
            if row[0] == name:
                return row[2], row[3], row[4], row[5]
        raise KeyError(name)

    def _declare(self, name, default, description, unit, rng, choices, constraint=""):
        desc = describe(name, default, description, unit, rng, choices,
                        read_only=not _is_live(name, self.live),
                        extra_constraints=constraint or (length_rule(self.vehicle, name) if self.vehicle else ""))
        try:
            param = self.node.declare_parameter(name, default, desc)
        except InvalidParameterTypeException as exc:
            kind = type(default).__name__ if not isinstance(default, list) else "list of floating-point numbers"
            raise SettingsError(f"{name}: expected a {kind} (write floating-point values with a decimal "
                                f"point, e.g. 2.0): {exc}") from None
        except InvalidParameterValueException as exc:
            raise SettingsError(f"{name}: {exc}") from None
        self.names.append(name)
        return _python_value(param.value)

    def current_flat(self) -> dict:
        """Every declared settings parameter's current value, by dotted name."""
        return {name: _python_value(self.node.get_parameter(name).value) for name in self.names}

    def unknown_overrides(self) -> list:
        """Overrides (from ``--params-file`` / ``-p``) that name no parameter of this node."""
        overrides = getattr(self.node, "_parameter_overrides", {}) or {}
        return sorted(n for n in overrides if not self.node.has_parameter(n))

    # -- validation -----------------------------------------------------------------------------
    def _build(self, flat: dict) -> RunSettings:
        settings = from_mapping(unflatten(flat))
        problems = truth_problems(self.vehicle, dict(settings.true_values))
        if problems:
            raise SettingsError("; ".join(problems))
        resolved = resolve(settings)    # list lengths against the vehicle's names, gains, limits, bounds
        if self.check is not None:
            try:
                self.check(settings)
            except SettingsError:
                raise
            except ValueError as exc:
                raise SettingsError(str(exc)) from None
        self._resolved_candidate = resolved
        return settings

    def _on_set(self, params) -> SetParametersResult:
        ours = [p for p in params if p.name in self.names]
        if not ours:
            return SetParametersResult(successful=True)
        flat = self.current_flat()
        for p in ours:
            flat[p.name] = _python_value(p.value)
        try:
            settings = self._build(flat)
        except (SettingsError, ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending = (settings, self._resolved_candidate, [p.name for p in ours])
        return SetParametersResult(successful=True)

    def _on_post_set(self, params):
        if self._pending is None:
            return
        settings, resolved, names = self._pending
        self._pending = None
        self.settings, self.resolved = settings, resolved
        if self.on_change is not None:
            self.on_change(settings, names)


def declare_extra(node, name, default, description, unit="", lo=None, hi=None, read_only=True, choices=None):
    """Declare one node-specific parameter (not a RunSettings field) with a descriptor; returns its value."""
    desc = describe(name, default, description, unit, (lo, hi), choices, read_only=read_only)
    try:
        value = node.declare_parameter(name, default, desc).value
    except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
        raise SettingsError(f"{name}: {exc}") from None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if (lo is not None and value < lo) or (hi is not None and value > hi) or value != value:
            raise SettingsError(f"{name}: {value!r} is outside [{lo}, {hi}]")
    if choices and value not in choices:
        raise SettingsError(f"{name}: {value!r} is not one of {list(choices)}")
    return value
