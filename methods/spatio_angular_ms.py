"""spatio_angular_ms - the multi-scale variant of the spatio-angular filter (Alain & Smolic 2021, Sec. 3).

Same as ``spatio_angular`` (Eq. 9-12, Algorithm 1) except where each
disparity bin is blurred: per shifted view a box pyramid with factor sigma =
1/2 (level l halves l times), and bin d is processed at level

    l = min l >= 0 with |d - d_F| 2^-l <= max_cell_px          (lfbench.bokeh.level_for)

where its disparity is ``(d - d_F) sigma^l`` and the kernels are
``h^{(d - d_F) sigma^l}`` (Eq. 10 at that level): every view's cell is at
most ``max_cell_px`` px, so the kernels stay a few taps whatever the defocus.
The paper's ``l = log_sigma(d)`` is read as ``log_{1/sigma}|d - d_F|`` (its
only non-negative reading) rounded up so that the cell bound holds; the
number of levels follows from the largest |d - d_F| (the paper's n).  Each
level's numerator/denominator (Eq. 11) is brought back to full resolution by
linear interpolation before Eq. 12 (:func:`lfbench.bokeh.upsample`).

Where every bin has |d - d_F| <= max_cell_px all bins sit at level 0 and the
result equals ``spatio_angular`` exactly (tested).

What it loses against single scale: at level l the content is box-averaged
over 2^l px and re-interpolated (the round trip is a low-pass; a bright
point's bokeh gets a rim softened over ~2^l px and its sharp disk edge is
lost); alpha_d (each view's own warped mask with the default
``masks="warped"``, see ``spatio_angular``) is averaged to a soft mask at
level l, so depth edges are placed to ~2^(l-1) px and blur across them leaks
over that band; each view's copy of a point is moved to the level-l grid
by the box average, so for an isolated bright point the cells no longer
tile exactly and the bokeh disk is uneven (max/min 5.3 inside a 12 px disk
at level 2, measured in tests/test_methods_ms.py; textured regions average
this out); and the bins keep their full-resolution width, so the CoC
radius within a bin is quantised as in single scale.

Parameters
----------
As ``spatio_angular`` (interpolation, border, aperture_shape, blades,
rotation, bin_px, mask_interpolation, masks, denominator,
foreground_alpha, supersample), plus

max_cell_px : float
    Largest per-view cell (kernel side) filtered at any level, px (default 2).
sigma : float
    Pyramid factor; only 0.5 (the paper's) is supported.
"""

from __future__ import annotations

from dataclasses import dataclass

from lfbench import bokeh, register_method


@dataclass(frozen=True)
class SpatioAngularMSParams(bokeh.ViewFilterParams):
    max_cell_px: float = 2.0
    sigma: float = 0.5


@register_method("spatio_angular_ms", params=SpatioAngularMSParams, needs="centre",
                 summary="spatio-angular filter, multi-scale (pyramid sigma = 1/2)")
def spatio_angular_ms(lf, request, params):
    # Algorithm 1 with DISPBLUR at each bin's pyramid level (see the module docstring).
    return bokeh.lf_refocus(lf, request, params, multiscale=True)
