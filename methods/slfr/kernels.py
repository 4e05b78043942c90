"""Compiled (numba) loops of ``slfr``'s super-resolution, beside the numpy forms they replace.

The numpy forms in :mod:`.resample` and :mod:`.superres` stay the reference
(``LFBENCH_JIT=0``); the tests hold these to them.

* :func:`apply_band` - a 1-D linear operator along the first axis of a
  ``(rows, columns)`` array, in the banded form of
  :func:`lfbench_methods.slfr.resample.band_of`::

      out[k, :] (+)= sum_t weights[k, t] in[start[k] + t, :]

  The warps and the bicubic resizes of the code are separable (their
  mirrored borders too), so ``downsample2(warp(X, dy, dx))`` is one such
  operator along y and one along x, and ``warp(upsample2(r), -dy, -dx)``
  likewise; the x one runs on the transposed array, so that every inner loop
  runs over whole contiguous rows.
* :func:`weighted_residual` - ``r = W_k (P - y_k)`` in place.
* :func:`btv_step` - ``Gradient_BTV`` (:func:`lfbench_methods.slfr.superres.btv_gradient`)
  and the steepest-descent update of ``L2SD.m`` fused, row by row, in float32
  and in the reference's order of operations (bit-for-bit the same).

Each call splits its output rows over :func:`lfbench.ops.jit.map_threads` (the
kernels release the GIL).
"""

from __future__ import annotations

import numpy as np

from lfbench.ops.jit import compiled, map_threads, threads


def _row_chunks(n: int) -> list[tuple[int, int]]:
    parts = max(1, min(threads(), n))
    edges = np.linspace(0, n, parts + 1).astype(np.int64)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


@compiled
def _band_rows(src, band, out, rows):
    """Rows ``r0 .. r1`` of ``out (+)= op(src)``; ``band = (start, weights)``, ``rows = (r0, r1, accumulate)``."""
    start, weights = band
    r0, r1, accumulate = rows
    K = weights.shape[1]
    M = src.shape[1]
    for k in range(r0, r1):
        o = out[k]
        if not accumulate:
            o[:] = 0
        for t in range(K):
            w = weights[k, t]
            if w != 0:
                s = src[start[k] + t]
                for j in range(M):
                    o[j] += w * s[j]


def apply_band(src: np.ndarray, band: tuple, out: np.ndarray | None = None) -> np.ndarray:
    """``op(src)`` along the first axis of the 2-D float32 ``src``; added into ``out`` when given."""
    start, weights = band
    accumulate = out is not None
    if out is None:
        out = np.empty((len(start), src.shape[1]), np.float32)
    map_threads(lambda c: _band_rows(src, band, out, (c[0], c[1], accumulate)), _row_chunks(len(start)))
    return out


@compiled
def _transpose_rows(a, out, rows):
    """Rows ``r0 .. r1`` of ``out[x, y, c] = a[y, x, c]``, in 32 x 32 tiles (both sides stay in cache)."""
    R = a.shape[0]
    for x0 in range(rows[0], rows[1], 32):
        x1 = min(x0 + 32, rows[1])
        for y0 in range(0, R, 32):
            y1 = min(y0 + 32, R)
            for x in range(x0, x1):
                for y in range(y0, y1):
                    for c in range(a.shape[2]):
                        out[x, y, c] = a[y, x, c]


def transpose_pixels(a: np.ndarray, channels: int) -> np.ndarray:
    """``(rows, cols * C)`` -> ``(cols, rows * C)``: the image's y and x swapped, each pixel's C values kept together."""
    R = a.shape[0]
    src = a.reshape(R, -1, channels)
    out = np.empty((src.shape[1], R, channels), np.float32)
    map_threads(lambda c: _transpose_rows(src, out, c), _row_chunks(src.shape[1]))
    return out.reshape(src.shape[1], R * channels)


@compiled
def _residual_rows(P, data, rows):
    y, w = data
    for k in range(rows[0], rows[1]):
        for j in range(P.shape[1]):
            P[k, j] = w[k, j] * (P[k, j] - y[k, j])


