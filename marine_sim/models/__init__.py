"""ROS-free plant models of :mod:`marine_sim` (numpy and :mod:`marine_vehicle_data` only)."""

from .plants import (  # noqa: F401
                     ROV_6DOF_DEFAULTS,
                     VESSEL_3DOF_DEFAULTS,
                     NomotoShipPlant,
                     PlantParameterError,
                     Rov6DOFPlant,
                     RovSurgePlant,
                     VehiclePlant,
                     Vessel3DOFPlant,
)
