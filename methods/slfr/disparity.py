"""The disparity estimate of ``slfr``: local estimation with reliability, then RGDP (Wang et al., IEEE Access 2018).

As the SLFR authors' code does it (``YingqianWang/Selective-LF-Refocusing``,
``Demo_run.m`` lines 36-38, ``local_dispt_estm.m``, ``RGDP_optm.m``), on the
gray 3x3 views (``rgb2gray`` weights) in 8-bit units (values x 255):

1. **Local estimate** (``local_dispt_estm.m``): for each of ``layers``
   disparities ``s`` evenly spaced in [d_min, d_max] (``Demo_run.m``:
   ``SLOPE = linspace(slope_begin, slope_end, depth_res)``, 20 layers), shift
   every view by Eq. 9 (``I(k - o s)``, ``ImWarp``), take the standard
   deviation over the views (unbiased ``var``, its eq. 2-3) and average it
   over 7x7 pixels (``fspecial('average', 7)``, replicated border); a pixel's
   disparity is the layer of least deviation (eq. 4; ties: the first).
   Layer indices are mapped onto [d_min, d_max] by ``ScaleAdjust.m``, which
   stretches the *found* index range to the whole interval (equal to the
   layers' own values when both end layers occur; where all pixels pick one
   layer, which Matlab turns into 0/0, that layer's value is kept).
2. **Reliability** (its eq. 5-9): ``W`` = the variance over layers of the
   averaged deviations, ``L = log((W + 1e-4) / (min W + 1e-4))``, ``eta = L /
   max L``, reliability ``1 / (1 + exp(-15 (eta - 0.5)))`` (threshold 0.5
   from ``Demo_run.m`` line 36, decay 15 from ``local_dispt_estm.m``).
3. **RGDP** (``RGDP_optm.m``): a median filter of side ``2 ceil(0.005
   max(H, W)) + 1`` (7 at 512 px); 10 steps of reliability-weighted
   averaging over that window with correction ``Z -= 0.1 * 2 (1 - W)(Z -
   Zf)`` (downflow); the reliability dilated by ten 3x3 maximum filters;
   10 steps weighted by the doubt ``1 - W`` with ``Z -= 0.1 * 2 (W - W_0)(Z -
   Zf)`` (backflow).  The windowed filters work on the pixels whose window
   lies inside the image and replicate the outermost of them into the band
   at the border, as ``RGDP_optm.m`` and ``medianfilter.m`` do.

``Demo_run.m`` (line 37) applies ``ScaleAdjust`` a second time to the local estimate,
which changes nothing once its range is [d_min, d_max]; it is left out.
The window filters, the argmin and the variance are :mod:`.filters`' (scipy's and numpy's numbers, compiled).
All in floating point (the code shifts the 8-bit gray views with ``ImWarp`` on
``uint8``, which rounds every shifted view to whole gray levels).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import expit

from lfbench.ops import jit

from .filters import argmin_and_variance, box_mean, dilate3, median
from .resample import mirror2, warp

RGB_TO_GRAY = (0.298936021293775, 0.587043074451121, 0.114020904255103)  # Matlab rgb2gray
COST_WINDOW = 7  # local_dispt_estm.m: fspecial('average', [7, 7])
RELIABILITY_THRESHOLD = 0.5  # Demo_run.m line 36: local_dispt_estm(Image, SLOPE, 0.5)
RELIABILITY_DECAY = 15.0  # local_dispt_estm.m: 1 ./ (1 + exp(-15 (eta - threshold)))
RELIABILITY_EPS = 1e-4  # local_dispt_estm.m, eq. 6 (8-bit units squared)
RGDP_STEPS = 10  # RGDP_optm.m: 10 downflow and 10 backflow iterations, 10 dilations
RGDP_STEP_SIZE = 0.1  # RGDP_optm.m: beta


def local_estimate(gray: np.ndarray, offsets: np.ndarray, layers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step 1-2: ``(disparity, reliability)`` (H, W) from gray views (N, H, W) at ``offsets`` (N, 2)."""
    N, H, W = gray.shape
    cost = np.empty((len(layers), H, W), np.float64)
    margin = int(np.ceil(np.abs(offsets).max() * np.abs(layers).max())) + 2
    padded = np.moveaxis(mirror2(np.moveaxis(gray, 0, -1), margin), -1, 0).copy() if jit.enabled() else None
    for n, s in enumerate(layers):
        if padded is not None:  # compiled: the same warps and variance, pixel by pixel
            dev = np.empty((H, W), np.float64)
            taps = _bilinear_taps(-offsets * s, margin)
            jit.map_threads(lambda r: _deviation_rows(padded, taps, dev, r),
                            [(a, min(a + 64, H)) for a in range(0, H, 64)])
        else:
            shifted = np.stack([warp(g, -o[0] * s, -o[1] * s) for g, o in zip(gray, offsets)])  # Eq. 9 at s
            dev = np.sqrt(np.var(shifted.astype(np.float64), axis=0, ddof=1))
        cost[n] = box_mean(dev, COST_WINDOW)
    if len(layers) > 1:  # the first layer of least deviation; W of eq. 5, the variance over the layers
        index, w = argmin_and_variance(cost)
    else:
        index, w = np.zeros((H, W), np.int64), np.zeros((H, W))
    disparity = _scale_adjust(index, layers)
    lw = np.log((w + RELIABILITY_EPS) / (w.min() + RELIABILITY_EPS))
    top = lw.max()
    eta = lw / top if top > 0 else np.zeros_like(lw)
    return disparity, expit(RELIABILITY_DECAY * (eta - RELIABILITY_THRESHOLD))


