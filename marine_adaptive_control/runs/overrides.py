"""Command-line overrides of a settings mapping: ``NAME=VALUE`` number pairs and ``--set DOTTED=VALUE`` items.

The one implementation behind ``reproduce``, ``campaign``, ``identify`` and the BlueROV2 example's
``--true`` / ``--initial`` / ``--set`` options; a malformed item is a :class:`~.settings.SettingsError`
naming the flag.
"""

from __future__ import annotations

import argparse

import yaml

from marine_sim.faults import SPEC_SYNTAX, FaultError, parse_fault

from .settings import SettingsError, split_fault_specs

#: The help text of a ``--fault`` option (``reproduce``, ``campaign``).
FAULT_HELP = (f"schedule a fault on the simulated vehicle or its sensors (repeatable): {SPEC_SYNTAX}; added to the "
              "settings' faults.schedule (docs/guides/faults.md)")


def fault_spec(text: str) -> str:
    """An argparse ``type`` for ``--fault``: the spec parsed once (a bad one exits 2 naming what is wrong) and
    returned in its normal form (:meth:`marine_sim.faults.FaultEvent.spec`).
    """
    try:
        return parse_fault(text).spec()
    except FaultError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def apply_faults(mapping, specs) -> None:
    """Add the ``--fault`` specs to ``mapping["faults"]["schedule"]`` (after the file's own faults)."""
    if not specs:
        return
    group = mapping.setdefault("faults", {})
    if not isinstance(group, dict):
        raise SettingsError("faults: expected a group of settings (faults.schedule)")
    group["schedule"] = "; ".join(split_fault_specs(str(group.get("schedule", ""))) + list(specs))


def parse_pairs(items, flag):
    """``["m=2", "d=0.5"]`` → ``{"m": 2.0, "d": 0.5}`` (names stripped); ``None`` or ``[]`` → ``{}``."""
    out = {}
    for item in items or []:
        key, sep, val = item.partition("=")
        if not sep or not key:
            raise SettingsError(f"{flag}: expected NAME=VALUE, got {item!r}")
        try:
            out[key.strip()] = float(val)
        except ValueError:
            raise SettingsError(f"{flag} {key}: {val!r} is not a number") from None
    return out


def set_dotted(mapping, dotted, raw):
    """Set ``mapping[a][b]...[z]`` for ``dotted`` = ``"a.b...z"`` to ``raw`` read as YAML (groups created)."""
    keys = dotted.split(".")
    node = mapping
    for k in keys[:-1]:
        node = node.setdefault(k, {})
        if not isinstance(node, dict):
            raise SettingsError(f"--set {dotted}: {k} is not a group")
    node[keys[-1]] = yaml.safe_load(raw)


#: The set-point source's settings: a program replaces the schedule, a schedule replaces the program.
SCHEDULE_KEYS = ("schedule_times", "schedule_values", "repeat_period")


def apply_sets(mapping, items):
    """Apply ``--set DOTTED=VALUE`` items to ``mapping`` in place (:func:`set_dotted`), in order.

    ``--set reference.program=...`` replaces the mapping's set-point schedule (its ``reference.schedule_times``,
    ``schedule_values`` and ``repeat_period`` are dropped), and a ``--set`` of one of those drops the mapping's
    program: the command line chooses the set-point source, the file need not be edited.
    """
    for item in items or []:
        key, sep, val = item.partition("=")
        if not sep or not key.strip():
            raise SettingsError(f"--set: expected dotted.name=value, got {item!r}")
        key = key.strip()
        ref = mapping.get("reference")
        if isinstance(ref, dict):
            if key == "reference.program":
                for k in SCHEDULE_KEYS:
                    ref.pop(k, None)
            elif key in tuple(f"reference.{k}" for k in SCHEDULE_KEYS):
                ref.pop("program", None)
        set_dotted(mapping, key, val)
