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
* :func:`read` reads the file once and returns both: the values in the order asked for, checked (vehicle,
  every name, finite), and the learning state, checked (numbers in their physical ranges: 0 ≤ t_a ≤ ten years,
  variances finite and > 0; the controller checks the rest against its identifier), or {} when the file has
  none (a file written before it existed) — with the reason when a bad one was set aside;
  :func:`load` and :func:`load_learning` return one of them each;
* every read looks at the path first and refuses, with the reason and without opening it for long, what a
  state file cannot be: anything but a regular file (a FIFO would block the reader for good) and a file
  larger than :data:`MAX_FILE_BYTES` (a saved file is a few kB; one of 300 MB took 1.5 GB to parse). It is
  opened non-blocking and checked again on the open descriptor, so a FIFO put in its place between the two
  cannot block either, and at most :data:`MAX_FILE_BYTES` + 1 bytes are read.
"""

from __future__ import annotations

import json
import math
import os
import stat
import tempfile
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence

from ..core.controller import MAX_ADAPTATION_TIME_S

#: Largest state file read [bytes]. A saved file holds one number per estimate and variance: the ROV's is
#: about 100 bytes, the BlueROV2's (28 estimates, 8 variances) about 1.5 kB.
MAX_FILE_BYTES = 1 << 20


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


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def _check_stat(path: str, st: os.stat_result) -> None:
    if not stat.S_ISREG(st.st_mode):
        raise StoreError(f"{path!r} is {_kind(st.st_mode)}, not a regular file; not read")
    if st.st_size > MAX_FILE_BYTES:
        raise StoreError(f"{path!r} has {st.st_size} bytes, more than a state file can have ({MAX_FILE_BYTES}); "
                         "not read")


def _read_bytes(path: str) -> bytes:
    """The file's bytes, after the checks of the module doc (regular file, at most :data:`MAX_FILE_BYTES`)."""
    _check_stat(path, os.stat(path))           # FileNotFoundError passes through
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    with os.fdopen(fd, "rb") as f:
        _check_stat(path, os.fstat(f.fileno()))    # the file opened is the one checked
        raw = f.read(MAX_FILE_BYTES + 1)
    if len(raw) > MAX_FILE_BYTES:
        raise StoreError(f"{path!r} grew past {MAX_FILE_BYTES} bytes while it was read; not used")
    return raw


def _read_object(path: str, vehicle: str) -> dict:
    """The file's JSON object saved for ``vehicle``, read once. A missing file raises FileNotFoundError; any other
    failure (not a regular file, too large, unreadable, another vehicle, not an object) a :class:`StoreError` with
    its reason.
    """
    try:
        data = json.loads(_read_bytes(path))
    except (FileNotFoundError, StoreError):
        raise
    except (OSError, ValueError, RecursionError) as exc:
        raise StoreError(f"{type(exc).__name__}: {exc}") from None
    if not isinstance(data, dict) or data.get("vehicle") != vehicle:
        raise StoreError(f"saved for vehicle {data.get('vehicle') if isinstance(data, dict) else None!r}")
    return data


def _values_of(data: dict, names: Sequence[str]) -> List[float]:
    try:
        saved: Dict[str, object] = data["estimates"]
        values = [float(saved[k]) for k in names]
    except (KeyError, TypeError, ValueError) as exc:
        raise StoreError(f"{type(exc).__name__}: {exc}") from None
    if not all(math.isfinite(v) for v in values):
        raise StoreError("non-finite values")
    return values


@dataclass(frozen=True)
class Saved:
    """What :func:`read` found: the estimates (in the order asked for) and the learning state ({}: none, or a bad
    one, then ``learning_error`` says why; the estimates stay usable).
    """

    values: List[float]
    learning: dict
    learning_error: Optional[str] = None


def read(path: str, vehicle: str, names: Sequence[str]) -> Saved:
    """The saved estimates of ``names`` and the learning state, from one read of the file.

    Raises:
        FileNotFoundError: no file yet.
        StoreError: not a regular file, too large, unreadable, for another vehicle, a name missing or a value not
            finite.
    """
    data = _read_object(path, vehicle)
    values = _values_of(data, names)
    try:
        return Saved(values, _learning_of(data))
    except StoreError as exc:
        return Saved(values, {}, str(exc))


def load(path: str, vehicle: str, names: Sequence[str]) -> List[float]:
    """The saved values of ``names``, in that order.

    Raises:
        FileNotFoundError: no file yet.
        StoreError: not a regular file, too large, unreadable, for another vehicle, a name missing or a value not
            finite.
    """
    return _values_of(_read_object(path, vehicle), names)


def load_learning(path: str, vehicle: str) -> dict:
    """The saved learning state: ``{"adaptation_time_s": float, "log_T_variance": [float, ...]}`` (either key may
    be absent), or {} when the file has none.

    Raises:
        FileNotFoundError: no file yet.
        StoreError: as :func:`load`, or a learning value of the wrong type, not finite, an adaptation time < 0 or
            beyond ten years, or a variance ≤ 0.
    """
    return _learning_of(_read_object(path, vehicle))


def _learning_of(data: dict) -> dict:
    """The checked ``"learning"`` object of a saved file (see :func:`load_learning`)."""
    try:
        return _checked_learning(data.get("learning", {}))
    except (TypeError, ValueError) as exc:
        if isinstance(exc, StoreError):
            raise
        raise StoreError(f"learning: {type(exc).__name__}: {exc}") from None


def _number(x, name) -> float:
    """A JSON number as a float (true/false, strings, lists and objects are refused: ``float("5")`` or
    ``float(True)`` would pass them).
    """
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise StoreError(f"learning: {name} must hold numbers, got {repr(x)[:80]}")
    return float(x)


def _checked_learning(raw) -> dict:
    """The learning object's values within their physical ranges: t_a a number in [0,
    :data:`~..core.controller.MAX_ADAPTATION_TIME_S`], the variances a list of numbers, each finite and > 0 (the
    controller's :meth:`~..core.controller.SampledController.restore_learning` checks them against its own
    identifier: their count, its prior and the floor t_a allows).
    """
    if not isinstance(raw, dict):
        raise StoreError(f"learning: expected an object, got {type(raw).__name__}")
    out = {}
    if "adaptation_time_s" in raw:
        t = _number(raw["adaptation_time_s"], "adaptation_time_s")
        if not (math.isfinite(t) and 0.0 <= t <= MAX_ADAPTATION_TIME_S):
            raise StoreError(f"learning: adaptation_time_s must be finite, >= 0 and <= {MAX_ADAPTATION_TIME_S:.4g} s "
                             f"(ten years), got {t!r}")
        out["adaptation_time_s"] = t
    if "log_T_variance" in raw:
        listed = raw["log_T_variance"]
        if not isinstance(listed, list) or not listed:
            raise StoreError(f"learning: log_T_variance must be a non-empty list, got {repr(listed)[:80]}")
        P = [_number(x, "log_T_variance") for x in listed]
        if not all(math.isfinite(x) and x > 0.0 for x in P):
            raise StoreError(f"learning: log_T_variance must be finite and > 0, got {repr(P)[:80]}")
        out["log_T_variance"] = P
    return out
