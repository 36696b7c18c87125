"""ROS-free plant models of :mod:`marine_sim` (numpy only)."""

from .plants import (ROV_6DOF_DEFAULTS, VESSEL_3DOF_DEFAULTS, NomotoShipPlant, Rov6DOFPlant,  # noqa: F401
                     RovSurgePlant, Vessel3DOFPlant, VehiclePlant)
