"""Whether the controller is learning: per estimate group, what each control step did and, if nothing, why.

The estimates move only where every protection lets them (:mod:`.protection`, :mod:`.controller`): a run can
end with its estimates exactly where they started — each exciting sample frozen by the anti-windup, every
other one gated as at rest — with nothing to show for it but the estimates themselves. This module says so,
the same way on ``/diagnostics``, in ``replay --report`` and in the offline run summaries.

Each control step gives each estimate group (:data:`GROUPS`: θ̂, the vehicle parameters; T̂, the actuator
time constants) one status (:data:`STATUSES`); where several apply, the first of this order is reported:

====================  ====  =====================================================================================
status                code  meaning (the step's facts: :func:`status_of`)
====================  ====  =====================================================================================
``stale_input``       6     the law was not stepped: measurements held, stale or contested, or a refused sample
                            (the controller node; an offline run has none)
``off``               7     this law does not adapt the group (``known``; T̂ under ``negligible_actuator``)
``adapting``          0     the group's estimate moved this step
``frozen_saturation`` 3     the anti-windup froze the group: an actuator's command was clipped to its magnitude
                            limit
``frozen_rate_limit`` 4     the anti-windup froze the group: an actuator moved at (or was predicted past) its rate
                            limit, none at its magnitude limit
``not_excited``       2     the excitation gate closed (the reference at rest by ``excitation_threshold``), or the
                            rate was zero with nothing frozen (nothing in the regressor or the error to learn from)
``within_dead_zone``  1     the dead zone zeroed the rate: the error is one a bounded disturbance can sustain
``at_bound``          5     nothing moved, nothing above stopped it, and a component sits on its projection bound
                            (where the projection zeroes a rate pointing out)
====================  ====  =====================================================================================

Codes are the numbers published in ``controller_state`` (``learning/theta``, ``learning/T``) and recorded in the
offline log (``learning``). ``adapting`` and ``within_dead_zone`` count as *learning as intended* (the dead zone
stops it on purpose once the errors are small); ``off`` is never a problem; the others *block* learning.

:class:`LearningMonitor` keeps, per group, the statuses of the last window (``window_s``: the fractions) and of
the last ``blocked_warning_s`` of reference motion (the ticks at which the desired trajectory moves: its
excitation level max_i max(|ẋ_d,i|/ρ_i, |ẍ_d,i|/a_i) > ``moving_level``, :func:`reference_moving`). It raises
``blocked_while_reference_moves`` at the tick where that stretch of motion is complete and learning took less than
``learning_share`` of it (a few adapting ticks in a frozen stretch do not hide it), and clears it once learning
takes twice that share. Ticks at rest do not count: an estimate that does not move on a still reference is the
excitation gate doing its job. Numpy only.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .protection import excitation_level
from .supervisor import LEVEL_OK, LEVEL_WARN

#: Statuses by code (the index).
STATUSES = ("adapting", "within_dead_zone", "not_excited", "frozen_saturation", "frozen_rate_limit", "at_bound",
            "stale_input", "off")
CODE = {name: i for i, name in enumerate(STATUSES)}
ADAPTING, WITHIN_DEAD_ZONE, NOT_EXCITED, FROZEN_SATURATION, FROZEN_RATE_LIMIT, AT_BOUND, STALE_INPUT, OFF = \
    range(len(STATUSES))
#: Statuses that block learning (count toward the warning).
BLOCKING = frozenset({NOT_EXCITED, FROZEN_SATURATION, FROZEN_RATE_LIMIT, AT_BOUND, STALE_INPUT})
#: Statuses of learning as intended: the estimator learning, or content (the dead zone).
LEARNING = frozenset({ADAPTING, WITHIN_DEAD_ZONE})
#: Estimate groups: key → label (θ̂: the vehicle parameters, T̂: the actuator time constants).
GROUPS = ("theta", "T")
GROUP_LABELS = {"theta": "θ̂", "T": "T̂"}


@dataclass(frozen=True)
class LearningMonitorConfig:
    """What the monitor counts.

    Args:
        sample_time_s: the controller's sample time h [s].
        window_s: length of the window the fractions are taken over [s] (rounded to samples, ≥ 1).
        blocked_warning_s: reference motion without learning [s] after which the warning is raised (rounded to
            samples, ≥ 1).
        moving_level: the reference moves while its excitation level exceeds this (a fraction of the reference
            model's rate and second-derivative bounds; below the shipped excitation gates' 0.01, so the gate's
            closing on a reference still creeping toward its set-point counts as blocked while moving).
        learning_share: the warning is raised when learning took less than this share of the last
            ``blocked_warning_s`` of reference motion (a few adapting ticks in a frozen stretch do not hide it).
    """

    sample_time_s: float
    window_s: float = 60.0
    blocked_warning_s: float = 30.0
    moving_level: float = 1e-3
    learning_share: float = 0.1

    def __post_init__(self):
        for name in ("sample_time_s", "window_s", "blocked_warning_s"):
            x = getattr(self, name)
            if not (isinstance(x, (int, float)) and np.isfinite(x) and x > 0.0):
                raise ValueError(f"LearningMonitorConfig.{name} must be finite and > 0, got {x!r}")
        if not (isinstance(self.moving_level, (int, float)) and np.isfinite(self.moving_level)
                and self.moving_level >= 0.0):
            raise ValueError(f"LearningMonitorConfig.moving_level must be finite and ≥ 0, got {self.moving_level!r}")
        if not (isinstance(self.learning_share, (int, float)) and 0.0 <= self.learning_share < 0.5):
            raise ValueError(f"LearningMonitorConfig.learning_share must be in [0, 0.5), got {self.learning_share!r}")

    @property
    def window_samples(self) -> int:
        return max(1, int(round(self.window_s / self.sample_time_s)))

    @property
    def warning_samples(self) -> int:
        return max(1, int(round(self.blocked_warning_s / self.sample_time_s)))


def status_of(*, moved: bool, adapted: bool = True, stepped: bool = True, frozen: bool = False,
              clipped: bool = False, excited: bool = True, dead_zone_closed: bool = False,
              on_bound: bool = False) -> int:
    """The status code of one group in one step, from the step's facts (priority: the module's table).

    moved: the group's estimate changed; adapted: the law adapts this group; stepped: the law ran; frozen: the
    anti-windup froze this group; clipped: an actuator's command was clipped to its magnitude limit; excited: the
    excitation gate was open; dead_zone_closed: the dead zone's factor was 0; on_bound: a component of the group
    sits on a projection bound.
    """
    if not stepped:
        return STALE_INPUT
    if not adapted:
        return OFF
    if moved:
        return ADAPTING
    if frozen:
        return FROZEN_SATURATION if clipped else FROZEN_RATE_LIMIT
    if not excited:
        return NOT_EXCITED
    if dead_zone_closed:
        return WITHIN_DEAD_ZONE
    if on_bound:
        return AT_BOUND
    return NOT_EXCITED


def step_codes(controller, theta_before, T_before) -> np.ndarray:
    """The codes (θ̂, T̂) of the step a :class:`~.controller.SampledController` has just taken from the estimates
    ``theta_before``, ``T_before`` (the values it started the step with).
    """
    law, b = controller.law, controller.bounds
    frozen = bool(controller.adaptation_frozen)
    clipped = bool(np.any(controller.magnitude_saturated))
    common = dict(clipped=clipped, excited=bool(controller.excited),
                  dead_zone_closed=controller.dead_zone > 0.0 and controller.adaptation_scale == 0.0)
    theta, T = controller.theta_hat, controller.T_hat
    theta_code = status_of(moved=bool(np.any(theta != theta_before)), adapted=law.adaptive, frozen=frozen,
                           on_bound=bool(np.any((theta <= b.theta_lower) | (theta >= b.theta_upper))), **common)
    T_code = status_of(moved=bool(np.any(T != T_before)), adapted=law.adaptive and law.actuator_model,
                       frozen=frozen and bool(controller.freeze_T_on_saturation),
                       on_bound=bool(np.any((T <= b.T_lower) | (T >= b.T_upper))), **common)
    return np.array([theta_code, T_code])


def not_stepped_codes() -> np.ndarray:
    """The codes of a tick on which the law was not stepped."""
    return np.array([STALE_INPUT, STALE_INPUT])


def reference_moving(controller, moving_level: float) -> bool:
    """Whether the controller's desired trajectory of its last step moves (excitation level > ``moving_level``)."""
    ref = controller.last_reference
    if ref is None:
        return False
    return excitation_level(ref, *controller.reference.bounds()) > moving_level


