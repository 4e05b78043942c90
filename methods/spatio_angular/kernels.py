"""Eq. 10: each view's blur kernel ``h_{i,j}^d``, and where each view's copy of a bin is read and drawn.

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
draw position is blended towards the read pixel, :func:`exact_weight`).
Drawn around whole pixels of interpolated views, the cells would be
misplaced by up to 1/2 px (at Delta = 4.5 a point's disk: max/min 1.65
bilinear, 4.0 nearest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfbench.ops.aperture import Aperture
from lfbench.ops.masked_blur import LayerKernels, SeparableGroup, kernel_subsamples

_CORNERS = np.array([[-0.5, -0.5], [-0.5, 0.5], [0.5, -0.5], [0.5, 0.5]])
#: The shapes a cell lies inside of when its four corners do (the others: every cell is rasterised clipped).
CONVEX_SHAPES = ("disk", "polygon", "square")


def views_touching(offsets: np.ndarray, aperture: float, shape: Aperture, *, samples: int = 16) -> np.ndarray:
    """(S, T) bool: views whose lattice cell ``o + [-1/2, 1/2)^2`` meets the aperture (Eq. 10 gives the others no mass)."""
    offsets = np.asarray(offsets, dtype=np.float64)
    s = (np.arange(samples) + 0.5) / samples - 0.5
    sy, sx = np.meshgrid(s, s, indexing="ij")
    out = np.zeros(offsets.shape[:2], dtype=bool)
    for idx in np.ndindex(*offsets.shape[:2]):
        oy, ox = offsets[idx]
        out[idx] = bool(shape.contains(oy + sy, ox + sx, aperture).any())
    return out


def exact_weight(delta: float) -> float:
    """How much of a copy's sub-pixel position its cell is drawn at: 0 for cells <= 1.5 px, 1 from 2.5 px.

    Why not always 1: a small cell drawn at its exact position is area-sampled
    into mostly one pixel, which places the content to the nearest pixel (with
    1 everywhere the dense rendered test loses 4 dB against SAS); drawn around the pixel its content is read at (0), the
    content stays registered, as with an interpolated shift.  Large cells
    must tile exactly (uniform bokeh: max/min 1.000 at |Delta| = 2.5 ... 4.5
    instead of up to 1.65); in between the two are blended (1.06 at 2.2).
    Thresholds chosen on the two-plane tests (dense 5x5 against SAS and
    against a 17x17 reference: every case as good as or better than with
    every cell drawn around whole pixels of interpolated views).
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


@dataclass(frozen=True)
class _Raster:
    """The grid a bin's kernels are rasterised on: ``n x n`` pixels of ``s x s`` sub-samples."""

    u: np.ndarray  # sub-sample positions along one axis, px relative to the view's pixel
    n: int  # kernel side, px (2 half + 1)
    s: int  # sub-samples per pixel and axis
    delta: float  # the bin's d - d_F at its level

    def cell(self, e: np.ndarray, outwards=None):
        """(a - o, inside the cell) along one axis for cells drawn at residuals ``e`` (N,): two (N, n s) arrays.

        ``outwards = (low, high)``, (N,) bool each: the views on the grid's low / high border along the axis,
        whose cells extend to -inf / +inf (the aperture wider than the grid, :func:`view_kernels`)."""
        # round(a) == o  <=>  floor(-(u - e)/Delta + 1/2) == 0: one view per sub-sample, ties alike.
        r = -(self.u[None, :] - np.asarray(e, np.float64)[:, None]) / self.delta  # a - o, offset units
        if outwards is None:
            return r, np.floor(r + 0.5) == 0
        # the nearest view of the grid: round(a) clamped to the grid, so a border view also owns what lies beyond
        k = np.floor(r + 0.5)
        low, high = (np.asarray(b, bool)[:, None] for b in outwards)
        return r, (k == 0) | ((k < 0) & low) | ((k > 0) & high)

    def pixels(self, samples: np.ndarray) -> np.ndarray:
        """Sum sub-samples to pixels along axis 1 ((N, n s)) or axes 1 and 2 ((N, n s, n s)), float64."""
        n, s = self.n, self.s
        N = samples.shape[0]
        if samples.ndim == 2:
            return samples.reshape(N, n, s).sum(axis=2).astype(np.float64)
        return samples.reshape(N, n, s, n, s).sum(axis=(2, 4)).astype(np.float64)


