"""``spatio_angular_paper`` and ``spatio_angular_paper_ms``: the filter exactly as printed (Alain & Smolic 2021, Eq. 9-12, Algorithm 1).

For comparing the paper as written with lfbench's improved filter
(``spatio_angular``, ``spatio_angular_ms``).  Where the printed text admits
one meaning it is followed, even where the improved filter deviates; where
it admits several, the reading is written next to the code.  The one fix
the printed text cannot mean is Eq. 12's ``+ 1`` (below).

Differences from ``spatio_angular`` (which are the paper's, not corrections):

* Eq. 9 shifts each view by ``(i - i_r) d_F`` with bilinear interpolation
  (the text says "shift"; bilinear as ``sas``), not by whole pixels with the
  rest folded into the kernels.
* Eq. 10 as printed (:mod:`.paper_kernels`): windows of half-width
  ``|d - d_F|`` on whole pixels, the disk tested at pixel centres, ``|C|`` its
  area; no sub-pixel placement of the windows.
* Eq. 11's alpha_d is ONE mask, the centre view's pixels of the bin, applied
  unmoved to every shifted view: ``(I^{d_F}_{ij} x alpha_d) * h^d_{ij}``
  (alpha_d carries no view index).  Neither moved onto each view's copy
  (``spatio_angular``'s ``masks="centre"``) nor each view's own warped
  pixels (``masks="warped"``).
* The disparity loop of DISPBLUR at the printed unit step, each bin blurred
  with the CoC of its loop value (line 15), not of its pixels' mean
  (:func:`loop_bins`).
* alpha_f of Eq. 12 binary, ``I_f^d > 0`` (line 9; ``foreground_alpha``
  default "binary").
* Multi-scale: level ``l = floor(log_2 |d - d_F|)`` (:func:`paper_level`),
  not the cell bound of ``max_cell_px``; the box pyramid of each shifted
  view, the bin's mask box-averaged to the level.

The fix: Eq. 12's denominator ``(I_b^d (1 - alpha_F) + 1)(1 - alpha_f) + ...``
is read with ``+ alpha_F`` for ``+ 1`` (``denominator="alpha_F"``, default):
as printed, a blurred background pixel (alpha_F = 0, I_b^n / I_b^d = its
colour) is divided by ``I_b^d + 1`` instead of ``I_b^d``, so the background
comes out darkened by ``I_b^d / (I_b^d + 1)`` (halved where I_b^d = 1),
while in-focus pixels are right either way: the text cannot mean that.
``denominator="one"`` keeps the printed form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfbench.core.rules import in_focus_threshold
from lfbench.ops import jit
from lfbench.ops.composite import all_in_focus_image, composite
from lfbench.ops.layer_pass import MAX_TAPS, PixelBins, ScatterPass, ValuePass
from lfbench.ops.masked_blur import CentreMask, CopyPlacement, LayerSums, blur_sparse, crop_around
from lfbench.ops.pyramid import Pyramid, downsample_mask, max_level_for
from lfbench.ops.shift import sample_shifted

from .paper_kernels import paper_kernels, point_kernels, window_meets_aperture

_FOCUS_TOL = 1e-12  # the tolerance of alpha_F in lfbench.ops.composite: a pixel is in focus or in a bin, never both


@dataclass(frozen=True)
class LoopBin:
    """One pass of DISPBLUR's loop (Algorithm 1, lines 14-21) that has pixels."""

    side: int  # -1 background (d - d_F < 0), +1 foreground
    delta: float  # the loop value as d - d_F (signed): side * (1/(2 rho_A) + n)
    mask: np.ndarray  # (H, W) bool: alpha_d, the centre view's pixels of the bin
    bbox: tuple[int, int, int, int]  # r0, r1, c0, c1 (exclusive ends) of the mask