class _Group:
    def __init__(self, window: int, warning: int):
        self.window = deque(maxlen=window)                   # the codes of the last window of ticks
        self.window_counts = np.zeros(len(STATUSES), np.int64)
        self.motion = deque(maxlen=warning)                  # the codes of the last ticks the reference moved at
        self.motion_counts = np.zeros(len(STATUSES), np.int64)
        self.run_counts = np.zeros(len(STATUSES), np.int64)
        self.last_adapting = None                            # tick index of the last adapting tick
        self.blocked = False
        self.status = None
        self.warnings = []                                   # (t [s], reason) each time the warning was raised
        self.warned_samples = 0

    @staticmethod
    def push(buf, counts, code):
        if len(buf) == buf.maxlen:
            counts[buf[0]] -= 1
        buf.append(code)
        counts[code] += 1

    def blocked_in_motion(self) -> int:
        return int(sum(self.motion_counts[c] for c in BLOCKING))


class LearningMonitor:
    """Per-group learning status over a sliding window, fed once per control tick.

    :meth:`update` takes the codes of the tick (one per group, :func:`step_codes` or :func:`not_stepped_codes`)
    and whether the reference moved; it returns the groups whose warning was raised at this tick (for a single
    log line when it starts). :meth:`group` gives one group's figures, :meth:`summary` all of them.

    The warning of a group: over the last ``blocked_warning_s`` of reference motion (the last N ticks at which
    the reference moved, N = ``warning_samples``), it is raised at the tick where those N are all in and at least
    (1 − ``learning_share``) N of them block learning, and cleared once at most (1 − 2 ``learning_share``) N do
    (the hysteresis keeps one log line per episode).
    """

    def __init__(self, config: LearningMonitorConfig, groups=GROUPS):
        if not isinstance(config, LearningMonitorConfig):
            raise TypeError(f"config must be a LearningMonitorConfig, got {config!r}")
        self.config = config
        self.groups = tuple(groups)
        self._g = {g: _Group(config.window_samples, config.warning_samples) for g in self.groups}
        self.samples = 0
        n = config.warning_samples
        self._raise_at = int(np.ceil((1.0 - config.learning_share) * n - 1e-9))
        self._clear_at = int(np.floor((1.0 - 2.0 * config.learning_share) * n + 1e-9))

    def update(self, codes, moving: bool) -> list:
        """Feed one tick; returns the groups whose ``blocked_while_reference_moves`` rose at it."""
        codes = [int(c) for c in codes]
        if len(codes) != len(self.groups) or not all(0 <= c < len(STATUSES) for c in codes):
            raise ValueError(f"expected {len(self.groups)} status codes in 0..{len(STATUSES) - 1}, got {codes}")
        k = self.samples
        raised = []
        for name, c in zip(self.groups, codes):
            g = self._g[name]
            g.push(g.window, g.window_counts, c)
            g.run_counts[c] += 1
            g.status = c
            if c == ADAPTING:
                g.last_adapting = k
            if moving:
                g.push(g.motion, g.motion_counts, c)
            blocked = g.blocked_in_motion()
            if not g.blocked and len(g.motion) == g.motion.maxlen and blocked >= self._raise_at:
                g.blocked = True
                g.warnings.append((k * self.config.sample_time_s, self._reason(g)))
                raised.append(name)
            elif g.blocked and blocked <= self._clear_at:
                g.blocked = False
            g.warned_samples += g.blocked
        self.samples += 1
        return raised

    @staticmethod
    def _reason(g) -> str:
        """The most frequent blocking status of the last stretch of motion (the lowest code on a tie)."""
        blocking = sorted(BLOCKING)
        return STATUSES[blocking[int(np.argmax([g.motion_counts[c] for c in blocking]))]]

    def group(self, name) -> dict:
        """One group's figures (JSON-ready): ``status``, ``fractions`` (of the last window, per status; the
        window is the ticks so far until it fills), ``seconds_since_adapting`` (None before the first tick; from
        the start if it never adapted), ``seconds_blocked_while_reference_moves`` (blocked ticks among the last
        ``blocked_warning_s`` of reference motion), ``blocked_while_reference_moves`` and its ``reason`` (the most
        frequent blocking status of that stretch; None when not raised).
        """
        g, h = self._g[name], self.config.sample_time_s
        n = len(g.window)
        since = None if self.samples == 0 else \
            (self.samples if g.last_adapting is None else self.samples - 1 - g.last_adapting) * h
        return {
            "status": None if g.status is None else STATUSES[g.status],
            "status_code": g.status,
            "window_s": n * h,
            "fractions": {s: (float(g.window_counts[i]) / n if n else 0.0) for i, s in enumerate(STATUSES)},
            "seconds_since_adapting": since,
            "seconds_blocked_while_reference_moves": g.blocked_in_motion() * h,
            "blocked_while_reference_moves": g.blocked,
            "reason": self._reason(g) if g.blocked else None,
        }

    def summary(self) -> dict:
        """Every group's :meth:`group` figures plus the run's: ``run_fractions`` (per status, over every tick),
        ``warnings`` ([{t_s, reason}] each time the warning was raised) and ``seconds_warned``.
        """
        c = self.config
        out = {"samples": self.samples, "window_s": c.window_s, "blocked_warning_s": c.blocked_warning_s,
               "learning_share": c.learning_share, "moving_level": c.moving_level, "groups": {}}
        for name in self.groups:
            g = self._g[name]
            entry = self.group(name)
            entry["run_fractions"] = {s: (float(g.run_counts[i]) / self.samples if self.samples else 0.0)
                                      for i, s in enumerate(STATUSES)}
            entry["warnings"] = [{"t_s": t, "reason": r} for t, r in g.warnings]
            entry["seconds_warned"] = g.warned_samples * c.sample_time_s
            out["groups"][name] = entry
        return out


