"""The plant's thrust mapping: the generalised force of each thruster, from its position and direction.

A thruster at r = (x, y, z) (body FRD, m) with force f = (X, Y, Z) per unit command produces the force
f and the moment r × f about the origin of the body frame, written out component by component:

    K = y Z − z Y,    M = z X − x Z,    N = x Y − y X.

The 3-DOF surface vessel keeps (X, Y, N), the 6-DOF vehicle all six. This is the plant's own
computation from :mod:`marine_vehicle_data`; the controller computes its B separately, and
``test/test_vehicle_data_agreement.py`` checks that the two agree. Numpy only.
"""

from __future__ import annotations

import numpy as np

#: Generalised-force components by DOF name.
_COMPONENTS = ("surge", "sway", "heave", "roll", "pitch", "yaw")


def thruster_wrench(position, direction):
    """(X, Y, Z, K, M, N) of one thruster at unit command."""
    x, y, z = (float(c) for c in position)
    fx, fy, fz = (float(c) for c in direction)
    return (fx, fy, fz, y * fz - z * fy, z * fx - x * fz, x * fy - y * fx)


def thrust_matrix(thrusters, dof_names):
    """The (n, p) map from thruster commands to the generalised forces of ``dof_names``.

    Args:
        thrusters: sequence of :class:`marine_vehicle_data.Thruster` (p of them).
        dof_names: names of the n DOF kept, from ``surge, sway, heave, roll, pitch, yaw``.
    """
    rows = [_COMPONENTS.index(name) for name in dof_names]
    cols = [thruster_wrench(t.position, t.direction) for t in thrusters]
    return np.array([[col[r] for col in cols] for r in rows])