def _fold(k: np.ndarray, f: np.ndarray, axis: int) -> np.ndarray:
    """Per view n (axis 0) a bilinear read at +f[n] folded into its kernel along ``axis`` (1 or 2): out(y + v)
    gets (1-|f|) k(v) V(y) + |f| k(v + sign f) V(y)."""
    f = np.asarray(f, np.float64)
    a = np.abs(f).reshape((-1,) + (1,) * (k.ndim - 1))
    moved = np.zeros_like(k)
    pos, neg = f > 0, f < 0
    if axis == 1:
        moved[pos, :-1] = k[pos, 1:]
        moved[neg, 1:] = k[neg, :-1]
    else:
        moved[pos, :, :-1] = k[pos, :, 1:]
        moved[neg, :, 1:] = k[neg, :, :-1]
    return np.where(a == 0, k, (1 - a) * k + a * moved)


def _view_kernels(offsets, res, rf, raster: _Raster, aperture: float, shape: Aperture, outwards=None) -> list:
    """Eq. 10 for every view ``o`` with its cell at residual ``e`` and read fraction ``f`` (unnormalised),
    all views of the bin at once (one array operation per step, not one per view).

    ``outwards``: None, or per axis the (low, high) border flags of :meth:`_Raster.cell` (cells extended
    beyond the grid).  Returns per view ``(kernel, group key, scale or None, ky, kx, mass)``, or None for
    a view with no mass.  ``scale`` is set when the kernel is ``scale * outer(ky, kx)`` (the whole cell
    at that residual, separable).
    """
    # Eq. 10 (see the module docstring): h_o(u) = [|u_y|, |u_x| < |Delta|/2] [o - u/Delta in A] / |C|,
    # the division by |C| done by _normalised.
    N = len(offsets)
    ry, cy = raster.cell(res[:, 0], None if outwards is None else outwards[0])  # (N, n s): a - o along y, inside
    rx, cx = raster.cell(res[:, 1], None if outwards is None else outwards[1])
    ky = _fold(raster.pixels(cy), rf[:, 0], 1)  # (N, n)
    kx = _fold(raster.pixels(cx), rf[:, 1], 1)
    full = ky[:, :, None] * kx[:, None, :]  # the whole cells, (N, n, n)
    if shape.shape in CONVEX_SHAPES:  # a cell whose four corners are inside lies inside
        whole = shape.contains(offsets[:, 0:1] + _CORNERS[:, 0], offsets[:, 1:2] + _CORNERS[:, 1], aperture).all(axis=1)
    else:  # a ring's hole or a mask's pattern can lie inside a cell whose corners are in: every cell is clipped
        whole = np.zeros(N, bool)
    extended = np.zeros(N, bool) if outwards is None else np.any([b for axis in outwards for b in axis], axis=0)
    whole &= ~extended  # an extended cell is unbounded: clipped by the CoC
    raw: list = [None] * N
    keys = _keys(res, rf)
    mass = ky.sum(axis=1) * kx.sum(axis=1)
    for n in np.nonzero(whole)[0]:
        raw[n] = (full[n], keys[n], 1.0, ky[n], kx[n], float(mass[n]))
    clipped = np.nonzero(~whole)[0]
    chunk = max(1, _CLIP_SAMPLES // (ry.shape[1] ** 2))  # views per pass: bounds the boolean raster's memory
    for a in range(0, len(clipped), chunk):
        sel = clipped[a:a + chunk]
        k = _clipped_cells(offsets[sel], (ry[sel], cy[sel], rx[sel], cx[sel]), rf[sel], raster, (aperture, shape))
        for n, kn, m, scale in zip(sel, k, *_masses_and_scales(k, full[sel])):
            if m > 0:  # an extended cell's ky, kx are not those of its key's lattice cells: never in their group
                raw[n] = (kn, keys[n], None if extended[n] else scale, ky[n], kx[n], m)
    return raw


_CLIP_SAMPLES = 1 << 24  # boolean sub-samples of clipped cells rasterised at once (16 MiB)


def _keys(e: np.ndarray, f: np.ndarray) -> list:
    """Per view the group key of a cell drawn at residual ``e`` with read fraction ``f`` ((N, 2) each): views
    of equal key share their separable kernel."""
    return [tuple(r) for r in np.concatenate([e, f], axis=1).round(9).tolist()]


def _clipped_cells(offsets, cells, rf, raster: _Raster, aperture) -> np.ndarray:
    """(M, n, n): the cells of M views crossing the aperture's boundary, clipped by the CoC, reads folded in.

    ``cells = (ry, cy, rx, cx)``: :meth:`_Raster.cell` along y and x; ``aperture = (rho_A, shape)``.
    """
    ry, cy, rx, cx = cells
    aperture, shape = aperture
    ay, ax = offsets[:, 0, None, None] + ry[:, :, None], offsets[:, 1, None, None] + rx[:, None, :]
    if shape.shape == "mask":  # [cell] x T(o - u / Delta): a mask's transmittance weighs its pixels
        inside = (cy[:, :, None] & cx[:, None, :]) * shape.transmittance(ay, ax, aperture)
    else:  # [cell] x [o - u / Delta in A]
        inside = cy[:, :, None] & cx[:, None, :] & shape.contains(ay, ax, aperture)
    k = _fold(_fold(raster.pixels(inside), rf[:, 0], 1), rf[:, 1], 2)
    peak = np.maximum(k.max(axis=(1, 2), keepdims=True), 1e-300)
    k[k < 1e-9 * peak] = 0.0  # filter round-off, not mass
    return k


def _masses_and_scales(k: np.ndarray, full: np.ndarray):
    """Per clipped cell (M, n, n) its mass and, when it is still proportional to the whole cell ``full``
    (cells under a pixel), the factor (then it joins the whole cells' group), else None."""
    M = len(k)
    nz = full > 0
    masses = k.sum(axis=(1, 2))
    same = np.equal(k > 0, nz).all(axis=(1, 2))
    ratio = np.divide(k, full, out=np.zeros_like(k), where=nz)
    first = ratio.reshape(M, -1)[np.arange(M), nz.reshape(M, -1).argmax(axis=1)][:, None, None]
    flat = ((np.abs(ratio - first) <= 1e-12 * np.abs(first)) | ~nz).all(axis=(1, 2))
    scales = [float(c) if ok else None for c, ok in zip(first[:, 0, 0], same & flat & nz.any(axis=(1, 2)))]
    return [float(m) for m in masses], scales


def view_kernels(
    offsets: np.ndarray,
    delta: float,
    aperture: float,
    shape: Aperture,
    *,
    residuals: np.ndarray | None = None,
    supersample: int = 4,
    read_frac: np.ndarray | None = None,
    grid: tuple | None = None,
) -> LayerKernels:
    """Eq. 10 for every view: ``h_o^d`` rasterised on a ``(2h+1)^2`` pixel grid around the view's pixel.

    ``residuals`` (N, 2), px: where each view's copy sits relative to the
    integer pixel its content is gathered at (in [-1/2, 1/2]).  The cell is
    rasterised at that exact sub-pixel position, so the cells of all views
    are one partition of the same sub-sample grid: neighbouring cells neither
    overlap nor leave gaps whatever the fraction of ``o Delta`` (a cell drawn
    around the rounded position would be off by up to 1/2 px: seams of
    +-12 % and max/min 1.65 inside a point's disk at Delta = 4.5).
    ``read_frac`` (N, 2): the view's content is to be read at ``+read_frac``
    px from the gathered pixel (the copy's exact position); that bilinear read
    is folded into the kernel, so callers gather whole pixels only.

    ``grid = ((lo_y, lo_x), (hi_y, hi_x))``: the offsets of the grid's outermost
    views, for an aperture wider than the grid (past
    :func:`lfbench.core.rules.aperture_reach`).  Each point of the CoC then
    goes to the view whose copy is nearest in the lattice *among the grid's
    views* (round(a) clamped to the grid, per axis): the cells of the border
    views are unbounded outwards and clipped by the CoC,
    ``h_o(u) = [clamp(round(o - u / Delta)) = o] [o - u / Delta in A] / |C|``,
    so the kernels still tile the CoC.  None: every cell is its lattice cell.

    Returns one kernel per row of ``offsets``, None for views with no mass,
    all normalised together so that their masses sum to 1 (the discrete
    ``|C|``); a view's group is set when its kernel is a scaled whole cell.
    """
    offsets = np.asarray(offsets, dtype=np.float64).reshape(-1, 2)
    N = len(offsets)
    ad = abs(float(delta))
    if ad <= 0:
        raise ValueError("view_kernels needs delta != 0 (in-focus points are not blurred)")
    res = np.zeros((N, 2)) if residuals is None else np.asarray(residuals, dtype=np.float64).reshape(N, 2)
    rf = np.zeros((N, 2)) if read_frac is None else np.asarray(read_frac, dtype=np.float64).reshape(N, 2)
    outwards = None if grid is None else _border_views(offsets, grid)
    cell = 0.5 if grid is None else max(0.5, _outward_extent(aperture, shape, grid))  # a - o, offset units
    reach = ad * cell + float(np.max(np.abs(res), initial=0.0))
    h = max(0, int(math.ceil(reach - 0.5))) + (1 if np.any(rf != 0) else 0)
    n = 2 * h + 1
    s = kernel_subsamples(ad, supersample, n)
    raster = _Raster((np.arange(n * s) + 0.5) / s - 0.5 - h, n, s, delta)
    raw = _view_kernels(offsets, res, rf, raster, aperture, shape, outwards)
    return _normalised(raw, aperture)


def _border_views(offsets: np.ndarray, grid) -> tuple:
    """Per axis (y, x) the (low, high) flags of the views on the grid's outermost rows / columns."""
    lo, hi = (np.asarray(g, np.float64) for g in grid)
    return tuple((offsets[:, a] <= lo[a] + 1e-9, offsets[:, a] >= hi[a] - 1e-9) for a in range(2))


def _outward_extent(aperture: float, shape: Aperture, grid) -> float:
    """How far (offset units, per axis) a border view's extended cell reaches from it: from the nearest grid
    border to the edge of the aperture (a shape of circumradius rho_A spans at most rho_A per axis; a mask's
    pixels half a pitch more)."""
    lo, hi = (np.asarray(g, np.float64) for g in grid)
    span = float(aperture) * (1.0 + (shape.pixels.pitch if shape.shape == "mask" else 0.0))
    return span - float(min(-lo.max(), hi.min()))


def _normalised(raw: list, aperture: float) -> LayerKernels:
    """Divide every kernel by the total mass (the discrete |C| of Eq. 10); groups by its square root per axis."""
    total = 0.0
    for r in raw:
        if r is not None:
            total += r[5]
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
        k, key, scale, ky, kx, _ = r
        kernels.append(k / total)
        groups.append(None if scale is None else SeparableGroup(key, scale, ky / norm, kx / norm))
    return LayerKernels(kernels, groups)
