"""Compiled (numba) forms of the per-pixel loops of the layered filters, beside their numpy references.

Why: in ``spatio_angular`` at 5x5 x 512^2 most of the time went to loops
numpy can only express as several full passes or slow ``ufunc.at`` calls:
each view's forward-warped disparity and its bin index (15 ms a view:
z-buffered scatter, two hole fills, the bin codes, a sort) and the
scatter of a bin's pixels through the taps of a clipped kernel (a dense
crop per view, then one pass per tap); and Eq. 12's composite, about 20
full-resolution float64 temporaries.  Here each is one loop over the
pixels; so are the multi-scale path's level sums brought back to full
resolution (:func:`upsample_add`, 27 -> 7 ms per 1024^2 RGB level) and the
centre's bin labels (:func:`bin_labels`).  The numpy functions stay the
reference: the tests hold these to them (the warp and the codes exactly,
the sums to float32 rounding), and ``LFBENCH_JIT=0`` runs everything on
the references.

Kernels are compiled on first use and cached next to this file
(``cache=True``; about 2 s once per machine and version).  Each kernel is
single-threaded (a scatter's targets collide across pixels) and releases
the GIL, so independent views run on :func:`map_threads` - as many threads
as OpenCV is allowed (``cv2.setNumThreads``: the Dask workers set it, so
they do not oversubscribe the cores).
"""

from __future__ import annotations

import os

import numpy as np

try:  # a dependency (pyproject); the references run without it
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None


def enabled() -> bool:
    """Whether the compiled kernels are used (numba importable and ``LFBENCH_JIT`` not ``0``)."""
    return numba is not None and os.environ.get("LFBENCH_JIT", "1") != "0"


def threads() -> int:
    """Threads for independent per-view kernels: OpenCV's thread count (all cores unless a worker limits it)."""
    import cv2

    return max(1, int(cv2.getNumThreads()))


def map_threads(fn, items: list) -> list:
    """``[fn(x) for x in items]``, on :func:`threads` threads when the kernels are compiled (they release the GIL)."""
    n = threads() if enabled() else 1
    if n == 1 or len(items) < 2:
        return [fn(x) for x in items]
    return list(_pool(n).map(fn, items))


_POOLS: dict = {}


def _pool(n: int):
    """One thread pool per size, kept (starting threads for every call cost more than small kernels)."""
    if n not in _POOLS:
        from concurrent.futures import ThreadPoolExecutor

        _POOLS[n] = ThreadPoolExecutor(max_workers=n, thread_name_prefix="lfbench-jit")
    return _POOLS[n]


def compiled(fn=None, *, fastmath=False):
    """The decorator of every kernel here and of a method's own compiled loop (cached, GIL released; the plain
    function without numba).

    Call the result only where :func:`enabled`, and keep a numpy reference
    beside it; ``fastmath`` (numba's flags) lets the compiler reorder float sums (SIMD).
    """
    def wrap(f):
        return numba.njit(cache=True, nogil=True, fastmath=fastmath)(f) if numba is not None else f

    return wrap(fn) if fn is not None else wrap


_jit = compiled


# ------------------------------------------------------------------ forward warp of a disparity map
@_jit
def _fill_holes(buf, along_x):
    """In place: holes (-inf) take the smaller of their nearest valid values left and right on the line
    (along x when ``along_x``, else along y), read from the unfilled buffer; -inf where neither exists."""
    if along_x:
        _fill_rows(buf)
    else:
        _fill_columns(buf)


@_jit
def _fill_rows(buf):
    """:func:`_fill_holes` along x, line by line."""
    H, W = buf.shape
    left = np.empty(W)
    for y in range(H):
        last = np.inf
        for x in range(W):
            v = buf[y, x]
            if np.isfinite(v):
                last = v
            left[x] = last
        nxt = np.inf
        for x in range(W - 1, -1, -1):
            v = buf[y, x]  # read before it is filled (only positions right of x are filled yet)
            if np.isfinite(v):
                nxt = v
                continue
            f = min(left[x], nxt)
            buf[y, x] = f if np.isfinite(f) else -np.inf


