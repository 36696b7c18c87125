"""Batches of runs from :class:`~.settings.RunSettings`: the batch form of :func:`.examples.run`.

:func:`build_batch` builds each run's single-run plant and controller exactly as :func:`.examples.run`
does (so every setting is validated the same way) and stacks them into a
:class:`~marine_sim.models.batch_plants.BatchScalarPlant` and a :class:`~..core.batch.BatchController`;
:func:`run_batch` runs them together. Run i of the result equals ``examples.run(settings[i])``
(``test/test_batch.py``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from marine_sim.batch_sensors import BatchSensorSuite
from marine_sim.models.batch_plants import BatchScalarPlant

from ..core.batch import BATCH_DAMPING, BatchController, simulate_batch
from ..core.errors import GainError
from ..vehicles import REGISTRY, make_vehicle
from .analysis import TOLERANCES
from .assembly import make_controller, make_plant, make_schedule, make_sensors, resolve, run
from .settings import SettingsError

#: The registered vehicles the batch core runs: those whose regressor's ``batch_damping`` is one of the scalar
#: damping laws it implements (:data:`~..core.batch.BATCH_DAMPING`), in registry order.
BATCH_VEHICLES = tuple(name for name, veh in REGISTRY.items() if veh.spec().regressor.batch_damping in BATCH_DAMPING)


def check_batchable(settings) -> None:
    """Raise :class:`~.settings.SettingsError` if the batch core cannot run these settings."""
    check_batchable_vehicle(settings.vehicle)


def check_batchable_vehicle(vehicle) -> None:
    """Raise :class:`~.settings.SettingsError` unless the batch core implements ``vehicle`` (its regressor)."""
    if vehicle in BATCH_VEHICLES:
        return
    if isinstance(vehicle, str) and vehicle.split(":")[0] in BATCH_VEHICLES:
        raise SettingsError(f"vehicle {vehicle!r}: the batch core implements the paper's damping forms only "
                            f"({list(BATCH_VEHICLES)}); run this form with reproduce or the nodes")
    raise SettingsError(f"vehicle {vehicle!r}: the batch core runs {list(BATCH_VEHICLES)} only")


#: Settling tolerances of a batch: the single-run summary's 5 / 2 / 1 %, then 10 %.
BATCH_TOLERANCES = tuple(TOLERANCES) + (("10%", 0.10),)
#: Measured quantities with white noise, in the order ``examples.run`` draws them.
NOISE_KEYS = ("v", "v_dot", "eta", "u")


def noise_draws(settings_list):
    """``(keys, sigma, z)`` for :func:`~..core.batch.simulate_batch`, or None without noise.

    Run i's draws come from ``numpy.random.default_rng(settings.seed)`` in the single-run loop's order
    (per sample, one value per noisy quantity), so each run gets the noise it gets alone.
    """
    s0 = settings_list[0]
    keys = tuple(k for k in NOISE_KEYS if getattr(s0.noise, k))
    if not keys:
        return None
    samples = int(round(s0.duration_s / s0.sample_time)) + 1
    z = np.stack([np.random.default_rng(s.seed).standard_normal((samples, len(keys))) for s in settings_list], -1)
    return keys, np.array([getattr(s0.noise, k) for k in keys]), z


_PER_RUN = ("true_values", "initial_estimates", "seed")
_MAY_DIFFER = _PER_RUN + ("gains", "limits", "adaptation")


def _key(settings, skip):
    """The settings' fields except ``skip``, as a hashable tuple (the groups are frozen dataclasses)."""
    return tuple(getattr(settings, f.name) for f in dataclasses.fields(settings) if f.name not in skip)


class _Configured(Exception):
    """Raised by the controller hook of :func:`sensor_controller` once it has the configured controller."""


def sensor_controller(settings, profile, law_name=None, estimator=None):
    """(controller, sensor suite) of one run under a sensor profile, exactly as :func:`.assembly.run` sets them up.

    ``assembly.run`` switches on, for a non-ideal profile, the desired-regressor adaptation, the product
    filter, the observers and the reader's averaging window; the controller is taken from its
    ``controller_hook`` just before the loop would start (the loop does not run), so the batch copies
    whatever ``assembly.run`` configures rather than repeating it (``estimator``: as ``assembly.run``'s).
    """
    suite = make_sensors(settings, profile)
    got = []

    def hook(ctrl):
        got.append(ctrl)
        raise _Configured

    try:
        run(settings, law_name, sensors=suite, controller_hook=hook, estimator=estimator)
    except _Configured:
        pass
    return got[0], suite