def loop_bins(D: np.ndarray, focus: float, aperture: float) -> list[LoopBin]:
    """The disparity loop of DISPBLUR (lines 6-7 and 13-17) as bins of the centre disparity ``D``.

    Reading of the printed lines (they mix absolute and relative disparity):

    * line 13 ``d <- d_start - d_F``: the loop variable is relative to the
      focal plane, Delta = d - d_F; the bounds of lines 6-7, ``-1/(2 rho_A)``
      and ``1/(2 rho_A)``, are Eq. 8's threshold on Delta;
    * line 17 ``d <= |D - d_F| <= d + 1``: the loop variable is a magnitude
      ``t`` of Delta, and a bin takes the pixels with ``t <= |D - d_F| < t + 1``
      on its side -- read half-open, or a pixel on a boundary would be blurred
      twice;
    * line 14 ``for d = d_start to d_end``: unit steps of t, starting at the
      threshold ``t_0 = 1/(2 rho_A)`` on both sides (the foreground's printed
      d_start; the background's loop from d_min to -1/(2 rho_A) runs over the
      same magnitudes towards the focal plane, and anchored at d_min instead
      it would leave the pixels between the threshold and its last step in no
      bin) and ending at the bin holding ``|d_min - d_F|`` / ``|d_max - d_F|``
      (line 4);
    * line 15 ``rho_C <- rho_A |d - d_F|``: the CoC of the loop value, ``rho_A
      t`` (the ``- d_F`` already taken by line 13), the same for every pixel of
      the bin.  A pixel at ``|Delta| = t + s`` gets the kernels of t (windows of
      half-width t, disks of radius rho_A t centred ``o s`` px off its point)
      while its copies sit where Eq. 9 puts them, ``|Delta|`` apart: its bokeh
      keeps about its extent but is uneven (max/min inside a point's disk 2.6
      at Delta = 2.875 on 9x9, rho_A = 4, against 1.9 at the loop value 2.125),
      and in the first bin (t = 1/(2 rho_A), windows of one pixel) the copies
      stay apart exactly as in shift-and-sum (tested).

    Pixels with ``|D - d_F| <= 1/(2 rho_A)`` are in focus (Eq. 8) and in no bin.
    Background bins first, each side from the focal plane outwards; empty
    bins are skipped.
    """
    D = np.asarray(D, dtype=np.float64)
    t0 = in_focus_threshold(aperture)
    delta = D - float(focus)
    mag = np.abs(delta)
    out = mag > t0 + _FOCUS_TOL
    # floor(|Delta| - t0): the bin index n of t_n <= |Delta| < t_n + 1 (1e-9: loop values hit exactly)
    n = np.where(out, np.floor(mag - t0 + 1e-9), -1).astype(np.int64)
    bins = []
    for side in (-1, 1):
        on_side = out & ((delta > 0) if side > 0 else (delta < 0))
        if not on_side.any():
            continue
        for idx in np.unique(n[on_side]):
            mask = on_side & (n == idx)
            rows = np.nonzero(mask.any(axis=1))[0]
            cols = np.nonzero(mask.any(axis=0))[0]
            bins.append(LoopBin(side, side * (t0 + float(idx)), mask,
                                (int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1)))
    return bins


def paper_level(delta: float) -> int:
    """Multi-scale level of a bin (Sec. 3): ``l = log_sigma(d)`` with sigma = 1/2, read as ``floor(log_2 |d - d_F|)``, >= 0.

    ``log_sigma`` of a disparity above 1 is negative for sigma = 1/2; the
    paper wants the level at which the disparity "is reduced to d sigma^l"
    with a kernel of constant size, so the base is 1/sigma = 2 and d is the
    bin's ``|d - d_F|`` (its blur).  Rounded down: ``|d - d_F| sigma^l`` then
    lies in [1, 2), so every level's window (half-width ``|d - d_F| sigma^l``,
    Eq. 10) still spans 3 x 3 pixels or more.  Rounded up (or to nearest) it
    falls below 1 px, the window shrinks to the copy's own pixel and the
    copies come back as separate points.  Bins with ``|d - d_F| < 2`` stay at
    full resolution.  The number of levels follows: the paper's ``n =
    log_sigma(max(|d_min - d_F|, |d_max - d_F|))``, by the same reading.
    """
    ad = abs(float(delta))
    return int(math.floor(math.log2(ad) + 1e-12)) if ad >= 1 else 0