@_jit
def _fill_columns(buf):
    """:func:`_fill_holes` along y, all columns at once in row order (reading a column at a time strides
    across rows: 3.6x slower at 1024^2, measured): the nearest valid value above each pixel first, then
    upwards from the bottom with the nearest valid value below."""
    H, W = buf.shape
    above = np.empty((H, W))
    last = np.full(W, np.inf)
    for y in range(H):
        for x in range(W):
            v = buf[y, x]
            if np.isfinite(v):
                last[x] = v
            above[y, x] = last[x]
    nxt = np.full(W, np.inf)
    for y in range(H - 1, -1, -1):
        for x in range(W):
            v = buf[y, x]  # row y is read before it is filled; the rows below were read before theirs
            if np.isfinite(v):
                nxt[x] = v
                continue
            f = min(above[y, x], nxt[x])
            buf[y, x] = f if np.isfinite(f) else -np.inf


@_jit
def _warp_disparity(D, oy, ox, sy, sx):
    H, W = D.shape
    buf = np.full((H, W), -np.inf)
    oy32, ox32, sy32, sx32 = np.float32(oy), np.float32(ox), np.float32(sy), np.float32(sx)
    for y in range(H):
        for x in range(W):
            d = D[y, x]
            d32 = np.float32(d)
            # the reference's float32 arithmetic, rounded half to even
            ty = int(np.rint((np.float32(y) + sy32) - oy32 * d32))
            tx = int(np.rint((np.float32(x) + sx32) - ox32 * d32))
            if 0 <= ty < H and 0 <= tx < W and d > buf[ty, tx]:
                buf[ty, tx] = d  # z-buffer: the nearest (largest d) wins
    along_x = abs(ox) >= abs(oy)
    holes = False
    for y in range(H):
        for x in range(W):
            if not np.isfinite(buf[y, x]):
                holes = True
    if not holes:
        return buf
    _fill_holes(buf, along_x)
    left = False
    for y in range(H):
        for x in range(W):
            if not np.isfinite(buf[y, x]):
                left = True
    if left:
        _fill_holes(buf, not along_x)
        for y in range(H):
            for x in range(W):
                if not np.isfinite(buf[y, x]):
                    buf[y, x] = D[y, x]
    return buf


def warp_disparity(D: np.ndarray, offset, shift) -> np.ndarray:
    """:func:`lfbench.ops.forward_warp.warp_disparity`, compiled (equal to it, tested)."""
    D = np.ascontiguousarray(D, dtype=np.float64)
    return _warp_disparity(D, float(offset[0]), float(offset[1]), float(shift[0]), float(shift[1]))


# ------------------------------------------------------------------ bin codes and their pixel lists
@_jit
def _label_pixels(D, focus, t, w, codes):
    """``codes`` (flat, any int type) = :func:`lfbench.ops.defocus._bin_labels` of ``D - focus`` (t, w: its threshold and
    bin width); returns the largest code (-1 when every pixel is in focus)."""
    top = -1
    for i in range(D.size):
        delta = D.flat[i] - focus
        mag = abs(delta)
        c = -1
        if mag > t:
            k = int(np.ceil((mag - t) / w)) - 1
            if k < 0:
                k = 0
            c = 2 * k + (1 if delta > 0 else 0)
        codes[i] = c
        if c > top:
            top = c
    return top


def _bin_steps(aperture: float, bin_px: float) -> tuple[float, float]:
    """(t, w) of :func:`lfbench.ops.defocus._bin_labels`: the in-focus threshold 1 / (2 rho_A) and the bin width."""
    return 1.0 / (2.0 * float(aperture)), float(bin_px) / float(aperture)


def bin_labels(D: np.ndarray, focus: float, aperture: float, bin_px: float) -> np.ndarray:
    """:func:`lfbench.ops.defocus._bin_labels` of ``D - focus``, compiled (int64, D's shape; equal to it, tested)."""
    D = np.ascontiguousarray(D, dtype=np.float64)
    codes = np.empty(D.shape, np.int64)
    _label_pixels(D, float(focus), *_bin_steps(aperture, bin_px), codes.reshape(-1))
    return codes


