"""Compiled (numba) forms of the window filters of ``slfr``'s disparity estimate, equal to scipy's.

:mod:`.disparity` calls :func:`box_mean`, :func:`median`, :func:`dilate3` and
:func:`argmin_and_variance`; each runs these kernels where
:func:`lfbench.ops.jit.enabled` and scipy / numpy otherwise (the
reference, ``LFBENCH_JIT=0``).  All work on float64 ``(H, W)`` arrays with
the nearest-pixel border (``mode="nearest"``: ``a[clip(y), clip(x)]``), and
all give the reference's numbers bit for bit (tested):

* :func:`box_mean` - ``uniform_filter(a, n, mode="nearest")``: scipy's
  running mean along y, then along x, in its order of operations::

      S[0] = sum_{t=-r}^{r} a[t],   S[k] = S[k - 1] + (a[k + r] - a[k - 1 - r]),   m[k] = S[k] / n

  (``r = n // 2``; the left window one longer for even n, as scipy centres it;
  n = 1 is a copy).
* :func:`median` - ``median_filter(a, n, mode="nearest")``: the element of
  rank ``n^2 // 2`` of the ``n x n`` window, from a histogram of the window
  slid along each row over the codes of ``a``'s distinct values (up to
  :data:`MEDIAN_LEVELS` of them; the disparity has one per layer), by
  selection pixel by pixel otherwise (both exact: a median is an element).
* :func:`dilate3` - ``maximum_filter(a, 3, mode="nearest")``.
* :func:`argmin_and_variance` - ``argmin(c, 0)`` (the first of the least)
  and ``var(c, 0, ddof=1)`` of ``c (L, H, W)``: numpy's sums over the first
  axis run layer by layer, ``mean = (sum_l c_l) / L``, ``var = (sum_l (c_l -
  mean)^2) / (L - 1)``.

The median splits its rows over :func:`lfbench.ops.jit.map_threads`; the others take a millisecond or two at
512 px and run on one thread.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter, median_filter, uniform_filter

from lfbench.ops import jit



def row_chunks(n: int) -> list[tuple[int, int]]:
    """``0 .. n`` in one range per thread."""
    edges = np.linspace(0, n, max(1, min(jit.threads(), n)) + 1).astype(np.int64)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


@jit.compiled
def _box_columns(a, size, out, cols):
    """Columns ``x0 .. x1`` of scipy's running mean along y (axis 0), over every row (one running sum each)."""
    H = a.shape[0]
    lo = size // 2  # scipy: size // 2 before the pixel, size - size // 2 - 1 after
    hi = size - lo - 1
    x0, x1 = cols
    tmp = np.zeros(x1 - x0)
    for t in range(-lo, hi + 1):
        src = a[min(max(t, 0), H - 1)]
        for x in range(x0, x1):
            tmp[x - x0] += src[x]
    for x in range(x0, x1):
        out[0, x] = tmp[x - x0] / size
    for y in range(1, H):
        add = a[min(y + hi, H - 1)]
        sub = a[max(y - 1 - lo, 0)]
        for x in range(x0, x1):
            tmp[x - x0] += add[x] - sub[x]
            out[y, x] = tmp[x - x0] / size


@jit.compiled
def _box_rows(a, size, out, rows):
    """Rows ``r0 .. r1`` of scipy's running mean along x (axis 1)."""
    W = a.shape[1]
    lo = size // 2
    hi = size - lo - 1
    for y in range(rows[0], rows[1]):
        src, dst = a[y], out[y]
        tmp = 0.0
        for t in range(-lo, hi + 1):
            tmp += src[min(max(t, 0), W - 1)]
        dst[0] = tmp / size
        for x in range(1, W):
            tmp += src[min(x + hi, W - 1)] - src[max(x - 1 - lo, 0)]
            dst[x] = tmp / size


def box_mean(a: np.ndarray, size: int) -> np.ndarray:
    """``uniform_filter(a, size, mode="nearest")`` of the float64 ``(H, W)`` array ``a``."""
    if not jit.enabled() or size <= 1:  # scipy filters no axis of size 1
        return uniform_filter(a, size, mode="nearest")
    a = np.ascontiguousarray(a, np.float64)
    mid, out = np.empty_like(a), np.empty_like(a)
    _box_columns(a, size, mid, (0, a.shape[1]))  # each under a millisecond at 512 px: no threads
    _box_rows(mid, size, out, (0, a.shape[0]))
    return out