def summarize_series(codes, moving, config: LearningMonitorConfig, t=None) -> dict:
    """:meth:`LearningMonitor.summary` of a recorded run: ``codes`` (N, groups) per control step, ``moving`` (N,).

    With the control times ``t`` (N,) [s], a gap of more than one sample between two steps (the controller node
    did not step the law: held, stale or contested measurements) is fed as that many ``stale_input`` ticks, the
    reference still (it does not advance while the law is not stepped).
    """
    codes = np.asarray(codes)
    moving = np.asarray(moving)
    if codes.ndim != 2 or moving.shape != (codes.shape[0],):
        raise ValueError(f"codes must be (N, groups) and moving (N,), got {codes.shape} and {moving.shape}")
    mon = LearningMonitor(config, GROUPS[:codes.shape[1]] if codes.shape[1] <= len(GROUPS) else
                          tuple(f"group{i}" for i in range(codes.shape[1])))
    h = config.sample_time_s
    stale = np.full(codes.shape[1], STALE_INPUT)
    for k in range(codes.shape[0]):
        if t is not None and k > 0:
            for _ in range(max(0, int(round((t[k] - t[k - 1]) / h)) - 1)):
                mon.update(stale, False)
        mon.update(codes[k], bool(moving[k]))
    return mon.summary()


