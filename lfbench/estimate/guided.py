"""The guided filter (He, Sun & Tang, "Guided image filtering", TPAMI 35(6) 2013) and a weighted median built on it.

Both estimators use it for edge-aware filtering guided by the centre view:
``flow`` for its weighted-median refinement, ``plane_sweep`` to aggregate
each plane of its cost volume (Hosni et al., TPAMI 2013).  OpenCV's
``cv2.ximgproc.guidedFilter`` lives in the contrib modules, which lfbench
does not require; this one uses ``cv2.boxFilter`` for the window means.

In a window ``w_k`` of radius ``r`` the output is a linear function of the
guide ``I`` (grey or 3 channels), ``q_i = a_k^T I_i + b_k`` (He et al.
Eq. 1), with

* ``a_k = (Sigma_k + eps U)^-1 (mean_k(I p) - mu_k mean_k(p))`` (Eq. 14;
  for a grey guide Eq. 7, ``cov_k(I, p) / (var_k(I) + eps)``),
* ``b_k = mean_k(p) - a_k^T mu_k`` (Eq. 15),
* ``q_i = mean_i(a)^T I_i + mean_i(b)`` (Eq. 16: the mean over the windows
  that contain ``i``).

The guide's statistics (``mu``, the inverse of ``Sigma + eps U``) are computed
once per guide, so filtering another input costs ``2 C + 2`` box filters for
a C-channel guide - what a cost volume of many planes needs.  Channels are
kept planar (one contiguous ``(H, W)`` array each): elementwise arithmetic on
interleaved channels is several times slower.
"""

from __future__ import annotations

import cv2
import numpy as np


class GuidedFilter:
    """``GuidedFilter(guide, radius, eps)(p)``: ``p`` (H, W) filtered with the (H, W) or (H, W, 3) ``guide``.

    ``eps`` is the regularisation of He et al. in the guide's units squared
    (guide values in [0, 1]: ``eps = 1e-4`` keeps edges of contrast ~0.01
    and above).  All arithmetic is float32; borders reflect.
    """

    def __init__(self, guide: np.ndarray, radius: int, eps: float):
        g = np.asarray(guide, dtype=np.float32)
        planes = [g] if g.ndim == 2 else [g[..., c] for c in range(g.shape[-1])]
        if len(planes) not in (1, 3):
            raise ValueError(f"the guide must be (H, W) or (H, W, 3), got shape {g.shape}")
        self._ksize = (2 * int(radius) + 1, 2 * int(radius) + 1)
        self._I = [np.ascontiguousarray(x) for x in planes]
        self._mu = [self._box(x) for x in self._I]
        self._inv = self._inverse_covariance(np.float32(eps))

    def _box(self, x: np.ndarray) -> np.ndarray:
        return cv2.boxFilter(x, -1, self._ksize, borderType=cv2.BORDER_REFLECT)

    def _cov(self, a: int, b: int) -> np.ndarray:
        return self._box(self._I[a] * self._I[b]) - self._mu[a] * self._mu[b]

    def _inverse_covariance(self, eps: np.float32) -> list[list[np.ndarray]]:
        """``(Sigma_k + eps U)^-1`` as a symmetric matrix of ``(H, W)`` planes (by the adjugate for 3 channels)."""
        if len(self._I) == 1:
            return [[1 / (self._cov(0, 0) + eps)]]
        rr, rg, rb = self._cov(0, 0) + eps, self._cov(0, 1), self._cov(0, 2)
        gg, gb, bb = self._cov(1, 1) + eps, self._cov(1, 2), self._cov(2, 2) + eps
        i00, i01, i02 = gg * bb - gb * gb, gb * rb - rg * bb, rg * gb - gg * rb
        i11, i12, i22 = rr * bb - rb * rb, rb * rg - rr * gb, rr * gg - rg * rg
        inv_det = 1 / (rr * i00 + rg * i01 + rb * i02)  # det > 0: Sigma is positive semi-definite, eps > 0
        i00, i01, i02, i11, i12, i22 = (x * inv_det for x in (i00, i01, i02, i11, i12, i22))
        return [[i00, i01, i02], [i01, i11, i12], [i02, i12, i22]]

    def __call__(self, p: np.ndarray) -> np.ndarray:
        p = np.ascontiguousarray(p, dtype=np.float32)
        mean_p = self._box(p)
        cov = [self._box(I * p) - mu * mean_p for I, mu in zip(self._I, self._mu)]  # mean_k(I p) - mu_k mean_k(p)
        a = [sum(row[c] * cov[c] for c in range(len(cov))) for row in self._inv]  # Eq. 14
        b = mean_p - sum(ac * mu for ac, mu in zip(a, self._mu))  # Eq. 15
        return sum(self._box(ac) * I for ac, I in zip(a, self._I)) + self._box(b)  # Eq. 16


def weighted_median(values: np.ndarray, gf: GuidedFilter, weights: np.ndarray | None, levels: int) -> np.ndarray:
    """Outliers of ``values`` replaced by the median of their window, weighted by the guided filter's kernel.

    Ma, Zhang, Yang & Huang, "Constant time weighted median filtering for
    stereo matching and beyond" (ICCV 2013): the guided filter of the
    indicator ``[value in a bin <= k]`` (times ``weights``) is the weighted
    fraction of a window's values in bins up to ``k``, so the weighted median
    lies in the first bin where that fraction reaches 1/2.  The bins are
    ``levels`` quantiles of ``values`` (narrow where values are dense), one
    guided filter each.  A pixel whose own value lies between the quartiles
    of its median's bin keeps it (full precision where it agrees with its
    neighbourhood); any other takes the median of all values in that bin
    (exact for a piecewise-constant map, whose bins hold one value each and
    whose outliers lie outside that value's quartiles).
    """
    values = np.ascontiguousarray(values, dtype=np.float32)
    w = np.ones_like(values) if weights is None else np.ascontiguousarray(weights, dtype=np.float32)
    norm = np.maximum(gf(w), np.float32(1e-3))  # GF is linear, not positive: it can undershoot near 0
    edges = np.unique(np.quantile(values, np.arange(1, levels + 1) / levels, method="inverted_cdf"))
    bins = np.searchsorted(edges, values)  # bin k holds the values in (edges[k - 1], edges[k]]
    median_bin = np.full(values.shape, len(edges) - 1)
    pending = np.ones(values.shape, bool)
    for k in range(len(edges) - 1):
        reached = pending & (gf((bins <= k) * w) >= np.float32(0.5) * norm)
        median_bin[reached] = k
        pending &= ~reached
    q1, q2, q3 = _bin_quartiles(values, bins, len(edges))
    keep = (values >= q1[median_bin]) & (values <= q3[median_bin])
    return np.where(keep, values, q2[median_bin])


def _bin_quartiles(values: np.ndarray, bins: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quartiles of the values in each of the ``n`` bins (every bin holds at least its upper edge).

    The bins are intervals of value in increasing order, so sorting the
    values lays them out bin after bin.
    """
    sorted_values = np.sort(values, axis=None)
    counts = np.bincount(bins.reshape(-1), minlength=n)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return tuple(sorted_values[starts + (q * (counts - 1)) // 4] for q in (1, 2, 3))