@_jit
def _codes_and_order(Dw, focus, t, w):
    """Per pixel the code of :func:`lfbench.ops.defocus._bin_labels` (-1 in focus), and the pixels in a
    stable order by code (a counting sort): ``(order int32, starts int64[n_codes + 2])``, code c's pixels
    at ``order[starts[c + 1]:starts[c + 2]]``."""
    n = Dw.size
    codes = np.empty(n, np.int32)  # < 8 max(H, W) + 2: the request's CoC bound (<= the image) and bin_px >= 0.25
    top = _label_pixels(Dw, focus, t, w, codes)
    starts = np.zeros(top + 3, np.int64)
    for i in range(n):
        starts[codes[i] + 2] += 1
    for c in range(1, top + 3):
        starts[c] += starts[c - 1]
    pos = starts[:-1].copy()
    order = np.empty(n, np.int32)
    for i in range(n):
        c = codes[i] + 1
        order[pos[c]] = i
        pos[c] += 1
    return order, starts


def bin_pixel_index(D_view: np.ndarray, focus: float, aperture: float, bin_px: float) -> dict[int, np.ndarray]:
    """``{bin code: flat pixel indices}`` of one view's disparity map (codes as :func:`lfbench.ops.defocus.bin_codes`)."""
    order, starts = _codes_and_order(np.ascontiguousarray(D_view, dtype=np.float64), float(focus),
                                     *_bin_steps(aperture, bin_px))
    return {c: order[starts[c + 1]:starts[c + 2]] for c in range(len(starts) - 2) if starts[c + 2] > starts[c + 1]}


# ------------------------------------------------------------------ a bin's pixels through a kernel's taps
@_jit
def _splat(flat, cw, y0, x0, v0, v1, v2, v3, ty, tx, tw, r0, r1):
    """One pixel's (v0..v3) through the taps (ty, tx, tw) into the output rows r0..r1 of ``flat`` (rows of cw)."""
    for t in range(len(tw)):
        yy = y0 + ty[t]
        xx = x0 + tx[t]
        if r0 <= yy < r1 and 0 <= xx < cw:
            j = yy * cw + xx
            wk = tw[t]
            flat[j, 0] += wk * v0
            flat[j, 1] += wk * v1
            flat[j, 2] += wk * v2
            flat[j, 3] += wk * v3


@_jit
def _scatter_taps(flat, ch, cw, yc, xc, vals, ty, tx, tw, i0, i1, r0, r1):
    """Pixels i0..i1 through the taps into the output rows r0..r1 only (the others are another thread's)."""
    for i in range(i0, i1):
        _splat(flat, cw, yc[i], xc[i], vals[i, 0], vals[i, 1], vals[i, 2], vals[i, 3], ty, tx, tw, r0, r1)


@_jit
def _is_sorted(a):
    for i in range(1, len(a)):
        if a[i] < a[i - 1]:
            return False
    return True


#: Below this many pixel-taps a scatter runs on one thread (the pool costs more than it saves).
PARALLEL_MIN_WORK = 200_000


def _taps(k: np.ndarray):
    """(ty, tx, tw): the non-zero taps of a centred kernel, offsets from its centre and weights (float32)."""
    hk = k.shape[0] // 2
    taps = np.argwhere(k > 0)
    return (taps[:, 0] - hk).astype(np.int64), (taps[:, 1] - hk).astype(np.int64), k[taps[:, 0], taps[:, 1]].astype(np.float32)


