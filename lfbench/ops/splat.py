"""Compiled view synthesis: steps 2-4 of :mod:`lfbench.ops.view_synthesis` in one pass over the target's rows.

Step 1, the target's own disparity ``d_p``, is the z-buffered forward warp
(splat) of the reference map, compiled in :func:`lfbench.ops.jit.warp_disparity`.
The kernel here then computes, for each target pixel ``x`` and every source
view ``q`` (offset ``o = p - q``, blending weight ``w_q``):

    y_q = x + o d_p(x)                                   (where q sees the surface)
    C_q = I_q(y_q),  e_q = |D_q(y_q) - d_p(x)|           (bilinear, clamped to the frame)
    v_q = w_q  if y_q lies in the frame and e_q <= tol   (q sees it), else 0
    V_p(x) = sum_q v_q C_q / sum_q v_q                   where sum_q v_q > 0
    V_p(x) = C_q*, q* = argmin_q e_q (the first on ties) where no source sees it

where numpy (:func:`lfbench.ops.view_synthesis.synthesise_view_reference`,
the reference) makes about 20 full-frame temporaries per source.  It goes
row by row; per source, a loop over the row without gathers (the positions,
clamps, taps and fractions: the compiler vectorises it), then the samples
(gathers), then the blend over the sources, all in row buffers.  The
arithmetic is the reference's, in float32 and in its order (the taps, the
fractions, the sums over sources in source order), so the two agree to the
last bit (tested).  The kernel releases the GIL: the views of a grid run on
:func:`lfbench.ops.jit.map_threads`.

Arrays that travel together are one tuple (numba types a tuple as one value):

* ``sources = (images, disparities)``: tuples of the K source views ``(H, W, 3)``
  and their own disparity maps ``(H, W)``, each flattened (float32, C order);
* ``blend = (oy, ox, weight, tolerance)``: the K offsets ``p - q`` and weights
  (float32 arrays) and the visibility tolerance (float32).
"""

from __future__ import annotations

import numpy as np

from lfbench.ops.jit import compiled


