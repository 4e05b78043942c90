"""sibr - single-image depth-based bokeh rendering, as compared in Alain & Smolic 2021 (Sec. 4).

The multi-scale layered filter applied to the centre view alone: one "view"
at offset 0 whose kernel is the whole CoC (Eq. 10 without the cell
condition), ``C_{rho_C} / |C_{rho_C}|`` with rho_C = rho_A |d - d_F| (Eq. 6),
in the aperture shape (point-reflected for the foreground, as the
light-field methods produce).  The disparity bins, masks, pyramid (sigma =
1/2) and the Eq. 12 compositing are those of the layered filters
(:mod:`lfbench.ops.defocus`, :mod:`lfbench.ops.masked_blur`,
:mod:`lfbench.ops.pyramid`, :mod:`lfbench.ops.composite`), but the level of
a bin is chosen from its CoC radius in pixels, ``l = min l >= 0 with rho_C
2^-l <= max_radius_px``: the whole disk is the kernel, so only rho_C
matters, and a light field subsampled by alpha (d_F alpha, rho_A / alpha, D
alpha: the same rho_C) gives the same image at every alpha (tested).  The
bins are in CoC px too (width bin_px / rho_A in |d - d_F|); only the centre
view's pixels exist, so nothing hidden behind a foreground edge can show
through its blur (the classic single-image limitation the light-field
methods avoid).

Tilt-shift (``tilt=(g_x, g_y)``): the focal plane d_F(x, y) = d_0 + g_x x + g_y y
(:meth:`lfbench.refocusing.request.Request.focus_map`) enters only through
Delta = D - d_F, so each pixel's CoC is rho_A |D(p) - d_F(p)| (Eq. 6 at that
pixel), its in-focus band |D(p) - d_F(p)| <= 1/(2 rho_A) (Eq. 8) and its side
the sign of D(p) - d_F(p): the bins, kernels and Eq. 12 are those of the flat
plane d_F = 0 applied to the map Delta(p).

Any aperture radius (``wide_aperture``): only the centre view is read, so an
aperture past the grid is a CoC like any other; rho_A < 1 likewise.

Needs the centre view's disparity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfbench import Aperture, register_method
from lfbench.core.validate import number
from lfbench.ops import jit
from lfbench.ops.composite import all_in_focus_image, composite
from lfbench.ops.layer_pass import MAX_TAPS, PixelBins, ScatterPass, ValuePass
from lfbench.ops.defocus import bin_codes, coc_radius, disparity_bins
from lfbench.ops.masked_blur import (
    CentreMask,
    CopyPlacement,
    LayerKernels,
    LayerSums,
    blur_dense,
    blur_sparse,
    crop_around,
    kernel_subsamples,
)
from lfbench.ops.params import LayeredParams
from lfbench.ops.pyramid import Pyramid, downsample_mask, level_for, max_level_for


@dataclass(frozen=True)
class SIBRParams(LayeredParams):
    """:class:`lfbench.ops.params.LayeredParams` plus the following.

    The pyramid factor is sigma = 1/2 (each level halves the image); it is no parameter.

    Attributes
    ----------
    max_radius_px : float in (0.5, 256]
        Largest CoC radius filtered at any level, px (default 4: at rho_A = 2 a
        cell of 2 px; spatio_angular_ms bounds the cell instead, at 5 px).
    """

    max_radius_px: float = 4.0

    def __post_init__(self):
        super().__post_init__()
        number("max_radius_px", self.max_radius_px, 0.5, 256)


def coc_kernel(delta: float, aperture: float, shape: Aperture, supersample: int) -> np.ndarray:
    """The whole CoC ``C_{rho_C} / |C_{rho_C}|`` of ``delta = d - d_F`` (at its level), rasterised in pixels
    (weighted by a ``mask`` aperture's transmittance).

    Radius rho_C = rho_A |Delta| (Eq. 6), point-reflected for Delta > 0.  Why
    not ``contains(-u / Delta, rho_A)`` in offset units: that depends on how
    rho_C is split into rho_A and |Delta| (grid units), so a subsampled light
    field would round differently.
    """
    ad = abs(float(delta))
    if ad <= 0:
        raise ValueError("coc_kernel needs delta != 0 (in-focus points are not blurred)")
    reach = aperture * ad * math.sqrt(2.0)  # circumradius of any shape of `radius` <= r sqrt 2
    h = max(0, int(math.ceil(reach - 0.5)))
    n = 2 * h + 1
    s = kernel_subsamples(2 * aperture * ad, supersample, n)
    u = (np.arange(n * s) + 0.5) / s - 0.5 - h
    uy, ux = np.meshgrid(u, u, indexing="ij")
    sgn = -1.0 if delta > 0 else 1.0
    # the aperture's transmittance at each sub-sample: 1 inside, 0 outside, a mask's grey level in between
    disk = shape.transmittance(sgn * uy, sgn * ux, float(coc_radius(delta, aperture)))
    k = disk.reshape(n, s, n, s).sum(axis=(1, 3)).astype(np.float64)
    m = k.sum()
    if m == 0:
        raise ValueError(f"empty CoC for delta={delta}, rho_A={aperture}")
    return k / m


#: A level's bins go through one :class:`lfbench.ops.layer_pass.ValuePass` while their values (16 bytes per
#: masked pixel) stay under this; beyond, bin by bin.
VALUE_PASS_BYTES = 256 * 2**20


@register_method("sibr", params=SIBRParams, needs="centre", features=("tilt", "wide_aperture"),
                 summary="single-image depth-based bokeh (multi-scale filter on the centre view)")
def sibr(lf, request, params):
    shape = Aperture.of(params)
    rho_A, d_F = request.aperture, request.focus
    D = np.asarray(request.disparity, dtype=np.float64)
    if request.tilted:  # Delta(p) = D(p) - d_F(p) against the flat plane 0: Eq. 6 and 8 per pixel
        D, d_F = D - request.focus_map(lf.image_shape).astype(np.float64), 0.0
    centre = all_in_focus_image(lf, request.centre)
    H, W = lf.image_shape
    pyramid = Pyramid(centre[None])
    max_level = max_level_for((H, W))
    sums = LayerSums()
    # compiled: every bin of a level in one pass (lfbench.ops.layer_pass), the binary level-0 masks read
    # straight from the centre view, the soft masks of coarser levels as values
    fused = jit.enabled() and params.mask_interpolation == "nearest"
    codes = bin_codes(D, d_F, rho_A, bin_px=params.bin_px) if fused else None  # each pixel's bin (PixelBins.shared)
    passes: dict = {}
    for b in disparity_bins(D, d_F, rho_A, bin_px=params.bin_px):
        # The level follows rho_C (pixels), never |Delta| (grid units): the same physical
        # refocus on a subsampled light field (d_F alpha, rho_A / alpha) picks the same level.
        lvl = min(level_for(coc_radius(b.delta, rho_A), params.max_radius_px), max_level)
        kernels = LayerKernels([coc_kernel(b.delta * 2.0**-lvl, rho_A, shape, params.supersample)], [None])
        if fused and np.count_nonzero(kernels.kernels[0]) <= MAX_TAPS and _joins(passes, b, lvl, pyramid, kernels, codes):
            continue
        V = pyramid.level(lvl)
        mask, box0 = downsample_mask(b.mask, b.bbox, lvl)
        size = V.shape[1:3]
        box = crop_around(box0, kernels.half + 2, size)
        # Eq. 11 with the one view: (I x alpha_d) * h and alpha_d * h
        if params.mask_interpolation == "nearest":
            res = blur_sparse(V, CentreMask(mask, box0), kernels, CopyPlacement.zero(1), box)
        else:
            res = blur_dense(V, CentreMask(mask, box0, moves=np.zeros((1, 2))), kernels, CopyPlacement.zero(1), box)
        sums.add(b.side, lvl, size, box, res)
    for lvl, one in passes.items():
        level = pyramid.level(lvl).shape[1:3]
        one.run(sums.arrays(-1, lvl, level), sums.arrays(1, lvl, level))
    return composite(centre, D, d_F, rho_A, sums.collapse(-1, (H, W)), sums.collapse(1, (H, W)),
                     denominator=params.denominator, foreground_alpha=params.foreground_alpha)


def _joins(passes: dict, b, lvl: int, pyramid: Pyramid, kernels: LayerKernels, codes: np.ndarray) -> bool:
    """List bin ``b`` in its level's pass (made on first use): at level 0 the centre's pixels of the bin
    (:meth:`PixelBins.shared` of the centre's bin codes), above it the bin's box-averaged mask as values."""
    if lvl == 0:
        if 0 not in passes:
            passes[0] = ScatterPass(pyramid.level(0), PixelBins.shared(codes))
        passes[0].add_bin(b.side, b.code, kernels.kernels, np.zeros((1, 2), np.int64))
        return True
    if lvl not in passes:
        passes[lvl] = ValuePass(pyramid.level(lvl).shape[1:3])
    return passes[lvl].add_masked(b.side, pyramid.level(lvl), downsample_mask(b.mask, b.bbox, lvl), kernels.kernels,
                                  VALUE_PASS_BYTES)