def _shifted_views(lf, request):
    """Eq. 9 (line 5): ``I^{d_F}_{ij}(k, l) = I_{ij}(k - (i - i_r) d_F, l - (j - j_r) d_F)`` (lfbench's sign), bilinear.

    Only the views whose window can meet the aperture (:func:`.paper_kernels.window_meets_aperture`);
    returns ``(views (N, H, W, 3), offsets (N, 2))``.
    """
    use = window_meets_aperture(request.offsets, request.aperture)
    offsets = request.offsets[use]
    views = np.empty((len(offsets), *lf.image_shape, 3), np.float32)
    for n, (i, j) in enumerate(np.argwhere(use)):
        o = request.offsets[i, j]
        views[n] = sample_shifted(lf.views[i, j], -o[0] * request.focus, -o[1] * request.focus,
                                  interpolation="bilinear", border="edge")
    return views, offsets


def _blur_bin(b: LoopBin, lvl: int, pyramid: Pyramid, offsets: np.ndarray, kern):
    """Lines 15-19 for one bin at pyramid level ``lvl``: ``(box, level size, crop)`` or None.

    Eq. 11 with the one centre mask: ``sum_ij (I^{d_F}_{ij} x alpha_d) * h^d_{ij}`` and
    ``sum_ij alpha_d * h^d_{ij}`` (:func:`lfbench.ops.masked_blur.blur_sparse` with the
    mask unmoved, :class:`CentreMask` under a zero :class:`CopyPlacement`).
    """
    delta = b.delta * 2.0**-lvl  # the bin's disparity at its level, (d - d_F) sigma^l
    V = pyramid.level(lvl)
    size = V.shape[1:3]
    if lvl == 0:
        mask, box0 = b.mask, b.bbox  # line 17: alpha_d (binary)
    else:
        mask, box0 = downsample_mask(b.mask, b.bbox, lvl)  # alpha_d at the level: its box average
    kernels = kern(delta)  # line 16: h^d_{ij} (Eq. 10)
    if all(k is None for k in kernels.kernels):
        return None
    box = crop_around(box0, kernels.half + 1, size)
    # lines 18-19: (I_{ij} x alpha_d) * h_{ij} and alpha_d * h_{ij}, summed over the views
    return box, size, blur_sparse(V, CentreMask(mask, box0), kernels, CopyPlacement.zero(len(offsets)), box)


def _loop_codes(bins: list[LoopBin], shape: tuple[int, int]) -> np.ndarray:
    """Per pixel the index of its loop bin in ``bins`` (-1: in focus): Eq. 11's one mask per bin, for
    :meth:`lfbench.ops.layer_pass.PixelBins.shared`."""
    codes = np.full(shape, -1, np.int64)
    for i, b in enumerate(bins):
        codes[b.mask] = i
    return codes


def _into_pass(one_pass: ScatterPass, i: int, b: LoopBin, offsets: np.ndarray, kern) -> bool:
    """List a level-0 bin in ``one_pass`` (lines 15-19 for every view at once) when its kernels are at most
    :data:`lfbench.ops.layer_pass.MAX_TAPS` taps; else False."""
    kernels = kern(b.delta)  # line 16: h^d_{ij} (Eq. 10)
    if any(k is not None and np.count_nonzero(k) > MAX_TAPS for k in kernels.kernels):
        return False
    one_pass.add_bin(b.side, i, kernels.kernels, np.zeros((len(offsets), 2), np.int64))  # the mask unmoved
    return True


#: A level's bins go through one :class:`lfbench.ops.layer_pass.ValuePass` while the values it holds (every
#: view's masked pixels, 16 bytes each) stay under this; beyond, bin by bin.
VALUE_PASS_BYTES = 256 * 2**20