@compiled
def _blend_views(d, sources, blend, out):
    """``out`` (H, W, 3) float32 = the view whose disparity is ``d`` (H, W) float32, from ``sources``, row by row:
    for each source the positions y_q (a loop without gathers, vectorised), then its bilinear samples C_q, e_q
    and v_q (the gathers), then the blend over the sources (see the module docstring).
    Each lerp as the reference's: top = I00 + (I01 - I00) fx, bottom = I10 + (I11 - I10) fx, top + (bottom - top) fy."""
    images, disparities = sources
    oy, ox, weight, tol = blend
    H, W = d.shape
    K = len(oy)
    sy, sx = (W if H > 1 else 0), (1 if W > 1 else 0)  # to the taps below and to the right (none on an axis of one px)
    ymax, xmax = np.float32(H - 1), np.float32(W - 1)
    ylast, xlast, W32 = np.int32(max(H - 2, 0)), np.int32(max(W - 2, 0)), np.int32(W)
    zero = np.float32(0)
    gx = np.arange(W).astype(np.float32)  # x as float32, read (an int64 conversion would not vectorise)
    tap, fys, fxs, seen = np.empty(W, np.int32), np.empty(W, np.float32), np.empty(W, np.float32), np.empty(W, np.float32)
    colour, err, vis = np.empty((K, 3, W), np.float32), np.empty((K, W), np.float32), np.empty((K, W), np.float32)
    hole = np.empty(W, np.bool_)
    for y in range(H):
        gy = np.float32(y)
        drow = d[y]
        for k in range(K):
            o_y, o_x, w_k = oy[k], ox[k], weight[k]
            for x in range(W):  # where q sees the surface of x: no gathers
                dd = drow[x]
                py = gy + o_y * dd  # y_q = x + (p - q) d_p(x), float32 as the reference
                px = gx[x] + o_x * dd
                seen[x] = w_k if (py >= zero) & (py <= ymax) & (px >= zero) & (px <= xmax) else zero  # in the frame
                cy = min(max(py, zero), ymax)  # clamped to the frame (edge pixels)
                cx = min(max(px, zero), xmax)
                y0 = min(np.int32(cy), ylast)  # truncation is floor: cy >= 0
                x0 = min(np.int32(cx), xlast)
                fys[x] = cy - np.float32(y0)
                fxs[x] = cx - np.float32(x0)
                tap[x] = y0 * W32 + x0
            D, img = disparities[k], images[k]
            for x in range(W):  # the samples at y_q
                i = np.int64(tap[x])
                fy, fx = fys[x], fxs[x]
                t = D[i]
                t = t + (D[i + sx] - t) * fx
                b = D[i + sy]
                b = b + (D[i + sy + sx] - b) * fx
                e = abs(t + (b - t) * fy - drow[x])  # e_q = |D_q(y_q) - d_p(x)|
                err[k, x] = e
                vis[k, x] = seen[x] if e <= tol else zero  # v_q: q sees the surface of x
                j = 3 * i
                for c in range(3):  # C_q = I_q(y_q)
                    t = img[j + c]
                    t = t + (img[j + 3 * sx + c] - t) * fx
                    b = img[j + 3 * sy + c]
                    b = b + (img[j + 3 * (sy + sx) + c] - b) * fx
                    colour[k, c, x] = t + (b - t) * fy
        for x in range(W):  # V_p = sum_q v_q C_q / sum_q v_q, the sums in source order (vectorised)
            den, r, g, b = zero, zero, zero, zero
            for k in range(K):
                v = vis[k, x]
                den += v
                r += v * colour[k, 0, x]
                g += v * colour[k, 1, x]
                b += v * colour[k, 2, x]
            one = den if den > zero else np.float32(1)
            out[y, x, 0] = r / one
            out[y, x, 1] = g / one
            out[y, x, 2] = b / one
            hole[x] = den <= zero
        for x in range(W):
            if hole[x]:  # a hole of every source: C_q* of the first q* of smallest e_q
                best = 0
                for k in range(1, K):
                    if err[k, x] < err[best, x]:
                        best = k
                for c in range(3):
                    out[y, x, c] = colour[best, c, x]


def blend_views(d: np.ndarray, images, disparities, blend) -> np.ndarray:
    """The synthesised view ``(H, W, 3)`` float32 from ``d`` (H, W), the K source ``images`` (H, W, 3) and their
    ``disparities`` (H, W), ``blend = (offsets (K, 2), weights (K,), tolerance)`` (compiled; see the module
    docstring)."""
    offsets, weights, tolerance = blend
    d = np.ascontiguousarray(d, dtype=np.float32)
    images = tuple(np.asarray(im, dtype=np.float32) for im in images)
    disparities = tuple(np.asarray(D, dtype=np.float32) for D in disparities)
    offsets = np.asarray(offsets, np.float32).reshape(-1, 2)
    if not (len(images) == len(disparities) == len(offsets) == len(weights) > 0):
        raise ValueError(f"blend_views needs as many images, disparity maps, offsets and weights (at least one), got "
                         f"{len(images)}, {len(disparities)}, {len(offsets)}, {len(weights)}")
    H, W = d.shape
    if H * W >= 2**31:
        raise ValueError(f"blend_views: at most 2**31 - 1 pixels (int32 taps), got {H} x {W}")
    for im, D in zip(images, disparities):
        if im.shape != (H, W, 3) or D.shape != (H, W):
            raise ValueError(f"blend_views: every source must be an ({H}, {W}, 3) image with an ({H}, {W}) disparity "
                             f"map, as the target's disparity, got {im.shape} and {D.shape}")
    out = np.empty((H, W, 3), np.float32)
    flat = (tuple(np.ascontiguousarray(im).reshape(-1) for im in images),
            tuple(np.ascontiguousarray(D).reshape(-1) for D in disparities))
    _blend_views(d, flat,
                 (np.ascontiguousarray(offsets[:, 0]), np.ascontiguousarray(offsets[:, 1]),
                  np.asarray(weights, np.float32), np.float32(tolerance)), out)
    return out
