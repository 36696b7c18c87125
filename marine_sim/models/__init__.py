"""ROS-free plant models of :mod:`marine_sim` (numpy only)."""

from .plants import (NomotoShipPlant, RovSurgePlant, Vessel3DOFPlant, VehiclePlant,  # noqa: F401
                     VESSEL_3DOF_DEFAULTS)
