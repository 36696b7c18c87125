"""Set-points that arrive one component at a time (from topics), held on the measured state until then.

Until a set-point for a component arrives, that component holds the value measured at the first
control step (the vehicle keeps its speed / heading). A scalar topic sets one component
(:meth:`HeldSetpoint.set`), a pose or twist all of them (:meth:`HeldSetpoint.set_all`); the last one
received wins per component. Numpy only.
"""

from __future__ import annotations

from typing import Dict, Optional

import numpy as np


class HeldSetpoint:
    """Args:
    n: number of DOF.
    """

    def __init__(self, n: int):
        self.n = int(n)
        self.base: Optional[np.ndarray] = None          # measured v or η at the first step (n,)
        self.overrides: Dict[int, float] = {}            # DOF index → set-point (core frame)

    def set(self, index: int, value: float) -> bool:
        """Set component ``index`` to ``value``; True when that changed it."""
        changed = self.overrides.get(index) != value
        self.overrides[index] = float(value)
        return changed

    def set_all(self, values) -> bool:
        """Set every component to ``values`` (n,) (a pose or twist set-point); True when that changed any."""
        values = np.asarray(values, float).reshape(self.n)
        changed = [self.set(i, float(x)) for i, x in enumerate(values)]
        return any(changed)

    def value(self, measured) -> np.ndarray:
        """The set-point (n,); the first call fixes the base at ``measured`` (n,)."""
        if self.base is None:
            self.base = np.array(measured, float).reshape(self.n)
        sp = self.base.copy()
        for index, value in self.overrides.items():
            sp[index] = value
        return sp
