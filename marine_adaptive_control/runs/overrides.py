"""Command-line overrides of a settings mapping: ``NAME=VALUE`` number pairs and ``--set DOTTED=VALUE`` items.

The one implementation behind ``reproduce``, ``campaign``, ``identify`` and the BlueROV2 example's
``--true`` / ``--initial`` / ``--set`` options; a malformed item is a :class:`~.settings.SettingsError`
naming the flag.
"""

from __future__ import annotations

import yaml

from .settings import SettingsError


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


def apply_sets(mapping, items):
    """Apply ``--set DOTTED=VALUE`` items to ``mapping`` in place (:func:`set_dotted`), in order."""
    for item in items or []:
        key, sep, val = item.partition("=")
        if not sep or not key.strip():
            raise SettingsError(f"--set: expected dotted.name=value, got {item!r}")
        set_dotted(mapping, key.strip(), val)
