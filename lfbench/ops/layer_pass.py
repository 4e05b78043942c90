"""Eq. 11 of every bin at one pyramid level in one compiled pass: all (bin, view) pairs, threads over rows.

The layered filters blur each disparity bin in each view:
``I^n += (I^{d_F}_o x alpha_o) * h^d_o`` and ``I^d += alpha_o * h^d_o``
(Alain & Smolic 2021, Eq. 11; Algorithm 1, lines 18-21).  Done bin by bin
and view by view (:func:`lfbench.ops.masked_blur.blur_sparse`) that is one
compiled call per pair - 16 bins x 21 views = 336 calls per refocus of a
5x5 grid on a disparity ramp - each dispatched to the thread pool, into a
crop that is then added into the level's sums.

Here a level's pairs are listed first (:meth:`ScatterPass.add_bin`: which
view, which of its pixels - its own alpha_d, binary: the pixels of the bin's
code in the view's map of bin codes (:class:`PixelBins`), inside the box
that holds them - how far they move, the kernel's taps and the side), and
:meth:`ScatterPass.run` makes one call per thread: each thread walks every
pair for its band of output rows (the box's rows whose taps reach the band),
finds the pair's runs of pixels along each row and adds straight into the
two sides' full-resolution sums.  No Python loop over bins or views, no
crops, no gathered arrays, no sorted pixel lists.

The multi-scale filter's bins above level 0 bring their own values (each
view's pixels moved to their exact place and box-averaged to the level:
premultiplied colour and alpha) and go through :class:`ValuePass`, one per
level, the same way.

Each output element gets the same additions in the same order as bin after
bin with :func:`blur_sparse` (the pairs in bin order, views in order,
pixels ascending, taps in row-major order), except that a bin's terms are
not summed apart before they join the level's sums: equal to float32
rounding (tested), and bit-identical whatever the thread count.
"""

from __future__ import annotations

import numpy as np

from lfbench.ops import jit
from lfbench.ops.defocus import code_boxes

BACKENDS = ("numba", "drjit")  # where ScatterPass.run adds the pairs up

#: Columns of a pair in the job table: the view (its row of the code maps), the side, the bin code, the move,
#: where its dense kernel starts and its side, the box of its pixels (rows r0..r1, columns c0..c1 of the
#: view's code map), and where its colours are read: the source image and the whole-pixel offset into it.
_VIEW, _SIDE, _CODE, _DY, _DX, _K0, _KN, _R0, _R1, _C0, _C1, _SRC, _RY, _RX = range(14)

#: How a read outside the source image is answered (lfbench.ops.shift's borders, within one image size).
BORDERS = {"edge": 0, "zero": 1, "reflect": 2}

#: Kernels of at most this many non-zero taps go through the pass.  Its cost grows with the taps (a
#: run's multiply-adds tap by tap); a separable convolution's with their square root, and measured
#: (3x3x512 two planes, single scale) the pass is 3.6x faster at cells of 8 px (100 taps), 2.5x at 16 px
#: and level at 24 px (700 taps).
MAX_TAPS = 400

#: Runs of at least this many consecutive pixels of a pair in a row go through the kernel tap by tap, each
#: tap one contiguous multiply-add over the run (:func:`_run_taps`); shorter ones pixel by pixel.
RUN_MIN = 4


@jit.compiled
def _first_at_least(order, a, b, value):
    """The first i in [a, b) with ``order[i] >= value`` (``order`` ascending there), else b."""
    while a < b:
        m = (a + b) // 2
        if order[m] < value:
            a = m + 1
        else:
            b = m
    return a


@jit.compiled
def code_run(cmap, base, at, code):
    """``(xs, xe)``: the next run of ``code`` in the row of the flat code map ``cmap`` that starts at ``base``,
    searched over columns ``at = (x, c1)``: its columns xs .. xe - 1; xs = c1 when there is none."""
    x, c1 = at
    while x < c1 and cmap[base + x] != code:
        x += 1
    xs = x
    while x < c1 and cmap[base + x] == code:
        x += 1
    return xs, x


