"""ROS-free plant models of :mod:`marine_sim` (numpy and :mod:`marine_vehicle_data` only)."""

from .plants import (ROV_6DOF_DEFAULTS, VESSEL_3DOF_DEFAULTS, NomotoShipPlant, PlantParameterError,  # noqa: F401
                     Rov6DOFPlant, RovSurgePlant, Vessel3DOFPlant, VehiclePlant)
