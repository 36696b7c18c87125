"""Input checks shared by the core: finite values, shapes, positivity.

Each function returns a fresh ``float64`` array so callers never alias user data.
"""

from __future__ import annotations

import numpy as np

from .errors import GainError, NonFiniteError, ShapeError


def vector(x, n: int, name: str) -> np.ndarray:
    """Return ``x`` as a finite float vector of shape ``(n,)`` (a scalar is accepted when n == 1)."""
    try:
        a = np.array(x, dtype=float).reshape(-1) if np.ndim(x) <= 1 else None
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name}: expected {n} numbers, got {x!r}") from exc
    if a is None or a.shape != (n,):
        raise ShapeError(f"{name}: expected shape ({n},), got shape {np.shape(x)}")
    if not np.all(np.isfinite(a)):
        raise NonFiniteError(f"{name}: non-finite value in {a.tolist()}")
    return a


def matrix(x, shape: tuple[int, int], name: str) -> np.ndarray:
    """Return ``x`` as a finite float matrix of the given shape."""
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name}: expected a {shape[0]}x{shape[1]} matrix, got {x!r}") from exc
    if a.shape != tuple(shape):
        raise ShapeError(f"{name}: expected shape {tuple(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise NonFiniteError(f"{name}: non-finite entry")
    return a


def gain_matrix(x, n: int, name: str, *, strict: bool) -> np.ndarray:
    """A symmetric gain matrix from a scalar, a diagonal (n,) or a full (n, n) input.

    ``strict=True`` requires positive definiteness (K > 0), ``strict=False`` semidefiniteness (K ≥ 0),
    as the paper states for each gain.
    """
    a = np.array(x, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.ndim == 1:
        a = np.diag(vector(a, n, name))
    a = matrix(a, (n, n), name)
    if not np.allclose(a, a.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(a).max())):
        raise GainError(f"{name}: gain matrix must be symmetric")
    eig = np.linalg.eigvalsh(a)
    if strict and eig.min() <= 0.0:
        raise GainError(f"{name}: must be positive definite (> 0); smallest eigenvalue {eig.min():g}")
    if not strict and eig.min() < -1e-12:
        raise GainError(f"{name}: must be positive semidefinite (≥ 0); smallest eigenvalue {eig.min():g}")
    return a


def positive_vector(x, n: int, name: str) -> np.ndarray:
    """A finite vector of strictly positive entries (time constants, adaptation gains α_i)."""
    a = np.array(x, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    a = vector(a, n, name)
    if np.any(a <= 0.0):
        raise GainError(f"{name}: every entry must be > 0, got {a.tolist()}")
    return a


def positive_scalar(x, name: str) -> float:
    """A finite scalar > 0."""
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name}: expected a number, got {x!r}") from exc
    if not np.isfinite(v):
        raise NonFiniteError(f"{name}: non-finite value {v}")
    if v <= 0.0:
        raise GainError(f"{name}: must be > 0, got {v:g}")
    return v
