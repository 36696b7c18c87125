"""Exception hierarchy of the numerical core.

Every error the core raises for bad input is a subclass of :class:`CoreError` *and* of the matching
built-in (``ValueError`` or ``ArithmeticError``), so callers may catch either.
"""


class CoreError(Exception):
    """Base class of every error raised by :mod:`marine_adaptive_control.core`."""


class NonFiniteError(CoreError, ValueError):
    """An input holds NaN or infinity."""


class ShapeError(CoreError, ValueError):
    """An array input has the wrong shape."""


class RankError(CoreError, ValueError):
    """The input matrix B(v) is not of full row rank, so B⁺ = Bᵀ(BBᵀ)⁻¹ does not exist."""


class GainError(CoreError, ValueError):
    """A gain, time constant or sample time is not (strictly) positive where the paper requires it."""


class SingularityError(CoreError, ArithmeticError):
    """J(η) is (close to) singular: pitch θ near ±90° (Section 3.2)."""