def _values_into(level_pass: ValuePass, b: LoopBin, lvl: int, pyramid: Pyramid, kern) -> bool:
    """List a bin at level ``lvl`` > 0 in ``level_pass`` (lines 16-19: every view's pixels of the level mask
    alpha_d, the bin's box average, unmoved); False when its kernels are over
    :data:`lfbench.ops.layer_pass.MAX_TAPS` taps or its values over :data:`VALUE_PASS_BYTES`."""
    kernels = kern(b.delta * 2.0**-lvl)  # line 16 at the level
    if any(k is not None and np.count_nonzero(k) > MAX_TAPS for k in kernels.kernels):
        return False
    mask = downsample_mask(b.mask, b.bbox, lvl)  # line 17: alpha_d at the level
    return level_pass.add_masked(b.side, pyramid.level(lvl), mask, kernels.kernels, VALUE_PASS_BYTES)


def lf_refocus_paper(lf, request, params, *, multiscale: bool = False, cells: bool = True) -> np.ndarray:
    """Algorithm 1 (LFRefocus) as printed; ``multiscale`` blurs each bin at :func:`paper_level`; ``cells`` False
    replaces Eq. 10's kernels by one tap per view inside the aperture (:func:`.paper_kernels.point_kernels`:
    ``spatio_angular_pyramid``, the pyramid's blur alone)."""
    rho_A, d_F = request.aperture, request.focus
    D = np.asarray(request.disparity, dtype=np.float64)  # line 3: D_{i_r,j_r}
    centre = all_in_focus_image(lf, request.centre)  # line 2: I_{i_r,j_r} (the refocus position must be a view)
    H, W = lf.image_shape
    bins = loop_bins(D, d_F, rho_A)  # line 4 and the loop of lines 13-17
    sums = LayerSums()
    if bins:
        views, offsets = _shifted_views(lf, request)  # line 5: L^{d_F}
        if cells:
            def kern(delta):
                return paper_kernels(offsets, delta, rho_A)
        else:
            def kern(delta):
                return point_kernels(offsets, rho_A)
        pyramid = Pyramid(views)  # Sec. 3: one pyramid per shifted view, sigma = 1/2
        top = max_level_for((H, W)) if multiscale else 0  # levels stop while the image is >= 8 px
        # compiled: the level-0 bins of every view in one pass (lfbench.ops.layer_pass)
        one_pass = ScatterPass(views, PixelBins.shared(_loop_codes(bins, (H, W)))) if jit.enabled() else None
        level_passes: dict = {}  # level > 0 -> its bins' ValuePass
        for i, b in enumerate(bins):  # lines 6-7: DISPBLUR of the background, then the foreground
            lvl = min(paper_level(b.delta), top)
            if lvl == 0 and one_pass is not None and _into_pass(one_pass, i, b, offsets, kern):
                continue
            if lvl > 0 and one_pass is not None:
                if lvl not in level_passes:
                    level_passes[lvl] = ValuePass(pyramid.level(lvl).shape[1:3])
                if _values_into(level_passes[lvl], b, lvl, pyramid, kern):
                    continue
            got = _blur_bin(b, lvl, pyramid, offsets, kern)
            if got is not None:
                box, size, res = got
                sums.add(b.side, lvl, size, box, res)  # lines 20-21: I^n += B, I^d += alpha (levels upsampled linearly)
        if one_pass is not None and len(one_pass):
            one_pass.run(sums.arrays(-1, 0, (H, W)), sums.arrays(1, 0, (H, W)))
        for lvl, level_pass in level_passes.items():
            level_pass.run(sums.arrays(-1, lvl, level_pass.shape), sums.arrays(1, lvl, level_pass.shape))
    bg = sums.collapse(-1, (H, W))  # I_b^n, I_b^d
    fg = sums.collapse(1, (H, W))  # I_f^n, I_f^d
    # lines 8-10: alpha_F = |D - d_F| <= 1/(2 rho_A), alpha_f = I_f^d > 0 (or coverage), Eq. 12
    return composite(centre, D, d_F, rho_A, bg, fg, denominator=params.denominator,
                     foreground_alpha=params.foreground_alpha)


def lf_refocus_pyramid(lf, request, params, *, multiscale: bool = True) -> np.ndarray:
    """``spatio_angular_pyramid``: the printed multi-scale filter without Eq. 10's kernels (every bin at its
    level of each shifted view's pyramid, each view one tap): what the pyramid's blur does alone."""
    return lf_refocus_paper(lf, request, params, multiscale=multiscale, cells=False)