def diagnostics(monitor: LearningMonitor, labels=None) -> list:
    """One ``/diagnostics`` status per group, (what, level, message, {key: value}) as
    :meth:`~.supervisor.Supervisor.diagnostics` gives them: ``learning θ̂`` / ``learning T̂``; WARN while
    ``blocked_while_reference_moves``, else OK.
    """
    labels = GROUP_LABELS if labels is None else labels
    out = []
    for name in monitor.groups:
        f = monitor.group(name)
        share = f["fractions"]
        if f["status"] is None:
            level, message = LEVEL_OK, "no control step yet"
        elif f["status"] == "off":
            level, message = LEVEL_OK, "not adapted by this law"
        elif f["blocked_while_reference_moves"]:
            level = LEVEL_WARN
            message = (f"not learning: {f['reason']} for {f['seconds_blocked_while_reference_moves']:.1f} s of the "
                       f"last {monitor.config.blocked_warning_s:g} s of reference motion")
        else:
            level = LEVEL_OK
            message = f"{f['status']}; adapting {100.0 * share['adapting']:.0f} % of the last {f['window_s']:.0f} s"
        values = {"status": f["status"], "status code": f["status_code"],
                  "blocked while the reference moves": f["blocked_while_reference_moves"],
                  "reason": f["reason"] or "",
                  "seconds blocked while the reference moves": f"{f['seconds_blocked_while_reference_moves']:.1f}",
                  "seconds since adapting": "" if f["seconds_since_adapting"] is None else
                  f"{f['seconds_since_adapting']:.1f}",
                  "window [s]": f"{f['window_s']:.1f}"}
        values.update({f"fraction {s}": f"{x:.3f}" for s, x in share.items()})
        out.append((f"learning {labels.get(name, name)}", level, message, values))
    return out


