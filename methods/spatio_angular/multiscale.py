"""The multi-scale filter (``spatio_angular_ms``; Alain & Smolic 2021, Sec. 3 after Eq. 12).

Same as ``spatio_angular`` (Eq. 9-12, Algorithm 1) except where each
disparity bin is blurred: per shifted view a box pyramid with factor sigma =
1/2 (level l halves l times, :class:`lfbench.ops.pyramid.Pyramid`), and bin
d is processed at level

    l = min l >= 0 with |d - d_F| 2^-l <= max_cell_px          (:func:`lfbench.ops.pyramid.level_for`)

where its disparity is ``(d - d_F) sigma^l`` and the kernels are
``h^{(d - d_F) sigma^l}`` (Eq. 10 at that level): every view's cell is at
most ``max_cell_px`` px (default 5: the measured choice, see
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
1.30 at level 2 inside r' - 2^l; the box-pyramid path, which snaps
each view's copy to the 2^l grid on its own, gave 3.8 and up to 5.1), and
what remains lost is the rim and depth edges softened over ~2^l px (splat +
coarse rasterisation + linear upsampling) and the CoC radius quantised to
the bins as in single scale.  With ``masks="centre"`` or
``mask_interpolation="bilinear"`` the box pyramid of the shifted views is
used (:mod:`.dispblur`).

Kernel compensation: the level path blurs by itself (bilinear split, box,
linear upsampling: :func:`pyramid_variance`, 0.27 level px^2 at level 1), so
the level kernels use the CoC shrunk to keep the total variance,
``r'^2 = r^2 - 4 v`` (:func:`compensated_aperture`; a point's spread then
has the CoC's variance r^2 / 4 within 3 %, tested).  Measured (then with
``max_cell_px = 3``) against
dense SAS on the rendered scenes (sharp, 512 px, GT): mean HCI alpha_s = 4
40.11 -> 42.30 dB (single scale 44.24), Stanford alpha_s = 4 44.50 -> 45.72
(47.41), alpha_s = 8 37.26 -> 39.57 (42.34); every one of the 12
multi-scale cases gained 1.2-3.3 dB.  Without it the level path's extra blur
and the box pyramid's loss of fine texture in defocused interiors (where
most of the gap lay: 2.4x single scale's squared error more than 16 px
from any depth step, 1.1-1.4x near them) cost 2-5 dB.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

from lfbench.ops import jit
from lfbench.ops.defocus import Bin
from lfbench.ops.masked_blur import CopyPlacement, ViewPixels, blur_sparse, crop_around
from lfbench.ops.pyramid import level_shape

from .kernels import view_kernels
from .shift import ShiftedViews

if TYPE_CHECKING:
    from .dispblur import BlurSettings


def aligned_level_pixels(idx: np.ndarray, view: np.ndarray, lvl: int, a):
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
    if jit.enabled():  # the same sums pixel by pixel: the bin's pixels, not its full-resolution box
        return jit.aligned_level_pixels(idx, view, lvl, a)
    H, W = view.shape[:2]
    y, x = idx // W, idx % W
    s = 1 << lvl
    # bilinear at full resolution (the same fraction for every pixel of the view), then the 2^l box, on a
    # dense frame over the pixels' bounding box aligned to the level grid: its cost is that box, about
    # 3x less than scattering every pixel's four bilinear taps with np.bincount (same sums).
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
    ny, nx = np.nonzero(L[..., 3] > 1e-7)  # den > 0 (OpenCV's float rounding leaves ~1e-9 where nothing landed)
    return ny + ly0, nx + lx0, L[ny, nx]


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
    CoC's variance.  Measured against dense SAS on the rendered scenes
    (3x3 and 5x5 inputs, alpha_s 4 and 8): +0.8 to +2.9 dB over the
    uncompensated kernels; compensating twice that variance lost again.
    """
    r = float(aperture) * abs(float(delta))
    if lvl <= 0 or r == 0.0:
        return float(aperture)
    r2 = max(r * r - 4.0 * pyramid_variance(lvl), 0.25 * r * r)
    return math.sqrt(r2) / abs(float(delta))


def aligned_bin(b: Bin, lvl: int, shifted: ShiftedViews, settings: "BlurSettings", view_pixels):
    """One multi-scale bin (level ``lvl`` > 0) with the exact sub-pixel geometry of level 0.

    Each view's own pixels of the bin are read at full resolution and moved
    to their centre positions (:func:`aligned_level_pixels`), then blurred at
    level l by the view's cell drawn at its exact level-l offset ``-o Delta
    2^-l`` (integer part ``t = round(o Delta 2^-l)`` by scattering, the rest
    ``r = t - o Delta 2^-l`` in the kernel, as :func:`.kernels.copy_residuals`
    with weight 1): only the blur is coarse, not the placement.  Returns
    ``(box, level size, crop)`` or None.
    """
    views, offsets = shifted.views, shifted.offsets
    h_, w_ = size = level_shape(views.shape[1:3], lvl)
    delta = b.delta * 2.0**-lvl  # (d - d_F) sigma^l
    a_full = offsets * b.delta + shifted.frac  # where p's copy is: p - a
    od = offsets * delta
    t_ = np.round(od)
    all_off, _, rows = shifted.group_offsets()  # kernels for all the aperture's views, this group's rows
    all_od = all_off * delta
    kernels = view_kernels(all_off, delta, compensated_aperture(settings.aperture, delta, lvl), settings.shape,
                           residuals=np.round(all_od) - all_od, supersample=settings.supersample).take(rows)
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4), np.float32))
    todo = [n for n, vp in enumerate(view_pixels)
            if kernels.kernels[n] is not None and len(vp.get(b.code, ())) > 0]
    # views are independent: on lfbench.ops.jit's threads when compiled (the same arrays whatever the count)
    got = dict(zip(todo, jit.map_threads(
        lambda n: aligned_level_pixels(view_pixels[n][b.code], views[n], lvl, a_full[n]), todo)))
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
    place = CopyPlacement(np.zeros_like(t_, dtype=np.int64), t_.astype(np.int64))
    return box, size, blur_sparse(None, ViewPixels(pix, pvals), kernels, place, box)
