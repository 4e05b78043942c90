"""Compiled (numba) forms of the per-pixel loops of the layered filters, beside their numpy references.

Each kernel here is one loop over the pixels where numpy needs several
full passes or slow ``ufunc.at`` calls: a view's forward-warped disparity
and its bin codes (z-buffered scatter, two hole fills; the codes carried
from the centre's) with the box of each code, the scatter of a bin's pixels through the taps of a
clipped kernel, Eq. 12's composite (about 20 full-resolution float64
temporaries in numpy), the multi-scale path's level sums brought back to
full resolution (:func:`upsample_add`) and the centre's bin labels
(:func:`bin_labels`).  The numpy functions stay the reference: the tests
hold these to them (the warp and the codes exactly, the sums to float32
rounding), and ``LFBENCH_JIT=0`` runs everything on the references.

Kernels are compiled on first use and cached next to this file
(``cache=True``).  Each kernel is single-threaded (a scatter's targets
collide across pixels) and releases the GIL, so independent views run on
:func:`map_threads` - as many threads as OpenCV is allowed
(``cv2.setNumThreads``: the Dask workers set it, so they do not
oversubscribe the cores).

Arrays and numbers that travel together are one tuple argument (numba
types a tuple as one value; each kernel unpacks it on its first lines):

* ``taps = (ty, tx, tw)``: a kernel's non-zero taps, offsets from its
  centre (int64) and weights (float32), from :func:`_taps`;
* ``pixels = (y, x, weight)``: a view's pixels of a bin (y sorted) and
  their alpha_d (float32);
* ``crop = (dy, dx, ch, cw)``: the pixels move by (dy, dx) into a ch x cw
  crop, and those that land outside it are dropped;
* ``band = (i0, i1, r0, r1)``: one call's share of a scatter, the pixels
  i0..i1 and the output rows r0..r1 (:func:`_on_row_bands`).
"""

from __future__ import annotations

import os

import numpy as np

from lfbench.core.rules import in_focus_threshold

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


class compilations:
    """``with compilations() as c: ...`` then ``c.count``: how many kernels numba compiled (or loaded from its
    cache) inside the block - a first call's one-time cost, which a timing must not take for the method's."""

    def __init__(self):
        self.count = 0
        self._recorder = None

    def __enter__(self):
        if numba is not None:
            from numba.core import event

            self._recorder = event.install_recorder("numba:compile")
            self._buffer = self._recorder.__enter__()
        return self

    def __exit__(self, *exc):
        if self._recorder is not None:
            self._recorder.__exit__(*exc)
            self.count = sum(1 for _, e in self._buffer.buffer if e.is_start)
        return False


# ------------------------------------------------------------------ forward warp of a disparity map
# Holes (-inf) take the smaller of their nearest valid values on the line (along x, else along y), read
# from the unfilled buffer, -inf where neither exists (lfbench.ops.forward_warp._fill_line).  Each value
# carries a code (``cb``: a view's bin codes, or scratch when only the values are wanted): the code goes
# where the value goes.
@_jit
def _fill_rows(buf, cb):
    """The hole fill along x, a run of holes at a time: its two ends are its nearest valid values."""
    H, W = buf.shape
    for y in range(H):
        x = 0
        while x < W:
            if np.isfinite(buf[y, x]):
                x += 1
                continue
            a = x
            while x < W and not np.isfinite(buf[y, x]):
                x += 1
            left = buf[y, a - 1] if a > 0 else np.inf
            right = buf[y, x] if x < W else np.inf
            if left <= right:  # equal values have equal codes: either side
                f, c = left, (cb[y, a - 1] if a > 0 else -1)
            else:
                f, c = right, cb[y, x]
            if not np.isfinite(f):
                f = -np.inf
            for k in range(a, x):
                buf[y, k] = f
                cb[y, k] = c


