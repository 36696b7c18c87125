"""Faults as scenarios: a typed schedule of changes of the simulated vehicle and its sensors in time.

A :class:`FaultSchedule` is a tuple of :class:`FaultEvent` (start time [s], optional duration [s], kind,
target, magnitude), validated once when it is made. It is the one description of a fault that ``reproduce``,
``campaign`` and the simulator node share: each parses the same spec strings (:func:`parse_fault`, e.g.
``mass_step:t=150,factor=1.3``) and hands the schedule to the plant and the sensor suite, which ask it what
is true at time t through the functions here:

* :meth:`FaultSchedule.plant_at` — the plant's deviation from its nominal model at t (:class:`PlantFaults`:
  factors on the inertia, the damping and each actuator's time constant, each actuator's thrust
  effectiveness, a constant generalised force). The single-run plants (``marine_sim.models.plants``) and the
  batch plant (``marine_sim.models.batch_plants``) both apply it, at the start of each hold interval (so a
  fault begins at the first controller sample at or after its start time);
* :meth:`FaultSchedule.sample_lost` — whether the sample of a sensor channel taken at instant s is lost (a
  dropout: no sample arrives, the reader keeps seeing the last one, whose age grows), used by
  ``marine_sim.sensors.SensorSuite`` and therefore by ``marine_sim.batch_sensors`` too.

Kinds (:data:`KINDS`) and their spec keys (``t`` start [s], ``duration`` [s], optional for every kind but a
dropout; without it a fault lasts to the end of the run):

=================  ==========================================  =============================================
kind               magnitude                                   target
=================  ==========================================  =============================================
``mass_step``      ``factor``: inertia × factor (> 0)          —
``damping_step``   ``factor``: damping × factor (> 0)          —
``lag_step``       ``factor``: time constant × factor (> 0)    ``actuator`` index (default 0)
``thrust_loss``    ``loss``: 0 < loss ≤ 1 (1: failed)          ``actuator`` index (default 0)
``sensor_dropout`` —                                           ``sensor``: a channel key or a quantity
``force_step``     ``force``: N or N·m                         ``dof`` index (default 0)
=================  ==========================================  =============================================

A ``force_step`` is a buoyancy step (heave, for a submerged vehicle) or a current step (a constant
force, in surge): a disturbance the controller is not told of. Numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The fault kinds, in the order of the module doc's table.
KINDS = ("mass_step", "damping_step", "lag_step", "thrust_loss", "sensor_dropout", "force_step")
#: Each kind's magnitude key in a spec string (None: no magnitude) and its target key (None: no target).
MAGNITUDE_KEY = {"mass_step": "factor", "damping_step": "factor", "lag_step": "factor", "thrust_loss": "loss",
                 "sensor_dropout": None, "force_step": "force"}
TARGET_KEY = {"mass_step": None, "damping_step": None, "lag_step": "actuator", "thrust_loss": "actuator",
              "sensor_dropout": "sensor", "force_step": "dof"}
#: Kinds that change the vehicle's model parameters (θ), for which the one-DOF plants are built.
PARAMETER_KINDS = ("mass_step", "damping_step")
#: The syntax of one spec string, for help texts.
SPEC_SYNTAX = ("KIND:t=START[,duration=D][,KEY=VALUE...], KIND one of mass_step (factor=), damping_step "
               "(factor=), lag_step (factor=, actuator=), thrust_loss (loss= in (0, 1], actuator=), "
               "sensor_dropout (duration=, sensor= channel key or quantity), force_step (force=, dof=); "
               "e.g. mass_step:t=150,factor=1.3")
_EPS = 1e-9          #: tolerance [s] when comparing an instant with a fault's start or end


class FaultError(ValueError):
    """A fault spec or event that cannot be used; the message names what is wrong."""


@dataclass(frozen=True)
class FaultEvent:
    """One fault: from ``start_s`` for ``duration_s`` (None: to the end of the run).

    kind: one of :data:`KINDS`; target: the actuator or DOF index (int), or the sensor channel key or
    quantity (str), None for a kind without one; magnitude: the factor, the loss fraction or the force
    (None for a dropout).
    """

    kind: str
    start_s: float
    duration_s: float | None = None
    target: int | str | None = None
    magnitude: float | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise FaultError(f"unknown fault kind {self.kind!r}; choose one of {list(KINDS)}")
        start = _number(self.start_s, f"{self.kind}: t")
        if start < 0:
            raise FaultError(f"{self.kind}: t must be ≥ 0 s, got {start:g}")
        object.__setattr__(self, "start_s", start)
        if self.duration_s is not None:
            d = _number(self.duration_s, f"{self.kind}: duration")
            if d <= 0:
                raise FaultError(f"{self.kind}: duration must be > 0 s, got {d:g}")
            object.__setattr__(self, "duration_s", d)
        elif self.kind == "sensor_dropout":
            raise FaultError("sensor_dropout: needs a duration (the sensor comes back)")
        key = MAGNITUDE_KEY[self.kind]
        if key is None:
            if self.magnitude is not None:
                raise FaultError(f"{self.kind}: takes no magnitude")
        else:
            if self.magnitude is None:
                raise FaultError(f"{self.kind}: needs {key}=")
            x = _number(self.magnitude, f"{self.kind}: {key}")
            if key == "factor" and not x > 0:
                raise FaultError(f"{self.kind}: factor must be > 0, got {x:g}")
            if key == "loss" and not 0 < x <= 1:
                raise FaultError(f"{self.kind}: loss must be in (0, 1] (1: the actuator has failed), got {x:g}")
            object.__setattr__(self, "magnitude", x)
        tkey = TARGET_KEY[self.kind]
        if tkey is None:
            if self.target is not None:
                raise FaultError(f"{self.kind}: takes no target")
        elif tkey == "sensor":
            if not isinstance(self.target, str) or not self.target:
                raise FaultError("sensor_dropout: needs sensor= (a channel key such as v or eta[0,1], or a quantity)")
        else:
            t = 0 if self.target is None else self.target
            if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or t < 0:
                raise FaultError(f"{self.kind}: {tkey} must be an index ≥ 0, got {self.target!r}")
            object.__setattr__(self, "target", int(t))

    @property
    def end_s(self) -> float:
        """When the fault ends [s] (inf: never)."""
        return math.inf if self.duration_s is None else self.start_s + self.duration_s

    def active(self, t: float) -> bool:
        """True at instants t with start ≤ t < end (to within 1 ns)."""
        return self.start_s - _EPS <= t < self.end_s - _EPS

    def spec(self) -> str:
        """The spec string of this event (:func:`parse_fault` of it gives it back)."""
        parts = [f"t={self.start_s:g}"]
        if self.duration_s is not None:
            parts.append(f"duration={self.duration_s:g}")
        if MAGNITUDE_KEY[self.kind] is not None:
            parts.append(f"{MAGNITUDE_KEY[self.kind]}={self.magnitude!r}")
        if TARGET_KEY[self.kind] is not None:
            parts.append(f"{TARGET_KEY[self.kind]}={self.target}")
        return f"{self.kind}:{','.join(parts)}"


@dataclass(frozen=True)
class PlantFaults:
    """The plant's deviation from its nominal model at one instant.

    mass, damping: factors on the inertia M and the damping D(v); lag (p,): factors on each actuator's
    time constant T; effectiveness (p,): each actuator's share of its nominal thrust (1 − loss); force (n,):
    a constant generalised force added to (1).
    """

    mass: float
    damping: float
    lag: tuple
    effectiveness: tuple
    force: tuple

    @property
    def nominal(self) -> bool:
        return (self.mass == 1.0 and self.damping == 1.0 and all(x == 1.0 for x in self.lag)
                and all(x == 1.0 for x in self.effectiveness) and not any(self.force))


def _number(x, name) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise FaultError(f"{name}: expected a number, got {x!r}")
    x = float(x)
    if not math.isfinite(x):
        raise FaultError(f"{name}: must be finite, got {x!r}")
    return x


@dataclass(frozen=True)
class FaultSchedule:
    """The faults of a run, in the order given (validated when made; empty: the nominal vehicle)."""

    events: tuple = ()

    def __post_init__(self):
        events = tuple(self.events)
        for e in events:
            if not isinstance(e, FaultEvent):
                raise FaultError(f"a fault schedule holds FaultEvent values, got {e!r}")
        object.__setattr__(self, "events", events)

    def __bool__(self):
        return bool(self.events)

    def __len__(self):
        return len(self.events)

    def __iter__(self):
        return iter(self.events)

    @property
    def specs(self) -> tuple:
        """The spec strings of the events (for settings, logs and ROS parameters)."""
        return tuple(e.spec() for e in self.events)

    def of_kind(self, *kinds) -> tuple:
        return tuple(e for e in self.events if e.kind in kinds)

    def check_plant(self, n: int, p: int, parameter_faults: bool = True) -> None:
        """Refuse an actuator or DOF index the plant (n DOF, p actuators) does not have, and a mass or damping
        step on a plant that does not model one (``parameter_faults`` False).
        """
        for e in self.events:
            if e.kind in PARAMETER_KINDS and not parameter_faults:
                raise FaultError(f"{e.kind}: modelled for the one-DOF plants only (this plant has {n} DOF)")
            if e.kind in ("lag_step", "thrust_loss") and e.target >= p:
                raise FaultError(f"{e.kind}: actuator {e.target} does not exist (the plant has {p})")
            if e.kind == "force_step" and e.target >= n:
                raise FaultError(f"force_step: dof {e.target} does not exist (the plant has {n})")

    def check_sensors(self, keys, quantities) -> None:
        """Refuse a dropout of a sensor the suite does not have (``keys``: its channel keys; ``quantities``:
        the channel key → quantity map).
        """
        for e in self.of_kind("sensor_dropout"):
            if e.target not in keys and e.target not in set(quantities.values()):
                raise FaultError(f"sensor_dropout: no sensor {e.target!r}; the suite has {sorted(keys)}")

    def active_at(self, t: float) -> tuple:
        """Indices of the events active at t (a plant compares it with the last to skip recomputing)."""
        return tuple(i for i, e in enumerate(self.events) if e.active(t) and e.kind != "sensor_dropout")

    def plant_at(self, t: float, n: int, p: int) -> PlantFaults:
        """The plant's deviation at t (:class:`PlantFaults`): active factors multiply, forces add."""
        mass = damping = 1.0
        lag, eff, force = [1.0] * p, [1.0] * p, [0.0] * n
        for e in self.events:
            if not e.active(t):
                continue
            if e.kind == "mass_step":
                mass *= e.magnitude
            elif e.kind == "damping_step":
                damping *= e.magnitude
            elif e.kind == "lag_step":
                lag[e.target] *= e.magnitude
            elif e.kind == "thrust_loss":
                eff[e.target] *= 1.0 - e.magnitude
            elif e.kind == "force_step":
                force[e.target] += e.magnitude
        return PlantFaults(mass, damping, tuple(lag), tuple(eff), tuple(force))

    def dropouts(self, key: str, quantity: str) -> tuple:
        """The (start, end) intervals [s] in which channel ``key`` (of ``quantity``) takes no sample."""
        return tuple((e.start_s, e.end_s) for e in self.of_kind("sensor_dropout") if e.target in (key, quantity))

    def sample_lost(self, key: str, quantity: str, s: float) -> bool:
        """True when the sample of channel ``key`` at instant s falls in one of its dropouts."""
        return any(a - _EPS <= s < b - _EPS for a, b in self.dropouts(key, quantity))

    def onsets(self) -> list:
        """``(time [s], spec)`` of each event's start and ``(time, "end " + spec)`` of each end, in time order."""
        out = [(e.start_s, e.spec()) for e in self.events]
        out += [(e.end_s, "end " + e.spec()) for e in self.events if e.duration_s is not None]
        return sorted(out, key=lambda x: x[0])


