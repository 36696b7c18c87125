"""Saved estimates: θ̂ and T̂ of a running controller in a small JSON file, written atomically.

File contents: ``{"vehicle": <name>, "estimates": {<name>: <value>, ...}, "steps": <k>}``.

* :func:`check_path` refuses, before the run, a path that cannot be a file (a directory, a missing
  parent directory), with the reason;
* :func:`save` writes a temporary file in the same directory and renames it over the target (a reader
  sees the old or the new file, never half of one); on any error the temporary file is removed, so a
  failed save leaves nothing behind;
* :func:`load` returns the values in the order asked for, checked (vehicle, every name, finite).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from typing import Dict, List, Sequence


class StoreError(ValueError):
    """The file cannot be used (the message says why)."""


def check_path(path: str) -> None:
    """Raise :class:`StoreError` when ``path`` can never be written as a file."""
    if os.path.isdir(path):
        raise StoreError(f"{path!r} is a directory; give a file name (e.g. {os.path.join(path, 'estimates.json')!r})")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise StoreError(f"the directory {parent!r} of {path!r} does not exist")


def save(path: str, vehicle: str, names: Sequence[str], values: Sequence[float], steps: int) -> None:
    """Write the estimates atomically; raises OSError (nothing left behind) when that fails."""
    data = {"vehicle": vehicle, "estimates": dict(zip(names, map(float, values))), "steps": int(steps)}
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


def load(path: str, vehicle: str, names: Sequence[str]) -> List[float]:
    """The saved values of ``names``, in that order.

    Raises:
        FileNotFoundError: no file yet.
        StoreError: unreadable, for another vehicle, a name missing or a value not finite.
    """
    try:
        with open(path) as f:
            data = json.load(f)
        if not isinstance(data, dict) or data.get("vehicle") != vehicle:
            raise StoreError(f"saved for vehicle {data.get('vehicle') if isinstance(data, dict) else None!r}")
        saved: Dict[str, object] = data["estimates"]
        values = [float(saved[k]) for k in names]
    except FileNotFoundError:
        raise
    except StoreError:
        raise
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise StoreError(f"{type(exc).__name__}: {exc}") from None
    if not all(math.isfinite(v) for v in values):
        raise StoreError("non-finite values")
    return values
