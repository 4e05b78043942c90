"""lfbench.ops.linalg.solve_spd against LAPACK (np.linalg.solve) on random and hard stacks."""

import numpy as np
import pytest

from lfbench.ops.linalg import solve_spd


def _spd(rng, F, K, dtype, ridge=1.0):
    A = rng.standard_normal((F, K + 5, K))
    return (A.transpose(0, 2, 1) @ A + ridge * np.eye(K)).astype(dtype)


@pytest.mark.parametrize("dtype,tol", [(np.float32, 2e-4), (np.float64, 1e-10)])
@pytest.mark.parametrize("K,R", [(1, 1), (2, 3), (20, 2), (7, 12)])
def test_matches_lapack(dtype, tol, K, R):
    rng = np.random.default_rng(K * 100 + R)
    G = _spd(rng, 300, K, dtype)
    b = rng.standard_normal((300, K, R)).astype(dtype)
    ref = np.linalg.solve(G.astype(np.float64), b.astype(np.float64))
    x = solve_spd(G, b)
    assert x.dtype == dtype and x.shape == b.shape
    assert np.abs(x - ref).max() <= tol * max(1.0, np.abs(ref).max())


def test_leading_batch_shape_is_kept():
    rng = np.random.default_rng(1)
    G = _spd(rng, 12, 4, np.float64).reshape(3, 4, 4, 4)
    b = rng.standard_normal((3, 4, 4, 2))
    assert np.allclose(solve_spd(G, b), np.linalg.solve(G, b), atol=1e-10)


def test_indefinite_matrices_fall_back_to_lu():
    """A symmetric indefinite (but invertible) matrix in the stack is solved by LU, not left as NaN."""
    rng = np.random.default_rng(2)
    G = _spd(rng, 10, 5, np.float64)
    G[3] = np.diag([1.0, -2.0, 3.0, 4.0, 5.0])
    G[7] = np.array(G[7]) - 1e6 * np.eye(5)  # negative definite
    b = rng.standard_normal((10, 5, 2))
    x = solve_spd(G, b)
    assert np.isfinite(x).all()
    assert np.allclose(x, np.linalg.solve(G, b), atol=1e-9)


def test_ill_conditioned_ridge_gram_float32():
    """Near-equal layers (the FDL calibration's Gram): nearly singular A^H A, ridge-regularised."""
    rng = np.random.default_rng(3)
    F, N, K = 256, 25, 20
    phase = rng.uniform(0, 0.05, (F, N, 1)) * np.linspace(0, 1, K)  # columns nearly parallel
    A = np.concatenate([np.cos(phase), np.sin(phase)], axis=1)
    G = (A.transpose(0, 2, 1) @ A + 0.5 * np.eye(K)).astype(np.float32)
    b = rng.standard_normal((F, K, 2)).astype(np.float32)
    ref = np.linalg.solve(G.astype(np.float64), b.astype(np.float64))
    x = solve_spd(G, b)
    rel = np.abs(x - ref).max() / np.abs(ref).max()
    lapack32 = np.abs(np.linalg.solve(G, b) - ref).max() / np.abs(ref).max()
    assert rel <= max(1e-4, 20 * lapack32)


@pytest.mark.parametrize("G,b", [(np.zeros((3, 4, 5)), np.zeros((3, 4, 1))), (np.zeros((3, 4, 4)), np.zeros((2, 4, 1))),
                                 (np.zeros((4,)), np.zeros((4, 1)))])
def test_bad_shapes_are_refused(G, b):
    with pytest.raises(ValueError, match="solve_spd"):
        solve_spd(G, b)
