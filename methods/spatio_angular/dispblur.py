"""DISPBLUR of Algorithm 1 (lines 11-22, Eq. 11) for both sides, optionally multi-scale.

Eq. 11, per bin d and summed over the views o of the aperture:
``I^n += (I^{d_F}_o x alpha_o) * h^d_o`` and ``I^d += alpha_o * h^d_o``
(lines 18-21), computed together as one 4-channel array
(:mod:`lfbench.ops.masked_blur`).

Mask alignment (the paper applies the centre-view mask alpha_d to every
shifted view, which is right only at d = d_F): the content of bin d sits at
``k0 - o Delta`` in shifted view o, so with ``masks="centre"`` view o is
multiplied by the mask moved there, ``alpha_o(y) = alpha_d(y + o Delta)``;
its blur kernel is then its cell around that copy (:func:`.kernels.view_kernels`).
Moving the 1-channel mask instead of re-shifting the 3-channel view keeps
Eq. 9's single shift.  With ``mask_interpolation="nearest"`` the mask stays
binary (as the paper says) and its edge is placed to within 1/2 px.  That
moved centre mask is the paper-literal reading; its defect (ghost occluders)
and the default, each view's own pixels of the bin, are in :mod:`.masks`.
"""

from __future__ import annotations

import math

import numpy as np

from lfbench.ops import jit
from lfbench.ops.defocus import Bin
from lfbench.ops.layer_pass import MAX_TAPS, ScatterPass, ValuePass, reads_in_place
from lfbench.ops.masked_blur import (
    CentreMask,
    CopyPlacement,
    LayerSums,
    ViewPixels,
    blur_dense,
    blur_sparse,
    crop_around,
)
from lfbench.ops.pyramid import Pyramid, downsample_mask, level_shape

from .kernels import copy_residuals, view_kernels
from .masks import own_masks_at_level
from .multiscale import aligned_bin, aligned_into
from .settings import BlurSettings
from .shift import ShiftedViews


def dispblur(shifted: ShiftedViews, bins: list[Bin], settings: BlurSettings, view_pixels=None) -> LayerSums:
    """Lines 6-7 of Algorithm 1: DISPBLUR of the background and the foreground bins.

    ``bins`` from :func:`lfbench.ops.defocus.disparity_bins`; ``view_pixels``
    from :func:`.masks.view_pixel_index` (each view's own alpha_d,
    ``masks="warped"``) or None (the centre's mask moved to the copies).
    With the views' own binary masks, the level-0 bins whose kernels are
    at most :data:`lfbench.ops.layer_pass.MAX_TAPS` taps go through one compiled pass together
    (:class:`lfbench.ops.layer_pass.ScatterPass`); multi-scale bins above
    level 0 take the aligned path (:func:`.multiscale.aligned_bin`), the
    others the box pyramid of the shifted views, bin by bin.
    """
    pyramid = Pyramid(lambda: shifted.views)  # the shifted copies are made only if a bin needs them
    aligned = view_pixels is not None and settings.mask_interpolation == "nearest"
    one_pass = None
    if aligned and settings.backend == "drjit":
        one_pass = ScatterPass(shifted.views, view_pixels, "drjit")
    elif aligned and jit.enabled():
        read = shifted.read()
        if reads_in_place(read[2], shifted.image_shape, read[3]):
            one_pass = ScatterPass.reading(read, view_pixels)  # the views read in place, no copies
        else:  # a reflection beyond one mirror image: the shifted copies
            one_pass = ScatterPass(shifted.views, view_pixels)
    sums = LayerSums()
    level_passes: dict = {}  # level > 0 -> ValuePass of its aligned bins (compiled)
    for b in bins:
        lvl = settings.level(b.delta)
        if lvl > 0 and aligned and jit.enabled():
            if lvl not in level_passes:
                level_passes[lvl] = ValuePass(level_shape(shifted.image_shape, lvl))
            aligned_into(level_passes[lvl], b, lvl, shifted, settings, view_pixels)
            continue
        if lvl > 0 and aligned:
            got = aligned_bin(b, lvl, shifted, settings, view_pixels)
        elif lvl == 0 and one_pass is not None and _joins_pass(b, shifted, settings, one_pass):
            continue
        else:
            got = _bin_at_level(b, lvl, shifted, settings, view_pixels, pyramid)
        if got is not None:
            box, size, res = got
            sums.add(b.side, lvl, size, box, res)
    if one_pass is not None and len(one_pass):
        shape = shifted.image_shape
        one_pass.run(sums.arrays(-1, 0, shape), sums.arrays(1, 0, shape))  # lines 18-21, every bin at once
    for lvl, level_pass in level_passes.items():
        level_pass.run(sums.arrays(-1, lvl, level_pass.shape), sums.arrays(1, lvl, level_pass.shape))
    return sums