@jit.compiled
def _kernel_rows(kern, y0, band):
    """``(nk, h, first, end)``: the side and half of the dense kernel ``kern`` (nk x nk, flat) and the range of
    its rows u whose output rows ``y0 + u - h`` lie in ``band = (r0, r1)``."""
    nk = int(np.sqrt(kern.size) + 0.5)
    h = nk // 2
    return nk, h, max(0, band[0] - y0 + h), min(nk, band[1] - y0 + h)


@jit.compiled
def _scatter_pixel(sums, row, at, kern, band):
    """One pixel ``at = (p, y0, x0, W)`` (pixel p of the flat RGB image ``row``, drawn at (y0, x0)) through the
    non-zero taps of the dense kernel ``kern`` (nk x nk, flat) into the rows ``band``."""
    num, den = sums
    p, y0, x0, W = at
    v0, v1, v2 = row[3 * p], row[3 * p + 1], row[3 * p + 2]
    nk, h, ua, ub = _kernel_rows(kern, y0, band)
    for u in range(ua, ub):
        yy = y0 + u - h
        for v in range(nk):
            w = kern[u * nk + v]
            xx = x0 + v - h
            if w != 0 and 0 <= xx < W:
                q = yy * W + xx
                num[3 * q] += w * v0
                num[3 * q + 1] += w * v1
                num[3 * q + 2] += w * v2
                den[q] += w


@jit.compiled
def read_outside(dst, image, shape, at, border):
    """``dst[:3 L]`` = the L pixels of row y, columns x .. x + L - 1 (``at = (y, x, L)``) of the flat RGB
    ``image`` (``shape = (H, W)``), some outside it: ``border`` 0 the nearest edge pixel, 1 zero, 2 the mirror
    (edge pixel repeated, within one image size), as :func:`lfbench.ops.shift.sample_shifted` brings them in."""
    H, W = shape
    y, x0, L = at
    for i in range(L):
        yy, xx = y, x0 + i
        if border == 1 and not (0 <= yy < H and 0 <= xx < W):
            dst[3 * i] = dst[3 * i + 1] = dst[3 * i + 2] = 0.0
            continue
        if border == 2:
            yy = -yy - 1 if yy < 0 else (2 * H - yy - 1 if yy >= H else yy)
            xx = -xx - 1 if xx < 0 else (2 * W - xx - 1 if xx >= W else xx)
        yy = min(max(yy, 0), H - 1)
        xx = min(max(xx, 0), W - 1)
        q = 3 * (yy * W + xx)
        dst[3 * i], dst[3 * i + 1], dst[3 * i + 2] = image[q], image[q + 1], image[q + 2]


@jit.compiled
def _axpy(dst, w, src):
    """``dst += w src`` (equal lengths)."""
    for i in range(dst.size):
        dst[i] += w * src[i]


@jit.compiled
def _add(dst, w):
    """``dst += w``."""
    for i in range(dst.size):
        dst[i] += w


_NO_VALUES = np.zeros((0, 4), np.float32)
_NO_ROW = np.zeros(0, np.float32)