@_jit
def _fill_columns(buf, cb):
    """The hole fill along y, a vertical run of holes at a time, found in row order (a column at a time would
    stride across rows): a run's fill is worked out at its top pixel and kept for the pixels below it."""
    H, W = buf.shape
    end = np.full(W, -1)  # the last row of the run of holes under way in each column
    val = np.empty(W)
    code = np.empty(W, np.int32)
    for y in range(H):
        for x in range(W):
            if y <= end[x]:
                buf[y, x] = val[x]
                cb[y, x] = code[x]
                continue
            if np.isfinite(buf[y, x]):
                continue
            b = y  # a new run: (y - 1, x) is valid or y is the first row
            while b < H and not np.isfinite(buf[b, x]):
                b += 1
            up = buf[y - 1, x] if y > 0 else np.inf
            down = buf[b, x] if b < H else np.inf
            if up <= down:
                f, c = up, (cb[y - 1, x] if y > 0 else -1)
            else:
                f, c = down, cb[b, x]
            end[x] = b - 1
            val[x] = f if np.isfinite(f) else -np.inf
            code[x] = c
            buf[y, x] = val[x]
            cb[y, x] = c


@_jit
def _count_holes(buf):
    n = 0
    for v in buf.flat:
        if not np.isfinite(v):
            n += 1
    return n


@_jit
def _warp(D, C, oy, ox, sy, sx, out):
    """The forward warp of ``D`` (:func:`lfbench.ops.forward_warp.warp_disparity_reference`), returned, with
    each value's code from ``C`` (the codes of ``D``, same shape) carried into ``out``: every warped value
    is one of D's own (the scatter moves them, the hole fill copies them, the last resort takes D's)."""
    H, W = D.shape
    buf = np.full((H, W), -np.inf)
    oy32, ox32, sy32, sx32 = np.float32(oy), np.float32(ox), np.float32(sy), np.float32(sx)
    for y in range(H):
        fy = np.float32(y) + sy32
        for x in range(W):
            d = D[y, x]
            d32 = np.float32(d)
            ty = int(np.rint(fy - oy32 * d32))  # the reference's float32 arithmetic, rounded half to even
            tx = int(np.rint((np.float32(x) + sx32) - ox32 * d32))
            if 0 <= ty < H and 0 <= tx < W and d > buf[ty, tx]:
                buf[ty, tx] = d  # z-buffer: the nearest (largest d) wins
                out[ty, tx] = C[y, x]
    if _count_holes(buf):
        along_x = abs(ox) >= abs(oy)
        if along_x:
            _fill_rows(buf, out)
        else:
            _fill_columns(buf, out)
        if _count_holes(buf):
            if along_x:
                _fill_columns(buf, out)
            else:
                _fill_rows(buf, out)
            for y in range(H):
                for x in range(W):
                    if not np.isfinite(buf[y, x]):
                        buf[y, x] = D[y, x]
                        out[y, x] = C[y, x]
    return buf


def warp_disparity(D: np.ndarray, offset, shift) -> np.ndarray:
    """:func:`lfbench.ops.forward_warp.warp_disparity`, compiled (equal to it, tested)."""
    D = np.ascontiguousarray(D, dtype=np.float64)
    scratch = np.zeros(D.shape, np.int16)
    return _warp(D, scratch, float(offset[0]), float(offset[1]), float(shift[0]), float(shift[1]), scratch)


def warp_codes(D: np.ndarray, codes: np.ndarray, offset, shift, out: np.ndarray) -> None:
    """``out`` (H x W, ``codes``' dtype) = the bin codes of :func:`warp_disparity` ``(D, offset, shift)``, from
    the centre's codes ``codes`` (the bin codes of ``D``; equal to labelling the warped map, tested)."""
    D = np.ascontiguousarray(D, dtype=np.float64)
    _warp(D, np.ascontiguousarray(codes), float(offset[0]), float(offset[1]), float(shift[0]), float(shift[1]), out)


