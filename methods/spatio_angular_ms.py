"""spatio_angular_ms - the multi-scale variant of the spatio-angular filter (Alain & Smolic 2021, Sec. 3).

Same as ``spatio_angular`` (Eq. 9-12, Algorithm 1) except where each
disparity bin is blurred: per shifted view a box pyramid with factor sigma =
1/2 (level l halves l times), and bin d is processed at level

    l = min l >= 0 with |d - d_F| 2^-l <= max_cell_px          (lfbench.ops.layered.level_for)

where its disparity is ``(d - d_F) sigma^l`` and the kernels are
``h^{(d - d_F) sigma^l}`` (Eq. 10 at that level): every view's cell is at
most ``max_cell_px`` px, so the kernels stay a few taps whatever the defocus.
The paper's ``l = log_sigma(d)`` is read as ``log_{1/sigma}|d - d_F|`` (its
only non-negative reading) rounded up so that the cell bound holds; the
number of levels follows from the largest |d - d_F| (the paper's n).  Each
level's numerator/denominator (Eq. 11) is brought back to full resolution by
linear interpolation before Eq. 12 (:func:`lfbench.ops.layered.upsample`).

Where every bin has |d - d_F| <= max_cell_px all bins sit at level 0 and the
result equals ``spatio_angular`` exactly (tested).

Placement stays exact at every level (default ``masks="warped"``,
``mask_interpolation="nearest"``): for a bin at level l, each view's own
pixels of the bin are read at full resolution, moved to their exact
(fractional) centre-frame position ``y + o Delta + frac`` and splatted
bilinearly onto the level-l grid, so every view's copy of a point lands on
the same level pixels; each view's cell is then drawn at its exact level-l
offset ``-o Delta 2^-l`` (:func:`lfbench.ops.layered._aligned_bin`, :func:`lfbench.ops.layered._aligned_level_pixels`).  Only the blur
is coarse: the cells tile the CoC as at level 0 (an isolated point's disk:
max/min 1.16 at level 1, 1.27-1.34 at level 2 inside rho_C - 2^l; the old
box-pyramid path, which snapped each view's copy to the 2^l grid on its own,
gave 3.8 and up to 5.1), and what remains lost is the rim and depth edges
softened over ~2^l px (splat + coarse rasterisation + linear upsampling) and
the CoC radius quantised to the bins as in single scale.  With
``masks="centre"`` or ``mask_interpolation="bilinear"`` the old path (box
pyramid of the shifted views) is used.

Parameters
----------
As ``spatio_angular`` (interpolation, border, aperture_shape, blades,
rotation, bin_px, mask_interpolation, masks, denominator,
foreground_alpha, supersample), plus

max_cell_px : float
    Largest per-view cell (kernel side) filtered at any level, px (default 3).
    Why 3 and not the paper's ~1: a level-l bin is blurred by the box
    prefilter and the linear upsampling (variance ~ 4^l / 4 px^2) on top of
    its CoC (rho_C^2 / 4 = rho_A^2 (Delta_l 2^l)^2 / 4), so cells under ~1.5
    level px roughly double the blur; measured against dense SAS on the
    rendered HCI fence / planes (3x3, rho_A = 1): 28.8 / 33.0 dB with 2, 36.9
    / 42.1 dB with 3 (single scale 41.3 / 44.4), still faster than single scale.
sigma : float
    Pyramid factor; only 0.5 (the paper's) is supported.
"""

from __future__ import annotations

from dataclasses import dataclass

from lfbench import register_method
from lfbench.ops import layered as bokeh


@dataclass(frozen=True)
class SpatioAngularMSParams(bokeh.ViewFilterParams):
    max_cell_px: float = 3.0
    sigma: float = 0.5


@register_method("spatio_angular_ms", params=SpatioAngularMSParams, needs="centre",
                 summary="spatio-angular filter, multi-scale (pyramid sigma = 1/2)")
def spatio_angular_ms(lf, request, params):
    # Algorithm 1 with DISPBLUR at each bin's pyramid level (see the module docstring).
    return bokeh.lf_refocus(lf, request, params, multiscale=True)