def _scale_adjust(index: np.ndarray, layers: np.ndarray) -> np.ndarray:
    """``ScaleAdjust(index, d_min, d_max)``: the found index range stretched linearly onto [d_min, d_max]."""
    lo, hi = int(index.min()), int(index.max())
    if lo == hi:
        return np.full(index.shape, float(layers[lo]))
    return float(layers[0]) + (index - lo) * (float(layers[-1]) - float(layers[0])) / (hi - lo)


def _replicate_border(a: np.ndarray, r: int) -> np.ndarray:
    """The band of width r at the border takes the nearest pixel of the inner part (``repmat`` in ``RGDP_optm.m``)."""
    if r > 0:
        a[:r] = a[r]
        a[-r:] = a[-r - 1]
        a[:, :r] = a[:, r : r + 1]
        a[:, -r:] = a[:, -r - 1 : -r]
    return a


def _weighted_mean(z: np.ndarray, w: np.ndarray, size: int) -> np.ndarray:
    """``sum(w z) / sum(w)`` over the ``size`` window of every inner pixel, border band replicated."""
    num = box_mean(w * z, size)
    den = box_mean(w, size)
    out = np.where(den > 0, num / np.where(den > 0, den, 1.0), z)
    return _replicate_border(out, size // 2)


def _flow(z: np.ndarray, w: np.ndarray, gain: np.ndarray, size: int) -> np.ndarray:
    """``RGDP_STEPS`` times ``z <- z - 2 beta gain (z - Zf)``, ``Zf`` the ``w``-weighted mean of ``z`` over the
    ``size`` window (:func:`_weighted_mean`)."""
    step = RGDP_STEP_SIZE * 2
    if not jit.enabled():
        for _ in range(RGDP_STEPS):
            z = z - step * gain * (z - _weighted_mean(z, w, size))
        return z
    den = box_mean(w, size)  # the same every step
    for _ in range(RGDP_STEPS):
        out = np.empty_like(z)
        _flow_step(z, (box_mean(w * z, size), den, gain), (step, size // 2), out)
        z = out
    return z


def rgdp(disparity: np.ndarray, reliability: np.ndarray) -> np.ndarray:
    """Step 3: reliability-guided disparity propagation (``RGDP_optm.m``)."""
    H, W = disparity.shape
    size = 2 * math.ceil(0.005 * max(H, W)) + 1
    if min(H, W) < size:
        return disparity.astype(np.float64)
    z = _replicate_border(median(np.asarray(disparity, np.float64), size), size // 2)
    w = np.asarray(reliability, np.float64)
    z = _flow(z, w, 1 - w, size)  # downflow (its Algorithm 1)
    w0 = w
    for _ in range(RGDP_STEPS):  # dilation: 3x3 maximum of the inner pixels, the border kept
        grown = dilate3(w)
        w = w.copy()
        w[1:-1, 1:-1] = grown[1:-1, 1:-1]
    return _flow(z, 1 - w, w - w0, size)  # backflow (its Algorithm 2), weighted by the doubt 1 - W


@jit.compiled
def _flow_step(z, fields, coef, out):
    """One step of :func:`_flow`, compiled: ``fields = (box(w z), box(w), gain)``, ``coef = (2 beta, r)``;
    ``Zf = box(w z) / box(w)`` (``z`` where ``box(w) = 0``) at the pixel clamped into the inner part ``r .. H - 1
    - r`` (:func:`_replicate_border`), then ``z - (2 beta gain) (z - Zf)`` in numpy's order."""
    num, den, gain = fields
    step, r = coef
    H, W = z.shape
    for y in range(H):
        cy = min(max(y, r), H - 1 - r)
        for x in range(W):
            cx = min(max(x, r), W - 1 - r)
            d = den[cy, cx]
            zf = num[cy, cx] / d if d > 0 else z[cy, cx]
            out[y, x] = z[y, x] - step * gain[y, x] * (z[y, x] - zf)


def estimate_disparity(views: np.ndarray, offsets: np.ndarray, layers: np.ndarray) -> np.ndarray:
    """The centre view's disparity from the 3x3 views ``(N, H, W, 3)`` (8-bit units) at ``offsets`` (N, 2)."""
    gray = np.tensordot(views, np.asarray(RGB_TO_GRAY, np.float32), axes=([3], [0])).astype(np.float32)
    disparity, reliability = local_estimate(gray, offsets, layers)
    return rgdp(disparity, reliability)


def _bilinear_taps(shifts: np.ndarray, margin: int) -> tuple:
    """:func:`warp`'s taps of each view's shift ``(dy, dx)`` read from the views mirrored by ``margin``: the corner
    ``(margin + floor(dy), margin + floor(dx))`` and the weights ``float32(wy wx)`` of its four neighbours."""
    corner = np.empty((len(shifts), 2), np.int64)
    weights = np.zeros((len(shifts), 4), np.float32)
    for k, (dy, dx) in enumerate(np.asarray(shifts, np.float64)):
        by, bx = math.floor(dy), math.floor(dx)
        fy, fx = dy - by, dx - bx
        corner[k] = margin + by, margin + bx
        weights[k] = [(1 - fy) * (1 - fx), (1 - fy) * fx, fy * (1 - fx), fy * fx]
    return corner, weights


@jit.compiled
def _deviation_rows(padded, taps, dev, rows):
    """Rows ``r0 .. r1`` of ``std(warp(g_k, dy_k, dx_k))`` over the views (unbiased), compiled: ``padded`` the gray
    views (N, H, W) mirrored, ``taps`` from :func:`_bilinear_taps`; :func:`shifted_slice`'s sums and ``np.var``'s
    in their order (the same result)."""
    corner, weights = taps
    N, W = padded.shape[0], dev.shape[1]
    v = np.empty((N, W), np.float32)
    mean, ss = np.empty(W), np.empty(W)
    for y in range(rows[0], rows[1]):
        for k in range(N):
            row, first = v[k], True
            for t in range(4):
                w = weights[k, t]
                if w == 0:
                    continue
                src = padded[k, corner[k, 0] + y + t // 2, corner[k, 1] + t % 2 : corner[k, 1] + t % 2 + W]
                if first:
                    for x in range(W):
                        row[x] = src[x] if w == 1 else src[x] * w
                    first = False
                else:
                    for x in range(W):
                        row[x] += src[x] * w
        mean[:] = 0.0  # view by view over the whole row (vectorised), each pixel's sums in np.var's order
        for k in range(N):
            for x in range(W):
                mean[x] += np.float64(v[k, x])
        ss[:] = 0.0
        for x in range(W):
            mean[x] /= N
        for k in range(N):
            for x in range(W):
                d = np.float64(v[k, x]) - mean[x]
                ss[x] += d * d
        for x in range(W):
            dev[y, x] = np.sqrt(ss[x] / (N - 1))
