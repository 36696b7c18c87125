"""Batches of runs from :class:`~.settings.RunSettings`: the batch form of :func:`.examples.run`.

:func:`build_batch` builds each run's single-run plant and controller exactly as :func:`.examples.run`
does (so every setting is validated the same way) and stacks them into a
:class:`~marine_sim.models.batch_plants.BatchScalarPlant` and a :class:`~.core.batch.BatchController`;
:func:`run_batch` runs them together. Run i of the result equals ``examples.run(settings[i])``
(``test/test_batch.py``).
"""

from __future__ import annotations

import numpy as np

from marine_sim.models.batch_plants import BatchScalarPlant
from .core.batch import BATCH_VEHICLES, BatchController, simulate_batch
from .core.vehicles import make_vehicle
from .examples import TOLERANCES, make_controller, make_plant, make_schedule, true_values
from .settings import SettingsError, to_mapping


def check_batchable(settings) -> None:
    """Raise :class:`~.settings.SettingsError` if the batch core cannot run these settings."""
    if settings.vehicle not in BATCH_VEHICLES:
        raise SettingsError(f"vehicle {settings.vehicle!r}: the batch core runs {list(BATCH_VEHICLES)} only")
    noise = settings.noise
    if any(getattr(noise, k) for k in ("v", "v_dot", "eta", "u")):
        raise SettingsError("noise.*: measurement noise is not in the batch core yet; campaigns run noise-free "
                            "(--sensors ideal)")


def _shared(settings_list):
    """The settings every run of a batch must share (all but true values, initial estimates and seed)."""
    keys = []
    for s in settings_list:
        m = to_mapping(s)
        for k in ("true_values", "initial_estimates", "seed", "gains", "limits", "adaptation"):
            m.pop(k)
        keys.append(m)
    if any(k != keys[0] for k in keys[1:]):
        raise SettingsError("every run of a batch needs the same vehicle, mode, law, rate, duration, "
                            "reference and schedule")


def build_batch(settings_list, law_name=None):
    """(batch plant, batch controller, schedule, truth (N, 3)) for N runs of one scalar vehicle."""
    settings_list = list(settings_list)
    if not settings_list:
        raise SettingsError("a batch needs at least one run")
    for s in settings_list:
        check_batchable(s)
    _shared(settings_list)
    s0 = settings_list[0]
    veh = make_vehicle(s0.vehicle)
    names = list(veh.parameter_names) + list(veh.time_constant_names)
    truths = [true_values(s) for s in settings_list]
    plants = [make_plant(s) for s in settings_list]
    ctrls = [make_controller(s, law_name) for s in settings_list]

    def lim(attr, default):
        return np.array([default if p.limits is None else getattr(p.limits, attr)[0] for p in plants])

    damping = "d0" if s0.vehicle == "rov_surge" else "d"
    plant = BatchScalarPlant(s0.vehicle, [t["m"] for t in truths], [t[damping] for t in truths],
                             [t["T"] for t in truths], len(settings_list), substeps=s0.substeps,
                             u_min=lim("lower", -np.inf), u_max=lim("upper", np.inf), rate_max=lim("rate", np.inf))
    controller = BatchController.from_controllers(ctrls)
    truth = np.array([[t[k] for k in names] for t in truths])
    return plant, controller, make_schedule(s0), truth


def run_batch(settings_list, law_name=None) -> dict:
    """Run the batch; returns :func:`~.core.batch.simulate_batch`'s per-run arrays (tolerances 5/2/1 %)."""
    plant, controller, schedule, truth = build_batch(settings_list, law_name)
    return simulate_batch(plant, controller, schedule, settings_list[0].duration_s, truth,
                          tolerances=tuple(tol for _, tol in TOLERANCES))
