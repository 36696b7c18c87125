"""Vehicle *data* shared by the plant (:mod:`marine_sim`) and the controller (:mod:`marine_adaptive_control`).

Neither side owns these numbers, so neither imports the other: the plant builds its own M, C, D, g and
thrust mapping from them, the controller its own regressor Φ and input matrix B, and
``test/test_vehicle_data_agreement.py`` checks that the two agree. Standard library only (no numpy
needed): names, default parameter values and thruster geometry, nothing computed.

Frames: body positions and thrust directions are in the body frame FRD (x forward, y starboard,
z down), in metres; a thruster with command u delivers the force u · direction at its position.

One module per vehicle, each defining ``DATA`` (a :class:`VehicleData`); :data:`ALL` maps the vehicle
key to it.
"""

from __future__ import annotations

from types import MappingProxyType

from . import bluerov2_heavy, nomoto_ship, rov_6dof, rov_surge, vessel_3dof
from .schema import Thruster, VehicleData

__all__ = ["ALL", "Thruster", "VehicleData"]

#: Every vehicle's data by key.
ALL = MappingProxyType({m.DATA.name: m.DATA for m in (rov_surge, nomoto_ship, vessel_3dof, rov_6dof,
                                                                 bluerov2_heavy)})