@jit.compiled
def _run_taps(sums, src, at, kern, band):
    """A run of pixels of one row through the non-zero taps of the dense kernel ``kern``, tap by tap: each
    tap one contiguous multiply-add over the run (no dependence between its elements).

    ``at = (p, y0, x0, L, W)``: the run's L pixels are drawn at (y0, x0 .. x0 + L - 1); ``src = (row,
    vals)``: with ``vals`` empty, pixel x is a view's ``row[3 (p + x) ..]`` (flat RGB) with alpha 1, else
    ``vals[p + x]`` (premultiplied colour, alpha).
    """
    num, den = sums
    row, vals = src
    given = vals.shape[0] > 0
    p, y0, x0, L, W = at
    nk, h, ua, ub = _kernel_rows(kern, y0, band)
    for u in range(ua, ub):
        yy = y0 + u - h
        for v in range(nk):
            w = kern[u * nk + v]
            if w == 0:
                continue
            # out(y0 + u - h, x0 + x + v - h) += w M(x) for the x whose target lies in the image
            xa = max(0, h - v - x0)
            xb = min(L, W - (x0 + v - h))
            if xa >= xb:
                continue
            q = yy * W + x0 + v - h
            if not given:
                _axpy(num[3 * (q + xa):3 * (q + xb)], w, row[3 * (p + xa):3 * (p + xb)])
                _add(den[q + xa:q + xb], w)
                continue
            for x in range(xa, xb):
                num[3 * (q + x)] += w * vals[p + x, 0]
                num[3 * (q + x) + 1] += w * vals[p + x, 1]
                num[3 * (q + x) + 2] += w * vals[p + x, 2]
                den[q + x] += w * vals[p + x, 3]


@jit.compiled
def _pass(sums, src, W, jobs, kern, band):
    """Every pair of ``jobs`` for the output rows ``band = (r0, r1)``.

    ``sums = (num_bg, den_bg, num_fg, den_fg)``: (3 H W,) and (H W,) float32 (flat), added to;
    ``src = (images (V, 3 H W) float32, codes (N or 1, H W), border)``: the images the colours are read
    from, the views' maps of bin codes (one map: every view's) and the border code (:data:`BORDERS`);
    ``kern``: the pairs' dense kernels, flat float32.  A pair's pixels are those of its code inside its box,
    taken row by row in runs, their colours read at the pair's offset into its image; a pixel that its move
    takes outside the image is not read; taps outside it are dropped.
    """
    num_b, den_b, num_f, den_f = sums
    images, codes, border = src
    H = den_b.shape[0] // W
    outside = np.empty(3 * W, np.float32)  # a run's colours read across the image border
    for j in range(jobs.shape[0]):
        n, side, code = jobs[j, _VIEW], jobs[j, _SIDE], jobs[j, _CODE]
        dy, dx = jobs[j, _DY], jobs[j, _DX]
        image, ry, rx = images[jobs[j, _SRC]], jobs[j, _RY], jobs[j, _RX]
        k = kern[jobs[j, _K0]:jobs[j, _K0] + jobs[j, _KN] * jobs[j, _KN]]
        h = jobs[j, _KN] // 2
        # the box's rows y whose output rows y + dy + (u - h) can fall in the band
        lo = max(band[0] - dy - h, jobs[j, _R0], 0)
        hi = min(band[1] - dy + h, jobs[j, _R1], H)
        c0, c1 = jobs[j, _C0], jobs[j, _C1]
        cmap = codes[n if codes.shape[0] > 1 else 0]  # one map: every view takes the same pixels
        out = (num_f, den_f) if side > 0 else (num_b, den_b)
        for y in range(lo, hi):
            y0 = y + dy
            if y0 < 0 or y0 >= H:  # moved outside the image: not read
                continue
            base = y * W
            x = c0
            while x < c1:
                xs, x = code_run(cmap, base, (x, c1), code)  # the run of the code's pixels xs .. x - 1
                if xs >= c1:
                    break
                xa = max(xs, -dx)
                L = min(x - 1, W - 1 - dx) - xa + 1
                if L <= 0:
                    continue
                at = (y0, xa + dx, L, W)
                sy, sx = y + ry, xa + rx
                if 0 <= sy < H and sx >= 0 and sx + L <= W:  # read in place
                    _run(out, image, (sy * W + sx, *at), k, band)
                else:
                    read_outside(outside, image, (H, W), (sy, sx, L), border)
                    _run(out, outside, (0, *at), k, band)


