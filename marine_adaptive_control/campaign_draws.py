"""The draws of a campaign's runs: factor ranges, run K's values from (campaign seed, K), definition files.

The campaign-independent half of :mod:`.campaign_space` (which builds the definitions of every example):
run K's true values, starting estimates and noise seed follow from (campaign seed, K) alone, through
``numpy.random.SeedSequence(seed, spawn_key=(K,))`` (a stream prefix for ``tune``'s runs), so any run can be
re-run by itself and the results do not depend on how runs are batched or scheduled. The BlueROV2's campaign
(:mod:`.bluerov2_campaign`) draws through the same functions.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from .settings import SettingsError, to_mapping

DEFINITION_FILE = "campaign_definition.json"
SEED_MAX = 2 ** 31 - 1
#: Streams of run draws: a campaign's runs (evaluation) and ``tune``'s runs are drawn from disjoint
#: SeedSequence spawn keys, so gains tuned on one set of plants are evaluated on others.
STREAMS = {"evaluation": (), "tuning": (1,)}


def parse_range(text, flag):
    """``"LO:HI"`` → (lo, hi) with 0 < lo ≤ hi < inf; a clear :class:`SettingsError` otherwise."""
    lo_s, sep, hi_s = str(text).partition(":")
    try:
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        lo = hi = None
    if not sep or lo is None:
        raise SettingsError(f"{flag}: expected LO:HI (two positive numbers), got {text!r}")
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise SettingsError(f"{flag}: need 0 < LO <= HI (finite factors), got {text!r}")
    return lo, hi


def parse_ranges(items, names, flag, seconds=None):
    """``["LO:HI", "NAME=LO:HI", ...]`` → {name: [lo, hi]} (factors) for every parameter name.

    ``seconds``: {time-constant name: base value [s]}; for those names ``NAME=LOs:HIs`` gives the range in
    seconds, returned as the factors ``LO / base, HI / base``.
    """
    items = [items] if isinstance(items, str) else list(items or [])
    default, per = None, {}
    for item in items:
        key, sep, rest = item.partition("=")
        if sep:
            if key not in names:
                raise SettingsError(f"{flag} {item}: unknown parameter {key!r}; this example has {names}")
            lo_s, colon, hi_s = rest.partition(":")
            if lo_s.endswith("s") or hi_s.endswith("s"):
                if not (lo_s.endswith("s") and hi_s.endswith("s") and colon):
                    raise SettingsError(f"{flag} {item}: give both ends in seconds (NAME=LOs:HIs) or neither")
                if not seconds or key not in seconds:
                    allowed = sorted(seconds or {})
                    raise SettingsError(f"{flag} {item}: a range in seconds is for the true actuator time "
                                        f"constants ({allowed}); give {key} as factors LO:HI")
                lo, hi = parse_range(f"{lo_s[:-1]}:{hi_s[:-1]}", f"{flag} {key}")
                per[key] = (lo / seconds[key], hi / seconds[key])
                continue
            per[key] = parse_range(rest, f"{flag} {key}")
        elif default is None:
            default = parse_range(item, flag)
        else:
            raise SettingsError(f"{flag}: give one LO:HI for all parameters, then NAME=LO:HI items; got {items}")
    if default is None and set(per) != set(names):
        raise SettingsError(f"{flag}: give LO:HI for all parameters (or NAME=LO:HI for each of {names})")
    return {n: list(per.get(n, default)) for n in names}


def settings_hash(settings) -> str:
    """SHA-256 (16 hex digits) of the settings' canonical JSON."""
    text = json.dumps(to_mapping(settings), sort_keys=True, default=float, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def definition_hash(definition) -> str:
    text = json.dumps(definition, sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _log_uniform(u, lo_hi):
    lo, hi = lo_hi
    return math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))


def draw_run(definition, k):
    """(true values, initial estimates, noise seed) of run ``k``, from (campaign seed, k) alone."""
    if not 0 <= k < definition["runs"]:
        raise SettingsError(f"run {k}: this campaign has runs 0 to {definition['runs'] - 1}")
    prefix = STREAMS[definition.get("stream", "evaluation")]
    rng = np.random.default_rng(np.random.SeedSequence(definition["seed"], spawn_key=prefix + (int(k),)))
    names = definition["parameters"]
    u_true, u_init = rng.random(len(names)), rng.random(len(names))
    seed = int(rng.integers(0, SEED_MAX))
    truth = {n: definition["base_values"][n] * _log_uniform(u, definition["true_range"][n])
             for n, u in zip(names, u_true)}
    if "initial_values" in definition:      # bluerov2_heavy's datasheet start: the same for every run
        init = {n: float(definition["initial_values"][n]) for n in names}
    else:
        init = {n: truth[n] * _log_uniform(u, definition["initial_range"][n]) for n, u in zip(names, u_init)}
    return truth, init, seed


def write_definition(out_dir, definition):
    path = Path(out_dir) / DEFINITION_FILE
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(definition, indent=2, default=float) + "\n")
    tmp.replace(path)


def read_definition(out_dir):
    """The definition stored in a campaign folder; a :class:`SettingsError` naming what is wrong."""
    path = Path(out_dir) / DEFINITION_FILE
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise SettingsError(f"{out_dir}: not a campaign folder (no {DEFINITION_FILE})") from None
    except (OSError, ValueError) as exc:
        raise SettingsError(f"{path}: unreadable campaign definition: {exc}") from None
