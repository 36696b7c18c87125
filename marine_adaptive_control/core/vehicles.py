"""What the controller knows about a vehicle: DOF, actuators, B(v), J(η) and the regressor.

The plant models in :mod:`marine_sim.models` implement the same vehicles' dynamics independently
(M, C, D, g written out), so tests can check the regressor against them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import validation
from .errors import ShapeError
from .kinematics import Euler6DOF, Identity, Kinematics, Planar3DOF
from .linalg import right_pinv
from .regressors import NomotoRegressor, Regressor, Rov6DOFRegressor, RovSurgeRegressor, Vessel3DOFRegressor


@dataclass(frozen=True)
class VehicleSpec:
    """Known vehicle data for the controller.

    Attributes:
        name: vehicle key (``rov_surge``, ``nomoto_ship``, ``vessel_3dof``).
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


def rov_surge() -> VehicleSpec:
    """Example 1: ROV surge speed (39)–(41), one propeller (u = n|n|)."""
    return VehicleSpec("rov_surge", RovSurgeRegressor(), Identity(1), np.eye(1),
                       ("surge",), ("propeller",), ("T",))


def nomoto_ship() -> VehicleSpec:
    """Example 2: Nomoto ship (42)–(45), one rudder (u = δ), η = ψ."""
    return VehicleSpec("nomoto_ship", NomotoRegressor(), Identity(1, angular=[True]), np.eye(1),
                       ("yaw",), ("rudder",), ("T",))


#: Thruster layout of the 3-DOF vessel (body frame FRD, metres): two aft main thrusters at
#: (x, y) = (−0.8, ±0.4) pushing along x, a bow tunnel thruster at x = +0.8 and a stern one at x = −0.6.
VESSEL_3DOF_GEOMETRY = {"main_x": -0.8, "main_y": 0.4, "bow_x": 0.8, "stern_x": -0.6}


def vessel_3dof_input_matrix(main_y=0.4, bow_x=0.8, stern_x=-0.6, **_unused) -> np.ndarray:
    """B (3 x 4): columns port main, starboard main, bow tunnel, stern tunnel; rows X, Y, N.

    N = x F_y − y F_x for a force (F_x, F_y) applied at (x, y).
    """
    return np.array([
        [1.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 1.0],
        [main_y, -main_y, bow_x, stern_x],  # port main at y = −main_y: N = +main_y F_x
    ])


def vessel_3dof(geometry=None) -> VehicleSpec:
    """A 3-DOF surface vessel with four thrusters (p = 4 > n = 3)."""
    g = dict(VESSEL_3DOF_GEOMETRY, **(geometry or {}))
    return VehicleSpec("vessel_3dof", Vessel3DOFRegressor(), Planar3DOF(), vessel_3dof_input_matrix(**g),
                       ("surge", "sway", "yaw"),
                       ("main_port", "main_starboard", "tunnel_bow", "tunnel_stern"),
                       ("T_main_port", "T_main_starboard", "T_tunnel_bow", "T_tunnel_stern"))


#: Eight-thruster ROV layout (body FRD, metres): four horizontal thrusters at (±0.2, ±0.15, 0) angled
#: 45° (vectored), four vertical ones at (±0.12, ±0.22, 0), all pushing +z for positive command.
ROV_6DOF_GEOMETRY = {"h_x": 0.2, "h_y": 0.15, "v_x": 0.12, "v_y": 0.22, "angle_deg": 45.0}


def rov_6dof_input_matrix(h_x=0.2, h_y=0.15, v_x=0.12, v_y=0.22, angle_deg=45.0) -> np.ndarray:
    """B (6 x 8): each column [f; r × f] for a unit force f applied at r."""
    a = np.radians(angle_deg)
    cols = []
    for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):             # horizontal, vectored
        r = np.array([sx * h_x, sy * h_y, 0.0])
        f = np.array([np.cos(a), -sx * sy * np.sin(a), 0.0])
        cols.append(np.concatenate((f, np.cross(r, f))))
    for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):             # vertical
        r = np.array([sx * v_x, sy * v_y, 0.0])
        f = np.array([0.0, 0.0, 1.0])
        cols.append(np.concatenate((f, np.cross(r, f))))
    return np.array(cols).T


def rov_6dof(geometry=None) -> VehicleSpec:
    """A 6-DOF ROV with eight thrusters (p = 8 > n = 6) and Euler-angle kinematics."""
    g = dict(ROV_6DOF_GEOMETRY, **(geometry or {}))
    names = ("h_fs", "h_fp", "h_as", "h_ap", "v_fs", "v_fp", "v_as", "v_ap")
    return VehicleSpec("rov_6dof", Rov6DOFRegressor(), Euler6DOF(), rov_6dof_input_matrix(**g),
                       ("surge", "sway", "heave", "roll", "pitch", "yaw"), names,
                       tuple("T_" + k for k in names))


VEHICLES = {"rov_surge": rov_surge, "nomoto_ship": nomoto_ship, "vessel_3dof": vessel_3dof,
            "rov_6dof": rov_6dof}


def make_vehicle(name: str) -> VehicleSpec:
    """The :class:`VehicleSpec` of a vehicle key; a clear error for an unknown key."""
    try:
        return VEHICLES[name]()
    except KeyError:
        raise ValueError(f"unknown vehicle {name!r}; choose one of {sorted(VEHICLES)}") from None
