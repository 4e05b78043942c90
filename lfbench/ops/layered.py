"""Building blocks of the spatio-angular filter (Alain & Smolic 2021, Sec. 2-3).

Shared by ``methods/spatio_angular.py``, ``methods/spatio_angular_ms.py`` and
``methods/sibr.py``; nothing here imports a plugin.

Notation (lfbench's sign convention, see :mod:`lfbench.core.geometry`): Delta =
d - d_F is a disparity relative to the focal plane, ``o = (i - i_r, j -
j_r)`` a view's offset, rho_A the aperture radius in view steps, ``A`` the
aperture shape of radius rho_A in offset units.

Geometry that everything below rests on.  After the refocusing shift (Eq. 9)
a point at pixel ``k0`` of the centre view, at disparity ``d``, appears in
shifted view ``o`` at ``p_o = k0 - o Delta``.  Shift-and-sum therefore paints
one copy per view on a lattice of spacing ``|Delta|`` px; the copies fill the
set ``k0 - Delta A`` - the circle of confusion of radius ``rho_C = rho_A
|Delta|`` (Eq. 6), point-reflected for ``Delta > 0`` (irrelevant for the disk,
visible for odd polygons).  An output pixel ``x = k0 - Delta a`` "belongs" to
the aperture point ``a = (k0 - x) / Delta``; the nearest lattice point
``round(a)`` names the view responsible for it.  So view ``o``'s kernel
(Eq. 10), relative to its copy at ``p_o`` (``u = x - p_o``, ``a = o - u /
Delta``), is::

    h_o(u) = [ |u_y|, |u_x| < |Delta| / 2 ]  *  [ o - u / Delta in A ]  /  |C|

- its lattice cell (side ``|Delta|``) intersected with the CoC.  The cells
tile the plane, so the kernels of all views tile the CoC and their masses sum
to 1; a view whose cell crosses the aperture boundary contributes its clipped
part even if its centre lies outside the aperture.  The paper's condition
"|k - i| <= |d - d_F|" is this cell, read as a half-width of |Delta|/2: with
a half-width of |Delta| every pixel would be claimed by about four views.
Kernels are rasterised with supersampling and normalised by their *discrete*
total mass, so that the energy of a point is preserved to rounding.

Sub-pixel positions: the views are shifted by whole pixels (``round(o
d_F)``); the rest of the shift and the fraction of ``o Delta`` are applied
by the kernels: each view's content is read at its copy's exact position (a
bilinear read folded into the kernel) and its cell rasterised at that exact
position, so all cells are one partition of a shared sub-sample grid and
tile the CoC exactly (:func:`copy_residuals`; for cells under 2.5 px the
draw position is blended towards the read pixel, :func:`exact_weight`).  Drawing the cells around
whole pixels of interpolated views misplaced them by up to 1/2 px: at Delta
= 4.5 a point's disk had max/min 1.65 (bilinear) to 4.0 (nearest).

Masks (Eq. 11's alpha_d): by default each view's own pixels at the bin's
disparity, from the centre map forward-warped into that view
(:func:`warp_disparity`, :func:`view_pixel_index`; ``masks="warped"``); the
centre view's mask moved to the copies (``masks="centre"``) blurs occluders
seen at a side view's copy position into the background (see
:func:`dispblur`).  The warp costs one z-buffered scatter, a hole fill and
a sort per view (about 13 ms per 512^2 view).

Performance: a cell entirely inside the aperture has a separable kernel, so
views with the same sub-pixel residuals are summed first and convolved
once (an x pass per group, a y pass per row key); only the views with
clipped cells are convolved separately (direct taps when small, else FFT
accumulated in the Fourier domain, one inverse per bin).  Each bin
works on the bounding box of its mask, grown by the largest copy offset and
kernel reach, and the three colour channels and the mask (numerator and
denominator of Eq. 11) are one 4-channel array.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft

from lfbench.ops.aperture import Aperture
from lfbench.ops.shift import sample_shifted

_SPARSE_MAX_TAPS = 2  # clipped kernels: sparse scatter up to this many taps, else the accumulator (measured fastest on 5x5 and 9x9 x 512^2)
_DIRECT_MAX_TAPS = 12  # kernels with at most this many non-zero taps are applied by direct sums
_EPS = 1e-6  # masses below this are numerical noise (kernel masses sum to 1)


# --------------------------------------------------------------------- Eq. 6
def coc_radius(delta, aperture: float):
    """Eq. 6: ``rho_C = rho_A |d - d_F|`` in pixels (``delta = d - d_F``)."""
    return float(aperture) * np.abs(delta)


def in_focus_threshold(aperture: float) -> float:
    """Eq. 8: a point is in focus when ``|d - d_F| <= 1 / (2 rho_A)`` (CoC <= 1/2 px)."""
    return 1.0 / (2.0 * float(aperture))


# ---------------------------------------------------------- disparity bins
@dataclass(frozen=True)
class Bin:
    """One step of the disparity loop of Algorithm 1 (DISPBLUR)."""

    side: int  # -1 background (d - d_F < -1/(2 rho_A)), +1 foreground (> +1/(2 rho_A))
    index: int  # 0 = nearest to the focal plane
    delta: float  # representative d - d_F: the mean over the bin's pixels
    mask: np.ndarray  # (H, W) bool, alpha_d (centre view coordinates)
    bbox: tuple[int, int, int, int]  # r0, r1, c0, c1 (exclusive ends) of the mask


def disparity_bins(D: np.ndarray, focus: float, aperture: float, *, bin_px: float = 1.0) -> list[Bin]:
    """Quantise ``Delta = D - d_F`` into the bins of the disparity loop.

    Why these bins: the paper's "for d = d_start to d_end" has no step, and
    line 17's ``d <= |D - d_F| <= d + 1`` is a unit step in disparity whose
    closed ends put a pixel in two bins.  We use half-open bins of width
    ``w = bin_px / rho_A`` in ``|Delta|``, counted outwards from the in-focus
    threshold ``t = 1/(2 rho_A)``: bin n holds ``t + n w < |Delta| <= t + (n+1)
    w`` on its side.  Between two bins the CoC radius changes by ``bin_px``
    pixels (1 px by default), and inside a bin a view's copy of a point is
    misplaced by at most ``|o| w / 2 <= bin_px / 2`` px when the bin's
    ``Delta`` (the mean of its pixels, exact for a plane) is used.  At rho_A =
    1 and bin_px = 1 this is the paper's unit step.  Empty bins are skipped.
    """
    D = np.asarray(D, dtype=np.float64)
    t = in_focus_threshold(aperture)
    w = float(bin_px) / float(aperture)
    delta = D - float(focus)
    bins = []
    for side in (-1, 1):
        sel = (delta * side) > t
        if not sel.any():
            continue
        mag = np.abs(delta)
        label = np.full(D.shape, -1, dtype=np.int64)
        # ceil((|Delta| - t) / w) - 1 puts |Delta| = t + (n+1) w into bin n (half-open below).
        label[sel] = np.maximum(np.ceil((mag[sel] - t) / w).astype(np.int64) - 1, 0)
        flat = label.ravel()
        valid = flat >= 0
        counts = np.bincount(flat[valid])
        sums = np.bincount(flat[valid], weights=delta.ravel()[valid])
        for n in np.nonzero(counts)[0]:
            mask = label == n
            rows = np.nonzero(mask.any(axis=1))[0]
            cols = np.nonzero(mask.any(axis=0))[0]
            bins.append(
                Bin(side, int(n), float(sums[n] / counts[n]), mask,
                    (int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1))
            )
    return bins


def bin_codes(D: np.ndarray, focus: float, aperture: float, *, bin_px: float = 1.0) -> np.ndarray:
    """Per-pixel bin of :func:`disparity_bins` as one int16 code: ``2 n + (side > 0)``, -1 in focus.

    The same half-open rule as :func:`disparity_bins` (so a warped view's
    pixels fall in the bins of the centre's), for labelling each view's own
    disparity map (``masks="warped"``).
    """
    delta = np.asarray(D, dtype=np.float64) - float(focus)
    t = in_focus_threshold(aperture)
    w = float(bin_px) / float(aperture)
    mag = np.abs(delta)
    out = np.full(delta.shape, -1, dtype=np.int16)
    sel = mag > t
    n = np.maximum(np.ceil((mag[sel] - t) / w).astype(np.int64) - 1, 0)
    out[sel] = (2 * n + (delta[sel] > 0)).astype(np.int16)
    return out


def bin_code(b: "Bin") -> int:
    return 2 * b.index + (1 if b.side > 0 else 0)


def _fill_line(buf: np.ndarray, axis: int) -> np.ndarray:
    """Holes (-inf) take the farther (smaller d) of their nearest valid neighbours along ``axis``."""
    a = np.moveaxis(buf, axis, -1)
    L = a.shape[-1]
    valid = np.isfinite(a)
    ar = np.arange(L, dtype=np.int32)
    left = np.maximum.accumulate(np.where(valid, ar, -1), axis=-1)
    right = np.minimum.accumulate(np.where(valid, ar, L)[..., ::-1], axis=-1)[..., ::-1]
    lv = np.where(left >= 0, np.take_along_axis(a, np.clip(left, 0, L - 1), -1), np.inf)
    rv = np.where(right < L, np.take_along_axis(a, np.clip(right, 0, L - 1), -1), np.inf)
    fill = np.minimum(lv, rv)
    out = np.where(valid, a, np.where(np.isfinite(fill), fill, -np.inf))
    return np.moveaxis(out, -1, axis)


def warp_disparity(D: np.ndarray, offset, shift) -> np.ndarray:
    """View ``offset``'s own disparity map, forward-warped from the centre's ``D`` (the view synthesis of Sec. 3).

    Coordinates are those of the view shifted by the integer ``shift`` (px;
    ``J(k) = I(k - shift)``, as in :func:`lf_refocus`): centre pixel ``p`` of
    disparity ``d`` lands at ``round(p - o d + shift)``.  Where several land
    on one pixel the nearest (largest d) wins (z-buffer: it occludes the
    others).  Holes - pixels the centre cannot see (disocclusions, the image
    border) and rounding cracks - take the farther of their nearest filled
    neighbours along the offset's main axis (disoccluded content is
    background), then along the other axis; what is left (no neighbour) takes
    the centre's value at that pixel.
    """
    D = np.asarray(D, dtype=np.float64)
    H, W = D.shape
    oy, ox = (float(v) for v in offset)
    sy, sx = (float(v) for v in shift)
    D32 = D.astype(np.float32)
    ty = np.rint(np.arange(H, dtype=np.float32)[:, None] + np.float32(sy) - np.float32(oy) * D32).astype(np.int32)
    tx = np.rint(np.arange(W, dtype=np.float32)[None, :] + np.float32(sx) - np.float32(ox) * D32).astype(np.int32)
    ok = (ty >= 0) & (ty < H) & (tx >= 0) & (tx < W)
    if oy == 0 and ox == 0 and sy == 0 and sx == 0:
        return D.copy()
    buf = np.full(H * W, -np.inf)  # float64: the values stay D's own, so they fall in D's bins
    np.maximum.at(buf, (ty * W + tx)[ok], D[ok])
    buf = buf.reshape(H, W)
    first, second = (1, 0) if abs(ox) >= abs(oy) else (0, 1)
    buf = _fill_line(buf, first)
    if not np.isfinite(buf).all():
        buf = _fill_line(buf, second)
    return np.where(np.isfinite(buf), buf, D)


def view_pixel_index(D, offsets, shifts, focus, aperture, *, bin_px: float = 1.0) -> list[dict[int, np.ndarray]]:
    """For each view: ``{bin code: flat pixel indices}`` of its warped disparity (:func:`warp_disparity`).

    These are the views' own alpha_d (``masks="warped"``): sorted once per
    view, so a bin costs only its pixels.
    """
    out = []
    for o, q in zip(np.asarray(offsets, np.float64), np.asarray(shifts, np.float64)):
        codes = bin_codes(warp_disparity(D, o, q), focus, aperture, bin_px=bin_px).ravel()
        order = np.argsort(codes, kind="stable").astype(np.int32)  # radix sort on int16
        ends = np.cumsum(np.bincount(codes.astype(np.int64) + 1))  # code c ends at ends[c + 1]
        out.append({c - 1: order[ends[c - 1]:ends[c]] for c in np.nonzero(np.bincount(codes.astype(np.int64) + 1))[0] if c > 0})
    return out


def _level_pixels(idx: np.ndarray, shape: tuple[int, int], lvl: int):
    """(y, x, weight) of a full-resolution pixel set at pyramid level ``lvl`` (box averages of the binary mask)."""
    H, W = shape
    y, x = idx // W, idx % W
    if lvl == 0:
        return y, x, np.ones(len(idx), np.float32)
    h, w = H, W
    for _ in range(lvl):
        h, w = -(-h // 2), -(-w // 2)
    ly, lx = y >> lvl, x >> lvl
    cnt = np.bincount(ly.astype(np.int64) * w + lx, minlength=h * w)
    nz = np.nonzero(cnt)[0]
    return nz // w, nz % w, (cnt[nz] / 4.0**lvl).astype(np.float32)


def _aligned_level_pixels(idx: np.ndarray, view: np.ndarray, lvl: int, a, lshape: tuple[int, int]):
    """View pixels ``idx`` (its own alpha_d) moved to where they belong in the centre frame, at level ``lvl``.

    Why: box-downsampling each view and then placing its copy snaps every
    copy to the 2^l grid on its own, so the cells no longer tile the CoC (a
    point's disk had max/min 5.3 at level 2).  Here each full-resolution
    pixel ``y`` of the view goes to its centre position ``p = y + a`` (``a =
    o Delta + frac``, exact, fractional), split bilinearly over the two
    full-res pixels around it along each axis, and box-averaged to level l
    (weight ``1 / 4^l``: a level pixel stands for 4^l full-res pixels), i.e.
    the pyramid's box downsampling of the *aligned* content.  All views'
    copies of a point then land on the same level pixels with the same
    weights, and the kernels (cells at ``-o Delta 2^-l``, exact) tile.
    (Measured alternatives, not kept: a tent splat onto the level grid gives
    an exact centroid, point disk max/min 1.16 instead of 1.27 at level 2, but
    a wider prefilter, 0.3-1 dB lower on the rendered HCI scenes; rounding to
    the nearest level pixel was better on fence and worse on planes.)
    Returns ``(y, x, vals (K, 4))`` on level coordinates that may lie outside
    the image (their cells can still reach in); y sorted.
    """
    H, W = view.shape[:2]
    y, x = idx // W, idx % W
    s = float(2**lvl)
    # bilinear at full resolution (the same fraction for every pixel of the view), then the 2^l box
    fay, fax = math.floor(float(a[0])), math.floor(float(a[1]))
    y1, x1 = y + fay, x + fax
    fy = np.full(len(y), float(a[0]) - fay, np.float32)
    fx = np.full(len(x), float(a[1]) - fax, np.float32)
    iy, ix = y1 >> lvl, x1 >> lvl
    jy, jx = (y1 + 1) >> lvl, (x1 + 1) >> lvl
    y0, x0 = int(iy.min()), int(ix.min())
    gh, gw = int(iy.max()) - y0 + 2, int(ix.max()) - x0 + 2
    ry, rx, sy, sx = (iy - y0) * gw, ix - x0, (jy - y0) * gw, jx - x0
    tgt = np.concatenate([ry + rx, ry + sx, sy + rx, sy + sx])
    inv = np.float32(1.0 / s**2)
    wt = np.concatenate([(1 - fy) * (1 - fx), (1 - fy) * fx, fy * (1 - fx), fy * fx]) * inv
    v = view.reshape(-1, 3)[idx]
    cols = [np.bincount(tgt, weights=wt * np.tile(v[:, c], 4), minlength=gh * gw) for c in range(3)]
    den = np.bincount(tgt, weights=wt, minlength=gh * gw)
    nz = np.nonzero(den > 0)[0]
    vals = np.empty((len(nz), 4), np.float32)
    for c in range(3):
        vals[:, c] = cols[c][nz]
    vals[:, 3] = den[nz]
    return nz // gw + y0, nz % gw + x0, vals


# ------------------------------------------------------------------ Eq. 10
def views_touching(offsets: np.ndarray, aperture: float, shape: Aperture, *, samples: int = 16) -> np.ndarray:
    """(S, T) bool: views whose lattice cell ``o + [-1/2, 1/2)^2`` meets the aperture."""
    offsets = np.asarray(offsets, dtype=np.float64)
    s = (np.arange(samples) + 0.5) / samples - 0.5
    sy, sx = np.meshgrid(s, s, indexing="ij")
    out = np.zeros(offsets.shape[:2], dtype=bool)
    for idx in np.ndindex(*offsets.shape[:2]):
        oy, ox = offsets[idx]
        out[idx] = bool(shape.contains(oy + sy, ox + sx, aperture).any())
    return out


def _supersample(cell_px: float, minimum: int) -> int:
    # Enough sub-samples that a cell of |Delta| px spans >= 8 of them.
    return int(max(minimum, math.ceil(8.0 / max(cell_px, 1e-3))))


def view_kernels(
    offsets: np.ndarray,
    delta: float,
    aperture: float,
    shape: Aperture,
    *,
    residuals: np.ndarray | None = None,
    supersample: int = 4,
    whole_disk: bool = False,
    read_frac: np.ndarray | None = None,
) -> tuple[list[np.ndarray | None], list]:
    """Eq. 10 for every view: ``h_o^d`` rasterised on a ``(2h+1)^2`` pixel grid around the view's pixel.

    ``residuals`` (N, 2), px: where each view's copy sits relative to the
    integer pixel its content is gathered at (in [-1/2, 1/2]).  The cell is
    rasterised at that exact sub-pixel position, so the cells of all views
    are one partition of the same sub-sample grid: neighbouring cells neither
    overlap nor leave gaps whatever the fraction of ``o Delta`` (a cell drawn
    around the rounded position would be off by up to 1/2 px: seams of
    +-12 % and max/min 1.65 inside a point's disk at Delta = 4.5).

    Returns ``(kernels, groups)``: one kernel per row of ``offsets``, None
    for views with no mass, all normalised together so that their masses sum
    to 1 (the discrete ``|C|``); ``groups[n]`` is ``(key, c, ky, kx)`` when
    kernel n equals ``c * outer(ky, kx)`` with ``(ky, kx)`` the whole
    (unclipped) cell at that residual - views of equal ``key`` can be summed
    and convolved once, separably - else None.  ``whole_disk=True``
    (single-image bokeh) drops the cell condition: one view at ``o = 0``
    carries the whole CoC.  ``read_frac`` (N, 2): the view's content is to be
    read at ``+read_frac`` px from the gathered pixel (the copy's exact
    position); that bilinear read is folded into the kernel, so callers gather
    whole pixels only.
    """
    offsets = np.asarray(offsets, dtype=np.float64).reshape(-1, 2)
    N = len(offsets)
    ad = abs(float(delta))
    if ad <= 0:
        raise ValueError("view_kernels needs delta != 0 (in-focus points are not blurred)")
    if whole_disk:
        reach = aperture * ad * math.sqrt(2.0)  # circumradius of any shape of `radius` <= r sqrt 2
        h = max(0, int(math.ceil(reach - 0.5)))
        n = 2 * h + 1
        s = _supersample(2 * aperture * ad, supersample)
        u = (np.arange(n * s) + 0.5) / s - 0.5 - h
        uy, ux = np.meshgrid(u, u, indexing="ij")
        # In pixels: the CoC of radius rho_C = rho_A |Delta| (point-reflected for Delta > 0).
        # Why not ``contains(-u / Delta, rho_A)``: that depends on how rho_C is split into
        # rho_A and |Delta| (grid units), so a subsampled light field would round differently.
        sgn = -1.0 if delta > 0 else 1.0
        disk = shape.contains(sgn * uy, sgn * ux, float(coc_radius(delta, aperture)))
        k = disk.reshape(n, s, n, s).sum(axis=(1, 3)).astype(np.float64)
        m = k.sum()
        if m == 0:
            raise ValueError(f"empty CoC for delta={delta}, rho_A={aperture}")
        return [k / m] + [None] * (N - 1), [None] * N
    res = np.zeros((N, 2)) if residuals is None else np.asarray(residuals, dtype=np.float64).reshape(N, 2)
    s = _supersample(ad, supersample)
    rf = np.zeros((N, 2)) if read_frac is None else np.asarray(read_frac, dtype=np.float64).reshape(N, 2)
    reach = ad / 2.0 + float(np.max(np.abs(res), initial=0.0))
    h = max(0, int(math.ceil(reach - 0.5))) + (1 if np.any(rf != 0) else 0)
    n = 2 * h + 1
    u = (np.arange(n * s) + 0.5) / s - 0.5 - h  # sub-sample positions, px relative to the view's pixel

    def cell_1d(e):
        # round(a) == o  <=>  floor(-(u - e)/Delta + 1/2) == 0: one view per sub-sample, ties alike.
        r = -(u - e) / delta  # a - o along one axis, offset units
        return r, np.floor(r + 0.5) == 0

    corners = np.array([[-0.5, -0.5], [-0.5, 0.5], [0.5, -0.5], [0.5, 0.5]])
    raw: list = []
    total = 0.0
    def fold(k, f, axis):
        # Bilinear read at +f folded into the kernel: out(y + v) gets (1-|f|) k(v) V(y) + |f| k(v + sign f) V(y).
        if f == 0:
            return k
        sh = int(np.sign(f))
        kk = np.moveaxis(k, axis, 0)
        out = (1 - abs(f)) * kk
        moved = np.zeros_like(kk)
        if sh > 0:
            moved[:-1] = kk[1:]
        else:
            moved[1:] = kk[:-1]
        return np.moveaxis(out + abs(f) * moved, 0, axis)

    for (oy, ox), (ey, ex), (fy, fx) in zip(offsets, res, rf):
        ry, cy = cell_1d(ey)
        rx, cx = cell_1d(ex)
        ky = fold(cy.reshape(n, s).sum(axis=1).astype(np.float64), fy, 0)
        kx = fold(cx.reshape(n, s).sum(axis=1).astype(np.float64), fx, 0)
        key = (round(ey, 9), round(ex, 9), round(fy, 9), round(fx, 9))
        whole = float(ky.sum() * kx.sum())
        # The shapes are convex: a cell whose four corners are inside lies inside.
        if shape.contains(oy + corners[:, 0], ox + corners[:, 1], aperture).all():
            raw.append((np.outer(ky, kx), key, 1.0, ky, kx))
            total += whole
            continue
        inside = cy[:, None] & cx[None, :] & shape.contains(oy + ry[:, None], ox + rx[None, :], aperture)
        k = fold(fold(inside.reshape(n, s, n, s).sum(axis=(1, 3)).astype(np.float64), fy, 0), fx, 1)
        k[k < 1e-9 * max(k.max(), 1e-300)] = 0.0  # filter round-off, not mass
        m = k.sum()
        if m == 0:
            raw.append(None)
            continue
        total += m
        full = np.outer(ky, kx)
        nz = full > 0
        grp = None
        if np.array_equal(k > 0, nz):  # clipped but proportional (cells under a pixel): join the group
            c = k[nz] / full[nz]
            if np.allclose(c, c[0], rtol=1e-12, atol=0):
                grp = float(c[0])
        raw.append((k, key, grp, ky, kx))
    if total == 0:
        raise ValueError(f"no view of the grid lies inside the aperture rho_A={aperture}")
    kernels: list = []
    groups: list = []
    norm = math.sqrt(total)
    for r in raw:
        if r is None:
            kernels.append(None)
            groups.append(None)
            continue
        k, key, c, ky, kx = r
        kernels.append(k / total)
        groups.append(None if c is None else (key, c, ky / norm, kx / norm))
    return kernels, groups


def exact_weight(delta: float) -> float:
    """How much of a copy's sub-pixel position its cell is drawn at: 0 for cells <= 1.5 px, 1 from 2.5 px.

    Why not always 1: a small cell drawn at its exact position is area-sampled
    into mostly one pixel, which places the content to the nearest pixel (the
    dense rendered test fell from 43.2 to 39.0 dB against SAS with 1
    everywhere); drawn around the pixel its content is read at (0), the
    content stays registered, as with an interpolated shift.  Large cells
    must tile exactly (uniform bokeh: max/min 1.000 at |Delta| = 2.5 ... 4.5
    instead of up to 1.65); in between the two are blended (1.06 at 2.2).
    Thresholds chosen on the two-plane tests (dense 5x5 against SAS and
    against a 17x17 reference: every case as good as or better than before).
    """
    return float(min(max(abs(float(delta)) - 1.5, 0.0), 1.0))


def copy_residuals(offsets: np.ndarray, delta: float, frac: np.ndarray | None, read: str = "bilinear"):
    """Where view o's content of a bin is read, where its cell is drawn, and the sub-pixel rests.

    The views are shifted by the integer ``round(o d_F)``, leaving ``frac = o
    d_F - round(o d_F)``; the copy of centre pixel p at ``Delta`` belongs at
    ``p - o Delta`` in the output (the exactly shifted frame of Eq. 9).  The
    cell is drawn around pixel ``p - t`` (``t = round(o Delta)``) at the
    residual ``r = lam (t - o Delta)`` (``lam`` = :func:`exact_weight`: 1 =
    the exact position), and the content is read where the cell is drawn:
    at ``p - w`` in the integer-shifted view, ``w = t - r + frac``, i.e. at
    pixel ``p - g`` (``g = round(w)``) plus the fraction ``f = g - w`` (0 for
    ``read="nearest"``), which :func:`view_kernels` folds into the kernel.
    Returns ``(g, t, r, f)``: two integer and two float (N, 2) arrays.
    """
    od = np.asarray(offsets, np.float64) * float(delta)
    t = np.round(od)
    r = exact_weight(delta) * (t - od)
    w = t - r if frac is None else t - r + frac
    g = np.round(w)
    f = np.zeros_like(w) if read == "nearest" else g - w
    return g.astype(np.int64), t.astype(np.int64), r, f


def _sep_conv(M: np.ndarray, ky: np.ndarray, kx: np.ndarray) -> np.ndarray:
    """Convolve (h, w, C) with ``outer(ky, kx)`` (centred, zero outside)."""
    from scipy.ndimage import convolve1d

    out = convolve1d(M, ky, axis=0, mode="constant")
    return convolve1d(out, kx, axis=1, mode="constant")


# ------------------------------------------------------------ convolutions
class _Accumulator:
    """Sum of convolutions ``sum_o M_o * h_o`` over one crop: direct taps or FFT."""

    def __init__(self, shape: tuple[int, int, int], half: int, workers: int | None):
        self.shape = shape
        self.h = half
        self.spatial = np.zeros(shape, dtype=np.float32)
        self.fshape = None
        self.freq = None
        self.workers = workers

    def add(self, M: np.ndarray, k: np.ndarray) -> None:
        nz = np.argwhere(k > 0)
        if len(nz) <= _DIRECT_MAX_TAPS:
            self._direct(M, k, nz)
        else:
            self._fft(M, k)

    def _direct(self, M, k, nz):
        H, W, _ = self.shape
        h = self.h
        for ky, kx in nz:
            uy, ux = ky - h, kx - h  # out(x) += k(u) M(x - u)
            w = np.float32(k[ky, kx])
            ys, ye = max(0, uy), min(H, H + uy)
            xs, xe = max(0, ux), min(W, W + ux)
            if ys >= ye or xs >= xe:
                continue
            self.spatial[ys:ye, xs:xe] += w * M[ys - uy : ye - uy, xs - ux : xe - ux]

    def _fft(self, M, k):
        H, W, _ = self.shape
        if self.fshape is None:
            n = k.shape[0]
            self.fshape = (sfft.next_fast_len(H + n - 1, real=True), sfft.next_fast_len(W + n - 1, real=True))
            self.freq = 0
        F = sfft.rfft2(M, s=self.fshape, axes=(0, 1), workers=self.workers)
        K = sfft.rfft2(k, s=self.fshape, workers=self.workers)
        self.freq = self.freq + F * K[..., None]

    def result(self) -> np.ndarray:
        out = self.spatial
        if self.fshape is not None:
            full = sfft.irfft2(self.freq, s=self.fshape, axes=(0, 1), workers=self.workers)
            h = self.h
            out = out + full[h : h + self.shape[0], h : h + self.shape[1]].astype(np.float32)
        return out


# ------------------------------------------------------------------ Eq. 11
def _shift_mask(mask: np.ndarray, sy: float, sx: float, box: tuple[int, int, int, int], interpolation: str) -> np.ndarray:
    """``alpha_o(y) = alpha(y + (sy, sx))`` on the crop ``box``; zero outside the image."""
    r0, r1, c0, c1 = box
    H, W = mask.shape
    if interpolation == "nearest":
        iy, ix = int(round(sy)), int(round(sx))
        out = np.zeros((r1 - r0, c1 - c0), dtype=np.float32)
        ys, ye = max(r0 + iy, 0), min(r1 + iy, H)
        xs, xe = max(c0 + ix, 0), min(c1 + ix, W)
        if ys < ye and xs < xe:
            out[ys - r0 - iy : ye - r0 - iy, xs - c0 - ix : xe - c0 - ix] = mask[ys:ye, xs:xe]
        return out
    full = sample_shifted(mask, sy, sx, interpolation=interpolation, border="zero")
    return full[r0:r1, c0:c1]


def dispblur(
    views: np.ndarray,
    offsets: np.ndarray,
    bins: list[Bin],
    aperture: float,
    shape: Aperture,
    *,
    whole_disk: bool = False,
    mask_interpolation: str = "nearest",
    supersample: int = 4,
    level_of=None,
    max_level: int = 0,
    workers: int | None = None,
    frac: np.ndarray | None = None,
    read: str = "bilinear",
    view_pixels: list[dict[int, np.ndarray]] | None = None,
) -> dict[int, dict[int, tuple[np.ndarray, np.ndarray]]]:
    """DISPBLUR of Algorithm 1 (Eq. 11) for both sides, optionally multi-scale.

    Eq. 11, per bin d and summed over the views o of the aperture:
    ``I^n += (I^{d_F}_o x alpha_o) * h^d_o`` and ``I^d += alpha_o * h^d_o``
    (lines 18-21), computed together as one 4-channel array.

    Parameters
    ----------
    views : (N, H, W, 3)
        The views shifted to d_F (Eq. 9), one per row of ``offsets`` (N, 2).
    bins : from :func:`disparity_bins`.
    level_of : callable(delta) -> int, optional
        Pyramid level for a bin (multi-scale); None = level 0 for all.
    frac : (N, 2), optional
        What the views' integer shift left out, ``o d_F - round(o d_F)`` px
        (full resolution): the kernels draw each copy's cell at its exact
        sub-pixel position (:func:`copy_residuals`), so no interpolation of
        the views is needed and the cells tile exactly.

    read : {"bilinear", "nearest"}
        How a view's content is read at its copy's sub-pixel position.
    view_pixels : from :func:`view_pixel_index`, optional
        Each view's own alpha_d (``masks="warped"``): view o contributes the
        pixels that *it* sees at the bin's disparity, at their own position,
        instead of whatever lies at its copy of the centre mask.

    Returns ``{side: {level: (numerator (h, w, 3), denominator (h, w))}}`` at
    each level's resolution; :func:`collapse` brings them to full size.

    Mask alignment (the paper applies the centre-view mask alpha_d to every
    shifted view, which is right only at d = d_F): the content of bin d sits
    at ``k0 - o Delta`` in shifted view o, so view o is multiplied by the
    mask moved there, ``alpha_o(y) = alpha_d(y + o Delta)``; its blur kernel
    is then its cell around that copy (:func:`view_kernels`).  Moving the 1-
    channel mask instead of re-shifting the 3-channel view keeps Eq. 9's
    single shift.  With ``nearest`` the mask stays binary (as the paper says)
    and its edge is placed to within 1/2 px.

    That moved centre mask is the paper-literal reading (``masks="centre"``,
    ``view_pixels=None``).  Its defect: where view o's copy position of a
    background point shows an occluder (a fence bar), the bar's colour is
    blurred into the background (ghost bars, measured 28.1 dB against dense
    SAS on the rendered HCI fence), and background that side views see behind
    the occluder never contributes.  ``view_pixels`` (each view's own pixels
    at the bin, from its warped disparity) avoids both, as SAS does.
    """
    pyr = _Pyramid(views) if max_level > 0 else None
    full_shape = views.shape[1:3]
    out: dict[int, dict[int, list]] = {-1: {}, 1: {}}
    aligned = view_pixels is not None and not whole_disk and mask_interpolation == "nearest"
    for b in bins:
        lvl = 0 if level_of is None else int(min(max(level_of(b.delta), 0), max_level))
        delta = b.delta * 2.0**-lvl  # the bin's disparity at its level: (d - d_F) sigma^l
        if lvl > 0 and aligned:
            _aligned_bin(out, b, lvl, delta, views, offsets, frac, aperture, shape, supersample, view_pixels, workers)
            continue
        if lvl == 0:
            V, mask, box0 = views, b.mask.astype(np.float32), b.bbox
        else:
            V = pyr.level(lvl)
            mask = _downsample(b.mask.astype(np.float32)[..., None], lvl)[..., 0]  # soft at coarse levels
            r0, r1, c0, c1 = b.bbox
            s = 2**lvl
            box0 = (r0 // s, -(-r1 // s), c0 // s, -(-c1 // s))
        h_, w_ = V.shape[1:3]
        fr = None if frac is None else np.asarray(frac, np.float64) * 2.0**-lvl  # px scale with the level
        g_, t_, resid, rfrac = copy_residuals(offsets, delta, fr, read)
        pix = None
        if view_pixels is not None:
            # each view's own pixels of this bin at this level: (y, x, weight), view coordinates
            code = bin_code(b)
            empty = np.zeros(0, np.int32)
            pix = [_level_pixels(vp.get(code, empty), full_shape, lvl) for vp in view_pixels]
            # the crop holds where the views' pixels are drawn (they lie within ~|o Delta| of the centre's);
            # y is sorted (row-major pixel order), x is not
            ext = [(p_[0][0] + dy, p_[0][-1] + dy, p_[1].min() + dx, p_[1].max() + dx)
                   for p_, dy, dx in zip(pix, g_[:, 0] - t_[:, 0], g_[:, 1] - t_[:, 1]) if len(p_[0])]
            if not ext:
                continue
            e = np.array(ext)
            r0, r1, c0, c1 = box0
            box0 = (min(r0, int(e[:, 0].min())), max(r1, int(e[:, 1].max()) + 1),
                    min(c0, int(e[:, 2].min())), max(c1, int(e[:, 3].max()) + 1))
            box0 = (max(box0[0], 0), min(box0[1], V.shape[1]), max(box0[2], 0), min(box0[3], V.shape[2]))
        kernels, groups = view_kernels(
            offsets, delta, aperture, shape, residuals=resid, supersample=supersample, whole_disk=whole_disk,
            read_frac=None if whole_disk else rfrac,
        )
        half = kernels_half(kernels)
        # Crop: the mask's box grown by the largest copy offset |o Delta| and the kernel reach.
        reach = 0.0 if whole_disk or pix is not None else float(np.max(np.abs(offsets)) + 0.5) * abs(delta) + 1.0
        m = int(math.ceil(reach)) + half + 2
        r0, r1, c0, c1 = box0
        box = (max(r0 - m, 0), min(r1 + m, h_), max(c0 - m, 0), min(c1 + m, w_))
        if mask_interpolation == "nearest":
            res = _blur_bin_sparse(V, offsets, delta, fr, mask, box0, box, kernels, groups, workers, read, pix)
        else:
            res = _blur_bin_dense(V, offsets, delta, fr, mask, box, kernels, groups, mask_interpolation, workers, read, pix)
        slot = out[b.side].setdefault(lvl, [np.zeros((h_, w_, 3), np.float32), np.zeros((h_, w_), np.float32)])
        slot[0][box[0] : box[1], box[2] : box[3]] += res[..., :3]
        slot[1][box[0] : box[1], box[2] : box[3]] += res[..., 3]
    return {side: {l: (v[0], v[1]) for l, v in d.items()} for side, d in out.items()}


def _aligned_bin(out, b, lvl, delta, views, offsets, frac, aperture, shape, supersample, view_pixels, workers):
    """One multi-scale bin (level ``lvl`` > 0) with the exact sub-pixel geometry of level 0.

    Each view's own pixels of the bin are read at full resolution and moved
    to their centre positions (:func:`_aligned_level_pixels`), then blurred at
    level l by the view's cell drawn at its exact level-l offset ``-o Delta
    2^-l`` (integer part ``t = round(o Delta 2^-l)`` by scattering, the rest
    ``r = t - o Delta 2^-l`` in the kernel, as :func:`copy_residuals` with
    weight 1): only the blur is coarse, not the placement.
    """
    N, H, W = views.shape[:3]
    h_, w_ = H, W
    for _ in range(lvl):
        h_, w_ = -(-h_ // 2), -(-w_ // 2)
    a_full = offsets * b.delta + (0.0 if frac is None else np.asarray(frac, np.float64))  # where p's copy is: p - a
    od = offsets * delta
    t_ = np.round(od)
    resid = t_ - od
    kernels, groups = view_kernels(offsets, delta, aperture, shape, residuals=resid, supersample=supersample)
    code = bin_code(b)
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4), np.float32))
    pix, pvals, ext = [], [], []
    for n, vp in enumerate(view_pixels):
        idx = vp.get(code)
        if kernels[n] is None or idx is None or len(idx) == 0:
            pix.append(empty[:2] + (None,))
            pvals.append(empty[2])
            continue
        y, x, v = _aligned_level_pixels(idx, views[n], lvl, a_full[n], (h_, w_))
        pix.append((y, x, None))
        pvals.append(v)
        ext.append((y[0] - t_[n, 0], y[-1] - t_[n, 0], x.min() - t_[n, 1], x.max() - t_[n, 1]))
    if not ext:
        return
    e = np.array(ext)
    half = kernels_half(kernels)
    m = half + 2
    box0 = (max(int(e[:, 0].min()), 0), min(int(e[:, 1].max()) + 1, h_),
            max(int(e[:, 2].min()), 0), min(int(e[:, 3].max()) + 1, w_))
    if box0[0] >= box0[1] or box0[2] >= box0[3]:
        box0 = (0, 0, 0, 0)
    box = (max(box0[0] - m, 0), min(box0[1] + m, h_), max(box0[2] - m, 0), min(box0[3] + m, w_))
    if box[0] >= box[1] or box[2] >= box[3]:
        return
    g0 = np.zeros_like(t_, dtype=np.int64)
    res = _blur_bin_sparse(np.empty((N, h_, w_, 0), np.float32), offsets, delta, None, None, box0, box, kernels,
                           groups, workers, pix=pix, pvals=pvals, gt=(g0, t_.astype(np.int64)))
    slot = out[b.side].setdefault(lvl, [np.zeros((h_, w_, 3), np.float32), np.zeros((h_, w_), np.float32)])
    slot[0][box[0] : box[1], box[2] : box[3]] += res[..., :3]
    slot[1][box[0] : box[1], box[2] : box[3]] += res[..., 3]


def _blur_bin_dense(V, offsets, delta, frac, mask, box, kernels, groups, mask_interpolation, workers, read="bilinear",
                    pix=None):
    """One bin of Eq. 11 with dense per-view arrays (any mask interpolation; ``pix``: the views' own masks)."""
    ch, cw = box[1] - box[0], box[3] - box[2]
    acc = _Accumulator((ch, cw, 4), kernels_half(kernels), workers)
    g, t, _, _ = copy_residuals(offsets, delta, frac, read)
    gb, _, _, fb = copy_residuals(offsets, delta, frac, "bilinear")
    z = gb - fb  # w: where the content is read (the mask moves there)
    grouped: dict = {}
    for n, k in enumerate(kernels):
        if k is None:
            continue
        # alpha_d(y + z): the mask moved onto view n's copy (rounded with "nearest")
        if pix is None:
            a = _shift_mask(mask, z[n, 0], z[n, 1], box, mask_interpolation)
        else:  # view n's own alpha_d (already in its coordinates)
            a = np.zeros((ch, cw), np.float32)
            y, x, wv = pix[n]
            y, x = y - box[0], x - box[2]
            ok = (y >= 0) & (y < ch) & (x >= 0) & (x < cw)
            a[y[ok], x[ok]] = wv[ok]
        if not a.any():
            continue
        M = np.empty((ch, cw, 4), dtype=np.float32)
        np.multiply(V[n, box[0] : box[1], box[2] : box[3]], a[..., None], out=M[..., :3])  # I^{d_F}_{ij} x alpha_d
        M[..., 3] = a  # and alpha_d itself (denominator of Eq. 11)
        M = _int_shift(M, int(g[n, 0] - t[n, 0]), int(g[n, 1] - t[n, 1]))  # around p - round(o Delta)
        gr = groups[n]
        if gr is not None:
            key, c, ky, kx = gr
            M *= np.float32(c)
            if key in grouped:
                grouped[key][0] += M
            else:
                grouped[key] = [M, ky, kx]
        else:
            acc.add(M, k)  # * h^d_{ij}
    res = acc.result()
    for M, ky, kx in grouped.values():
        res = res + _sep_conv(M, ky, kx)
    return res


def _int_shift(M: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """``out(x) = M(x - (dy, dx))`` with zeros brought in (moves content by (dy, dx))."""
    if dy == 0 and dx == 0:
        return M
    out = np.zeros_like(M)
    h, w = M.shape[:2]
    out[max(dy, 0) : h + min(dy, 0), max(dx, 0) : w + min(dx, 0)] = M[max(-dy, 0) : h - max(dy, 0), max(-dx, 0) : w - max(dx, 0)]
    return out


def kernels_half(kernels) -> int:
    for k in kernels:
        if k is not None:
            return k.shape[0] // 2
    return 0


def _blur_bin_sparse(V, offsets, delta, frac, mask, box0, box, kernels, groups, workers, read="bilinear", pix=None,
                     pvals=None, gt=None):
    """One bin of Eq. 11 touching only the mask's pixels (nearest-moved masks).

    Why: a bin's mask covers a small part of the image, and every pixel lies
    in one bin, so gathering the masked pixels of each view (at the mask
    moved by round(z), z = o Delta + frac) and scattering them through the
    kernel's taps costs O(H W taps) per view over *all* bins, instead of
    O(H W) per bin.  Views whose kernel is a (scaled) whole cell at the same
    residual are scattered into one buffer and convolved once, separably.
    Within one view and tap the target pixels are distinct, so ``+=`` on a
    fancy index is exact.  Large kernels go through the FFT instead.
    """
    N, h_, w_, _ = V.shape
    ch, cw = box[1] - box[0], box[3] - box[2]
    r0, r1, c0, c1 = box0
    if pix is None:  # the centre's mask (masks="centre"), moved to each view below
        sub = mask[r0:r1, c0:c1]
        py, px = np.nonzero(sub)
        wts = sub[py, px].astype(np.float32)
        py += r0
        px += c0
    flat_out = np.zeros((ch * cw, 4), np.float32)
    grouped: dict = {}
    acc = None
    Vf = V.reshape(N, h_ * w_, 3) if pvals is None else None  # pvals: values given (aligned multi-scale)
    g, t = gt if gt is not None else copy_residuals(offsets, delta, frac, read)[:2]
    for n, k in enumerate(kernels):
        if k is None:
            continue
        if pix is None:
            y, x = py - g[n, 0], px - g[n, 1]  # the bin's pixels as view n sees them: alpha_d(y + round(z))
            wv = wts
        else:
            y, x, wv = pix[n]  # view n's own pixels of the bin (masks="warped"), inside the view
        if pix is None:
            ok = (y >= 0) & (y < h_) & (x >= 0) & (x < w_)
            if not ok.all():
                y, x, wv = y[ok], x[ok], wv[ok]
        if len(y) == 0:
            continue
        if pvals is not None:
            vals = pvals[n]
        else:
            vals = np.empty((len(y), 4), np.float32)
            # I^{d_F}_{ij} x alpha_d, read at the copy's exact position p - z (fraction g - z)
            np.multiply(Vf[n, y * w_ + x], wv[:, None], out=vals[:, :3])  # (the fraction is in the kernel)
            vals[:, 3] = wv
        # scattered around p - round(o Delta), the cell drawn at the residual
        yc = y + (g[n, 0] - t[n, 0]) - box[0]
        xc = x + (g[n, 1] - t[n, 1]) - box[2]
        if pix is not None and (yc[0] < 0 or yc[-1] >= ch or xc.min() < 0 or xc.max() >= cw) or (
            pix is None and (g[n] != t[n]).any()
        ):
            inb = (yc >= 0) & (yc < ch) & (xc >= 0) & (xc < cw)
            if not inb.all():
                yc, xc, vals = yc[inb], xc[inb], vals[inb]
        gr = groups[n]
        if gr is not None:
            key, c, ky, kx = gr
            grouped.setdefault(key, [ky, kx, []])[2].append((yc * cw + xc, vals if c == 1.0 else np.float32(c) * vals))
            continue
        taps = np.argwhere(k > 0)
        if len(taps) <= _SPARSE_MAX_TAPS:
            hk = k.shape[0] // 2
            for ty, tx in taps:  # * h^d_{ij}: out(x + u) += h(u) M(x)
                uy, ux = ty - hk, tx - hk
                yy, xx = yc + uy, xc + ux
                sel = (yy >= 0) & (yy < ch) & (xx >= 0) & (xx < cw)
                wk = np.float32(k[ty, tx])
                if sel.all():
                    flat_out[yy * cw + xx] += wk * vals
                else:
                    flat_out[yy[sel] * cw + xx[sel]] += wk * vals[sel]
        else:
            if acc is None:
                acc = _Accumulator((ch, cw, 4), k.shape[0] // 2, workers)
            M = np.zeros((ch * cw, 4), np.float32)
            M[yc * cw + xc] = vals
            acc.add(M.reshape(ch, cw, 4), k)
    res = flat_out.reshape(ch, cw, 4)
    if acc is not None:
        res += acc.result()
    if grouped:
        from scipy.ndimage import convolve1d

        # Separable: sum_g ky_g (x) kx_g * B_g = sum over row keys of ky * (sum of kx_g * B_g):
        # one x-pass per group, one y-pass per distinct (residual, fraction) along y.
        buf = np.zeros((ch * cw, 4), np.float32)  # one buffer, reused group after group
        rows: dict = {}
        for key, (ky, kx, items) in grouped.items():
            for idx, v in items:
                buf[idx] += v
            xs = convolve1d(buf.reshape(ch, cw, 4), kx, axis=1, mode="constant")
            ykey = (key[0], key[2], ky.tobytes())
            if ykey in rows:
                rows[ykey][1] += xs
            else:
                rows[ykey] = [ky, xs]
            for idx, _ in items:
                buf[idx] = 0
        for ky, xs in rows.values():
            res += convolve1d(xs, ky, axis=0, mode="constant")
    return res


def collapse(levels: dict[int, tuple[np.ndarray, np.ndarray]], shape: tuple[int, int]):
    """Sum the per-level numerators/denominators at full resolution (upsampling levels > 0)."""
    H, W = shape
    num = np.zeros((H, W, 3), np.float32)
    den = np.zeros((H, W), np.float32)
    for lvl, (n, d) in levels.items():
        if lvl == 0:
            num += n
            den += d
        else:
            num += upsample(n, lvl, shape)
            den += upsample(d[..., None], lvl, shape)[..., 0]
    return num, np.maximum(den, 0)


# ------------------------------------------------------------------ Eq. 12
def composite(
    centre: np.ndarray,
    D: np.ndarray,
    focus: float,
    aperture: float,
    bg: tuple[np.ndarray, np.ndarray],
    fg: tuple[np.ndarray, np.ndarray],
    *,
    denominator: str = "alpha_F",
    foreground_alpha: str = "coverage",
) -> np.ndarray:
    """Eq. 12: blurred background, all-in-focus centre, blurred foreground, back to front.

    ``I_r = ((I_b^n (1-a_F) + I a_F)(1-a_f) + I_f^n a_f) / ((I_b^d (1-a_F) + X)(1-a_f) + I_f^d a_f)``

    * ``X``: the paper prints ``+ 1``; we read it as a misprint of ``+ a_F``
      (``denominator="alpha_F"``, default).  With ``+ 1`` a blurred
      background pixel (a_F = 0, I_b^d ~ 1) is divided by ~2: the background
      comes out about half as bright, while the in-focus region is unchanged;
      ``+ a_F`` makes the background term a proper normalised average.
      ``denominator="one"`` keeps the printed form for comparison.
    * ``a_F = |D - d_F| <= 1/(2 rho_A)`` (Eq. 8), binary.
    * ``a_f``: ``"binary"`` is the paper's ``I_f^d > 0`` (with a 1e-6 floor
      against FFT round-off): the blurred foreground is opaque wherever any of
      it lands.  ``"coverage"`` (default) composites the normalised foreground
      ``I_f^n / I_f^d`` over the rest with opacity ``min(I_f^d, 1)``, which
      lets the background show through a foreground's blurred rim (partial
      occlusion, as in SAS); inside the foreground (``I_f^d = 1``) both agree.
    * Never divides by zero: where a denominator is below 1e-6 (no light
      reaches a pixel: only possible through round-off) the centre view is used.
    """
    if denominator not in ("alpha_F", "one"):
        raise ValueError(f"denominator must be 'alpha_F' or 'one', got {denominator!r}")
    if foreground_alpha not in ("binary", "coverage"):
        raise ValueError(f"foreground_alpha must be 'binary' or 'coverage', got {foreground_alpha!r}")
    centre = np.asarray(centre, dtype=np.float64)
    aF = (np.abs(np.asarray(D, np.float64) - focus) <= in_focus_threshold(aperture) + 1e-12).astype(np.float64)
    nb, db = (np.asarray(x, np.float64) for x in bg)
    nf, df = (np.asarray(x, np.float64) for x in fg)
    X = aF if denominator == "alpha_F" else 1.0
    back_n = nb * (1 - aF)[..., None] + centre * aF[..., None]
    back_d = db * (1 - aF) + X
    if foreground_alpha == "binary":
        af = (df > _EPS).astype(np.float64)
        num = back_n * (1 - af)[..., None] + nf * af[..., None]
        den = back_d * (1 - af) + df * af
        ok = den > _EPS
        out = np.where(ok[..., None], num / np.where(ok, den, 1.0)[..., None], centre)
    else:
        okb = back_d > _EPS
        B = np.where(okb[..., None], back_n / np.where(okb, back_d, 1.0)[..., None], centre)
        okf = df > _EPS
        F = nf / np.where(okf, df, 1.0)[..., None]
        a = np.where(okf, np.minimum(df, 1.0), 0.0)[..., None]
        out = B * (1 - a) + F * a
    return out.astype(np.float32)


# --------------------------------------------------------------- pyramids
def _downsample(a: np.ndarray, levels: int = 1) -> np.ndarray:
    """Halve the last-but-one two axes ``levels`` times by 2x2 box averages (edge-padded to even).

    Level-l pixel p covers full-resolution pixels ``[p 2^l, (p+1) 2^l)``, so a
    displacement of ``x`` px becomes ``x / 2^l`` and means are preserved.
    """
    for _ in range(levels):
        *lead, H, W, C = a.shape
        if H % 2 or W % 2:
            pad = [(0, 0)] * len(lead) + [(0, H % 2), (0, W % 2), (0, 0)]
            a = np.pad(a, pad, mode="edge")
            H, W = H + H % 2, W + W % 2
        a = a.reshape(*lead, H // 2, 2, W // 2, 2, C).mean(axis=(-4, -2), dtype=np.float32)
    return a


def _up_axis(a: np.ndarray, axis: int, n: int, s: int) -> np.ndarray:
    m = a.shape[axis]
    x = (np.arange(n) - (s - 1) / 2.0) / s  # full-res pixel centre in level coordinates
    x = np.clip(x, 0, m - 1)
    i0 = np.floor(x).astype(np.int64)
    i1 = np.minimum(i0 + 1, m - 1)
    t = (x - i0).astype(np.float32)
    shape = [1] * a.ndim
    shape[axis] = n
    t = t.reshape(shape)
    return np.take(a, i0, axis=axis) * (1 - t) + np.take(a, i1, axis=axis) * t


def upsample(a: np.ndarray, level: int, shape: tuple[int, int]) -> np.ndarray:
    """Bring a level-``level`` ``(h, w, C)`` array back to ``shape`` by separable linear interpolation.

    Pixel centres are matched (level pixel p is centred on full-res
    ``p 2^l + (2^l - 1)/2``); beyond the outermost centres values are held.
    Round trip ``upsample(_downsample(x, l), l)`` is exact for constants and
    for ramps away from the border, and a low-pass (box 2^l then linear)
    otherwise - that is the detail multi-scale loses.
    """
    s = 2**level
    a = _up_axis(a, 0, shape[0], s)
    return _up_axis(a, 1, shape[1], s).astype(np.float32)


class _Pyramid:
    """Lazily built box pyramid of the shifted views (factor sigma = 1/2)."""

    def __init__(self, views: np.ndarray):
        self.levels = {0: views}

    def level(self, l: int) -> np.ndarray:
        if l not in self.levels:
            self.levels[l] = _downsample(self.level(l - 1), 1)
        return self.levels[l]


def pyramid_round_trip(img: np.ndarray, level: int) -> np.ndarray:
    """Down ``level`` times then up again: what the multi-scale path does to content."""
    img = np.asarray(img, np.float32)
    squeeze = img.ndim == 2
    a = img[..., None] if squeeze else img
    out = upsample(_downsample(a, level), level, img.shape[:2])
    return out[..., 0] if squeeze else out


def level_for(delta: float, max_cell_px: float) -> int:
    """Multi-scale level of a bin: the smallest l >= 0 with ``|Delta| 2^-l <= max_cell_px``.

    (``sibr`` passes the CoC radius rho_C in px instead of Delta, and its bound.)

    The paper's ``l = log_sigma(d)`` with sigma = 1/2 (read as ``log_{1/sigma}``,
    the only reading that gives l >= 0) reduces the disparity to ``d sigma^l ~
    1``; we round up so that every view's cell is at most ``max_cell_px``
    pixels at its level (with 1 this is the paper's rule rounded up).
    """
    ad = abs(float(delta))
    if ad <= max_cell_px:
        return 0
    return int(math.ceil(math.log2(ad / max_cell_px) - 1e-12))


def max_level_for(shape: tuple[int, int], min_size: int = 8) -> int:
    """Deepest level whose images are still at least ``min_size`` px on each side."""
    n = min(shape)
    l = 0
    while n // 2 >= min_size:
        n //= 2
        l += 1
    return l


# ---------------------------------------------------------- parameters
@dataclass(frozen=True)
class BokehParams:
    """Parameters shared by every disparity-based filter (spatio_angular, _ms, sibr).

    Each method's parameter dataclass extends this one; the method files
    document every field.
    """

    aperture_shape: str = "disk"
    blades: int = 6
    rotation: float = 0.0
    bin_px: float = 1.0
    mask_interpolation: str = "nearest"
    denominator: str = "alpha_F"
    foreground_alpha: str = "coverage"
    supersample: int = 4

    def __post_init__(self):
        check_params(self)


@dataclass(frozen=True)
class ViewFilterParams(BokehParams):
    """Adds what filtering every view of the light field needs (spatio_angular, _ms)."""

    interpolation: str = "bilinear"
    border: str = "edge"
    masks: str = "warped"


def check_params(p) -> None:
    """Validation shared by the filter methods' parameter dataclasses; errors name the field."""
    from lfbench.ops.aperture import SHAPES
    from lfbench.ops.shift import BORDERS, INTERPOLATIONS

    choices = {
        "interpolation": INTERPOLATIONS,
        "border": BORDERS,
        "aperture_shape": SHAPES,
        "mask_interpolation": ("nearest", "bilinear"),
        "denominator": ("alpha_F", "one"),
        "foreground_alpha": ("binary", "coverage"),
        "masks": ("warped", "centre"),
    }
    for field, options in choices.items():
        if hasattr(p, field) and getattr(p, field) not in options:
            raise ValueError(f"{field} must be one of {tuple(options)}, got {getattr(p, field)!r}")

    def integer(field, lo, hi):
        v = getattr(p, field, None)
        if v is None:
            return
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
            raise ValueError(f"{field} must be an integer in [{lo}, {hi}], got {v!r}")

    def number(field, lo, hi):
        v = getattr(p, field, None)
        if v is None:
            return
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not (
            math.isfinite(v) and lo < v <= hi
        ):
            raise ValueError(f"{field} must be a number in ({lo}, {hi}], got {v!r}")

    integer("blades", 3, 64)
    integer("supersample", 1, 64)
    number("bin_px", 0, 16)
    number("max_cell_px", 0.5, 64)
    number("max_radius_px", 0.5, 256)
    v = getattr(p, "rotation", 0.0)
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not math.isfinite(v):
        raise ValueError(f"rotation must be a finite number (radians), got {v!r}")
    if hasattr(p, "sigma") and p.sigma != 0.5:
        raise ValueError(f"sigma must be 0.5 (the pyramid halves each level, as in the paper), got {p.sigma!r}")


# --------------------------------------------------------- Algorithm 1
def lf_refocus(lf, request, params, *, multiscale: bool = False, single_image: bool = False) -> np.ndarray:
    """Algorithm 1 (LFRefocus) for ``spatio_angular``, ``spatio_angular_ms`` and ``sibr``.

    ``multiscale`` picks each bin's pyramid level with :func:`level_for`
    (``params.max_cell_px``); ``single_image`` uses the centre view alone with
    the whole CoC as its kernel (single-image depth-based bokeh).
    """
    shape = Aperture(params.aperture_shape, blades=params.blades, rotation=params.rotation)
    rho_A, d_F = request.aperture, request.focus
    D = np.asarray(request.disparity, dtype=np.float64)  # line 3: D_{i_r,j_r}
    # line 2: the all-in-focus image at (i_r, j_r).  At a grid view it is that
    # view; between views the paper suggests view synthesis, which is not done
    # here: the refocus position must be a view.
    hit = np.argwhere(np.all(np.isclose(lf.view_coords, request.centre), axis=-1))
    if len(hit) == 0:
        raise ValueError(
            f"centre {request.centre} is no view of the grid; this method needs the all-in-focus image there"
        )
    centre = lf.views[tuple(hit[0])]
    H, W = lf.image_shape
    bins = disparity_bins(D, d_F, rho_A, bin_px=params.bin_px)  # line 4 and the loop's steps
    if bins and single_image:
        views, offsets = centre[None], np.zeros((1, 2))
    elif bins:
        # Views whose cell meets the aperture (Eq. 10 gives the others no mass).
        use = views_touching(request.offsets, rho_A, shape)
        idx = np.argwhere(use)
        offsets = request.offsets[use]
        # line 5, Eq. 9 (our sign): I^{d_F}_{ij}(k, l) = I_{ij}(k - (i - i_r) d_F, l - (j - j_r) d_F),
        # split into an integer shift here (exact, no interpolation) and the sub-pixel
        # rest ``frac``, which the kernels of DISPBLUR apply by drawing each view's
        # cell at its exact position: interpolating the views and then drawing the
        # cells around whole pixels misplaced them by up to 1/2 px (non-uniform bokeh).
        shift = offsets * d_F
        q = np.round(shift)
        frac = shift - q
        views = np.empty((len(idx), H, W, 3), np.float32)
        for n, (i, j) in enumerate(idx):
            views[n] = sample_shifted(
                lf.views[i, j], -q[n, 0], -q[n, 1], interpolation="nearest", border=params.border
            )
    parts = {-1: {}, 1: {}}
    view_pixels = None
    if bins and not single_image and getattr(params, "masks", "centre") == "warped":
        # alpha_d per view: each view's own disparity, forward-warped from D (z-buffer, holes
        # from the background), in the integer-shifted frame; see dispblur and warp_disparity.
        view_pixels = view_pixel_index(D, offsets, q, d_F, rho_A, bin_px=params.bin_px)
    if bins:
        if multiscale and single_image:
            # One view carries the whole CoC: its kernel is a disk of rho_C = rho_A |Delta| px,
            # so the level follows rho_C (pixels), never |Delta| (grid units): the same physical
            # refocus on a subsampled light field (d_F alpha, rho_A / alpha) picks the same level.
            level_of = lambda dl: level_for(coc_radius(dl, rho_A), params.max_radius_px)  # noqa: E731
        elif multiscale:
            # Each view's cell is |Delta| px wide: the level bounds that cell (grid-dependent by nature).
            level_of = lambda dl: level_for(dl, params.max_cell_px)  # noqa: E731
        else:
            level_of = None
        # lines 6-7: DISPBLUR (Eq. 10-11) for the background and the foreground
        parts = dispblur(
            views, offsets, bins, rho_A, shape,
            whole_disk=single_image,
            mask_interpolation=params.mask_interpolation,
            supersample=params.supersample,
            level_of=level_of,
            max_level=max_level_for((H, W)) if multiscale else 0,
            frac=None if single_image else frac,
            read="nearest" if getattr(params, "interpolation", "bilinear") == "nearest" else "bilinear",
            view_pixels=view_pixels,
        )
    bg = collapse(parts[-1], (H, W))
    fg = collapse(parts[1], (H, W))
    # lines 8-10: alpha_F, alpha_f and Eq. 12
    return composite(
        centre, D, d_F, rho_A, bg, fg, denominator=params.denominator, foreground_alpha=params.foreground_alpha
    )
