"""Excitation programs in the maritime manner, compiled to a piecewise-constant set-point schedule.

A program is a typed, frozen description of the manoeuvres that make the estimates learn:

- :class:`Steps` — a list of set-point levels, each held for ``dwell`` seconds (heading steps, depth steps …);
- :class:`Zigzag` — the heading zigzag as a *set-point* program: the heading set-point alternates
  ``center + amplitude``, ``center − amplitude`` (``cycles`` times) and ends on ``center``, each held for
  ``dwell``. This is not the IMO/Kempf zigzag trial itself: there the *rudder* is switched when the *heading*
  crosses ±A, which needs the vessel's state; a set-point source does not see the state, so here a heading
  controller is asked for ±A in turn, and the switch comes after a fixed dwell, sized from the vessel's own
  time scale (commissioning: the ramp time plus the reference filter's settling) so that the heading reaches
  each side before it is sent to the other;
- :class:`SpeedSteps` — a speed-trial staircase: ``count`` equal steps from ``bottom`` up to ``top`` and back
  down to ``bottom``, each held for ``dwell``;
- :class:`Sequence` — one of the above per DOF, run one after another (a multi-DOF vehicle excited one DOF at
  a time while every other DOF holds ``0``); after the last part every DOF holds ``0``.

Every program compiles (:func:`compile_program`) to switch times, one set-point (n,) per time and an optional
repeat period — the arguments of :class:`~.reference.SetpointSchedule` — so the controller, the simulator and
the ``reference_publisher`` node need nothing new. Level ``i`` of a single-DOF program starts at ``i · dwell``;
with ``repeat`` the program repeats every ``len(levels) · dwell``.

A program is written as one text (one ROS string parameter), parsed once by :func:`parse_program`::

    steps:levels=0/0.35/0/-0.35,dwell=60[,dof=yaw][,repeat=true]
    zigzag:amplitude=0.35,dwell=60[,cycles=2][,center=0][,dof=yaw][,repeat=true]
    speed_steps:top=1.2,dwell=20[,count=3][,bottom=0][,dof=surge][,repeat=true]
    sequence:surge=speed_steps(top=0.5,dwell=20)+sway=steps(levels=0.2/-0.2/0,dwell=20)+yaw=zigzag(amplitude=0.2,dwell=15)

(levels separated by ``/``; the parts of a sequence by ``+``, each ``<dof>=<kind>(<key>=<value>,...)``).
A level outside the DOF's set-point limits ``[lower, upper]`` is refused when the program is compiled (the
reference model's clamp would otherwise change it without a word); a level on a limit is accepted.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

SYNTAX = ("steps:levels=A/B/...,dwell=S | zigzag:amplitude=A,dwell=S[,cycles=N][,center=C] | "
          "speed_steps:top=V,dwell=S[,count=N][,bottom=B] (each [,dof=NAME][,repeat=true]) | "
          "sequence:<dof>=<kind>(<key>=<value>,...)+...")


class ExcitationError(ValueError):
    """An excitation program that is malformed, or does not fit the vehicle or its set-point limits."""


def _positive(x, name):
    x = float(x)
    if not math.isfinite(x) or x <= 0:
        raise ExcitationError(f"{name} must be a finite number > 0, got {x:g}")
    return x


def _finite(x, name):
    x = float(x)
    if not math.isfinite(x):
        raise ExcitationError(f"{name} must be finite, got {x:g}")
    return x


def _count(x, name):
    if isinstance(x, bool) or float(x) != int(float(x)) or int(float(x)) < 1:
        raise ExcitationError(f"{name} must be an integer ≥ 1, got {x!r}")
    return int(float(x))


@dataclass(frozen=True)
class Steps:
    """Set-point ``levels`` on one DOF, each held for ``dwell`` [s]."""

    levels: Tuple[float, ...]
    dwell: float
    dof: str = ""
    repeat: bool = False

    def __post_init__(self):
        levels = tuple(_finite(x, "steps: a level") for x in self.levels)
        if not levels:
            raise ExcitationError("steps: need at least one level")
        object.__setattr__(self, "levels", levels)
        object.__setattr__(self, "dwell", _positive(self.dwell, "steps: dwell"))

    def sequence_of_levels(self) -> Tuple[float, ...]:
        return self.levels


@dataclass(frozen=True)
class Zigzag:
    """The heading zigzag as set-points: center ± amplitude in turn, ``cycles`` times, then center."""

    amplitude: float
    dwell: float
    cycles: int = 2
    center: float = 0.0
    dof: str = ""
    repeat: bool = False

    def __post_init__(self):
        object.__setattr__(self, "amplitude", _positive(self.amplitude, "zigzag: amplitude"))
        object.__setattr__(self, "dwell", _positive(self.dwell, "zigzag: dwell"))
        object.__setattr__(self, "cycles", _count(self.cycles, "zigzag: cycles"))
        object.__setattr__(self, "center", _finite(self.center, "zigzag: center"))

    def sequence_of_levels(self) -> Tuple[float, ...]:
        c, a = self.center, self.amplitude
        return (c + a, c - a) * self.cycles + (c,)


@dataclass(frozen=True)
class SpeedSteps:
    """A speed-trial staircase: ``count`` steps from ``bottom`` up to ``top``, then back down to ``bottom``."""

    top: float
    dwell: float
    count: int = 3
    bottom: float = 0.0
    dof: str = ""
    repeat: bool = False

    def __post_init__(self):
        object.__setattr__(self, "top", _finite(self.top, "speed_steps: top"))
        object.__setattr__(self, "bottom", _finite(self.bottom, "speed_steps: bottom"))
        object.__setattr__(self, "dwell", _positive(self.dwell, "speed_steps: dwell"))
        object.__setattr__(self, "count", _count(self.count, "speed_steps: count"))
        if self.top <= self.bottom:
            raise ExcitationError(f"speed_steps: top {self.top:g} must exceed bottom {self.bottom:g}")

    def sequence_of_levels(self) -> Tuple[float, ...]:
        lo, hi, n = self.bottom, self.top, self.count
        up = [lo + (hi - lo) * k / n for k in range(1, n + 1)]
        return tuple(up + up[-2::-1] + [lo])


SINGLE = {"steps": Steps, "zigzag": Zigzag, "speed_steps": SpeedSteps}


@dataclass(frozen=True)
class Sequence:
    """Single-DOF programs run one after another, each on its own DOF (every other DOF holds 0)."""

    parts: tuple

    def __post_init__(self):
        parts = tuple(self.parts)
        if not parts:
            raise ExcitationError("sequence: need at least one part")
        for p in parts:
            if not isinstance(p, tuple(SINGLE.values())):
                raise ExcitationError(f"sequence: a part must be one of {sorted(SINGLE)}, got {p!r}")
            if not p.dof:
                raise ExcitationError("sequence: every part names its DOF (<dof>=<kind>(...))")
            if p.repeat:
                raise ExcitationError("sequence: a part cannot repeat on its own")
        object.__setattr__(self, "parts", parts)


@dataclass(frozen=True)
class CompiledProgram:
    """The schedule a program compiles to: ``values[i]`` (n,) from ``times[i]`` on; ``repeat_period`` 0: none."""

    times: Tuple[float, ...]
    values: Tuple[Tuple[float, ...], ...]
    repeat_period: float = 0.0

    def as_arrays(self):
        """(times (N,), values (N, n), repeat period or None): :class:`~.reference.SetpointSchedule`'s arguments."""
        return np.array(self.times, float), np.array(self.values, float), (self.repeat_period or None)


