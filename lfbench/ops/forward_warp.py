"""Forward warping of a disparity map into another view (the view synthesis of Alain & Smolic 2021, Sec. 3).

Used by ``spatio_angular`` to give every view its own disparity map (its
own alpha_d masks) from the centre view's.  Sign convention of
:mod:`lfbench.core.geometry`: a point at centre pixel ``p`` with disparity
``d`` appears in the view at offset ``o`` at ``p - o d``.
"""

from __future__ import annotations

import numpy as np

from lfbench.ops import jit


def _fill_line(buf: np.ndarray, axis: int) -> np.ndarray:
    """Holes (-inf) take the farther (smaller d) of their nearest valid neighbours along ``axis``.

    The nearest valid index on either side comes from running max/min of the
    valid positions over the whole array; the values are read at the holes
    only (a few per cent of a warped view), so the cost is two accumulates.
    """
    a = np.ascontiguousarray(np.moveaxis(buf, axis, -1))
    valid = np.isfinite(a)
    if valid.all():
        return buf
    L = a.shape[-1]
    ar = np.arange(L, dtype=np.int32)
    left = np.maximum.accumulate(np.where(valid, ar, -1), axis=-1)
    right = np.minimum.accumulate(np.where(valid, ar, L)[..., ::-1], axis=-1)[..., ::-1]
    rows, cols = np.nonzero(~valid.reshape(-1, L))
    flat = a.reshape(-1, L)
    lh = left.reshape(-1, L)[rows, cols]
    rh = right.reshape(-1, L)[rows, cols]
    lv = np.where(lh >= 0, flat[rows, np.clip(lh, 0, L - 1)], np.inf)
    rv = np.where(rh < L, flat[rows, np.clip(rh, 0, L - 1)], np.inf)
    fill = np.minimum(lv, rv)
    out = flat.copy()
    out[rows, cols] = np.where(np.isfinite(fill), fill, -np.inf)
    return np.moveaxis(out.reshape(a.shape), -1, axis)


def warp_disparity(D: np.ndarray, offset, shift) -> np.ndarray:
    """View ``offset``'s own disparity map, forward-warped from the centre's ``D`` (:func:`warp_disparity_reference`;
    compiled when :func:`lfbench.ops.jit.enabled`, equal to it)."""
    if jit.enabled():
        return jit.warp_disparity(D, offset, shift)
    return warp_disparity_reference(D, offset, shift)


def warp_disparity_reference(D: np.ndarray, offset, shift) -> np.ndarray:
    """View ``offset``'s own disparity map, forward-warped from the centre's ``D`` (numpy).

    Coordinates are those of the view shifted by the integer ``shift`` (px;
    ``J(k) = I(k - shift)``): centre pixel ``p`` of disparity ``d`` lands at
    ``round(p - o d + shift)``.  Where several land on one pixel the nearest
    (largest d) wins (z-buffer: it occludes the others).  Holes - pixels the
    centre cannot see (disocclusions, the image border) and rounding cracks
    - take the farther of their nearest filled neighbours along the offset's
    main axis (disoccluded content is background), then along the other
    axis; what is left (no neighbour) takes the centre's value at that pixel.
    Cost: one z-buffered scatter and the hole fill.
    """
    D = np.asarray(D, dtype=np.float64)
    H, W = D.shape
    oy, ox = (float(v) for v in offset)
    sy, sx = (float(v) for v in shift)
    if oy == 0 and ox == 0 and sy == 0 and sx == 0:
        return D.copy()
    D32 = D.astype(np.float32)
    ty = np.rint(np.arange(H, dtype=np.float32)[:, None] + np.float32(sy) - np.float32(oy) * D32).astype(np.int32)
    tx = np.rint(np.arange(W, dtype=np.float32)[None, :] + np.float32(sx) - np.float32(ox) * D32).astype(np.int32)
    ok = (ty >= 0) & (ty < H) & (tx >= 0) & (tx < W)
    buf = np.full(H * W, -np.inf)  # float64: the values stay D's own, so they fall in D's bins
    np.maximum.at(buf, (ty * W + tx)[ok], D[ok])
    buf = buf.reshape(H, W)
    first, second = (1, 0) if abs(ox) >= abs(oy) else (0, 1)
    buf = _fill_line(buf, first)
    if not np.isfinite(buf).all():
        buf = _fill_line(buf, second)
    return np.where(np.isfinite(buf), buf, D)