def build_batch(settings_list, law_name=None, sensors=None, estimator=None):
    """(batch plant, batch controller, schedule, truth (N, 3), batch sensor suite or None) for N runs of one
    scalar vehicle, under the sensor profile ``sensors`` (None or ``"ideal"``: the paper's exact measurements
    and the ``noise.*`` settings).

    Runs that differ only in true values, initial estimates and seed (a campaign) share one single-run
    controller and plant built by :func:`.examples.make_controller` / :func:`.examples.make_plant` (so
    their settings are validated as a single run's are); each run's θ̂₀, T̂₀ are checked against the
    projection box as :class:`~..core.controller.SampledController` checks them. ``estimator``: the sensor
    profile's estimator changed or replaced (as :func:`.assembly.run`'s; the ideal runs keep the settings').
    """
    settings_list = list(settings_list)
    if not settings_list:
        raise SettingsError("a batch needs at least one run")
    for s in settings_list:
        check_batchable(s)
    s0 = settings_list[0]
    shared = _key(s0, _MAY_DIFFER)
    templates, keys = {}, []
    for s in settings_list:
        key = _key(s, _PER_RUN)
        keys.append(key)
        if key not in templates:
            if _key(s, _MAY_DIFFER) != shared:
                raise SettingsError("every run of a batch needs the same vehicle, mode, law, rate, duration, "
                                    "reference, schedule and noise")
            if sensors in (None, "ideal"):
                ctrl, suite = make_controller(s, law_name), None
            else:
                ctrl, suite = sensor_controller(s, sensors, law_name, estimator)
            templates[key] = (ctrl, make_plant(s), suite)
    veh = make_vehicle(s0.vehicle)
    names = list(veh.parameter_names) + list(veh.time_constant_names)
    q = veh.regressor.q
    resolved = [resolve(s) for s in settings_list]               # once per run (true values and starts)
    truths = [dict(r.true_values) for r in resolved]
    ctrls, plants, theta0, T0 = [], [], [], []
    for r, truth, key in zip(resolved, truths, keys):
        ctrl, plant, suite = templates[key]
        start = truth if law_name == "known" else dict(r.initial_estimates)
        th, T = np.array([start[k] for k in names[:q]]), np.array([start[k] for k in names[q:]])
        if not ctrl.bounds.contains(th, T):
            raise GainError(f"initial estimates {start} lie outside the projection bounds")
        ctrls.append(ctrl)
        plants.append(plant)
        theta0.append(th)
        T0.append(T[0])

    def lim(attr, default):
        return np.array([default if p.limits is None else getattr(p.limits, attr)[0] for p in plants])

    mass, damping = veh.parameter_names          # a scalar vehicle's θ = (m, d): the names are its own
    (lag,) = veh.time_constant_names
    plant = BatchScalarPlant(veh.regressor.batch_damping, [t[mass] for t in truths], [t[damping] for t in truths],
                             [t[lag] for t in truths], len(settings_list), substeps=s0.substeps,
                             u_min=lim("lower", -np.inf), u_max=lim("upper", np.inf), rate_max=lim("rate", np.inf),
                             faults=s0.faults.events)
    controller = BatchController.from_controllers(ctrls, theta0=np.array(theta0), T0=np.array(T0))
    truth = np.array([[t[k] for k in names] for t in truths])
    suites = None
    if sensors not in (None, "ideal"):         # one template suite (same profile); each run its own seed
        suites = BatchSensorSuite(suite, [s.seed for s in settings_list])
    return plant, controller, make_schedule(s0), truth, suites


def run_batch(settings_list, law_name=None, sensors=None, estimator=None) -> dict:
    """Run the batch; returns :func:`~..core.batch.simulate_batch`'s per-run arrays (tolerances 5/2/1/10 %).

    ``sensors``: a sensor profile name (``typical``, ``harsh``; None or ``ideal``: the exact measurements
    and the ``noise.*`` white noise). Run i then equals ``assembly.run(settings[i], sensors=profile)``
    (:func:`.sensor_runs.run_one`; ``test/test_batch_sensors.py``).
    """
    plant, controller, schedule, truth, suites = build_batch(settings_list, law_name, sensors, estimator)
    return simulate_batch(plant, controller, schedule, settings_list[0].duration_s, truth,
                          tolerances=tuple(tol for _, tol in BATCH_TOLERANCES),
                          noise=noise_draws(settings_list) if suites is None else None, sensors=suites)