@_jit
def _code_boxes(codes, top, boxes, counts):
    """Per code c (-1 .. ``top``, at c + 1) the box ``(r0, r1, c0, c1)`` holding its pixels and their count,
    a run of equal codes along a row at a time; a code without pixels keeps ``r0 >= r1``."""
    H, W = codes.shape
    for c in range(top + 2):
        boxes[c, 0], boxes[c, 1], boxes[c, 2], boxes[c, 3] = H, 0, W, 0
        counts[c] = 0
    for y in range(H):
        x = 0
        while x < W:
            c = codes[y, x]
            e = x + 1
            while e < W and codes[y, e] == c:
                e += 1
            if c >= -1:
                k = c + 1
                boxes[k, 0] = min(boxes[k, 0], y)
                boxes[k, 1] = max(boxes[k, 1], y + 1)
                boxes[k, 2] = min(boxes[k, 2], x)
                boxes[k, 3] = max(boxes[k, 3], e)
                counts[k] += e - x
            x = e


def code_boxes(codes: np.ndarray, top: int, boxes: np.ndarray, counts: np.ndarray) -> None:
    """:func:`lfbench.ops.layer_pass.code_boxes`, compiled, into ``boxes`` (top + 2, 4) and ``counts`` (top + 2,)
    (int64; equal to it, tested)."""
    _code_boxes(np.ascontiguousarray(codes), int(top), boxes, counts)


# ------------------------------------------------------------------ bin codes and their pixel lists
@_jit
def _label_pixels(D, focus, t, w, codes):
    """``codes`` (flat, any int type) = :func:`lfbench.ops.defocus.bin_labels` of ``D`` at ``focus`` (t, w: its
    threshold and bin width, :func:`bin_steps`); returns the largest code (-1 when every pixel is in focus)."""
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


def bin_steps(aperture: float, bin_px: float) -> tuple[float, float]:
    """(t, w) of the disparity bins, for :func:`lfbench.ops.defocus.bin_labels` (the numpy reference) and the
    kernels here: Eq. 8's in-focus threshold ``1 / (2 rho_A)`` and the bin width ``bin_px / rho_A``."""
    return in_focus_threshold(aperture), float(bin_px) / float(aperture)


def bin_labels(D: np.ndarray, focus: float, aperture: float, bin_px: float) -> np.ndarray:
    """:func:`lfbench.ops.defocus.bin_labels`, compiled (int64, D's shape; equal to it, tested)."""
    D = np.ascontiguousarray(D, dtype=np.float64)
    codes = np.empty(D.shape, np.int64)
    _label_pixels(D, float(focus), *bin_steps(aperture, bin_px), codes.reshape(-1))
    return codes


# ------------------------------------------------------------------ a bin's pixels through a kernel's taps
@_jit
def _splat(flat, cw, y0, x0, v, taps, rows):
    """One pixel's values ``v`` (4) at (y0, x0) through ``taps`` into the output rows ``rows = (r0, r1)`` of
    ``flat`` (rows of cw)."""
    ty, tx, tw = taps
    r0, r1 = rows
    v0, v1, v2, v3 = v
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
def _scatter_taps(flat, cw, yc, xc, vals, taps, band):
    """The pixels i0..i1 of ``band`` through ``taps`` into its output rows r0..r1 only (the others are another
    thread's)."""
    i0, i1, r0, r1 = band
    rows = (r0, r1)
    for i in range(i0, i1):
        _splat(flat, cw, yc[i], xc[i], (vals[i, 0], vals[i, 1], vals[i, 2], vals[i, 3]), taps, rows)


@_jit
def _is_sorted(a):
    for i in range(1, len(a)):
        if a[i] < a[i - 1]:
            return False
    return True


#: Below this many pixel-taps a scatter runs on one thread (the pool costs more than it saves).
PARALLEL_MIN_WORK = 200_000


