"""Batched solves of many small symmetric positive definite systems.

``np.linalg.solve`` on a ``(F, K, K)`` stack factorises one matrix per LAPACK
call; for thousands of 20 x 20 systems the per-call cost dominates.
:func:`solve_spd` runs the Cholesky factorisation and both triangular
substitutions column by column, each step vectorised over the whole batch
(the batch is the last, contiguous axis): K steps of numpy work instead of F
LAPACK calls.  In float64 it is no faster than LAPACK (numpy's float64
einsum reductions are slower), so it is meant for float32 stacks.

    G = L L^T,  L_jj = sqrt(G_jj - sum_{k<j} L_jk^2),
    L_ij = (G_ij - sum_{k<j} L_ik L_jk) / L_jj  (i > j);
    L y = b (forward), L^T x = y (backward).

A matrix whose pivot is not positive and finite (not positive definite to the
working precision) is solved again by ``np.linalg.solve`` (LU with pivoting),
so the result is never NaN where LU has one.  Used by FDL's calibration, whose
ridge Gram matrices ``A^H A + R`` are positive definite by construction.
"""

from __future__ import annotations

import numpy as np

__all__ = ["solve_spd"]


def solve_spd(G: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``x`` with ``G x = b`` for a stack of SPD matrices ``G (..., K, K)`` and ``b (..., K, R)``.

    float32 or float64 (the result has ``G``'s dtype).  ValueError for shapes
    that do not match.
    """
    G = np.asarray(G)
    b = np.asarray(b)
    if G.ndim < 2 or G.shape[-1] != G.shape[-2]:
        raise ValueError(f"solve_spd: G must be a stack of square matrices (..., K, K), got shape {G.shape}")
    if b.ndim != G.ndim or b.shape[:-1] != G.shape[:-1]:
        raise ValueError(f"solve_spd: b must be (..., K, R) with G's leading shape {G.shape[:-1]}, got {b.shape}")
    dtype = G.dtype if G.dtype in (np.float32, np.float64) else np.float64
    lead, K, R = G.shape[:-2], G.shape[-1], b.shape[-1]
    F = int(np.prod(lead, dtype=np.int64))
    # batch last: every slice below is a contiguous row of F values
    Gt = np.ascontiguousarray(G.reshape(F, K, K).transpose(1, 2, 0), dtype=dtype)
    bt = np.ascontiguousarray(b.reshape(F, K, R).transpose(1, 2, 0), dtype=dtype)
    L = np.zeros_like(Gt)
    bad = np.zeros(F, bool)
    with np.errstate(invalid="ignore", divide="ignore"):
        for j in range(K):
            Lj = L[j, :j]  # (j, F)
            d = Gt[j, j] - np.einsum("kf,kf->f", Lj, Lj) if j else Gt[j, j].copy()
            bad |= ~(d > 0) | ~np.isfinite(d)
            ljj = np.sqrt(np.where(bad, 1, d))
            L[j, j] = ljj
            if j < K - 1:
                off = Gt[j + 1 :, j] - np.einsum("ikf,kf->if", L[j + 1 :, :j], Lj) if j else Gt[j + 1 :, j]
                L[j + 1 :, j] = off / ljj
        y = np.empty_like(bt)
        for j in range(K):
            s = bt[j] - np.einsum("kf,krf->rf", L[j, :j], y[:j]) if j else bt[j]
            y[j] = s / L[j, j]
        x = np.empty_like(bt)
        for j in range(K - 1, -1, -1):
            s = y[j] - np.einsum("kf,krf->rf", L[j + 1 :, j], x[j + 1 :]) if j < K - 1 else y[j]
            x[j] = s / L[j, j]
    out = x.transpose(2, 0, 1)
    bad |= ~np.isfinite(out).all(axis=(1, 2))
    if bad.any():  # not positive definite at this precision: LU with pivoting for those
        out = np.array(out)
        out[bad] = np.linalg.solve(G.reshape(F, K, K)[bad].astype(dtype), b.reshape(F, K, R)[bad].astype(dtype))
    return out.reshape(*lead, K, R)