NO_FAULTS = FaultSchedule()

#: Diagnostic levels of a fault mark (diagnostic_msgs/DiagnosticStatus: OK 0, WARN 1).
ONSET_LEVEL, END_LEVEL = 1, 0


def mark_status(mark, applied_s: float) -> tuple:
    """The ``fault_events`` status of one onset or end (a :meth:`FaultSchedule.onsets` item) that took effect
    at simulated time ``applied_s``: ``(name, hardware_id, level, message, values)``, the format the simulator
    node publishes and the offline log writes (docs/guides/faults.md).
    """
    when, text = mark
    end = text.startswith("end ")
    spec = text[4:] if end else text
    kind = spec.partition(":")[0]
    return ("simulator: fault", kind, END_LEVEL if end else ONSET_LEVEL, ("ended: " if end else "began: ") + spec,
            {"phase": "end" if end else "onset", "spec": spec, "kind": kind, "scheduled_s": f"{when:g}",
             "applied_s": f"{applied_s:.6f}"})


def parse_fault(spec: str) -> FaultEvent:
    """One :class:`FaultEvent` from a spec string ``KIND:t=START[,duration=D][,KEY=VALUE...]`` (:data:`SPEC_SYNTAX`)."""
    if not isinstance(spec, str) or ":" not in spec:
        raise FaultError(f"fault {spec!r}: expected {SPEC_SYNTAX}")
    kind, _, rest = spec.strip().partition(":")
    kind = kind.strip()
    if kind not in KINDS:
        raise FaultError(f"fault {spec!r}: unknown kind {kind!r}; choose one of {list(KINDS)}")
    values = {}
    for item in filter(None, (x.strip() for x in rest.split(","))):
        key, eq, val = item.partition("=")
        key, val = key.strip(), val.strip()
        if not eq or not key or not val:
            raise FaultError(f"fault {spec!r}: {item!r} is not KEY=VALUE")
        if key in values:
            raise FaultError(f"fault {spec!r}: {key} given twice")
        values[key] = val
    allowed = {"t", "duration"} | {k for k in (MAGNITUDE_KEY[kind], TARGET_KEY[kind]) if k}
    unknown = sorted(set(values) - allowed)
    if unknown:
        raise FaultError(f"fault {spec!r}: {kind} takes {sorted(allowed)}, not {unknown}")
    if "t" not in values:
        raise FaultError(f"fault {spec!r}: needs t= (the start time in s)")

    def num(key):
        try:
            return float(values[key])
        except ValueError:
            raise FaultError(f"fault {spec!r}: {key}={values[key]!r} is not a number") from None

    target = None
    tkey = TARGET_KEY[kind]
    if tkey == "sensor":
        target = values.get("sensor")
    elif tkey is not None and tkey in values:
        try:
            target = int(values[tkey])
        except ValueError:
            raise FaultError(f"fault {spec!r}: {tkey}={values[tkey]!r} is not an index") from None
    mkey = MAGNITUDE_KEY[kind]
    start, duration = num("t"), num("duration") if "duration" in values else None
    magnitude = num(mkey) if mkey and mkey in values else None
    try:
        return FaultEvent(kind, start, duration, target, magnitude)
    except FaultError as exc:
        raise FaultError(f"fault {spec!r}: {exc}") from None


def parse_schedule(specs) -> FaultSchedule:
    """A :class:`FaultSchedule` from spec strings (an iterable; a single string is one spec)."""
    if isinstance(specs, str):
        specs = [specs]
    return FaultSchedule(tuple(parse_fault(s) for s in specs or ()))
