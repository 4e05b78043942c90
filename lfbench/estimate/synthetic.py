"""Analytic light fields with known disparity, for the estimators' benchmark and tests.

:func:`two_planes`: a textured background plane at ``d_far`` and a textured
square at ``d_near`` in front of it (an occlusion edge on all four sides).
Each texture is band-limited noise, so the exact Fourier shift theorem makes
every view: a point at centre pixel ``p`` of disparity ``d`` appears at
``p - o d`` in the view at offset ``o`` (README "Conventions").  The square's
edges are anti-aliased by exact pixel coverage, and the ground truth of the
centre view is ``d_near`` where the square covers at least half a pixel.
"""

from __future__ import annotations

import math

import numpy as np

from lfbench.core.geometry import centre_index
from lfbench.core.lightfield import LightField


def band_limited_texture(shape: tuple[int, int], *, seed: int, sigma: float = 0.08) -> np.ndarray:
    """``(H, W, 3)`` noise in [0, 1] with a Gaussian spectrum of ``sigma`` cycles per px (periodic)."""
    rng = np.random.default_rng(seed)
    F = np.fft.fft2(rng.random((*shape, 3)), axes=(0, 1))
    fy = np.fft.fftfreq(shape[0])[:, None, None]
    fx = np.fft.fftfreq(shape[1])[None, :, None]
    F *= np.exp(-(fy**2 + fx**2) / (2 * sigma**2))
    tex = np.real(np.fft.ifft2(F, axes=(0, 1)))
    return (tex - tex.min()) / (tex.max() - tex.min())


def _shifted(F: np.ndarray, dy: float, dx: float) -> np.ndarray:
    """The texture of spectrum ``F`` moved by ``(dy, dx)`` px: ``J(k) = I(k - shift)`` (shift theorem)."""
    fy = np.fft.fftfreq(F.shape[0])[:, None, None]
    fx = np.fft.fftfreq(F.shape[1])[None, :, None]
    return np.real(np.fft.ifft2(F * np.exp(-2j * np.pi * (fy * dy + fx * dx)), axes=(0, 1)))


def _coverage(n: int, lo: float, hi: float) -> np.ndarray:
    """Fraction of each pixel ``[k - 1/2, k + 1/2)`` inside ``[lo, hi)``."""
    k = np.arange(n, dtype=np.float64)
    return np.clip(np.minimum(k + 0.5, hi) - np.maximum(k - 0.5, lo), 0.0, 1.0)


def two_planes(
    views: int = 5, size: int = 128, *, d_far: float = -0.5, d_near: float = 1.0, seed: int = 0
) -> LightField:
    """A ``views x views`` light field of ``size^2`` px: a square at ``d_near`` over a plane at ``d_far``.

    The square spans the middle half of the centre view.  Returns a
    LightField with every view's ground-truth disparity.
    """
    c = centre_index(views, views)[0]
    pad = int(math.ceil(max(abs(d_far), abs(d_near)) * c)) + 8
    big = size + 2 * pad
    far = np.fft.fft2(band_limited_texture((big, big), seed=seed), axes=(0, 1))
    near = np.fft.fft2(0.15 + 0.7 * band_limited_texture((big, big), seed=seed + 1)[..., ::-1], axes=(0, 1))
    lo, hi = size / 4 - 0.5, 3 * size / 4 - 0.5  # the square in the centre view, pixel-centre coordinates
    out = np.empty((views, views, size, size, 3), np.float32)
    disp = np.empty((views, views, size, size), np.float32)
    crop = np.s_[pad : pad + size, pad : pad + size]
    for i in range(views):
        for j in range(views):
            oy, ox = i - c, j - c
            m = np.outer(_coverage(size, lo - oy * d_near, hi - oy * d_near), _coverage(size, lo - ox * d_near, hi - ox * d_near))
            b = _shifted(far, -oy * d_far, -ox * d_far)[crop]
            f = _shifted(near, -oy * d_near, -ox * d_near)[crop]
            out[i, j] = m[..., None] * f + (1 - m[..., None]) * b
            disp[i, j] = np.where(m >= 0.5, d_near, d_far)
    return LightField.from_arrays(out, disparity=disp, meta={"scene": "two_planes"})