def _taps(k: np.ndarray):
    """``taps = (ty, tx, tw)``: the non-zero taps of a centred kernel, offsets from its centre and weights
    (float32)."""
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
    taps = _taps(k)
    yc = np.ascontiguousarray(yc, np.int64)
    xc = np.ascontiguousarray(xc, np.int64)
    vals = np.ascontiguousarray(vals, np.float32)
    cw = int(cw)

    def run(i0, i1, r0, r1):
        _scatter_taps(flat, cw, yc, xc, vals, taps, (i0, i1, r0, r1))

    _on_row_bands(run, ch, len(yc), taps[0], yc if _is_sorted(yc) else None)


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


# ------------------------------------------------------------------ a view's pixels of a bin, read into a crop
@_jit
def _gather_into_crop(view, W, pixels, crop):
    """``pixels`` of ``view`` (flat rows of W pixels) moved into ``crop``: (yc, xc, vals) of those inside."""
    y, x, wv = pixels
    dy, dx, ch, cw = crop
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
    pixels = (np.ascontiguousarray(y), np.ascontiguousarray(x), np.ascontiguousarray(wv, np.float32))
    return _gather_into_crop(view.reshape(-1, 3), view.shape[1], pixels, (int(dy), int(dx), int(ch), int(cw)))


# ------------------------------------------------------------------ gather and scatter in one pass
@_jit
def _gather_scatter(flat, view, W, pixels, crop, taps, band):
    """The ``pixels`` i0..i1 of ``band`` read from ``view`` (flat rows of W pixels), premultiplied by their
    weights, moved into ``crop`` and scattered through ``taps`` into the band's output rows r0..r1."""
    y, x, wv = pixels
    dy, dx, ch, cw = crop
    i0, i1, r0, r1 = band
    rows = (r0, r1)
    for i in range(i0, i1):
        y0, x0 = y[i] + dy, x[i] + dx
        if not (0 <= y0 < ch and 0 <= x0 < cw):
            continue  # the pixel is outside the crop: it is not read (as the gather drops it)
        p = y[i] * W + x[i]
        w = wv[i]
        _splat(flat, cw, y0, x0, (view[p, 0] * w, view[p, 1] * w, view[p, 2] * w, w), taps, rows)


def gather_scatter(flat: np.ndarray, ch: int, cw: int, view: np.ndarray, pixels, move, k: np.ndarray) -> None:
    """:func:`gather_into_crop` then :func:`scatter_taps`, without the gathered arrays: ``flat`` (ch * cw, 4) +=
    the view's ``pixels = (y, x, weight)`` (``y`` sorted) times their weights, moved by ``move = (dy, dx)``
    into the crop, through the taps of ``k``.  The same sums in the same order as the two steps (tested);
    the output rows split over the threads."""
    taps = _taps(k)
    y, x, wv = pixels
    y = np.ascontiguousarray(y)
    pixels = (y, np.ascontiguousarray(x), np.ascontiguousarray(wv, np.float32))
    src = view.reshape(-1, 3)
    W = view.shape[1]
    dy = int(move[0])
    crop = (dy, int(move[1]), int(ch), int(cw))

    def run(i0, i1, r0, r1):
        _gather_scatter(flat, src, W, pixels, crop, taps, (i0, i1, r0, r1))

    _on_row_bands(run, ch, len(y), taps[0], y, dy)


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
def composite_pixels(centre, D, in_focus, bg, fg, rule, out):
    """:func:`lfbench.ops.composite.composite` pixel by pixel, in float64 as its reference, into float32 ``out``.

    ``in_focus = (d_F, threshold)``: alpha_F where ``|D - d_F| <= threshold``;
    ``bg``, ``fg``: each side's (numerator, denominator) of Eq. 11;
    ``rule = (plus_one, binary, eps)``: Eq. 12's ``X`` is 1 (else alpha_F),
    alpha_f is binary (else the coverage), masses up to ``eps`` are noise.
    One pass, without the reference's full-resolution temporaries.
    """
    focus, threshold = in_focus
    nb, db = bg
    nf, df = fg
    plus_one, binary, eps = rule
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