def _dof_index(program, dof_names) -> int:
    if not program.dof:
        if len(dof_names) != 1:
            raise ExcitationError(f"the vehicle has {len(dof_names)} DOFs ({', '.join(dof_names)}): name the one "
                                  "the program excites (dof=NAME), or use a sequence")
        return 0
    if program.dof not in dof_names:
        raise ExcitationError(f"dof {program.dof!r} is not one of the vehicle's DOFs {list(dof_names)}")
    return list(dof_names).index(program.dof)


def _check_limits(row, dof_names, lower, upper):
    for i, x in enumerate(row):
        if x < lower[i] or x > upper[i]:
            held = " (a DOF not being excited holds 0)" if x == 0.0 else ""
            raise ExcitationError(f"level {x:g} of DOF {dof_names[i]} lies outside its set-point limits "
                                  f"[{lower[i]:g}, {upper[i]:g}] (reference.lower/upper){held}")


def compile_program(program, dof_names, lower=None, upper=None) -> CompiledProgram:
    """The schedule of ``program`` for a vehicle with DOFs ``dof_names``, levels checked against the set-point
    limits ``lower``/``upper`` (one per DOF; None: unbounded).

    Raises:
        ExcitationError: a DOF the vehicle does not have, no DOF named on a multi-DOF vehicle, a level outside
            its DOF's limits.
    """
    n = len(dof_names)
    lower = np.full(n, -np.inf) if lower is None else np.broadcast_to(np.asarray(lower, float), (n,))
    upper = np.full(n, np.inf) if upper is None else np.broadcast_to(np.asarray(upper, float), (n,))
    parts = program.parts if isinstance(program, Sequence) else (program,)
    times, values, t0 = [], [], 0.0
    for part in parts:
        i = _dof_index(part, dof_names)
        levels = part.sequence_of_levels()
        for k, x in enumerate(levels):
            row = [0.0] * n
            row[i] = float(x)
            _check_limits(row, dof_names, lower, upper)
            times.append(t0 + k * part.dwell)
            values.append(tuple(row))
        t0 += len(levels) * part.dwell
    if isinstance(program, Sequence) and any(values[-1]):
        times.append(t0)                 # after the last part every DOF holds 0
        values.append((0.0,) * n)
    period = t0 if getattr(program, "repeat", False) else 0.0
    return CompiledProgram(tuple(float(t) for t in times), tuple(values), float(period))