def weighted_residual(P: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """In place: ``P <- w (P - y)`` (``L2GradientBackProject.m``'s weighted residual; all three the same shape)."""
    map_threads(lambda c: _residual_rows(P, (y, w), c), _row_chunks(P.shape[0]))
    return P


@compiled
def _sign(d, dead):
    """``sign(d)``, 0 where ``|d| <= dead`` (:func:`lfbench_methods.slfr.superres.btv_gradient`'s dead zone)."""
    if d > dead:
        return np.float32(1)
    if d < -dead:
        return np.float32(-1)
    return np.float32(0)


@compiled
def _fold(i, n):
    """:func:`lfbench_methods.slfr.resample.mirror_index` of one index."""
    i = i % (2 * n)
    return 2 * n - 1 - i if i >= n else i


@compiled
def _btv_pixel(X, p, shift, dead):
    """One shift's two terms at pixel ``p = (y, x, c)`` of ``X (H, W, C)`` with the mirrored border:
    ``s(p) - s(M(p - delta))``, ``s(q) = sign(X(q) - X(M(q + delta)))``, ``delta = (m, l)``."""
    y, x, c = p
    m, l, w = shift
    H, W = X.shape[0], X.shape[1]
    s1 = _sign(X[y, x, c] - X[_fold(y + m, H), _fold(x + l, W), c], dead)
    qy, qx = _fold(y - m, H), _fold(x - l, W)
    s2 = _sign(X[qy, qx, c] - X[_fold(qy + m, H), _fold(qx + l, W), c], dead)
    return w * s1, w * s2


@compiled
def _border_columns(x0, x1, W):
    """The columns outside ``x0 .. x1`` (all of them where ``x1 <= x0``)."""
    if x1 <= x0:
        return np.arange(W)
    return np.concatenate((np.arange(x0), np.arange(x1, W)))


@compiled
def _btv_rows(X, fields, coef, Xn, rows):
    """Rows ``r0 .. r1`` of ``Xn = X - beta [(1 - W_b) G + lambda_b W_b (X - B) + lambda_BTV BTV(X)]``.

    ``fields = (G, 1 - W_b, lambda_b W_b, B)`` as ``(H, W C)`` float32 (the weights repeated over the channels),
    ``coef = (ms, ls, ws, dead, beta, lambda_BTV)``: the BTV shifts (m, l), their weights alpha^(|l|+|m|) in the
    reference's order, the sign's dead zone and the two step factors.
    """
    G, omw, bw, B = fields
    ms, ls, ws, dead, beta, lam = coef
    H, W, C = X.shape
    flat = X.reshape(H, W * C)
    acc = np.zeros(W * C, np.float32)
    reach = 0
    for i in range(len(ms)):
        reach = max(reach, abs(ms[i]), abs(ls[i]))
    for y in range(rows[0], rows[1]):
        acc[:] = 0
        inner_y = y >= reach and y < H - reach
        for i in range(len(ms)):
            m, l, w = ms[i], ls[i], ws[i]
            x0, x1 = (reach, W - reach) if inner_y else (0, 0)
            if x1 > x0:  # inside: M is the identity and M(q + delta) = p
                lo, hi = x0 * C, x1 * C  # slices and loops from 0 (a provably non-negative index: SIMD)
                a, row = acc[lo:hi], flat[y, lo:hi]
                rp, rq = flat[y + m, lo + l * C : hi + l * C], flat[y - m, lo - l * C : hi - l * C]
                for j in range(hi - lo):  # _sign without branches
                    d1 = row[j] - rp[j]
                    d2 = rq[j] - row[j]
                    a[j] += w * (np.float32(d1 > dead) - np.float32(d1 < -dead))
                    a[j] -= w * (np.float32(d2 > dead) - np.float32(d2 < -dead))
            for x in _border_columns(x0, x1, W):
                for c in range(C):
                    a, b = _btv_pixel(X, (y, x, c), (m, l, w), dead)
                    acc[x * C + c] += a
                    acc[x * C + c] -= b
        xr, g, o, bb, br, out = flat[y], G[y], omw[y], bw[y], B[y], Xn[y]
        for j in range(W * C):
            out[j] = xr[j] - beta * ((o[j] * g[j] + bb[j] * (xr[j] - br[j])) + lam * acc[j])


def btv_step(X: np.ndarray, fields: tuple, coef: tuple) -> np.ndarray:
    """The next iterate (H, W, C) from ``X``; ``fields`` and ``coef`` as in :func:`_btv_rows`."""
    Xn = np.empty((X.shape[0], X.shape[1] * X.shape[2]), np.float32)
    map_threads(lambda c: _btv_rows(X, fields, coef, Xn, c), _row_chunks(X.shape[0]))
    return Xn.reshape(X.shape)
