"""Saved estimates: θ̂ and T̂ of a running controller in a small JSON file, written atomically.

File contents: ``{"vehicle": <name>, "estimates": {<name>: <value>, ...}, "steps": <k>}``, and optionally
``"learning": {"adaptation_time_s": <t_a>, "log_T_variance": [<P>, ...]}``: how far the estimator had got (the
gain decay's adaptation time, the actuator identifier's variance of ln T̂), so that a resumed controller keeps its
confidence instead of re-learning from the prior (``SampledController.learning_state``).

* :func:`check_path` refuses, before the run, a path that cannot be a file (a directory, a missing
  parent directory), with the reason;
* :func:`save` writes a temporary file in the same directory and renames it over the target (a reader
  sees the old or the new file, never half of one); on any error the temporary file is removed, so a
  failed save leaves nothing behind;
* :func:`load` returns the values in the order asked for, checked (vehicle, every name, finite);
* :func:`load_learning` returns the learning state, checked (finite, t_a ≥ 0, variances > 0), or {} when the
  file has none (a file written before it existed).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from typing import Callable, Dict, List, Optional, Sequence


class StoreError(ValueError):
    """The file cannot be used (the message says why)."""


def check_path(path: str) -> None:
    """Raise :class:`StoreError` when ``path`` can never be written as a file."""
    if os.path.isdir(path):
        raise StoreError(f"{path!r} is a directory; give a file name (e.g. {os.path.join(path, 'estimates.json')!r})")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise StoreError(f"the directory {parent!r} of {path!r} does not exist")


def save(path: str, vehicle: str, names: Sequence[str], values: Sequence[float], steps: int,
         learning: Optional[dict] = None) -> None:
    """Write the estimates (and ``learning``, see the module doc) atomically; raises OSError (nothing left behind)
    when that fails.
    """
    data = {"vehicle": vehicle, "estimates": dict(zip(names, map(float, values))), "steps": int(steps)}
    if learning:
        data["learning"] = {k: ([float(x) for x in v] if isinstance(v, (list, tuple)) else float(v))
                            for k, v in learning.items()}
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _read(path: str, vehicle: str, extract: Callable[[dict], object]):
    """``extract(data)`` of the file's JSON object saved for ``vehicle``. A missing file raises FileNotFoundError;
    any other failure (unreadable, another vehicle, a missing key, a wrong type or value) a :class:`StoreError`
    with its reason.
    """
    try:
        with open(path) as f:
            data = json.load(f)
        if not isinstance(data, dict) or data.get("vehicle") != vehicle:
            raise StoreError(f"saved for vehicle {data.get('vehicle') if isinstance(data, dict) else None!r}")
        return extract(data)
    except (FileNotFoundError, StoreError):
        raise
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise StoreError(f"{type(exc).__name__}: {exc}") from None


def load(path: str, vehicle: str, names: Sequence[str]) -> List[float]:
    """The saved values of ``names``, in that order.

    Raises:
        FileNotFoundError: no file yet.
        StoreError: unreadable, for another vehicle, a name missing or a value not finite.
    """
    def values_of(data):
        saved: Dict[str, object] = data["estimates"]
        return [float(saved[k]) for k in names]

    values = _read(path, vehicle, values_of)
    if not all(math.isfinite(v) for v in values):
        raise StoreError("non-finite values")
    return values


def load_learning(path: str, vehicle: str) -> dict:
    """The saved learning state: ``{"adaptation_time_s": float, "log_T_variance": [float, ...]}`` (either key may
    be absent), or {} when the file has none.

    Raises:
        FileNotFoundError: no file yet.
        StoreError: unreadable, for another vehicle, or a learning value of the wrong type, not finite, a
            negative adaptation time or a variance ≤ 0.
    """
    return _read(path, vehicle, _learning_of)


def _learning_of(data: dict) -> dict:
    """The checked ``"learning"`` object of a saved file (see :func:`load_learning`)."""
    raw = data.get("learning", {})
    if not isinstance(raw, dict):
        raise StoreError(f"learning: expected an object, got {type(raw).__name__}")
    out = {}
    if "adaptation_time_s" in raw:
        t = float(raw["adaptation_time_s"])
        if not (math.isfinite(t) and t >= 0.0):
            raise StoreError(f"learning: adaptation_time_s must be finite and >= 0, got {t!r}")
        out["adaptation_time_s"] = t
    if "log_T_variance" in raw:
        P = [float(x) for x in raw["log_T_variance"]]
        if not all(math.isfinite(x) and x > 0.0 for x in P):
            raise StoreError(f"learning: log_T_variance must be finite and > 0, got {P!r}")
        out["log_T_variance"] = P
    return out
