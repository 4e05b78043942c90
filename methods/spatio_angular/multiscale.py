"""The multi-scale filter (``spatio_angular_ms``; Alain & Smolic 2021, Sec. 3 after Eq. 12).

Same as ``spatio_angular`` (Eq. 9-12, Algorithm 1) except where each
disparity bin is blurred: per shifted view a box pyramid with factor sigma =
1/2 (level l halves l times, :class:`lfbench.ops.pyramid.Pyramid`), and bin
d is processed at level

    l = min l >= 0 with |d - d_F| 2^-l <= max_cell_px          (:func:`lfbench.ops.pyramid.level_for`)

where its disparity is ``(d - d_F) sigma^l`` and the kernels are
``h^{(d - d_F) sigma^l}`` (Eq. 10 at that level): every view's cell is at
most ``max_cell_px`` px (default 3: `lfbench tune max_cell_px` on the dev scenes, see
:class:`..params.SpatioAngularMSParams`), so the kernels stay a few taps
whatever the defocus.
The paper's ``l = log_sigma(d)`` is read as ``log_{1/sigma}|d - d_F|`` (its
only non-negative reading) rounded up so that the cell bound holds; the
number of levels follows from the largest |d - d_F| (the paper's n).  Each
level's numerator/denominator (Eq. 11) is brought back to full resolution by
linear interpolation before Eq. 12 (:func:`lfbench.ops.pyramid.upsample_add`).
Where every bin has |d - d_F| <= max_cell_px all bins sit at level 0 and the
result equals ``spatio_angular`` exactly (tested).

Placement stays exact at every level (default ``masks="warped"``,
``mask_interpolation="nearest"``, :func:`aligned_bin`): for a bin at level
l, each view's own pixels of the bin are read at full resolution, moved to
their exact (fractional) centre-frame position ``y + o Delta + frac`` and
splatted bilinearly onto the level-l grid, so every view's copy of a point
lands on the same level pixels; each view's cell is then drawn at its exact
level-l offset ``-o Delta 2^-l``.  Only the blur is coarse: the cells tile
the CoC as at level 0 (an isolated point's disk: max/min 1.12 at level 1,
1.30 at level 2 inside r' - 2^l, tested; the box-pyramid path, which snaps
each view's copy to the 2^l grid on its own, gives 3.8 and up to 5.1), and
what remains lost is the rim and depth edges softened over ~2^l px (splat +
coarse rasterisation + linear upsampling) and the CoC radius quantised to
the bins as in single scale.  With ``masks="centre"`` or
``mask_interpolation="bilinear"`` the box pyramid of the shifted views is
used (:mod:`.dispblur`).

Compiled, every bin of a level goes through one pass with the level's
other bins (:class:`lfbench.ops.layer_pass.ValuePass`, :func:`aligned_into`),
and each view's pixels of a bin are found in its map of bin codes and read
from the light field's view in place (:func:`_aligned_code_sums`: no pixel
list, no shifted copy of the views); :func:`aligned_bin` is the same bin
blurred on its own (the reference path).
Measured (3x3x512 two planes, cells of 8, 16 and 24 px): multi-scale takes
1.0x, 0.4x and 0.2x the single-scale time - with single scale's one pass
the coarse levels pay from cells of about 16 px; below, the per-view work
both share (warped masks, shift, composite) is most of the time.

Kernel compensation: the level path blurs by itself (bilinear split, box,
linear upsampling: :func:`pyramid_variance`, 0.27 level px^2 at level 1), so
the level kernels use the CoC shrunk to keep the total variance,
``r'^2 = r^2 - 4 v`` (:func:`compensated_aperture`; a point's spread then
has the CoC's variance r^2 / 4 within 3 %, tested).  Without it the level
path's own blur would widen every defocused region beyond its CoC.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from lfbench.ops import jit
from lfbench.ops.defocus import Bin
from lfbench.ops.layer_pass import BORDERS, code_run, read_outside, reads_in_place
from lfbench.ops.masked_blur import CopyPlacement, ViewPixels, blur_sparse, crop_around
from lfbench.ops.pyramid import level_shape

from .kernels import view_kernels
from .settings import BlurSettings
from .shift import ShiftedViews

_NOTHING_LANDED = 1e-7  # a level pixel's alpha_d mass at most this is empty (OpenCV's float rounding leaves ~1e-9)


def aligned_level_pixels(idx: np.ndarray, view: np.ndarray, lvl: int, a):
    """View pixels ``idx`` (its own alpha_d) moved to where they belong in the centre frame, at level ``lvl``.

    Why: box-downsampling each view and then placing its copy would snap
    every copy to the 2^l grid on its own, and the cells would not tile the
    CoC (a point's disk: max/min 5.3 at level 2).  Here each full-resolution
    pixel ``y`` of the view goes to its centre position ``p = y + a`` (``a =
    o Delta + frac``, exact, fractional), split bilinearly over the two
    full-res pixels around it along each axis, and box-averaged to level l
    (weight ``1 / 4^l``: a level pixel stands for 4^l full-res pixels), i.e.
    the pyramid's box downsampling of the *aligned* content.  All views'
    copies of a point then land on the same level pixels with the same
    weights, and the kernels (cells at ``-o Delta 2^-l``, exact) tile.  (A
    tent splat onto the level grid would centre a point exactly but prefilter
    wider; rounding to the nearest level pixel would misplace planes.)
    Returns ``(y, x, vals (K, 4))`` on level coordinates that may lie outside
    the image (their cells can still reach in); y sorted.
    """
    if jit.enabled():  # the same sums pixel by pixel: the bin's pixels, not its full-resolution box
        return _aligned_level_sums(view.reshape(-1, 3), np.ascontiguousarray(idx), view.shape[1], float(a[0]),
                                   float(a[1]), int(lvl), _NOTHING_LANDED)
    H, W = view.shape[:2]
    y, x = idx // W, idx % W
    s = 1 << lvl
    # bilinear at full resolution (the same fraction for every pixel of the view), then the 2^l box, on a
    # dense frame over the pixels' bounding box aligned to the level grid: its cost is that box, less
    # than scattering every pixel's four bilinear taps with np.bincount (same sums).
    fay, fax = math.floor(float(a[0])), math.floor(float(a[1]))
    fy, fx = np.float32(float(a[0]) - fay), np.float32(float(a[1]) - fax)
    y1, x1 = y + fay, x + fax
    ly0, lx0 = int(y1.min()) >> lvl, int(x1.min()) >> lvl  # first level row/column of the frame
    gh = ((int(y1.max()) + 1) >> lvl) - ly0 + 1
    gw = ((int(x1.max()) + 1) >> lvl) - lx0 + 1
    D = np.zeros((gh * s, gw * s, 4), np.float32)
    flat = (y1 - (ly0 << lvl)) * (gw * s) + (x1 - (lx0 << lvl))
    D4 = D.reshape(-1, 4)
    D4[flat, :3] = view.reshape(-1, 3)[idx]
    D4[flat, 3] = 1.0
    # the bilinear split (1 - f stays, f moves one pixel on), then the 2^l box mean: OpenCV's warpAffine
    # and INTER_AREA resize (an exact box mean for an integer factor), both float32
    F = cv2.warpAffine(D, np.array([[1.0, 0.0, -float(fx)], [0.0, 1.0, -float(fy)]]), (gw * s, gh * s),
                       flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    L = cv2.resize(F, (gw, gh), interpolation=cv2.INTER_AREA).reshape(gh, gw, 4)
    ny, nx = np.nonzero(L[..., 3] > _NOTHING_LANDED)  # den > 0
    return ny + ly0, nx + lx0, L[ny, nx]


@jit.compiled
def _row_of(p, r, base, W):
    """Row of flat pixel ``p`` by stepping on from row ``r`` (starting at ``base = r W``): no division for
    ascending pixels (a bin's, as :func:`lfbench.ops.defocus.bin_pixel_index` lists them), one for a step back."""
    if p < base:
        r = p // W
        base = r * W
    while p >= base + W:
        r += 1
        base += W
    return r, base


@jit.compiled
def _splat_run(L, view, run, grid, w):
    """A run of ``m`` consecutive view pixels ``p .. p + m - 1`` moved to (y1, x1 .. x1 + m - 1), ``run = (p, m,
    y1, x1)``, split bilinearly (``w[dy, dx]``, the 1/4^l box included) and added into their level pixels of
    ``L`` (``grid = (ly0, lx0, lvl)``): along the run a level pixel's terms are summed in registers and
    added once (full-resolution column t gets ``w[dy, 0] v(t - x1) + w[dy, 1] v(t - x1 - 1)``)."""
    p, m, y1, x1 = run
    ly0, lx0, lvl = grid
    for dy in range(2):
        if w[dy, 0] == 0 and w[dy, 1] == 0:
            continue
        qy = ((y1 + dy) >> lvl) - ly0
        cur = x1 >> lvl
        a0 = a1 = a2 = a3 = np.float32(0.0)
        for t in range(x1, x1 + m + 1):
            q = t >> lvl
            if q != cur:
                L[qy, cur - lx0, 0] += a0
                L[qy, cur - lx0, 1] += a1
                L[qy, cur - lx0, 2] += a2
                L[qy, cur - lx0, 3] += a3
                a0 = a1 = a2 = a3 = np.float32(0.0)
                cur = q
            s = t - x1  # the pixel that lands here unmoved (weight w[dy, 0]) and its left neighbour (w[dy, 1])
            for dx in range(2):
                src = s - dx
                wk = w[dy, dx]
                if 0 <= src < m and wk != 0:
                    a0 += wk * view[p + src, 0]
                    a1 += wk * view[p + src, 1]
                    a2 += wk * view[p + src, 2]
                    a3 += wk
        L[qy, cur - lx0, 0] += a0
        L[qy, cur - lx0, 1] += a1
        L[qy, cur - lx0, 2] += a2
        L[qy, cur - lx0, 3] += a3


@jit.compiled
def _split_weights(fy, fx, lvl):
    """``w[dy, dx]``: the bilinear split of a move by the fractions (fy, fx), times the level's box 1 / 4^l."""
    box = np.float32(1.0 / (1 << (2 * lvl)))
    wy = (np.float32(1) - fy, fy)
    wx = (np.float32(1) - fx, fx)
    w = np.empty((2, 2), np.float32)
    for dy in range(2):
        for dx in range(2):
            w[dy, dx] = wy[dy] * wx[dx] * box
    return w


@jit.compiled
def _aligned_code_sums(src, sel, grid, eps):
    """:func:`_aligned_level_sums` of the pixels of one code, found in the view's map of bin codes and read from
    the light field in place (no pixel list, no shifted copy).

    ``src = (image (H W, 3), flat image (3 H W), codes (H W), (H, W, ry, rx, border))``: the shifted view's
    pixel k is the image's k + (ry, rx), ``border`` outside it (:func:`lfbench.ops.layer_pass.read_outside`);
    ``sel = (code, r0, r1, c0, c1)``: the code and the box of its pixels (tight); ``grid = (ay, ax, lvl)``.
    The same runs in the same order as the pixel list, so the same sums.
    """
    image, flat, cmap, geom = src
    H, W, ry, rx, border = geom
    code, r0, r1, c0, c1 = sel
    ay, ax, lvl = grid
    fay, fax = np.floor(ay), np.floor(ax)
    iy, ix = int(fay), int(fax)
    ly0, lx0 = (r0 + iy) >> lvl, (c0 + ix) >> lvl
    gh = ((r1 + iy) >> lvl) - ly0 + 1
    gw = ((c1 + ix) >> lvl) - lx0 + 1
    L = np.zeros((gh, gw, 4), np.float32)
    w = _split_weights(np.float32(ay - fay), np.float32(ax - fax), lvl)
    buf = np.empty((W, 3), np.float32)
    for y in range(r0, r1):
        base = y * W
        x = c0
        while x < c1:
            xs, x = code_run(cmap, base, (x, c1), code)  # the run xs .. x - 1 of the code's pixels
            if xs >= c1:
                break
            m = x - xs
            sy, sx = y + ry, xs + rx
            if 0 <= sy < H and sx >= 0 and sx + m <= W:
                _splat_run(L, image, (sy * W + sx, m, y + iy, xs + ix), (ly0, lx0, lvl), w)
            else:
                read_outside(buf.reshape(-1), flat, (H, W), (sy, sx, m), border)
                _splat_run(L, buf, (0, m, y + iy, xs + ix), (ly0, lx0, lvl), w)
    return _landed(L, (ly0, lx0), eps)


@jit.compiled
def _aligned_level_sums(view, idx, W, ay, ax, lvl, eps):
    """:func:`aligned_level_pixels` pixel by pixel: each pixel's four bilinear taps (the shift (ay, ax)) added
    straight into its level pixels (weight 1 / 4^l), so the cost is the bin's pixels, not their bounding box;
    returns the level pixels of mass above ``eps`` as ``(y, x, vals (K, 4))``, y sorted."""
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
    w = _split_weights(fy, fx, lvl)
    r, base = 0, 0
    i = 0
    while i < n:
        p = idx[i]
        r, base = _row_of(p, r, base, W)
        e = i + 1  # the run of consecutive pixels in row r: its level pixels summed in registers
        while e < n and idx[e] == idx[e - 1] + 1 and idx[e] - base < W:
            e += 1
        _splat_run(L, view, (p, e - i, r + iy, p - base + ix), (ly0, lx0, lvl), w)
        i = e
    return _landed(L, (ly0, lx0), eps)


@jit.compiled
def _landed(L, origin, eps):
    """The level pixels of ``L`` (gh, gw, 4) whose mass is above ``eps``, as ``(y, x, vals (K, 4))`` on level
    coordinates (``L``'s first pixel at ``origin``), y sorted."""
    ly0, lx0 = origin
    gh, gw = L.shape[0], L.shape[1]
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


def pyramid_variance(lvl: int) -> float:
    """Blur the level-``lvl`` path adds on top of the kernels, per axis, in level px^2.

    The bilinear split at full resolution (``f (1 - f)``, 1/6 on average over
    f), the 2^l box, and the linear upsampling (a tent of half-width one
    level pixel): ``(1/6) / s^2 + (1 - 1/s^2) / 12 + 1/6`` with ``s = 2^l``
    (0.27 at level 1, 0.25 at level 2).
    """
    s2 = float(4**lvl)
    return (1.0 / 6.0) / s2 + (1.0 - 1.0 / s2) / 12.0 + 1.0 / 6.0


def compensated_aperture(aperture: float, delta: float, lvl: int) -> float:
    """rho_A for the level-``lvl`` kernels of a bin of level disparity ``delta``: the CoC shrunk by the pyramid's blur.

    A disk of radius r has variance r^2 / 4 per axis; the level path adds
    :func:`pyramid_variance`, so the kernels use ``r'^2 = r^2 - 4 v`` (never
    below r^2 / 4), ``r = rho_A |delta|``, and the total blur keeps the
    CoC's variance.
    """
    r = float(aperture) * abs(float(delta))
    if lvl <= 0 or r == 0.0:
        return float(aperture)
    r2 = max(r * r - 4.0 * pyramid_variance(lvl), 0.25 * r * r)
    return math.sqrt(r2) / abs(float(delta))


def _aligned_pixels(b: Bin, lvl: int, shifted: ShiftedViews, settings: BlurSettings, view_pixels):
    """Each view's aligned level pixels of bin ``b`` and its level kernels: ``(got, kernels, t)`` with ``got``
    ``{view: (y, x, vals)}`` (:func:`aligned_level_pixels`) and ``t = round(o Delta 2^-l)`` the whole level
    pixels each view's cell is drawn away by (the rest is in its kernel)."""
    offsets = shifted.offsets
    delta = b.delta * 2.0**-lvl  # (d - d_F) sigma^l
    a_full = offsets * b.delta + shifted.frac  # where p's copy is: p - a
    t_ = np.round(offsets * delta)
    all_off, _, rows = shifted.group_offsets()  # kernels for all the aperture's views, this group's rows
    all_od = all_off * delta
    kernels = view_kernels(all_off, delta, compensated_aperture(settings.aperture, delta, lvl), settings.shape,
                           residuals=np.round(all_od) - all_od, supersample=settings.supersample,
                           grid=settings.grid).take(rows)
    todo = [n for n in range(len(view_pixels))
            if kernels.kernels[n] is not None and view_pixels.count(n, b.code) > 0]
    source, index, moves, border = shifted.read()
    if jit.enabled() and len(view_pixels) == len(index) and reads_in_place(moves, shifted.image_shape, border):
        H, W = shifted.image_shape
        images = source.reshape(len(source), H * W, 3)

        def one(n):  # view n's pixels of the bin straight from its code map and the light field's view
            src = (images[index[n]], images[index[n]].reshape(-1), view_pixels.codes[n].reshape(-1),
                   (H, W, int(moves[n, 0]), int(moves[n, 1]), BORDERS[border]))
            return _aligned_code_sums(src, (b.code, *view_pixels.box(n, b.code)),
                                      (float(a_full[n, 0]), float(a_full[n, 1]), int(lvl)), _NOTHING_LANDED)
    else:
        views = shifted.views  # made here: it runs on the same threads as the views below

        def one(n):
            return aligned_level_pixels(view_pixels.pixels(n, b.code), views[n], lvl, a_full[n])
    # views are independent: on lfbench.ops.jit's threads when compiled (the same arrays whatever the count)
    got = dict(zip(todo, jit.map_threads(one, todo)))
    return got, kernels, t_.astype(np.int64)


def aligned_into(one_pass, b: Bin, lvl: int, shifted: ShiftedViews, settings: BlurSettings, view_pixels) -> None:
    """:func:`aligned_bin`'s pairs listed in ``one_pass`` (a :class:`lfbench.ops.layer_pass.ValuePass` of
    level ``lvl``), to be summed with the level's other bins in one compiled pass."""
    got, kernels, t_ = _aligned_pixels(b, lvl, shifted, settings, view_pixels)
    for n, pixels in got.items():
        one_pass.add(b.side, pixels, kernels.kernels[n], -t_[n])  # drawn around p - t, the rest in the kernel


def aligned_bin(b: Bin, lvl: int, shifted: ShiftedViews, settings: BlurSettings, view_pixels):
    """One multi-scale bin (level ``lvl`` > 0) with the exact sub-pixel geometry of level 0.

    Each view's own pixels of the bin are read at full resolution and moved
    to their centre positions (:func:`aligned_level_pixels`), then blurred at
    level l by the view's cell drawn at its exact level-l offset ``-o Delta
    2^-l`` (integer part ``t = round(o Delta 2^-l)`` by scattering, the rest
    ``r = t - o Delta 2^-l`` in the kernel, as :func:`.kernels.copy_residuals`
    with weight 1): only the blur is coarse, not the placement.  Returns
    ``(box, level size, crop)`` or None.
    """
    h_, w_ = size = level_shape(shifted.image_shape, lvl)
    got, kernels, t_ = _aligned_pixels(b, lvl, shifted, settings, view_pixels)
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4), np.float32))
    pix, pvals, ext = [], [], []
    for n in range(len(view_pixels)):
        if n not in got:
            pix.append(empty[:2] + (None,))
            pvals.append(empty[2])
            continue
        y, x, v = got[n]
        pix.append((y, x, None))
        pvals.append(v)
        ext.append((y[0] - t_[n, 0], y[-1] - t_[n, 0], x.min() - t_[n, 1], x.max() - t_[n, 1]))
    if not ext:
        return None
    e = np.array(ext)
    box0 = (max(int(e[:, 0].min()), 0), min(int(e[:, 1].max()) + 1, h_),
            max(int(e[:, 2].min()), 0), min(int(e[:, 3].max()) + 1, w_))
    if box0[0] >= box0[1] or box0[2] >= box0[3]:
        box0 = (0, 0, 0, 0)
    box = crop_around(box0, kernels.half + 2, size)
    if box[0] >= box[1] or box[2] >= box[3]:
        return None
    place = CopyPlacement(np.zeros_like(t_, dtype=np.int64), t_)
    return box, size, blur_sparse(None, ViewPixels(pix, pvals), kernels, place, box)
