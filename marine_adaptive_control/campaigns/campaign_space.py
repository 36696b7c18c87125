"""The run space of a campaign: which plant, which starting estimates and which seed run K gets.

A campaign is defined by a JSON-ready *definition* (:func:`make_definition`): the example, its fully
resolved base settings, the run count, the factor ranges and the campaign seed. Run K's values follow
from (campaign seed, K) alone (:func:`.campaign_draws.draw_run`), through ``numpy.random.SeedSequence(seed,
spawn_key=(K,))``, so any run can be re-run by itself (``reproduce --from-campaign DIR --run K``) and the
results do not depend on how runs are batched or scheduled.

* true value of parameter p = base value × exp(U(log lo_p, log hi_p))  (``--true-range``; log-uniform);
* initial estimate of p = true value × exp(U(log lo'_p, log hi'_p))  (``--initial-range``);
* the run's noise seed (``settings.seed``) is drawn from the same stream.

A range is ``LO:HI`` for every parameter, optionally followed by ``NAME=LO:HI`` items for single ones,
e.g. ``--true-range 0.5:2 T=0.2:2``. Those are factors of the base value. A time constant's true range can
also be given in seconds, ``T=0.1s:3s`` (the wide campaign space's actuator range): it is stored as the factors
``0.1 / T_base : 3 / T_base``, so the true T is log-uniform on [0.1, 3] s.

An example whose campaign takes the single-run path (``bluerov2_heavy``, :mod:`.single_run_campaign`): the same
draws over its parameters (28: 20 of θ, eight thruster lags), but by default every run starts from the config's
``initial_estimates`` (the Wu 2018 datasheet: ``initial_range`` is then the string ``"datasheet"`` and the
definition holds ``initial_values``); its runs take the single-run path (the batch core is scalar only).

Sensors (``--sensors``): every profile runs in the batch core; with ``typical`` and ``harsh`` each run's
sensor seed ``settings.seed`` is drawn from (campaign seed, K) like the rest of its values, and run K of a
batch equals the single-run path's run K (:mod:`..runs.sensor_runs`, ``reproduce --from-campaign``) bit for bit.
"""

from __future__ import annotations

import json

from ..runs.assembly import true_values
from ..runs.example_registry import EXAMPLES, campaign_examples
from ..runs.settings import SettingsError, from_mapping, to_mapping
from ..vehicles import make_vehicle
from .campaign_draws import SEED_MAX, STREAMS, draw_run, parse_ranges
from .single_run_campaign import make_definition as make_single_run_definition

#: Sensor profiles (``--sensors``; each example accepts its registry entry's ``campaign_sensors``); ``ideal`` is
#: the paper's noise-free measurement.
SENSOR_PROFILES = {"ideal": "η, v, v̇ and u measured at the controller rate, noise-free as in the paper (white "
                            "noise only if the settings' noise.* ask for it); batch core",
                   "typical": "the example's typical sensors (rates, noise, bias; docs/guides/sensors.md); batch core",
                   "harsh": "three times the typical noise and bias; batch core"}


def parameter_names(vehicle) -> list:
    veh = make_vehicle(vehicle)
    return list(veh.parameter_names) + list(veh.time_constant_names)


def make_definition(example, base, *, runs, true_range, initial_range, seed, sensors="ideal", stream="evaluation"):
    """The campaign's definition (JSON-ready), after checking it: a :class:`SettingsError` for bad input."""
    entry = EXAMPLES.get(example) if isinstance(example, str) else None
    if entry is not None and entry.campaign == "single_run":   # the datasheet start, its runs one after another
        return make_single_run_definition(example, base, runs=runs, true_range=true_range, initial_range=initial_range,
                                          seed=seed, sensors=sensors, stream=stream)
    if entry is None or entry.campaign != "batch":
        raise SettingsError(f"--example {example}: campaigns run {list(campaign_examples())}")
    if initial_range is None:
        initial_range = ["0.25:4"]
    if sensors not in entry.campaign_sensors:
        raise SettingsError(f"--sensors {sensors}: unknown sensor profile; available: "
                            f"{sorted(entry.campaign_sensors)}")
    if not isinstance(runs, int) or runs < 1:
        raise SettingsError(f"--runs: need a positive integer, got {runs!r}")
    if not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise SettingsError(f"--seed: need an integer in [0, {SEED_MAX}], got {seed!r}")
    names = parameter_names(base.vehicle)
    defaults = true_values(base)
    time_constants = {n: defaults[n] for n in make_vehicle(base.vehicle).time_constant_names}
    tr = parse_ranges(true_range, names, "--true-range", seconds=time_constants)
    ir = parse_ranges(initial_range, names, "--initial-range")
    a = base.adaptation
    q = len(make_vehicle(base.vehicle).parameter_names)
    lower = _per(a.theta_min, q) + _per(a.T_min, len(names) - q)
    upper = _per(a.theta_max, q) + _per(a.T_max, len(names) - q)
    for j, n in enumerate(names):   # every initial estimate the ranges allow must lie in the projection box
        lo, hi = defaults[n] * tr[n][0] * ir[n][0], defaults[n] * tr[n][1] * ir[n][1]
        if lo < lower[j] or hi > upper[j]:
            raise SettingsError(
                f"initial estimates of {n} range over [{lo:g}, {hi:g}] (base {defaults[n]:g} x --true-range x "
                f"--initial-range), outside the projection box [{lower[j]:g}, {upper[j]:g}] "
                f"(adaptation.theta_min/theta_max/T_min/T_max); narrow the ranges or widen the box with --set")
    definition = {"example": example, "base_settings": to_mapping(base), "runs": runs, "seed": seed,
                  "sensors": sensors, "parameters": names, "base_values": {n: defaults[n] for n in names},
                  "true_range": tr, "initial_range": ir}
    if stream != "evaluation":      # evaluation definitions (and their hashes) carry no stream key
        if stream not in STREAMS:
            raise SettingsError(f"unknown run stream {stream!r}; one of {sorted(STREAMS)}")
        definition["stream"] = stream
    return definition


def _per(values, k):
    vals = list(values)
    return vals * k if len(vals) == 1 else vals


def run_settings(definition, k):
    """The :class:`~..runs.settings.RunSettings` of run ``k``: the base settings with its draws."""
    truth, init, seed = draw_run(definition, k)
    data = json.loads(json.dumps(definition["base_settings"]))
    data["true_values"], data["initial_estimates"], data["seed"] = truth, init, seed
    return from_mapping(data)