# -- the text form ----------------------------------------------------------------------------------------------

_PART = re.compile(r"^\s*(\w+)\s*=\s*(\w+)\s*\((.*)\)\s*$")


def _args(text, kind):
    out = {}
    for item in [x for x in text.split(",") if x.strip()]:
        key, sep, val = item.partition("=")
        key, val = key.strip(), val.strip()
        if not sep or not key or not val:
            raise ExcitationError(f"{kind}: expected key=value, got {item.strip()!r}")
        if key in out:
            raise ExcitationError(f"{kind}: {key} given twice")
        out[key] = val
    return out


def _number(val, key, kind):
    try:
        return float(val)
    except ValueError:
        raise ExcitationError(f"{kind}: {key}={val!r} is not a number") from None


def _single(kind, args, dof=""):
    cls = SINGLE[kind]
    fields = set(cls.__dataclass_fields__)
    kw = {}
    for key, val in args.items():
        if key not in fields:
            raise ExcitationError(f"{kind}: unknown key {key!r}; known: {sorted(fields)}")
        if key == "levels":
            kw[key] = tuple(_number(x, key, kind) for x in val.split("/") if x.strip())
        elif key == "dof":
            kw[key] = val
        elif key == "repeat":
            if val.lower() not in ("true", "false"):
                raise ExcitationError(f"{kind}: repeat must be true or false, got {val!r}")
            kw[key] = val.lower() == "true"
        else:
            kw[key] = _number(val, key, kind)
    if dof:
        if "dof" in kw:
            raise ExcitationError(f"sequence: the part {dof}={kind}(...) names its DOF before the parentheses")
        kw["dof"] = dof
    missing = [f for f, d in cls.__dataclass_fields__.items() if f not in kw and d.default is dataclasses.MISSING]
    if missing:
        raise ExcitationError(f"{kind}: missing {', '.join(missing)} ({SYNTAX})")
    return cls(**kw)


def parse_program(text: str) -> Optional[object]:
    """The program of ``text`` (:data:`SYNTAX`); None for an empty text (no program).

    Raises:
        ExcitationError: an unknown kind or key, a missing or malformed value, dwell ≤ 0, amplitude ≤ 0 ….
    """
    text = (text or "").strip()
    if not text:
        return None
    kind, sep, rest = text.partition(":")
    kind = kind.strip()
    if not sep:
        raise ExcitationError(f"expected <kind>:<key>=<value>,..., got {text!r} ({SYNTAX})")
    if kind in SINGLE:
        return _single(kind, _args(rest, kind))
    if kind == "sequence":
        parts = []
        for item in rest.split("+"):
            m = _PART.match(item)
            if not m:
                raise ExcitationError(f"sequence: expected <dof>=<kind>(<key>=<value>,...), got {item.strip()!r}")
            dof, sub, args = m.groups()
            if sub not in SINGLE:
                raise ExcitationError(f"sequence: unknown kind {sub!r}; known: {sorted(SINGLE)}")
            parts.append(_single(sub, _args(args, sub), dof=dof))
        return Sequence(tuple(parts))
    raise ExcitationError(f"unknown program kind {kind!r}; known: {sorted(SINGLE) + ['sequence']}")


def format_number(x: float) -> str:
    """``x`` as the program text writes it: the shortest text that reads back as the same float."""
    return repr(float(x))


__all__ = ["SYNTAX", "CompiledProgram", "ExcitationError", "Sequence", "SpeedSteps", "Steps", "Zigzag",
           "compile_program", "format_number", "parse_program"]