@jit.compiled
def _select(buf, k):
    """The element of rank k of ``buf`` (reordered in place; Hoare's selection)."""
    lo, hi = 0, len(buf) - 1
    while lo < hi:
        pivot = buf[(lo + hi) // 2]
        i, j = lo, hi
        while i <= j:
            while buf[i] < pivot:
                i += 1
            while buf[j] > pivot:
                j -= 1
            if i <= j:
                buf[i], buf[j] = buf[j], buf[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            return buf[k]
    return buf[k]


@jit.compiled
def _median_rows(a, size, out, rows):
    """Rows ``r0 .. r1`` of the rank ``size^2 // 2`` element of each pixel's ``size x size`` window."""
    H, W = a.shape
    lo = size // 2
    buf = np.empty(size * size)
    for y in range(rows[0], rows[1]):
        for x in range(W):
            n = 0
            for u in range(size):
                row = a[min(max(y - lo + u, 0), H - 1)]
                for v in range(size):
                    buf[n] = row[min(max(x - lo + v, 0), W - 1)]
                    n += 1
            out[y, x] = _select(buf, (size * size) // 2)


@jit.compiled
def _median_codes_rows(codes, levels, size, out, rows):
    """Rows ``r0 .. r1`` of the median of ``size x size`` windows of the level codes ``0 .. levels - 1``, from a
    histogram of the window slid along each row (one column in, one out): the least code whose count from the
    bottom exceeds the rank ``size^2 // 2``."""
    H, W = codes.shape
    lo = size // 2
    hi = size - lo - 1  # the window x - lo .. x + hi, as scipy centres an even one
    rank = (size * size) // 2
    hist = np.zeros(levels, np.int64)
    for y in range(rows[0], rows[1]):
        hist[:] = 0
        for u in range(size):
            row = codes[min(max(y - lo + u, 0), H - 1)]
            for v in range(size):
                hist[row[min(max(v - lo, 0), W - 1)]] += 1
        for x in range(W):
            if x > 0:
                xin, xout = min(x + hi, W - 1), max(x - 1 - lo, 0)
                for u in range(size):
                    row = codes[min(max(y - lo + u, 0), H - 1)]
                    hist[row[xin]] += 1
                    hist[row[xout]] -= 1
            seen, c = 0, 0
            while seen + hist[c] <= rank:
                seen += hist[c]
                c += 1
            out[y, x] = c


MEDIAN_LEVELS = 4096  # the most distinct values a histogram median takes; more are selected pixel by pixel


def median(a: np.ndarray, size: int) -> np.ndarray:
    """``median_filter(a, size, mode="nearest")`` of the float64 ``(H, W)`` array ``a`` (no NaN).

    A median is one of the window's values, so on the sorted distinct values ``v`` of ``a`` and the codes ``a =
    v[code]`` it is ``v[median of the codes]`` (the disparity has one value per layer)."""
    if not jit.enabled():
        return median_filter(a, size, mode="nearest")
    a = np.ascontiguousarray(a, np.float64)
    levels = np.unique(a)
    if len(levels) > MEDIAN_LEVELS:
        out = np.empty_like(a)
        jit.map_threads(lambda c: _median_rows(a, size, out, c), row_chunks(a.shape[0]))
        return out
    codes = np.searchsorted(levels, a).astype(np.int64)
    out = np.empty(a.shape, np.int64)
    jit.map_threads(lambda c: _median_codes_rows(codes, len(levels), size, out, c), row_chunks(a.shape[0]))
    return levels[out]


@jit.compiled
def _dilate_rows(a, out, rows):
    """Rows ``r0 .. r1`` of the 3x3 maximum, nearest border: the maximum of three rows, then of three columns."""
    H, W = a.shape
    m = np.empty(W)
    for y in range(rows[0], rows[1]):
        up, mid, down = a[max(y - 1, 0)], a[y], a[min(y + 1, H - 1)]
        for x in range(W):
            m[x] = max(up[x], mid[x], down[x])
        o = out[y]
        for x in range(W):
            o[x] = max(m[max(x - 1, 0)], m[x], m[min(x + 1, W - 1)])


def dilate3(a: np.ndarray) -> np.ndarray:
    """``maximum_filter(a, 3, mode="nearest")`` of the float64 ``(H, W)`` array ``a`` (no NaN)."""
    if not jit.enabled():
        return maximum_filter(a, 3, mode="nearest")
    a = np.ascontiguousarray(a, np.float64)
    out = np.empty_like(a)
    _dilate_rows(a, out, (0, a.shape[0]))
    return out


@jit.compiled
def _argmin_var_rows(c, index, var, rows):
    """Rows ``r0 .. r1`` of the first least layer and the unbiased variance over the layers of ``c (L, H, W)``."""
    L, W = c.shape[0], c.shape[2]
    s, best, ss = np.empty(W), np.empty(W), np.empty(W)
    for y in range(rows[0], rows[1]):
        idx = index[y]
        for x in range(W):
            s[x] = c[0, y, x]
            best[x] = c[0, y, x]
            idx[x] = 0
        for l in range(1, L):
            cl = c[l, y]
            for x in range(W):
                s[x] += cl[x]
                if cl[x] < best[x]:
                    best[x] = cl[x]
                    idx[x] = l
        for x in range(W):
            s[x] /= L  # the mean
            ss[x] = 0.0
        for l in range(L):
            cl = c[l, y]
            for x in range(W):
                d = cl[x] - s[x]
                ss[x] += d * d
        for x in range(W):
            var[y, x] = ss[x] / (L - 1)


def argmin_and_variance(cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(argmin(cost, 0), var(cost, 0, ddof=1))`` of the float64 ``(L, H, W)`` costs (L >= 2, no NaN)."""
    if not jit.enabled():
        return np.argmin(cost, axis=0), np.var(cost, axis=0, ddof=1)
    cost = np.ascontiguousarray(cost, np.float64)
    index = np.empty(cost.shape[1:], np.int64)
    var = np.empty(cost.shape[1:], np.float64)
    _argmin_var_rows(cost, index, var, (0, cost.shape[1]))
    return index, var