@jit.compiled
def _run(out, row, at, k, band):
    """The L pixels ``p ..`` of the flat RGB ``row``, drawn at (y0, x0 ..) (``at = (p, y0, x0, L, W)``): a run
    of at least :data:`RUN_MIN` tap by tap (:func:`_run_taps`), a shorter one pixel by pixel."""
    p, y0, x0, L, W = at
    if L >= RUN_MIN:
        _run_taps(out, (row, _NO_VALUES), at, k, band)
    else:
        for i in range(L):
            _scatter_pixel(out, row, (p + i, y0, x0 + i, W), k, band)


@jit.compiled
def _values_pass(sums, src, shape, jobs, kern, band):
    """Every job of :class:`ValuePass` for the output rows ``band``: ``src = (ys, xs, vals)`` concatenated
    (each job's pixels y sorted, x ascending within a row); ``jobs`` columns side, first, end, dy, dx, k0, nk."""
    num_b, den_b, num_f, den_f = sums
    ys, xs, vals = src
    H, W = shape
    r0, r1 = band
    for j in range(jobs.shape[0]):
        side, first, end = jobs[j, 0], jobs[j, 1], jobs[j, 2]
        dy, dx, k0, nk = jobs[j, 3], jobs[j, 4], jobs[j, 5], jobs[j, 6]
        k = kern[k0:k0 + nk * nk]
        h = nk // 2
        i = _first_at_least(ys, first, end, r0 - dy - h)
        stop = _first_at_least(ys, i, end, r1 - dy + h)
        out = (num_f, den_f) if side > 0 else (num_b, den_b)
        while i < stop:
            y = ys[i]
            e = i + 1  # the run of consecutive pixels in row y
            while e < stop and ys[e] == y and xs[e] == xs[e - 1] + 1:
                e += 1
            y0 = y + dy
            if 0 <= y0 < H:
                xa = max(xs[i], -dx)  # moved outside the image: not read
                xb = min(xs[e - 1], W - 1 - dx)
                if xa <= xb:
                    _run_taps(out, (_NO_ROW, vals), (i + xa - xs[i], y0, xa + dx, xb - xa + 1, W), k, (r0, r1))
            i = e


class PixelBins:
    """Pixels by bin, as :class:`ScatterPass` reads them: per view a map of bin codes and per code the box
    that holds its pixels.

    ``codes`` (N, H, W) int16: each view's own bin code per pixel (:func:`lfbench.ops.defocus.bin_codes` of
    its forward-warped disparity; the filter's own masks per view), or (1, H, W), the same pixels for every
    view (Eq. 11's one mask per bin, the centre view's, as the printed filter and sibr use it:
    :meth:`shared`).  ``boxes`` (N or 1, C, 4) and ``counts`` (N or 1, C) int64: code c's box ``(r0, r1, c0,
    c1)`` and its number of pixels at column c + 1 (:func:`lfbench.ops.defocus.code_boxes`), C the same for
    every row.
    """

    def __init__(self, codes: np.ndarray, boxes: np.ndarray, counts: np.ndarray):
        self.codes, self.boxes, self.counts = codes, boxes, counts

    @classmethod
    def from_codes(cls, codes: np.ndarray) -> "PixelBins":
        """From maps of bin codes, (N, H, W) or one (H, W) for every view (-1 or below: in no bin, as -1)."""
        codes = np.asarray(codes)
        codes = np.ascontiguousarray(np.maximum(codes if codes.ndim == 3 else codes[None], -1), np.int16)
        top = int(codes.max(initial=-1))
        got = [code_boxes(c, top) for c in codes]
        return cls(codes, np.stack([g[0] for g in got]), np.stack([g[1] for g in got]))

    @classmethod
    def shared(cls, codes: np.ndarray) -> "PixelBins":
        """One map for every view from one bin code per pixel (-1 or below: in no bin), e.g.
        :func:`lfbench.ops.defocus.bin_codes`."""
        return cls.from_codes(np.asarray(codes)[None])

    def __len__(self) -> int:
        return self.codes.shape[0]

    def _row(self, n: int) -> int:
        return n if self.codes.shape[0] > 1 else 0

    def box(self, n: int, code: int) -> tuple[int, int, int, int] | None:
        """``(r0, r1, c0, c1)``: the box of view n's pixels of bin ``code``, None when it has none."""
        if not -1 <= code < self.counts.shape[1] - 1 or self.counts[self._row(n), code + 1] == 0:
            return None
        return tuple(int(v) for v in self.boxes[self._row(n), code + 1])

    def count(self, n: int, code: int) -> int:
        """How many pixels view n has in bin ``code``."""
        return 0 if self.box(n, code) is None else int(self.counts[self._row(n), code + 1])

    def of_code(self, code: int, views: list) -> tuple[list, list]:
        """``(counts, boxes)`` of bin ``code`` in each of ``views``: :meth:`count` and :meth:`box` (as plain ints;
        a box where the count is 0 is meaningless) of them all in one array read."""
        if not -1 <= code < self.counts.shape[1] - 1:
            return [0] * len(views), [(0, 0, 0, 0)] * len(views)
        rows = [self._row(n) for n in views]
        return self.counts[rows, code + 1].tolist(), [tuple(b) for b in self.boxes[rows, code + 1].tolist()]

    def pixels(self, n: int, code: int) -> np.ndarray:
        """View n's pixels of bin ``code``, flat and ascending (empty: none)."""
        box = self.box(n, code)
        if box is None:
            return np.zeros(0, np.int64)
        r0, r1, c0, c1 = box
        W = self.codes.shape[2]
        y, x = np.nonzero(self.codes[self._row(n), r0:r1, c0:c1] == code)
        return (y + r0) * W + (x + c0)


