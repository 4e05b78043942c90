"""Guided mattes of a partition of the image: the guided filter of He, Sun & Tang on K masks that sum to 1.

The guided filter (He, Sun & Tang, "Guided image filtering", ECCV 2010;
TPAMI 35(6) 2013, doi:10.1109/TPAMI.2012.213) fits, in every square window
``w_k`` of radius ``r`` (side ``2 r + 1``, clipped at the image border), the
input ``p`` as a linear function of the guide ``I`` (C channels),
``q_i = a_k^T I_i + b_k`` (Eq. 1), by ridge regression with weight ``eps``:

* ``mu_k = mean_k(I)``, ``Sigma_k = mean_k(I I^T) - mu_k mu_k^T`` (C x C),
* ``a_k = (Sigma_k + eps U)^-1 (mean_k(I p) - mu_k mean_k(p))`` (Eq. 14),
* ``b_k = mean_k(p) - a_k^T mu_k`` (Eq. 15),
* ``q_i = mean_i(a)^T I_i + mean_i(b)`` (Eq. 16: the mean over the windows
  that contain pixel ``i``).

``mean_k`` is the box mean over the pixels of ``w_k`` inside the image (He's
reference code: the box sum divided by the number of pixels it holds),
computed from cumulative sums in float64 (:func:`box_mean`).

A mask's edge where the guide has an edge stays sharp (``a_k ~ 1 / contrast``
there), a mask edge inside a flat patch of the guide is smoothed over the
window (``a_k ~ 0``, ``q`` the mask's box mean), and a mask edge a little
beside a guide edge is pulled onto it: the window's best linear fit in the
guide is the guide's step.  That is how a matte follows the image where the
disparity map that made the mask is off by a pixel or two.

:func:`soft_masks` mattes K masks that partition the image (``sum_k m_k = 1``
per pixel): each guided-filtered mask clipped to [0, 1], renormalised to sum
to 1 (where the clipped sum is 0, the original masks).  Where every mask is
constant over the ``4 r + 1`` square around a pixel, each window containing
the pixel has ``a_k = 0`` and ``b_k`` the mask's value, so ``q_i`` is the mask
itself; the original value is kept there exactly rather than its round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter, minimum_filter

from lfbench.core.validate import float_map_problem, is_integer_number, is_real_number

#: The largest window radius a matte may ask for, px.
MAX_RADIUS = 256
#: How far the masks may sum from 1 per pixel and still be a partition.
PARTITION_TOL = 1e-6


def radius_problem(field: str, radius) -> str | None:
    """Why ``radius`` is no window radius (an integer in [1, MAX_RADIUS] px), naming ``field``; None when it is."""
    if not is_integer_number(radius) or not 1 <= int(radius) <= MAX_RADIUS:
        return f"{field} must be an integer in [1, {MAX_RADIUS}] (the window radius, px), got {radius!r}"
    return None


def eps_problem(field: str, eps) -> str | None:
    """Why ``eps`` is no regularisation (a finite number > 0, the guide's units squared), naming ``field``."""
    if not is_real_number(eps) or not math.isfinite(float(eps)) or float(eps) <= 0:
        return f"{field} must be a finite number > 0 (the guide's units squared), got {eps!r}"
    return None


@dataclass(frozen=True)
class Matting:
    """How :func:`lfbench.ops.composite.composite` mattes its masks: the guided filter's ``radius`` (px) and ``eps``."""

    radius: int
    eps: float

    def __post_init__(self):
        for problem in (radius_problem("radius", self.radius), eps_problem("eps", self.eps)):
            if problem:
                raise ValueError(problem)


def box_mean(x: np.ndarray, radius: int) -> np.ndarray:
    """The mean of ``x`` (float64, (H, W) or (H, W, ...)) over each (2 r + 1)^2 window, clipped at the border.

    ``mean_k(x) = sum_{i in w_k} x_i / |w_k|`` with ``w_k`` the pixels of the
    square inside the image: a difference of cumulative sums along each of
    the two image axes, divided by the count of pixels it spans.
    """
    out = np.asarray(x, dtype=np.float64)
    for axis in (0, 1):
        n = out.shape[axis]
        c = np.cumsum(out, axis=axis)
        c = np.concatenate([np.zeros_like(np.take(c, [0], axis=axis)), c], axis=axis)
        hi = np.minimum(np.arange(n) + radius + 1, n)
        lo = np.maximum(np.arange(n) - radius, 0)
        count = (hi - lo).astype(np.float64).reshape([-1 if a == axis else 1 for a in range(out.ndim)])
        out = (np.take(c, hi, axis=axis) - np.take(c, lo, axis=axis)) / count
    return out


def guided_filter(guide: np.ndarray, inputs: np.ndarray, radius: int, eps: float) -> np.ndarray:
    """Each of ``inputs`` ((K, H, W)) guided-filtered by ``guide`` ((H, W) or (H, W, C)): Eq. 14-16 (module docstring).

    The guide's statistics (``mu_k`` and ``(Sigma_k + eps U)^-1``) are
    computed once for the K inputs.  float64 throughout; returns (K, H, W).
    """
    I = np.asarray(guide, dtype=np.float64)
    if I.ndim == 2:
        I = I[..., None]
    C = I.shape[-1]
    mu = box_mean(I, radius)  # mu_k, (H, W, C)
    sigma = box_mean(I[..., :, None] * I[..., None, :], radius) - mu[..., :, None] * mu[..., None, :]
    inv = np.linalg.inv(sigma + eps * np.eye(C))  # (Sigma_k + eps U)^-1, (H, W, C, C)
    out = np.empty(np.shape(inputs), np.float64)
    for k, p in enumerate(np.asarray(inputs, dtype=np.float64)):
        mean_p = box_mean(p, radius)
        cov = box_mean(I * p[..., None], radius) - mu * mean_p[..., None]  # mean_k(I p) - mu_k mean_k(p)
        a = np.einsum("hwij,hwj->hwi", inv, cov)  # Eq. 14
        b = mean_p - np.einsum("hwi,hwi->hw", a, mu)  # Eq. 15
        out[k] = np.einsum("hwi,hwi->hw", box_mean(a, radius), I) + box_mean(b, radius)  # Eq. 16
    return out


def soft_masks(guide: np.ndarray, masks, radius: int, eps: float) -> np.ndarray:
    """K soft alphas (float64 (K, H, W), summing to 1) of the K ``masks`` that partition the image.

    ``alpha_k = clip(q_k, 0, 1) / sum_j clip(q_j, 0, 1)`` with ``q_k`` the
    guided filter of mask ``k`` (:func:`guided_filter`); where that sum is 0,
    the original masks; where every mask is constant over the ``4 r + 1``
    square around a pixel, the original masks exactly (module docstring).

    Parameters
    ----------
    guide : (H, W) or (H, W, C) float array
        The image whose edges the mattes follow (values ~[0, 1]: ``eps`` is in its units squared).
    masks : (K, H, W) float or bool array, K >= 2
        Values in [0, 1] summing to 1 at every pixel (binary or soft).
    radius : int in [1, 256]
        Window radius r, px.
    eps : float > 0
        He et al.'s regularisation: a window whose guide variance is well
        below ``eps`` is treated as flat (the mask is smoothed there), one
        well above it as an edge (the mask follows the guide).
    """
    for problem in (radius_problem("radius", radius), eps_problem("eps", eps)):
        if problem:
            raise ValueError(problem)
    g = np.asarray(guide)
    if g.ndim not in (2, 3):
        raise ValueError(f"guide must be an (H, W) or (H, W, C) image, got shape {g.shape}")
    problem = float_map_problem("guide", guide, [g.shape], single="the guide")
    if problem:
        raise ValueError(problem)
    m = np.asarray(masks)
    if m.ndim != 3 or m.shape[0] < 2 or m.shape[1:] != g.shape[:2]:
        raise ValueError(f"masks must be (K, H, W) with K >= 2 and (H, W) = {g.shape[:2]}, got shape {m.shape}")
    m = m.astype(np.float64)
    if not np.all(np.isfinite(m)) or m.min() < 0 or m.max() > 1:
        raise ValueError(f"masks must hold finite values in [0, 1], got values in [{np.nanmin(m):g}, {np.nanmax(m):g}]")
    total = m.sum(axis=0)
    if np.abs(total - 1).max() > PARTITION_TOL:
        raise ValueError(f"masks must partition the image (sum to 1 at every pixel), got sums in "
                         f"[{total.min():g}, {total.max():g}]")
    size = 4 * radius + 1
    flat = np.all([maximum_filter(x, size, mode="nearest") == minimum_filter(x, size, mode="nearest") for x in m],
                  axis=0)
    q = np.clip(guided_filter(g, m, radius, float(eps)), 0.0, 1.0)
    s = q.sum(axis=0)
    alpha = np.where(s > 0, q / np.where(s > 0, s, 1.0), m)
    return np.where(flat, m, alpha)
