"""The paper's examples (and the multi-DOF vessel): assembly and analysis, under their old name.

Kept so that ``from marine_adaptive_control import examples`` and ``examples.make_controller(...)``
go on working: the code lives in :mod:`.assembly` (plant, controller, schedule, one closed-loop run)
and :mod:`.analysis` (convergence summaries, baseline comparison, drift experiment); settings are
resolved per vehicle by :mod:`.vehicle_settings`. New code imports those modules directly.
"""

from .analysis import TOLERANCES, drift_run, reference_bounds, summarize, summarize_log, true_tracking_error  # noqa: F401
from .assembly import (  # noqa: F401
                       actuator_limits,
                       initial_estimates,
                       make_controller,
                       make_plant,
                       make_schedule,
                       make_sensors,
                       run,
                       true_values,
)
from .vehicle_settings import resolve  # noqa: F401