def _level_kernels(b: Bin, lvl: int, shifted: ShiftedViews, settings: BlurSettings):
    """Line 16 for one bin at level ``lvl``: (delta at the level, level fractions, gather, draw, kernels).

    ``h^d_{ij}`` (Eq. 10) is made for all the aperture's views (one normalisation) and this group's
    rows taken; gather and draw are :func:`.kernels.copy_residuals`' whole-pixel placements.
    """
    delta = b.delta * 2.0**-lvl  # the bin's disparity at its level: (d - d_F) sigma^l
    all_off, all_frac, rows = shifted.group_offsets()
    g, t, resid, rfrac = copy_residuals(all_off, delta, all_frac * 2.0**-lvl, settings.read)  # px scale with the level
    kernels = view_kernels(all_off, delta, settings.aperture, settings.shape, residuals=resid,
                           supersample=settings.supersample, read_frac=rfrac, grid=settings.grid).take(rows)
    return delta, shifted.frac * 2.0**-lvl, g[rows], t[rows], kernels


def _joins_pass(b: Bin, shifted: ShiftedViews, settings: BlurSettings, one_pass: ScatterPass) -> bool:
    """List a level-0 bin's pairs in ``one_pass`` when every view's kernel has at most
    :data:`lfbench.ops.layer_pass.MAX_TAPS` taps; else False (the bin is blurred on its own)."""
    _, _, g, t, kernels = _level_kernels(b, 0, shifted, settings)
    if not all(k is None or np.count_nonzero(k) <= MAX_TAPS for k in kernels.kernels):
        return False
    one_pass.add_bin(b.side, b.code, kernels.kernels, g - t)  # each view's pixels move from gather to draw
    return True


def _bin_at_level(b: Bin, lvl: int, shifted: ShiftedViews, settings: BlurSettings, view_pixels, pyramid: Pyramid):
    """Lines 15-19 for one bin at level ``lvl`` of the box pyramid: ``(box, level size, crop)`` or None."""
    V = pyramid.level(lvl)
    mask, box0 = downsample_mask(b.mask, b.bbox, lvl)  # alpha_d, line 17 (soft at coarse levels)
    size = V.shape[1:3]
    delta, frac, g, t, kernels = _level_kernels(b, lvl, shifted, settings)  # line 16
    place = CopyPlacement(g, t)
    pix = None
    if view_pixels is not None:
        got = own_masks_at_level(view_pixels, b.code, shifted.image_shape, lvl, g - t, box0, size)
        if got is None:
            return None
        pix, box0 = got
    # Crop: the mask's box grown by the largest copy offset |o Delta| and the kernel reach.
    reach = 0.0 if pix is not None else float(np.max(np.abs(shifted.offsets)) + 0.5) * abs(delta) + 1.0
    box = crop_around(box0, int(math.ceil(reach)) + kernels.half + 2, size)
    # lines 18-19: (I x alpha_d) * h and alpha_d * h
    if settings.mask_interpolation == "nearest":
        masks = CentreMask(mask, box0) if pix is None else ViewPixels(pix)
        return box, size, blur_sparse(V, masks, kernels, place, box)
    if pix is None:
        # alpha_d(y + w): the mask moved onto view n's copy, where its content is read (bilinearly)
        gb, _, _, fb = copy_residuals(shifted.offsets, delta, frac, "bilinear")
        masks = CentreMask(mask, box0, moves=gb - fb)
    else:
        masks = ViewPixels(pix)
    return box, size, blur_dense(V, masks, kernels, place, box)