def warning_text(monitor: LearningMonitor, name, labels=None) -> str:
    """The log line for a group whose warning has just been raised (:meth:`LearningMonitor.update`)."""
    labels = GROUP_LABELS if labels is None else labels
    f = monitor.group(name)
    hint = {"frozen_saturation": "the actuator is at its magnitude limit (the reference asks more than it can give: "
                                 "slow the reference model or check the limits)",
            "frozen_rate_limit": "the actuator is at its rate limit (slow the reference model or check rate_max)",
            "not_excited": "the excitation gate is closed (excitation_threshold) or the reference does not excite",
            "at_bound": "an estimate sits on its projection bound (the truth may lie outside the box)",
            "stale_input": "the law is not stepped (measurements held, stale or contested)"}.get(f["reason"], "")
    return (f"learning {labels.get(name, name)} blocked for {f['seconds_blocked_while_reference_moves']:.1f} s of the "
            f"last {monitor.config.blocked_warning_s:g} s while the reference moves: {f['reason']}"
            + (f" — {hint}" if hint else ""))


def summary_line(summary) -> str:
    """One line of a run's :meth:`LearningMonitor.summary`: per group the share of the run adapting and each warning
    (for the command-line tools' output).
    """
    parts = []
    for name, g in summary["groups"].items():
        label = GROUP_LABELS.get(name, name)
        if g["run_fractions"]["off"] == 1.0:
            parts.append(f"{label} not adapted")
            continue
        text = f"{label} adapting {100.0 * g['run_fractions']['adapting']:.1f} % of the run"
        if g["warnings"]:
            first = g["warnings"][0]
            text += (f", BLOCKED while the reference moves from t = {first['t_s']:.1f} s ({first['reason']}; "
                     f"{g['seconds_warned']:.0f} s in all)")
        parts.append(text)
    return "; ".join(parts)