def _on_row_bands(run, ch: int, n: int, ty: np.ndarray, rows=None, offset: int = 0) -> None:
    """``run(i0, i1, r0, r1)`` for bands r0..r1 of the ch output rows, one band per thread, each with the pixels
    i0..i1 whose taps reach it: ``rows`` (sorted) + ``offset`` are the pixels' output rows (None: every pixel
    for every band).  Each output element gets the same additions in the same order as on one thread, so the
    sums are bit-identical whatever the thread count (tested)."""
    parts = min(threads(), max(1, ch // 16))
    if parts == 1 or n * len(ty) < PARALLEL_MIN_WORK or len(ty) == 0:
        run(0, n, 0, int(ch))
        return
    bounds = np.linspace(0, ch, parts + 1).round().astype(np.int64)
    lo, hi = int(ty.min()), int(ty.max())

    def band(p):
        r0, r1 = int(bounds[p]), int(bounds[p + 1])
        if rows is None:
            run(0, n, r0, r1)
        else:  # pixels whose output rows y + offset + ty can reach r0..r1
            run(int(np.searchsorted(rows, r0 - hi - offset, "left")), int(np.searchsorted(rows, r1 - lo - offset, "left")),
                r0, r1)

    map_threads(band, list(range(parts)))


def scatter_taps(flat: np.ndarray, ch: int, cw: int, yc, xc, vals: np.ndarray, k: np.ndarray) -> None:
    """``flat`` (ch * cw, 4) float32 += every pixel (yc, xc) of ``vals`` (K, 4) spread through the non-zero
    taps of the centred kernel ``k``: ``out(x + u) += k(u) vals(x)``, taps falling outside the crop dropped.
    The output rows are split over :func:`threads` (:func:`_on_row_bands`; ``yc`` sorted, as the gathers
    give it, else every thread reads every pixel)."""
    ty, tx, tw = _taps(k)
    yc = np.ascontiguousarray(yc, np.int64)
    xc = np.ascontiguousarray(xc, np.int64)
    vals = np.ascontiguousarray(vals, np.float32)

    def run(i0, i1, r0, r1):
        _scatter_taps(flat, int(ch), int(cw), yc, xc, vals, ty, tx, tw, i0, i1, r0, r1)

    _on_row_bands(run, ch, len(yc), ty, yc if _is_sorted(yc) else None)


@_jit
def _premultiplied(view, idx, wv):
    out = np.empty((len(idx), 4), np.float32)
    for i in range(len(idx)):
        p = idx[i]
        w = wv[i]
        out[i, 0] = view[p, 0] * w
        out[i, 1] = view[p, 1] * w
        out[i, 2] = view[p, 2] * w
        out[i, 3] = w
    return out


def premultiplied(view: np.ndarray, idx: np.ndarray, wv: np.ndarray) -> np.ndarray:
    """(K, 4) float32: ``view`` (h, w, 3) at the flat pixels ``idx`` times ``wv``, and ``wv`` (Eq. 11's I x alpha_d, alpha_d)."""
    return _premultiplied(view.reshape(-1, 3), np.ascontiguousarray(idx), np.ascontiguousarray(wv, np.float32))


@_jit
def _add_rows(buf, idx, vals):
    for i in range(len(idx)):
        j = idx[i]
        for c in range(vals.shape[1]):
            buf[j, c] += vals[i, c]


def add_rows(buf: np.ndarray, idx: np.ndarray, vals: np.ndarray) -> None:
    """``buf[idx] += vals`` for (M, C) ``buf``, repeated indices summed (``np.add.at``)."""
    _add_rows(buf, np.ascontiguousarray(idx), np.ascontiguousarray(vals, buf.dtype))


# ------------------------------------------------------------------ multi-scale: a bin's pixels aligned onto a level
@_jit
def _row_of(p, r, base, W):
    """Row of flat pixel ``p`` by stepping on from row ``r`` (starting at ``base = r W``): no division for
    ascending pixels (a bin's, as :func:`bin_pixel_index` lists them), one for a step back."""
    if p < base:
        r = p // W
        base = r * W
    while p >= base + W:
        r += 1
        base += W
    return r, base


@_jit
def _aligned_level_pixels(view, idx, W, ay, ax, lvl, eps):
    n = len(idx)
    fay, fax = np.floor(ay), np.floor(ax)
    fy, fx = np.float32(ay - fay), np.float32(ax - fax)
    iy, ix = int(fay), int(fax)
    ymin = xmin = 1 << 62
    ymax = xmax = -(1 << 62)
    r, base = 0, 0
    for i in range(n):
        r, base = _row_of(idx[i], r, base, W)
        y1, x1 = r + iy, idx[i] - base + ix
        ymin = min(ymin, y1)
        ymax = max(ymax, y1)
        xmin = min(xmin, x1)
        xmax = max(xmax, x1)
    ly0, lx0 = ymin >> lvl, xmin >> lvl
    gh = ((ymax + 1) >> lvl) - ly0 + 1
    gw = ((xmax + 1) >> lvl) - lx0 + 1
    L = np.zeros((gh, gw, 4), np.float32)
    box = np.float32(1.0 / (1 << (2 * lvl)))
    wy = (np.float32(1) - fy, fy)
    wx = (np.float32(1) - fx, fx)
    w = np.empty((2, 2), np.float32)
    for dy in range(2):
        for dx in range(2):
            w[dy, dx] = wy[dy] * wx[dx] * box
    r, base = 0, 0
    for i in range(n):
        p = idx[i]
        r, base = _row_of(p, r, base, W)
        y1, x1 = r + iy, p - base + ix
        v0, v1, v2 = view[p, 0], view[p, 1], view[p, 2]
        for dy in range(2):
            qy = ((y1 + dy) >> lvl) - ly0
            for dx in range(2):
                wk = w[dy, dx]
                if wk == 0:
                    continue
                qx = ((x1 + dx) >> lvl) - lx0
                L[qy, qx, 0] += wk * v0
                L[qy, qx, 1] += wk * v1
                L[qy, qx, 2] += wk * v2
                L[qy, qx, 3] += wk
    k = 0
    for qy in range(gh):
        for qx in range(gw):
            if L[qy, qx, 3] > eps:
                k += 1
    ny = np.empty(k, np.int64)
    nx = np.empty(k, np.int64)
    vals = np.empty((k, 4), np.float32)
    k = 0
    for qy in range(gh):
        for qx in range(gw):
            if L[qy, qx, 3] > eps:
                ny[k], nx[k] = qy + ly0, qx + lx0
                for c in range(4):
                    vals[k, c] = L[qy, qx, c]
                k += 1
    return ny, nx, vals


def aligned_level_pixels(idx: np.ndarray, view: np.ndarray, lvl: int, a, eps: float = 1e-7):
    """:func:`lfbench_methods...multiscale.aligned_level_pixels`' sums, compiled: each pixel's four bilinear
    taps (the shift ``a``) added straight into its level pixels (weight 1 / 4^l), so the cost is the bin's
    pixels, not its full-resolution bounding box.  Returns ``(y, x, vals (K, 4))``, y sorted."""
    H, W = view.shape[:2]
    return _aligned_level_pixels(view.reshape(-1, 3), np.ascontiguousarray(idx), W, float(a[0]), float(a[1]),
                                 int(lvl), float(eps))


# ------------------------------------------------------------------ a view's pixels of a bin, read into a crop
@_jit
def _gather_into_crop(view, W, y, x, wv, dy, dx, ch, cw):
    n = len(y)
    keep = 0
    for i in range(n):
        yy, xx = y[i] + dy, x[i] + dx
        if 0 <= yy < ch and 0 <= xx < cw:
            keep += 1
    yc = np.empty(keep, np.int64)
    xc = np.empty(keep, np.int64)
    vals = np.empty((keep, 4), np.float32)
    k = 0
    for i in range(n):
        yy, xx = y[i] + dy, x[i] + dx
        if 0 <= yy < ch and 0 <= xx < cw:
            p = y[i] * W + x[i]
            w = wv[i]
            yc[k], xc[k] = yy, xx
            vals[k, 0] = view[p, 0] * w
            vals[k, 1] = view[p, 1] * w
            vals[k, 2] = view[p, 2] * w
            vals[k, 3] = w
            k += 1
    return yc, xc, vals


def gather_into_crop(view: np.ndarray, y, x, wv, dy: int, dx: int, ch: int, cw: int):
    """View pixels (y, x) of weights ``wv`` moved by (dy, dx) into a ch x cw crop: ``(yc, xc, vals (K, 4))`` of those
    that land inside, vals = (I x alpha_d, alpha_d) - :class:`lfbench.ops.masked_blur.ViewPixels`' gather in one pass."""
    W = view.shape[1]
    return _gather_into_crop(view.reshape(-1, 3), W, np.ascontiguousarray(y), np.ascontiguousarray(x),
                             np.ascontiguousarray(wv, np.float32), int(dy), int(dx), int(ch), int(cw))


# ------------------------------------------------------------------ gather and scatter in one pass
@_jit
def _gather_scatter(view, W, y, x, wv, dy, dx, ch, cw, flat, ty, tx, tw, i0, i1, r0, r1):
    """View pixels (y, x) i0..i1, premultiplied by ``wv``, moved by (dy, dx), through the taps into rows r0..r1."""
    for i in range(i0, i1):
        y0, x0 = y[i] + dy, x[i] + dx
        if not (0 <= y0 < ch and 0 <= x0 < cw):
            continue  # the pixel is outside the crop: it is not read (as the gather drops it)
        p = y[i] * W + x[i]
        w = wv[i]
        _splat(flat, cw, y0, x0, view[p, 0] * w, view[p, 1] * w, view[p, 2] * w, w, ty, tx, tw, r0, r1)


def gather_scatter(flat: np.ndarray, ch: int, cw: int, view: np.ndarray, y, x, wv, dy: int, dx: int, k: np.ndarray) -> None:
    """:func:`gather_into_crop` then :func:`scatter_taps`, without the gathered arrays: ``flat`` (ch * cw, 4) +=
    view pixels (y, x) (``y`` sorted) times ``wv``, moved by (dy, dx) into the crop, through the taps of ``k``.
    The same sums in the same order as the two steps (tested); the output rows split over the threads."""
    ty, tx, tw = _taps(k)
    y = np.ascontiguousarray(y)
    x = np.ascontiguousarray(x)
    wv = np.ascontiguousarray(wv, np.float32)
    src = view.reshape(-1, 3)
    W = view.shape[1]

    def run(i0, i1, r0, r1):
        _gather_scatter(src, W, y, x, wv, int(dy), int(dx), int(ch), int(cw), flat, ty, tx, tw, i0, i1, r0, r1)

    _on_row_bands(run, ch, len(y), ty, y, int(dy))


# ------------------------------------------------------------------ a level's sums back at full resolution
@_jit
def upsample_add(out, a, iy0, iy1, ty, ix0, ix1, tx):
    """``out += upsample(a)`` (:func:`lfbench.ops.pyramid.upsample_add`): per output row the level rows
    interpolated (float32, as the reference's pass along y), then along x, added into ``out``."""
    H, W, C = out.shape
    w = a.shape[1]
    row = np.empty((w, C), np.float32)
    one = np.float32(1.0)
    for y in range(H):
        t = ty[y]
        u = one - t
        r0, r1 = iy0[y], iy1[y]
        for x in range(w):
            for c in range(C):
                row[x, c] = a[r0, x, c] * u + a[r1, x, c] * t
        for x in range(W):
            t2 = tx[x]
            u2 = one - t2
            c0, c1 = ix0[x], ix1[x]
            for c in range(C):
                out[y, x, c] += row[c0, c] * u2 + row[c1, c] * t2


# ------------------------------------------------------------------ Eq. 12, one pass over the pixels
@_jit
def composite_pixels(centre, D, focus, threshold, nb, db, nf, df, plus_one, binary, eps, out):
    """:func:`lfbench.ops.composite.composite` pixel by pixel, in float64 as its reference, into float32 ``out``.

    The reference's full-resolution float64 temporaries (about 20 of them)
    made it memory-bound: 0.11-0.12 s at 1024^2 on the project's machine, this 0.01 s.
    """
    H, W = D.shape
    for y in range(H):
        for x in range(W):
            aF = 1.0 if abs(np.float64(D[y, x]) - focus) <= threshold else 0.0
            X = 1.0 if plus_one else aF
            back_d = np.float64(db[y, x]) * (1.0 - aF) + X
            dfv = np.float64(df[y, x])
            if binary:
                af = 1.0 if dfv > eps else 0.0
                den = back_d * (1.0 - af) + dfv * af
                for c in range(3):
                    cv = np.float64(centre[y, x, c])
                    if den > eps:
                        back_n = np.float64(nb[y, x, c]) * (1.0 - aF) + cv * aF
                        num = back_n * (1.0 - af) + np.float64(nf[y, x, c]) * af
                        out[y, x, c] = num / den
                    else:
                        out[y, x, c] = cv
            else:
                okf = dfv > eps
                a = min(dfv, 1.0) if okf else 0.0
                dd = dfv if okf else 1.0
                for c in range(3):
                    cv = np.float64(centre[y, x, c])
                    if back_d > eps:
                        B = (np.float64(nb[y, x, c]) * (1.0 - aF) + cv * aF) / back_d
                    else:
                        B = cv
                    F = np.float64(nf[y, x, c]) / dd
                    out[y, x, c] = B * (1.0 - a) + F * a
