"""The guided filter against a direct implementation of He et al.'s equations, and the weighted median's edges."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.ndimage as ndi

from lfbench.estimate.guided import GuidedFilter, weighted_median


def _reference(guide: np.ndarray, p: np.ndarray, r: int, eps: float) -> np.ndarray:
    """He et al. Eq. 14-16 pixel by pixel in float64 (scipy's 'reflect' is OpenCV's BORDER_REFLECT)."""
    box = lambda x: ndi.uniform_filter(x, size=2 * r + 1, mode="reflect")  # noqa: E731
    I = guide.astype(np.float64).reshape(*guide.shape[:2], -1)
    p = p.astype(np.float64)
    C = I.shape[-1]
    mu = np.stack([box(I[..., c]) for c in range(C)], -1)
    sigma = np.stack([[box(I[..., a] * I[..., b]) - mu[..., a] * mu[..., b] for b in range(C)] for a in range(C)], -1)
    sigma = np.moveaxis(sigma, 0, -2) + eps * np.eye(C)
    cov = np.stack([box(I[..., c] * p) for c in range(C)], -1) - mu * box(p)[..., None]
    a = np.linalg.solve(sigma, cov[..., None])[..., 0]
    b = box(p) - np.sum(a * mu, -1)
    return np.sum(np.stack([box(a[..., c]) for c in range(C)], -1) * I, -1) + box(b)


@pytest.mark.parametrize("channels", [1, 3])
@pytest.mark.parametrize("radius, eps", [(1, 1e-4), (4, 1e-2)])
def test_guided_filter_matches_the_equations(channels, radius, eps):
    rng = np.random.default_rng(3)
    guide = rng.random((40, 33, channels)).astype(np.float32)
    guide[:, 15:] += 0.5  # an edge
    p = rng.random((40, 33)).astype(np.float32)
    g = guide[..., 0] if channels == 1 else guide
    out = GuidedFilter(g, radius, eps)(p)
    assert out.dtype == np.float32 and out.shape == p.shape
    np.testing.assert_allclose(out, _reference(guide, p, radius, eps), atol=2e-4)


def test_weighted_median_removes_outliers_and_keeps_the_guides_edge():
    clean = np.where(np.arange(64)[None, :] < 30, 0.2, 1.4).repeat(48, 0).astype(np.float32)
    noisy = clean.copy()
    rng = np.random.default_rng(0)
    spikes = rng.random(clean.shape) < 0.1
    noisy[spikes] = rng.uniform(-3, 3, spikes.sum())
    guide = np.where(clean > 1, 0.8, 0.1).astype(np.float32)
    out = weighted_median(noisy, GuidedFilter(guide, 3, 1e-4), None, 64)
    assert np.abs(out - clean).max() < 0.05  # every spike gone, the step not blurred
    blurred = ndi.uniform_filter(noisy, 7)  # what a plain mean would do: neither
    assert np.abs(blurred - clean).max() > 0.3
