"""What the controller knows about a vehicle: DOF, actuators, B(v), J(η) and the regressor.

:class:`VehicleSpec` is the controller's view of one vehicle; the shipped vehicles' specs are built by
the vehicle registry (:mod:`marine_adaptive_control.vehicles`) from the shared data in
:mod:`marine_vehicle_data`, which the core does not import (it imports numpy and itself only). The
plant models in :mod:`marine_sim.models` implement the same vehicles' dynamics independently (M, C, D,
g and the thrust mapping written out), so tests can check the regressor and B against them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import validation
from .errors import ShapeError
from .kinematics import Kinematics
from .linalg import right_pinv
from .regressors import Regressor


@dataclass(frozen=True)
class VehicleSpec:
    """Known vehicle data for the controller.

    Attributes:
        name: vehicle key (``rov_surge``, ``nomoto_ship``, ``vessel_3dof``, ...).
        regressor: Φ of (7)/(30).
        kinematics: J(η) of (2).
        B: constant input matrix, shape (n, p), full row rank.
        dof_names: names of the n DOF (of v), e.g. ``("surge",)``.
        actuator_names: names of the p actuators, in the order of u and u_c.
        time_constant_names: names of the p actuator time constants (``T`` for a single actuator).
    """

    name: str
    regressor: Regressor
    kinematics: Kinematics
    B: np.ndarray
    dof_names: tuple
    actuator_names: tuple
    time_constant_names: tuple
    _B_pinv: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        n = self.regressor.n
        if self.kinematics.n != n:
            raise ShapeError(f"kinematics has {self.kinematics.n} DOF, regressor {n}")
        B = np.array(self.B, dtype=float)
        if B.ndim != 2 or B.shape[0] != n:
            raise ShapeError(f"B: expected shape ({n}, p), got {B.shape}")
        B = validation.matrix(B, B.shape, "B")
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "_B_pinv", right_pinv(B))  # raises RankError if not full row rank
        if len(self.actuator_names) != B.shape[1] or len(self.time_constant_names) != B.shape[1]:
            raise ShapeError("one actuator name and one time-constant name per column of B")
        if len(self.dof_names) != n:
            raise ShapeError("one DOF name per row of B")

    @property
    def n(self) -> int:
        return self.regressor.n

    @property
    def p(self) -> int:
        return self.B.shape[1]

    @property
    def parameter_names(self) -> tuple:
        return tuple(self.regressor.names)

    def input_matrix(self, v):
        """B(v); constant for the vehicles shipped here."""
        return self.B

    def input_matrix_pinv(self, v):
        """B⁺(v) = Bᵀ(BBᵀ)⁻¹, cached for a constant B."""
        return self._B_pinv

    def input_matrix_dot(self, v, v_dot):
        """Ḃ(v) along the trajectory: zero for a constant B."""
        return None


#: Generalised-force components of a 6-DOF wrench [f; r × f], by DOF name.
WRENCH_COMPONENTS = ("surge", "sway", "heave", "roll", "pitch", "yaw")


def thruster_input_matrix(positions, directions, dof_names) -> np.ndarray:
    """B (n x p) of p thrusters: column i is the wrench [fᵢ; rᵢ × fᵢ] restricted to ``dof_names``.

    Args:
        positions: (p, 3) thruster positions rᵢ in the body frame FRD [m].
        directions: (p, 3) forces fᵢ of a unit command in the body frame FRD.
        dof_names: the n DOF of v, each one of :data:`WRENCH_COMPONENTS`.

    Raises:
        ShapeError: positions or directions not (p, 3), or an unknown DOF name.
    """
    r = np.array(positions, dtype=float)
    f = np.array(directions, dtype=float)
    if r.ndim != 2 or r.shape[1] != 3 or f.shape != r.shape:
        raise ShapeError(f"positions and directions: expected two (p, 3) arrays, got {r.shape} and {f.shape}")
    unknown = [d for d in dof_names if d not in WRENCH_COMPONENTS]
    if unknown:
        raise ShapeError(f"unknown DOF names {unknown}; known: {list(WRENCH_COMPONENTS)}")
    wrench = np.concatenate((f, np.cross(r, f)), axis=1).T          # (6, p): [f; r × f]
    return wrench[[WRENCH_COMPONENTS.index(d) for d in dof_names]]
