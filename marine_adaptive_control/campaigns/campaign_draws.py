"""The draws of a campaign's runs: factor ranges, run K's values from (campaign seed, K), definition files.

The campaign-independent half of :mod:`.campaign_space` (which builds the definitions of every example):
run K's true values, starting estimates and noise seed follow from (campaign seed, K) alone, through
``numpy.random.SeedSequence(seed, spawn_key=(K,))`` (a stream prefix for ``tune``'s runs), so any run can be
re-run by itself and the results do not depend on how runs are batched or scheduled. The BlueROV2's campaign
(:mod:`.single_run_campaign`) draws through the same functions.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
from pathlib import Path

import numpy as np

from ..runs.example_registry import campaign_examples
from ..runs.settings import SettingsError, to_mapping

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


#: Largest campaign_definition.json read (a definition is a few kB: the base settings and the ranges).
DEFINITION_MAX_BYTES = 16 * 2**20
MANIFEST_FILE = "manifest.json"
#: Largest manifest.json read for a campaign of R runs: this plus ``MANIFEST_BYTES_PER_RUN * R`` (the manifest
#: holds, per batch, its number, worker and CPU time: well under 100 bytes).
MANIFEST_BASE_BYTES, MANIFEST_BYTES_PER_RUN = 64 * 2**10, 256
#: The keys a definition has, and their JSON types (``initial_range`` is "datasheet" for bluerov2_heavy).
DEFINITION_KEYS = {"example": str, "base_settings": dict, "runs": int, "seed": int, "sensors": str,
                   "parameters": list, "base_values": dict, "true_range": dict, "initial_range": (dict, str)}


def read_bounded(path, limit, what):
    """The bytes of the regular file ``path``, refused (:class:`SettingsError`, one line) before it is opened
    when it is not a regular file (a FIFO would block the open) or larger than ``limit`` bytes.
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise SettingsError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    if not stat.S_ISREG(st.st_mode):
        raise SettingsError(f"{path}: the {what} is not a regular file")
    if st.st_size > limit:
        raise SettingsError(f"{path}: {st.st_size:,} bytes, more than a {what} can take ({limit:,} bytes); "
                            "damaged or not this campaign's")
    try:
        with open(path, "rb") as f:
            data = f.read(limit + 1)
    except OSError as exc:
        raise SettingsError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise SettingsError(f"{path}: grew past {limit:,} bytes while read; damaged or not this campaign's")
    return data


def manifest_limit(runs) -> int:
    """Bytes a manifest of a campaign of ``runs`` runs may take."""
    return MANIFEST_BASE_BYTES + MANIFEST_BYTES_PER_RUN * int(runs)


def read_json_bounded(path, limit, what):
    """The JSON value of a file read by :func:`read_bounded`; :class:`SettingsError` when it does not parse."""
    data = read_bounded(path, limit, what)
    try:
        return json.loads(data)
    except (ValueError, RecursionError) as exc:
        raise SettingsError(f"{path}: unreadable {what}: {exc}") from None


def check_definition(definition, path):
    """A :class:`SettingsError` (one line, naming ``path``) unless ``definition`` has a definition's keys and
    types and names a campaign example.
    """
    if not isinstance(definition, dict):
        raise SettingsError(f"{path}: not a campaign definition (a JSON {type(definition).__name__})")
    for key, kind in DEFINITION_KEYS.items():
        value = definition.get(key)
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise SettingsError(f"{path}: damaged campaign definition ({key!r} missing or not a "
                                f"{getattr(kind, '__name__', 'dict or str')})")
    if definition["example"] not in campaign_examples():
        raise SettingsError(f"{path}: damaged campaign definition (example {definition['example']!r} has no "
                            "campaign)")
    if not (1 <= definition["runs"] and 0 <= definition["seed"] <= SEED_MAX):
        raise SettingsError(f"{path}: damaged campaign definition (runs {definition['runs']}, seed "
                            f"{definition['seed']})")


def read_definition(out_dir, manifest_hash=None):
    """The definition stored in a campaign folder, after checking it against the folder's manifest (its hash,
    or ``manifest_hash`` when the caller has read the manifest already); a :class:`SettingsError` naming what
    is wrong. Both files are size-checked before they are read.
    """
    path = Path(out_dir) / DEFINITION_FILE
    try:
        definition = read_json_bounded(path, DEFINITION_MAX_BYTES, "campaign definition")
    except FileNotFoundError:
        raise SettingsError(f"{out_dir}: not a campaign folder (no {DEFINITION_FILE})") from None
    check_definition(definition, path)
    stored = manifest_hash
    if stored is None:
        manifest_path = Path(out_dir) / MANIFEST_FILE
        try:
            manifest = read_json_bounded(manifest_path, manifest_limit(definition["runs"]), "campaign manifest")
        except FileNotFoundError:
            raise SettingsError(f"{path}: no {MANIFEST_FILE} beside it to check it against") from None
        stored = manifest.get("definition_hash") if isinstance(manifest, dict) else None
    digest = definition_hash(definition)
    if stored != digest:
        raise SettingsError(f"{path}: does not match the campaign's manifest (its hash {digest}, the manifest's "
                            f"{stored}): edited or damaged; re-run the campaign")
    return definition