class ValuePass:
    """Pixels with given values (the multi-scale filter's aligned level pixels) through their kernels' taps, every
    (bin, view) pair of one level in one pass: as :class:`ScatterPass`, but each pair brings its own pixels
    ``(y, x, vals (K, 4))`` (level coordinates, y sorted and x ascending within a row, possibly outside the
    image; vals = premultiplied colour and alpha) instead of reading a view's."""

    def __init__(self, shape: tuple[int, int]):
        if not jit.enabled():
            raise RuntimeError("ValuePass needs the compiled kernels (numba, LFBENCH_JIT not 0)")
        self.shape = (int(shape[0]), int(shape[1]))
        self._jobs: list = []
        self._pixels: list = []
        self._kernels: list = []
        self._nk = self._np = 0
        self.work = 0

    def __len__(self) -> int:
        return len(self._jobs)

    def add(self, side: int, pixels, kernel: np.ndarray, move) -> None:
        """One pair: ``pixels = (y, x, vals)`` drawn at ``(y, x) + move`` and spread through ``kernel``'s non-zero
        taps: ``out(p + move + u) += h(u) vals(p)``."""
        y, x, vals = pixels
        nnz = int(np.count_nonzero(kernel > 0))
        if len(y) == 0 or nnz == 0:
            return
        self._pixels.append((np.asarray(y, np.int64), np.asarray(x, np.int64), np.asarray(vals, np.float32)))
        kk = np.where(kernel > 0, kernel, 0).astype(np.float32).ravel()
        self._kernels.append(kk)
        self._jobs.append((1 if side > 0 else -1, self._np, self._np + len(y), int(move[0]), int(move[1]), self._nk,
                           kernel.shape[0]))
        self._np += len(y)
        self._nk += kk.size
        self.work += len(y) * nnz

    def add_masked(self, side: int, views: np.ndarray, mask, kernels: list, budget: float = float("inf")) -> bool:
        """Eq. 11 with one (soft) mask for every view: ``mask = (alpha_d (h, w), box)`` at this level, each view n of
        ``views`` (N, h, w, 3) with a kernel (``kernels[n]``, None: no mass) brings ``(I_n x alpha_d, alpha_d)``
        at the mask's pixels, unmoved.  Lists nothing and returns False when the values would exceed
        ``budget`` bytes (16 per pixel and view)."""
        alpha, (r0, r1, c0, c1) = mask
        y, x = np.nonzero(alpha[r0:r1, c0:c1] > 0)
        if 16 * len(y) * sum(k is not None for k in kernels) > budget:
            return False
        y, x = y + r0, x + c0
        m = alpha[y, x].astype(np.float32)[:, None]
        for n, k in enumerate(kernels):
            if k is not None:
                self.add(side, (y, x, np.concatenate([views[n][y, x] * m, m], axis=1)), k, (0, 0))
        return True

    def run(self, sums_bg: tuple[np.ndarray, np.ndarray], sums_fg: tuple[np.ndarray, np.ndarray]) -> None:
        """Add every pair into the sides' sums at this level (``(numerator (h, w, 3), denominator (h, w))``)."""
        if not self._jobs:
            return
        H, W = self.shape
        jobs = np.array(self._jobs, np.int64)
        kern = np.concatenate(self._kernels)
        src = tuple(np.ascontiguousarray(np.concatenate([p[i] for p in self._pixels])) for i in range(3))
        sums = (sums_bg[0].reshape(-1), sums_bg[1].reshape(-1), sums_fg[0].reshape(-1), sums_fg[1].reshape(-1))
        parts = min(jit.threads(), max(1, H // 16))
        if parts == 1 or self.work < jit.PARALLEL_MIN_WORK:
            _values_pass(sums, src, self.shape, jobs, kern, (0, H))
            return
        bounds = np.linspace(0, H, parts + 1).round().astype(np.int64)
        jit.map_threads(lambda p: _values_pass(sums, src, self.shape, jobs, kern,
                                               (int(bounds[p]), int(bounds[p + 1]))), list(range(parts)))


def reads_in_place(moves, shape: tuple[int, int], border: str) -> bool:
    """Whether :meth:`ScatterPass.reading` can read views at whole-pixel ``moves`` (N, 2) of images of ``shape``
    with ``border``: every border but a reflection beyond one image size (``sample_shifted``'s own rule there)."""
    m = np.abs(np.asarray(moves).reshape(-1, 2))
    return border != "reflect" or not len(m) or (m[:, 0].max() <= shape[0] and m[:, 1].max() <= shape[1])


class ScatterPass:
    """The (bin, view) pairs of one level whose kernels scatter straight through their taps, run in one pass.

    ``views`` (N, H, W, 3) float32: the level's (shifted) views; ``bins``: their pixels by bin
    (:class:`PixelBins`), whose alpha_d are binary (weight 1).
    """

    def __init__(self, views: np.ndarray, bins, backend: str = "numba"):
        if backend not in BACKENDS:
            raise ValueError(f"ScatterPass backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        if backend == "numba" and not jit.enabled():
            raise RuntimeError("ScatterPass needs the compiled kernels (numba, LFBENCH_JIT not 0)")
        self.views, self.bins, self.backend = views, bins, backend
        # where view n's colours are read: image index[n] of `views` at k + moves[n], `border` outside
        self._index, self._moves, self._border = np.arange(len(views)), np.zeros((len(views), 2), np.int64), "edge"
        self._jobs: list = []
        self._kernels: list = []  # dense, flat float32
        self._nk = 0
        self.work = 0  # pixel-taps listed

    @classmethod
    def reading(cls, read, bins) -> "ScatterPass":
        """A (numba) pass whose view n is read in place from ``images[index[n]]`` at ``k + moves[n]`` (whole
        pixels; ``border`` beyond the image, as :func:`lfbench.ops.shift.sample_shifted` brings it in):
        ``read = (images (V, H, W, 3) float32, index (N,), moves (N, 2), border)``, e.g. the light field's
        own views at each view's shift towards the focus, instead of shifted copies."""
        images, index, moves, border = read
        if border not in BORDERS:
            raise ValueError(f"ScatterPass border must be one of {', '.join(BORDERS)}, got {border!r}")
        moves = np.asarray(moves, np.int64).reshape(-1, 2)
        if not reads_in_place(moves, images.shape[1:3], border):
            raise ValueError("ScatterPass: a reflected read reaches at most one image size outside the image")
        one = cls(images, bins)
        one._index, one._moves, one._border = np.asarray(index, np.int64), moves, border
        return one

    def __len__(self) -> int:
        return len(self._jobs)

    def add_bin(self, side: int, code: int, kernels: list, moves: np.ndarray) -> None:
        """Bin ``code`` on ``side`` (-1 background, +1 foreground) in every view n with a kernel: its pixels
        moved by ``moves[n]`` = (dy, dx) whole pixels and spread through the non-zero taps of ``kernels[n]``
        (centred, odd side; None: no mass): ``out(x + move + u) += h(u) (I(x), 1)``."""
        sgn = 1 if side > 0 else -1
        use = [n for n, k in enumerate(kernels) if k is not None]
        if not use:
            return
        size = kernels[use[0]].shape[0]
        if any(kernels[n].shape[0] != size for n in use):  # one stack per kernel size
            for n in use:
                self.add_bin(side, code, [kernels[m] if m == n else None for m in range(len(kernels))], moves)
            return
        stack = np.stack([kernels[n] for n in use])
        flat = np.where(stack > 0, stack, 0).astype(np.float32).reshape(len(use), -1)
        nnz = np.count_nonzero(flat, axis=1)
        counts, boxes = self.bins.of_code(code, use)  # what PixelBins.count and .box give, for all at once
        for row, n in enumerate(use):
            if counts[row] == 0 or nnz[row] == 0:
                continue
            self._kernels.append(flat[row])
            self._jobs.append((n, sgn, code, int(moves[n, 0]), int(moves[n, 1]), self._nk, size, *boxes[row],
                               int(self._index[n]), int(self._moves[n, 0]), int(self._moves[n, 1])))
            self._nk += flat.shape[1]
            self.work += int(counts[row]) * int(nnz[row])

    def run(self, sums_bg: tuple[np.ndarray, np.ndarray], sums_fg: tuple[np.ndarray, np.ndarray]) -> None:
        """Add every listed pair into the sides' full-resolution ``(numerator (H, W, 3), denominator (H, W))``."""
        if not self._jobs:
            return
        V, H, W, _ = self.views.shape
        jobs = np.array(self._jobs, np.int64)
        kern = np.concatenate(self._kernels)
        if self.backend == "drjit":  # the same pairs on Dr.Jit (lfbench.ops.drjit_layers)
            from lfbench.ops.drjit_layers import scatter_pairs

            pixels = [self.bins.pixels(int(j[_VIEW]), int(j[_CODE])) for j in jobs]
            table = jobs[:, [_VIEW, _SIDE, _DY, _DX, _K0, _KN]]
            for acc, add in zip((*sums_bg, *sums_fg), scatter_pairs(self.views, pixels, table, kern)):
                acc += add
            return
        sums = (sums_bg[0].reshape(-1), sums_bg[1].reshape(-1), sums_fg[0].reshape(-1), sums_fg[1].reshape(-1))
        src = (self.views.reshape(V, H * W * 3), self.bins.codes.reshape(len(self.bins), H * W), BORDERS[self._border])
        parts = min(jit.threads(), max(1, H // 16))
        if parts == 1 or self.work < jit.PARALLEL_MIN_WORK:
            _pass(sums, src, W, jobs, kern, (0, H))
            return
        bounds = np.linspace(0, H, parts + 1).round().astype(np.int64)
        jit.map_threads(lambda p: _pass(sums, src, W, jobs, kern, (int(bounds[p]), int(bounds[p + 1]))),
                        list(range(parts)))
