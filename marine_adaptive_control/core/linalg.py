"""The right Moore–Penrose pseudo-inverse B⁺ = Bᵀ(BBᵀ)⁻¹ (footnote to (17)) and its time derivative."""

from __future__ import annotations

import numpy as np

from .errors import NonFiniteError, RankError

#: Largest accepted condition number of B Bᵀ; beyond it B is treated as rank deficient.
MAX_CONDITION = 1e10


def right_pinv(B: np.ndarray) -> np.ndarray:
    """Right pseudo-inverse of a full-row-rank ``B`` (shape (n, p), p ≥ n): B⁺ = Bᵀ(BBᵀ)⁻¹, so B B⁺ = I.

    Raises :class:`RankError` when B has more rows than columns or BBᵀ is singular.
    """
    n, p = B.shape
    if p < n:
        raise RankError(f"B is {n}x{p}: needs at least as many actuators (p={p}) as DOF (n={n})")
    if not np.all(np.isfinite(B)):
        raise NonFiniteError("B: non-finite entry")
    BBt = B @ B.T
    cond = np.linalg.cond(BBt)
    if not np.isfinite(cond) or cond > MAX_CONDITION:
        raise RankError(f"B is not of full row rank (cond(BBᵀ) = {cond:.3g}); B⁺ = Bᵀ(BBᵀ)⁻¹ does not exist")
    return np.linalg.solve(BBt, B).T


def right_pinv_dot(B: np.ndarray, B_dot: np.ndarray, B_pinv: np.ndarray) -> np.ndarray:
    """d/dt B⁺ for B⁺ = Bᵀ(BBᵀ)⁻¹:  Ḃᵀ(BBᵀ)⁻¹ − B⁺(ḂBᵀ + BḂᵀ)(BBᵀ)⁻¹."""
    BBt_inv = np.linalg.inv(B @ B.T)
    return B_dot.T @ BBt_inv - B_pinv @ (B_dot @ B.T + B @ B_dot.T) @ BBt_inv


def expm(A: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a 20-term Taylor series (small matrices only).

    Used once per reference model to discretise it exactly; accurate to ~1e-15 relative for ‖A‖ ≲ 1e3.
    """
    norm = np.abs(A).sum(axis=1).max()
    s = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    X = A / (2.0 ** s)
    term = np.eye(A.shape[0])
    out = term.copy()
    for k in range(1, 21):
        term = term @ X / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out
